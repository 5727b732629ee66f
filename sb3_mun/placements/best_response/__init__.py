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

import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.core.geometry import Action, check_grid_positions
from sb3_mun.placements.baselines.components import _cover_lists
from sb3_mun.placements.baselines.search import _check_seed, _Problem
from sb3_mun.placements.best_response.hearing import heard_sweep
from sb3_mun.placements.best_response.sweeps import exact_sweep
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
        holds every UAV whose disc can overlap a candidate's. Sweeps scored so need not stop: a
        move that raises what a UAV hears of may lower the network's served users
    :param shortlist: with ``range_cells`` and ``reach > 1``: of the candidates beyond the four
        neighbouring intersections, score only the ``shortlist`` that cover the most users the
        UAV could serve without taking them from another (unserved, or served by it), and
        ``rotate`` more (``None``: every candidate)
    :param rotate: with ``shortlist``: the farther candidates scored beside the shortlist in
        each sweep, the next ones in that order at every sweep (:meth:`sweep`'s ``offset``), so
        that a UAV at rest goes on scoring new candidates, a bounded number per sweep
    """

    def __init__(self, users_xy: np.ndarray, cfg: MUNConfig, seed: int = 0, incremental: bool = True,
                 reach: int = 1, range_cells: Optional[int] = None, shortlist: Optional[int] = None,
                 rotate: int = 0) -> None:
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
        if isinstance(rotate, bool) or not isinstance(rotate, (int, np.integer)) or rotate < 0 or (
                rotate > 0 and shortlist is None):
            raise ValueError(f"rotate={rotate!r}: must be an int >= 0, > 0 only with a shortlist")
        self.rotate = int(rotate)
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

    def sweep(self, positions: np.ndarray, offset: int = 0, score: bool = True) -> Tuple[np.ndarray, Optional[int], int]:
        """One sweep from ``positions``.

        :param positions: ``(I, 2)`` grid indices, in UAV order
        :param offset: the sweep's number, which picks the ``rotate`` candidates
        :param score: count the served users of the positions reached (a whole-network
            association, needed by the heard scoring only for the report); ``False``: ``None``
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
            n_moved = heard_sweep(pts, self.cfg.grid_m, self.range_cells, p.users, p.grid_xy, p.cov_ptr,
                                    p.cov_users, p.cp, p.ap, cnt, occ, self._mark, self._tick, chosen, self.reach,
                                    -1 if self.shortlist is None else self.shortlist, self.rotate, int(offset))
            new = p.grid[pts].copy()
            return new, self.served(new) if score else None, int(n_moved)
        total, n_moved = exact_sweep(pts, self.cfg.grid_m, p.users, p.grid_xy, p.cov_ptr, p.cov_users, p.pu_ptr,
                                p.pu_pts, p.caps, p.cp,
                                p.ap, p.rb_seed, self.local, cnt, occ, self._mark, self._tick,
                                self.served(positions), chosen, self.reach)
        return p.grid[pts].copy(), int(total), int(n_moved)

    def moves(self, positions: np.ndarray) -> np.ndarray:
        """The actions ``(I,)`` (:data:`~sb3_mun.core.geometry.MOVES`) of one sweep from
        ``positions``: toward the placement it reaches (:func:`moves_toward`)."""
        return moves_toward(positions, self.sweep(positions, score=False)[0])


def rotation_sweeps(reach: int, shortlist: Optional[int], rotate: int) -> int:
    """Sweeps (``offset`` 0, 1, ...) that :meth:`BestResponseRefiner.sweep`'s ``rotate``
    candidates take to come round every far candidate (beyond the four neighbouring
    intersections and the shortlist: ``(2 reach + 1)^2 - 5 - shortlist`` at most):
    ``ceil(far / rotate)``; 0 without rotation.

    :param reach: the candidates' reach (cells)
    :param shortlist: far candidates always scored (``None``: every candidate, no rotation)
    :param rotate: far candidates scored in turn per sweep
    """
    if not rotate or shortlist is None:
        return 0
    far = max(0, (2 * int(reach) + 1) ** 2 - 5 - int(shortlist))
    return -(-far // int(rotate))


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
