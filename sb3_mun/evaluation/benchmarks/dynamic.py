"""The dynamic benchmark: policies and tracking baselines flown through missions of moving
users and a changing fleet (``python evaluate.py --dynamic``).

Protocol. A cell is a mobility model x a grid and initial fleet x a fleet schedule, with
:data:`N_MISSIONS` fixed missions (:func:`sb3_mun.evaluation.missions.make_mission`) of
:data:`N_MOVES` moves of 10 s (UAVs at 10 m/s over 100 m cells). Mission ``k`` of a cell
starts from test UD ``k`` of the ``hotspots`` benchmark pool of its grid (50-200 users on the
paper's grid, 75-125 per km² beyond it) and is seeded by its index, so the cells of one
mobility model and grid share their users and start intersections across fleets and
schedules. Schedules: ``none``; ``loss`` (UAV 0 lost before move ``N_MOVES // 3 + 1``);
``loss+arrival`` (that loss, then a UAV arriving at a random intersection before move
``2 * N_MOVES // 3 + 1``). Every mission starts with the fleet deployed at the best
placement found for its first users (the ``held`` row keeps it). Rows: the general policy (plain and ``+ sym``), the tracking
baselines of :mod:`sb3_mun.evaluation.tracking` and the per-snapshot upper bound. Per row and
cell: served users averaged over the mission (mean ± 95 % t-interval over missions), as % of
the upper bound (ratio of the means), the paired difference to the greedy re-planner and to
the best K-means period, handoffs per user per minute, and the mean moves to recover above
90 % of the bound after the loss and after the arrival (censored at the mission's end).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from sb3_mun.common.runner import Engine
from sb3_mun.common.statistics import paired_difference, summarize
from sb3_mun.config import MUNConfig
from sb3_mun.core.mobility import SPEED_CLASSES
from sb3_mun.evaluation.loading import ShippedModel
from sb3_mun.evaluation.missions import Mission, fly_missions, make_mission
from sb3_mun.evaluation.benchmarks.scale import scale_pool
from sb3_mun.evaluation.tracking import Scorer, SnapshotBounds, bound_served, fly_baseline, flight_metrics

#: results schema
SCHEMA = "sb3_mun.evaluation.dynamic_benchmark/1"
#: missions per cell
N_MISSIONS = 25
#: moves per mission (7.5 minutes at 10 s per move)
N_MOVES = 45
#: the benchmark's mobility: name -> (model, parameters)
DYNAMIC_MOBILITY: Dict[str, Tuple[str, Dict[str, Any]]] = {
    "static": ("static", {}),
    "pedestrian": ("random_waypoint", {"speed_mps": SPEED_CLASSES["pedestrian"]}),
    "vehicle": ("random_waypoint", {"speed_mps": SPEED_CLASSES["vehicle"]}),
    "gauss_markov": ("gauss_markov", {}),
    "group": ("group", {}),
    "road": ("road", {"speed_mps": SPEED_CLASSES["cyclist"]}),
}
#: fleet schedules
SCHEDULES = ("none", "loss", "loss+arrival")
#: (grid cells per side, initial fleets, mobility names) of the benchmark's grids
DYNAMIC_GRIDS: Tuple[Tuple[int, Tuple[int, ...], Tuple[str, ...]], ...] = (
    (10, (2, 3, 4, 5, 6), tuple(DYNAMIC_MOBILITY)),
    (20, (12,), ("pedestrian", "group", "road")),
)
#: the seed of the first validation mission of a cell (with ``split="val"``,
#: :func:`cell_missions`): beyond every benchmark mission's seed
#: (:data:`sb3_mun.cli.evaluate_checks.MAX_MISSIONS` missions at most)
VALIDATION_FIRST_SEED = 1_000_000
#: K-means re-placement periods tried (moves)
KMEANS_PERIODS = (5, 15)
#: rows of the tracking baselines, in order
BASELINE_ROWS = ("greedy re-planner", "best response") + tuple(f"K-means every {k}" for k in KMEANS_PERIODS) + (
    "held", "upper bound")


@dataclass
class DynamicCell:
    """One cell: ``column`` ``<mobility>/<grid>x<grid>/<I0>/<schedule>``.

    :param mobility: a name of :data:`DYNAMIC_MOBILITY`
    :param cfg: the scenario (grid, initial fleet)
    :param schedule: a name of :data:`SCHEDULES`
    :param n_missions: missions
    :param n_moves: moves per mission
    """

    mobility: str
    cfg: MUNConfig
    schedule: str
    n_missions: int = N_MISSIONS
    n_moves: int = N_MOVES

    @property
    def column(self) -> str:
        return f"{self.mobility}/{self.cfg.grid_m}x{self.cfg.grid_m}/{self.cfg.n_uavs}/{self.schedule}"


def schedule_events(schedule: str, n_moves: int) -> List[Tuple[int, str, Any]]:
    """The fleet events of a schedule.

    :param schedule: a name of :data:`SCHEDULES`
    :param n_moves: moves per mission
    """
    if schedule not in SCHEDULES:
        raise ValueError(f"schedule={schedule!r}: expected one of {SCHEDULES}")
    loss = (n_moves // 3 + 1, "lose", 0)
    arrival = (2 * n_moves // 3 + 1, "arrive", None)
    return {"none": [], "loss": [loss], "loss+arrival": [loss, arrival]}[schedule]


def dynamic_cells(grids=DYNAMIC_GRIDS, schedules: Sequence[str] = SCHEDULES, n_missions: int = N_MISSIONS,
                  n_moves: int = N_MOVES, mobility: Optional[Sequence[str]] = None) -> List[DynamicCell]:
    """The benchmark's cells: grids, then mobility, then fleets, then schedules.

    :param grids: ``(grid cells, fleets, mobility names)`` per grid
    :param schedules: fleet schedules
    :param n_missions: missions per cell
    :param n_moves: moves per mission
    :param mobility: only these mobility names (default: each grid's)
    """
    unknown = [m for m in (mobility or []) if m not in DYNAMIC_MOBILITY]
    if unknown:
        raise ValueError(f"mobility={list(mobility)}: expected names from {list(DYNAMIC_MOBILITY)}")
    if not (isinstance(n_missions, int) and n_missions >= 2):
        raise ValueError(f"n_missions={n_missions!r}: must be an int >= 2 (the interval needs two)")
    if not (isinstance(n_moves, int) and n_moves >= 3):
        raise ValueError(f"n_moves={n_moves!r}: must be an int >= 3")
    cells = []
    for grid_cells, fleets, names in grids:
        for name in names:
            if mobility is not None and name not in mobility:
                continue
            for n_uavs in fleets:
                cfg = MUNConfig(grid_cells=grid_cells, n_uavs=n_uavs, observation="local")
                cells.extend(DynamicCell(name, cfg, s, n_missions, n_moves) for s in schedules)
    return cells


def cell_missions(cell: DynamicCell, bounds: Optional[SnapshotBounds] = None, split: str = "test",
                  first_seed: int = 0) -> List[Mission]:
    """The cell's missions (see the module docs): the fleet starts deployed
    (:attr:`~sb3_mun.evaluation.missions.Mission.deployed`), at the best placement found for the
    mission's first users.

    :param cell: the cell
    :param bounds: the cell's :class:`~sb3_mun.evaluation.tracking.SnapshotBounds` (shares the
        start placements with the upper bound)
    :param split: the split of the UDs (``"test"``: the benchmark's; ``"val"``: missions for
        choosing a controller, :data:`VALIDATION_FIRST_SEED` with it)
    :param first_seed: mission ``k`` is seeded by ``first_seed + k``
    """
    grid_cells = cell.cfg.grid_cells
    # the same UDs for every fleet on a grid: enough users for its largest fleet
    max_uavs = max([cell.cfg.n_uavs] + [f for g, fleets, _ in DYNAMIC_GRIDS if g == grid_cells for f in fleets])
    uds = scale_pool("hotspots", grid_cells, cell.n_missions, split=split, max_uavs=max_uavs + 1)
    model, params = DYNAMIC_MOBILITY[cell.mobility]
    events = schedule_events(cell.schedule, cell.n_moves)
    bounds = bounds if bounds is not None else SnapshotBounds(cell.cfg)
    missions = [make_mission(cell.cfg, users, model, cell.n_moves, seed=first_seed + k, events=events,
                             mobility_params=params) for k, users in enumerate(uds)]
    for m in missions:
        m.start_positions = bounds(m.users_per_move[0], cell.cfg.n_uavs)[1].copy()
        m.deployed = True
    return missions


def run_cell(cell: DynamicCell, policies: Sequence[Tuple[str, Any]],
             bounds: Optional[SnapshotBounds] = None) -> Dict[str, Any]:
    """Fly every policy and baseline through one cell's missions; per row the per-mission
    metrics.

    :param cell: the cell
    :param policies: ``(row name, policy)`` pairs (SB3 models or wrappers with ``predict``)
    :param bounds: snapshot bounds of the cell's grid, shared with other cells (default: new)
    """
    from threadpoolctl import threadpool_limits

    t0 = time.perf_counter()
    scorer = Scorer(cell.cfg)
    bounds = bounds if bounds is not None else SnapshotBounds(cell.cfg)
    missions = cell_missions(cell, bounds)
    flights: Dict[str, List[Any]] = {}
    timings = {}
    for name, policy in policies:
        t = time.perf_counter()
        flights[name] = fly_missions(policy, cell.cfg, missions)
        timings[name] = round(time.perf_counter() - t, 3)
    with threadpool_limits(1):  # K-means on ~100 points: OpenMP threads only cost here
        for name in BASELINE_ROWS:
            t = time.perf_counter()
            if name.startswith("K-means every "):
                period = int(name.rsplit(" ", 1)[1])
                flights[name] = [fly_baseline("kmeans", m, cell.cfg, scorer, bounds, period=period) for m in missions]
            else:
                kind = {"greedy re-planner": "greedy", "best response": "best_response", "held": "held",
                        "upper bound": "bound"}[name]
                flights[name] = [fly_baseline(kind, m, cell.cfg, scorer, bounds) for m in missions]
            timings[name] = round(time.perf_counter() - t, 3)
    rows = {}
    for name, episodes in flights.items():
        per = [flight_metrics(m, e, bound_served(m, e, bounds)) for m, e in zip(missions, episodes)]
        rows[name] = {"mean_served": [p["mean_served"] for p in per], "mean_bound": [p["mean_bound"] for p in per],
                      "handoffs_per_user_min": [p["handoffs_per_user_min"] for p in per],
                      "recovery": [p["recovery"] for p in per],
                      "served_by_move": served_by_move(episodes, cell.n_moves)}
    return {"column": cell.column, "mobility": cell.mobility, "grid_m": cell.cfg.grid_m,
            "n_uavs": cell.cfg.n_uavs, "schedule": cell.schedule, "n_missions": cell.n_missions,
            "n_moves": cell.n_moves, "rows": rows, "timings": timings,
            "total_s": round(time.perf_counter() - t0, 3)}


def served_by_move(episodes: Sequence[Any], n_moves: int) -> List[float]:
    """Served users after every move (index 0: the start), mean over the flights; a flight
    that ended early (its whole fleet lost) serves nobody after its end.

    :param episodes: the flights (``served_total`` each)
    :param n_moves: moves of the missions
    """
    out = np.zeros((len(episodes), n_moves + 1))
    for k, e in enumerate(episodes):
        out[k, :len(e.served_total)] = e.served_total[:n_moves + 1]
    return [round(float(v), 3) for v in out.mean(axis=0)] if episodes else []


def _policies(shipped: Tuple[Sequence[Tuple[str, ShippedModel]], Sequence[str]]):
    """A worker's policies: each model loaded once per worker process (one torch thread),
    ``"<name> (network)"`` beside a model with a refinement phase and ``"<name> + sym"``
    beside those to symmetrize."""
    import torch

    from sb3_mun.common.memory import retain_freed_memory
    from sb3_mun.evaluation.controller import NetworkAlone, refinement_of
    from sb3_mun.evaluation.loop import NETWORK_SUFFIX
    from sb3_mun.policies.symmetry import SymmetrizedPolicy

    models, symmetrize = shipped
    torch.set_num_threads(1)
    retain_freed_memory()
    policies = []
    for name, file in models:
        model = file.load()
        policies.append((name, model))
        if refinement_of(model) is not None:
            policies.append((name + NETWORK_SUFFIX, NetworkAlone(model)))
        if name in symmetrize:
            policies.append((f"{name} + sym", SymmetrizedPolicy(model)))
    return policies


def _run_group(policies, task: Tuple[Sequence[DynamicCell], int]) -> List[Dict[str, Any]]:
    """The cells of one mobility and grid (they share their snapshots' bounds)."""
    cells, verbose = task
    out = []
    bounds: Dict[int, SnapshotBounds] = {}
    for cell in cells:
        grid_bounds = bounds.setdefault(cell.cfg.grid_cells, SnapshotBounds(cell.cfg))
        # "+ sym" only on the paper's grid: eight forward passes per decision
        use = [(n, p) for n, p in policies if not n.endswith(" + sym") or cell.cfg.grid_cells == 10]
        out.append(run_cell(cell, use, grid_bounds))
        if verbose:
            print(f"  {cell.column}: {out[-1]['total_s']:.1f} s", flush=True)
    return out


def dynamic_evaluate(models: Sequence[Tuple[str, str]], cells: Sequence[DynamicCell],
                     symmetrize: Sequence[str] = (), n_jobs: int = 1, ray_address: Optional[str] = None,
                     verbose: int = 0) -> Dict[str, Any]:
    """Run the benchmark's cells over ``n_jobs`` processes or a Ray cluster; the results dict.

    :param models: ``(row name, model path)`` pairs
    :param cells: the cells (:func:`dynamic_cells`)
    :param symmetrize: names of the models also flown ``+ sym`` (on the paper's grid)
    :param n_jobs: processes (cells shared out by their expected cost)
    :param ray_address: a Ray cluster's address instead (:class:`sb3_mun.common.runner.Engine`)
    :param verbose: 1: one line per cell
    """
    t0 = time.perf_counter()
    # cells of one mobility and grid share their missions' snapshots: one task each group
    groups: Dict[Tuple[str, int], List[int]] = {}
    for i, c in enumerate(cells):
        groups.setdefault((c.mobility, c.cfg.grid_cells), []).append(i)
    members = list(groups.values())
    cost = [sum(cells[i].cfg.n_uavs * cells[i].cfg.grid_m ** 2 for i in idx) for idx in members]
    shipped = ([(name, ShippedModel.of(path)) for name, path in models], list(symmetrize))
    parts = Engine(n_jobs, ray_address).map(_run_group, [([cells[i] for i in idx], verbose) for idx in members],
                                            shared=shipped, setup=_policies, costs=cost,
                                            progress=verbose > 0 and ray_address is not None, desc="cell groups")
    outcomes: List[Any] = [None] * len(cells)
    for idx, part in zip(members, parts):
        for i, r in zip(idx, part):
            outcomes[i] = r
    results = {"schema": SCHEMA, "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "protocol": {"n_missions": cells[0].n_missions if cells else N_MISSIONS,
                         "n_moves": cells[0].n_moves if cells else N_MOVES, "move_s": 10.0,
                         "mobility": {k: [m, {p: list(v) if isinstance(v, tuple) else v for p, v in prm.items()}]
                                      for k, (m, prm) in DYNAMIC_MOBILITY.items()},
                         "schedules": {s: schedule_events(s, cells[0].n_moves if cells else N_MOVES)
                                       for s in SCHEDULES},
                         "kmeans_periods": list(KMEANS_PERIODS), "bound": "best placement found per snapshot, teleported",
                         "recovery_fraction": 0.9, "models": [n for n, _ in models],
                         "symmetrize": list(symmetrize)},
            "cells": outcomes, "total_s": round(time.perf_counter() - t0, 3)}
    results["summary"] = dynamic_summary(results)
    return results


def rounded(value: Any, digits: int = 4) -> Any:
    """``value`` (nested lists and dicts) with every float rounded to ``digits`` decimals, for a
    compact results file."""
    if isinstance(value, float):
        return round(value, digits)
    if isinstance(value, (list, tuple)):
        return [rounded(v, digits) for v in value]
    if isinstance(value, dict):
        return {k: rounded(v, digits) for k, v in value.items()}
    return value


def recovery_mean(entries: Sequence[Sequence[Tuple[int, Optional[int]]]], index: int, n_moves: int):
    """Mean moves to recover after the ``index``-th event of each mission (censored at the end),
    and how many missions never recovered.

    :param entries: per mission, its ``(event move, moves to recover or None)`` pairs
        (:func:`sb3_mun.evaluation.tracking.recovery_moves`)
    :param index: which event of each mission
    :param n_moves: moves per mission
    :return: ``(mean moves or None without such an event, missions censored)``
    """
    values, censored = [], 0
    for rec in entries:
        if len(rec) <= index:
            continue
        m, d = rec[index]
        if d is None:
            censored += 1
            d = n_moves + 1 - m
        values.append(d)
    return (float(np.mean(values)) if values else None), censored


def dynamic_summary(results: Dict[str, Any]) -> Dict[str, Any]:
    """Per cell and row: served (mean ± CI), % of the upper bound, paired differences to the
    greedy re-planner and the best K-means period, handoffs, recovery after each event."""
    out = {}
    for cell in results["cells"]:
        rows = cell["rows"]
        bound = np.asarray(rows["upper bound"]["mean_served"])
        kmeans_names = [n for n in rows if n.startswith("K-means every ")]
        best_kmeans = max(kmeans_names, key=lambda n: np.mean(rows[n]["mean_served"]))
        summary = {}
        for name, row in rows.items():
            served = np.asarray(row["mean_served"])
            s = summarize(served)
            loss = recovery_mean(row["recovery"], 0, cell["n_moves"])
            arrival = recovery_mean(row["recovery"], 1, cell["n_moves"])
            summary[name] = {
                "mean": s["mean"], "ci95": s["ci95"],
                "pct_bound": 100.0 * float(served.mean()) / float(bound.mean()) if bound.mean() > 0 else 100.0,
                "vs_greedy": paired_difference(served, np.asarray(rows["greedy re-planner"]["mean_served"])),
                "vs_best_kmeans": paired_difference(served, np.asarray(rows[best_kmeans]["mean_served"])),
                "handoffs_per_user_min": float(np.mean(row["handoffs_per_user_min"])),
                "recovery_loss": loss[0], "recovery_loss_censored": loss[1],
                "recovery_arrival": arrival[0], "recovery_arrival_censored": arrival[1],
            }
        out[cell["column"]] = {"best_kmeans": best_kmeans, "rows": summary}
    return out


def format_dynamic(results: Dict[str, Any], rows: Optional[Sequence[str]] = None) -> str:
    """A plain-text table: cells x rows, % of the upper bound."""
    summary = dynamic_summary(results)
    names = list(rows) if rows is not None else list(results["cells"][0]["rows"]) if results["cells"] else []
    width = max([24] + [len(c) + 2 for c in summary])
    cw = max([10] + [len(n) + 2 for n in names])
    lines = ["% of the per-snapshot upper bound, served users averaged over the mission",
             "".ljust(width) + "".join(n.rjust(cw) for n in names)]
    for column, cell in summary.items():
        lines.append(column.ljust(width) + "".join(
            (f"{cell['rows'][n]['pct_bound']:.1f}" if n in cell["rows"] else "-").rjust(cw) for n in names))
    return "\n".join(lines)


def mission_gif_of(model_path: str, path, mobility: str = "pedestrian", n_uavs: int = 4,
                   schedule: str = "loss+arrival", mission_index: int = 0, name: str = "general"):
    """The GIF of one benchmark mission flown by a model (:func:`sb3_mun.evaluation.reports.figures.mission_gif`).

    :param model_path: the model's ``.zip``
    :param path: destination ``.gif``
    :param mobility: the cell's mobility
    :param n_uavs: its initial fleet (on the paper's grid)
    :param schedule: its fleet schedule
    :param mission_index: which of its missions
    :param name: the model's name in the title
    """
    from sb3_mun.evaluation.reports.figures import mission_gif
    from sb3_mun.evaluation.loading import load_dqn

    cell = next(c for c in dynamic_cells(mobility=[mobility], n_missions=max(N_MISSIONS, mission_index + 1))
                if c.cfg.n_uavs == n_uavs and c.schedule == schedule)
    bounds = SnapshotBounds(cell.cfg)
    mission = cell_missions(cell, bounds)[mission_index]
    episode = fly_missions(load_dqn(model_path), cell.cfg, [mission])[0]
    return mission_gif(cell.cfg, mission, episode, path, title=f"{name}: {cell.column}, mission {mission_index}",
                       bound=bound_served(mission, episode, bounds))
