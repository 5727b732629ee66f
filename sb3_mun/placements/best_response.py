"""Best response: the distributed refinement of a placement, one UAV at a time.

In a sweep, each UAV in turn (``uav_0`` first) takes the one of its five moves
(:data:`sb3_mun.core.geometry.MOVES`: the four neighbouring intersections inside the area and
not held by another UAV, or staying) that gives the most served users in total, given where the
others are now (the UAVs before it in the sweep have already moved). A tie goes to the move
whose destination covers the most users that no other UAV covers, then to staying, then to the
lower action number. Sweeps repeat until one moves no UAV.

It stops: every move raises the served users, or keeps them and raises the users covered by at
least one UAV (the destination covers more users no other UAV covers than the intersection
left), so ``(served, covered)`` rises with every move. It never lowers the served users:
staying is always a candidate.

A UAV's choice reads only what lies near it: the users its five candidate discs cover, how many
other UAVs cover each of them, and the coverage components (:mod:`sb3_mun.placements.baselines.components`)
those users belong to: under ``rb_model="full_load"`` a move changes the association of those
components only, so the move is scored by associating them alone (the positions and users of
the UAVs whose coverage overlaps, directly or through a chain of overlaps, the UAV's discs).
The per-user coverage counts are kept incrementally (a move changes only the users of the two
discs it leaves and enters). Under ``rb_model="random"`` (one global RB stream) each candidate is
scored by a full association with the fixed RB seed of :func:`sb3_mun.placements.baselines.rb_seed_for`
(common random numbers, as the searches do).

The scoring is the one of every placement search here: :func:`sb3_mun.core.association.associate`
with the UAVs in UAV order (``uav_0`` first, as the env associates them), so the served users a
sweep reports equal :func:`sb3_mun.placements.baselines.placement_served` of its positions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple

import numba as nb
import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.core.geometry import MOVES, Action, check_grid_positions
from sb3_mun.core.association import associate_positions
from sb3_mun.placements.baselines.components import _PRUNED, _components, _cover_lists, _eval_move
from sb3_mun.placements.baselines.search import _check_seed, _Problem
from sb3_mun.placements.full_search import _score

#: action number of staying (:data:`sb3_mun.core.geometry.MOVES`)
STAY = 4


@dataclass
class BestResponse:
    """Result of :func:`best_response_search`.

    :param positions: ``(I, 2)`` int64 grid indices at the end, in UAV order
    :param served: its served users
    :param served_by_sweep: served users at the start and after each sweep ``(S + 1,)``
    :param positions_by_sweep: positions at the start and after each sweep ``(S + 1, I, 2)``
    :param sweeps: sweeps that moved a UAV
    :param converged: the last sweep moved no UAV (else cut by ``max_sweeps``)
    """

    positions: np.ndarray
    served: int
    served_by_sweep: np.ndarray
    positions_by_sweep: np.ndarray
    sweeps: int
    converged: bool


@nb.njit(cache=True)
def _candidates(reach):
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
def _closure(i, pts, head, nxt, grid_m, steps, cov_ptr, cov_users, pu_ptr, pu_pts, user_seen, uav_seen,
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
        for t in range(cov_ptr[q], cov_ptr[q + 1]):
            u = cov_users[t]
            if user_seen[u] != stamp:
                user_seen[u] = stamp
                user_queue[n_uq] = u
                n_uq += 1
    hu = 0
    hv = 0
    while hu < n_uq or hv < n_vq:
        if hv < n_vq:
            j = uav_queue[hv]
            hv += 1
            p = pts[j]
            for t in range(cov_ptr[p], cov_ptr[p + 1]):
                u = cov_users[t]
                if user_seen[u] != stamp:
                    user_seen[u] = stamp
                    user_queue[n_uq] = u
                    n_uq += 1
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
def _sweep(pts, grid_m, users, grid_xy, cov_ptr, cov_users, pu_ptr, pu_pts, caps, cp, ap, rb_seed, local,
           cnt, occ, mark, tick, total, actions, reach):
    """One best-response sweep over the UAVs in UAV order, in place.

    :param pts: flat intersection ``x * M + y`` of each UAV ``(I,)``, updated
    :param local: score by coverage components (full load) instead of full associations: a
        UAV's candidates by the components :func:`_closure` finds, associated alone
    :param cnt: per user, the UAVs covering it ``(U,)``, updated
    :param occ: per intersection, the UAVs on it ``(P,)``, updated
    :param mark: per user, a stamp ``(U,)``; ``tick`` a one-element counter
    :param total: served users of ``pts``
    :param actions: ``(I,)`` out: each UAV's candidate (index into :func:`_candidates`, -1: stays)
    :param reach: the candidates (:func:`_candidates`)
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
    steps = _candidates(reach)
    head = np.full(grid_xy.shape[0], -1, dtype=np.int64)  # per intersection its UAVs, linked
    nxt = np.full(n, -1, dtype=np.int64)
    for j in range(n - 1, -1, -1):
        nxt[j] = head[pts[j]]
        head[pts[j]] = j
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
            sub = _closure(i, pts, head, nxt, grid_m, steps, cov_ptr, cov_users, pu_ptr, pu_pts, user_seen,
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
            uniq = 0
            for t in range(cov_ptr[d], cov_ptr[d + 1]):
                u = cov_users[t]
                if cnt[u] - (1 if mark[u] == stamp else 0) == 0:
                    uniq += 1
            if v > best_v or uniq > best_uniq:
                best_a = a
                best_v = v
                best_uniq = uniq
        actions[i] = best_a
        if best_a >= 0:
            d = (x + steps[best_a, 0]) * grid_m + (y + steps[best_a, 1])
            for t in range(cov_ptr[cur], cov_ptr[cur + 1]):
                cnt[cov_users[t]] -= 1
            for t in range(cov_ptr[d], cov_ptr[d + 1]):
                cnt[cov_users[t]] += 1
            occ[cur] -= 1
            occ[d] += 1
            if head[cur] == i:  # unlink UAV i from its intersection, link it at d
                head[cur] = nxt[i]
            else:
                j = head[cur]
                while nxt[j] != i:
                    j = nxt[j]
                nxt[j] = nxt[i]
            nxt[i] = head[d]
            head[d] = i
            pts[i] = d
            trial[i] = d
            total = best_v
            n_moved += 1
    return total, n_moved


@nb.njit(cache=True)
def _heard(i, pts, head, nxt, grid_m, span, cov_ptr, cov_users, candidates_pts, n_cand, user_seen, stamp,
           ubuf, jbuf):
    """What UAV ``i`` hears of: the users its candidates ``candidates_pts[:n_cand]`` cover,
    the UAVs within ``span`` intersections along both axes that cover one of them (and ``i``),
    and those UAVs' users.

    :return: the UAVs (ascending) and the users (ascending)
    """
    n_u = 0
    for c in range(n_cand):
        q = candidates_pts[c]
        for s in range(cov_ptr[q], cov_ptr[q + 1]):
            u = cov_users[s]
            if user_seen[u] != stamp:
                user_seen[u] = stamp
                ubuf[n_u] = u
                n_u += 1
    n_near = n_u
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
        p = pts[heard[t]]
        for s in range(cov_ptr[p], cov_ptr[p + 1]):
            u = cov_users[s]
            if user_seen[u] != stamp:
                user_seen[u] = stamp
                ubuf[n_u] = u
                n_u += 1
    assert n_u >= n_near
    return heard, np.sort(ubuf[:n_u])


@nb.njit(cache=True)
def _ranged_served(i, d, heard, sub_users, pts, users, grid_xy, cp, ap) -> int:
    """Served users among ``sub_users`` associated with the UAVs ``heard`` (UAV order), UAV
    ``i`` at intersection ``d``."""
    n_u = sub_users.shape[0]
    if n_u == 0:
        return 0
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
    return n


@nb.njit(cache=True)
def _sweep_ranged(pts, grid_m, span, users, grid_xy, cov_ptr, cov_users, cp, ap, cnt, occ, mark, tick,
                  actions, reach, shortlist):
    """:func:`_sweep` with each candidate scored by :func:`_ranged_served` (what the UAV hears
    of) instead of the whole network's served users; the same ties and moves. With
    ``shortlist >= 0`` only the four neighbouring intersections and the ``shortlist`` farther
    candidates that cover the most users no other UAV covers are scored."""
    n = pts.shape[0]
    n_users = users.shape[0]
    steps = _candidates(reach)
    head = np.full(grid_xy.shape[0], -1, dtype=np.int64)
    nxt = np.full(n, -1, dtype=np.int64)
    for j in range(n - 1, -1, -1):
        nxt[j] = head[pts[j]]
        head[pts[j]] = j
    user_seen = np.zeros(n_users, dtype=np.int64)
    ubuf = np.empty(n_users, dtype=np.int64)
    jbuf = np.empty(n, dtype=np.int64)
    cand = np.empty(steps.shape[0] + 1, dtype=np.int64)
    cand_a = np.empty(steps.shape[0] + 1, dtype=np.int64)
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
        if shortlist >= 0 and reach > 1:
            n_near = 1
            far_uniq = np.empty(n_cand, dtype=np.int64)
            for c in range(1, n_cand):
                a = cand_a[c]
                if abs(steps[a, 0]) + abs(steps[a, 1]) == 1:  # a neighbour: always scored
                    cand[n_near], cand_a[n_near] = cand[c], a
                    n_near += 1
                    far_uniq[c] = -1
                else:
                    q = cand[c]
                    k = 0
                    for t in range(cov_ptr[q], cov_ptr[q + 1]):
                        u = cov_users[t]
                        if cnt[u] - (1 if mark[u] == stamp else 0) == 0:
                            k += 1
                    far_uniq[c] = k
            far = np.empty(n_cand, dtype=np.int64)
            far_a = np.empty(n_cand, dtype=np.int64)
            fk = np.empty(n_cand, dtype=np.int64)
            n_far = 0
            for c in range(1, n_cand):
                if far_uniq[c] >= 0:
                    far[n_far], far_a[n_far], fk[n_far] = cand[c], cand_a[c], -far_uniq[c]
                    n_far += 1
            order = np.argsort(fk[:n_far], kind="mergesort")
            n_cand = n_near
            for r in range(min(shortlist, n_far)):
                cand[n_cand], cand_a[n_cand] = far[order[r]], far_a[order[r]]
                n_cand += 1
        tick[0] += 1
        heard, sub_users = _heard(i, pts, head, nxt, grid_m, span, cov_ptr, cov_users, cand, n_cand, user_seen,
                                  tick[0], ubuf, jbuf)
        best_v = _ranged_served(i, cur, heard, sub_users, pts, users, grid_xy, cp, ap)
        best_c = 0
        best_uniq = uniq_stay
        for c in range(1, n_cand):
            d = cand[c]
            v = _ranged_served(i, d, heard, sub_users, pts, users, grid_xy, cp, ap)
            if v < best_v:
                continue
            uniq = 0
            for t in range(cov_ptr[d], cov_ptr[d + 1]):
                u = cov_users[t]
                if cnt[u] - (1 if mark[u] == stamp else 0) == 0:
                    uniq += 1
            if v > best_v or uniq > best_uniq:
                best_c = c
                best_v = v
                best_uniq = uniq
        actions[i] = cand_a[best_c]
        if best_c > 0:
            d = cand[best_c]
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
            n_moved += 1
    return n_moved


class BestResponseRefiner:
    """Best-response sweeps on one UD: :meth:`sweep` gives the placement one sweep reaches from
    given positions, :meth:`moves` the five-move actions of one sweep of reach 1 (one env step:
    every UAV moves at most one intersection).

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario (its channel, RBs and ``rb_model`` score the moves)
    :param seed: RB seed of the scoring under ``rb_model="random"``
    :param incremental: score by coverage components under full load (``False``: a full
        association per candidate; the same moves, for checks)
    :param reach: the intersections a UAV considers: ``1``, the four neighbouring ones (the
        five moves); ``r > 1``, every intersection within ``r`` cells along both axes
    :param range_cells: score each candidate by what the UAV hears of instead of the whole
        network (under full load): the UAVs within this many intersections along both axes
        and the users they or the candidates cover, associated alone (``None``: the whole
        network's served users, exactly). :func:`hearing_range` gives the smallest range that
        holds every UAV whose disc can overlap a candidate's
    """

    def __init__(self, users_xy: np.ndarray, cfg: MUNConfig, seed: int = 0, incremental: bool = True,
                 reach: int = 1, range_cells: Optional[int] = None, shortlist: Optional[int] = None) -> None:
        if isinstance(reach, bool) or not isinstance(reach, (int, np.integer)) or reach < 1:
            raise ValueError(f"reach={reach!r}: must be an int >= 1 (cells)")
        if range_cells is not None and (isinstance(range_cells, bool) or not isinstance(range_cells, (int, np.integer))
                                        or range_cells < reach):
            raise ValueError(f"range_cells={range_cells!r}: must be None or an int >= reach={reach}")
        self.cfg = cfg
        self.reach = int(reach)
        self.range_cells = None if range_cells is None else int(range_cells)
        if shortlist is not None and (isinstance(shortlist, bool) or not isinstance(shortlist, (int, np.integer))
                                      or shortlist < 0 or range_cells is None):
            raise ValueError(f"shortlist={shortlist!r}: must be None or an int >= 0, with range_cells")
        self.shortlist = None if shortlist is None else int(shortlist)
        self.problem = _Problem(users_xy, cfg, _check_seed(seed))
        p = self.problem
        if not p.local:  # the coverage lists (the searches build them under full load only)
            p.cov_ptr, p.cov_users, p.pu_ptr, p.pu_pts = _cover_lists(p.users, p.grid_xy, cfg.coverage_radius_m)
        self.local = bool(p.local and incremental)
        self._mark = np.zeros(p.users.shape[0], dtype=np.int64)
        self._tick = np.zeros(1, dtype=np.int64)

    def _flat(self, positions: np.ndarray) -> np.ndarray:
        pos = check_grid_positions(positions, len(positions), self.cfg.grid_m, name="positions")
        return self.problem.flat(pos)

    def served(self, positions: np.ndarray) -> int:
        """Served users of ``positions`` (UAV order), as the sweeps score them."""
        p = self.problem
        return int(_score(p.users, self._flat(positions), p.grid_xy, p.cp, p.ap, p.rb_seed))

    def sweep(self, positions: np.ndarray) -> Tuple[np.ndarray, int, int]:
        """One sweep from ``positions``.

        :param positions: ``(I, 2)`` grid indices, in UAV order
        :return: the positions after it ``(I, 2)``, their served users and the UAVs that moved
        """
        p = self.problem
        pts = self._flat(positions)
        occ = np.bincount(pts, minlength=p.n_points).astype(np.int64)
        cnt = np.zeros(p.users.shape[0], dtype=np.int64)
        for q in pts:
            np.add.at(cnt, p.cov_users[p.cov_ptr[q]:p.cov_ptr[q + 1]], 1)
        chosen = np.full(pts.shape[0], -1, dtype=np.int64)
        if self.range_cells is not None and self.local:
            n_moved = _sweep_ranged(pts, self.cfg.grid_m, self.range_cells, p.users, p.grid_xy, p.cov_ptr,
                                    p.cov_users, p.cp, p.ap, cnt, occ, self._mark, self._tick, chosen, self.reach,
                                    -1 if self.shortlist is None else self.shortlist)
            new = p.grid[pts].copy()
            return new, self.served(new), int(n_moved)
        total, n_moved = _sweep(pts, self.cfg.grid_m, p.users, p.grid_xy, p.cov_ptr, p.cov_users, p.pu_ptr,
                                p.pu_pts, p.caps, p.cp,
                                p.ap, p.rb_seed, self.local, cnt, occ, self._mark, self._tick,
                                self.served(positions), chosen, self.reach)
        return p.grid[pts].copy(), int(total), int(n_moved)

    def moves(self, positions: np.ndarray) -> np.ndarray:
        """The actions ``(I,)`` (:data:`~sb3_mun.core.geometry.MOVES`) of one sweep from
        ``positions``: toward the placement it reaches (:func:`moves_toward`)."""
        return moves_toward(positions, self.sweep(positions)[0])


def hearing_range(cfg: MUNConfig, reach: int = 1) -> int:
    """The smallest range (intersections along both axes) within which a UAV hears of every
    UAV whose coverage disc can overlap one of its candidates' (``reach`` cells away):
    ``reach + ceil(2 r / cell)``.

    :param cfg: the scenario (coverage radius ``r``, cell side)
    :param reach: the candidates' reach (cells)
    """
    return int(reach) + int(np.ceil(2 * cfg.coverage_radius_m / cfg.cell_m))


def moves_toward(positions: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Per UAV the move one intersection toward its target: along x first, then y; staying
    at the target.

    :param positions: ``(I, 2)`` grid indices
    :param targets: ``(I, 2)`` grid indices
    :return: ``(I,)`` actions (:data:`~sb3_mun.core.geometry.MOVES`)
    """
    d = np.asarray(targets, dtype=np.int64) - np.asarray(positions, dtype=np.int64)
    out = np.full(d.shape[0], STAY, dtype=np.int64)
    out[d[:, 1] > 0] = Action.UP
    out[d[:, 1] < 0] = Action.DOWN
    out[d[:, 0] < 0] = Action.LEFT
    out[d[:, 0] > 0] = Action.RIGHT
    return out


def best_response_search(users_xy: np.ndarray, cfg: MUNConfig, start_positions: np.ndarray,
                         seed: int = 0, max_sweeps: Optional[int] = None,
                         incremental: bool = True, reach: int = 1,
                         range_cells: Optional[int] = None, shortlist: Optional[int] = None) -> BestResponse:
    """Best-response sweeps from ``start_positions`` until one moves no UAV.

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :param start_positions: ``(I, 2)`` grid indices (distinct or not), in UAV order
    :param seed: RB seed of the scoring under ``rb_model="random"``
    :param max_sweeps: stop after this many sweeps (default: until none moves a UAV)
    :param incremental: component-local scoring under full load (``False``: full
        associations, the same result)
    :param reach: the intersections a UAV considers in a sweep (:class:`BestResponseRefiner`)
    :param range_cells: score by what each UAV hears of (:class:`BestResponseRefiner`)
    """
    if max_sweeps is not None and (not isinstance(max_sweeps, (int, np.integer)) or max_sweeps < 0):
        raise ValueError(f"max_sweeps={max_sweeps!r}: must be an int >= 0 or None")
    refiner = BestResponseRefiner(users_xy, cfg, seed, incremental, reach, range_cells, shortlist)
    pos = check_grid_positions(start_positions, len(start_positions), cfg.grid_m, name="start_positions")
    served = [refiner.served(pos)]
    history = [pos]
    converged = False
    while max_sweeps is None or len(history) - 1 < max_sweeps:
        new, total, n_moved = refiner.sweep(history[-1])
        if n_moved == 0:
            converged = True
            break
        history.append(new)
        served.append(total)
    return BestResponse(positions=history[-1].copy(), served=int(served[-1]),
                        served_by_sweep=np.asarray(served, dtype=np.int64),
                        positions_by_sweep=np.stack(history), sweeps=len(history) - 1, converged=converged)


def best_response_positions(users_xy: np.ndarray, cfg: MUNConfig, start_positions: np.ndarray,
                            seed: int = 0) -> np.ndarray:
    """The placement best response reaches from ``start_positions``
    (:func:`best_response_search`).

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :param start_positions: ``(I, 2)`` grid indices, in UAV order
    :param seed: RB seed of the scoring under ``rb_model="random"``
    :return: ``(I, 2)`` int64 grid indices, in UAV order
    """
    return best_response_search(users_xy, cfg, start_positions, seed).positions
