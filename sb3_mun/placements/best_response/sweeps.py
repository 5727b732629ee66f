"""The compiled best-response sweeps scored by the whole network's served users: a UAV's
candidates by the coverage components they touch (:func:`closure`, then the component-local
scoring of :mod:`sb3_mun.placements.baselines.components`), or by full associations."""

from __future__ import annotations

import numba as nb
import numpy as np

from sb3_mun.core.geometry import MOVES
from sb3_mun.placements.baselines.components import _PRUNED, _components, _eval_move
from sb3_mun.placements.full_search import _score


@nb.njit(cache=True)
def uav_lists(pts, n_points):
    """Per intersection a linked list of the UAVs on it: ``head (P,)`` (first UAV, -1: none)
    and ``nxt (I,)`` (the next UAV on the same intersection, -1: last)."""
    head = np.full(n_points, -1, dtype=np.int64)
    nxt = np.full(pts.shape[0], -1, dtype=np.int64)
    for j in range(pts.shape[0] - 1, -1, -1):
        nxt[j] = head[pts[j]]
        head[pts[j]] = j
    return head, nxt


@nb.njit(cache=True)
def add_covered(q, cov_ptr, cov_users, seen, stamp, buf, n) -> int:
    """Append to ``buf[n:]`` the users intersection ``q`` covers that ``seen`` does not yet
    hold at ``stamp`` (and stamp them); the new length."""
    for t in range(cov_ptr[q], cov_ptr[q + 1]):
        u = cov_users[t]
        if seen[u] != stamp:
            seen[u] = stamp
            buf[n] = u
            n += 1
    return n


@nb.njit(cache=True)
def only_covered_by(d, cov_ptr, cov_users, cnt, mark, stamp) -> int:
    """Users intersection ``d`` covers that no UAV but the deciding one covers: ``cnt`` counts
    every UAV covering a user, ``mark[u] == stamp`` the users the deciding UAV covers now."""
    n = 0
    for t in range(cov_ptr[d], cov_ptr[d + 1]):
        u = cov_users[t]
        if cnt[u] - (1 if mark[u] == stamp else 0) == 0:
            n += 1
    return n


@nb.njit(cache=True)
def move_uav(i, d, pts, cnt, occ, head, nxt, cov_ptr, cov_users):
    """Move UAV ``i`` to intersection ``d``: the coverage counts of the users of the two discs,
    the intersections' UAV counts and lists, its position."""
    cur = pts[i]
    for t in range(cov_ptr[cur], cov_ptr[cur + 1]):
        cnt[cov_users[t]] -= 1
    for t in range(cov_ptr[d], cov_ptr[d + 1]):
        cnt[cov_users[t]] += 1
    occ[cur] -= 1
    occ[d] += 1
    if head[cur] == i:
        head[cur] = nxt[i]
    else:
        j = head[cur]
        while nxt[j] != i:
            j = nxt[j]
        nxt[j] = nxt[i]
    nxt[i] = head[d]
    head[d] = i
    pts[i] = d


@nb.njit(cache=True)
def candidates(reach):
    """Grid steps ``(C, 2)`` a UAV considers: the four moves of :data:`MOVES` for ``reach=1``,
    else every intersection within ``reach`` cells along both axes (itself excluded)."""
    if reach == 1:
        return MOVES[:4].copy()
    out = np.empty(((2 * reach + 1) ** 2 - 1, 2), dtype=np.int64)
    c = 0
    for dx in range(-reach, reach + 1):
        for dy in range(-reach, reach + 1):
            if dx != 0 or dy != 0:
                out[c, 0] = dx
                out[c, 1] = dy
                c += 1
    return out


@nb.njit(cache=True)
def closure(i, pts, head, nxt, grid_m, steps, cov_ptr, cov_users, pu_ptr, pu_pts, user_seen, uav_seen,
             stamp, user_queue, uav_queue):
    """The UAVs (ascending) of every coverage component that holds UAV ``i`` or a user one of
    its candidate intersections covers: a breadth-first search over the coverage graph from
    them (a UAV's users; a user's covering intersections and the UAVs on them, ``head`` /
    ``nxt``: per intersection a linked list of its UAVs)."""
    n_uq = 0
    n_vq = 1
    uav_queue[0] = i
    uav_seen[i] = stamp
    cur = pts[i]
    x, y = cur // grid_m, cur % grid_m
    for a in range(-1, steps.shape[0]):
        if a < 0:
            q = cur
        else:
            nx, ny = x + steps[a, 0], y + steps[a, 1]
            if nx < 0 or ny < 0 or nx >= grid_m or ny >= grid_m:
                continue
            q = nx * grid_m + ny
        n_uq = add_covered(q, cov_ptr, cov_users, user_seen, stamp, user_queue, n_uq)
    hu = 0
    hv = 0
    while hu < n_uq or hv < n_vq:
        if hv < n_vq:
            j = uav_queue[hv]
            hv += 1
            n_uq = add_covered(pts[j], cov_ptr, cov_users, user_seen, stamp, user_queue, n_uq)
        else:
            u = user_queue[hu]
            hu += 1
            for t in range(pu_ptr[u], pu_ptr[u + 1]):
                j = head[pu_pts[t]]
                while j >= 0:
                    if uav_seen[j] != stamp:
                        uav_seen[j] = stamp
                        uav_queue[n_vq] = j
                        n_vq += 1
                    j = nxt[j]
    return np.sort(uav_queue[:n_vq])


@nb.njit(cache=True)
def exact_sweep(pts, grid_m, users, grid_xy, cov_ptr, cov_users, pu_ptr, pu_pts, caps, cp, ap, rb_seed, local,
           cnt, occ, mark, tick, total, actions, reach):
    """One best-response sweep over the UAVs in UAV order, in place.

    :param pts: flat intersection ``x * M + y`` of each UAV ``(I,)``, updated
    :param local: score by coverage components (full load) instead of full associations: a
        UAV's candidates by the components :func:`closure` finds, associated alone
    :param cnt: per user, the UAVs covering it ``(U,)``, updated
    :param occ: per intersection, the UAVs on it ``(P,)``, updated
    :param mark: per user, a stamp ``(U,)``; ``tick`` a one-element counter
    :param total: served users of ``pts``
    :param actions: ``(I,)`` out: each UAV's candidate (index into :func:`candidates`, -1: stays)
    :param reach: the candidates (:func:`candidates`)
    :return: served users after the sweep, and the UAVs that moved
    """
    n = pts.shape[0]
    n_users = users.shape[0]
    removed = np.empty(1, dtype=np.int64)
    added = np.empty(1, dtype=np.int64)
    added_key = np.empty(1, dtype=np.int64)
    ws_comp = np.zeros(n + 1, dtype=np.int64)
    ws_user = np.zeros(n_users, dtype=np.int64)
    ws_buf = np.empty(n_users, dtype=np.int64)
    ws_tick = np.zeros(1, dtype=np.int64)
    trial = pts.copy()
    steps = candidates(reach)
    head, nxt = uav_lists(pts, grid_xy.shape[0])
    user_seen = np.zeros(n_users, dtype=np.int64)
    uav_seen = np.zeros(n, dtype=np.int64)
    user_queue = np.empty(n_users, dtype=np.int64)
    uav_queue = np.empty(n, dtype=np.int64)
    n_moved = 0
    for i in range(n):
        cur = pts[i]
        x, y = cur // grid_m, cur % grid_m
        tick[0] += 1
        stamp = tick[0]
        if local:  # the components UAV i's choice touches, and their association
            sub = closure(i, pts, head, nxt, grid_m, steps, cov_ptr, cov_users, pu_ptr, pu_pts, user_seen,
                           uav_seen, stamp, user_queue, uav_queue)
            sub_pts = pts[sub]
            comps = _components(sub_pts, sub, users, grid_xy, cov_ptr, cov_users, caps, cp, ap)
            i_sub = np.searchsorted(sub, i)
        uniq_stay = 0
        for t in range(cov_ptr[cur], cov_ptr[cur + 1]):
            u = cov_users[t]
            mark[u] = stamp
            if cnt[u] == 1:
                uniq_stay += 1
        best_a = -1
        best_v = total
        best_uniq = uniq_stay
        for a in range(steps.shape[0]):
            nx, ny = x + steps[a, 0], y + steps[a, 1]
            if nx < 0 or ny < 0 or nx >= grid_m or ny >= grid_m:
                continue
            d = nx * grid_m + ny
            if occ[d] > 0:
                continue
            if local:
                removed[0] = i_sub
                added[0] = d
                added_key[0] = i
                v = _eval_move(comps, sub_pts, sub, removed, 1, added, added_key, 1, total, best_v - 1,
                               users, grid_xy, cov_ptr, cov_users, caps, cp, ap,
                               ws_comp, ws_user, ws_buf, ws_tick)
                if v == _PRUNED:
                    continue
            else:
                trial[i] = d
                v = _score(users, trial, grid_xy, cp, ap, rb_seed)
                trial[i] = cur
            if v < best_v:
                continue
            uniq = only_covered_by(d, cov_ptr, cov_users, cnt, mark, stamp)
            if v > best_v or uniq > best_uniq:
                best_a = a
                best_v = v
                best_uniq = uniq
        actions[i] = best_a
        if best_a >= 0:
            d = (x + steps[best_a, 0]) * grid_m + (y + steps[best_a, 1])
            move_uav(i, d, pts, cnt, occ, head, nxt, cov_ptr, cov_users)
            trial[i] = d
            total = best_v
            n_moved += 1
    return total, n_moved
