"""The shapes of user distributions (UDs): one generator per UD family.

Every generator has one signature, ``generate(cfg, n_users, rng) -> (n_users, 2)`` positions
(m) inside ``[0, cfg.side_m]^2``: it reads the area from ``cfg`` (the paper's hot spots also
read its ``hotspot_*`` fields and ``n_scattered``) and draws everything from ``rng``. A draw that
falls outside the area is redrawn (rejection), so each shape is its generator's own truncated
distribution, never clipped positions. :mod:`sb3_mun.uds.registry` names them.
"""

from __future__ import annotations

import math
from typing import Callable, List

import numpy as np

from sb3_mun.config import MUNConfig


def _uniform(n: int, lo: float, hi: float, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(lo, hi, size=(n, 2))


def _gaussian_cluster(centre: np.ndarray, n: int, std_m: float, side_m: float,
                      rng: np.random.Generator) -> np.ndarray:
    """``n`` users around ``centre``, redrawing those outside the area."""
    out = np.empty((n, 2))
    filled = 0
    while filled < n:
        draw = centre + rng.normal(0.0, std_m, size=(n - filled, 2))
        keep = draw[np.all((draw >= 0.0) & (draw <= side_m), axis=1)]
        out[filled:filled + len(keep)] = keep
        filled += len(keep)
    return out


def _centres(k: int, margin_m: float, min_sep_m: float, side_m: float,
             rng: np.random.Generator, max_tries: int = 1_000) -> np.ndarray:
    """``k`` centres in ``[margin, side - margin]^2``, pairwise at least ``min_sep_m`` apart.

    Sequential rejection sampling, restarted from scratch when a centre finds no room.
    """
    if k == 0:
        return np.empty((0, 2))
    span = side_m - 2 * margin_m
    # packing bound: k disks of radius min_sep/2 centred in the span square fit in a square of
    # side span + min_sep; beyond it no sampling can succeed, so fail at once
    if k > 1 and (min_sep_m > math.sqrt(2) * span or k * math.pi * (min_sep_m / 2) ** 2 > (span + min_sep_m) ** 2):
        raise ValueError(f"cannot place {k} hot spots {min_sep_m} m apart at least "
                         f"{margin_m} m from the border of a {side_m} m area")
    for _ in range(max_tries):
        centres: List[np.ndarray] = []
        for _ in range(100 * k):
            c = rng.uniform(margin_m, side_m - margin_m, size=2)
            if all(np.hypot(*(c - o)) >= min_sep_m for o in centres):
                centres.append(c)
                if len(centres) == k:
                    return np.array(centres)
    raise ValueError(f"cannot place {k} hot spots {min_sep_m} m apart at least "
                     f"{margin_m} m from the border of a {side_m} m area")


# ------------------------------------------------------------------ families of the paper's pools
def paper_hotspots(cfg: MUNConfig, n_users: int, rng: np.random.Generator) -> np.ndarray:
    """The paper's UD: ``cfg.hotspot_sizes`` hot spots plus ``cfg.n_scattered`` uniform users.

    Each hot spot is an isotropic Gaussian of standard deviation ``cfg.hotspot_std_m`` around a
    centre drawn uniformly at least ``cfg.hotspot_margin_m`` from the border and at least
    ``cfg.hotspot_min_sep_m`` from the other centres; users falling outside the area are
    redrawn (a truncated Gaussian). Scattered users are uniform over the area.

    :param cfg: the scenario (its ``hotspot_*`` fields and ``n_scattered``)
    :param n_users: must be ``n_users`` (the hot spots' sizes fix the count)
    :param rng: random generator
    :return: ``(U, 2)`` positions (m)
    """
    if n_users != cfg.n_users:
        raise ValueError(f"n_users={n_users}: the paper's hot spots hold cfg.n_users={cfg.n_users} users "
                         f"(hotspot_sizes={cfg.hotspot_sizes}, n_scattered={cfg.n_scattered})")
    centres = _centres(len(cfg.hotspot_sizes), cfg.hotspot_margin_m, cfg.hotspot_min_sep_m,
                       cfg.side_m, rng)
    parts = [_gaussian_cluster(c, s, cfg.hotspot_std_m, cfg.side_m, rng)
             for c, s in zip(centres, cfg.hotspot_sizes)]
    parts.append(_uniform(cfg.n_scattered, 0.0, cfg.side_m, rng))
    return np.concatenate(parts, axis=0)


def centred_ring(cfg: MUNConfig, n_users: int, rng: np.random.Generator) -> np.ndarray:
    """Users on a full ring around a centre near the middle of the area (within 10 % of the
    side), radius 25-35 % of the side, radial noise 3 % of the side."""
    side = cfg.side_m
    centre = side / 2 + rng.uniform(-0.1 * side, 0.1 * side, size=2)
    radius = rng.uniform(0.25 * side, 0.35 * side)
    out = np.empty((n_users, 2))
    filled = 0
    while filled < n_users:
        m = n_users - filled
        angle = rng.uniform(0, 2 * np.pi, m)
        rad = radius + rng.normal(0.0, 0.03 * side, m)
        draw = centre + np.stack([rad * np.cos(angle), rad * np.sin(angle)], axis=1)
        keep = draw[np.all((draw >= 0) & (draw <= side), axis=1)]
        out[filled:filled + len(keep)] = keep
        filled += len(keep)
    return out


def line(cfg: MUNConfig, n_users: int, rng: np.random.Generator) -> np.ndarray:
    """Users along one straight road from the left to the right border (or bottom to top),
    perpendicular noise 2.5 % of the side."""
    side = cfg.side_m
    start = np.array([0.0, rng.uniform(0.1 * side, 0.9 * side)])
    end = np.array([side, rng.uniform(0.1 * side, 0.9 * side)])
    if rng.random() < 0.5:  # roads run either way
        start, end = start[::-1], end[::-1]
    direction = end - start
    normal = np.array([-direction[1], direction[0]]) / np.hypot(*direction)
    out = np.empty((n_users, 2))
    filled = 0
    while filled < n_users:
        m = n_users - filled
        t = rng.uniform(0, 1, m)[:, None]
        draw = start + t * direction + rng.normal(0.0, 0.025 * side, (m, 1)) * normal
        keep = draw[np.all((draw >= 0) & (draw <= side), axis=1)]
        out[filled:filled + len(keep)] = keep
        filled += len(keep)
    return out


def many_hotspots(cfg: MUNConfig, n_users: int, rng: np.random.Generator, n_spots: int = 8) -> np.ndarray:
    """Users in ``n_spots`` equal small hot spots (std 40 m, centres 150 m apart and 50 m from
    the border)."""
    sizes = np.full(n_spots, n_users // n_spots)
    sizes[: n_users % n_spots] += 1
    centres = _centres(n_spots, 50.0, 150.0, cfg.side_m, rng)
    return np.concatenate([_gaussian_cluster(c, int(s), 40.0, cfg.side_m, rng)
                           for c, s in zip(centres, sizes)], axis=0)


# ------------------------------------------------------------------ families of the stream and the benchmark
def _inside(draw: Callable[[int], np.ndarray], n: int, side_m: float) -> np.ndarray:
    """``n`` points of ``draw(m) -> (m, 2)``, redrawing those outside ``[0, side_m]^2``."""
    out = np.empty((n, 2))
    filled = 0
    for _ in range(10_000):
        if filled >= n:
            return out
        pts = draw(n - filled)
        keep = pts[np.all((pts >= 0.0) & (pts <= side_m), axis=1)]
        out[filled:filled + len(keep)] = keep
        filled += len(keep)
    if filled >= n:
        return out
    raise ValueError(f"could not draw {n} users inside the {side_m} m area (the shape lies outside it)")


def _split_counts(n: int, weights: np.ndarray) -> np.ndarray:
    """``n`` users split by ``weights`` (largest remainders; sums to ``n``)."""
    raw = n * np.asarray(weights, dtype=np.float64) / np.sum(weights)
    counts = np.floor(raw).astype(np.int64)
    counts[np.argsort(counts - raw)[: n - counts.sum()]] += 1
    return counts


def _with_scatter(shape: np.ndarray, n_scatter: int, side_m: float, rng: np.random.Generator) -> np.ndarray:
    return np.concatenate([shape, _uniform(n_scatter, 0.0, side_m, rng)], axis=0)


def _scatter_count(n: int, rng: np.random.Generator, max_fraction: float = 0.4) -> int:
    """Scattered users of a stream UD: a fraction uniform in ``[0, max_fraction]``."""
    return int(round(rng.uniform(0.0, max_fraction) * n))


def _gaussian_spots(n: int, centres: np.ndarray, stds_m: np.ndarray, weights: np.ndarray,
                    side_m: float, rng: np.random.Generator) -> np.ndarray:
    counts = _split_counts(n, weights)
    parts = [_inside(lambda m, c=c, s=s: c + rng.normal(0.0, s, size=(m, 2)), int(k), side_m)
             for c, s, k in zip(centres, stds_m, counts)]
    return np.concatenate(parts, axis=0) if parts else np.empty((0, 2))


def hotspots(cfg: MUNConfig, n_users: int, rng: np.random.Generator) -> np.ndarray:
    """1-8 Gaussian hot spots, standard deviations log-uniform in 20-350 m, centres anywhere
    in the area (borders and corners included), sizes from a flat Dirichlet (a spot may hold
    more users than one UAV serves), plus 0-40 % scattered users."""
    n, side_m = n_users, cfg.side_m
    k = int(rng.integers(1, 9))
    n_scatter = _scatter_count(n, rng)
    centres = rng.uniform(0.0, side_m, size=(k, 2))
    stds = np.exp(rng.uniform(math.log(20.0), math.log(350.0), size=k))
    return _with_scatter(_gaussian_spots(n - n_scatter, centres, stds, rng.dirichlet(np.ones(k)),
                                         side_m, rng), n_scatter, side_m, rng)


def ring(cfg: MUNConfig, n_users: int, rng: np.random.Generator) -> np.ndarray:
    """A ring or an arc (50-100 % of a turn) of radius 10-45 % of the side around a centre in
    the middle 60 % of the area, radial spread 10-60 m, plus 0-40 % scattered users."""
    n, side_m = n_users, cfg.side_m
    n_scatter = _scatter_count(n, rng)
    centre = rng.uniform(0.2 * side_m, 0.8 * side_m, size=2)
    radius = rng.uniform(0.1, 0.45) * side_m
    width = rng.uniform(10.0, 60.0)
    start, span = rng.uniform(0, 2 * np.pi), rng.uniform(np.pi, 2 * np.pi)

    def draw(m: int) -> np.ndarray:
        angle = start + rng.uniform(0.0, span, m)
        rad = radius + rng.normal(0.0, width, m)
        return centre + np.stack([rad * np.cos(angle), rad * np.sin(angle)], axis=1)

    return _with_scatter(_inside(draw, n - n_scatter, side_m), n_scatter, side_m, rng)


def _polyline_draw(points: np.ndarray, width_m: float, rng: np.random.Generator) -> Callable[[int], np.ndarray]:
    """Points spread uniformly along a polyline (by length), with Gaussian perpendicular noise."""
    seg = np.diff(points, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    probs = lengths / lengths.sum()

    def draw(m: int) -> np.ndarray:
        which = rng.choice(len(seg), size=m, p=probs)
        t = rng.uniform(0.0, 1.0, m)[:, None]
        d = seg[which]
        normal = np.stack([-d[:, 1], d[:, 0]], axis=1) / lengths[which][:, None]
        return points[which] + t * d + rng.normal(0.0, width_m, (m, 1)) * normal

    return draw


def _border_point(side_m: float, rng: np.random.Generator) -> np.ndarray:
    t = rng.uniform(0.0, side_m)
    return [np.array([0.0, t]), np.array([side_m, t]), np.array([t, 0.0]), np.array([t, side_m])][
        int(rng.integers(4))]


def road(cfg: MUNConfig, n_users: int, rng: np.random.Generator) -> np.ndarray:
    """1-2 roads, each a straight or bent line (1-3 segments) from a border point through
    1-2 bends anywhere in the area, users spread 10-40 m across it, plus 0-40 % scattered."""
    n, side_m = n_users, cfg.side_m
    n_scatter = _scatter_count(n, rng)
    n_roads = int(rng.integers(1, 3))
    parts = []
    for count in _split_counts(n - n_scatter, rng.dirichlet(np.ones(n_roads))):
        bends = rng.uniform(0.1 * side_m, 0.9 * side_m, size=(int(rng.integers(0, 3)), 2))
        points = np.vstack([_border_point(side_m, rng), *bends, _border_point(side_m, rng)])
        if np.all(np.hypot(*np.diff(points, axis=0).T) < 1e-6):
            points[-1] = side_m - points[0]
        parts.append(_inside(_polyline_draw(points, rng.uniform(10.0, 40.0), rng), int(count), side_m))
    return _with_scatter(np.concatenate(parts), n_scatter, side_m, rng)


def uniform(cfg: MUNConfig, n_users: int, rng: np.random.Generator) -> np.ndarray:
    """Every user uniform over the area."""
    n, side_m = n_users, cfg.side_m
    return _uniform(n, 0.0, side_m, rng)


def cluster_grid(cfg: MUNConfig, n_users: int, rng: np.random.Generator) -> np.ndarray:
    """A 2-4 x 2-4 grid of small equal clusters (std 15-40 m, spacing 150-350 m, placed
    anywhere the grid fits), plus 0-40 % scattered users."""
    n, side_m = n_users, cfg.side_m
    n_scatter = _scatter_count(n, rng)
    gx, gy = (int(v) for v in rng.integers(2, 5, size=2))
    spacing = rng.uniform(150.0, 350.0)
    spacing = min(spacing, side_m / max(gx, gy))
    origin = rng.uniform(0.0, side_m - spacing * (np.array([gx, gy]) - 1))
    centres = origin + spacing * np.stack(np.meshgrid(np.arange(gx), np.arange(gy), indexing="ij"),
                                          axis=-1).reshape(-1, 2)
    stds = np.full(len(centres), rng.uniform(15.0, 40.0))
    return _with_scatter(_gaussian_spots(n - n_scatter, centres, stds, np.ones(len(centres)),
                                         side_m, rng), n_scatter, side_m, rng)


def corner_clusters(cfg: MUNConfig, n_users: int, rng: np.random.Generator) -> np.ndarray:
    """2-4 clusters (std 30-80 m), each within 150 m of a distinct corner: hot spots of the
    stream's kind where a UAV must fly to the border."""
    n, side_m = n_users, cfg.side_m
    k = int(rng.integers(2, 5))
    corners = np.array([[0, 0], [0, 1], [1, 0], [1, 1]], dtype=np.float64)[rng.permutation(4)[:k]] * side_m
    centres = np.abs(corners - rng.uniform(0.0, 150.0, size=(k, 2)))
    stds = rng.uniform(30.0, 80.0, size=k)
    return _gaussian_spots(n, centres, stds, rng.dirichlet(np.ones(k) * 3), side_m, rng)


def oversize_hotspot(cfg: MUNConfig, n_users: int, rng: np.random.Generator) -> np.ndarray:
    """60 % of the users in one hot spot of std 60 m (more than one UAV can serve), centre
    anywhere at least 150 m from the border; the rest uniform."""
    n, side_m = n_users, cfg.side_m
    n_spot = int(round(0.6 * n))
    centre = rng.uniform(150.0, side_m - 150.0, size=2)
    return _with_scatter(_gaussian_spots(n_spot, centre[None], np.array([60.0]), np.ones(1), side_m, rng),
                         n - n_spot, side_m, rng)


def spiral(cfg: MUNConfig, n_users: int, rng: np.random.Generator) -> np.ndarray:
    """users along an Archimedean spiral (1.5-2.5 turns from the centre region out
    to 30-45 % of the side), 10-25 m across it."""
    n, side_m = n_users, cfg.side_m
    centre = rng.uniform(0.4 * side_m, 0.6 * side_m, size=2)
    turns = rng.uniform(1.5, 2.5)
    r_max = rng.uniform(0.3, 0.45) * side_m
    phase, width = rng.uniform(0, 2 * np.pi), rng.uniform(10.0, 25.0)
    sign = 1.0 if rng.random() < 0.5 else -1.0

    def draw(m: int) -> np.ndarray:
        s = np.sqrt(rng.uniform(0.0, 1.0, m))  # ~uniform along the arc length
        angle = phase + sign * 2 * np.pi * turns * s
        rad = r_max * s + rng.normal(0.0, width, m)
        return centre + np.stack([rad * np.cos(angle), rad * np.sin(angle)], axis=1)

    return _inside(draw, n, side_m)


def street_grid(cfg: MUNConfig, n_users: int, rng: np.random.Generator) -> np.ndarray:
    """a Manhattan grid of 2-4 streets each way running across the whole area,
    users spread 8-20 m across the streets, plus 10 % scattered."""
    n, side_m = n_users, cfg.side_m
    n_scatter = int(round(0.1 * n))
    xs = np.sort(rng.uniform(0.1 * side_m, 0.9 * side_m, int(rng.integers(2, 5))))
    ys = np.sort(rng.uniform(0.1 * side_m, 0.9 * side_m, int(rng.integers(2, 5))))
    width = rng.uniform(8.0, 20.0)
    n_streets = len(xs) + len(ys)

    def draw(m: int) -> np.ndarray:
        which = rng.integers(n_streets, size=m)
        along = rng.uniform(0.0, side_m, m)
        across = rng.normal(0.0, width, m)
        vertical = which < len(xs)
        line = np.where(vertical, xs[np.minimum(which, len(xs) - 1)],
                        ys[np.clip(which - len(xs), 0, len(ys) - 1)])
        return np.where(vertical[:, None], np.stack([line + across, along], 1),
                        np.stack([along, line + across], 1))

    return _with_scatter(_inside(draw, n - n_scatter, side_m), n_scatter, side_m, rng)


def campus_blocks(cfg: MUNConfig, n_users: int, rng: np.random.Generator) -> np.ndarray:
    """2-4 axis-aligned rectangles (sides 100-400 m, anywhere in the area) with
    users uniform inside each (sizes from a flat Dirichlet), plus 5 % scattered."""
    n, side_m = n_users, cfg.side_m
    n_scatter = int(round(0.05 * n))
    k = int(rng.integers(2, 5))
    sizes = rng.uniform(100.0, 400.0, size=(k, 2))
    lows = rng.uniform(0.0, 1.0, size=(k, 2)) * (side_m - sizes)
    parts = [lows[i] + rng.uniform(0.0, 1.0, size=(int(c), 2)) * sizes[i]
             for i, c in enumerate(_split_counts(n - n_scatter, rng.dirichlet(np.ones(k))))]
    return _with_scatter(np.concatenate(parts), n_scatter, side_m, rng)
