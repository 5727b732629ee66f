"""Each UAV's state, float32, channel-first, index ``[x, y]``.

- ``observation="grid"`` (the paper's): ``(I, 3, M, M)`` over the whole area: the UD map
  (channel 0, divided by its maximum), the UAV's own position (1) and all UAV positions (2).
- ``observation="local"``: ``(I, 6, W, W)``, ``W = 2 * local_radius + 1``, a window centred on
  the UAV, of the same shape on every grid and for every fleet (:func:`local_windows`): the UD
  map as a load (channel 0: users per cell over :func:`capacity_density`, so a crowd reads the
  same on every area), the other UAVs (1: how many stand on each intersection) and the area
  (2: 1 on intersections inside it); channels 3-5 the same over blocks of ``coarse_cells``
  x ``coarse_cells`` intersections, so the window sees ``coarse_cells`` times farther at a
  coarser resolution. Outside the area every channel is 0.
"""

from __future__ import annotations

from typing import Tuple

import math

import numba as nb
import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.core.heatmap import density_map, density_map_per_move, user_counts


def observation_map(users_xy: np.ndarray, cfg: MUNConfig, per_move: bool = False) -> Tuple[np.ndarray, np.ndarray]:
    """State channel 0 and the density used by the reward, for one UD.

    ``"heatmap"`` mode: the density ``H2`` (:func:`density_map`, sums to ``U``); channel 0 is
    ``H2 / max(H2)``. ``"non_hm"`` mode: users per intersection cell; channel 0 is the counts
    divided by their maximum. Both channels lie in ``[0, 1]``, so the ablation isolates the
    smoothing and the density reward, not the input scale.

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :param per_move: compute ``H2`` by the per-move kernels
        (:func:`~sb3_mun.core.heatmap.density_map_per_move`: equal up to the order of the sums,
        several times faster; the dynamic env's) instead of :func:`density_map`
    :return: ``(channel0, density)``, each ``(M, M)``
    """
    heatmap = density_map_per_move if per_move else density_map
    dens = heatmap(users_xy, cfg) if cfg.reward_mode == "heatmap" else user_counts(users_xy, cfg)
    if cfg.observation == "local":
        return dens / capacity_density(cfg), dens
    peak = dens.max()
    return (dens / peak if peak > 0 else dens), dens


def capacity_density(cfg: MUNConfig) -> float:
    """Users per grid cell at which one coverage footprint holds a UAV's ``n_rb`` users:
    ``n_rb * cell_m^2 / (pi r^2)`` (1.56 under Table I); the unit of the ``"local"`` map.

    :param cfg: the scenario
    """
    return cfg.n_rb * cfg.cell_m ** 2 / (math.pi * cfg.coverage_radius_m ** 2)


def observation_radius(cfg: MUNConfig) -> int:
    """The window radius the compiled step takes: ``local_radius``, or -1 for ``"grid"``.

    :param cfg: the scenario
    """
    return cfg.local_radius if cfg.observation == "local" else -1


def observation_shape(cfg: MUNConfig) -> tuple:
    """The shape of one UAV's state: ``(3, M, M)`` or ``(6, W, W)``.

    :param cfg: the scenario
    """
    if cfg.observation == "local":
        return (6, 2 * cfg.local_radius + 1, 2 * cfg.local_radius + 1)
    return (3, cfg.grid_m, cfg.grid_m)


@nb.njit(cache=True)
def position_channels(obs_map: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """The ``(I, 3, M, M)`` float32 observations: map, own one-hot, UAV counts.

    :param obs_map: ``(M, M)`` channel 0
    :param positions: UAV grid indices ``(I, 2)``
    """
    n = positions.shape[0]
    m = obs_map.shape[0]
    obs = np.zeros((n, 3, m, m), dtype=np.float32)
    counts = uav_counts(positions, m)
    for i in range(n):
        obs[i, 0] = obs_map
        obs[i, 1, positions[i, 0], positions[i, 1]] = 1.0
        obs[i, 2] = counts
    return obs


@nb.njit(cache=True)
def uav_counts(positions: np.ndarray, grid_m: int) -> np.ndarray:
    """``(M, M)`` float32: how many UAVs stand on each intersection.

    :param positions: UAV grid indices ``(I, 2)``
    :param grid_m: intersections per side
    """
    counts = np.zeros((grid_m, grid_m), dtype=np.float32)
    for i in range(positions.shape[0]):
        counts[positions[i, 0], positions[i, 1]] += 1.0
    return counts


@nb.njit(cache=True)
def window_into(out: np.ndarray, obs_map: np.ndarray, counts: np.ndarray, px: int, py: int,
                radius: int, coarse: int) -> None:
    """Write the ``(6, W, W)`` window of the UAV at ``(px, py)`` into ``out`` (zeroed by the
    caller); see :func:`local_windows`.

    :param out: ``(6, W, W)`` float32, zeros
    :param obs_map: ``(M, M)`` channel 0
    :param counts: ``(M, M)`` UAVs per intersection, the UAV itself included (:func:`uav_counts`)
    :param px: the UAV's x index
    :param py: the UAV's y index
    :param radius: intersections (fine) or blocks (coarse) the window reaches on each side
    :param coarse: block side (intersections), odd
    """
    m = obs_map.shape[0]
    w = 2 * radius + 1
    h = coarse // 2
    inv = 1.0 / (coarse * coarse)
    x0 = px - radius
    y0 = py - radius
    for a in range(max(0, -x0), min(w, m - x0)):
        for b in range(max(0, -y0), min(w, m - y0)):
            out[0, a, b] = obs_map[x0 + a, y0 + b]
            out[1, a, b] = counts[x0 + a, y0 + b]
            out[2, a, b] = 1.0
    out[1, radius, radius] -= 1.0  # the UAV itself
    for a in range(w):
        cx = px + coarse * (a - radius)
        if cx + h < 0 or cx - h >= m:
            continue
        for b in range(w):
            cy = py + coarse * (b - radius)
            if cy + h < 0 or cy - h >= m:
                continue
            load = 0.0
            uavs = 0.0
            inside = 0.0
            for x in range(max(0, cx - h), min(m, cx + h + 1)):
                for y in range(max(0, cy - h), min(m, cy + h + 1)):
                    load += obs_map[x, y]
                    uavs += counts[x, y]
                    inside += 1.0
            if a == radius and b == radius:
                uavs -= 1.0
            out[3, a, b] = load * inv
            out[4, a, b] = uavs
            out[5, a, b] = inside * inv


@nb.njit(cache=True)
def local_windows(obs_map: np.ndarray, positions: np.ndarray, radius: int, coarse: int) -> np.ndarray:
    """The ``(I, 6, W, W)`` float32 windows centred on each UAV, ``W = 2 * radius + 1``.

    Channels 0-2 at the grid's resolution (pixel ``[a, b]`` is intersection
    ``(x + a - radius, y + b - radius)``): the map, the other UAVs on it, 1 if it is inside the
    area. Channels 3-5 the same over ``coarse x coarse`` blocks of intersections (pixel
    ``[a, b]`` is the block centred on ``(x + coarse (a - radius), y + coarse (b - radius))``):
    the map's mean, the other UAVs in it, the share of the block inside the area. Outside the
    area everything is 0. The cost per UAV is ``W^2 coarse^2``, whatever the fleet.

    :param obs_map: ``(M, M)`` channel 0
    :param positions: UAV grid indices ``(I, 2)``
    :param radius: intersections (fine) or blocks (coarse) the window reaches on each side
    :param coarse: block side (intersections), odd
    """
    n = positions.shape[0]
    w = 2 * radius + 1
    counts = uav_counts(positions, obs_map.shape[0])
    obs = np.zeros((n, 6, w, w), dtype=np.float32)
    for i in range(n):
        window_into(obs[i], obs_map, counts, positions[i, 0], positions[i, 1], radius, coarse)
    return obs


@nb.njit(cache=True)
def uav_observations(obs_map: np.ndarray, positions: np.ndarray, radius: int, coarse: int) -> np.ndarray:
    """Every UAV's state: :func:`local_windows` for ``radius >= 0``, else
    :func:`position_channels` (see :func:`observation_radius`).

    :param obs_map: ``(M, M)`` channel 0
    :param positions: UAV grid indices ``(I, 2)``
    :param radius: window radius, or -1 for the whole-area state
    :param coarse: block side of the window's coarse channels
    """
    if radius >= 0:
        return local_windows(obs_map, positions, radius, coarse)
    return position_channels(obs_map, positions)


@nb.njit(cache=True)
def local_window_batch(maps_flat: np.ndarray, map_offsets: np.ndarray, map_sides: np.ndarray, ud: np.ndarray,
                       positions: np.ndarray, n_uavs: np.ndarray, agent: np.ndarray, radius: int,
                       coarse: int) -> np.ndarray:
    """The :func:`local_windows` of one UAV per sample, for samples of UDs on grids of any size.

    :param maps_flat: every UD's ``(M_k, M_k)`` channel 0, flattened and concatenated
    :param map_offsets: where UD ``k``'s map starts in ``maps_flat``
    :param map_sides: ``M_k`` of every UD
    :param ud: ``(B,)`` the UD of each sample
    :param positions: ``(B, P, 2)`` UAV grid indices (the first ``n_uavs[s]`` are the fleet)
    :param n_uavs: ``(B,)`` fleet size of each sample
    :param agent: ``(B,)`` which UAV of the fleet observes
    :param radius: window radius
    :param coarse: block side of the coarse channels
    :return: ``(B, 6, W, W)`` float32
    """
    b = ud.shape[0]
    w = 2 * radius + 1
    out = np.zeros((b, 6, w, w), dtype=np.float32)
    for s in range(b):
        k = ud[s]
        m = map_sides[k]
        obs_map = maps_flat[map_offsets[k]:map_offsets[k] + m * m].reshape((m, m))
        counts = uav_counts(positions[s, :n_uavs[s]], m)
        i = agent[s]
        window_into(out[s], obs_map, counts, positions[s, i, 0], positions[s, i, 1], radius, coarse)
    return out
