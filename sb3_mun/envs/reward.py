"""The paper's per-UAV reward and the UAV-position state channels, compiled with numba.

Reward of UAV ``i`` (``"heatmap"`` mode)::

    alpha1 * served_i + alpha2 * served_total / I + alpha3 * covered_density
        - sum_{j != i} max(0, (1 - d_ij / 2r) * p_max),   p_max = d_p * U / I

``covered_density`` is the sum of the density ``H2`` over the intersections covered by any
UAV; ``d_ij`` the horizontal UAV distance (m). The paper writes "+ penalty"; it is a penalty
and is subtracted. ``"non_hm"`` mode keeps only the first two terms.
"""

from __future__ import annotations

import math
from typing import Tuple

import numba as nb
import numpy as np

from sb3_mun.envs import physics as _physics_module
from sb3_mun.envs.physics import _associate_positions
from sb3_mun.numba_cache import flush_if_dependencies_changed


@nb.njit(cache=True)
def covered_density(positions: np.ndarray, density: np.ndarray, stencil: np.ndarray) -> float:
    """Sum of ``density`` over the intersections covered by at least one UAV.

    :param positions: UAV grid indices ``(I, 2)``
    :param density: ``(M, M)`` density
    :param stencil: ``(M, M, M, M)`` coverage stencil (see ``coverage_stencil``)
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
                 stencil: np.ndarray, cell_m: float, coverage_radius_m: float,
                 alpha1: float, alpha2: float, alpha3: float, d_p: float,
                 heatmap_mode: bool) -> Tuple[np.ndarray, int, float, np.ndarray, np.ndarray]:
    """Served counts and reward of every UAV.

    :return: ``served`` ``(I,)``, ``served_total``, ``covered_density``, ``penalty`` ``(I,)``,
        ``reward`` ``(I,)``
    """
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


@nb.njit(cache=True)
def position_channels(obs_map: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """The ``(I, 3, M, M)`` float32 observations: map, own one-hot, UAV counts.

    :param obs_map: ``(M, M)`` channel 0
    :param positions: UAV grid indices ``(I, 2)``
    """
    n = positions.shape[0]
    m = obs_map.shape[0]
    obs = np.zeros((n, 3, m, m), dtype=np.float32)
    counts = np.zeros((m, m), dtype=np.float32)
    for i in range(n):
        counts[positions[i, 0], positions[i, 1]] += 1.0
    for i in range(n):
        obs[i, 0] = obs_map
        obs[i, 1, positions[i, 0], positions[i, 1]] = 1.0
        obs[i, 2] = counts
    return obs


@nb.njit(cache=True)
def evaluate_positions(users_xy: np.ndarray, positions: np.ndarray, link_params: np.ndarray,
                       n_rb: int, rb_mode: int, rb_seed: int, density: np.ndarray,
                       stencil: np.ndarray, obs_map: np.ndarray, reward_params: np.ndarray):
    """Association, reward parts and observations at ``positions`` in one compiled call.

    The env's hot path: one dispatch instead of one per quantity (numba's per-call argument
    checks cost more than the arithmetic at these sizes).

    :param users_xy: users ``(U, 2)`` (m)
    :param positions: UAV grid indices ``(I, 2)``
    :param link_params: ``LinkModel`` constants (see :class:`sb3_mun.envs.physics.LinkModel`)
    :param n_rb: RBs per UAV
    :param rb_mode: 0 full load, 1 random
    :param rb_seed: seed of the random RB order
    :param density: ``(M, M)`` reward density
    :param stencil: ``(M, M, M, M)`` coverage stencil
    :param obs_map: ``(M, M)`` float32 state channel 0
    :param reward_params: ``[cell_m, coverage_radius_m, alpha1, alpha2, alpha3, d_p, heatmap_mode]``
    :return: ``serving, rbs, served, served_total, covered_density, penalty, reward, obs``
    """
    cell_m = reward_params[0]
    uavs_xy = positions.astype(np.float64) * cell_m
    serving, rbs = _associate_positions(users_xy, uavs_xy, link_params, n_rb, rb_mode, rb_seed)
    served, total, dens, penalty, reward = reward_parts(
        serving, positions, density, stencil, cell_m, reward_params[1], reward_params[2],
        reward_params[3], reward_params[4], reward_params[5], reward_params[6] > 0.5)
    obs = position_channels(obs_map, positions)
    return serving, rbs, served, total, dens, penalty, reward, obs


@nb.njit(cache=True)
def apply_moves(positions: np.ndarray, actions: np.ndarray, grid_m: int) -> np.ndarray:
    """New grid positions after one move per UAV; a move off the area is void (C4).

    Actions: 0 +y, 1 -y, 2 -x, 3 +x, 4 hover. Returns an empty array if an action is not 0..4.

    :param positions: UAV grid indices ``(I, 2)``
    :param actions: ``(I,)`` ints
    :param grid_m: intersections per side
    """
    n = positions.shape[0]
    out = positions.copy()
    for i in range(n):
        a = actions[i]
        if a < 0 or a > 4:
            return np.empty((0, 2), dtype=np.int64)
        x, y = positions[i, 0], positions[i, 1]
        if a == 0:
            y += 1
        elif a == 1:
            y -= 1
        elif a == 2:
            x -= 1
        elif a == 3:
            x += 1
        if 0 <= x < grid_m and 0 <= y < grid_m:
            out[i, 0] = x
            out[i, 1] = y
    return out


# evaluate_positions inlines the physics kernels: recompile it when physics.py changes
flush_if_dependencies_changed((evaluate_positions,), (_physics_module,), "reward")
