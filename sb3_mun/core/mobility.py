"""User mobility: how the ground users move between two moves of the UAVs, and how they
arrive and leave.

A mobility model is a component with one interface, :class:`UserMobility`:
``reset(users_xy, side_m, rng)`` starts it from a UD, ``step(dt_s)`` advances the users by
``dt_s`` seconds, and ``positions``, ``ids`` and ``speeds_mps`` are its state. The models
(:data:`MOBILITY_MODELS`, built by name with :func:`make_mobility`):

- :class:`StaticMobility` (``"static"``): nobody moves;
- :class:`RandomWaypoint` (``"random_waypoint"``): straight legs to uniform waypoints at
  uniform speeds, with optional pauses;
- :class:`GaussMarkov` (``"gauss_markov"``): a velocity with memory around a mean velocity;
- :class:`GroupMobility` (``"group"``): reference point group mobility, whole hot spots drift;
- :class:`RoadMobility` (``"road"``): users along a Manhattan grid of streets.

Any model takes a :class:`UserChurn` (``churn=``), Poisson arrivals and exponential stays, so
the number of users changes.

Units: metres, seconds, metres per second. One move of the UAVs takes
:func:`move_duration_s` seconds (a UAV crosses one 100 m cell at :data:`UAV_SPEED_MPS`,
10 s), the natural ``dt_s`` of a step. Users always stay inside ``[0, side_m]^2``: every
model *reflects* at the borders (a user that would cross a border continues as its mirror
image); nothing is clipped. All randomness comes from the ``rng`` given to ``reset``, so one
seed gives one trajectory.

State arrays are replaced at every step, never written in place: an array kept from one step
keeps that step's values.
"""

from __future__ import annotations

import inspect
import math
from numbers import Real
from typing import Any, Dict, Optional, Sequence, Tuple, Union

import numba as nb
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


@nb.njit(cache=True)
def _fold(x: float, side_m: float) -> float:
    m = x % (2.0 * side_m)
    return 2.0 * side_m - m if m > side_m else m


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


# --- churn ---------------------------------------------------------------------------------


class UserChurn:
    """Arrivals and departures, composable with any mobility model (``churn=``).

    Users arrive as a Poisson process of rate ``arrival_rate_per_s`` and each stays an
    exponential time of mean ``mean_stay_s``, the initial users included (memoryless: in a
    step of ``dt_s`` each present user leaves with probability ``1 - exp(-dt_s / mean_stay_s)``).
    The step's arrivals, ``Poisson(arrival_rate_per_s * dt_s)``, come at uniform times within
    the step; those whose stay ends before the step does are never seen, so the users that
    appear number ``Poisson(rate * mean_stay * (1 - exp(-dt_s / mean_stay)))``. The count is
    then exactly the continuous-time M/M/inf queue seen once per step: with
    ``arrival_rate_per_s = U0 / mean_stay_s`` its expected value stays at ``U0``
    (:attr:`stationary_users`), whatever ``dt_s``.

    Where arrivals appear (``placement``): ``"near_users"`` (the default) next to a present
    user drawn uniformly, offset by an isotropic Gaussian of ``near_std_m`` per axis and
    reflected into the area, so a UD's hot spots keep drawing newcomers (uniform over the area
    while nobody is present); ``"uniform"``: uniform over the area. A model then places them
    by its own rule (on a road, in the nearest group). Within a step: users move, then leave,
    then the arrivals are appended after the present users.

    :param arrival_rate_per_s: mean arrivals per second (``>= 0``)
    :param mean_stay_s: mean stay of a user (s); ``math.inf``: nobody leaves
    :param placement: ``"near_users"`` or ``"uniform"``
    :param near_std_m: spread of a ``"near_users"`` arrival around its user (m, per axis)
    """

    PLACEMENTS = ("near_users", "uniform")

    def __init__(self, arrival_rate_per_s: float = 0.0, mean_stay_s: float = math.inf,
                 placement: str = "near_users", near_std_m: float = 50.0) -> None:
        self.arrival_rate_per_s = _non_negative("arrival_rate_per_s", arrival_rate_per_s)
        self.mean_stay_s = _positive("mean_stay_s", mean_stay_s, allow_inf=True)
        if placement not in self.PLACEMENTS:
            raise ValueError(f"placement={placement!r} is not one of {list(self.PLACEMENTS)}")
        self.placement = placement
        self.near_std_m = _positive("near_std_m", near_std_m)

    @property
    def stationary_users(self) -> float:
        """The expected number of users in the long run, ``arrival_rate_per_s * mean_stay_s``
        (``inf`` when nobody leaves but users arrive)."""
        if self.arrival_rate_per_s == 0.0:
            return 0.0
        return self.arrival_rate_per_s * self.mean_stay_s

    def leave_probability(self, dt_s: float) -> float:
        """The probability that a present user leaves within ``dt_s`` seconds.

        :param dt_s: the step (s)
        """
        return -math.expm1(-dt_s / self.mean_stay_s)

    def expected_arrivals(self, dt_s: float) -> float:
        """The expected number of users that arrive within a step of ``dt_s`` seconds and are
        still present at its end.

        :param dt_s: the step (s)
        """
        if math.isinf(self.mean_stay_s):
            return self.arrival_rate_per_s * dt_s
        return self.arrival_rate_per_s * self.mean_stay_s * self.leave_probability(dt_s)

    def departures(self, n_users: int, dt_s: float, rng: np.random.Generator) -> np.ndarray:
        """Which of ``n_users`` present users leave within the step, ``(n_users,)`` bool.

        :param n_users: users present
        :param dt_s: the step (s)
        :param rng: the model's random stream
        """
        if math.isinf(self.mean_stay_s) or n_users == 0:
            return np.zeros(n_users, dtype=bool)
        return rng.random(n_users) < self.leave_probability(dt_s)

    def arrivals(self, positions: np.ndarray, side_m: float, dt_s: float,
                 rng: np.random.Generator) -> np.ndarray:
        """Positions ``(A, 2)`` (m) of the users that arrive within the step.

        :param positions: positions of the present users ``(U, 2)`` (m), after departures
        :param side_m: side of the area (m)
        :param dt_s: the step (s)
        :param rng: the model's random stream
        """
        if self.arrival_rate_per_s == 0.0:
            return np.empty((0, 2))
        n = int(rng.poisson(self.expected_arrivals(dt_s)))
        if n == 0:
            return np.empty((0, 2))
        if self.placement == "uniform" or len(positions) == 0:
            return rng.uniform(0.0, side_m, (n, 2))
        near = positions[rng.integers(len(positions), size=n)]
        return reflect(near + rng.normal(0.0, self.near_std_m, (n, 2)), side_m)[0]

    def __repr__(self) -> str:
        return (f"UserChurn(arrival_rate_per_s={self.arrival_rate_per_s!r}, mean_stay_s={self.mean_stay_s!r}, "
                f"placement={self.placement!r}, near_std_m={self.near_std_m!r})")


# --- the models ----------------------------------------------------------------------------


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


class StaticMobility(UserMobility):
    """Nobody moves: positions are the same at every step (churn still adds and removes
    users).

    :param churn: arrivals and departures
    """

    name = "static"

    def _new_users(self, xy: np.ndarray) -> Dict[str, np.ndarray]:
        return {"positions": xy.copy(), "speeds_mps": np.zeros(len(xy))}

    def _move(self, dt_s: float) -> Dict[str, np.ndarray]:
        return {}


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


class GaussMarkov(UserMobility):
    """Gauss-Markov mobility: each user's velocity ``v`` (m/s, 2-D) has memory around its own
    mean velocity ``m`` (speed drawn in ``mean_speed_mps``, direction uniform)::

        v_t = a v_{t-1} + (1 - a) m + sqrt(1 - a^2) sigma w_t,    a = alpha^(dt / alpha_dt_s)

    with ``w_t`` standard normal per axis, then ``x_t = x_{t-1} + v_t dt``. ``alpha`` is the
    memory over ``alpha_dt_s`` seconds (one move by default), so steps of other lengths
    follow the same Ornstein-Uhlenbeck process; each velocity component has stationary
    standard deviation ``sigma_mps`` around its mean. Border rule: reflection; a user mirrored
    at a border has that component of both ``v`` and ``m`` reversed (its mirror image moves
    on). Initial velocities are drawn from the stationary law, ``m + sigma w``.
    ``speeds_mps`` is ``|v_t|``, the speed of the last step.

    :param mean_speed_mps: mean speed (m/s): one value, a ``(lo, hi)`` range (uniform per
        user) or a name of :data:`SPEED_CLASSES`; 0 allowed
    :param alpha: memory in ``[0, 1]`` over ``alpha_dt_s`` (1: straight lines, 0: no memory)
    :param sigma_mps: stationary standard deviation of each velocity component (m/s)
    :param alpha_dt_s: the time ``alpha`` refers to (s)
    :param churn: arrivals and departures
    """

    name = "gauss_markov"

    def __init__(self, mean_speed_mps: SpeedSpec = 1.0, alpha: float = 0.75, sigma_mps: float = 0.5,
                 alpha_dt_s: Optional[float] = None, churn: Optional[UserChurn] = None) -> None:
        super().__init__(churn)
        self.mean_speed_range = _range("mean_speed_mps", mean_speed_mps, allow_zero=True)
        self.alpha = _number("alpha", alpha)
        if not 0.0 <= self.alpha <= 1.0:
            raise ValueError(f"alpha={alpha!r} must lie in [0, 1]")
        self.sigma_mps = _non_negative("sigma_mps", sigma_mps)
        self.alpha_dt_s = move_duration_s() if alpha_dt_s is None else _positive("alpha_dt_s", alpha_dt_s)

    @property
    def velocities_mps(self) -> np.ndarray:
        """``(U_t, 2)`` the velocity of each user over the last step (m/s)."""
        return self._users["velocities_mps"]

    def _new_users(self, xy: np.ndarray) -> Dict[str, np.ndarray]:
        n = len(xy)
        mean = _uniform_directions(n, self.rng) * self.rng.uniform(*self.mean_speed_range, n)[:, None]
        v = mean + self.sigma_mps * self.rng.standard_normal((n, 2))
        return {"positions": xy.copy(), "velocities_mps": v, "mean_velocities_mps": mean,
                "speeds_mps": np.hypot(v[:, 0], v[:, 1])}

    def _move(self, dt_s: float) -> Dict[str, np.ndarray]:
        u = self._users
        a = self.alpha ** (dt_s / self.alpha_dt_s)
        b = math.sqrt(max(1.0 - a * a, 0.0)) * self.sigma_mps
        w = self.rng.standard_normal((self.n_users, 2))
        pos, v, mean, speeds = _gauss_markov_step(u["positions"], u["velocities_mps"], u["mean_velocities_mps"],
                                                  w, a, b, dt_s, self.side_m)
        return {"positions": pos, "velocities_mps": v, "mean_velocities_mps": mean, "speeds_mps": speeds}


@nb.njit(cache=True)
def _gauss_markov_step(pos: np.ndarray, v: np.ndarray, mean: np.ndarray, w: np.ndarray, a: float, b: float,
                       dt_s: float, side_m: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One Gauss-Markov step (new arrays): ``v <- a v + (1 - a) mean + b w``, ``x <- x + v dt``
    reflected at the borders, with ``v`` and ``mean`` mirrored along a reflected axis."""
    n = pos.shape[0]
    pos_out, v_out, mean_out, speeds = np.empty_like(pos), np.empty_like(v), mean.copy(), np.empty(n)
    period = 2.0 * side_m
    for k in range(n):
        for ax in range(2):
            v_out[k, ax] = a * v[k, ax] + (1.0 - a) * mean[k, ax] + b * w[k, ax]
        speeds[k] = math.sqrt(v_out[k, 0] * v_out[k, 0] + v_out[k, 1] * v_out[k, 1])
        for ax in range(2):
            m = (pos[k, ax] + v_out[k, ax] * dt_s) % period
            if m > side_m:
                m = period - m
                v_out[k, ax] = -v_out[k, ax]
                mean_out[k, ax] = -mean_out[k, ax]
            pos_out[k, ax] = m
    return pos_out, v_out, mean_out, speeds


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


#: the mobility models by name
MOBILITY_MODELS: Dict[str, type] = {cls.name: cls for cls in
                                    (StaticMobility, RandomWaypoint, GaussMarkov, GroupMobility, RoadMobility)}


def make_mobility(name: str, **params: Any) -> UserMobility:
    """A mobility model by its name in :data:`MOBILITY_MODELS`, with its parameters (each
    model's constructor; ``churn=`` a :class:`UserChurn` for any of them).

    :param name: ``"static"``, ``"random_waypoint"``, ``"gauss_markov"``, ``"group"`` or
        ``"road"``
    :param params: the model's parameters
    :raises ValueError: an unknown name or parameter, or a bad value (naming the field and value)
    """
    if name not in MOBILITY_MODELS:
        raise ValueError(f"name={name!r} is not a mobility model; one of {sorted(MOBILITY_MODELS)}")
    cls = MOBILITY_MODELS[name]
    known = [p for p in inspect.signature(cls).parameters if p != "self"]
    for key, value in params.items():
        if key not in known:
            raise ValueError(f"{key}={value!r} is not a parameter of {name!r}; its parameters: {known}")
    return cls(**params)
