"""The scoring every placement search shares, and the compiled kernels of the greedy and the
hill climbing (used by :mod:`.greedy` and :mod:`.best_known`; the component-local kernels are
:mod:`.components`).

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

import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.core.association import FULL_LOAD, AssociationParams, served_count
from sb3_mun.core.geometry import check_grid_positions, check_users, grid_to_xy
from sb3_mun.placements.baselines.components import _climb_round, _cover_lists, _greedy_local
from sb3_mun.placements.full_search import _Problem as _FullProblem
from sb3_mun.placements.full_search import _greedy_kernel as _greedy_full
from sb3_mun.placements.full_search import _hill_climb as _hill_climb_full

#: user-UAV pairs from which the hill climbing scores by components (below, e.g. the paper's
#: 100 users and 2-6 UAVs, one full association per candidate is faster; the result is the same)
LOCAL_CLIMB_MIN_PAIRS = 2_000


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


# --------------------------------------------------------------------------- checks
def _check_seed(seed: int) -> int:
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed={seed!r}: must be an int >= 0")
    return int(seed)


def _check_room(cfg: MUNConfig) -> None:
    if cfg.n_uavs > cfg.grid_m ** 2:
        raise ValueError(f"n_uavs={cfg.n_uavs}: more UAVs than the {cfg.grid_m ** 2} intersections "
                         "(placements use distinct intersections)")
