"""The shipped controller (the general network, then best response) against the centralised
greedy planner: its targets on every benchmark, measured, with the network alone
(``general (network)``) and best response alone beside it."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List

import numpy as np

from sb3_mun.evaluation.tables.markdown import created_note, md_table, read_csv, read_json
from sb3_mun.evaluation.tables.registry import register

#: the controller's row, and the network's
CONTROLLER, NETWORK = "general", "general (network)"


def _rows(results: Dict[str, Any]) -> Dict[str, Dict[str, Any]]:
    return {r["name"]: r for r in results["rows"]}


def _verdict(ok: bool) -> str:
    return "met" if ok else "missed"


def _pct_greedy(rows: Dict[str, Dict[str, Any]], name: str, columns: List[str]) -> float:
    return 100.0 * float(np.mean([rows[name]["cells"][c]["mean"] for c in columns])) / float(
        np.mean([rows["greedy"]["cells"][c]["mean"] for c in columns]))


def _beyond(rows: Dict[str, Dict[str, Any]], a: str, b: str, column: str) -> int:
    from sb3_mun.common.statistics import paired_difference

    return paired_difference(rows[a]["cells"][column]["per_ud"], rows[b]["cells"][column]["per_ud"])["beyond"]


def scale_rows(results: Dict[str, Any]) -> List[List[str]]:
    """The scale benchmark's targets: every cell at least 99 % of greedy (the controller), at
    least 95 % (the network alone), at least greedy on the paper's grid at every count, and more
    than best response alone and K-means beyond the paired interval on every family."""
    rows = _rows(results)
    if NETWORK not in rows:
        return []
    columns = results["columns"]
    scen: Dict[str, List[str]] = {}
    for c, v in columns.items():
        scen.setdefault(f"{v['grid_m']}x{v['grid_m']}/{v['n_uavs']}", []).append(c)
    ctrl = {s: _pct_greedy(rows, CONTROLLER, cols) for s, cols in scen.items()}
    net = {s: _pct_greedy(rows, NETWORK, cols) for s, cols in scen.items()}
    worst = min(ctrl, key=ctrl.get)
    body = [["scale benchmark, every (grid, fleet): the controller at least 99 % of greedy",
             f"{min(ctrl.values()):.1f}-{max(ctrl.values()):.1f} % (lowest {worst}); below 99 %: "
             + (", ".join(f"{s} {v:.1f} %" for s, v in ctrl.items() if v < 99.0) or "none"),
             _verdict(min(ctrl.values()) >= 99.0)]]
    worst_n = min(net, key=net.get)
    body.append(["scale benchmark, every (grid, fleet): the network alone at least 95 % of greedy",
                 f"{min(net.values()):.1f}-{max(net.values()):.1f} % (lowest {worst_n})",
                 _verdict(min(net.values()) >= 95.0)])
    paper = [s for s in scen if s.startswith("11x11/")]
    below = [s for s in paper if ctrl[s] < 100.0]
    body.append(["scale benchmark, paper's grid, 2-10 UAVs: at least greedy at every count",
                 ", ".join(f"{s.split('/')[1]}: {ctrl[s]:.1f} %" for s in paper), _verdict(not below)])
    for other in ("best response", "K-means"):
        if other not in rows:
            continue
        lost = [c for c in columns if _beyond(rows, CONTROLLER, other, c) != 1]
        body.append([f"scale benchmark, every cell: more than {other} beyond the paired 95 % interval",
                     f"{len(columns) - len(lost)} of {len(columns)} cells"
                     + (f" (not: {', '.join(lost)})" if lost else ""), _verdict(not lost)])
    return body


def ud_rows(results: Dict[str, Any]) -> List[List[str]]:
    """The UD benchmark's target: at least 98 % of best known at every UAV count."""
    from sb3_mun.evaluation.benchmarks.ud import benchmark_summary

    summary = benchmark_summary(results)["rows"]
    if NETWORK not in summary:
        return []
    body = []
    for name in (CONTROLLER, NETWORK, "best response"):
        if name not in summary:
            continue
        per = summary[name]["pct_best_known_per_n_uavs"]
        text = ", ".join(f"{k}: {v:.1f} %" for k, v in per.items())
        if name == CONTROLLER:
            body.append(["UD benchmark, paper's grid: at least 98 % of best known at every UAV count (2-6)",
                         text, _verdict(min(per.values()) >= 98.0)])
        else:
            body.append([f"(beside it: `{name}`)", text, ""])
    return body


def table2_rows(results: Dict[str, Any]) -> List[List[str]]:
    """Table II's test columns: the controller not below the network alone (the general
    policy without its refinement) beyond the paired interval."""
    from sb3_mun.common.statistics import paired_difference

    rows = _rows(results)
    if NETWORK not in rows:
        return []
    body = []
    for col in ("teS1", "teS2", "teS3"):
        a, b = rows[CONTROLLER]["cells"][col], rows[NETWORK]["cells"][col]
        d = paired_difference(a["per_ud"], b["per_ud"])
        body.append([f"Table II {col}: not below the network alone (paired 95 % interval)",
                     f"{a['mean']:.2f} vs {b['mean']:.2f} ({d['mean']:+.2f} ± {d['ci95']:.2f})",
                     _verdict(d["beyond"] != -1)])
    return body


def channel_rows(data: Dict[str, Any]) -> List[List[str]]:
    """The channel benchmark's target: at least 97 % of greedy under every channel row."""
    summary = data["summary"]["rows"]
    pct = {s["label"]: s["pct_greedy"][CONTROLLER] for s in summary.values() if NETWORK in s["pct_greedy"]}
    if not pct:
        return []
    low = [f"{k} {v:.1f} %" for k, v in pct.items() if v < 97.0]
    return [["channel benchmark: at least 97 % of greedy under every channel",
             f"{min(pct.values()):.1f}-{max(pct.values()):.1f} %" + (f"; below: {', '.join(low)}" if low else ""),
             _verdict(not low)]]


def dynamic_rows(results: Dict[str, Any]) -> List[List[str]]:
    """The dynamic benchmark's targets: at least 97 % of the per-move bound in every cell,
    above the greedy re-planner in every cell, back to 90 % of the bound within 2 moves of a
    loss or an arrival."""
    from sb3_mun.evaluation.benchmarks.dynamic import dynamic_summary

    summary = dynamic_summary(results)
    cells = [c for c in summary.values() if NETWORK in c["rows"]]
    if not cells:
        return []
    pct = [c["rows"][CONTROLLER]["pct_bound"] for c in cells]
    above = sum(c["rows"][CONTROLLER]["vs_greedy"]["mean"] > 0 for c in cells)
    rec = [c["rows"][CONTROLLER][k] for c in cells for k in ("recovery_loss", "recovery_arrival")
           if c["rows"][CONTROLLER][k] is not None]
    body = [["dynamic benchmark: at least 97 % of the per-move bound in every cell",
             f"{min(pct):.1f}-{max(pct):.1f} %; {sum(p >= 97.0 for p in pct)} of {len(cells)} cells at 97 % or more",
             _verdict(min(pct) >= 97.0)],
            ["dynamic benchmark: above the greedy re-planner in every cell",
             f"{above} of {len(cells)} cells", _verdict(above == len(cells))]]
    if rec:
        body.append(["dynamic benchmark: back to 90 % of the bound within 2 moves of a loss or an arrival",
                     f"{float(np.mean(rec)):.2f} moves on average, at most {max(rec):.2f} (mean per cell)",
                     _verdict(max(rec) <= 2.0)])
    return body


@register("finishing_targets", "results/scale_benchmark.json", "results/ud_benchmark.json", "results/table2.json",
          "results/channel_benchmark.json", "results/dynamic_benchmark.json", optional=True)
def finishing_targets_table(scale: Path, bench: Path, table2: Path, channels: Path, dynamic: Path) -> str:
    """Every target of the controller, measured on the committed results files."""
    scale_res = read_json(scale)
    body = scale_rows(scale_res) + ud_rows(read_json(bench)) + table2_rows(read_json(table2))
    body += channel_rows(read_json(channels)) + dynamic_rows(read_json(dynamic))
    note = ("`general`: the shipped controller (`models/general/controller.yaml`: the network, then best response); "
            "`general (network)`: its network alone (`refine=False`). A benchmark whose results file has no "
            "network-alone row (results made before the controller) has no line.")
    return f"{md_table(['target', 'measured', ''], body)}\n\n{note}{created_note(scale_res)}"


@register("controller_selection", "results/controller_selection.csv")
def controller_selection(path: Path) -> str:
    """The refinement's variants on the scale benchmark's validation UDs
    (``scripts/controller_selection.py``): served users after the last move as % of greedy's
    per cell, the network alone beside them, and the seconds per UD of each."""
    rows = read_csv(path)
    variants = [k[:-len(" pct_greedy")] for k in rows[0] if k.endswith(" pct_greedy")]
    head = ["cell (validation UDs)", "network alone"] + [f"`{v}`" for v in variants]
    body = [[r["cell"], f"{float(r['network_pct_greedy']):.1f} %"]
            + [f"{float(r[f'{v} pct_greedy']):.1f} % ({float(r[f'{v} s_per_ud']):.2f} s)" for v in variants]
            for r in rows]
    return md_table(head, body)
