"""Evaluation of trained MA-CDQL models against the placement baselines (``evaluate.py``).

Protocol (the paper's Table II, with statistics):

- cells: every (pool, setting), columns ``trS1 trS2 trS3 teS1 teS2 teS3``; a cell's UDs are the
  first ``n_uds`` of ``make_pool(cfg, 75, seed=0, split)`` of the preset (the same UDs as
  ``paper_pool([setting], split)``, the pools the models were trained on; ``--pool val`` gives
  the validation pool, columns ``vaS1 vaS2 vaS3``), or of the generalisation family
  ``--ud FAMILY`` (``MUNConfig(ud_family=...)``);
- models: one deterministic episode per UD (``episode_steps`` moves) from seeded random start
  intersections (:func:`sb3_mun.evaluation.rollout.start_positions_for` with ``seed``), or, in the
  K-means-start mode, from the K-means placement (its own row ``"K-means + <model>"``); the
  score is the served users after the last step (``final``), the episode mean is reported too;
- baselines: K-means, greedy, best known, random (:mod:`sb3_mun.placements.baselines`), placed once per UD;
- physics: a cell's own (:attr:`Cell.cfg`, the paper's unless overridden, e.g. another
  channel): the baselines are placed and the models fly under it (a model keeps only its
  observation's fields, :func:`sb3_mun.evaluation.cells.model_cell_cfg`); ``protocol["channel"]``
  records the channel;
- statistics per cell: mean over UDs with a 95 % confidence interval from the t-distribution
  (``t_{0.975, n-1} * s / sqrt(n)``, ``s`` the sample standard deviation; UDs are i.i.d.
  draws of the generator), "% of best known" = ``100 * mean(row) / mean(best known)`` (ratio
  of the means), and the per-UD win / tie / loss count against K-means on the same UD.

The cells are :mod:`sb3_mun.evaluation.cells`, the baselines :mod:`sb3_mun.placements.cache`, the models
:mod:`sb3_mun.evaluation.loading`, the statistics :mod:`sb3_mun.common.statistics` and the outputs
:mod:`sb3_mun.evaluation.reports.results`; this module is the loop that puts them together.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from sb3_mun.common.files import portable_path
from sb3_mun.common.memory import retain_freed_memory
from sb3_mun.common.runner import Engine, progress_bar
from sb3_mun.common.statistics import summarize
from sb3_mun.config import MUNConfig
from sb3_mun.evaluation.cells import Cell, channel_of, model_cell_cfg
from sb3_mun.evaluation.controller import refinement_of
from sb3_mun.evaluation.loading import LoadedModel, ShippedModel
from sb3_mun.evaluation.rollout import Episode, rollout_network_and_controller, start_positions_for
from sb3_mun.placements.best_response import best_response_search
from sb3_mun.placements.cache import BASELINES, BaselineCache, baseline_cache_names, baseline_placements
from sb3_mun.policies.symmetry import SymmetrizedPolicy

#: ``results.json``'s schema
SCHEMA = "sb3_mun.evaluation/1"
#: the default of ``evaluate(progress=None)``: ``None`` shows a bar over the cells when standard
#: error is a terminal (``sb3-mun-evaluate --no-progress-bar`` sets ``False``)
PROGRESS: Optional[bool] = None
#: the row of a model with a refinement phase flying its network alone (``refine=False``)
NETWORK_SUFFIX = " (network)"
#: the row of best response from the models' start positions (``evaluate(best_response=True)``)
BEST_RESPONSE_ROW = "best response"
#: the repository holding this package: rows record model paths relative to the working
#: directory, else to this folder (absolute only outside both)
REPO_ROOT = Path(__file__).resolve().parents[2]


@dataclass
class EvalRun:
    """Raw outcome of :func:`evaluate` (what the figures need), beside the results dict.

    :param cells: the evaluated cells
    :param baselines: per column, :func:`baseline_placements`' output
    :param episodes: per column, row name -> the model's episodes
    """

    cells: List[Cell]
    baselines: Dict[str, Dict[str, Dict[str, Any]]]
    episodes: Dict[str, Dict[str, List[Episode]]]


def evaluate(models: Sequence[LoadedModel], cells: Sequence[Cell], seed: int = 0,
             kmeans_start: Union[bool, Sequence[str]] = False,
             symmetrize: Union[bool, Sequence[str]] = False,
             cache: Optional[BaselineCache] = None,
             budget_s: float = 5.0, max_restarts: Union[int, Callable[[MUNConfig], int]] = 20,
             baseline_seed: int = 0, n_jobs: int = 1, ray_address: Optional[str] = None,
             verbose: int = 0, best_response: bool = False,
             progress: Optional[bool] = None) -> Tuple[Dict[str, Any], EvalRun]:
    """Roll out every model and place every baseline on every cell's UDs.

    :param models: the loaded models (:func:`load_models`)
    :param cells: the columns (:func:`make_cells`)
    :param seed: seed of the models' random start positions (and of the env's RB draws under
        ``rb_model="random"``)
    :param kmeans_start: also roll out each model from the K-means placement, as its own row
        ``"K-means + <model>"``; or the row names to do so for (``"<model>"``,
        ``"<model> + sym"``)
    :param symmetrize: (or the names of the models to do so for) also roll out each model
        with symmetry-averaged Q-values
        (:class:`sb3_mun.policies.symmetry.SymmetrizedPolicy`), as its own row ``"<model> + sym"``
        (and ``"K-means + <model> + sym"`` with ``kmeans_start``)
    :param cache: baseline cache (``None``: compute everything)
    :param budget_s: wall-time cap of the best-known local search per UD (s)
    :param max_restarts: descents of the best-known local search, or a function of a cell's
        scenario giving them (e.g. :func:`sb3_mun.evaluation.benchmarks.scale.scale_restarts`)
    :param baseline_seed: seed of the baselines
    :param n_jobs: processes sharing the cells out (each loads the models once and runs one
        torch thread); the results are those of one process
    :param ray_address: share the cells out over the Ray cluster at this address instead
        (``"auto"``, ``"host:6379"``; :mod:`sb3_mun.common.runner`); the results are those of
        one process
    :param verbose: 1: one line per cell
    :param progress: a progress bar over the cells (``None``: :data:`PROGRESS`, which by default
        shows one when ``verbose`` and standard error is a terminal; the per-cell lines of
        ``verbose`` are printed either way)
    :param best_response: add the row :data:`BEST_RESPONSE_ROW`: best response
        (:func:`sb3_mun.placements.best_response.best_response_search`) from the models' start
        positions, to its end
    :return: the results dict (the ``results.json`` schema, see :func:`write_results`) and
        the raw :class:`EvalRun`
    """
    t_start = time.perf_counter()
    retain_freed_memory()  # the rollouts' large batches reuse freed memory (sb3_mun.common.memory)
    row_names = ["K-means"]

    def wants(flag: Union[bool, Sequence[str]], m: LoadedModel) -> bool:
        return flag if isinstance(flag, bool) else m.name in flag

    def variants_of(m: LoadedModel) -> List[Tuple[str, bool]]:
        return [("", False)] + ([(" + sym", True)] if wants(symmetrize, m) else [])

    def from_kmeans(m: LoadedModel, suffix: str) -> bool:
        return kmeans_start if isinstance(kmeans_start, bool) else m.name + suffix in kmeans_start

    refined = {m.name for m in models if refinement_of(m.model) is not None}
    for m in models:
        alone = [NETWORK_SUFFIX] if m.name in refined else []
        for suffix, _ in variants_of(m):
            row_names += [m.name + suffix + a for a in [""] + alone]
            if from_kmeans(m, suffix):
                row_names += [f"K-means + {m.name}{suffix}" + a for a in [""] + alone]
    row_names += ([BEST_RESPONSE_ROW] if best_response else []) + ["greedy", "best known", "random"]
    if len(set(row_names)) != len(row_names):
        raise ValueError(f"row names collide: {row_names} (rename a run folder)")
    rows: Dict[str, Dict[str, Any]] = {
        name: {"name": name, "kind": "baseline" if name in BASELINES or name == BEST_RESPONSE_ROW else "model",
               "cells": {}}
        for name in row_names}
    bases = (Path.cwd(), REPO_ROOT)  # recorded relative to these: no machine's folders
    for m in models:
        info = {"path": portable_path(m.path, bases), "run_dir": portable_path(m.run_dir, bases),
                "trained_settings": m.run_config.get("settings"),
                "trained_n_uavs": m.cfg.n_uavs, "reward_mode": m.cfg.reward_mode}
        ref = refinement_of(m.model)
        for suffix, sym in variants_of(m):
            for a in [""] + ([NETWORK_SUFFIX] if ref is not None else []):
                extra = {} if ref is None else {"refinement": None if a else ref.to_dict()}
                rows[m.name + suffix + a].update(info, kind="model_symmetrized" if sym else "model", **extra)
                if from_kmeans(m, suffix):
                    rows[f"K-means + {m.name}{suffix}" + a].update(
                        info, kind="model_kmeans_start_symmetrized" if sym else "model_kmeans_start", **extra)
    raw = EvalRun(list(cells), {}, {})
    columns: Dict[str, Dict[str, Any]] = {}
    timings: Dict[str, Dict[str, float]] = {}
    plan = _CellPlan(row_names, [(m.name, m.cfg, variants_of(m), [from_kmeans(m, sx) for sx, _ in variants_of(m)])
                                 for m in models], seed, budget_s, max_restarts, baseline_seed, best_response)
    engine = Engine(n_jobs, ray_address)
    if progress is None:
        progress = PROGRESS if PROGRESS is not None else bool(verbose) and sys.stderr.isatty()
    if engine.kind == "ray" or (engine.kind == "processes" and len(cells) > 1):
        outcomes = _evaluate_on(engine, plan, models, cells, cache, verbose, progress)
    else:
        bar = progress_bar(progress, len(cells), "cells")
        outcomes = []
        for cell in cells:
            outcomes.append(plan.run(cell, [m.model for m in models], cache, verbose))
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
    for cell, (stats_by_row, column, timing, base, episodes) in zip(cells, outcomes):
        for name, stats in stats_by_row.items():
            rows[name]["cells"][cell.column] = stats
        columns[cell.column] = column
        timings[cell.column] = timing
        raw.baselines[cell.column] = base
        raw.episodes[cell.column] = episodes
    first = cells[0].cfg if cells else MUNConfig()
    steps = sorted({int(c.cfg.episode_steps) for c in cells})
    channels = list({str(sorted(ch.items())): ch for ch in (channel_of(c.cfg) for c in cells)}.values()) \
        or [channel_of(first)]
    results = {
        "schema": SCHEMA,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "protocol": {
            "seed": seed, "baseline_seed": baseline_seed,
            "kmeans_start": kmeans_start if isinstance(kmeans_start, bool) else sorted(kmeans_start),
            "symmetrize": symmetrize if isinstance(symmetrize, bool) else sorted(symmetrize),
            "ud_family": first.ud_family, "n_uavs": sorted({c.cfg.n_uavs for c in cells}),
            "rb_model": first.rb_model,
            # the cells' channel (the baselines and the models' rollouts run under it)
            "channel": channels[0] if len(channels) == 1 else channels,
            "episode_steps": steps if len(steps) > 1 else first.episode_steps,
            "score": "served users after the last step (final); episode_mean: mean over the steps",
            "ci": "95% t-interval over UDs: t(0.975, n-1) * s / sqrt(n)",
            "pct_best_known": "100 * mean(row) / mean(best known)",
            "wtl": "per-UD wins / ties / losses against K-means on the same UD",
        },
        "columns": columns,
        "rows": [rows[name] for name in row_names],
        "timings": {"total_s": round(time.perf_counter() - t_start, 3), "cells": timings},
    }
    return results, raw


@dataclass
class _CellPlan:
    """What :func:`evaluate` does on one cell, with everything it needs but the models' weights
    (so a worker process can run it with models it loaded itself).

    :param row_names: every row, in order
    :param models: per model ``(name, training config, [(suffix, symmetrized)], [from K-means])``
    """

    row_names: List[str]
    models: List[Tuple[str, MUNConfig, List[Tuple[str, bool]], List[bool]]]
    seed: int
    budget_s: float
    max_restarts: Union[int, Callable[[MUNConfig], int]]
    baseline_seed: int
    best_response: bool = False

    def run(self, cell: Cell, sb3_models: Sequence[Any], cache: Optional[BaselineCache], verbose: int):
        """``(stats per row, column info, timings, baselines, episodes)`` of one cell."""
        t0 = time.perf_counter()
        hits0 = cache.hits if cache is not None else 0
        restarts = self.max_restarts(cell.cfg) if callable(self.max_restarts) else self.max_restarts
        base = baseline_placements(cell.cfg, cell.uds, cache, BASELINES, self.baseline_seed, self.budget_s,
                                   restarts)
        t_base = time.perf_counter() - t0
        kmeans = base["K-means"]["served"]
        best = base["best known"]["served"]
        values: Dict[str, Dict[str, np.ndarray]] = {}
        for name in BASELINES:
            values[name] = {"final": base[name]["served"], "episode_mean": None}
        episodes: Dict[str, List[Episode]] = {}
        t1 = time.perf_counter()
        kmeans_starts = list(base["K-means"]["positions"])
        for (name, train_cfg, variants, from_kmeans), model in zip(self.models, sb3_models):
            mcfg = model_cell_cfg(train_cfg, cell.cfg)
            for (suffix, sym), with_kmeans in zip(variants, from_kmeans):
                policy = SymmetrizedPolicy(model) if sym else model
                for row, starts in [(name + suffix, None)] + (
                        [(f"K-means + {name}{suffix}", kmeans_starts)] if with_kmeans else []):
                    network, controller = rollout_network_and_controller(policy, mcfg, list(cell.uds), starts,
                                                                         seed=self.seed)
                    if controller is None:
                        episodes[row] = network
                    else:
                        episodes[row], episodes[row + NETWORK_SUFFIX] = controller, network
        if self.best_response:
            values[BEST_RESPONSE_ROW] = {"final": np.array(
                [best_response_search(u, cell.cfg, start_positions_for(cell.cfg, self.seed, k), seed=self.seed).served
                 for k, u in enumerate(cell.uds)], dtype=np.int64), "episode_mean": None}
        for name, eps in episodes.items():
            values[name] = {"final": np.array([e.final_served for e in eps], dtype=np.int64),
                            "episode_mean": np.array([e.mean_served for e in eps]),
                            "by_move": np.mean([e.served_total for e in eps], axis=0) if eps else None}
        t_models = time.perf_counter() - t1
        stats_by_row = {}
        for name in self.row_names:
            v = values[name]
            stats = summarize(v["final"], kmeans, best)
            stats["per_ud"] = v["final"].tolist()
            if v["episode_mean"] is not None:
                em = summarize(v["episode_mean"])
                stats["episode_mean"] = {"mean": em["mean"], "ci95": em["ci95"]}
                stats["per_ud_episode_mean"] = [round(float(x), 4) for x in v["episode_mean"]]
            if v.get("by_move") is not None:  # mean served users over the UDs after each move (0: start)
                stats["served_by_move"] = [round(float(x), 3) for x in v["by_move"]]
            stats_by_row[name] = stats
        n_optimal = sum(bool(e.get("optimal")) for e in base["best known"]["entries"])
        methods = sorted({e.get("method", "?") for e in base["best known"]["entries"]})
        user_counts = sorted({len(u) for u in cell.uds})
        column = {"setting": cell.setting, "pool": cell.pool, "n_uds": int(len(cell.uds)),
                  "n_uavs": cell.cfg.n_uavs, "grid_m": cell.cfg.grid_m,
                  "n_users": user_counts[0] if len(user_counts) == 1 else [user_counts[0], user_counts[-1]],
                  "ud_family": cell.ud_family or cell.cfg.ud_family,
                  "best_known_method": methods[0] if len(methods) == 1 else methods,
                  "best_known_restarts": restarts,
                  "best_known_optimal_uds": n_optimal}
        if cell.held_out is not None:
            column["held_out"] = bool(cell.held_out)
        timing = {"baselines_s": round(t_base, 3), "models_s": round(t_models, 3),
                  "cache_hits": (cache.hits - hits0) if cache is not None else 0}
        if verbose:
            print(f"  {cell.column}: baselines {t_base:.1f} s, models {t_models:.1f} s", flush=True)
        return stats_by_row, column, timing, base, episodes


def _cell_cost(cell: Cell, plan: _CellPlan) -> float:
    """A cell's rollout work: UDs x UAVs x moves x forward passes per decision."""
    passes = sum((8 if sym else 1) * (2 if k else 1) for _, _, variants, ks in plan.models
                 for (_, sym), k in zip(variants, ks))
    return len(cell.uds) * cell.cfg.n_uavs * cell.cfg.episode_steps * max(passes, 1)


@dataclass
class _Shipped:
    """What every worker of :func:`evaluate` needs, sent once per worker: the plan and the
    models as their files' bytes (no shared filesystem assumed)."""

    plan: _CellPlan
    models: List[ShippedModel]
    device: str


def _setup(shipped: _Shipped):
    """A worker's context: the plan and the models, loaded once per worker process (one torch
    thread each)."""
    import torch

    torch.set_num_threads(1)
    retain_freed_memory()
    return shipped.plan, [m.load(shipped.device) for m in shipped.models]


def _run_cell(context, task):
    """One cell on a worker: its outcome and its carried baseline cache (new entries, counts)."""
    plan, models = context
    cell, carried, verbose = task
    return plan.run(cell, models, carried, verbose), carried


def _evaluate_on(engine: Engine, plan: _CellPlan, models: Sequence[LoadedModel], cells: Sequence[Cell],
                 cache: Optional[BaselineCache], verbose: int, progress: bool = False):
    """:meth:`_CellPlan.run` of every cell on ``engine`` (:class:`sb3_mun.common.runner.Engine`):
    the models and each cell's baseline-cache entries travel with the work, the outcomes and
    the new cache entries come back here, where alone the cache is written; the outcomes in
    the cells' order."""
    shipped = _Shipped(plan, [ShippedModel(Path(m.path).name, Path(m.path).read_bytes(),
                                           getattr(m.model, "refinement", None)) for m in models],
                       str(models[0].model.device) if models else "cpu")
    tasks = []
    for cell in cells:
        restarts = plan.max_restarts(cell.cfg) if callable(plan.max_restarts) else plan.max_restarts
        names = list(baseline_cache_names(BASELINES, plan.baseline_seed, restarts).values())
        tasks.append((cell, cache.carry(cell.uds, cell.cfg, names) if cache is not None else None, verbose))
    def store(i: int, result) -> None:  # each cell's new entries as soon as it is done
        if cache is not None and result[1] is not None:
            cache.store(result[1], cells[i].cfg.n_uavs)

    done = engine.map(_run_cell, tasks, shared=shipped, setup=_setup, costs=[_cell_cost(c, plan) for c in cells],
                      progress=progress, desc="cells", on_result=store)
    return [outcome for outcome, _ in done]
