"""``"gauss_markov"``: a velocity with memory around a mean velocity."""

from __future__ import annotations

import math
from typing import Dict, Optional, Tuple

import numba as nb
import numpy as np

from sb3_mun.core.mobility.base import UserMobility
from sb3_mun.core.mobility.churn import UserChurn
from sb3_mun.core.mobility.common import SpeedSpec, _non_negative, _number, _positive, _range, move_duration_s


def _uniform_directions(n: int, rng: np.random.Generator) -> np.ndarray:
    angle = rng.uniform(0.0, 2.0 * math.pi, n)
    return np.stack([np.cos(angle), np.sin(angle)], axis=1)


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
