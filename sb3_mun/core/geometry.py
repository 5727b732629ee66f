"""The grid: intersections, moves, coverage stencil and conversions to meters.

UAVs stand on the ``M x M`` intersections of the area's grid, indexed ``[x, y]`` (grid
indices, int64); the intersection ``[x, y]`` is at ``(x * cell_m, y * cell_m)`` meters.
"""

from __future__ import annotations

import enum
import functools

import numba as nb
import numpy as np

from sb3_mun.config import MUNConfig


class Action(enum.IntEnum):
    """The five moves of a UAV: one cell along an axis, or hover."""

    UP = 0  #: +y
    DOWN = 1  #: -y
    LEFT = 2  #: -x
    RIGHT = 3  #: +x
    HOVER = 4


#: ``MOVES[a]``: grid step ``(dx, dy)`` of action ``a``
MOVES = np.array([(0, 1), (0, -1), (-1, 0), (1, 0), (0, 0)], dtype=np.int64)
MOVES.setflags(write=False)
#: number of actions
N_ACTIONS = len(Action)


def grid_to_xy(positions: np.ndarray, cfg: MUNConfig) -> np.ndarray:
    """Grid indices ``(..., 2)`` -> horizontal positions in meters ``(..., 2)`` (float64).

    :param positions: intersection indices
    :param cfg: the scenario (``cell_m``)
    """
    return np.asarray(positions, dtype=np.float64) * cfg.cell_m


@functools.lru_cache(maxsize=16)
def coverage_stencil(cfg: MUNConfig) -> np.ndarray:
    """``(M, M, M, M)`` bool: ``[x, y]`` -> intersections within the coverage radius of it.

    :param cfg: the scenario
    """
    m = cfg.grid_m
    pts = np.stack(np.meshgrid(np.arange(m), np.arange(m), indexing="ij"), axis=-1) * cfg.cell_m
    d2 = ((pts[:, :, None, None, :] - pts[None, None, :, :, :]) ** 2).sum(-1)
    out = d2 <= cfg.coverage_radius_m**2
    out.setflags(write=False)
    return out


@nb.njit(cache=True)
def apply_moves(positions: np.ndarray, actions: np.ndarray, grid_m: int) -> np.ndarray:
    """New grid positions after one move per UAV (:data:`MOVES`); a move off the area is void
    (the UAV stays: the paper's constraint that UAVs stay inside the area).

    :param positions: UAV grid indices ``(I, 2)``
    :param actions: ``(I,)`` ints in ``0..4``
    :param grid_m: intersections per side
    :return: ``(I, 2)`` positions, or an empty ``(0, 2)`` array if an action is not in ``0..4``
    """
    n = positions.shape[0]
    out = positions.copy()
    for i in range(n):
        a = actions[i]
        if a < 0 or a >= MOVES.shape[0]:
            return np.empty((0, 2), dtype=np.int64)
        x = positions[i, 0] + MOVES[a, 0]
        y = positions[i, 1] + MOVES[a, 1]
        if 0 <= x < grid_m and 0 <= y < grid_m:
            out[i, 0] = x
            out[i, 1] = y
    return out


def check_grid_positions(positions, n_uavs: int, grid_m: int, name: str = "uav_positions") -> np.ndarray:
    """``positions`` as ``(n_uavs, 2)`` int64 grid indices, or a ``ValueError`` naming ``name``.

    :param positions: UAV grid indices ``(I, 2)``, ints
    :param n_uavs: the expected ``I``
    :param grid_m: intersections per side (indices in ``0 .. grid_m - 1``)
    :param name: the argument's name in the message
    """
    pos = np.asarray(positions)
    if pos.shape != (n_uavs, 2) or not np.issubdtype(pos.dtype, np.integer) or pos.dtype == np.bool_:
        raise ValueError(f"{name} must be an int array of shape ({n_uavs}, 2) (grid indices), got {pos.dtype} {pos.shape}")
    if np.any((pos < 0) | (pos >= grid_m)):
        raise ValueError(f"{name}={pos.tolist()}: indices must lie in [0, {grid_m - 1}]")
    return pos.astype(np.int64)


def check_users(users_xy, side_m: float, name: str = "users") -> np.ndarray:
    """``users_xy`` as C-contiguous float64 ``(U, 2)`` positions, finite and inside the area
    ``[0, side_m]^2``, or a ``ValueError`` naming ``name`` and the first user at fault.

    :param users_xy: user positions (m)
    :param side_m: side of the square area (m)
    :param name: the argument's name in the message
    """
    try:
        users = np.ascontiguousarray(users_xy, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of (x, y) positions in m, got {type(users_xy).__name__}") from None
    if users.ndim != 2 or users.shape[1] != 2 or users.shape[0] < 1:
        raise ValueError(f"{name} must have shape (U, 2) with U >= 1, got shape {users.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(users), axis=1))
    if bad.size:
        u = int(bad[0])
        raise ValueError(f"{name}[{u}]={users[u].tolist()}: positions must be finite ({bad.size} user(s) not)")
    outside = np.flatnonzero(np.any((users < 0.0) | (users > side_m), axis=1))
    if outside.size:
        u = int(outside[0])
        raise ValueError(f"{name}[{u}]={users[u].tolist()} lies outside the area [0, {side_m}] m "
                         f"({outside.size} user(s) outside)")
    return users


def random_start_positions(rng: np.random.Generator, n_uavs: int, grid_m: int) -> np.ndarray:
    """``n_uavs`` distinct intersections drawn uniformly (the UAVs are distinct agents at
    distinct positions: two UAVs on one intersection would see the same state).

    :param rng: random generator
    :param n_uavs: UAVs ``I``
    :param grid_m: intersections per side ``M``
    :return: ``(I, 2)`` int64 grid indices ``[x, y]``
    """
    if n_uavs > grid_m * grid_m:
        raise ValueError(f"n_uavs={n_uavs}: more UAVs than the {grid_m * grid_m} intersections")
    flat = rng.choice(grid_m * grid_m, size=n_uavs, replace=False)
    return np.stack([flat // grid_m, flat % grid_m], axis=1).astype(np.int64)
