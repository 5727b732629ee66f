"""The scale benchmark: benchmark families x (grid, fleet) cells from the paper's 1 km square
with 2 UAVs to a 5 km square with 64.

A cell is one family's fixed test pool on a square of ``grid_cells`` cells per side (100 m
cells: 1 km to 5 km), flown by ``n_uavs`` UAVs under the paper's physics; ``heatmap_n`` and
the episode length follow the grid (:class:`~sb3_mun.config.MUNConfig`: 10 heatmap pixels and
3 moves per cell of side). A UD holds users at the paper's density: uniform in
:data:`SCALE_USERS_PER_KM2` times the area (75-125 per km^2, so about 2,500 on 5 km x 5 km),
drawn by the family's own generator over the whole area (:func:`sb3_mun.uds.pools.benchmark_pool`
with ``cfg``). Its column is ``<family>/<M>x<M>/<k>``. Cells are evaluated by
:func:`sb3_mun.evaluation.loop.evaluate` like the UD benchmark's, so every row has a mean with
its 95 % interval, % of best known and the paired difference to K-means on the same UDs.
:func:`scale_summary` condenses the results per (grid, fleet) and marks the cells a model
trained on (:func:`trained_cells`).
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence, Set, Tuple

import numpy as np

from sb3_mun.common.statistics import paired_difference
from sb3_mun.config import MUNConfig, fleet_sizes
from sb3_mun.evaluation.cells import Cell, check_physics
from sb3_mun.uds import BENCHMARK_FAMILIES, HELD_OUT_FAMILIES, benchmark_pool, stream_users_range

#: (cells per side, UAV counts) of the scale benchmark
SCALE_GRIDS: Tuple[Tuple[int, Tuple[int, ...]], ...] = (
    (10, (2, 3, 4, 5, 6, 8, 10)),
    (20, (12,)),
    (30, (24,)),
    (50, (64,)),
)
#: users per km^2 of a scale-benchmark UD: drawn uniformly from this closed range times the area
SCALE_USERS_PER_KM2 = (75, 125)
#: UDs per cell on the paper's grid, and on the larger grids
SCALE_N_UDS = {10: 25, 20: 25, 30: 25, 50: 25}
#: the families of the scale benchmark: two of the stream's (hot spots, and uniform users, where
#: K-means is strongest) and two held out from training
SCALE_FAMILIES = ("hotspots", "uniform", "spiral", "campus_blocks")
#: grids flown on fewer families than :data:`SCALE_FAMILIES` (cells per side -> families): 51 x 51
#: without spiral, since its baselines take about 35 s per UD
SCALE_GRID_FAMILIES: Dict[int, Tuple[str, ...]] = {50: ("hotspots", "uniform", "campus_blocks")}
#: fleets from which best known is the greedy placement refined by one complete descent of
#: the local search (below it: 20 descents, as the UD benchmark's)
ONE_DESCENT_FROM_UAVS = 12


def scale_restarts(cfg: MUNConfig) -> int:
    """Descents of the best-known local search on a scale cell: 20, or 1 (the descent from the
    greedy placement, run to its end) from :data:`ONE_DESCENT_FROM_UAVS` UAVs on (20 descents
    took 22 s per UD on 21 x 21 with 12 UAVs, one about 1 s).

    :param cfg: the cell's scenario
    """
    return 1 if cfg.n_uavs >= ONE_DESCENT_FROM_UAVS else 20


def scale_column(family: str, cfg: MUNConfig) -> str:
    """``("ring", 51 x 51 grid with 64 UAVs) -> "ring/51x51/64"``."""
    return f"{family}/{cfg.grid_m}x{cfg.grid_m}/{cfg.n_uavs}"


def scale_users_range(cfg: MUNConfig) -> Tuple[int, int]:
    """Users of a scale-benchmark UD on ``cfg``'s area: :data:`SCALE_USERS_PER_KM2` times it."""
    return stream_users_range(cfg, SCALE_USERS_PER_KM2)


def scale_pool(family: str, grid_cells: int, n_uds: int, split: str = "test", max_uavs: int = 1) -> List[np.ndarray]:
    """The fixed pool of one family on one grid (the same UDs for every fleet on it).

    :param family: a family of :data:`~sb3_mun.uds.registry.BENCHMARK_FAMILIES`
    :param grid_cells: cells per side
    :param n_uds: UDs (prefix-stable)
    :param split: ``"test"`` or ``"val"``
    :param max_uavs: the largest fleet flown on it (a UD has at least that many users)
    """
    cfg = MUNConfig(grid_cells=grid_cells)
    return benchmark_pool(family, n_uds, split=split, cfg=cfg, users_range=scale_users_range(cfg),
                          min_users=max_uavs)


def scale_cells(families: Sequence[str] = SCALE_FAMILIES,
                grids: Sequence[Tuple[int, Sequence[int]]] = SCALE_GRIDS,
                n_uds: Optional[Dict[int, int]] = None, split: str = "test",
                rb_model: str = "full_load", grid_families: Optional[Dict[int, Sequence[str]]] = None,
                physics: Optional[Dict[str, Any]] = None) -> List[Cell]:
    """The scale benchmark's cells: families outer, grids, then fleets.

    :param families: names of :data:`~sb3_mun.uds.registry.BENCHMARK_FAMILIES`
    :param grids: ``(cells per side, UAV counts)`` pairs
    :param grid_families: per cells per side, the only families flown on that grid (default
        :data:`SCALE_GRID_FAMILIES`; ``{}``: every family on every grid)
    :param n_uds: UDs per cell by cells per side (default :data:`SCALE_N_UDS`; 25 for a grid
        it does not name)
    :param split: ``"test"`` (the benchmark) or ``"val"``
    :param rb_model: ``"full_load"`` or ``"random"``
    :param physics: :data:`~sb3_mun.evaluation.cells.PHYSICS_FIELDS` overriding the paper's
    """
    physics = check_physics(physics)
    unknown = [f for f in families if f not in BENCHMARK_FAMILIES]
    if unknown or not families:
        raise ValueError(f"families={list(families)}: expected names from {BENCHMARK_FAMILIES}")
    n_uds = dict(SCALE_N_UDS if n_uds is None else n_uds)
    grid_families = SCALE_GRID_FAMILIES if grid_families is None else grid_families
    cells = []
    for family in families:
        for g, fleets in grids:
            if family not in grid_families.get(g, families):
                continue
            if not fleets:
                raise ValueError(f"grids: the {g}-cell grid has no UAV count")
            cfgs = [MUNConfig(grid_cells=int(g), n_uavs=int(k), rb_model=rb_model, **physics) for k in fleets]
            for cfg in cfgs:
                if cfg.n_uavs > cfg.grid_m ** 2:
                    raise ValueError(f"grids: {cfg.n_uavs} UAVs on a {cfg.grid_m}x{cfg.grid_m} grid: more UAVs "
                                     "than intersections")
            uds = scale_pool(family, g, int(n_uds.get(g, 25)), split, max_uavs=max(fleets))
            for cfg in cfgs:
                cells.append(Cell(scale_column(family, cfg), "scale", split, cfg, uds,
                                  ud_family=family, held_out=family in HELD_OUT_FAMILIES))
    return cells


def default_scale_cells(rb_model: str = "full_load") -> List[Tuple[str, Cell]]:
    """The cells of ``evaluate.py --scale`` with a file stem each (``scale_ring_51_64``) for
    ``results/baseline_placements/``.

    :param rb_model: ``"full_load"`` (the shipped models') or ``"random"``
    """
    return [(f"scale_{c.ud_family}_{c.cfg.grid_m}_{c.cfg.n_uavs}", c) for c in scale_cells(rb_model=rb_model)]


def trained_cells(run_config: Dict[str, Any], cells: Sequence[Cell]) -> Set[str]:
    """The columns of ``cells`` whose (grid, fleet) a teacher-guided run trained on.

    A run trains on the grids of its hyperparameters' ``grid_cells`` (default the paper's)
    with the fleets of :func:`sb3_mun.config.fleet_sizes` (as
    :meth:`sb3_mun.imitation.config.ImitationConfig.fleet_sizes`); the UDs of
    a cell are never training UDs (the benchmark's pools are not the stream's).

    :param run_config: the model's ``config.yaml`` content
    :param cells: the cells
    """
    hp = run_config.get("hyperparams") or {}
    grids = [int(g) for g in hp.get("grid_cells", [10])]
    per_km2 = [int(k) for k in hp.get("n_uavs", [])]
    out = set()
    for c in cells:
        if c.cfg.grid_cells in grids and c.cfg.n_uavs in fleet_sizes(per_km2, c.cfg.grid_cells, c.cfg.cell_m):
            out.add(c.column)
    return out


def scale_summary(results: Dict[str, Any], trained: Optional[Dict[str, Set[str]]] = None) -> Dict[str, Any]:
    """Each row of a scale evaluation per (grid, fleet): % of best known (mean over families),
    served users, % of greedy, and the paired difference to K-means per family (its UDs).

    :param results: :func:`sb3_mun.evaluation.loop.evaluate`'s results on :func:`scale_cells`
    :param trained: per row name, the columns it trained on (:func:`trained_cells`)
    """
    columns = results["columns"]
    rows = {r["name"]: r for r in results["rows"]}
    scenarios = list(dict.fromkeys((columns[c]["grid_m"], columns[c]["n_uavs"]) for c in columns))
    families = list(dict.fromkeys(columns[c]["ud_family"] for c in columns))
    kmeans, greedy = rows["K-means"]["cells"], rows["greedy"]["cells"]

    def per_ud(cell: Dict[str, Any]) -> np.ndarray:
        return np.asarray(cell.get("per_ud", [cell["mean"]]), dtype=float)

    out: Dict[str, Any] = {"scenarios": [f"{m}x{m}/{k}" for m, k in scenarios], "families": families, "rows": {}}
    for name, row in rows.items():
        cells = row["cells"]
        per_scenario = {}
        for m, k in scenarios:
            cols = [c for c in columns if (columns[c]["grid_m"], columns[c]["n_uavs"]) == (m, k)]
            diffs = {columns[c]["ud_family"]: paired_difference(per_ud(cells[c]), per_ud(kmeans[c])) for c in cols}
            per_scenario[f"{m}x{m}/{k}"] = {
                "pct_best_known": float(np.mean([cells[c]["pct_best_known"] for c in cols])),
                "pct_greedy": float(100.0 * np.mean([cells[c]["mean"] for c in cols])
                                    / np.mean([greedy[c]["mean"] for c in cols])),
                "mean_served": float(np.mean([cells[c]["mean"] for c in cols])),
                "families_beating_kmeans": [f for f, d in diffs.items() if d["beyond"] == 1],
                "families_below_kmeans": [f for f, d in diffs.items() if d["beyond"] == -1],
                "paired_diff_kmeans_per_family": diffs,
                "trained": bool(trained and any(c in trained.get(name, set()) for c in cols)),
            }
        out["rows"][name] = per_scenario
    return out


def format_scale(results: Dict[str, Any], rows: Optional[Sequence[str]] = None) -> str:
    """A plain-text table: (grid, fleet) x rows, % of best known (mean over families), with
    ``(t)`` on the scenarios a row trained on; then the families beating K-means beyond the
    paired 95 % interval.

    :param results: the scale benchmark's results (with ``results["summary"]`` from
        :func:`scale_summary`, or without: computed here)
    :param rows: row names to show (default all)
    """
    summary = results.get("summary") or scale_summary(results)
    names = list(rows) if rows is not None else [r["name"] for r in results["rows"]]
    n_fam = len(summary["families"])
    cw = max(12, *(len(n) + 2 for n in names))
    lines = [f"% of best known, mean over {n_fam} families ((t): (grid, fleet) trained on)",
             "grid/UAVs".ljust(14) + "".join(n.rjust(cw) for n in names)]
    for sc in summary["scenarios"]:
        cells = []
        for n in names:
            s = summary["rows"][n][sc]
            cells.append((f"{s['pct_best_known']:.1f}" + (" (t)" if s["trained"] else "")).rjust(cw))
        lines.append(sc.ljust(14) + "".join(cells))
    lines.append(f"families above K-means beyond the paired 95 % interval (of {n_fam})")
    for sc in summary["scenarios"]:
        lines.append(sc.ljust(14) + "".join(
            ("-" if n == "K-means" else str(len(summary["rows"][n][sc]["families_beating_kmeans"]))).rjust(cw)
            for n in names))
    return "\n".join(lines)
