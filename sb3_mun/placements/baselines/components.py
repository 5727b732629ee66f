"""Component-local scoring under ``rb_model="full_load"``: the compiled kernels of the greedy
and of the hill climbing's rounds that re-associate only the coverage-graph components a
move changes (used by :class:`sb3_mun.placements.baselines.search._Problem`)."""

from __future__ import annotations


import numba as nb
import numpy as np

from sb3_mun.common.numba_cache import flush_if_dependencies_changed
from sb3_mun.core import association as _association_module
from sb3_mun.core import channel as _channel_module
from sb3_mun.core.association import associate_positions
from sb3_mun.placements import full_search as _full_search_module
from sb3_mun.placements.full_search import (
    _exhaustive_kernel,
    _score,
    _score_set,
)
from sb3_mun.placements.full_search import _greedy_kernel as _greedy_full
from sb3_mun.placements.full_search import _hill_climb as _hill_climb_full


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


# numba caches these kernels on disk but not the channel and association kernels they inline:
# recompile them when those modules change (see sb3_mun.common.numba_cache)
flush_if_dependencies_changed((_score, _score_set, _exhaustive_kernel, _hill_climb_full, _greedy_full,
                               _sub_served, _components, _eval_move, _greedy_local, _climb_round),
                              (_channel_module, _association_module, _full_search_module), "baselines")
