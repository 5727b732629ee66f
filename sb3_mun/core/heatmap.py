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


# --------------------------------------------------------------------------- per-move maps
# density_map computes Algorithm 1 with numpy's summed-area tables and two matrix products,
# about 50-200 ms on a 501 x 501 heatmap: fine once per UD, too slow for a map per move. The
# compiled kernels below compute the same map from three facts: each user adds 1 to the span
# of pixels its disk covers in each pixel row (the span's ends tested with the cohesion
# kernel's own predicate, so the counts are identical); the clipped box mean is a mean along
# y then along x, and the passes along the two axes commute with each other and with pooling
# along the other axis. So the map is W_x H0 W_y^T, with W_y the y-axis operator (every pass
# along y, then pooling onto the intersections): each user's span of pixels in a row adds the
# sum of W_y's columns over that span, a difference of two rows of W_y's cumulative sums (a
# few intersections wide), into an (n, M) map; the passes and pooling along x then run on
# that map, a tenth of the pixels. Only the order of the floating-point sums differs from
# density_map (``tests/test_heatmap.py`` checks both against the literal algorithm).


@nb.njit(cache=True)
def _disk_row_spans(users: np.ndarray, pixel: np.ndarray, coh_r_m: float) -> np.ndarray:
    """Every user's disk as spans of pixels: rows ``(row i, first j, last j)``, the pixels
    ``(i, j)`` within ``coh_r_m`` of the user (the cohesion kernel's predicate), one row per
    user and pixel row that the disk reaches."""
    n = pixel.shape[0]
    step = pixel[n - 1] / (n - 1)
    r2 = coh_r_m * coh_r_m
    reach = int(math.ceil(coh_r_m / step)) + 2
    spans = np.empty((users.shape[0] * (2 * reach + 1), 3), dtype=np.int64)
    count = 0
    for u in range(users.shape[0]):
        xu, yu = users[u, 0], users[u, 1]
        i_lo = max(int(math.floor((xu - coh_r_m) / step)) - 1, 0)
        i_hi = min(int(math.ceil((xu + coh_r_m) / step)) + 1, n - 1)
        for i in range(i_lo, i_hi + 1):
            dx2 = (pixel[i] - xu) ** 2
            if dx2 > r2:
                continue
            half = math.sqrt(r2 - dx2)
            # the disk's pixels in row i are one span (the predicate is monotone in |y_j - y_u|):
            # start from a span one pixel wider than the square root says, shrink to the predicate
            a = max(int(math.floor((yu - half) / step)) - 1, 0)
            b = min(int(math.ceil((yu + half) / step)) + 1, n - 1)
            while a <= b and dx2 + (pixel[a] - yu) ** 2 > r2:
                a += 1
            while b >= a and dx2 + (pixel[b] - yu) ** 2 > r2:
                b -= 1
            if a <= b:
                spans[count, 0], spans[count, 1], spans[count, 2] = i, a, b
                count += 1
    return spans[:count]


@nb.njit(cache=True)
def _disk_span_counts(users: np.ndarray, pixel: np.ndarray, coh_r_m: float) -> np.ndarray:
    """``H0`` from the disks' spans (:func:`_disk_row_spans`): equal to the cohesion kernel's."""
    n = pixel.shape[0]
    diff = np.zeros((n, n + 1))
    spans = _disk_row_spans(users, pixel, coh_r_m)
    for k in range(spans.shape[0]):
        diff[spans[k, 0], spans[k, 1]] += 1.0
        diff[spans[k, 0], spans[k, 2] + 1] -= 1.0
    out = np.empty((n, n))
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += diff[i, j]
            out[i, j] = acc
    return out


@nb.njit(cache=True)
def _box_rows(h: np.ndarray, broad_r: int, iterations: int) -> np.ndarray:
    """``iterations`` clipped box means of half-width ``broad_r`` along the rows of ``h``."""
    n_x, n_y = h.shape
    r = broad_r
    out = np.empty((n_x, n_y))
    prefix = np.empty(n_y + 1)
    row = np.empty(n_y)
    inverse = np.empty(n_y)  # 1 / the clipped window's size
    for j in range(n_y):
        inverse[j] = 1.0 / (min(j + r + 1, n_y) - max(j - r, 0))
    lo_end = min(r, n_y)  # j < lo_end: window clipped on the left
    hi_start = max(n_y - r - 1, lo_end)  # j >= hi_start: clipped on the right
    for i in range(n_x):
        for j in range(n_y):
            row[j] = h[i, j]
        for _ in range(iterations):
            prefix[0] = 0.0
            for j in range(n_y):
                prefix[j + 1] = prefix[j] + row[j]
            for j in range(lo_end):
                row[j] = (prefix[min(j + r + 1, n_y)] - prefix[0]) * inverse[j]
            for j in range(lo_end, hi_start):
                row[j] = (prefix[j + r + 1] - prefix[j - r]) * inverse[j]
            for j in range(hi_start, n_y):
                row[j] = (prefix[n_y] - prefix[max(j - r, 0)]) * inverse[j]
        for j in range(n_y):
            out[i, j] = row[j]
    return out


@nb.njit(cache=True)
def _pool_rows(h: np.ndarray, grid_cells: int) -> np.ndarray:
    """The rows of ``h`` pooled onto the intersections (:func:`downsample_weights`): pixel
    ``q`` to its nearest intersection, half to each when exactly between, each intersection's
    weights summing to 1. ``(n_x, n) -> (n_x, M)``."""
    n_x, n = h.shape
    s = (n - 1) // grid_cells
    m = grid_cells + 1
    target = np.empty(n, dtype=np.int64)  # the intersection a pixel goes to (the lower one when split)
    split = np.zeros(n, dtype=np.bool_)
    norm = np.zeros(m)
    for q in range(n):
        k, rem = q // s, q % s
        if 2 * rem < s:
            target[q] = k
            norm[k] += 1.0
        elif 2 * rem == s:
            target[q] = k
            split[q] = True
            norm[k] += 0.5
            norm[k + 1] += 0.5
        else:
            target[q] = k + 1
            norm[k + 1] += 1.0
    inverse = 1.0 / norm
    out = np.zeros((n_x, m))
    for i in range(n_x):
        for q in range(n):
            if split[q]:
                out[i, target[q]] += 0.5 * h[i, q]
                out[i, target[q] + 1] += 0.5 * h[i, q]
            else:
                out[i, target[q]] += h[i, q]
        for k in range(m):
            out[i, k] *= inverse[k]
    return out


@nb.njit(cache=True)
def _disk_spans_pooled(users: np.ndarray, pixel: np.ndarray, coh_r_m: float, cumulative: np.ndarray,
                       reach_px: int, s: int) -> np.ndarray:
    """``H0`` with its y-axis already broadened and pooled: ``(n, M)``. Each user's disk adds, in
    each pixel row, the y-operator summed over its span of pixels (a difference of the
    operator's cumulative sums, over the intersections the span can reach)."""
    m = cumulative.shape[1]
    out = np.zeros((pixel.shape[0], m))
    spans = _disk_row_spans(users, pixel, coh_r_m)
    for k in range(spans.shape[0]):
        i, a, b = spans[k, 0], spans[k, 1], spans[k, 2]
        # outside [k0, k1] the operator is exactly 0 on the span: equal sums cancel exactly
        k0 = max((a - reach_px) // s, 0)
        k1 = min((b + reach_px) // s + 1, m - 1)
        for c in range(k0, k1 + 1):
            out[i, c] += cumulative[b + 1, c] - cumulative[a, c]
    return out


@lru_cache(maxsize=16)
def _y_operator_cumulative(n: int, broad_r: int, iterations: int, grid_cells: int) -> np.ndarray:
    """Cumulative sums over the pixels of the y-axis operator (broadening, then pooling onto the
    intersections): ``C[q, k] = sum_{p < q} W[p, k]`` with ``W = pool(box(identity))``, ``(n + 1, M)``."""
    w = _pool_rows(_box_rows(np.eye(n), broad_r, iterations), grid_cells)
    out = np.zeros((n + 1, w.shape[1]))
    np.cumsum(w, axis=0, out=out[1:])
    out.setflags(write=False)
    return out


@nb.njit(cache=True)
def _finish_density(pooled_y: np.ndarray, broad_r: int, iterations: int, grid_cells: int, n_users: int) -> np.ndarray:
    h2 = np.ascontiguousarray(_pool_rows(_box_rows(np.ascontiguousarray(pooled_y.T), broad_r, iterations),
                                         grid_cells).T)  # along x
    total = 0.0
    for a in range(h2.shape[0]):
        for b in range(h2.shape[1]):
            if h2[a, b] < 0.0:  # cancellation in the running sums where the map is empty
                h2[a, b] = 0.0
            total += h2[a, b]
    if total > 0:
        h2 *= n_users / total
    return h2


def ud_heatmap_per_move(users_xy: np.ndarray, side_m: float, n: int, coh_r_m: float, broad_r: int,
                        iterations: int) -> np.ndarray:
    """:func:`ud_heatmap` computed by the per-move kernels (equal up to the order of the sums).

    :param users_xy: user positions ``(U, 2)`` (m)
    :param side_m: side of the square area (m)
    :param n: pixels per side
    :param coh_r_m: cohesion radius (m)
    :param broad_r: broadening radius (pixels)
    :param iterations: broadening iterations
    :return: ``(n, n)`` float64 heatmap, index ``[x, y]``
    """
    _check_heatmap_args(side_m, n, coh_r_m, broad_r, iterations)
    users = np.ascontiguousarray(users_xy, dtype=np.float64).reshape(-1, 2)
    h = _box_rows(_disk_span_counts(users, pixel_coordinates(side_m, n), float(coh_r_m)), int(broad_r),
                  int(iterations))
    h = _box_rows(np.ascontiguousarray(h.T), int(broad_r), int(iterations)).T
    return np.maximum(h, 0.0)


def density_map_per_move(users_xy: np.ndarray, cfg) -> np.ndarray:
    """:func:`density_map` by the compiled per-move kernels: the same ``H2`` up to the order
    of the floating-point sums (about 1e-13 relative), several times faster
    (``bench/bench_dynamic_step.py``). What the dynamic environment recomputes at every move.

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: a :class:`sb3_mun.config.MUNConfig`
    """
    users = np.ascontiguousarray(users_xy, dtype=np.float64).reshape(-1, 2)
    _check_heatmap_args(cfg.side_m, cfg.heatmap_n, cfg.coh_r_m, cfg.broad_r, cfg.heatmap_iters)
    if (cfg.heatmap_n - 1) % cfg.grid_cells != 0:
        raise ValueError(f"heatmap_n={cfg.heatmap_n}: heatmap_n - 1 must be a multiple of grid_cells={cfg.grid_cells}")
    n, r, iters, cells = int(cfg.heatmap_n), int(cfg.broad_r), int(cfg.heatmap_iters), int(cfg.grid_cells)
    s = (n - 1) // cells
    pooled_y = _disk_spans_pooled(users, pixel_coordinates(cfg.side_m, n), float(cfg.coh_r_m),
                                  _y_operator_cumulative(n, r, iters, cells), r * iters + s, s)
    return _finish_density(pooled_y, r, iters, cells, users.shape[0])
