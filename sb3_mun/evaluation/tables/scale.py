"""The scale benchmark (``results/scale_benchmark.json``): per (grid, fleet) the rows' % of
best known, the policy's % of greedy, and the families where it beats K-means beyond the
paired interval; and every cell."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List

from sb3_mun.evaluation.tables.markdown import check_results, created_note, md_table, read_json, results_cell, row_label
from sb3_mun.evaluation.tables.registry import register

SOURCE = "results/scale_benchmark.json"


def _summary(results: Dict[str, Any], path: Path) -> Dict[str, Any]:
    check_results(results, path)
    summary = results.get("summary")
    if not isinstance(summary, dict) or not isinstance(summary.get("rows"), dict):
        raise ValueError(f"{path}: no 'summary' with 'rows' (written by "
                         "sb3_mun.evaluation.scale_benchmark.scale_summary)")
    return summary


def _models(results: Dict[str, Any]) -> List[str]:
    return [r["name"] for r in results["rows"] if r.get("kind") != "baseline"]


@register("scale_summary", SOURCE, optional=True)
def scale_summary_table(path: Path) -> str:
    """One line per (grid, fleet): K-means, the models, greedy and best known as % of best known
    (mean over the families), each model's % of greedy and its families above K-means."""
    results = read_json(path)
    summary = _summary(results, path)
    models = _models(results)
    shown = ["K-means", *models, "greedy"]
    n_fam = len(summary["families"])
    head = (["grid / UAVs", "users"] + [f"{n if n not in models else '`' + n + '`'}" for n in shown]
            + [f"`{m}` % of greedy" for m in models]
            + [f"`{m}` above K-means (of {n_fam} families)" for m in models])
    body = []
    for sc in summary["scenarios"]:
        cols = [c for c, v in results["columns"].items() if f"{v['grid_m']}x{v['grid_m']}/{v['n_uavs']}" == sc]
        users = sorted({u for c in cols for u in (results["columns"][c]["n_users"]
                                                  if isinstance(results["columns"][c]["n_users"], list)
                                                  else [results["columns"][c]["n_users"]])})
        cells = [f"{summary['rows'][n][sc]['pct_best_known']:.1f} %"
                 + (" (t)" if summary["rows"][n][sc].get("trained") else "") for n in shown]
        greedy_pct = [f"{summary['rows'][m][sc]['pct_greedy']:.1f} %" for m in models]
        above = [str(len(summary["rows"][m][sc]["families_beating_kmeans"]))
                 + (f" (below: {', '.join(summary['rows'][m][sc]['families_below_kmeans'])})"
                    if summary["rows"][m][sc]["families_below_kmeans"] else "") for m in models]
        body.append([sc.replace("/", " / "), f"{users[0]}-{users[-1]}", *cells, *greedy_pct, *above])
    n_uds = sorted({v.get("n_uds") for v in results["columns"].values()} - {None})
    held = sorted({v["ud_family"] for v in results["columns"].values() if v.get("held_out")})
    note = (f"% of best known: mean over {n_fam} families ({', '.join(summary['families'])}; held out from "
            f"training: {', '.join(held) or 'none'}) of each cell's ratio of means, {', '.join(map(str, n_uds))} "
            "UDs per cell; (t): a (grid, fleet) the model trained on (on other UDs). Above K-means: families "
            "where the model serves more than K-means beyond the paired 95 % interval (below: fewer, beyond "
            "it).")
    return f"{md_table(head, body)}\n\n{note}{created_note(results)}"


@register("scale_cells", SOURCE, optional=True)
def scale_cells_table(path: Path) -> str:
    """Every cell of the scale benchmark: mean ± 95 % interval (% of best known) per row."""
    results = read_json(path)
    _summary(results, path)
    head = ["cell"] + [row_label(r) for r in results["rows"]]
    body = [[f"{c}{' *' if v.get('held_out') else ''}"] + [results_cell(r["cells"].get(c)) for r in results["rows"]]
            for c, v in results["columns"].items()]
    return (f"{md_table(head, body)}\n\nFinal served users, mean ± 95 % t-interval over the cell's UDs (% of best "
            f"known); * a family held out from training.{created_note(results)}")
