"""The paper's per-UAV reward.

Reward of UAV ``i`` (``"heatmap"`` mode)::

    alpha1 * served_i + alpha2 * served_total / I + alpha3 * covered_density
        - sum_{j != i} max(0, (1 - d_ij / 2r) * p_max),   p_max = d_p * U / I

``covered_density`` is the sum of the density ``H2`` over the intersections covered by any
UAV; ``d_ij`` the horizontal UAV distance (m). The paper writes "+ penalty"; it is a penalty
and is subtracted. ``"non_hm"`` mode keeps only the first two terms. A reward component
(:class:`PaperReward`, or your own with the same two members) is what
:class:`sb3_mun.core.model.MUNModel` takes.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Tuple

import numba as nb
import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.core.records import pack


class RewardParams(NamedTuple):
    """Constants of the reward (:func:`~sb3_mun.core.records.pack` makes the record the
    kernels take).

    :param cell_m: grid cell side (m)
    :param coverage_radius_m: coverage radius ``r`` (m)
    :param alpha1: weight of the UAV's own served users
    :param alpha2: weight of all served users (divided by ``I``)
    :param alpha3: weight of the covered heatmap density
    :param d_p: overlap penalty scale (``p_max = d_p * U / I``)
    :param heatmap_mode: the four-part reward (``reward_mode="heatmap"``) or its first two terms
    """

    cell_m: float
    coverage_radius_m: float
    alpha1: float
    alpha2: float
    alpha3: float
    d_p: float
    heatmap_mode: bool

    @classmethod
    def from_config(cls, cfg: MUNConfig) -> "RewardParams":
        """The record of a scenario.

        :param cfg: the scenario
        """
        return cls(float(cfg.cell_m), float(cfg.coverage_radius_m), float(cfg.alpha1), float(cfg.alpha2),
                   float(cfg.alpha3), float(cfg.d_p), cfg.reward_mode == "heatmap")


@nb.njit(cache=True)
def covered_density(positions: np.ndarray, density: np.ndarray, stencil: np.ndarray) -> float:
    """Sum of ``density`` over the intersections covered by at least one UAV.

    :param positions: UAV grid indices ``(I, 2)``
    :param density: ``(M, M)`` density
    :param stencil: ``(M, M, M, M)`` coverage stencil (:func:`sb3_mun.core.geometry.coverage_stencil`)
    """
    m = density.shape[0]
    total = 0.0
    for x in range(m):
        for y in range(m):
            for i in range(positions.shape[0]):
                if stencil[positions[i, 0], positions[i, 1], x, y]:
                    total += density[x, y]
                    break
    return total


@nb.njit(cache=True)
def overlap_penalty(positions: np.ndarray, cell_m: float, coverage_radius_m: float,
                    p_max: float) -> np.ndarray:
    """Per-UAV overlap penalty ``sum_{j != i} max(0, (1 - d_ij / 2r) * p_max)`` ``(I,)``.

    :param positions: UAV grid indices ``(I, 2)``
    :param cell_m: grid cell side (m)
    :param coverage_radius_m: coverage radius ``r`` (m)
    :param p_max: penalty of two co-located UAVs
    """
    n = positions.shape[0]
    out = np.zeros(n)
    for i in range(n):
        for j in range(n):
            if i != j:
                dx = (positions[i, 0] - positions[j, 0]) * cell_m
                dy = (positions[i, 1] - positions[j, 1]) * cell_m
                d = math.sqrt(dx * dx + dy * dy)
                out[i] += max(0.0, (1.0 - d / (2.0 * coverage_radius_m)) * p_max)
    return out


@nb.njit(cache=True)
def reward_parts(serving: np.ndarray, positions: np.ndarray, density: np.ndarray,
                 stencil: np.ndarray, rp: np.ndarray) -> Tuple[np.ndarray, int, float, np.ndarray, np.ndarray]:
    """Served counts and reward of every UAV.

    :param serving: serving UAV of each user ``(U,)`` (-1: unserved)
    :param positions: UAV grid indices ``(I, 2)``
    :param density: ``(M, M)`` reward density
    :param stencil: ``(M, M, M, M)`` coverage stencil
    :param rp: the reward constants, a packed :class:`RewardParams`
    :return: ``served`` ``(I,)``, ``served_total``, ``covered_density``, ``penalty`` ``(I,)``,
        ``reward`` ``(I,)``
    """
    p = rp[0]
    cell_m, coverage_radius_m, alpha1, alpha2, alpha3, d_p = p.cell_m, p.coverage_radius_m, p.alpha1, p.alpha2, p.alpha3, p.d_p
    heatmap_mode = p.heatmap_mode
    n_uavs = positions.shape[0]
    served = np.zeros(n_uavs, dtype=np.int64)
    for u in range(serving.shape[0]):
        if serving[u] >= 0:
            served[serving[u]] += 1
    total = served.sum()
    reward = alpha1 * served + alpha2 * total / n_uavs
    if heatmap_mode:
        dens = covered_density(positions, density, stencil)
        penalty = overlap_penalty(positions, cell_m, coverage_radius_m,
                                  d_p * serving.shape[0] / n_uavs)
        reward = reward + alpha3 * dens - penalty
    else:
        dens = 0.0
        penalty = np.zeros(n_uavs)
    return served, total, dens, penalty, reward


class PaperReward:
    """The paper's four-part reward (``"non_hm"`` mode: its first two terms).

    A reward component has ``params(cfg) -> record`` (a packed record,
    :func:`~sb3_mun.core.records.pack`) and ``reward``, a numba function
    ``(serving, positions, density, stencil, record) -> (served, served_total,
    covered_density, penalty, reward)`` as :func:`reward_parts`.
    """

    reward = staticmethod(reward_parts)

    @staticmethod
    def params(cfg: MUNConfig) -> np.ndarray:
        """The packed :class:`RewardParams` of a scenario."""
        return pack(RewardParams.from_config(cfg))
