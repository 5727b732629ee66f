"""Placement baselines. Each returns UAV positions as ``(I, 2)`` grid indices ``[x, y]``.

- :func:`kmeans_positions` (the paper's baseline) and :func:`kmeans_centroids` (not snapped);
- :func:`greedy_positions`: UAVs added one at a time, each where it adds the most served users;
- :func:`random_positions`: distinct intersections drawn uniformly (a floor);
- :func:`best_known_positions`: the upper reference of every table ("% of best known"):
  exhaustive search over all placements when their count allows it, else a local search.

Scoring. Every search here maximises the served count of :func:`sb3_mun.core.association.associate`
(the same compiled kernel the env uses). A placement is a set of distinct intersections; it is
scored with its UAVs in ascending flat index ``x * M + y`` (UAV order only matters for exact SINR
ties), and :func:`placement_served` scores returned positions exactly as the searches did. Under
``rb_model="random"`` the score of a placement is a random variable: the searches score every
placement with the same fixed RB seed (:func:`rb_seed_for`), i.e. with
``served_count(..., rng=np.random.default_rng(seed))`` (common random numbers), so "best" means
best under that one draw.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Optional, Sequence

import numba as nb
import numpy as np
from sklearn.cluster import KMeans

from sb3_mun.common.numba_cache import flush_if_dependencies_changed
from sb3_mun.config import MUNConfig
from sb3_mun.core import association as _association_module
from sb3_mun.core import channel as _channel_module
from sb3_mun.core.association import AssociationParams, associate_positions, rb_seed_from, served_count
from sb3_mun.core.channel import ChannelParams
from sb3_mun.core.geometry import grid_to_xy
from sb3_mun.core.records import pack
from sb3_mun.uds import validate_users

#: placements up to which ``best_known_positions(method="auto")`` enumerates all of them
#: (3 UAVs on 11 x 11 = 287,980; 4 UAVs = 8.5 M go to the local search)
MAX_EXHAUSTIVE = 2_000_000

BEST_KNOWN_METHODS = ("auto", "exhaustive", "local")


def kmeans_centroids(users_xy: np.ndarray, cfg: MUNConfig, seed: int = 0,
                     n_init: int = 10) -> np.ndarray:
    """K-means centroids of the users, ``k = n_uavs``, not snapped (m).

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :param seed: KMeans ``random_state``
    :param n_init: KMeans restarts (>= 10 for the baseline)
    :return: ``(I, 2)`` centroids (m)
    """
    users = validate_users(users_xy, cfg)
    if users.shape[0] < cfg.n_uavs:
        raise ValueError(f"K-means needs at least n_uavs={cfg.n_uavs} users, got {users.shape[0]}")
    km = KMeans(n_clusters=cfg.n_uavs, n_init=n_init, random_state=seed).fit(users)
    return km.cluster_centers_


def kmeans_positions(users_xy: np.ndarray, cfg: MUNConfig, seed: int = 0,
                     n_init: int = 10) -> np.ndarray:
    """The paper's K-means baseline: centroids snapped to the nearest intersection.

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :param seed: KMeans ``random_state``
    :param n_init: KMeans restarts
    :return: ``(I, 2)`` int grid indices
    """
    centroids = kmeans_centroids(users_xy, cfg, seed, n_init)
    # centroids are means of users inside the area, so rounding stays on the grid
    return np.rint(centroids / cfg.cell_m).astype(np.int64)


# --------------------------------------------------------------------------- scoring
def rb_seed_for(seed: int) -> int:
    """The RB seed the searches use under ``rb_model="random"``: the one
    :func:`sb3_mun.core.association.associate` draws from ``np.random.default_rng(seed)``.

    :param seed: the baseline's seed
    """
    return int(np.random.default_rng(seed).integers(0, 2**31 - 1))


def placement_served(users_xy: np.ndarray, positions: np.ndarray, cfg: MUNConfig,
                     seed: int = 0) -> int:
    """Served users of a placement, scored as the searches of this module score it.

    :param users_xy: user positions ``(U, 2)`` (m)
    :param positions: ``(I, 2)`` grid indices
    :param cfg: the scenario
    :param seed: RB seed under ``rb_model="random"`` (ignored under ``"full_load"``)
    """
    return served_count(users_xy, grid_to_xy(positions, cfg), cfg, np.random.default_rng(seed))


class _Problem:
    """The compiled kernels' view of one (UD, config): users, intersections, coverage bits."""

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

    def upper_bound(self) -> int:
        """No placement of ``n_uavs`` UAVs serves more: users covered by any intersection,
        and the ``n_uavs`` largest per-intersection capacities."""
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


# --------------------------------------------------------------------------- public API
def _check_seed(seed: int) -> int:
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed={seed!r}: must be an int >= 0")
    return int(seed)


def _check_room(cfg: MUNConfig) -> None:
    if cfg.n_uavs > cfg.grid_m ** 2:
        raise ValueError(f"n_uavs={cfg.n_uavs}: more UAVs than the {cfg.grid_m ** 2} intersections "
                         "(placements use distinct intersections)")


def greedy_positions(users_xy: np.ndarray, cfg: MUNConfig, seed: int = 0) -> np.ndarray:
    """Greedy placement: UAVs added one at a time, each at the intersection where the
    placement so far serves the most users (the association with every UAV already placed,
    interference included; ties: lowest flat index ``x * M + y``). Distinct intersections.

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :param seed: RB seed of the scoring under ``rb_model="random"`` (see the module docstring)
    :return: ``(I, 2)`` int64 grid indices, in the order the UAVs were added
    """
    seed = _check_seed(seed)
    _check_room(cfg)
    prob = _Problem(users_xy, cfg, seed)
    flat = _greedy_kernel(prob.users, prob.grid_xy, cfg.n_uavs, prob.cp, prob.ap, prob.rb_seed)
    return prob.grid[flat].copy()


def random_positions(users_xy: np.ndarray, cfg: MUNConfig, seed: int = 0) -> np.ndarray:
    """Random placement: ``n_uavs`` distinct intersections drawn uniformly (a floor for the
    tables; the users are only validated).

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :param seed: seed of ``np.random.default_rng``
    :return: ``(I, 2)`` int64 grid indices
    """
    seed = _check_seed(seed)
    _check_room(cfg)
    validate_users(users_xy, cfg)
    m = cfg.grid_m
    flat = np.random.default_rng(seed).choice(m * m, size=cfg.n_uavs, replace=False)
    return np.stack([flat // m, flat % m], axis=1).astype(np.int64)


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
                      starts: Optional[Sequence[np.ndarray]] = None) -> BestKnown:
    """The best placement we can find, with how it was found (see :func:`best_known_positions`).

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :param budget_s: wall-time cap of the local search's restarts after its first descent
        (s); the exhaustive search ignores it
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
    """
    t0 = time.perf_counter()
    seed = _check_seed(seed)
    if method not in BEST_KNOWN_METHODS:
        raise ValueError(f"method={method!r}: expected one of {BEST_KNOWN_METHODS}")
    if not (isinstance(budget_s, (int, float)) and budget_s > 0):
        raise ValueError(f"budget_s={budget_s!r}: must be a number > 0 (seconds)")
    if not (isinstance(max_restarts, int) and max_restarts >= 1):
        raise ValueError(f"max_restarts={max_restarts!r}: must be an int >= 1")
    _check_room(cfg)
    prob = _Problem(users_xy, cfg, seed)
    k = cfg.n_uavs
    ub = prob.upper_bound()
    greedy = _greedy_kernel(prob.users, prob.grid_xy, k, prob.cp, prob.ap,
                            prob.rb_seed)
    greedy = np.sort(greedy)
    best_val = prob.score(greedy)
    best_flat = greedy
    queued = []
    for pos in starts or ():
        pos = np.asarray(pos, dtype=np.int64)
        if pos.shape != (k, 2):
            raise ValueError(f"starts: a placement has shape {pos.shape}, expected ({k}, 2)")
        if np.any((pos < 0) | (pos >= cfg.grid_m)):
            raise ValueError(f"starts: {pos.tolist()} has indices outside [0, {cfg.grid_m - 1}]")
        flat = np.unique(prob.flat(pos))
        if flat.size == k:
            queued.append(flat)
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
    return BestKnown(prob.grid[np.sort(best_flat)].copy(), int(best_val), "local", best_val >= ub,
                     ub, n_scored, restarts, time.perf_counter() - t0)


def best_known_positions(users_xy: np.ndarray, cfg: MUNConfig, budget_s: float = 5.0,
                         seed: int = 0, method: str = "auto", max_restarts: int = 20,
                         starts: Optional[Sequence[np.ndarray]] = None) -> np.ndarray:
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
      cuts the descents short (``BestKnown.restarts < max_restarts`` without ``optimal``).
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
    :return: ``(I, 2)`` int64 grid indices, ascending flat index ``x * M + y``
    """
    return best_known_search(users_xy, cfg, budget_s=budget_s, seed=seed, method=method,
                             max_restarts=max_restarts, starts=starts).positions


# numba caches these kernels on disk but not the channel and association kernels they inline:
# recompile them when those modules change (see sb3_mun.common.numba_cache)
flush_if_dependencies_changed((_score, _score_set, _exhaustive_kernel, _hill_climb, _greedy_kernel),
                              (_channel_module, _association_module), "baselines")
