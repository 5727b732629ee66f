"""Rows over training seeds (``results/seed_sweeps.json``, written by
``scripts/seed_summary.py``): Table II's test columns and the UD benchmark, mean over seeds
with the across-seed and over-UD intervals."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, Optional, Sequence

from sb3_mun.evaluation.tables.markdown import created_note, md_table, mean_ci, read_json, results_cell
from sb3_mun.evaluation.tables.registry import register

def _seed_cell(stats: Optional[Dict[str, Any]]) -> str:
    """``mean ± across-seed CI [± over-UD CI] (pct %)`` of one seed-group cell."""
    if not stats:
        return "-"
    uds = "" if stats.get("ci95_uds") is None else f" [± {stats['ci95_uds']:.2f}]"
    pct = stats.get("pct_best_known")
    return mean_ci(stats["mean"], stats.get("ci95_seeds")) + uds + ("" if pct is None else f" ({pct:.1f} %)")


def _budget(train_args: Sequence[str]) -> str:
    """A sweep's budget per run from its options (``--total-timesteps`` or ``--max-minutes``)."""
    args = list(train_args)
    for flag, unit in (("--total-timesteps", "timesteps"), ("--max-minutes", "min")):
        if flag in args:
            value = float(args[args.index(flag) + 1])
            return f"{value / 1000:g}k {unit}" if unit == "timesteps" else f"{value:g} {unit}"
    return "hyperparams' n_timesteps"


@register("seed_sweeps", "results/seed_sweeps.json", optional=True)
def seed_sweeps(path: Path) -> str:
    """The headline rows over training seeds, plain policies (the README's table)."""
    return _seed_sweeps(path, with_sym=False)


@register("seed_sweeps_full", "results/seed_sweeps.json", optional=True)
def seed_sweeps_full(path: Path) -> str:
    """The headline rows over training seeds, plain and ``+ sym`` (docs/results.md)."""
    return _seed_sweeps(path, with_sym=True)


def _seed_sweeps(path: Path, with_sym: bool) -> str:
    """The headline rows over training seeds: Table II's test columns (and the UD benchmark
    for the general policy), mean over seeds ± the across-seed interval [± the over-UD
    interval], from ``scripts/seed_summary.py``."""
    data = read_json(path)
    t2 = data.get("table2") or {}
    if not isinstance(t2.get("groups"), dict):
        raise ValueError(f"{path}: no table2.groups (written by scripts/seed_summary.py)")
    cols = [c for c in t2["columns"] if c.startswith("te")]
    bench = (data.get("benchmark") or {}).get("groups") or {}
    body = []
    for name, group in t2["groups"].items():
        if not with_sym and name.endswith(" + sym"):
            continue
        sweep = data["sweeps"].get(name.split(" + ")[0], {})
        b = bench.get(name, {}).get("pct_best_known")
        body.append([f"`{name}`", group["n_seeds"], _budget(sweep.get("train_args", []))]
                    + [_seed_cell(group["cells"].get(c)) for c in cols]
                    + ["-" if not b else mean_ci(b["mean"], b.get("ci95_seeds")) + " %"])
    for base in ("K-means", "best known"):
        cells = t2["baselines"][base]
        bb = (data.get("benchmark") or {}).get("baselines", {}).get(base, {})
        body.append([base, "-", "-"] + [results_cell(cells.get(c)) for c in cols]
                    + ["100.0 %" if base == "best known" else
                       (f"{bb['pct_best_known']:.1f} %" if bb else "-")])
    minutes = [m for s in data["sweeps"].values() for m in s["wall_min"]]
    per_sweep = ", ".join(f"{k} {sum(v['wall_min']):.0f} min" for k, v in data["sweeps"].items())
    n_uds = sorted(set(t2["n_uds"][c] for c in cols))
    note = (f"Mean over training seeds of each seed's mean final served users on {', '.join(map(str, n_uds))} test "
            "UDs, ± the 95 % t-interval across seeds, [± the 95 % t-interval over UDs of the seed-averaged "
            "per-UD values] (% of best known); benchmark: % of best known, mean over the families, across seeds. "
            f"Training: {len(minutes)} runs, {sum(minutes):.0f} min of wall time in all "
            f"({per_sweep}), "
            "two or three runs at a time on the 2-core machine, one torch thread each.")
    head = ["configuration", "seeds", "budget per seed"] + cols + ["UD benchmark"]
    return f"{md_table(head, body)}\n\n{note}{created_note(data)}"


@register("seed_benchmark", "results/seed_sweeps.json", optional=True)
def seed_benchmark(path: Path) -> str:
    """The general policy's seeds on the UD benchmark, seed by seed (``benchmark.groups`` of
    ``scripts/seed_summary.py``'s file)."""
    data = read_json(path)
    groups = (data.get("benchmark") or {}).get("groups")
    if not isinstance(groups, dict):
        raise ValueError(f"{path}: no benchmark.groups (written by scripts/seed_summary.py)")

    def per_seed(entry: Dict[str, Any], digits: int = 1) -> str:
        if not entry:
            return "-"
        values = ", ".join(f"{v:.{digits}f}" for v in entry["per_seed"])
        return f"{mean_ci(entry['mean'], entry.get('ci95_seeds'))} ({values})"

    body = [[f"`{name}`", g["n_seeds"], per_seed(g.get("pct_best_known")), per_seed(g.get("held_out_pct")),
             per_seed(g.get("worst_family_pct")), f"{g['worst_family']}",
             ", ".join(map(str, g["families_beating_kmeans_per_seed"]))] for name, g in groups.items()]
    head = ["row", "seeds", "% of best known", "held-out families", "worst family (%)", "worst family of the mean",
            "families beating K-means beyond the interval, per seed"]
    note = ("Mean over seeds ± the 95 % t-interval across seeds (the seeds' values); % of best known "
            f"averaged over the families of {data['benchmark'].get('n_cells', '?')} cells; the last column counts, per "
            "seed, the families where K-means is more than one user below best known and the row beats it "
            "beyond the paired 95 % interval.")
    return f"{md_table(head, body)}\n\n{note}{created_note(data)}"
