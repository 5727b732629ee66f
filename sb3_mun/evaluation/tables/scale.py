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
                         "sb3_mun.evaluation.benchmarks.scale.scale_summary)")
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
    shown = ["K-means", *models, *[n for n in ("best response",) if n in summary["rows"]], "greedy"]
    head = (["grid / UAVs", "users"] + [f"{n if n not in models else '`' + n + '`'}" for n in shown]
            + [f"`{m}` % of greedy" for m in models]
            + [f"`{m}` families above K-means" for m in models])
    body = []
    for sc in summary["scenarios"]:
        cols = [c for c, v in results["columns"].items() if f"{v['grid_m']}x{v['grid_m']}/{v['n_uavs']}" == sc]
        users = sorted({u for c in cols for u in (results["columns"][c]["n_users"]
                                                  if isinstance(results["columns"][c]["n_users"], list)
                                                  else [results["columns"][c]["n_users"]])})
        cells = [f"{summary['rows'][n][sc]['pct_best_known']:.1f} %"
                 + (" (t)" if summary["rows"][n][sc].get("trained") else "") for n in shown]
        greedy_pct = [f"{summary['rows'][m][sc]['pct_greedy']:.1f} %" for m in models]
        above = [f"{len(summary['rows'][m][sc]['families_beating_kmeans'])} of "
                 f"{len(summary['rows'][m][sc]['paired_diff_kmeans_per_family'])}"
                 + (f" (below: {', '.join(summary['rows'][m][sc]['families_below_kmeans'])})"
                    if summary["rows"][m][sc]["families_below_kmeans"] else "") for m in models]
        body.append([sc.replace("/", " / "), f"{users[0]}-{users[-1]}", *cells, *greedy_pct, *above])
    n_uds = sorted({v.get("n_uds") for v in results["columns"].values()} - {None})
    held = sorted({v["ud_family"] for v in results["columns"].values() if v.get("held_out")})
    note = (f"% of best known: mean over the cell's families ({', '.join(summary['families'])}; held out from "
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


def _row(results: Dict[str, Any], name: str) -> Dict[str, Any]:
    rows = {r["name"]: r for r in results["rows"]}
    if name not in rows:
        raise ValueError(f"no row {name!r} in the results (rows: {sorted(rows)})")
    return rows[name]


def _pooled(results: Dict[str, Any], name: str, columns: List[str]):
    import numpy as np

    cells = _row(results, name)["cells"]
    return np.concatenate([np.asarray(cells[c]["per_ud"], dtype=float) for c in columns])


@register("scale_targets", SOURCE, "results/ud_benchmark.json", "results/table2.json",
          "results/grid_general/ud_benchmark.json", "results/grid_general/table2.json", optional=True)
def scale_targets_table(scale: Path, bench: Path, table2: Path, old_bench: Path, old_table2: Path) -> str:
    """The scale targets of the shipped general policy (plain rows), measured: on the paper's
    grid (the UD benchmark), on the scale cells it never trained on, and against the
    whole-area general policy (``results/grid_general/``) on Table II and the UD benchmark."""
    from sb3_mun.common.statistics import paired_difference
    from sb3_mun.evaluation.benchmarks.ud import benchmark_summary

    res_scale, res_bench, res_t2 = read_json(scale), read_json(bench), read_json(table2)
    old_bench_res, old_t2 = read_json(old_bench), read_json(old_table2)
    summary = _summary(res_scale, scale)
    name = "general"
    bsum = benchmark_summary(res_bench)["rows"]
    per_count = bsum[name]["pct_best_known_per_n_uavs"]
    body = [["paper's grid, UD benchmark: at least greedy's served users on average",
             f"{bsum[name]['mean_served']:.2f} vs greedy {bsum['greedy']['mean_served']:.2f}",
             "met" if bsum[name]["mean_served"] >= bsum["greedy"]["mean_served"] else "missed"],
            ["paper's grid, UD benchmark: at least 97 % of best known at every UAV count",
             ", ".join(f"{k}: {v:.1f} %" for k, v in per_count.items()),
             "met" if min(per_count.values()) >= 97.0 else "missed"]]
    untrained = [sc for sc in summary["scenarios"] if not summary["rows"][name][sc]["trained"]
                 and int(sc.split("/")[1]) >= 24]
    for sc in untrained:
        s, k = summary["rows"][name][sc], summary["rows"]["K-means"][sc]
        n_fam = len(s["paired_diff_kmeans_per_family"])  # the families flown on this grid
        gap = s["pct_best_known"] - k["pct_best_known"]
        body.append([f"{sc} (never trained on): at least 97 % of greedy's served users",
                     f"{s['pct_greedy']:.1f} %", "met" if s["pct_greedy"] >= 97.0 else "missed"])
        body.append([f"{sc}: more than K-means beyond the paired 95 % interval on every family",
                     f"{len(s['families_beating_kmeans'])} of {n_fam}",
                     "met" if len(s["families_beating_kmeans"]) == n_fam else "missed"])
        body.append([f"{sc}: at least 8 points of best known above K-means",
                     f"{s['pct_best_known']:.1f} % vs {k['pct_best_known']:.1f} % ({gap:+.1f})",
                     "met" if gap >= 8.0 else "missed"])
    for col in ("teS1", "teS2", "teS3"):
        new = _row(res_t2, name)["cells"][col]
        old = _row(old_t2, name)["cells"][col]
        d = paired_difference(new["per_ud"], old["per_ud"])
        body.append([f"Table II {col}: not below the whole-area general policy (paired 95 % interval)",
                     f"{new['mean']:.2f} vs {old['mean']:.2f} ({d['mean']:+.2f} ± {d['ci95']:.2f})",
                     "missed" if d["beyond"] == -1 else "met"])
    cols = [c for c in res_bench["columns"] if c in old_bench_res["columns"]]
    d = paired_difference(_pooled(res_bench, name, cols), _pooled(old_bench_res, name, cols))
    old_pct = benchmark_summary(old_bench_res)["rows"][name]["pct_best_known"]
    body.append(["UD benchmark: not below the whole-area general policy (paired 95 % interval, all cells' UDs)",
                 f"{bsum[name]['pct_best_known']:.1f} % vs {old_pct:.1f} % of best known "
                 f"({d['mean']:+.2f} ± {d['ci95']:.2f} users)", "missed" if d["beyond"] == -1 else "met"])
    note = ("Plain greedy execution from seeded random starts. The whole-area general policy is the "
            "one over the paper's (3, 11, 11) state (`results/grid_general/`).")
    return f"{md_table(['target', 'measured', ''], body)}\n\n{note}{created_note(res_scale)}"
