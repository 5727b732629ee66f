"""``"road"``: users along a Manhattan grid of streets."""

from __future__ import annotations

import math
from typing import Dict, Optional

import numba as nb
import numpy as np

from sb3_mun.core.mobility.base import UserMobility
from sb3_mun.core.mobility.churn import UserChurn
from sb3_mun.core.mobility.common import SpeedSpec, _number, _positive, _range


class RoadMobility(UserMobility):
    """Users along roads: a Manhattan grid of full-length streets, vertical at ``streets_x``
    and horizontal at ``streets_y``.

    ``layout="grid"``: streets every ``spacing_m`` metres, centred in the area (on a 1000 m
    side with 200 m spacing: at 100, 300, 500, 700 and 900 m). ``layout="random"``: as many
    streets each way, at positions uniform in the area drawn from the rng at reset. Each user
    is snapped to the nearest street (at reset and on arrival), walks along it in a random
    direction at its own speed (uniform in ``speed_mps``) and, at each intersection, turns
    with probability ``turn_prob`` (left or right equally likely), else goes straight. Border
    rule: at the end of a street (the area's border) a user turns back (the reflection of a
    walk along a line). Intersections are followed in continuous time, any number per step.

    :param speed_mps: speed of a user (m/s): one value, a ``(lo, hi)`` range (uniform per
        user) or a name of :data:`SPEED_CLASSES`; lo > 0
    :param spacing_m: distance between neighbouring streets (m)
    :param turn_prob: probability of turning at an intersection, in ``[0, 1]``
    :param layout: ``"grid"`` (regular) or ``"random"`` (street positions from the rng)
    :param churn: arrivals and departures
    """

    name = "road"
    LAYOUTS = ("grid", "random")

    def __init__(self, speed_mps: SpeedSpec = "vehicle", spacing_m: float = 200.0, turn_prob: float = 0.25,
                 layout: str = "grid", churn: Optional[UserChurn] = None) -> None:
        super().__init__(churn)
        self.speed_range = _range("speed_mps", speed_mps)
        self.spacing_m = _positive("spacing_m", spacing_m)
        self.turn_prob = _number("turn_prob", turn_prob)
        if not 0.0 <= self.turn_prob <= 1.0:
            raise ValueError(f"turn_prob={turn_prob!r} must lie in [0, 1]")
        if layout not in self.LAYOUTS:
            raise ValueError(f"layout={layout!r} is not one of {list(self.LAYOUTS)}")
        self.layout = layout
        self.streets_x = self.streets_y = np.empty(0)

    @property
    def along_x(self) -> np.ndarray:
        """``(U_t,)`` bool: the user walks along x (on a horizontal street), else along y."""
        return self._users["along_x"]

    @property
    def directions(self) -> np.ndarray:
        """``(U_t,)`` +1 or -1: the sense of the walk along its axis."""
        return self._users["directions"]

    @property
    def crossings(self) -> np.ndarray:
        """``(U_t,)`` int64 intersections each user passed in the last step."""
        return self._users["crossings"]

    @property
    def turns(self) -> np.ndarray:
        """``(U_t,)`` int64 of those, the ones where it turned."""
        return self._users["turns"]

    def street_distance_m(self, xy: np.ndarray) -> np.ndarray:
        """Distance ``(n,)`` from each point ``(n, 2)`` to the nearest street (m).

        :param xy: points (m)
        """
        dx = np.abs(xy[:, 0, None] - self.streets_x[None, :]).min(axis=1)
        dy = np.abs(xy[:, 1, None] - self.streets_y[None, :]).min(axis=1)
        return np.minimum(dx, dy)

    def _start(self, users_xy: np.ndarray) -> None:
        n = max(1, int(math.floor(self.side_m / self.spacing_m + 1e-9)))
        if self.layout == "grid":
            margin = (self.side_m - (n - 1) * self.spacing_m) / 2.0
            lines = margin + self.spacing_m * np.arange(n)
            self.streets_x, self.streets_y = lines, lines.copy()
        else:
            self.streets_x = np.sort(self.rng.uniform(0.0, self.side_m, n))
            self.streets_y = np.sort(self.rng.uniform(0.0, self.side_m, n))

    def _new_users(self, xy: np.ndarray) -> Dict[str, np.ndarray]:
        n = len(xy)
        ix = np.abs(xy[:, 0, None] - self.streets_x[None, :]).argmin(axis=1) if n else np.zeros(0, np.int64)
        iy = np.abs(xy[:, 1, None] - self.streets_y[None, :]).argmin(axis=1) if n else np.zeros(0, np.int64)
        dx = np.abs(xy[:, 0] - self.streets_x[ix]) if n else np.zeros(0)
        dy = np.abs(xy[:, 1] - self.streets_y[iy]) if n else np.zeros(0)
        along_x = dy <= dx  # nearer a horizontal street: walk along x on it
        pos = xy.copy()
        pos[along_x, 1] = self.streets_y[iy[along_x]]
        pos[~along_x, 0] = self.streets_x[ix[~along_x]]
        speed = self.rng.uniform(*self.speed_range, n)
        return {"positions": pos, "along_x": along_x,
                "directions": np.where(self.rng.random(n) < 0.5, -1.0, 1.0), "speeds_mps": speed,
                "crossings": np.zeros(n, dtype=np.int64), "turns": np.zeros(n, dtype=np.int64)}

    def _move(self, dt_s: float) -> Dict[str, np.ndarray]:
        u = self._users
        pos, along_x, sense = u["positions"].copy(), u["along_x"].copy(), u["directions"].copy()
        left = u["speeds_mps"] * dt_s
        crossings, turns = np.zeros(self.n_users, dtype=np.int64), np.zeros(self.n_users, dtype=np.int64)
        idx = np.arange(self.n_users, dtype=np.int64)
        while idx.size:  # one uniform per intersection; users that use up theirs go on in the next round
            idx = _walk_streets(pos, along_x, sense, left, crossings, turns, idx,
                                self.rng.random((idx.size, _ROAD_DRAWS)), self.streets_x, self.streets_y,
                                self.turn_prob, self.side_m)
        return {"positions": pos, "along_x": along_x, "directions": sense, "crossings": crossings, "turns": turns}


#: uniforms drawn per user and round of :func:`_walk_streets` (intersections it can decide)
_ROAD_DRAWS = 2


@nb.njit(cache=True)
def _walk_streets(pos: np.ndarray, along_x: np.ndarray, sense: np.ndarray, left: np.ndarray,
                  crossings: np.ndarray, turns: np.ndarray, idx: np.ndarray, draws: np.ndarray, streets_x: np.ndarray, streets_y: np.ndarray, turn_prob: float,
                  side_m: float) -> np.ndarray:
    """Users ``idx`` walk ``left`` metres along their streets, in place: to the next crossing
    street or border at a time; at a border they turn back; at an intersection a uniform of
    ``draws`` (row ``j`` for user ``idx[j]``) decides: below ``turn_prob`` they turn, to the
    lower side if below ``turn_prob / 2``, else they go straight (``crossings`` and ``turns``
    count them). Returns the users that reached an intersection with their draws used up (they stop short of it, metres left)."""
    more = np.empty(idx.size, dtype=np.int64)
    n_more = 0
    for j in range(idx.size):
        k = idx[j]
        used = 0
        while left[k] > 0.0:
            ax = 0 if along_x[k] else 1
            streets = streets_x if ax == 0 else streets_y
            s = pos[k, ax]
            up = sense[k] > 0.0
            if up:
                i = np.searchsorted(streets, s, side="right")
                target = streets[i] if i < streets.size else side_m
            else:
                i = np.searchsorted(streets, s, side="left") - 1
                target = streets[i] if i >= 0 else 0.0
            gap = abs(target - s)
            if left[k] < gap:
                pos[k, ax] = s + sense[k] * left[k]
                left[k] = 0.0
                break
            border = target <= 0.0 or target >= side_m
            if not border and used == draws.shape[1]:  # stop short of the intersection
                more[n_more] = k
                n_more += 1
                break
            pos[k, ax] = target
            left[k] -= gap
            if border:
                sense[k] = -sense[k]
                continue
            uu = draws[j, used]
            used += 1
            crossings[k] += 1
            if uu < turn_prob:
                turns[k] += 1
                along_x[k] = not along_x[k]
                sense[k] = -1.0 if uu < 0.5 * turn_prob else 1.0
    return more[:n_more]
