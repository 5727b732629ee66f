"""Results over training seeds: the mean over seeds with a 95 % interval across seeds.

A *seed group* is one training configuration trained once per seed (a seed sweep,
:mod:`sb3_mun.experiment.seed_sweep`), each seed's model a row of the same evaluation. Per cell the group
reports:

- ``mean``: the mean over seeds of the seeds' mean served users;
- ``ci95_seeds``: the half-width of the 95 % t-interval of that mean across seeds
  (``t(0.975, n_seeds - 1) * s_seeds / sqrt(n_seeds)``): how much another set of training
  seeds could move it;
- ``ci95_uds``: the half-width of the 95 % t-interval over UDs of the per-UD values averaged
  over the seeds: how much other UDs of the same pool could move it (the interval every
  single-model row of Table II has);
- ``pct_best_known`` (the seed-averaged row against best known), its value per seed and
  across-seed interval, W/T/L and the paired difference to K-means of the seed-averaged
  per-UD values.

:func:`benchmark_seed_stats` does the same for the UD benchmark's summary (% of best known,
mean over families, and the worst family) seed by seed.
"""

from __future__ import annotations

from typing import Any, Dict, List, Mapping, Optional, Sequence

import numpy as np

from sb3_mun.common.statistics import summarize, t_interval

#: row-name templates of a model's variants in an evaluation (``{m}``: the model's row)
VARIANT_TEMPLATES = ("{m}", "{m} + sym", "K-means + {m}", "K-means + {m} + sym")


def group_rows(row_names: Sequence[str], groups: Mapping[str, Sequence[str]]) -> Dict[str, List[str]]:
    """Seed groups of every variant row present: ``{"sweep": [a, b]}`` with rows ``a``,
    ``a + sym``, ``b``, ``b + sym`` gives ``{"sweep": [a, b], "sweep + sym": [a + sym, b + sym]}``.

    :param row_names: the evaluation's rows
    :param groups: group name -> its members' (plain) row names
    """
    present = set(row_names)
    out: Dict[str, List[str]] = {}
    for name, members in groups.items():
        for template in VARIANT_TEMPLATES:
            rows = [template.format(m=m) for m in members]
            if rows and all(r in present for r in rows):
                out[template.format(m=name)] = rows
    return out


def seed_group_stats(results: Dict[str, Any], groups: Mapping[str, Sequence[str]]) -> Dict[str, Any]:
    """Each seed group's cells: mean over seeds with its across-seed and over-UD intervals.

    :param results: :func:`sb3_mun.evaluation.loop.evaluate`'s results (with ``per_ud`` values)
    :param groups: group name -> its members' row names (:func:`group_rows` adds the variants)
    :return: group name -> ``{"members": [...], "n_seeds": n, "cells": column -> stats}``
    """

    rows = {r["name"]: r for r in results["rows"]}
    kmeans, best = rows["K-means"]["cells"], rows["best known"]["cells"]
    out: Dict[str, Any] = {}
    for name, members in group_rows(list(rows), groups).items():
        cells: Dict[str, Any] = {}
        for col in results["columns"]:
            per_seed_cells = [rows[m]["cells"][col] for m in members]
            per_ud = np.mean([np.asarray(c["per_ud"], dtype=np.float64) for c in per_seed_cells], axis=0)
            pooled = summarize(per_ud, kmeans[col]["per_ud"], best[col]["per_ud"])
            mean, ci_seeds = t_interval([c["mean"] for c in per_seed_cells])
            pct = [c["pct_best_known"] for c in per_seed_cells]
            pct_mean, pct_ci = t_interval(pct) if None not in pct else (None, None)
            cells[col] = {"mean": mean, "ci95_seeds": ci_seeds, "ci95_uds": pooled["ci95"],
                          "per_seed": [c["mean"] for c in per_seed_cells],
                          "pct_best_known": pct_mean, "pct_best_known_ci95_seeds": pct_ci,
                          "pct_best_known_per_seed": pct,
                          "wins": pooled["wins"], "ties": pooled["ties"], "losses": pooled["losses"],
                          "paired_diff_kmeans": pooled["paired_diff_kmeans"]}
        out[name] = {"members": list(members), "n_seeds": len(members), "cells": cells}
    return out


def benchmark_seed_stats(summary: Dict[str, Any], groups: Mapping[str, Sequence[str]]) -> Dict[str, Any]:
    """Each seed group's UD-benchmark summary: per seed, then the mean and its across-seed
    interval.

    :param summary: :func:`sb3_mun.evaluation.benchmarks.ud.benchmark_summary`'s output
    :param groups: group name -> its members' row names (variants added by :func:`group_rows`)
    :return: group name -> ``pct_best_known`` / ``worst_family_pct`` / ``held_out_pct``, each
        ``{"mean", "ci95_seeds", "per_seed"}``, ``pct_best_known_per_family`` (mean over
        seeds), ``worst_family`` (of the seed-averaged families), ``families_beating_kmeans``
        (per seed, the count)
    """
    rows = summary["rows"]
    out: Dict[str, Any] = {}
    for name, members in group_rows(list(rows), groups).items():
        entry: Dict[str, Any] = {"members": list(members), "n_seeds": len(members)}
        for key in ("pct_best_known", "worst_family_pct", "held_out_pct", "mean_served"):
            values = [rows[m][key] for m in members]
            if None in values:
                continue
            mean, ci = t_interval(values)
            entry[key] = {"mean": mean, "ci95_seeds": ci, "per_seed": values}
        families = rows[members[0]]["pct_best_known_per_family"]
        per_family = {f: float(np.mean([rows[m]["pct_best_known_per_family"][f] for m in members]))
                      for f in families}
        entry["pct_best_known_per_family"] = per_family
        entry["worst_family"] = min(per_family, key=per_family.get)
        entry["families_beating_kmeans_per_seed"] = [len(rows[m]["families_beating_kmeans"] or [])
                                                     for m in members]
        out[name] = entry
    return out


def _pm(mean: Optional[float], ci: Optional[float], digits: int = 2) -> str:
    if mean is None:
        return "-"
    return f"{mean:.{digits}f} ± {ci:.{digits}f}" if ci is not None else f"{mean:.{digits}f}"


def format_seed_groups(stats: Dict[str, Any], columns: Sequence[str]) -> str:
    """A plain-text table of :func:`seed_group_stats`: per group and column, the mean over
    seeds ± the across-seed interval, [± the over-UD interval], % of best known.

    :param stats: :func:`seed_group_stats`' output
    :param columns: the columns to show, in order
    """
    if not stats:
        return ""
    width = max([12] + [len(n) for n in stats]) + 2
    cw = 30
    lines = ["Mean over training seeds (± 95 % interval across seeds; [± over UDs]; % of best known)",
             "".ljust(width) + "".join(c.rjust(cw) for c in columns)]
    for name, group in stats.items():
        cells = []
        for col in columns:
            s = group["cells"][col]
            pct = f"{s['pct_best_known']:.1f} %" if s["pct_best_known"] is not None else "-"
            uds = f"{s['ci95_uds']:.2f}" if s["ci95_uds"] is not None else "-"
            cells.append(f"{_pm(s['mean'], s['ci95_seeds'])} [{uds}] {pct}")
        lines.append(f"{name} ({group['n_seeds']} seeds)".ljust(width) + "".join(c.rjust(cw) for c in cells))
    return "\n".join(lines)


def format_benchmark_seed_groups(stats: Dict[str, Any]) -> str:
    """A plain-text table of :func:`benchmark_seed_stats`.

    :param stats: :func:`benchmark_seed_stats`' output
    """
    if not stats:
        return ""
    lines = ["UD benchmark over training seeds (mean ± 95 % interval across seeds)"]
    for name, g in stats.items():
        worst = g.get("worst_family_pct", {})
        lines.append(f"  {name} ({g['n_seeds']} seeds): % of best known {_pm(g['pct_best_known']['mean'], g['pct_best_known']['ci95_seeds'], 1)}"
                     f" (per seed {', '.join(f'{v:.1f}' for v in g['pct_best_known']['per_seed'])}); "
                     f"worst family per seed {_pm(worst.get('mean'), worst.get('ci95_seeds'), 1)}; "
                     f"families beating K-means per seed {g['families_beating_kmeans_per_seed']}")
    return "\n".join(lines)
