"""The city benchmark: the fleet over real city districts, every link's gain from a ray-traced
radio map (``MUNConfig(channel="radio_map")``, :mod:`sb3_mun.core.radio_map`), users in streets.

A cell is one committed table (a scene of :data:`CITY_SCENES` at an altitude of
:data:`CITY_ALTITUDES_M`) and one family of :data:`CITY_FAMILIES`: the family's fixed test UDs
drawn over the scene's square (50-200 users per km^2, :func:`sb3_mun.uds.pools.benchmark_pool`
with the cell's scenario), every user moved into a street (:mod:`sb3_mun.uds.streets`), flown
by a fleet sized to the area (:func:`city_fleet`). :func:`sb3_mun.evaluation.loop.evaluate`
places K-means, greedy and best known under the ray-traced channel (the placement code follows
``MUNConfig.channel``) and rolls the models out under it (plain and ``+ sym``). Beside them,
:func:`formula_rows` scores the channel-blind planner: greedy placed under the paper's formula
channel (the same UDs), as the formula scores it and as the ray tracer does.
:func:`city_summary` condenses each cell in the targets' terms: every row as % of greedy, each
model's paired difference to K-means.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from sb3_mun.common.statistics import paired_difference, t_interval
from sb3_mun.config import MUNConfig
from sb3_mun.core.radio_map import available_tables, meta_of
from sb3_mun.evaluation.cells import Cell
from sb3_mun.uds import benchmark_pool

#: ``results/city_benchmark.json``'s schema
SCHEMA = "sb3_mun.evaluation.benchmarks.cities/1"
#: the city scenes (Sionna RT's), in the tables' order
CITY_SCENES = ("munich", "etoile", "florence", "san_francisco")
#: UAV altitudes of the committed tables (m): the paper's, and the usual legal ceiling for drones
CITY_ALTITUDES_M = (350.0, 120.0)
#: the families: hot spots and uniform users of the broad stream, in streets
CITY_FAMILIES = ("hotspots", "uniform")
#: UDs per cell (the first of each family's fixed test pool over the scene)
CITY_N_UDS = 15
#: UAVs per km^2 of the scene's square (at least 2)
UAVS_PER_KM2 = 5.0
#: the target: a model's served users at least this % of greedy's under the ray-traced channel
TARGET_PCT_GREEDY = 97.0


def city_fleet(cfg: MUNConfig) -> int:
    """The fleet of a scene's square: :data:`UAVS_PER_KM2` per km^2, rounded, at least 2.

    :param cfg: the scene's scenario
    """
    return max(2, int(round(UAVS_PER_KM2 * cfg.area_km2)))


def city_column(scene: str, altitude_m: float, family: str) -> str:
    """``munich/350m/hotspots``."""
    return f"{scene}/{altitude_m:g}m/{family}"


def scene_cfg(scene: str, altitude_m: float, rb_model: str = "full_load", **fields: Any) -> MUNConfig:
    """The scenario of a committed table: its grid, the altitude, the ray-traced channel, its fleet.

    :param scene: a scene with a committed table at ``altitude_m``
    :param altitude_m: UAV altitude (m)
    :param rb_model: ``"full_load"`` or ``"random"``
    :param fields: more MUNConfig fields
    """
    meta = meta_of(scene, altitude_m)
    cfg = MUNConfig(grid_cells=int(meta["grid_cells"]), cell_m=float(meta["cell_m"]), altitude_m=float(altitude_m),
                    channel="radio_map", radio_map=scene, rb_model=rb_model, **fields)
    return cfg if "n_uavs" in fields else dataclasses.replace(cfg, n_uavs=city_fleet(cfg))


def city_scenes() -> Tuple[str, ...]:
    """The scenes of :data:`CITY_SCENES` with a committed table at every altitude."""
    tables = set(available_tables())
    return tuple(s for s in CITY_SCENES if all(f"{s}_{a:g}m" in tables for a in CITY_ALTITUDES_M))


def city_cells(scenes: Optional[Sequence[str]] = None, altitudes_m: Sequence[float] = CITY_ALTITUDES_M,
               families: Sequence[str] = CITY_FAMILIES, n_uds: int = CITY_N_UDS,
               rb_model: str = "full_load", users: str = "streets") -> List[Cell]:
    """The benchmark's cells, scenes outer, altitudes, then families.

    :param scenes: scenes (default :func:`city_scenes`)
    :param altitudes_m: UAV altitudes (m), each with a committed table
    :param families: UD families
    :param n_uds: UDs per cell
    :param rb_model: ``"full_load"`` or ``"random"``
    :param users: ``"streets"`` or ``"anywhere"`` (``MUNConfig.radio_map_users``)
    :raises ValueError: an unknown scene, an altitude without a table, a bad family or count
    """
    scenes = list(city_scenes() if scenes is None else scenes)
    unknown = [s for s in scenes if s not in CITY_SCENES]
    if unknown or not scenes:
        raise ValueError(f"scenes={scenes}: expected names from {CITY_SCENES} (with committed tables: "
                         f"{city_scenes()})")
    if not (isinstance(n_uds, (int, np.integer)) and n_uds >= 2):
        raise ValueError(f"n_uds={n_uds!r}: at least 2 UDs per cell (a paired interval)")
    cells = []
    for scene in scenes:
        for alt in altitudes_m:
            cfg = scene_cfg(scene, float(alt), rb_model, radio_map_users=users)
            for family in families:
                uds = benchmark_pool(family, int(n_uds), cfg=cfg, min_users=cfg.n_uavs)
                cells.append(Cell(city_column(scene, float(alt), family), "city", "test",
                                  dataclasses.replace(cfg, ud_family=family), uds, ud_family=family, held_out=False))
    return cells


def default_city_cells(rb_model: str = "full_load") -> List[Tuple[str, Cell]]:
    """``evaluate.py --cities``' cells with a file stem for ``results/baseline_placements/``
    (``city_munich_350m_hotspots``)."""
    return [(f"city_{c.column.replace('/', '_')}", c) for c in city_cells(rb_model=rb_model)]


def formula_rows(cell: Cell, seed: int = 0) -> Dict[str, List[int]]:
    """The channel-blind planner on a cell's UDs: greedy placed under the paper's channel.

    :param cell: a city cell
    :param seed: the greedy placement's seed
    :return: per UD ``greedy (formula), formula-scored`` (served users as the formula counts
        them) and ``greedy (formula)`` (the same placement scored under the ray-traced map)
    """
    from sb3_mun.placements.baselines import greedy_positions, placement_served

    formula = dataclasses.replace(cell.cfg, channel="paper", radio_map=None)
    scored, real = [], []
    for users in cell.uds:
        pos = greedy_positions(users, formula, seed)
        scored.append(int(placement_served(users, pos, formula)))
        real.append(int(placement_served(users, pos, cell.cfg)))
    return {"greedy (formula), formula-scored": scored, "greedy (formula)": real}


def city_evaluate(models, cells: Sequence[Cell], seed: int = 0, symmetrize: bool = True, cache=None,
                  budget_s: float = 5.0, n_jobs: int = 1, verbose: int = 0) -> Dict[str, Any]:
    """Every model on every city cell, against the baselines placed under the ray-traced channel.

    :param models: loaded models (:func:`sb3_mun.evaluation.loading.load_models`; ``observation="local"``)
    :param cells: :func:`city_cells`
    :param seed: seed of the models' random start positions
    :param symmetrize: also the ``+ sym`` rows
    :param cache: baseline cache (:class:`sb3_mun.placements.cache.BaselineCache`; ``None``: none)
    :param budget_s: wall-time cap of the best-known local search per UD (s; 20 descents)
    :param n_jobs: processes sharing the cells out
    :param verbose: 1: a line per cell
    :return: ``schema``, ``created``, ``protocol``, ``results`` (:func:`~sb3_mun.evaluation.loop.evaluate`'s),
        ``formula`` (column -> :func:`formula_rows`), ``scenes`` (each table's provenance),
        ``summary`` (:func:`city_summary`)
    """
    from sb3_mun.evaluation.loop import evaluate

    t0 = time.perf_counter()
    results, _ = evaluate(models, cells, seed=seed, kmeans_start=False, symmetrize=symmetrize, cache=cache,
                          budget_s=budget_s, n_jobs=n_jobs, verbose=verbose)
    formula = {c.column: formula_rows(c) for c in cells}
    scenes = {}
    for c in cells:
        meta = meta_of(c.cfg.radio_map, c.cfg.altitude_m)
        scenes[f"{c.cfg.radio_map}_{c.cfg.altitude_m:g}m"] = {
            k: meta[k] for k in ("scene", "grid_cells", "altitude_m", "user_height_m", "origin_m", "solver",
                                 "versions", "solve_s", "street_share")}
    out: Dict[str, Any] = {"schema": SCHEMA, "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "results": results,
                           "formula": formula, "scenes": scenes}
    out["protocol"] = {
        "cells": [c.column for c in cells], "n_uds_per_cell": len(cells[0].uds) if cells else 0,
        "n_uavs": {c.column: c.cfg.n_uavs for c in cells},
        "users": cells[0].cfg.radio_map_users if cells else "streets",
        "users_per_km2": "50-200, drawn by the family over the scene's square, then moved into streets",
        "fleet": f"{UAVS_PER_KM2:g} UAVs per km^2 of the square, at least 2",
        "channel": "radio_map: ray-traced path gains (Sionna RT), every baseline placed under them",
        "models": "one greedy episode per UD from seeded random starts (+ sym: symmetry-averaged Q-values)",
        "best_known": f"local search, 20 descents, at most {budget_s:g} s per UD, under the ray-traced channel",
        "greedy (formula)": "greedy placed under the paper's channel (FSPL + 1 dB), scored under the ray-traced map",
        "target": f"at least {TARGET_PCT_GREEDY:g} % of greedy and above K-means beyond the paired 95 % interval "
                  "on every cell at 350 m",
        "seed": seed,
    }
    out["summary"] = city_summary(out)
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    return out


def run_cities(models, cells: Sequence[Cell], out_dir, seed: int = 0, symmetrize: bool = True, cache=None,
               budget_s: float = 5.0, n_jobs: int = 1, figures: bool = True) -> Path:
    """:func:`city_evaluate`, printed (:func:`format_cities`), written to ``<out_dir>/results.json``
    with a figure per scene (:func:`sb3_mun.evaluation.reports.city_figures.city_figure`).

    :param models: loaded models (the first one drawn in the figures)
    :param cells: :func:`city_cells`
    :param out_dir: the folder, or a function returning it (called once the results exist)
    :param seed: see :func:`city_evaluate`
    :param symmetrize: see :func:`city_evaluate`
    :param cache: see :func:`city_evaluate`
    :param budget_s: see :func:`city_evaluate`
    :param n_jobs: see :func:`city_evaluate`
    :param figures: draw the figures
    :return: the results file
    """
    import json

    from sb3_mun.common.files import atomic_write_text

    print(f"city benchmark: {', '.join(m.name for m in models)} on {len(cells)} cells", flush=True)
    results = city_evaluate(models, cells, seed=seed, symmetrize=symmetrize, cache=cache, budget_s=budget_s,
                            n_jobs=n_jobs, verbose=1)
    print(f"\n{format_cities(results)}")
    folder = Path(out_dir() if callable(out_dir) else out_dir)
    path = folder / "results.json"
    atomic_write_text(path, json.dumps(results, indent=1))
    print(f"\nwrote {path}")
    if figures and models:
        from sb3_mun.evaluation.reports.city_figures import city_figure

        for scene in dict.fromkeys(c.cfg.radio_map for c in cells):
            alts = dict.fromkeys(c.cfg.altitude_m for c in cells if c.cfg.radio_map == scene)
            cfgs = [scene_cfg(scene, a, cells[0].cfg.rb_model, ud_family="hotspots") for a in alts]
            print(f"wrote {city_figure(models[0], cfgs, folder / f'{scene}.png')}")
    return path


def _mean_ci(values: Sequence[float]) -> Dict[str, Any]:
    mean, ci = t_interval(np.asarray(values, dtype=np.float64))
    return {"mean": mean, "ci95": ci}


def city_summary(data: Dict[str, Any]) -> Dict[str, Any]:
    """Each cell in the targets' terms.

    :param data: :func:`city_evaluate`'s output
    :return: ``rows`` (names in order), ``models``, ``cells``: column -> ``scene``, ``altitude_m``,
        ``family``, ``n_uavs``, ``served`` (row -> mean and ci95), ``pct_greedy`` (row -> %),
        ``vs_kmeans`` (model -> paired difference), ``target_met`` (model -> bool, 350 m cells);
        ``pct_greedy`` (row -> mean over cells) and ``target_met`` (model -> every 350 m cell)
    """
    results = data["results"]
    rows = {r["name"]: r for r in results["rows"]}
    models = [r["name"] for r in results["rows"] if r.get("kind") != "baseline"]
    names = [r["name"] for r in results["rows"] if r["name"] != "random"] + list(
        next(iter(data["formula"].values())).keys() if data["formula"] else [])
    out: Dict[str, Any] = {"rows": names, "models": models, "cells": {}}
    for column in results["columns"]:
        scene, alt, family = column.split("/")
        per_ud = {n: rows[n]["cells"][column]["per_ud"] for n in rows if n != "random"}
        per_ud.update(data["formula"].get(column, {}))
        greedy = float(np.mean(per_ud["greedy"]))
        vs = {m: paired_difference(per_ud[m], per_ud["K-means"]) for m in models}
        pct = {n: 100.0 * float(np.mean(v)) / greedy for n, v in per_ud.items()}
        at_350 = math.isclose(float(alt[:-1]), 350.0)
        out["cells"][column] = {
            "scene": scene, "altitude_m": float(alt[:-1]), "family": family,
            "n_uavs": int(results["columns"][column]["n_uavs"]),
            "served": {n: _mean_ci(v) for n, v in per_ud.items()}, "pct_greedy": pct, "vs_kmeans": vs,
            "target_met": {m: bool(pct[m] >= TARGET_PCT_GREEDY and vs[m]["beyond"] == 1) for m in models}
            if at_350 else None,
        }
    cells = out["cells"].values()
    out["pct_greedy"] = {n: float(np.mean([c["pct_greedy"][n] for c in cells])) for n in names}
    out["target_met"] = {m: all(c["target_met"][m] for c in cells if c["target_met"] is not None) for m in models}
    return out


def format_cities(data: Dict[str, Any]) -> str:
    """A plain-text table: one line per cell, every row's mean served users, the models' % of greedy."""
    s = data.get("summary") or city_summary(data)
    names = s["rows"]
    cw = max(10, *(len(n) + 2 for n in names))
    users = data.get("protocol", {}).get("users", "streets")
    lines = [f"mean served users per cell (users {'in streets' if users == 'streets' else users}, ray-traced channel)",
             "cell".ljust(28) + "UAVs".rjust(6) + "".join(n.rjust(cw) for n in names)]
    for column, c in s["cells"].items():
        lines.append(column.ljust(28) + str(c["n_uavs"]).rjust(6)
                     + "".join(f"{c['served'][n]['mean']:.1f}".rjust(cw) for n in names))
    lines.append("% of greedy (mean)".ljust(34) + "".join(f"{s['pct_greedy'][n]:.1f}".rjust(cw) for n in names))
    return "\n".join(lines)
