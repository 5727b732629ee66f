"""The user-distribution (UD) heatmap of the paper's Algorithm 1, and its downsampling onto
the UAV grid.

Index convention: ``[x, y]`` everywhere (pixel ``[i, j]`` is at ``x = i * side / (n - 1)``,
``y = j * side / (n - 1)``); plot with a transpose (``imshow(h.T, origin="lower")``).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numba as nb
import numpy as np


def _check_heatmap_args(side_m: float, n: int, coh_r_m: float, broad_r: int, iterations: int) -> None:
    if not side_m > 0:
        raise ValueError(f"side_m={side_m!r}: must be > 0")
    if not (isinstance(n, (int, np.integer)) and n >= 2):
        raise ValueError(f"n={n!r}: must be an int >= 2")
    if not coh_r_m >= 0:
        raise ValueError(f"coh_r_m={coh_r_m!r}: must be >= 0")
    if not (isinstance(broad_r, (int, np.integer)) and broad_r >= 0):
        raise ValueError(f"broad_r={broad_r!r}: must be an int >= 0")
    if not (isinstance(iterations, (int, np.integer)) and iterations >= 0):
        raise ValueError(f"iterations={iterations!r}: must be an int >= 0")


@nb.njit(cache=True)
def _cohesion_kernel(users: np.ndarray, pixel: np.ndarray, coh_r_m: float) -> np.ndarray:
    n = pixel.shape[0]
    out = np.zeros((n, n))
    step = pixel[n - 1] / (n - 1)
    reach = int(math.ceil(coh_r_m / step)) + 1
    r2 = coh_r_m * coh_r_m
    for u in range(users.shape[0]):
        xu, yu = users[u, 0], users[u, 1]
        ci, cj = int(xu / step), int(yu / step)
        for i in range(max(ci - reach, 0), min(ci + reach + 2, n)):
            dx2 = (pixel[i] - xu) ** 2
            if dx2 > r2:
                continue
            for j in range(max(cj - reach, 0), min(cj + reach + 2, n)):
                if dx2 + (pixel[j] - yu) ** 2 <= r2:
                    out[i, j] += 1.0
    return out


def cohesion_counts(users_xy: np.ndarray, side_m: float, n: int, coh_r_m: float) -> np.ndarray:
    """Step 1 of Algorithm 1: ``H0[i, j]`` = users within ``coh_r_m`` (inclusive) of pixel ``[i, j]``.

    "Within" is ``(x_i - x_u)^2 + (y_j - y_u)^2 <= coh_r_m^2``. Each user only visits the
    pixels of its bounding box (compiled loop), so the cost is ``U (2 coh_r / spacing)^2``
    rather than ``U n^2``.

    :param users_xy: user positions ``(U, 2)`` (m)
    :param side_m: side of the square area (m)
    :param n: pixels per side
    :param coh_r_m: cohesion radius (m)
    :return: ``(n, n)`` float64 counts
    """
    users = np.ascontiguousarray(users_xy, dtype=np.float64).reshape(-1, 2)
    return _cohesion_kernel(users, pixel_coordinates(side_m, n), float(coh_r_m))


def pixel_coordinates(side_m: float, n: int) -> np.ndarray:
    """Pixel coordinates ``x_i = i * side_m / (n - 1)`` (m), ``(n,)``.

    :param side_m: side of the square area (m)
    :param n: pixels per side
    """
    return np.arange(n) * side_m / (n - 1)


def broaden(h: np.ndarray, broad_r: int, iterations: int) -> np.ndarray:
    """Step 2 of Algorithm 1: ``iterations`` Jacobi passes of a clipped box mean.

    Each pass replaces pixel ``[i, j]`` by the mean of the previous map over the window
    ``[i - r, i + r] x [j - r, j + r]`` clipped to the map (so border windows are smaller),
    computed with a summed-area table.

    :param h: ``(n, n)`` map
    :param broad_r: window half-width (pixels)
    :param iterations: number of passes
    """
    out = np.asarray(h, dtype=np.float64)
    n_x, n_y = out.shape
    lo_x, hi_x = _window_bounds(n_x, broad_r)
    lo_y, hi_y = _window_bounds(n_y, broad_r)
    counts = np.outer(hi_x - lo_x, hi_y - lo_y).astype(np.float64)
    for _ in range(iterations):
        sat = np.zeros((n_x + 1, n_y + 1))
        np.cumsum(np.cumsum(out, axis=0), axis=1, out=sat[1:, 1:])
        window = (sat[hi_x][:, hi_y] - sat[lo_x][:, hi_y] - sat[hi_x][:, lo_y]
                  + sat[lo_x][:, lo_y])
        out = window / counts
    return out


@lru_cache(maxsize=64)
def _window_bounds(n: int, r: int):
    idx = np.arange(n)
    return np.clip(idx - r, 0, n), np.clip(idx + r + 1, 0, n)


def ud_heatmap(users_xy: np.ndarray, side_m: float, n: int, coh_r_m: float, broad_r: int,
               iterations: int) -> np.ndarray:
    """The paper's Algorithm 1: a smooth user-density map of a user distribution.

    :param users_xy: user positions ``(U, 2)`` (m)
    :param side_m: side of the square area (m)
    :param n: pixels per side ``N`` (pixel spacing ``side_m / (n - 1)``)
    :param coh_r_m: cohesion radius (m): each pixel first counts the users within it
    :param broad_r: broadening radius (pixels): half-width of the mean window
    :param iterations: broadening iterations
    :return: ``(n, n)`` float64 heatmap, index ``[x, y]``
    """
    _check_heatmap_args(side_m, n, coh_r_m, broad_r, iterations)
    h = broaden(cohesion_counts(users_xy, side_m, n, coh_r_m), broad_r, iterations)
    # means of counts are >= 0; the summed-area table's cancellation can leave -1e-17 where
    # the map is empty, which would put observations outside their Box(0, 1)
    return np.maximum(h, 0.0, out=h)


@lru_cache(maxsize=64)
def downsample_weights(n: int, grid_cells: int) -> np.ndarray:
    """Weights ``(M, n)`` that pool heatmap pixels onto the ``M = grid_cells + 1`` intersections.

    Intersection ``k`` sits on pixel ``k * s`` with ``s = (n - 1) / grid_cells``. Each pixel
    goes to its nearest intersection; a pixel exactly half-way between two (even ``s``) is
    split half and half. Rows are normalised to sum 1, so pooling is a mean over the
    intersection's Voronoi cell clipped to the area (border cells are half cells).

    :param n: heatmap pixels per side; ``n - 1`` must be a multiple of ``grid_cells``
    :param grid_cells: grid cells per side
    """
    if (n - 1) % grid_cells != 0:
        raise ValueError(f"n={n}: n - 1 must be a multiple of grid_cells={grid_cells}")
    s = (n - 1) // grid_cells
    m = grid_cells + 1
    dist = np.abs(np.arange(n)[None, :] - s * np.arange(m)[:, None])  # (M, n) in pixels
    weights = np.where(2 * dist < s, 1.0, np.where(2 * dist == s, 0.5, 0.0))
    weights /= weights.sum(axis=1, keepdims=True)
    weights.setflags(write=False)
    return weights


def downsample(heatmap: np.ndarray, grid_cells: int) -> np.ndarray:
    """Pool an ``(n, n)`` heatmap onto the ``(M, M)`` intersections (see :func:`downsample_weights`).

    :param heatmap: ``(n, n)`` map, index ``[x, y]``
    :param grid_cells: grid cells per side
    :return: ``(M, M)`` map, index ``[x, y]``
    """
    heatmap = np.asarray(heatmap, dtype=np.float64)
    if heatmap.ndim != 2 or heatmap.shape[0] != heatmap.shape[1]:
        raise ValueError(f"heatmap must be a square (n, n) array, got shape {heatmap.shape}")
    w = downsample_weights(heatmap.shape[0], grid_cells)
    return w @ heatmap @ w.T


def density_map(users_xy: np.ndarray, cfg) -> np.ndarray:
    """The UD density ``H2`` on the ``(M, M)`` intersections, scaled to sum to ``U``.

    ``H2`` is Algorithm 1's heatmap (``cfg.heatmap_n``, ``cfg.coh_r_m``, ``cfg.broad_r``,
    ``cfg.heatmap_iters``) downsampled onto the intersections and scaled so its total is the
    number of users: a covered intersection then contributes "smoothed users", on the same
    scale as the served-user terms of the reward. All zero if no pixel counts a user.

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: a :class:`sb3_mun.config.MUNConfig`
    """
    users = np.asarray(users_xy, dtype=np.float64).reshape(-1, 2)
    h = ud_heatmap(users, cfg.side_m, cfg.heatmap_n, cfg.coh_r_m, cfg.broad_r, cfg.heatmap_iters)
    h2 = downsample(h, cfg.grid_cells)
    total = h2.sum()
    return h2 * (users.shape[0] / total) if total > 0 else h2


def user_counts(users_xy: np.ndarray, cfg) -> np.ndarray:
    """Users per intersection cell ``(M, M)``: each user counted at its nearest intersection.

    The state of the paper's non-HM ablation (raw counts, no smoothing).

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: a :class:`sb3_mun.config.MUNConfig`
    """
    users = np.asarray(users_xy, dtype=np.float64).reshape(-1, 2)
    idx = np.rint(users / cfg.cell_m).astype(np.int64)  # users are inside the area
    counts = np.zeros((cfg.grid_m, cfg.grid_m))
    np.add.at(counts, (idx[:, 0], idx[:, 1]), 1.0)
    return counts
