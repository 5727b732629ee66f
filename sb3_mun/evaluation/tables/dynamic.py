"""The dynamic benchmark (``results/dynamic_benchmark.json``): per mobility model the rows' %
of the per-snapshot upper bound, paired comparisons with the tracking baselines, handoffs and
recovery after a loss; the targets; and every cell."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from sb3_mun.evaluation.tables.markdown import created_note, md_table, read_json
from sb3_mun.evaluation.tables.registry import register

SOURCE = "results/dynamic_benchmark.json"
#: mobility models the tracking target names (pedestrians, drifting groups, roads)
TARGET_MOBILITY = ("pedestrian", "group", "road")


def _load(path: Path) -> Dict[str, Any]:
    results = read_json(path)
    if not isinstance(results.get("cells"), list) or not isinstance(results.get("summary"), dict):
        raise ValueError(f"{path}: no 'cells' and 'summary' (written by "
                         "sb3_mun.evaluation.benchmarks.dynamic.dynamic_evaluate)")
    return results


def _policies(results: Dict[str, Any]) -> List[str]:
    models = results["protocol"]["models"]
    first = results["summary"][results["cells"][0]["column"]]["rows"]
    variants = {f"{m}{v}" for m in models for v in ("", " + sym", " (network)", " + sym (network)")}
    return [n for n in first if n in variants]


def _cells(results: Dict[str, Any], mobility: Optional[str] = None, grid_m: Optional[int] = None,
           schedule: Optional[str] = None) -> List[Dict[str, Any]]:
    return [c for c in results["cells"] if (mobility is None or c["mobility"] == mobility)
            and (grid_m is None or c["grid_m"] == grid_m) and (schedule is None or c["schedule"] == schedule)]


def _mean(results: Dict[str, Any], cells: Sequence[Dict[str, Any]], row: str, key: str) -> Optional[float]:
    values = [results["summary"][c["column"]]["rows"][row][key] for c in cells
              if row in results["summary"][c["column"]]["rows"]
              and results["summary"][c["column"]]["rows"][row][key] is not None]
    return float(np.mean(values)) if values else None


def _best_kmeans_pct(results: Dict[str, Any], cells: Sequence[Dict[str, Any]]) -> float:
    return float(np.mean([results["summary"][c["column"]]["rows"][results["summary"][c["column"]]["best_kmeans"]]
                          ["pct_bound"] for c in cells]))


def _beyond(results: Dict[str, Any], cells: Sequence[Dict[str, Any]], row: str, key: str) -> str:
    """``"a / b / n"``: cells above / below beyond the paired interval / all."""
    marks = [results["summary"][c["column"]]["rows"][row][key]["beyond"] for c in cells
             if row in results["summary"][c["column"]]["rows"]]
    return f"{sum(m == 1 for m in marks)} / {sum(m == -1 for m in marks)} / {len(marks)}"


def _groups(results: Dict[str, Any]):
    """``(label, cells)``: each mobility on the paper's grid, then each larger grid."""
    grids = sorted({c["grid_m"] for c in results["cells"]})
    out = []
    for g in grids:
        names = list(dict.fromkeys(c["mobility"] for c in _cells(results, grid_m=g)))
        fleets = sorted({c["n_uavs"] for c in _cells(results, grid_m=g)})
        for name in names:
            label = f"{name}, {g}x{g} / {fleets[0]}" + (f"-{fleets[-1]}" if len(fleets) > 1 else "")
            out.append((label, _cells(results, mobility=name, grid_m=g)))
    return out


def _fmt(v: Optional[float], digits: int = 1, unit: str = "") -> str:
    return "-" if v is None else f"{v:.{digits}f}{unit}"


@register("dynamic_summary", SOURCE, optional=True)
def dynamic_summary_table(path: Path) -> str:
    """One line per mobility model and grid: the policies and baselines as % of the upper
    bound (mean over fleets and schedules), the plain policy against the greedy re-planner and
    the best K-means period (cells above / below beyond the paired interval / all), handoffs
    and recovery after the loss."""
    results = _load(path)
    policies = _policies(results)
    plain = policies[0]
    br = "best response" in results["cells"][0]["rows"]
    head = (["mobility, grid / UAVs"] + [f"`{p}`" for p in policies]
            + ["greedy re-planner"] + (["best response"] if br else []) + ["best K-means", "held",
                                                                          f"`{plain}` vs greedy",
                                                                          f"`{plain}` vs best K-means",
               f"handoffs /user/min `{plain}` (greedy)", f"moves to 90 % after the loss `{plain}` (greedy)"])
    body = []
    for label, cells in _groups(results):
        loss = [c for c in cells if c["schedule"] != "none"]
        body.append([label] + [_fmt(_mean(results, cells, p, "pct_bound"), unit=" %") for p in policies]
                    + [_fmt(_mean(results, cells, "greedy re-planner", "pct_bound"), unit=" %")]
                    + ([_fmt(_mean(results, cells, "best response", "pct_bound"), unit=" %")] if br else [])
                    + [_fmt(_best_kmeans_pct(results, cells), unit=" %"),
                       _fmt(_mean(results, cells, "held", "pct_bound"), unit=" %"),
                       _beyond(results, cells, plain, "vs_greedy"), _beyond(results, cells, plain, "vs_best_kmeans"),
                       f"{_fmt(_mean(results, cells, plain, 'handoffs_per_user_min'), 3)} "
                       f"({_fmt(_mean(results, cells, 'greedy re-planner', 'handoffs_per_user_min'), 3)})",
                       f"{_fmt(_mean(results, loss, plain, 'recovery_loss'))} "
                       f"({_fmt(_mean(results, loss, 'greedy re-planner', 'recovery_loss'))})"])
    p = results["protocol"]
    note = (f"Served users averaged over each mission's {p['n_moves']} moves of {p['move_s']:.0f} s, as % of the "
            f"per-snapshot upper bound (ratio of the means over {p['n_missions']} missions per cell), mean over the "
            "line's fleets and schedules (none, a loss, a loss and an arrival); every mission starts deployed at the "
            "best placement found for its first users. Best K-means: the better of the periods "
            f"{', '.join(map(str, p['kmeans_periods']))} per cell. vs: cells where the policy serves more / fewer "
            "users than the row beyond the paired 95 % interval, of all." + created_note(results))
    return f"{md_table(head, body)}\n\n{note}"


@register("dynamic_targets", SOURCE, optional=True)
def dynamic_targets_table(path: Path) -> str:
    """The tracking targets, measured on the paper's grid (fleets 2-6)."""
    results = _load(path)
    plain = _policies(results)[0]
    summary = results["summary"]
    paper = min(c["grid_m"] for c in results["cells"])
    rows = []
    worst = []
    for name in TARGET_MOBILITY:
        for k in sorted({c["n_uavs"] for c in _cells(results, mobility=name, grid_m=paper)}):
            cells = [c for c in _cells(results, mobility=name, grid_m=paper) if c["n_uavs"] == k]
            if cells:
                worst.append((_mean(results, cells, plain, "pct_bound"), f"{name}/{k}"))
    if worst:
        low = min(worst)
        rows.append(["at least 97 % of the upper bound for pedestrian, group and road mobility at every fleet "
                     "size 2-6 (mean over schedules)",
                     f"lowest {low[0]:.1f} % ({low[1]}); {sum(v >= 97.0 for v, _ in worst)} of {len(worst)} at 97 %",
                     "met" if low[0] >= 97.0 else "missed"])
    names = list(dict.fromkeys(c["mobility"] for c in _cells(results, grid_m=paper)))
    both = {}  # mobility -> (cells above both beyond the interval, cells)
    for name in names:
        cells = _cells(results, mobility=name, grid_m=paper)
        ok = [summary[c["column"]]["rows"][plain]["vs_greedy"]["beyond"] == 1
              and summary[c["column"]]["rows"][plain]["vs_best_kmeans"]["beyond"] == 1 for c in cells]
        both[name] = (sum(ok), len(ok))
    rows.append(["above both the greedy re-planner and the best K-means period beyond the paired interval, "
                 "every mobility model (cells)", ", ".join(f"{n} {a}/{b}" for n, (a, b) in both.items()),
                 "met" if all(a == b for a, b in both.values()) else "missed"])
    fast = _cells(results, mobility="vehicle", grid_m=paper)
    if fast:
        rows.append(["users faster than the UAVs (vehicles at 5-15 m/s, UAVs at 10 m/s): the measured figure",
                     f"{_mean(results, fast, plain, 'pct_bound'):.1f} % of the upper bound (greedy re-planner "
                     f"{_mean(results, fast, 'greedy re-planner', 'pct_bound'):.1f} %)", "measured"])
    loss = [c for c in _cells(results, grid_m=paper) if c["schedule"] != "none"]
    rec = _mean(results, loss, plain, "recovery_loss")
    censored = sum(summary[c["column"]]["rows"][plain]["recovery_loss_censored"] for c in loss)
    rows.append(["after losing one UAV: back above 90 % of the new fleet's upper bound in at most 3 moves on "
                 "average", f"{rec:.2f} moves (mean over {len(loss)} cells; {censored} missions never back)",
                 "met" if rec is not None and rec <= 3.0 else "missed"])
    cells = _cells(results, grid_m=paper)
    fewer = sum(summary[c["column"]]["rows"][plain]["handoffs_per_user_min"]
                <= summary[c["column"]]["rows"]["greedy re-planner"]["handoffs_per_user_min"] for c in cells)
    rows.append(["handoffs: at most the greedy re-planner's (cells)",
                 f"{fewer} of {len(cells)}; {_mean(results, cells, plain, 'handoffs_per_user_min'):.3f} vs "
                 f"{_mean(results, cells, 'greedy re-planner', 'handoffs_per_user_min'):.3f} per user per minute",
                 "met" if fewer == len(cells) else "missed"])
    return md_table(["target", "measured", ""], rows)


@register("dynamic_cells", SOURCE, optional=True)
def dynamic_cells_table(path: Path) -> str:
    """Every cell: each row's % of the upper bound, the plain policy's paired difference to the
    greedy re-planner (users), handoffs and recovery."""
    results = _load(path)
    policies = _policies(results)
    plain = policies[0]
    first = results["summary"][results["cells"][0]["column"]]["rows"]
    baselines = [n for n in first if n not in policies]
    head = (["cell", *[f"`{p}`" for p in policies], *baselines, "mean served (bound)",
             f"`{plain}` - greedy (users)", "handoffs /user/min", "moves to 90 % (loss, arrival)"])
    body = []
    for c in results["cells"]:
        rows = results["summary"][c["column"]]["rows"]
        d = rows[plain]["vs_greedy"]
        body.append([c["column"], *[_fmt(rows[p]["pct_bound"], unit=" %") if p in rows else "-" for p in policies],
                     *[_fmt(rows[b]["pct_bound"], unit=" %") for b in baselines],
                     f"{rows[plain]['mean']:.1f} ({rows['upper bound']['mean']:.1f})",
                     f"{d['mean']:+.2f} ± {d['ci95']:.2f}" if d.get("ci95") is not None else f"{d['mean']:+.2f}",
                     f"{rows[plain]['handoffs_per_user_min']:.3f}",
                     f"{_fmt(rows[plain]['recovery_loss'])}, {_fmt(rows[plain]['recovery_arrival'])}"])
    return md_table(head, body)
