"""``"group"``: reference point group mobility, whole hot spots drift."""

from __future__ import annotations

import math
from typing import Dict, Optional, Tuple, Union

import numba as nb
import numpy as np

from sb3_mun.core.mobility.base import UserMobility
from sb3_mun.core.mobility.churn import UserChurn
from sb3_mun.core.mobility.common import SpeedSpec, _non_negative, _positive, _range
from sb3_mun.core.mobility.random_waypoint import _waypoint_legs


@nb.njit(cache=True)
def _fold(x: float, side_m: float) -> float:
    m = x % (2.0 * side_m)
    return 2.0 * side_m - m if m > side_m else m


def _kmeans(xy: np.ndarray, k: int, rng: np.random.Generator, iters: int = 10) -> np.ndarray:
    """``k`` centres of ``xy``: k-means++ seeds drawn from the points, then Lloyd iterations
    (a centre that loses all its points keeps its place)."""
    centres = np.empty((k, 2))
    centres[0] = xy[rng.integers(len(xy))]
    d2 = np.sum((xy - centres[0]) ** 2, axis=1)
    for j in range(1, k):
        total = d2.sum()
        pick = rng.choice(len(xy), p=d2 / total) if total > 0.0 else rng.integers(len(xy))
        centres[j] = xy[pick]
        d2 = np.minimum(d2, np.sum((xy - centres[j]) ** 2, axis=1))
    for _ in range(iters):
        label = _nearest(xy, centres)
        counts = np.bincount(label, minlength=k)
        sums = np.stack([np.bincount(label, xy[:, 0], k), np.bincount(label, xy[:, 1], k)], axis=1)
        moved = counts > 0
        new = centres.copy()
        new[moved] = sums[moved] / counts[moved, None]
        if np.array_equal(new, centres):
            break
        centres = new
    return centres


def _nearest(xy: np.ndarray, centres: np.ndarray) -> np.ndarray:
    d2 = ((xy[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2)
    return np.argmin(d2, axis=1).astype(np.int64) if len(centres) else np.zeros(len(xy), dtype=np.int64)


class GroupMobility(UserMobility):
    """Reference point group mobility (Hong, Gerla, Pei and Chiang, 1999): users move in
    groups, so a UD's hot spots drift as wholes.

    At reset, ``n_groups`` reference points are seeded from the users themselves (k-means++
    seeds, refined by Lloyd iterations; uniform in the area for the groups beyond the number of
    users), each user joins the nearest one, and its place in the group, ``anchor = user -
    reference``, is kept. The reference points move by random waypoint at ``group_speed_mps``
    with ``pause_s`` pauses. Each member is at ``reference + anchor + jitter``: its jitter
    walks at ``member_speed_mps`` in a fresh uniform direction each step, reflected radially at
    ``wander_m`` (``|jitter| <= wander_m``), so a group keeps its shape and each member stays
    within ``|anchor| + wander_m`` of its reference point. Border rule: a member that would
    leave the area is reflected into it (which only brings it nearer its reference point,
    itself always inside). An arrival joins the nearest reference point with its position
    as anchor. ``speeds_mps`` is the speed of the unreflected member position over the last
    step.

    :param n_groups: number of groups (reference points)
    :param group_speed_mps: speed of the reference points (m/s): one value, a ``(lo, hi)``
        range or a name of :data:`SPEED_CLASSES`; lo > 0
    :param pause_s: pause of a reference point at each of its waypoints (s)
    :param member_speed_mps: speed of a member's jitter (m/s), >= 0
    :param wander_m: bound of a member's jitter (m)
    :param churn: arrivals and departures
    """

    name = "group"

    def __init__(self, n_groups: int = 3, group_speed_mps: SpeedSpec = "pedestrian",
                 pause_s: Union[float, Tuple[float, float]] = 0.0, member_speed_mps: float = 0.3,
                 wander_m: float = 25.0, churn: Optional[UserChurn] = None) -> None:
        super().__init__(churn)
        if isinstance(n_groups, bool) or not isinstance(n_groups, (int, np.integer)) or n_groups < 1:
            raise ValueError(f"n_groups={n_groups!r} must be an integer >= 1")
        self.n_groups = int(n_groups)
        self.group_speed_range = _range("group_speed_mps", group_speed_mps)
        self.pause_range = _range("pause_s", pause_s, allow_zero=True, classes=False)
        self.member_speed_mps = _non_negative("member_speed_mps", member_speed_mps)
        self.wander_m = _positive("wander_m", wander_m)
        self.references = np.empty((0, 2))
        self._ref_dest = self._ref_speed = self._ref_pause = np.empty(0)

    @property
    def groups(self) -> np.ndarray:
        """``(U_t,)`` int64 the group of each user (an index into :attr:`references`)."""
        return self._users["groups"]

    @property
    def anchors(self) -> np.ndarray:
        """``(U_t, 2)`` each member's place relative to its reference point (m)."""
        return self._users["anchors"]

    @property
    def jitters(self) -> np.ndarray:
        """``(U_t, 2)`` each member's bounded jitter around its place (m)."""
        return self._users["jitters"]

    def _start(self, users_xy: np.ndarray) -> None:
        k, n, rng = self.n_groups, len(users_xy), self.rng
        seeded = _kmeans(users_xy, min(k, n), rng) if n else np.empty((0, 2))
        self.references = np.concatenate([seeded, rng.uniform(0.0, self.side_m, (k - len(seeded), 2))])
        self._ref_dest = rng.uniform(0.0, self.side_m, (k, 2))
        self._ref_speed = rng.uniform(*self.group_speed_range, k)
        self._ref_pause = np.zeros(k)

    def _new_users(self, xy: np.ndarray) -> Dict[str, np.ndarray]:
        groups = _nearest(xy, self.references)
        return {"positions": xy.copy(), "groups": groups, "anchors": xy - self.references[groups],
                "jitters": np.zeros((len(xy), 2)), "speeds_mps": np.zeros(len(xy))}

    def _move(self, dt_s: float) -> Dict[str, np.ndarray]:
        u = self._users
        old = self.references
        self.references, self._ref_dest, self._ref_speed, self._ref_pause = _waypoint_legs(
            old, self._ref_dest, self._ref_speed, self._ref_pause, dt_s, self.side_m, self.rng,
            self.group_speed_range, self.pause_range)
        angles = self.rng.uniform(0.0, 2.0 * math.pi, self.n_users)
        pos, jitter, speeds = _group_step(old, self.references, u["groups"], u["anchors"], u["jitters"], angles,
                                          self.member_speed_mps * dt_s, self.wander_m, dt_s, self.side_m)
        return {"positions": pos, "jitters": jitter, "speeds_mps": speeds}


@nb.njit(cache=True)
def _group_step(ref_old: np.ndarray, ref_new: np.ndarray, groups: np.ndarray, anchors: np.ndarray,
                jitters: np.ndarray, angles: np.ndarray, step_m: float, wander_m: float, dt_s: float,
                side_m: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Members of moved groups (new arrays): each jitter takes a ``step_m`` step at its angle,
    reflected radially at ``wander_m``; a member is at ``reference + anchor + jitter``,
    reflected into the area; its speed is that of the unreflected position."""
    n = groups.shape[0]
    pos, jit, speeds = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
    for k in range(n):
        jx = jitters[k, 0] + step_m * math.cos(angles[k])
        jy = jitters[k, 1] + step_m * math.sin(angles[k])
        r = math.sqrt(jx * jx + jy * jy)
        if r > wander_m:
            f = _fold(r, wander_m) / r
            jx *= f
            jy *= f
        jit[k, 0], jit[k, 1] = jx, jy
        g = groups[k]
        dx = ref_new[g, 0] - ref_old[g, 0] + jx - jitters[k, 0]
        dy = ref_new[g, 1] - ref_old[g, 1] + jy - jitters[k, 1]
        speeds[k] = math.sqrt(dx * dx + dy * dy) / dt_s
        pos[k, 0] = _fold(ref_new[g, 0] + anchors[k, 0] + jx, side_m)
        pos[k, 1] = _fold(ref_new[g, 1] + anchors[k, 1] + jy, side_m)
    return pos, jit, speeds
