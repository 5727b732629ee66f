"""Arrivals and departures of users, composable with any mobility model (``churn=``)."""

from __future__ import annotations

import math

import numpy as np

from sb3_mun.core.mobility.common import _non_negative, _positive, reflect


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
