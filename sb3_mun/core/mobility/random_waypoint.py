"""``"random_waypoint"``: straight legs to uniform waypoints at uniform speeds, with optional
pauses."""

from __future__ import annotations

import math
from typing import Dict, Optional, Tuple, Union

import numba as nb
import numpy as np

from sb3_mun.core.mobility.base import UserMobility
from sb3_mun.core.mobility.churn import UserChurn
from sb3_mun.core.mobility.common import SpeedSpec, _range


@nb.njit(cache=True)
def _walk_legs(pos: np.ndarray, dest: np.ndarray, speed: np.ndarray, pause_left: np.ndarray,
               remaining: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Random-waypoint walkers ``idx``, in place: each pauses (``pause_left``), then walks
    towards ``dest`` at ``speed`` for its ``remaining`` seconds. Returns the walkers that
    reached their waypoint (they need a new leg; ``remaining``: the time they have left)."""
    arrived = np.empty(idx.size, dtype=np.int64)
    n_arrived = 0
    for k in idx:
        r = remaining[k]
        waited = min(pause_left[k], r)
        pause_left[k] -= waited
        r -= waited
        if r <= 0.0:
            remaining[k] = 0.0
            continue
        dx = dest[k, 0] - pos[k, 0]
        dy = dest[k, 1] - pos[k, 1]
        dist = math.sqrt(dx * dx + dy * dy)
        reach = speed[k] * r
        if reach < dist:
            f = reach / dist
            pos[k, 0] += dx * f
            pos[k, 1] += dy * f
            r = 0.0
        else:
            pos[k, 0] = dest[k, 0]
            pos[k, 1] = dest[k, 1]
            r = max(r - dist / speed[k], 0.0)
            arrived[n_arrived] = k
            n_arrived += 1
        remaining[k] = r
    return arrived[:n_arrived]


def _waypoint_legs(pos: np.ndarray, dest: np.ndarray, speed: np.ndarray, pause_left: np.ndarray,
                   dt_s: float, side_m: float, rng: np.random.Generator, speed_range: Tuple[float, float],
                   pause_range: Tuple[float, float]) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Random-waypoint walkers over ``dt_s`` seconds, in continuous time: each walks in a
    straight line to its waypoint at its speed, pauses there, then draws a new waypoint
    (uniform in the area), speed (uniform in ``speed_range``) and pause (uniform in
    ``pause_range``), as often as the step's time allows. Returns new arrays."""
    pos, dest, speed, pause_left = pos.copy(), dest.copy(), speed.copy(), pause_left.copy()
    remaining = np.full(len(pos), float(dt_s))
    idx = np.arange(len(pos), dtype=np.int64)
    while idx.size:
        arrived = _walk_legs(pos, dest, speed, pause_left, remaining, idx)
        if not arrived.size:
            break
        dest[arrived] = rng.uniform(0.0, side_m, (arrived.size, 2))
        speed[arrived] = rng.uniform(*speed_range, arrived.size)
        pause_left[arrived] = rng.uniform(*pause_range, arrived.size) if pause_range[1] > 0.0 else 0.0
        idx = arrived[remaining[arrived] > 0.0]
    return pos, dest, speed, pause_left


class RandomWaypoint(UserMobility):
    """The classic random waypoint model: each user draws a waypoint uniformly in the area
    and a speed uniformly in ``speed_mps``, walks to it in a straight line, pauses there for
    a time drawn uniformly in ``pause_s``, and starts again. Legs are followed in continuous
    time, so a user that reaches its waypoint within a step pauses and goes on within it.
    Users start moving at once from their initial positions. Straight legs between points of
    the area never leave it (no border rule is needed).

    :param speed_mps: speed of a leg (m/s): one value, a ``(lo, hi)`` range (uniform), or a
        name of :data:`SPEED_CLASSES` (``"pedestrian"`` 0.5-1.5, ``"vehicle"`` 5-15); lo > 0
    :param pause_s: pause at each waypoint (s): one value or a ``(lo, hi)`` range
    :param churn: arrivals and departures
    """

    name = "random_waypoint"

    def __init__(self, speed_mps: SpeedSpec = "pedestrian", pause_s: Union[float, Tuple[float, float]] = 0.0,
                 churn: Optional[UserChurn] = None) -> None:
        super().__init__(churn)
        self.speed_range = _range("speed_mps", speed_mps)
        self.pause_range = _range("pause_s", pause_s, allow_zero=True, classes=False)

    @property
    def waypoints(self) -> np.ndarray:
        """``(U_t, 2)`` the waypoint each user walks to (m)."""
        return self._users["waypoints"]

    @property
    def pause_left_s(self) -> np.ndarray:
        """``(U_t,)`` the pause each user still has before its leg (s)."""
        return self._users["pause_left_s"]

    def _new_users(self, xy: np.ndarray) -> Dict[str, np.ndarray]:
        n = len(xy)
        speed = self.rng.uniform(*self.speed_range, n)
        return {"positions": xy.copy(), "waypoints": self.rng.uniform(0.0, self.side_m, (n, 2)),
                "leg_speed_mps": speed, "pause_left_s": np.zeros(n), "speeds_mps": speed.copy()}

    def _move(self, dt_s: float) -> Dict[str, np.ndarray]:
        u = self._users
        pos, dest, speed, pause = _waypoint_legs(u["positions"], u["waypoints"], u["leg_speed_mps"],
                                                 u["pause_left_s"], dt_s, self.side_m, self.rng,
                                                 self.speed_range, self.pause_range)
        return {"positions": pos, "waypoints": dest, "leg_speed_mps": speed, "pause_left_s": pause,
                "speeds_mps": np.where(pause > 0.0, 0.0, speed)}
