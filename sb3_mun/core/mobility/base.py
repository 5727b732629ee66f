"""The interface of every mobility model, :class:`UserMobility`."""

from __future__ import annotations

import math
from typing import Dict, Optional

import numpy as np

from sb3_mun.core.mobility.churn import UserChurn
from sb3_mun.core.mobility.common import _ROUNDING_M, _positive, _users


class UserMobility:
    """The base class of every mobility model.

    A model keeps one array per user quantity (``positions``, ``ids``, ``speeds_mps`` and
    its own), all in the same user order: ``positions[k]`` is user ``ids[k]``. A subclass
    sets :attr:`name` and implements ``_start`` (its global state at reset), ``_new_users``
    (the per-user state of users placed at given points, at reset and on arrival) and
    ``_move`` (one step without churn).

    :param churn: arrivals and departures; ``None``: the users stay the same
    """

    #: the model's name in :data:`MOBILITY_MODELS`
    name: str = ""

    def __init__(self, churn: Optional[UserChurn] = None) -> None:
        if churn is not None and not isinstance(churn, UserChurn):
            raise ValueError(f"churn={churn!r} must be a UserChurn or None")
        self.churn = churn
        self.side_m = math.nan
        self.rng: Optional[np.random.Generator] = None
        #: seconds since the last reset
        self.time_s = 0.0
        #: ids of the users that arrived in the last step, and of those that left
        self.arrived_ids = np.empty(0, dtype=np.int64)
        self.departed_ids = np.empty(0, dtype=np.int64)
        self._users: Dict[str, np.ndarray] = {"positions": np.empty((0, 2)), "ids": np.empty(0, dtype=np.int64),
                                              "speeds_mps": np.empty(0)}
        self._next_id = 0

    # the interface ---------------------------------------------------------------------------

    @property
    def positions(self) -> np.ndarray:
        """``(U_t, 2)`` float64 user positions (m), inside ``[0, side_m]^2``."""
        return self._users["positions"]

    @property
    def ids(self) -> np.ndarray:
        """``(U_t,)`` int64 persistent ids: the initial users are ``0..U0-1``, each arrival
        takes the next unused id, a departed user's id is never reused."""
        return self._users["ids"]

    @property
    def speeds_mps(self) -> np.ndarray:
        """``(U_t,)`` current speed of each user (m/s)."""
        return self._users["speeds_mps"]

    @property
    def n_users(self) -> int:
        """The number of users present."""
        return len(self._users.get("ids", ()))

    def reset(self, users_xy: np.ndarray, side_m: float, rng: np.random.Generator) -> None:
        """Start from these users, ids ``0..U-1`` in their order; draw the model's own state
        with ``rng`` (kept: every later step draws from it too).

        :param users_xy: user positions ``(U, 2)`` (m) inside ``[0, side_m]^2``
        :param side_m: side of the square area (m)
        :param rng: the random stream of this run
        """
        side_m = _positive("side_m", side_m)
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng={rng!r} must be a numpy.random.Generator")
        xy = _users(users_xy, side_m)
        self.side_m, self.rng, self.time_s = side_m, rng, 0.0
        self._start(xy)
        self._users = self._new_users(xy)
        self._users["ids"] = np.arange(len(xy), dtype=np.int64)
        self._next_id = len(xy)
        self.arrived_ids = np.empty(0, dtype=np.int64)
        self.departed_ids = np.empty(0, dtype=np.int64)

    def step(self, dt_s: float) -> None:
        """Advance the users by ``dt_s`` seconds (one move of the UAVs:
        :func:`move_duration_s`); with churn, users then leave and arrive.

        :param dt_s: the step (s), > 0
        """
        if self.rng is None:
            raise RuntimeError(f"{type(self).__name__}.step before reset")
        dt_s = _positive("dt_s", dt_s)
        users = dict(self._users)
        users.update(self._move(dt_s))
        users["positions"] = self._inside(users["positions"])
        self._users = users
        self.time_s += dt_s
        if self.churn is not None:
            self._churn(dt_s)

    # for subclasses ---------------------------------------------------------------------------

    def _start(self, users_xy: np.ndarray) -> None:
        """The model's global state at reset (users: the initial positions)."""

    def _new_users(self, xy: np.ndarray) -> Dict[str, np.ndarray]:
        """The per-user arrays (``positions`` and ``speeds_mps`` at least, not ``ids``) of
        users placed at ``xy`` ``(n, 2)``; may draw from ``self.rng``."""
        raise NotImplementedError

    def _move(self, dt_s: float) -> Dict[str, np.ndarray]:
        """New per-user arrays after ``dt_s`` seconds (those that change); never write the
        current arrays in place."""
        raise NotImplementedError

    # internals --------------------------------------------------------------------------------

    def _inside(self, xy: np.ndarray) -> np.ndarray:
        """Every model reflects at the borders; this only absorbs floating-point rounding
        (``_ROUNDING_M``) and raises on anything larger."""
        if xy.size == 0:
            return xy
        lo, hi = float(xy.min()), float(xy.max())
        if lo >= 0.0 and hi <= self.side_m:
            return xy
        if lo < -_ROUNDING_M or hi > self.side_m + _ROUNDING_M:
            raise RuntimeError(f"{type(self).__name__} moved a user outside the area: "
                               f"coordinates from {lo} to {hi}, side {self.side_m}")
        return np.minimum(np.maximum(xy, 0.0), self.side_m)

    def _churn(self, dt_s: float) -> None:
        churn, rng = self.churn, self.rng
        leave = churn.departures(self.n_users, dt_s, rng)
        self.departed_ids = self._users["ids"][leave]
        if leave.any():
            keep = ~leave
            self._users = {k: v[keep] for k, v in self._users.items()}
        xy = churn.arrivals(self._users["positions"], self.side_m, dt_s, rng)
        new = self._new_users(xy)
        new["positions"] = self._inside(new["positions"])
        new["ids"] = np.arange(self._next_id, self._next_id + len(xy), dtype=np.int64)
        self._next_id += len(xy)
        self.arrived_ids = new["ids"]
        if len(xy):
            self._users = {k: np.concatenate([v, new[k]]) for k, v in self._users.items()}

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n_users={self.n_users}, churn={self.churn!r})"
