"""The compiled best-response sweep scored by what a UAV hears of: the UAVs near it that
cover a user of one of its candidate discs, and their users, associated alone."""

from __future__ import annotations

import numba as nb
import numpy as np

from sb3_mun.core.association import associate_positions
from sb3_mun.placements.best_response.sweeps import add_covered, candidates, move_uav, only_covered_by, uav_lists


@nb.njit(cache=True)
def heard_set(i, pts, head, nxt, grid_m, span, cov_ptr, cov_users, candidates_pts, n_cand, user_seen, stamp,
           ubuf, jbuf):
    """What UAV ``i`` hears of: the users its candidates ``candidates_pts[:n_cand]`` cover,
    the UAVs within ``span`` intersections along both axes that cover one of them (and ``i``),
    and those UAVs' users.

    :return: the UAVs (ascending) and the users (ascending)
    """
    n_u = 0
    for c in range(n_cand):
        n_u = add_covered(candidates_pts[c], cov_ptr, cov_users, user_seen, stamp, ubuf, n_u)
    cur = pts[i]
    x, y = cur // grid_m, cur % grid_m
    n_j = 0
    for px in range(max(0, x - span), min(grid_m, x + span + 1)):
        for py in range(max(0, y - span), min(grid_m, y + span + 1)):
            p = px * grid_m + py
            j = head[p]
            if j < 0:
                continue
            touches = False
            for s in range(cov_ptr[p], cov_ptr[p + 1]):
                if user_seen[cov_users[s]] == stamp:
                    touches = True
                    break
            while j >= 0:
                if touches or j == i:
                    jbuf[n_j] = j
                    n_j += 1
                j = nxt[j]
    heard = np.sort(jbuf[:n_j])
    for t in range(n_j):
        n_u = add_covered(pts[heard[t]], cov_ptr, cov_users, user_seen, stamp, ubuf, n_u)
    return heard, np.sort(ubuf[:n_u])


@nb.njit(cache=True)
def heard_association(i, d, heard, sub_users, pts, users, grid_xy, cp, ap):
    """Served users among ``sub_users`` associated with the UAVs ``heard`` (UAV order), UAV
    ``i`` at intersection ``d``; and the serving index into ``heard`` of each of ``sub_users``."""
    n_u = sub_users.shape[0]
    if n_u == 0:
        return 0, np.empty(0, dtype=np.int64)
    uxy = np.empty((n_u, 2))
    for t in range(n_u):
        uxy[t, 0] = users[sub_users[t], 0]
        uxy[t, 1] = users[sub_users[t], 1]
    pxy = np.empty((heard.shape[0], 2))
    for t in range(heard.shape[0]):
        q = d if heard[t] == i else pts[heard[t]]
        pxy[t, 0] = grid_xy[q, 0]
        pxy[t, 1] = grid_xy[q, 1]
    serving, _ = associate_positions(uxy, pxy, cp, ap, 0)
    n = 0
    for t in range(n_u):
        if serving[t] >= 0:
            n += 1
    return n, serving


@nb.njit(cache=True)
def heard_sweep(pts, grid_m, span, users, grid_xy, cov_ptr, cov_users, cp, ap, cnt, occ, mark, tick,
                  actions, reach, shortlist, rotate=0, offset=0):
    """:func:`sb3_mun.placements.best_response.sweeps.exact_sweep` with each candidate scored by :func:`heard_association` (what the UAV
    hears of) instead of the whole network's served users; the same ties and moves. With
    ``shortlist >= 0`` only the four neighbouring intersections and the ``shortlist`` farther
    candidates that cover the most users it could serve without taking them from another UAV
    (users unserved, or served by it, where it stands) are scored, and ``rotate`` more of the
    farther ones in that order, taken in turn: those from ``offset * rotate`` on (modulo the
    candidates left after the shortlist), so that successive sweeps (``offset`` 0, 1, 2, ...)
    score every candidate."""
    n = pts.shape[0]
    n_users = users.shape[0]
    steps = candidates(reach)
    head, nxt = uav_lists(pts, grid_xy.shape[0])
    user_seen = np.zeros(n_users, dtype=np.int64)
    ubuf = np.empty(n_users, dtype=np.int64)
    jbuf = np.empty(n, dtype=np.int64)
    cand = np.empty(steps.shape[0] + 1, dtype=np.int64)
    cand_a = np.empty(steps.shape[0] + 1, dtype=np.int64)
    far = np.empty(steps.shape[0], dtype=np.int64)  # the shortlist's far candidates, and their keys
    far_a = np.empty(steps.shape[0], dtype=np.int64)
    fk = np.empty(steps.shape[0], dtype=np.int64)
    n_moved = 0
    for i in range(n):
        cur = pts[i]
        x, y = cur // grid_m, cur % grid_m
        tick[0] += 1
        stamp = tick[0]
        uniq_stay = 0
        for t in range(cov_ptr[cur], cov_ptr[cur + 1]):
            u = cov_users[t]
            mark[u] = stamp
            if cnt[u] == 1:
                uniq_stay += 1
        n_cand = 0
        cand[n_cand] = cur
        cand_a[n_cand] = -1
        n_cand += 1
        for a in range(steps.shape[0]):
            nx, ny = x + steps[a, 0], y + steps[a, 1]
            if nx < 0 or ny < 0 or nx >= grid_m or ny >= grid_m:
                continue
            d = nx * grid_m + ny
            if occ[d] > 0:
                continue
            cand[n_cand] = d
            cand_a[n_cand] = a
            n_cand += 1
        tick[0] += 1
        heard, sub_users = heard_set(i, pts, head, nxt, grid_m, span, cov_ptr, cov_users, cand, n_cand,
                                      user_seen, tick[0], ubuf, jbuf)
        best_v, stay_serving = heard_association(i, cur, heard, sub_users, pts, users, grid_xy, cp, ap)
        if shortlist >= 0 and reach > 1:
            # free[u] == stamp: user u is unserved, or served by UAV i, at the stay
            tick[0] += 1
            fstamp = tick[0]
            i_heard = np.searchsorted(heard, i)
            for t in range(sub_users.shape[0]):
                if stay_serving[t] < 0 or stay_serving[t] == i_heard:
                    user_seen[sub_users[t]] = fstamp
            # the farther candidates go to their own lists before the neighbours are packed
            # to the front of cand (which overwrites entries already read)
            n_near = 1
            n_far = 0
            for c in range(1, n_cand):
                a = cand_a[c]
                q = cand[c]
                if abs(steps[a, 0]) + abs(steps[a, 1]) == 1:  # a neighbour: always scored
                    cand[n_near], cand_a[n_near] = q, a
                    n_near += 1
                else:
                    k = 0
                    for t in range(cov_ptr[q], cov_ptr[q + 1]):
                        if user_seen[cov_users[t]] == fstamp:
                            k += 1
                    far[n_far], far_a[n_far], fk[n_far] = q, a, -k
                    n_far += 1
            order = np.argsort(fk[:n_far], kind="mergesort")
            n_cand = n_near
            top = min(shortlist, n_far)
            for r in range(top):
                cand[n_cand], cand_a[n_cand] = far[order[r]], far_a[order[r]]
                n_cand += 1
            rest = n_far - top
            for r in range(min(rotate, rest)):  # distinct: r < rest
                k = top + (offset * rotate + r) % rest
                cand[n_cand], cand_a[n_cand] = far[order[k]], far_a[order[k]]
                n_cand += 1
        best_c = 0
        best_uniq = uniq_stay
        for c in range(1, n_cand):
            d = cand[c]
            v = heard_association(i, d, heard, sub_users, pts, users, grid_xy, cp, ap)[0]
            if v < best_v:
                continue
            uniq = only_covered_by(d, cov_ptr, cov_users, cnt, mark, stamp)
            # a full tie goes to the lower candidate number, whatever order the shortlist scored them in
            if v > best_v or uniq > best_uniq or (uniq == best_uniq and best_c > 0 and cand_a[c] < cand_a[best_c]):
                best_c = c
                best_v = v
                best_uniq = uniq
        actions[i] = cand_a[best_c]
        if best_c > 0:
            d = cand[best_c]
            move_uav(i, d, pts, cnt, occ, head, nxt, cov_ptr, cov_users)
            n_moved += 1
    return n_moved
