"""The teacher of teacher-guided training: near-exact placements and the moves toward them.

The teacher of a UD is :func:`sb3_mun.placements.baselines.best_known_positions` (exhaustive for 2-3
UAVs, a local search for more). Its labels for a state (the UAV positions of one step):

1. each UAV is matched to one of the teacher's intersections by a minimum-cost matching on
   the L1 (grid-move) distance (:func:`scipy.optimize.linear_sum_assignment`), so the UAVs
   reach the teacher's placement in as few moves as possible together;
2. every move on a shortest path to the UAV's target is a correct move (a multi-label target:
   the x-before-y order of a path is arbitrary); at its target, hovering is the one correct move;
3. moves onto an intersection another UAV stands on are dropped: two UAVs on one
   intersection see the same state, so a shared deterministic policy could never separate
   them. When that leaves none, every move one step longer onto a free intersection is correct
   (a detour: sideways or back), and when there are none either, hovering. The rule is local:
   a UAV whose target lies behind UAVs hovering at theirs can go back and forth between two
   intersections (rare: about 2 random states in 10,000 on 11 x 11 with 1-6 UAVs).

Teacher placements are computed in parallel over processes (joblib) or a Ray cluster
(:class:`sb3_mun.common.runner.Engine`) and cached on disk, by the caller's process only, in
the baseline cache (:class:`sb3_mun.placements.cache.BaselineCache`), keyed by the UD and the
scenario's physics.
"""

from __future__ import annotations

import dataclasses
from typing import List, Optional, Sequence, Tuple

import numpy as np
from scipy.optimize import linear_sum_assignment

from sb3_mun.common.runner import Engine
from sb3_mun.config import MUNConfig
from sb3_mun.core.geometry import MOVES, Action

#: local-search descents of the teacher (the benchmark's best known uses 20); with 5 the
#: teacher serves within 0.3 % of the 20-descent placement at a fifth of the time
TEACHER_RESTARTS = 5
#: local-search descents of the benchmark's best known (``evaluate.py``'s default)
BEST_KNOWN_RESTARTS = 20
HOVER = int(Action.HOVER)


def teacher_positions(users_xy: np.ndarray, cfg: MUNConfig, max_restarts: int = TEACHER_RESTARTS,
                      seed: int = 0) -> np.ndarray:
    """The teacher's placement of ``cfg.n_uavs`` UAVs for one UD.

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :param max_restarts: local-search descents
    :param seed: local-search seed
    :return: ``(I, 2)`` int64 grid indices
    """
    return teacher_search(users_xy, cfg, max_restarts, seed).positions


def teacher_search(users_xy: np.ndarray, cfg: MUNConfig, max_restarts: int = TEACHER_RESTARTS,
                   seed: int = 0):
    """:func:`teacher_positions` with its served users (a :class:`sb3_mun.placements.baselines.BestKnown`)."""
    from sb3_mun.placements.baselines import best_known_search

    # a large time budget: the restart count alone decides, so the result is reproducible
    return best_known_search(users_xy, cfg, budget_s=1e6, seed=seed, max_restarts=max_restarts)


def _teacher_chunk(max_restarts: int, chunk: Tuple[List[np.ndarray], List[MUNConfig]]) -> List[dict]:
    out = []
    for u, c in zip(*chunk):
        r = teacher_search(u, c, max_restarts)
        out.append({"positions": r.positions.tolist(), "served": int(r.served)})
    return out


def teacher_positions_many(uds: Sequence[np.ndarray], n_uavs: Sequence[int], cfg: MUNConfig,
                           n_jobs: int = 1, cache=None,
                           max_restarts: int = TEACHER_RESTARTS, served: Optional[List[int]] = None,
                           ray_address: Optional[str] = None) -> List[np.ndarray]:
    """Teacher placements of many UDs, each with its own UAV count.

    :param uds: UDs ``(U_k, 2)`` (m)
    :param n_uavs: UAV count of each UD
    :param cfg: the scenario (physics, grid); its ``n_uavs`` is replaced per UD
    :param n_jobs: worker processes (joblib); 1 computes here
    :param cache: a :class:`sb3_mun.placements.cache.BaselineCache` (``None``: no caching); read
        and written here only, whatever the engine
    :param max_restarts: local-search descents
    :param served: if given, a list that receives each UD's served users at the placement
    :param ray_address: a Ray cluster computing them instead (default: the one of
        :func:`sb3_mun.common.runner.use_ray`, if any; :class:`sb3_mun.common.runner.Engine`)
    :return: per UD ``(I_k, 2)`` grid indices
    """
    if len(uds) != len(n_uavs):
        raise ValueError(f"uds has {len(uds)} entries and n_uavs {len(n_uavs)}: one count per UD")
    engine = Engine(n_jobs, ray_address)
    cfgs = [dataclasses.replace(cfg, n_uavs=int(k)) for k in n_uavs]
    key = f"teacher(restarts={max_restarts})"
    entries: List[Optional[dict]] = [None] * len(uds)
    todo = []
    for j, (u, c) in enumerate(zip(uds, cfgs)):
        entries[j] = cache.get(u, c, key) if cache is not None else None
        if entries[j] is None:
            todo.append(j)
    if todo:
        if engine.kind == "local" or (engine.kind == "processes" and len(todo) < 2 * n_jobs):
            results = _teacher_chunk(max_restarts, ([uds[j] for j in todo], [cfgs[j] for j in todo]))
        else:
            chunks = [ch for ch in np.array_split(np.asarray(todo), engine.workers * 4) if len(ch)]
            parts = engine.map(_teacher_chunk, [([uds[j] for j in ch], [cfgs[j] for j in ch]) for ch in chunks],
                               shared=max_restarts, costs=[sum(cfgs[j].n_uavs for j in ch) for ch in chunks])
            results = [p for part in parts for p in part]
        for j, entry in zip(todo, results):
            entries[j] = entry
            if cache is not None:
                cache.put_many(uds[j], cfgs[j], {key: entry})
    if served is not None:
        served.extend(int(e["served"]) for e in entries)  # type: ignore[index]
    return [np.asarray(e["positions"], dtype=np.int64) for e in entries]  # type: ignore[index]


def match_targets(positions: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Each UAV's target: a minimum-total-L1 matching of UAVs to the teacher's intersections.

    :param positions: ``(I, 2)`` UAV grid indices
    :param targets: ``(I, 2)`` the teacher's grid indices
    :return: ``(I, 2)`` the target of each UAV
    """
    positions = np.asarray(positions, dtype=np.int64)
    targets = np.asarray(targets, dtype=np.int64)
    if positions.shape != targets.shape:
        raise ValueError(f"positions {positions.shape} and targets {targets.shape} differ in shape")
    cost = np.abs(positions[:, None, :] - targets[None, :, :]).sum(-1)
    rows, cols = linear_sum_assignment(cost)
    out = np.empty_like(targets)
    out[rows] = targets[cols]
    return out


def move_labels(positions: np.ndarray, targets: np.ndarray, grid_m: int) -> np.ndarray:
    """The correct moves of every UAV at one step (see the module docstring).

    :param positions: ``(I, 2)`` UAV grid indices
    :param targets: ``(I, 2)`` the teacher's placement (any order: matched here)
    :param grid_m: intersections per side
    :return: ``(I, 5)`` bool, ``[i, a]``: move ``a`` is correct for UAV ``i``; every row has
        at least one
    """
    positions = np.asarray(positions, dtype=np.int64)
    goal = match_targets(positions, targets)
    n = positions.shape[0]
    dest = positions[:, None, :] + MOVES[None, :, :]  # (I, 5, 2)
    inside = np.all((dest >= 0) & (dest < grid_m), axis=-1)
    occupied = np.zeros((n, len(MOVES)), dtype=bool)
    for i in range(n):
        others = np.delete(positions, i, axis=0)
        if len(others):
            occupied[i] = np.any(np.all(dest[i][:, None, :] == others[None, :, :], axis=-1), axis=1)
    dist_now = np.abs(goal - positions).sum(-1)  # (I,)
    dist_next = np.abs(goal[:, None, :] - dest).sum(-1)  # (I, 5)
    labels = np.zeros((n, len(MOVES)), dtype=bool)
    for i in range(n):
        if dist_now[i] == 0:
            labels[i, HOVER] = True
            continue
        closer = inside[i] & (dist_next[i] < dist_now[i])
        good = closer & ~occupied[i]
        if not good.any():
            # a detour: one step longer (sideways or back), onto a free intersection
            side = inside[i] & ~occupied[i] & (dist_next[i] == dist_now[i] + 1)
            side[HOVER] = False
            good = side
        if not good.any():
            good = np.zeros(len(MOVES), dtype=bool)
            good[HOVER] = True
        labels[i] = good
    return labels


def follow_labels(positions: np.ndarray, labels: np.ndarray, rng: np.random.Generator,
                  epsilon: float = 0.0) -> np.ndarray:
    """One action per UAV: a random correct move, or with probability ``epsilon`` any move.

    :param positions: ``(I, 2)`` UAV grid indices (only their count is used)
    :param labels: ``(I, 5)`` correct moves (:func:`move_labels`)
    :param rng: random generator
    :param epsilon: probability of a uniformly random move instead
    :return: ``(I,)`` actions
    """
    n = len(positions)
    acts = np.empty(n, dtype=np.int64)
    for i in range(n):
        if rng.random() < epsilon:
            acts[i] = int(rng.integers(len(MOVES)))
        else:
            acts[i] = int(rng.choice(np.flatnonzero(labels[i])))
    return acts
