"""The best-known placement, the upper reference of every table ("% of best known"): an
exhaustive branch and bound when the placements are few enough, else an iterated hill climbing."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.placements.baselines.search import _check_room, _check_seed, _Problem
from sb3_mun.placements.full_search import _exhaustive_kernel

#: placements up to which ``best_known_positions(method="auto")`` enumerates all of them
#: (3 UAVs on 11 x 11 = 287,980; 4 UAVs = 8.5 M go to the local search)
MAX_EXHAUSTIVE = 2_000_000

BEST_KNOWN_METHODS = ("auto", "exhaustive", "local")


#: wall-time cap of the local search's first descent (s): it binds only on large scenarios
#: (e.g. 64 UAVs on 51 x 51 intersections); the paper's 11 x 11 descents take milliseconds
DESCENT_BUDGET_S = 30.0


@dataclass
class BestKnown:
    """Result of :func:`best_known_search`.

    :param positions: ``(I, 2)`` int64 grid indices, ascending flat index
    :param served: its served users (:func:`placement_served` with the same seed)
    :param method: ``"exhaustive"`` or ``"local"``
    :param optimal: proven optimal (exhaustive search, or the upper bound reached)
    :param upper_bound: no placement serves more (users covered by any intersection; the
        ``n_uavs`` largest capacities ``min(n_rb, covered)``)
    :param n_scored: placements scored by the association
    :param restarts: local-search descents run (0 for exhaustive)
    :param wall_s: wall time (s)
    """

    positions: np.ndarray
    served: int
    method: str
    optimal: bool
    upper_bound: int
    n_scored: int
    restarts: int
    wall_s: float


def n_placements(cfg: MUNConfig) -> int:
    """Unordered placements of ``n_uavs`` UAVs on distinct intersections, ``C(M^2, I)``.

    :param cfg: the scenario
    """
    return math.comb(cfg.grid_m ** 2, cfg.n_uavs)


def best_known_search(users_xy: np.ndarray, cfg: MUNConfig, budget_s: float = 5.0, seed: int = 0,
                      method: str = "auto", max_restarts: int = 20,
                      max_exhaustive: int = MAX_EXHAUSTIVE,
                      starts: Optional[Sequence[np.ndarray]] = None,
                      descent_budget_s: float = DESCENT_BUDGET_S) -> BestKnown:
    """The best placement we can find, with how it was found (see :func:`best_known_positions`).

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :param budget_s: wall-time cap of the local search's restarts after its first descent
        (s; under ``rb_model="full_load"`` a descent running past it is cut after its current
        round, and the search ends); the exhaustive search ignores it
    :param seed: seed of the local search's restarts (and of the RB draws under
        ``rb_model="random"``)
    :param method: ``"auto"`` (exhaustive iff :func:`n_placements` <= ``max_exhaustive``),
        ``"exhaustive"`` or ``"local"``
    :param max_restarts: local-search descents at most (the first from the greedy placement)
    :param max_exhaustive: largest placement count ``"auto"`` enumerates
    :param starts: other placements (``(I, 2)`` grid indices, e.g. K-means') the result must
        match or beat: the local search descends from each after the greedy one, the
        exhaustive search starts its bound from the best of them; placements that repeat an
        intersection are skipped (they are not in the search space)
    :param descent_budget_s: wall-time cap of the local search's first descent (s, default
        :data:`DESCENT_BUDGET_S`); under ``rb_model="full_load"`` a first descent running past
        it is cut after its current round and the search ends with ``restarts=0`` (not
        optimal unless the bound is reached). It binds only on large scenarios (e.g. 64 UAVs
        on 51 x 51 intersections, 2,500 users: the greedy placement refined by about 30 s of
        descent); pass ``math.inf`` for an uncut search. ``rb_model="random"`` descents are
        never cut
    """
    t0 = time.perf_counter()
    seed = _check_seed(seed)
    if method not in BEST_KNOWN_METHODS:
        raise ValueError(f"method={method!r}: expected one of {BEST_KNOWN_METHODS}")
    if not (isinstance(budget_s, (int, float)) and budget_s > 0):
        raise ValueError(f"budget_s={budget_s!r}: must be a number > 0 (seconds)")
    if not (isinstance(max_restarts, int) and max_restarts >= 1):
        raise ValueError(f"max_restarts={max_restarts!r}: must be an int >= 1")
    if not (isinstance(descent_budget_s, (int, float)) and descent_budget_s > 0):
        raise ValueError(f"descent_budget_s={descent_budget_s!r}: must be a number > 0 (seconds)")
    _check_room(cfg)
    prob = _Problem(users_xy, cfg, seed)
    k = cfg.n_uavs
    ub = prob.upper_bound()
    greedy = np.sort(prob.greedy())
    best_val = prob.score(greedy)
    best_flat = greedy
    queued = prob.start_sets(starts)
    for flat in queued:
        val = prob.score(flat)
        if val > best_val:
            best_val, best_flat = val, flat
    if method == "auto":
        method = "exhaustive" if n_placements(cfg) <= max_exhaustive else "local"
    if method == "exhaustive":
        if best_val < ub:
            best_val, best_flat, n_scored = _exhaustive_kernel(
                prob.users, prob.grid_xy, prob.bits, prob.caps, k, prob.cp, prob.ap, prob.rb_seed, best_val, best_flat)
        else:
            n_scored = 0
        return BestKnown(prob.grid[best_flat].copy(), int(best_val), "exhaustive", True, ub,
                         int(n_scored) + 1, 0, time.perf_counter() - t0)
    # local search: iterated hill climbing. Descent 0 starts from the greedy placement, the
    # next ones from ``starts``; then, alternately, a "kick" of the best set so far (1-2 UAVs
    # moved to random intersections drawn with probability ~ their capacity) and a fresh
    # capacity-weighted random set.
    rng = np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=(0x10CA1,)))
    weights = prob.caps.astype(np.float64) + 1e-3
    weights /= weights.sum()
    n_scored = 1
    restarts = 0
    start = greedy
    t_budget = None
    while True:
        if t_budget is None:
            deadline = time.perf_counter() + descent_budget_s
        else:
            deadline = t_budget + budget_s
        val, cur, n, finished = prob.hill_climb(start, deadline)
        n_scored += n
        restarts += finished  # a descent cut by its deadline is not counted, and ends the search
        if t_budget is None:  # the budget starts after the first descent (and its compilation)
            t_budget = time.perf_counter()
        if val > best_val:
            best_val, best_flat = int(val), cur.copy()
        if (not finished or best_val >= ub or restarts >= max_restarts
                or time.perf_counter() - t_budget >= budget_s):
            break
        if queued:
            start = queued.pop(0)
        elif restarts % 2 == 1:
            start = best_flat.copy()
            n_kick = min(k, 1 + int(rng.integers(2)))
            for s in rng.choice(k, size=n_kick, replace=False):
                free = np.setdiff1d(np.arange(prob.n_points), start)
                w = weights[free] / weights[free].sum()
                start[s] = rng.choice(free, p=w)
        else:
            start = rng.choice(prob.n_points, size=k, replace=False, p=weights)
    return BestKnown(prob.grid[np.sort(best_flat)].copy(), int(best_val), "local", best_val >= ub,
                     ub, n_scored, restarts, time.perf_counter() - t0)


def best_known_positions(users_xy: np.ndarray, cfg: MUNConfig, budget_s: float = 5.0,
                         seed: int = 0, method: str = "auto", max_restarts: int = 20,
                         starts: Optional[Sequence[np.ndarray]] = None,
                         descent_budget_s: float = DESCENT_BUDGET_S) -> np.ndarray:
    """The best placement of ``cfg.n_uavs`` UAVs on distinct intersections we can find,
    maximising the served count of :func:`sb3_mun.core.association.associate`.

    - **Exhaustive** (``method="exhaustive"``, or ``"auto"`` when there are at most
      :data:`MAX_EXHAUSTIVE` placements, e.g. 3 UAVs on 11 x 11 = 287,980): a compiled branch
      and bound over all unordered placements, started from the greedy placement's value and
      pruned with ``min(users covered by the union, sum_i min(n_rb, users covered by i))``;
      returns an optimal placement (the first found, in descending-capacity order).
    - **Local search** (otherwise, e.g. 5 UAVs: 2.0e8 placements): iterated hill climbing. The
      first descent starts from :func:`greedy_positions` (then one from each of ``starts``);
      each descent applies the best
      single-UAV relocation to any free intersection until none improves, then tries moving
      two UAVs at once by one cell each (first improvement), and repeats. Later descents start
      alternately from a kick of the best set so far (1-2 UAVs moved to intersections drawn
      with probability ~ their capacity) and from a fresh capacity-weighted random set,
      seeded by ``seed``. It stops after ``max_restarts`` descents, when the best reaches the
      upper bound (then it is optimal), or when the restarts after the first descent have
      taken ``budget_s`` seconds. The result is deterministic for a seed unless ``budget_s``
      cuts the descents short, or ``descent_budget_s`` the first one
      (``BestKnown.restarts < max_restarts`` without ``optimal``).
      The tests compare it with the exhaustive optimum on 3-UAV cases and a small grid; on
      setting 3 (5 UAVs) it matched the exhaustive branch and bound (run offline, 5-27 s per
      UD) on 12 of 12 test UDs.

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :param budget_s: wall-time cap of the local search's restarts (s)
    :param seed: seed of the local search (and of the RB draws under ``rb_model="random"``)
    :param method: ``"auto"``, ``"exhaustive"`` or ``"local"``
    :param max_restarts: local-search descents at most
    :param starts: placements the result must match or beat (e.g. K-means'), see
        :func:`best_known_search`
    :param descent_budget_s: wall-time cap of the first descent (s), see
        :func:`best_known_search`
    :return: ``(I, 2)`` int64 grid indices, ascending flat index ``x * M + y``
    """
    return best_known_search(users_xy, cfg, budget_s=budget_s, seed=seed, method=method,
                             max_restarts=max_restarts, starts=starts,
                             descent_budget_s=descent_budget_s).positions
