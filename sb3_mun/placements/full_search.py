"""The straightforward placement searches: greedy, branch and bound and hill climbing that
score every candidate placement by one full association
(:func:`sb3_mun.core.association.associate_positions` over all users and UAVs).

:mod:`sb3_mun.placements.baselines` runs these kernels where component-local scoring does not
apply (``rb_model="random"``, the branch and bound, small problems) and computes the same
placements with component-local scoring elsewhere; ``tests/test_baselines_reference.py``
checks that both return identical positions and served counts, with the ``reference_*``
functions here as the reference, and ``bench/bench_baselines.py`` times one against the other.
"""

from __future__ import annotations

import math
import time
from typing import Any, Dict, List, Optional, Sequence

import numba as nb
import numpy as np

from sb3_mun.common.numba_cache import flush_if_dependencies_changed
from sb3_mun.config import MUNConfig
from sb3_mun.core import association as _association_module
from sb3_mun.core import channel as _channel_module
from sb3_mun.core.association import AssociationParams, associate_positions, rb_seed_from
from sb3_mun.core.channel import ChannelParams
from sb3_mun.core.records import pack
from sb3_mun.uds import validate_users


class _Problem:
    """The kernels' view of one (UD, config): users, intersections, coverage bits."""

    def __init__(self, users_xy: np.ndarray, cfg: MUNConfig, seed: int) -> None:
        self.cfg = cfg
        self.users = validate_users(users_xy, cfg)
        self.cp = pack(ChannelParams.from_config(cfg))
        ap = AssociationParams.from_config(cfg)
        self.ap = pack(ap)
        self.rb_seed = rb_seed_from(np.random.default_rng(seed), ap.rb_mode)
        m = cfg.grid_m
        gx, gy = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
        self.grid = np.stack([gx.ravel(), gy.ravel()], axis=1).astype(np.int64)  # flat = x*M + y
        self.grid_xy = self.grid.astype(np.float64) * cfg.cell_m
        self.bits, self.n_cov = _coverage_bits(self.users, self.grid_xy, cfg.coverage_radius_m)
        self.caps = np.minimum(self.n_cov, cfg.n_rb).astype(np.int64)

    @property
    def n_points(self) -> int:
        return self.grid.shape[0]

    def flat(self, positions: np.ndarray) -> np.ndarray:
        pos = np.asarray(positions, dtype=np.int64).reshape(-1, 2)
        return pos[:, 0] * self.cfg.grid_m + pos[:, 1]

    def score(self, flat: np.ndarray) -> int:
        return int(_score(self.users, np.asarray(flat, dtype=np.int64), self.grid_xy, self.cp, self.ap, self.rb_seed))

    def start_sets(self, starts: Optional[Sequence[np.ndarray]]) -> List[np.ndarray]:
        """The flat index sets (ascending) of the given start placements (``(I, 2)`` grid
        indices); placements that repeat an intersection are skipped (not in the search space).

        :param starts: placements, or ``None``
        :raises ValueError: a placement of another shape or with indices outside the grid
        """
        k, m = self.cfg.n_uavs, self.cfg.grid_m
        out = []
        for pos in starts or ():
            pos = np.asarray(pos, dtype=np.int64)
            if pos.shape != (k, 2):
                raise ValueError(f"starts: a placement has shape {pos.shape}, expected ({k}, 2)")
            if np.any((pos < 0) | (pos >= m)):
                raise ValueError(f"starts: {pos.tolist()} has indices outside [0, {m - 1}]")
            flat = np.unique(self.flat(pos))
            if flat.size == k:
                out.append(flat)
        return out

    def upper_bound(self) -> int:
        k = self.cfg.n_uavs
        covered_any = int(_popcount_rows(np.bitwise_or.reduce(self.bits, axis=0)[None, :])[0])
        return min(covered_any, int(np.sort(self.caps)[::-1][:k].sum()))


@nb.njit(cache=True)
def _coverage_bits(users: np.ndarray, grid_xy: np.ndarray, radius_m: float):
    """Per intersection, the users it covers as a bit set ``(P, W)`` uint64, and their count."""
    n_users, n_points = users.shape[0], grid_xy.shape[0]
    n_words = (n_users + 63) // 64
    bits = np.zeros((n_points, n_words), dtype=np.uint64)
    n_cov = np.zeros(n_points, dtype=np.int64)
    r2 = radius_m * radius_m
    for p in range(n_points):
        for u in range(n_users):
            dx = users[u, 0] - grid_xy[p, 0]
            dy = users[u, 1] - grid_xy[p, 1]
            if dx * dx + dy * dy <= r2:  # the coverage test of sb3_mun.core.channel.link
                bits[p, u // 64] |= np.uint64(1) << np.uint64(u % 64)
                n_cov[p] += 1
    return bits, n_cov


@nb.njit(cache=True)
def _popcount64(x):
    x = x - ((x >> np.uint64(1)) & np.uint64(0x5555555555555555))
    x = (x & np.uint64(0x3333333333333333)) + ((x >> np.uint64(2)) & np.uint64(0x3333333333333333))
    x = (x + (x >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return int((x * np.uint64(0x0101010101010101)) >> np.uint64(56))


@nb.njit(cache=True)
def _popcount_rows(bits: np.ndarray) -> np.ndarray:
    out = np.zeros(bits.shape[0], dtype=np.int64)
    for p in range(bits.shape[0]):
        for w in range(bits.shape[1]):
            out[p] += _popcount64(bits[p, w])
    return out


@nb.njit(cache=True)
def _score(users: np.ndarray, flat: np.ndarray, grid_xy: np.ndarray, cp: np.ndarray,
           ap: np.ndarray, rb_seed: int) -> int:
    """Served users with UAV ``j`` at intersection ``flat[j]`` (in the given order)."""
    uavs = np.empty((flat.shape[0], 2))
    for j in range(flat.shape[0]):
        uavs[j, 0] = grid_xy[flat[j], 0]
        uavs[j, 1] = grid_xy[flat[j], 1]
    serving, _ = associate_positions(users, uavs, cp, ap, rb_seed)
    n = 0
    for u in range(serving.shape[0]):
        if serving[u] >= 0:
            n += 1
    return n


@nb.njit(cache=True)
def _score_set(users, chosen, grid_xy, cp, ap, rb_seed) -> int:
    """Served users of a set of intersections, UAVs in ascending flat index."""
    return _score(users, np.sort(chosen), grid_xy, cp, ap, rb_seed)


@nb.njit(cache=True)
def _set_bound(chosen, bits, caps) -> int:
    """``min(users covered by the union, sum_i min(n_rb, users covered by i))``."""
    n_words = bits.shape[1]
    cap = 0
    covered = 0
    for w in range(n_words):
        acc = np.uint64(0)
        for j in range(chosen.shape[0]):
            acc |= bits[chosen[j], w]
        covered += _popcount64(acc)
    for j in range(chosen.shape[0]):
        cap += caps[chosen[j]]
    return min(covered, cap)


@nb.njit(cache=True)
def _exhaustive_kernel(users, grid_xy, bits, caps, n_uavs, cp, ap, rb_seed,
                       best_init, best_init_flat):
    """Branch and bound over all sets of ``n_uavs`` distinct intersections.

    Intersections are visited by descending capacity ``min(n_rb, covered)``; a partial set
    ``S`` followed by candidates from position ``j`` on is cut when
    ``min(|cover(S)|, cap(S)) + (sum of the next n_uavs - |S| capacities) <= best`` (later
    ``j`` only lower the bound, so the whole level is done); a full set is scored only if
    ``min(|cover(S)|, cap(S)) > best``. Both bounds hold because only covering UAVs serve and
    every served user takes at least one RB. Returns the best value, its set and the number
    of placements scored.
    """
    n_points = caps.shape[0]
    n_words = bits.shape[1]
    k = n_uavs
    order = np.argsort(-caps, kind="mergesort")
    csum = np.zeros(n_points + 1, dtype=np.int64)
    for j in range(n_points):
        csum[j + 1] = csum[j] + caps[order[j]]
    best = best_init
    best_flat = best_init_flat.copy()
    idx = np.full(k, -1, dtype=np.int64)
    pcap = np.zeros(k + 1, dtype=np.int64)
    union = np.zeros((k + 1, n_words), dtype=np.uint64)
    ucount = np.zeros(k + 1, dtype=np.int64)
    chosen = np.empty(k, dtype=np.int64)
    n_scored = 0
    d = 0
    while d >= 0:
        idx[d] += 1
        j = idx[d]
        r = k - d
        if j > n_points - r:
            d -= 1
            continue
        done = min(ucount[d], pcap[d])
        if done + csum[j + r] - csum[j] <= best:
            d -= 1
            continue
        p = order[j]
        pcap[d + 1] = pcap[d] + caps[p]
        cnt = 0
        for w in range(n_words):
            union[d + 1, w] = union[d, w] | bits[p, w]
            cnt += _popcount64(union[d + 1, w])
        ucount[d + 1] = cnt
        if d == k - 1:
            if min(cnt, pcap[d + 1]) > best:
                for t in range(k):
                    chosen[t] = order[idx[t]]
                val = _score_set(users, chosen, grid_xy, cp, ap, rb_seed)
                n_scored += 1
                if val > best:
                    best = val
                    best_flat[:] = np.sort(chosen)
        else:
            d += 1
            idx[d] = j
    return best, best_flat, n_scored


@nb.njit(cache=True)
def _hill_climb(users, grid_xy, bits, caps, grid_m, start, cp, ap, rb_seed):
    """Hill climbing from ``start`` (a set of distinct intersections) until no move improves.

    Moves, tried in this order each round: (1) relocate one UAV to any free intersection,
    best improvement over all UAVs and intersections; (2) if none improves, shift two UAVs at
    once, each by at most one cell in x and y (81 combinations per pair), first improvement.
    Candidates whose :func:`_set_bound` cannot beat the incumbent are not scored.
    Returns the local optimum's value and set, and the number of placements scored.
    """
    k = start.shape[0]
    n_points = caps.shape[0]
    cur = np.sort(start.copy())
    val = _score_set(users, cur, grid_xy, cp, ap, rb_seed)
    n_scored = 1
    used = np.zeros(n_points, dtype=np.bool_)
    cand = np.empty(k, dtype=np.int64)
    while True:
        for p in range(n_points):
            used[p] = False
        for t in range(k):
            used[cur[t]] = True
        best_val = val
        best_s = -1
        best_p = -1
        for s in range(k):
            cand[:] = cur
            for p in range(n_points):
                if used[p]:
                    continue
                cand[s] = p
                if _set_bound(cand, bits, caps) <= best_val:
                    continue
                v = _score_set(users, cand, grid_xy, cp, ap, rb_seed)
                n_scored += 1
                if v > best_val:
                    best_val = v
                    best_s = s
                    best_p = p
        if best_s >= 0:
            cur[best_s] = best_p
            cur = np.sort(cur)
            val = best_val
            continue
        improved = False
        for a in range(k - 1):
            for b in range(a + 1, k):
                xa, ya = cur[a] // grid_m, cur[a] % grid_m
                xb, yb = cur[b] // grid_m, cur[b] % grid_m
                for da in range(9):
                    nxa, nya = xa + da // 3 - 1, ya + da % 3 - 1
                    if nxa < 0 or nya < 0 or nxa >= grid_m or nya >= grid_m:
                        continue
                    pa = nxa * grid_m + nya
                    if pa != cur[a] and used[pa]:
                        continue
                    for db in range(9):
                        if da == 4 and db == 4:
                            continue
                        nxb, nyb = xb + db // 3 - 1, yb + db % 3 - 1
                        if nxb < 0 or nyb < 0 or nxb >= grid_m or nyb >= grid_m:
                            continue
                        pb = nxb * grid_m + nyb
                        if pb == pa or (pb != cur[b] and used[pb]):
                            continue
                        cand[:] = cur
                        cand[a] = pa
                        cand[b] = pb
                        if _set_bound(cand, bits, caps) <= val:
                            continue
                        v = _score_set(users, cand, grid_xy, cp, ap, rb_seed)
                        n_scored += 1
                        if v > val:
                            cur[:] = np.sort(cand)
                            val = v
                            improved = True
                            break
                    if improved:
                        break
                if improved:
                    break
            if improved:
                break
        if not improved:
            return val, cur, n_scored


@nb.njit(cache=True)
def _greedy_kernel(users, grid_xy, n_uavs, cp, ap, rb_seed):
    """Add UAVs one at a time, each at the free intersection that maximises the served count
    of the placement so far (UAVs in order of addition; ties: lowest flat index)."""
    n_points = grid_xy.shape[0]
    chosen = np.empty(n_uavs, dtype=np.int64)
    used = np.zeros(n_points, dtype=np.bool_)
    for k in range(n_uavs):
        best_val = -1
        best_p = -1
        for p in range(n_points):
            if used[p]:
                continue
            chosen[k] = p
            v = _score(users, chosen[:k + 1], grid_xy, cp, ap, rb_seed)
            if v > best_val:
                best_val = v
                best_p = p
        chosen[k] = best_p
        used[best_p] = True
    return chosen


def reference_greedy_positions(users_xy: np.ndarray, cfg: MUNConfig, seed: int = 0) -> np.ndarray:
    """``sb3_mun.placements.baselines.greedy_positions`` scoring every candidate by the full
    association (``(I, 2)`` grid indices in the order the UAVs were added).

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :param seed: RB seed of the scoring under ``rb_model="random"``
    """
    prob = _Problem(users_xy, cfg, seed)
    flat = _greedy_kernel(prob.users, prob.grid_xy, cfg.n_uavs, prob.cp, prob.ap, prob.rb_seed)
    return prob.grid[flat].copy()


def reference_hill_climb(users_xy: np.ndarray, cfg: MUNConfig, start_flat: np.ndarray, seed: int = 0):
    """One descent of the reference hill climbing from ``start_flat`` (distinct flat indices):
    its value, set (ascending flat index) and placements scored.

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :param start_flat: the start, flat indices ``x * M + y``
    :param seed: RB seed of the scoring under ``rb_model="random"``
    """
    prob = _Problem(users_xy, cfg, seed)
    val, cur, n = _hill_climb(prob.users, prob.grid_xy, prob.bits, prob.caps, cfg.grid_m,
                              np.asarray(start_flat, dtype=np.int64), prob.cp, prob.ap, prob.rb_seed)
    return int(val), cur, int(n)


def reference_best_known_search(users_xy: np.ndarray, cfg: MUNConfig, budget_s: float = 5.0,
                                seed: int = 0, method: str = "auto", max_restarts: int = 20,
                                max_exhaustive: int = 2_000_000,
                                starts: Optional[Sequence[np.ndarray]] = None) -> Dict[str, Any]:
    """``sb3_mun.placements.baselines.best_known_search`` scoring every placement by the full
    association: same arguments, its result as a dict (``positions``, ``served``, ``method``,
    ``optimal``, ``upper_bound``, ``n_scored``, ``restarts``).

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :param budget_s: wall-time cap of the restarts after the first descent (s)
    :param seed: seed of the restarts (and of the RB draws under ``rb_model="random"``)
    :param method: ``"auto"``, ``"exhaustive"`` or ``"local"``
    :param max_restarts: descents at most
    :param max_exhaustive: largest placement count ``"auto"`` enumerates
    :param starts: other placements the result must match or beat
    """
    prob = _Problem(users_xy, cfg, seed)
    k = cfg.n_uavs
    ub = prob.upper_bound()
    greedy = _greedy_kernel(prob.users, prob.grid_xy, k, prob.cp, prob.ap,
                            prob.rb_seed)
    greedy = np.sort(greedy)
    best_val = prob.score(greedy)
    best_flat = greedy
    queued = prob.start_sets(starts)
    for flat in queued:
        val = prob.score(flat)
        if val > best_val:
            best_val, best_flat = val, flat
    if method == "auto":
        method = "exhaustive" if math.comb(cfg.grid_m ** 2, cfg.n_uavs) <= max_exhaustive else "local"
    if method == "exhaustive":
        if best_val < ub:
            best_val, best_flat, n_scored = _exhaustive_kernel(
                prob.users, prob.grid_xy, prob.bits, prob.caps, k, prob.cp, prob.ap, prob.rb_seed, best_val, best_flat)
        else:
            n_scored = 0
        return dict(positions=prob.grid[best_flat].copy(), served=int(best_val), method="exhaustive",
                    optimal=True, upper_bound=ub, n_scored=int(n_scored) + 1, restarts=0)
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
        val, cur, n = _hill_climb(prob.users, prob.grid_xy, prob.bits, prob.caps, cfg.grid_m,
                                  start, prob.cp, prob.ap, prob.rb_seed)
        n_scored += int(n)
        restarts += 1
        if t_budget is None:  # the budget starts after the first descent (and its compilation)
            t_budget = time.perf_counter()
        if val > best_val:
            best_val, best_flat = int(val), cur.copy()
        if (best_val >= ub or restarts >= max_restarts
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
    return dict(positions=prob.grid[np.sort(best_flat)].copy(), served=int(best_val), method="local",
                optimal=best_val >= ub, upper_bound=ub, n_scored=n_scored, restarts=restarts)


flush_if_dependencies_changed((_score, _score_set, _exhaustive_kernel, _hill_climb, _greedy_kernel),
                              (_channel_module, _association_module), "reference_baselines")
