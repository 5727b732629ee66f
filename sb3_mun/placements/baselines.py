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

Speed. Under ``rb_model="full_load"`` the greedy and the hill climbing score a candidate by
associating only the connected components of the coverage graph it changes (exact: the
association decomposes over them, see :func:`_eval_move`), and keep the scores of candidates
whose components did not change; under ``"random"`` (one global RB stream) they associate
every candidate in full, so large scenarios are slow there.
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
from sb3_mun.core.association import FULL_LOAD, AssociationParams, associate_positions, served_count
from sb3_mun.core.geometry import check_grid_positions, check_users, grid_to_xy
from sb3_mun.placements import full_search as _full_search_module
from sb3_mun.placements.full_search import _Problem as _FullProblem
from sb3_mun.placements.full_search import (
    _exhaustive_kernel,
    _score,
    _score_set,
)
from sb3_mun.placements.full_search import _greedy_kernel as _greedy_full
from sb3_mun.placements.full_search import _hill_climb as _hill_climb_full
from sb3_mun.uds import validate_users

#: placements up to which ``best_known_positions(method="auto")`` enumerates all of them
#: (3 UAVs on 11 x 11 = 287,980; 4 UAVs = 8.5 M go to the local search)
MAX_EXHAUSTIVE = 2_000_000

BEST_KNOWN_METHODS = ("auto", "exhaustive", "local")

#: user-UAV pairs from which the hill climbing scores by components (below, e.g. the paper's
#: 100 users and 2-6 UAVs, one full association per candidate is faster; the result is the same)
LOCAL_CLIMB_MIN_PAIRS = 2_000

#: wall-time cap of the local search's first descent (s): it binds only on large scenarios
#: (e.g. 64 UAVs on 51 x 51 intersections); the paper's 11 x 11 descents take milliseconds
DESCENT_BUDGET_S = 30.0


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
    users = check_users(users_xy, cfg.side_m, "users_xy")
    pos = np.asarray(positions)
    pos = check_grid_positions(pos, pos.shape[0] if pos.ndim == 2 else 0, cfg.grid_m, "positions")
    return served_count(users, grid_to_xy(pos, cfg), cfg, np.random.default_rng(seed))


class _Problem(_FullProblem):
    """The compiled kernels' view of one (UD, config): users, intersections, coverage bits,
    and under full load the coverage lists of component-local scoring."""

    def __init__(self, users_xy: np.ndarray, cfg: MUNConfig, seed: int) -> None:
        super().__init__(users_xy, cfg, seed)
        self.local = AssociationParams.from_config(cfg).rb_mode == FULL_LOAD  # component-local scoring (see _eval_move)
        if self.local:
            self.cov_ptr, self.cov_users, self.pu_ptr, self.pu_pts = _cover_lists(
                self.users, self.grid_xy, cfg.coverage_radius_m)

    def greedy(self) -> np.ndarray:
        """The greedy placement's flat indices, in the order the UAVs were added."""
        if self.local:
            return _greedy_local(self.users, self.grid_xy, self.cfg.n_uavs, self.cov_ptr, self.cov_users,
                                 self.pu_ptr, self.pu_pts, self.caps, self.cp, self.ap)
        return _greedy_full(self.users, self.grid_xy, self.cfg.n_uavs, self.cp, self.ap, self.rb_seed)

    def hill_climb(self, start: np.ndarray, deadline: float = math.inf):
        """One descent from ``start`` (flat indices) until no move improves or, under full
        load with at least :data:`LOCAL_CLIMB_MIN_PAIRS` user-UAV pairs (component-local
        rounds), until ``time.perf_counter()`` passes ``deadline`` after a round; smaller
        problems run the full-association descent (same result, faster there, never cut).

        :return: the value and set (ascending) reached, the placements scored and whether
            the descent ended in a local optimum (``False``: cut by ``deadline``)
        """
        if not self.local or self.users.shape[0] * self.cfg.n_uavs < LOCAL_CLIMB_MIN_PAIRS:
            val, cur, n = _hill_climb_full(self.users, self.grid_xy, self.bits, self.caps, self.cfg.grid_m,
                                           start, self.cp, self.ap, self.rb_seed)
            return int(val), cur, int(n), True
        cur = np.sort(np.asarray(start, dtype=np.int64))
        n_scored = 1
        while True:
            improved, cur, val, n = _climb_round(self.users, self.grid_xy, self.bits, self.caps,
                                                 self.cfg.grid_m, cur, self.cov_ptr, self.cov_users,
                                                 self.cp, self.ap)
            n_scored += int(n)
            if not improved:
                return int(val), cur, n_scored, True
            if time.perf_counter() >= deadline:
                return int(val), cur, n_scored, False


# --------------------------------------------------------------------------- local scoring
# Under rb_model="full_load" the association decomposes over the connected components of the
# user-UAV coverage graph (a user and a UAV are linked iff the UAV covers the user):
# - a user's SINRs, RBs needed and ranking read only the UAVs that cover it (the link sums the
#   covering UAVs' received powers in sorted order, so the SINR does not depend on the UAV
#   order; SINR ties are broken by the UAVs' relative order, kept in every component);
# - in round k a request changes only the RBs left at the UAV it asks, and the requests to one
#   UAV are processed in descending SINR, ties by ascending user index: the same relative order
#   whether the round holds the other components' requests or not (the sort is stable and a
#   component lists its users ascending).
# So the served count of a placement is the sum over its components, and a move (UAVs removed,
# UAVs added) changes only the components holding a removed UAV or a user an added UAV covers.
# Under rb_model="random" every request draws from one global random stream, so nothing
# decomposes: the searches then score full associations (_greedy_full, _hill_climb_full).

#: value of :func:`_eval_move` for a move its bound rules out
_PRUNED = -(2**62)


@nb.njit(cache=True)
def _cover_lists(users: np.ndarray, grid_xy: np.ndarray, radius_m: float):
    """Per intersection the users it covers (CSR ``ptr (P+1,)``, ``users``, ascending), and per
    user the intersections covering it (CSR, ascending); coverage as :func:`_coverage_bits`."""
    n_users, n_points = users.shape[0], grid_xy.shape[0]
    r2 = radius_m * radius_m
    cnt = np.zeros(n_points + 1, dtype=np.int64)
    per_user = np.zeros(n_users + 1, dtype=np.int64)
    for p in range(n_points):
        for u in range(n_users):
            dx = users[u, 0] - grid_xy[p, 0]
            dy = users[u, 1] - grid_xy[p, 1]
            if dx * dx + dy * dy <= r2:
                cnt[p + 1] += 1
                per_user[u + 1] += 1
    for p in range(n_points):
        cnt[p + 1] += cnt[p]
    for u in range(n_users):
        per_user[u + 1] += per_user[u]
    cov = np.empty(cnt[n_points], dtype=np.int64)
    pts = np.empty(per_user[n_users], dtype=np.int64)
    fill_u = per_user[:-1].copy()
    for p in range(n_points):
        t = cnt[p]
        for u in range(n_users):
            dx = users[u, 0] - grid_xy[p, 0]
            dy = users[u, 1] - grid_xy[p, 1]
            if dx * dx + dy * dy <= r2:
                cov[t] = u
                t += 1
                pts[fill_u[u]] = p
                fill_u[u] += 1
    return cnt, cov, per_user, pts


@nb.njit(cache=True)
def _sub_served(users, grid_xy, sub_users, n_su, sub_pts, n_sp, cp, ap) -> int:
    """Served users of the association of users ``sub_users[:n_su]`` (ascending) with UAVs at
    intersections ``sub_pts[:n_sp]`` (in this order); full load, so no RB seed."""
    if n_su == 0 or n_sp == 0:
        return 0
    uxy = np.empty((n_su, 2))
    for t in range(n_su):
        uxy[t, 0] = users[sub_users[t], 0]
        uxy[t, 1] = users[sub_users[t], 1]
    pxy = np.empty((n_sp, 2))
    for t in range(n_sp):
        pxy[t, 0] = grid_xy[sub_pts[t], 0]
        pxy[t, 1] = grid_xy[sub_pts[t], 1]
    serving, _ = associate_positions(uxy, pxy, cp, ap, 0)
    n = 0
    for t in range(n_su):
        if serving[t] >= 0:
            n += 1
    return n


@nb.njit(cache=True)
def _find(parent, j):
    while parent[j] != j:
        parent[j] = parent[parent[j]]
        j = parent[j]
    return j


@nb.njit(cache=True)
def _components(pts, keys, users, grid_xy, cov_ptr, cov_users, caps, cp, ap):
    """The connected components of the placement with UAV ``j`` at intersection ``pts[j]``,
    UAVs ordered by ``keys`` (ascending) in every association.

    :return: ``uav_comp (I,)``, ``user_comp (U,)`` (-1: covered by no UAV), the users of each
        component (CSR ``cu_ptr``, ``cu``, ascending), its UAVs (CSR ``cv_ptr``, ``cv``,
        ascending key), its served users and its capacity ``sum_j min(n_rb, covered by j)``
    """
    n = pts.shape[0]
    n_users = users.shape[0]
    parent = np.arange(n)
    owner = np.full(n_users, -1, dtype=np.int64)
    for j in range(n):
        p = pts[j]
        for t in range(cov_ptr[p], cov_ptr[p + 1]):
            u = cov_users[t]
            o = owner[u]
            if o < 0:
                owner[u] = j
            else:
                a, b = _find(parent, j), _find(parent, o)
                if a != b:
                    parent[max(a, b)] = min(a, b)
    uav_comp = np.empty(n, dtype=np.int64)
    comp_of_root = np.full(n, -1, dtype=np.int64)
    n_comp = 0
    for j in range(n):
        r = _find(parent, j)
        if comp_of_root[r] < 0:
            comp_of_root[r] = n_comp
            n_comp += 1
        uav_comp[j] = comp_of_root[r]
    user_comp = np.full(n_users, -1, dtype=np.int64)
    cu_ptr = np.zeros(n_comp + 1, dtype=np.int64)
    for u in range(n_users):
        if owner[u] >= 0:
            c = uav_comp[owner[u]]
            user_comp[u] = c
            cu_ptr[c + 1] += 1
    for c in range(n_comp):
        cu_ptr[c + 1] += cu_ptr[c]
    cu = np.empty(cu_ptr[n_comp], dtype=np.int64)
    fill = cu_ptr[:-1].copy()
    for u in range(n_users):
        c = user_comp[u]
        if c >= 0:
            cu[fill[c]] = u
            fill[c] += 1
    cv_ptr = np.zeros(n_comp + 1, dtype=np.int64)
    for j in range(n):
        cv_ptr[uav_comp[j] + 1] += 1
    for c in range(n_comp):
        cv_ptr[c + 1] += cv_ptr[c]
    cv = np.empty(n, dtype=np.int64)
    fill = cv_ptr[:-1].copy()
    for j in np.argsort(keys, kind="mergesort"):
        c = uav_comp[j]
        cv[fill[c]] = j
        fill[c] += 1
    served = np.zeros(n_comp, dtype=np.int64)
    cap = np.zeros(n_comp, dtype=np.int64)
    sub_pts = np.empty(n, dtype=np.int64)
    for c in range(n_comp):
        m = 0
        for t in range(cv_ptr[c], cv_ptr[c + 1]):
            sub_pts[m] = pts[cv[t]]
            cap[c] += caps[pts[cv[t]]]
            m += 1
        served[c] = _sub_served(users, grid_xy, cu[cu_ptr[c]:cu_ptr[c + 1]], cu_ptr[c + 1] - cu_ptr[c],
                                sub_pts, m, cp, ap)
    return uav_comp, user_comp, cu_ptr, cu, cv_ptr, cv, served, cap


@nb.njit(cache=True)
def _eval_move(comps, pts, keys, removed, n_removed, added, added_keys, n_added, total, threshold,
               users, grid_xy, cov_ptr, cov_users, caps, cp, ap, ws_comp, ws_user, ws_buf, tick):
    """Served users of the placement ``comps`` describes (``total`` served) with UAVs
    ``removed[:n_removed]`` (indices into ``pts``) taken away and UAVs at intersections
    ``added[:n_added]`` (with ``added_keys``) put in: the components holding a removed UAV or
    a user an added UAV covers are associated again, together, the others keep their count.

    Returns :data:`_PRUNED` (nothing associated) if ``total - served(those components) +
    min(their users and the added UAVs' users, their capacity)`` is at most ``threshold``.
    ``ws_comp`` (>= I), ``ws_user`` (U) are stamp arrays, ``ws_buf`` (U) a buffer and
    ``tick`` a one-element counter that stamps this call.
    """
    uav_comp, user_comp, cu_ptr, cu, cv_ptr, cv, served, cap = comps
    tick[0] += 1
    stamp = tick[0]
    n_dirty = 0
    dirty = np.empty(n_removed + 64, dtype=np.int64)
    for r in range(n_removed):
        c = uav_comp[removed[r]]
        if ws_comp[c] != stamp:
            ws_comp[c] = stamp
            if n_dirty == dirty.shape[0]:
                dirty = np.concatenate((dirty, np.empty(dirty.shape[0], dtype=np.int64)))
            dirty[n_dirty] = c
            n_dirty += 1
    n_su = 0
    for a in range(n_added):
        p = added[a]
        for t in range(cov_ptr[p], cov_ptr[p + 1]):
            u = cov_users[t]
            c = user_comp[u]
            if c < 0:
                if ws_user[u] != stamp:
                    ws_user[u] = stamp
                    ws_buf[n_su] = u
                    n_su += 1
            elif ws_comp[c] != stamp:
                ws_comp[c] = stamp
                if n_dirty == dirty.shape[0]:
                    dirty = np.concatenate((dirty, np.empty(dirty.shape[0], dtype=np.int64)))
                dirty[n_dirty] = c
                n_dirty += 1
    served_d = 0
    n_users_d = n_su
    cap_d = 0
    n_sp = n_added
    for d in range(n_dirty):
        c = dirty[d]
        served_d += served[c]
        cap_d += cap[c]
        n_users_d += cu_ptr[c + 1] - cu_ptr[c]
        n_sp += cv_ptr[c + 1] - cv_ptr[c]
    for r in range(n_removed):
        cap_d -= caps[pts[removed[r]]]
    for a in range(n_added):
        cap_d += caps[added[a]]
    if total - served_d + min(n_users_d, cap_d) <= threshold:
        return _PRUNED
    for d in range(n_dirty):
        c = dirty[d]
        for t in range(cu_ptr[c], cu_ptr[c + 1]):
            ws_buf[n_su] = cu[t]
            n_su += 1
    sub_users = np.sort(ws_buf[:n_su])
    sub_pts = np.empty(n_sp, dtype=np.int64)
    sub_keys = np.empty(n_sp, dtype=np.int64)
    m = 0
    for d in range(n_dirty):
        c = dirty[d]
        for t in range(cv_ptr[c], cv_ptr[c + 1]):
            j = cv[t]
            gone = False
            for r in range(n_removed):
                if removed[r] == j:
                    gone = True
            if not gone:
                sub_pts[m] = pts[j]
                sub_keys[m] = keys[j]
                m += 1
    for a in range(n_added):
        sub_pts[m] = added[a]
        sub_keys[m] = added_keys[a]
        m += 1
    for i in range(1, m):  # insertion sort by key (few UAVs)
        kp, kk = sub_pts[i], sub_keys[i]
        pos = i
        while pos > 0 and sub_keys[pos - 1] > kk:
            sub_pts[pos] = sub_pts[pos - 1]
            sub_keys[pos] = sub_keys[pos - 1]
            pos -= 1
        sub_pts[pos] = kp
        sub_keys[pos] = kk
    return total - served_d + _sub_served(users, grid_xy, sub_users, n_su, sub_pts, m, cp, ap)


@nb.njit(cache=True)
def _greedy_local(users, grid_xy, n_uavs, cov_ptr, cov_users, pu_ptr, pu_pts, caps, cp, ap):
    """:func:`_greedy_full` under full load with component-local scoring: a candidate's gain
    (served with it minus served without) is kept while no user it covers joins the
    component of a UAV placed since; only the other candidates are associated again."""
    n_points = grid_xy.shape[0]
    n_users = users.shape[0]
    chosen = np.empty(n_uavs, dtype=np.int64)
    used = np.zeros(n_points, dtype=np.bool_)
    gain = np.zeros(n_points, dtype=np.int64)
    stale = np.ones(n_points, dtype=np.bool_)
    ws_comp = np.zeros(n_uavs + 1, dtype=np.int64)
    ws_user = np.zeros(n_users, dtype=np.int64)
    ws_buf = np.empty(n_users, dtype=np.int64)
    tick = np.zeros(1, dtype=np.int64)
    removed = np.empty(0, dtype=np.int64)
    added = np.empty(1, dtype=np.int64)
    added_key = np.empty(1, dtype=np.int64)
    keys = np.arange(n_uavs + 1)
    comps = _components(chosen[:0], keys[:0], users, grid_xy, cov_ptr, cov_users, caps, cp, ap)
    total = 0
    for k in range(n_uavs):
        added_key[0] = k  # the candidate comes last in the addition order
        best_val = -1
        best_p = -1
        for p in range(n_points):
            if used[p]:
                continue
            if stale[p]:
                added[0] = p
                v = _eval_move(comps, chosen[:k], keys[:k], removed, 0, added, added_key, 1, total,
                               -1, users, grid_xy, cov_ptr, cov_users, caps, cp, ap,
                               ws_comp, ws_user, ws_buf, tick)
                gain[p] = v - total
                stale[p] = False
            if total + gain[p] > best_val:
                best_val = total + gain[p]
                best_p = p
        chosen[k] = best_p
        used[best_p] = True
        comps = _components(chosen[:k + 1], keys[:k + 1], users, grid_xy, cov_ptr, cov_users,
                            caps, cp, ap)
        total = best_val
        uav_comp, cu_ptr, cu = comps[0], comps[2], comps[3]
        c = uav_comp[k]
        for t in range(cu_ptr[c], cu_ptr[c + 1]):
            u = cu[t]
            for s in range(pu_ptr[u], pu_ptr[u + 1]):
                stale[pu_pts[s]] = True
    return chosen


@nb.njit(cache=True)
def _climb_round(users, grid_xy, bits, caps, grid_m, cur, cov_ptr, cov_users, cp, ap):
    """One round of :func:`_hill_climb_full` under full load from the set ``cur`` (ascending),
    with component-local scoring (same moves, same order, same result): the best relocation
    if one improves, else the first improving pair shift.

    Relocating UAV ``s`` to ``p`` is scored as ``score(without s) + gain(p)`` when ``p``
    covers no user of ``s``'s component (``gain(p)``, the change of adding ``p``, is then the
    same for every such ``s``), else by associating the components involved. In the pair
    phase, entered only when no relocation improves, a pair whose two moves touch disjoint
    components and users changes the served count by the sum of two relocations, neither
    positive: it is not scored; nor are pairs where one UAV stays (a relocation).

    :return: whether a move improved, the set after it (ascending), its served count and
        the placements scored
    """
    k = cur.shape[0]
    n_points = caps.shape[0]
    n_users = users.shape[0]
    n_words = bits.shape[1]
    cur = cur.copy()
    n_scored = 0
    used = np.zeros(n_points, dtype=np.bool_)
    ws_comp = np.zeros(k + 1, dtype=np.int64)
    ws_user = np.zeros(n_users, dtype=np.int64)
    ws_buf = np.empty(n_users, dtype=np.int64)
    tick = np.zeros(1, dtype=np.int64)
    removed = np.empty(2, dtype=np.int64)
    added = np.empty(2, dtype=np.int64)
    added_keys = np.empty(2, dtype=np.int64)
    base = np.empty(k, dtype=np.int64)
    g = np.zeros(n_points, dtype=np.int64)
    g_done = np.zeros(n_points, dtype=np.bool_)
    gub = np.zeros(n_points, dtype=np.int64)
    tp_ptr = np.zeros(n_points + 1, dtype=np.int64)
    tp = np.empty(n_points * min(k, 8), dtype=np.int64)
    t_mark = np.full(k + 1, -1, dtype=np.int64)
    comps = _components(cur, cur, users, grid_xy, cov_ptr, cov_users, caps, cp, ap)
    uav_comp, user_comp, cu_ptr, cu, cv_ptr, cv, served, cap = comps
    val = 0
    for c in range(served.shape[0]):
        val += served[c]
    for p in range(n_points):
        used[p] = False
    for t in range(k):
        used[cur[t]] = True
    # per intersection: the components its users belong to, and a bound on its gain
    m = 0
    for p in range(n_points):
        tp_ptr[p] = m
        n_new = 0
        n_u = 0
        c_sum = caps[p]
        s_sum = 0
        for t in range(cov_ptr[p], cov_ptr[p + 1]):
            c = user_comp[cov_users[t]]
            if c < 0:
                n_new += 1
            elif t_mark[c] != p:
                t_mark[c] = p
                if m == tp.shape[0]:
                    tp = np.concatenate((tp, np.empty(tp.shape[0], dtype=np.int64)))
                tp[m] = c
                m += 1
                n_u += cu_ptr[c + 1] - cu_ptr[c]
                c_sum += cap[c]
                s_sum += served[c]
        gub[p] = min(n_u + n_new, c_sum) - s_sum
        g_done[p] = False
    tp_ptr[n_points] = m
    for c in range(k + 1):
        t_mark[c] = -1
    for s in range(k):
        removed[0] = s
        base[s] = _eval_move(comps, cur, cur, removed, 1, added, added_keys, 0, val, -1,
                             users, grid_xy, cov_ptr, cov_users, caps, cp, ap,
                             ws_comp, ws_user, ws_buf, tick)
    best_val = val
    best_s = -1
    best_p = -1
    for s in range(k):
        cs = uav_comp[s]
        removed[0] = s
        for p in range(n_points):
            if used[p]:
                continue
            special = False
            for t in range(tp_ptr[p], tp_ptr[p + 1]):
                if tp[t] == cs:
                    special = True
            if special:
                added[0] = p
                added_keys[0] = p
                v = _eval_move(comps, cur, cur, removed, 1, added, added_keys, 1, val, best_val,
                               users, grid_xy, cov_ptr, cov_users, caps, cp, ap,
                               ws_comp, ws_user, ws_buf, tick)
                if v == _PRUNED:
                    continue
            else:
                if base[s] + gub[p] <= best_val:
                    continue
                if not g_done[p]:
                    added[0] = p
                    added_keys[0] = p
                    g[p] = _eval_move(comps, cur, cur, removed, 0, added, added_keys, 1, val, -1,
                                      users, grid_xy, cov_ptr, cov_users, caps, cp, ap,
                                      ws_comp, ws_user, ws_buf, tick) - val
                    g_done[p] = True
                v = base[s] + g[p]
            n_scored += 1
            if v > best_val:
                best_val = v
                best_s = s
                best_p = p
    if best_s >= 0:
        cur[best_s] = best_p
        return True, np.sort(cur), best_val, n_scored
    for a in range(k - 1):
        for b in range(a + 1, k):
            xa, ya = cur[a] // grid_m, cur[a] % grid_m
            xb, yb = cur[b] // grid_m, cur[b] % grid_m
            ca, cb = uav_comp[a], uav_comp[b]
            for da in range(9):
                if da == 4:  # a stays: a relocation of b, none improves
                    continue
                nxa, nya = xa + da // 3 - 1, ya + da % 3 - 1
                if nxa < 0 or nya < 0 or nxa >= grid_m or nya >= grid_m:
                    continue
                pa = nxa * grid_m + nya
                if used[pa]:
                    continue
                for db in range(9):
                    if db == 4:
                        continue
                    nxb, nyb = xb + db // 3 - 1, yb + db % 3 - 1
                    if nxb < 0 or nyb < 0 or nxb >= grid_m or nyb >= grid_m:
                        continue
                    pb = nxb * grid_m + nyb
                    if pb == pa or used[pb]:
                        continue
                    # do the moves touch a common component or user?
                    shared = ca == cb
                    for t in range(tp_ptr[pb], tp_ptr[pb + 1]):
                        if tp[t] == ca:
                            shared = True
                    for t in range(tp_ptr[pa], tp_ptr[pa + 1]):
                        c = tp[t]
                        if c == cb:
                            shared = True
                        for t2 in range(tp_ptr[pb], tp_ptr[pb + 1]):
                            if tp[t2] == c:
                                shared = True
                    if not shared:
                        for w in range(n_words):
                            if bits[pa, w] & bits[pb, w]:
                                shared = True
                                break
                    if not shared:
                        continue
                    removed[0] = a
                    removed[1] = b
                    added[0] = pa
                    added[1] = pb
                    added_keys[0] = pa
                    added_keys[1] = pb
                    v = _eval_move(comps, cur, cur, removed, 2, added, added_keys, 2, val, val,
                                   users, grid_xy, cov_ptr, cov_users, caps, cp, ap,
                                   ws_comp, ws_user, ws_buf, tick)
                    if v == _PRUNED:
                        continue
                    n_scored += 1
                    if v > val:
                        cur[a] = pa
                        cur[b] = pb
                        return True, np.sort(cur), v, n_scored
    return False, cur, val, n_scored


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
    return prob.grid[prob.greedy()].copy()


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


# numba caches these kernels on disk but not the channel and association kernels they inline:
# recompile them when those modules change (see sb3_mun.common.numba_cache)
flush_if_dependencies_changed((_score, _score_set, _exhaustive_kernel, _hill_climb_full, _greedy_full,
                               _sub_served, _components, _eval_move, _greedy_local, _climb_round),
                              (_channel_module, _association_module, _full_search_module), "baselines")
