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
other UAVs cover each of them, and the coverage components (:mod:`sb3_mun.placements.baselines`)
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
from sb3_mun.placements.baselines import (
    _PRUNED,
    _components,
    _cover_lists,
    _eval_move,
    _Problem,
    _check_seed,
)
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
def _sweep(pts, grid_m, users, grid_xy, cov_ptr, cov_users, caps, cp, ap, rb_seed, local, cnt, occ,
           mark, tick, total, actions, reach):
    """One best-response sweep over the UAVs in UAV order, in place.

    :param pts: flat intersection ``x * M + y`` of each UAV ``(I,)``, updated
    :param local: score by coverage components (full load) instead of full associations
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
    keys = np.arange(n)
    removed = np.empty(1, dtype=np.int64)
    added = np.empty(1, dtype=np.int64)
    added_key = np.empty(1, dtype=np.int64)
    ws_comp = np.zeros(n + 1, dtype=np.int64)
    ws_user = np.zeros(n_users, dtype=np.int64)
    ws_buf = np.empty(n_users, dtype=np.int64)
    ws_tick = np.zeros(1, dtype=np.int64)
    trial = pts.copy()
    steps = _candidates(reach)
    comps = _components(pts, keys, users, grid_xy, cov_ptr, cov_users, caps, cp, ap)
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
                removed[0] = i
                added[0] = d
                added_key[0] = i
                v = _eval_move(comps, pts, keys, removed, 1, added, added_key, 1, total, best_v - 1,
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
            pts[i] = d
            trial[i] = d
            total = best_v
            n_moved += 1
            if local:
                comps = _components(pts, keys, users, grid_xy, cov_ptr, cov_users, caps, cp, ap)
    return total, n_moved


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
    """

    def __init__(self, users_xy: np.ndarray, cfg: MUNConfig, seed: int = 0, incremental: bool = True,
                 reach: int = 1) -> None:
        if isinstance(reach, bool) or not isinstance(reach, (int, np.integer)) or reach < 1:
            raise ValueError(f"reach={reach!r}: must be an int >= 1 (cells)")
        self.cfg = cfg
        self.reach = int(reach)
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
        total, n_moved = _sweep(pts, self.cfg.grid_m, p.users, p.grid_xy, p.cov_ptr, p.cov_users, p.caps, p.cp,
                                p.ap, p.rb_seed, self.local, cnt, occ, self._mark, self._tick,
                                self.served(positions), chosen, self.reach)
        return p.grid[pts].copy(), int(total), int(n_moved)

    def moves(self, positions: np.ndarray) -> np.ndarray:
        """The actions ``(I,)`` (:data:`~sb3_mun.core.geometry.MOVES`) of one sweep from
        ``positions``: toward the placement it reaches (:func:`moves_toward`)."""
        return moves_toward(positions, self.sweep(positions)[0])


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
                         incremental: bool = True, reach: int = 1) -> BestResponse:
    """Best-response sweeps from ``start_positions`` until one moves no UAV.

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :param start_positions: ``(I, 2)`` grid indices (distinct or not), in UAV order
    :param seed: RB seed of the scoring under ``rb_model="random"``
    :param max_sweeps: stop after this many sweeps (default: until none moves a UAV)
    :param incremental: component-local scoring under full load (``False``: full
        associations, the same result)
    :param reach: the intersections a UAV considers in a sweep (:class:`BestResponseRefiner`)
    """
    if max_sweeps is not None and (not isinstance(max_sweeps, (int, np.integer)) or max_sweeps < 0):
        raise ValueError(f"max_sweeps={max_sweeps!r}: must be an int >= 0 or None")
    refiner = BestResponseRefiner(users_xy, cfg, seed, incremental, reach)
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
