"""Table II: ``evaluate.py``'s results (``results/table2.json``) in the paper's layout, its
test columns, paired differences against K-means, the w/ HM - non-HM ablation, the K-means
calibration against the paper and the evaluation's timings."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

from sb3_mun.config import on_stream
from sb3_mun.evaluation.tables.markdown import (
    check_results,
    created_note,
    md_table,
    mean_ci,
    paired,
    per_ud,
    read_json,
    results_cell,
    row_label,
)
from sb3_mun.evaluation.tables.registry import register

#: the paper's Table II (final served users), quoted for comparison; not a result of this package
PAPER_TABLE2: Dict[str, Dict[str, float]] = {
    "K-means": {"trS1": 48.53, "trS2": 48.80, "trS3": 86.49, "teS1": 49.06, "teS2": 48.76, "teS3": 86.55},
    "non-HM": {"trS1": 53.77, "trS2": 54.23, "trS3": 83.09, "teS1": 52.61, "teS2": 54.08, "teS3": 80.05},
    "w/ HM": {"trS1": 56.96, "trS2": 58.65, "trS3": 87.34, "teS1": 55.64, "teS2": 57.71, "teS3": 83.36},
}


def _paired_vs_kmeans(results: Dict[str, Any], row: Dict[str, Any], column: str) -> Optional[Dict[str, Any]]:
    """The cell's ``paired_diff_kmeans``, or the paired difference computed from ``per_ud``."""
    cell = row.get("cells", {}).get(column)
    if not cell:
        return None
    if cell.get("paired_diff_kmeans"):
        return cell["paired_diff_kmeans"]
    kmeans = next((r for r in results["rows"] if r["name"] == "K-means"), None)
    a, b = per_ud(row, column), per_ud(kmeans, column) if kmeans else None
    if a is None or b is None:
        return None
    return paired(a, b)



@register("table2", "results/table2.json")
def table2(path: Path) -> str:
    """The paper's Table II layout: every row of ``evaluate.py``'s results, mean ± CI (% of best known)."""
    results = read_json(path)
    check_results(results, path)
    cols = list(results["columns"])
    body = md_table(["row"] + cols, ([row_label(r)] + [results_cell(r["cells"].get(c)) for c in cols]
                                      for r in results["rows"]))
    info = results["columns"]
    n_uds = sorted({v["n_uds"] for v in info.values()})
    uavs = ", ".join(f"{c} {v['n_uavs']}" for c, v in info.items())
    proto = results.get("protocol", {})
    note = (f"Final served users after the last of {proto.get('episode_steps', '?')} moves, mean ± 95 % "
            f"t-interval over the {', '.join(map(str, n_uds))} UDs of each column, and (in brackets) "
            f"% of best known, a ratio of means. UAVs per column: {uavs}; RB model "
            f"`{proto.get('rb_model', '?')}`; start positions seed {proto.get('seed', '?')}.")
    return f"{body}\n\n{note}{created_note(results)}"


def best_older_row(results: Dict[str, Any], column: str, symmetrized: bool) -> Optional[Dict[str, Any]]:
    """The model row (plain or ``+ sym``) of the highest mean in ``column`` among the models
    trained on the paper's settings (all but the general policy), or ``None``."""
    kind = "model_symmetrized" if symmetrized else "model"
    others = [r for r in results["rows"] if r.get("kind") == kind and not on_stream(r.get("trained_settings"))]
    return max(others, key=lambda r: r["cells"][column]["mean"], default=None)


@register("table2_test", "results/table2.json")
def table2_test(path: Path) -> str:
    """Table II's test columns, compactly: K-means, the general policy (plain, ``+ sym``; the
    shipped controller and its network alone), the best of the other models per column (plain and ``+ sym``, named), greedy, best known."""
    results = read_json(path)
    check_results(results, path)
    cols = [c for c, v in results["columns"].items() if v.get("pool") == "test"]
    rows = {r["name"]: r for r in results["rows"]}

    def best_other(symmetrized: bool) -> List[str]:
        tops = [best_older_row(results, c, symmetrized) for c in cols]
        return ["-" if top is None else f"{results_cell(top['cells'][c])} `{top['name']}`" for top, c in zip(tops, cols)]

    body = []
    for name in ("K-means", "general", "general (network)", "general + sym", "general + sym (network)"):
        if name in rows:
            body.append([row_label(rows[name])] + [results_cell(rows[name]["cells"].get(c)) for c in cols])
    body.append(["best other model (per column)"] + best_other(False))
    body.append(["best other model + sym (per column)"] + best_other(True))
    for name in ("greedy", "best known"):
        body.append([row_label(rows[name])] + [results_cell(rows[name]["cells"].get(c)) for c in cols])
    n_uds = ", ".join(str(n) for n in sorted({results["columns"][c]["n_uds"] for c in cols}))
    note = (f"Test columns of Table II: final served users, mean ± 95 % t-interval over {n_uds} UDs "
            "(% of best known). The best other model is the per-column maximum over the shipped "
            "models trained on the paper's settings: optimistic by selection.")
    return f"{md_table(['row'] + cols, body)}\n\n{note}{created_note(results)}"


@register("table2_vs_kmeans", "results/table2.json")
def table2_vs_kmeans(path: Path) -> str:
    """Per-UD paired differences of every model row against K-means, with W/T/L."""
    results = read_json(path)
    check_results(results, path)
    cols = list(results["columns"])
    rows = []
    for r in results["rows"]:
        if r.get("kind") == "baseline":
            continue
        cells = []
        for c in cols:
            d = _paired_vs_kmeans(results, r, c)
            s = r["cells"].get(c) or {}
            wtl = f" ({s['wins']}/{s['ties']}/{s['losses']})" if s.get("wins") is not None else ""
            cells.append("-" if d is None else mean_ci(d["mean"], d.get("ci95"), signed=True) + wtl)
        rows.append([row_label(r)] + cells)
    note = ("Mean per-UD difference of final served users to K-means on the same UDs, ± 95 % "
            "t-interval, and (in brackets) the UDs the row wins / ties / loses against K-means.")
    return f"{md_table(['row'] + cols, rows)}\n\n{note}{created_note(results)}"


@register("table2_ablation", "results/table2.json")
def table2_ablation(path: Path) -> str:
    """w/ HM minus non-HM, per pair of models trained on the same settings (test columns)."""
    results = read_json(path)
    check_results(results, path)
    by_key: Dict[Tuple[Tuple[str, ...], str, str], Dict[str, Any]] = {}
    for r in results["rows"]:
        if r.get("kind") not in ("model", "model_symmetrized") or not r.get("trained_settings"):
            continue
        by_key[(tuple(r["trained_settings"]), r["kind"], r.get("reward_mode", ""))] = r
    test_cols = [c for c, v in results["columns"].items() if v.get("pool") == "test"]
    rows = []
    for (settings, kind, mode), hm in by_key.items():
        if mode != "heatmap" or (settings, kind, "non_hm") not in by_key:
            continue
        non = by_key[(settings, kind, "non_hm")]
        cells = []
        for c in test_cols:
            trained = results["columns"][c].get("setting") in settings
            a, b = per_ud(hm, c), per_ud(non, c)
            if not trained or a is None or b is None:
                cells.append("")
                continue
            d = paired(a, b)
            cells.append(f"{mean_ci(d['mean'], d['ci95'], signed=True)} ({d['wins']}/{d['ties']}/{d['losses']})")
        rows.append([f"`{hm['name']}` − `{non['name']}`"] + cells)
    note = ("Per-UD paired difference of final served users, w/ HM model minus the non-HM model "
            "trained on the same settings, ± 95 % t-interval (W/T/L of the w/ HM model), on the "
            "test columns of the settings both were trained on.")
    return f"{md_table(['pair'] + test_cols, rows)}\n\n{note}{created_note(results)}"


@register("paper_table2")
def paper_table2() -> str:
    """The paper's own Table II rows, for comparison."""
    cols = list(next(iter(PAPER_TABLE2.values())))
    rows = ([f"paper: {name}"] + [f"{vals[c]:.2f}" for c in cols] for name, vals in PAPER_TABLE2.items())
    return (f"{md_table(['row'] + cols, rows)}\n\n"
            "Final served users as printed in the paper's Table II (no intervals given).")


@register("kmeans_calibration", "results/table2.json")
def kmeans_calibration(path: Path) -> str:
    """Our K-means row against the paper's, per column (the UD generator's calibration)."""
    results = read_json(path)
    check_results(results, path)
    kmeans = next((r for r in results["rows"] if r["name"] == "K-means"), None)
    if kmeans is None:
        raise ValueError(f"{path}: no 'K-means' row")
    rows = []
    for c, info in results["columns"].items():
        s = kmeans["cells"].get(c)
        paper = PAPER_TABLE2["K-means"].get(c)
        if not s or paper is None:
            continue
        rows.append([c, info.get("setting", "?"), info.get("n_uavs", "?"), mean_ci(s["mean"], s.get("ci95")),
                     f"{paper:.2f}", f"{s['mean'] - paper:+.2f}"])
    note = (f"K-means served users under RB model `{results.get('protocol', {}).get('rb_model', '?')}`, "
            "mean ± 95 % t-interval over the pool's UDs, against the paper's K-means row.")
    return (f"{md_table(['column', 'setting', 'UAVs', 'K-means (ours)', 'paper', 'difference'], rows)}\n\n"
            f"{note}{created_note(results)}")


@register("table2_timings", "results/table2.json")
def table2_timings(path: Path) -> str:
    """The evaluation's own timings, as recorded in its results file."""
    results = read_json(path)
    check_results(results, path)
    timings = results.get("timings") or {}
    cells = timings.get("cells") or {}
    rows = [[c, f"{t.get('baselines_s', 0):.1f}", f"{t.get('models_s', 0):.1f}", t.get("cache_hits", "-")]
            for c, t in cells.items()]
    n_models = sum(r.get("kind") != "baseline" for r in results["rows"])
    note = (f"Seconds per column of `evaluate.py`'s evaluation loop ({n_models} model rows, "
            f"{', '.join(sorted({str(v['n_uds']) for v in results['columns'].values()}))} UDs per "
            f"column); total {timings.get('total_s', float('nan')):.1f} s, without Python start-up, "
            "model loading and figures. Cache hits: baseline placements read from the committed "
            "placements (`results/baseline_placements/`) or the baseline cache.")
    return (f"{md_table(['column', 'baselines (s)', 'model rollouts (s)', 'cache hits'], rows)}\n\n"
            f"{note}{created_note(results)}")

