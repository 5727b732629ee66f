"""The units and checks every mobility model shares: speeds, the duration of a move, the
validation of parameters, the reflection at the borders and the tracing of users by id."""

from __future__ import annotations

import math
from numbers import Real
from typing import Any, Dict, Optional, Sequence, Tuple, Union

import numpy as np



#: speed of a UAV (m/s): one move crosses one grid cell
UAV_SPEED_MPS = 10.0

#: ranges of user speeds (m/s), uniform within each; a ``speed_mps`` parameter takes a name
SPEED_CLASSES: Dict[str, Tuple[float, float]] = {
    "pedestrian": (0.5, 1.5),
    "cyclist": (3.0, 7.0),
    "vehicle": (5.0, 15.0),
}

#: a speed parameter: one speed, a ``(lo, hi)`` range or a name of :data:`SPEED_CLASSES`
SpeedSpec = Union[float, Tuple[float, float], str]

#: a user that rounding leaves this far (m) outside the area is put back on the border;
#: anything farther is a modelling error and raises
_ROUNDING_M = 1e-9


def move_duration_s(cell_m: float = 100.0, uav_speed_mps: float = UAV_SPEED_MPS) -> float:
    """The time one move of the UAVs takes (s): one grid cell at the UAVs' speed, 10 s for
    100 m cells at 10 m/s. It is the ``dt_s`` of a :meth:`UserMobility.step` per move.

    :param cell_m: side of one grid cell (m)
    :param uav_speed_mps: speed of a UAV (m/s)
    """
    _positive("cell_m", cell_m)
    _positive("uav_speed_mps", uav_speed_mps)
    return float(cell_m) / float(uav_speed_mps)


# --- validation ----------------------------------------------------------------------------


def _number(field: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ValueError(f"{field}={value!r} must be a number")
    out = float(value)
    if math.isnan(out):
        raise ValueError(f"{field}={value!r} must be a number, not NaN")
    return out


def _positive(field: str, value: Any, allow_inf: bool = False) -> float:
    out = _number(field, value)
    if not out > 0.0 or (math.isinf(out) and not allow_inf):
        raise ValueError(f"{field}={value!r} must be a positive{'' if allow_inf else ' finite'} number")
    return out


def _non_negative(field: str, value: Any) -> float:
    out = _number(field, value)
    if not (0.0 <= out < math.inf):
        raise ValueError(f"{field}={value!r} must be a finite number >= 0")
    return out


def _range(field: str, value: Any, allow_zero: bool = False, classes: bool = True) -> Tuple[float, float]:
    """``(lo, hi)`` from one number, a pair or (``classes``: speeds) a name of :data:`SPEED_CLASSES`."""
    if isinstance(value, str) and classes:
        if value not in SPEED_CLASSES:
            raise ValueError(f"{field}={value!r} is not a speed class; one of {sorted(SPEED_CLASSES)}")
        return SPEED_CLASSES[value]
    if isinstance(value, Real) and not isinstance(value, bool):
        pair: Sequence[Any] = (value, value)
    elif isinstance(value, (tuple, list)) and len(value) == 2:
        pair = value
    else:
        kinds = "a number, a (lo, hi) pair or a speed class" if classes else "a number or a (lo, hi) pair"
        raise ValueError(f"{field}={value!r} must be {kinds}")
    lo, hi = (_number(field, v) for v in pair)
    if not (0.0 <= lo <= hi < math.inf) or (lo == 0.0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{field}={value!r} must be finite with {bound} lo <= hi")
    return lo, hi


def _users(users_xy: Any, side_m: float) -> np.ndarray:
    xy = np.asarray(users_xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"users_xy of shape {xy.shape} must be (U, 2)")
    if not np.all(np.isfinite(xy)):
        raise ValueError("users_xy must be finite")
    if xy.size and (xy.min() < 0.0 or xy.max() > side_m):
        raise ValueError(f"users_xy must lie inside [0, side_m]^2 = [0, {side_m}]^2; "
                         f"found coordinates from {xy.min()} to {xy.max()}")
    return xy.copy()


# --- geometry helpers ----------------------------------------------------------------------


def trace_user_ids(users_per_move: Sequence[np.ndarray],
                   user_ids_per_move: Optional[Sequence[Any]] = None) -> list:
    """The persistent user ids of a trace of users per move: ``user_ids_per_move`` as int64
    arrays, one ``(U_t,)`` per snapshot, or ``arange(U_t)`` per snapshot when ``None``.

    :param users_per_move: users ``(U_t, 2)`` per snapshot
    :param user_ids_per_move: their ids, or ``None``
    :raise ValueError: a count or shape that does not match the users
    """
    if user_ids_per_move is None:
        return [np.arange(len(u), dtype=np.int64) for u in users_per_move]
    ids = [np.asarray(i, dtype=np.int64) for i in user_ids_per_move]
    bad = [t for t, (u, i) in enumerate(zip(users_per_move, ids)) if i.shape != (len(u),)]
    if len(ids) != len(users_per_move) or bad:
        raise ValueError("user_ids_per_move must hold one (U_t,) id array per snapshot of users_per_move "
                         f"(mismatch at {bad[:3] or 'the count'})")
    return ids


def reflect(x: np.ndarray, side_m: float) -> Tuple[np.ndarray, np.ndarray]:
    """Fold coordinates into ``[0, side_m]`` by reflection at both borders (any number of
    times): the position of a walker that bounces off the borders.

    :param x: unconstrained coordinates (m), any shape
    :param side_m: side of the area (m)
    :return: the folded coordinates, and whether each was mirrored an odd number of times
        (its velocity along that axis is reversed)
    """
    period = 2.0 * side_m
    m = np.mod(x, period)
    flipped = m > side_m
    return np.where(flipped, period - m, m), flipped


def _uniform_directions(n: int, rng: np.random.Generator) -> np.ndarray:
    angle = rng.uniform(0.0, 2.0 * math.pi, n)
    return np.stack([np.cos(angle), np.sin(angle)], axis=1)
