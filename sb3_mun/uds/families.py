"""Seeded user-distribution (UD) generators and train/test pools.

The paper's UDs are hot spots plus scattered users (:func:`hotspot_ud`). Hot-spot shape:
each hot spot is an isotropic Gaussian of standard deviation ``cfg.hotspot_std_m`` around a
centre drawn uniformly at least ``cfg.hotspot_margin_m`` from the border and at least
``cfg.hotspot_min_sep_m`` from the other centres; users falling outside the area are redrawn
(a truncated Gaussian: the generator's distribution, not a fix of given positions).
Scattered users are uniform over the area. Other families probe generalisation.
"""

from __future__ import annotations

import math
import zlib
from typing import Callable, Dict, List, Tuple

import numpy as np

from sb3_mun.config import MUNConfig

#: UDs per setting and split of the paper's pools (Table II's columns), and of each benchmark family
PAPER_POOL_SIZE = 75

#: pool splits: the paper's training and test pools, and a validation pool (ours) that
#: training uses to pick ``best_model.zip``, so that the test columns stay unseen
SPLITS = {"train": 0, "test": 1, "val": 2}


def validate_users(users_xy: np.ndarray, cfg: MUNConfig) -> np.ndarray:
    """Check a UD: shape ``(U, 2)``, finite, inside ``[0, side_m]^2``.

    :param users_xy: user positions (m)
    :param cfg: the scenario
    :return: the positions as a C-contiguous float64 array
    """
    users = np.ascontiguousarray(users_xy, dtype=np.float64)
    if users.ndim != 2 or users.shape[1] != 2 or users.shape[0] < 1:
        raise ValueError(f"users must have shape (U, 2) with U >= 1, got shape {users.shape}")
    if not np.all(np.isfinite(users)):
        raise ValueError("users contains non-finite positions")
    outside = np.flatnonzero(np.any((users < 0.0) | (users > cfg.side_m), axis=1))
    if outside.size:
        u = int(outside[0])
        raise ValueError(f"users[{u}]={users[u].tolist()} lies outside the area [0, {cfg.side_m}] m "
                         f"({outside.size} user(s) outside)")
    return users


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


def hotspot_ud(cfg: MUNConfig, rng: np.random.Generator) -> np.ndarray:
    """The paper's UD: ``cfg.hotspot_sizes`` hot spots plus ``cfg.n_scattered`` uniform users.

    :param cfg: the scenario
    :param rng: random generator
    :return: ``(U, 2)`` positions (m)
    """
    centres = _centres(len(cfg.hotspot_sizes), cfg.hotspot_margin_m, cfg.hotspot_min_sep_m,
                       cfg.side_m, rng)
    parts = [_gaussian_cluster(c, s, cfg.hotspot_std_m, cfg.side_m, rng)
             for c, s in zip(centres, cfg.hotspot_sizes)]
    parts.append(_uniform(cfg.n_scattered, 0.0, cfg.side_m, rng))
    return np.concatenate(parts, axis=0)


def uniform_ud(cfg: MUNConfig, rng: np.random.Generator) -> np.ndarray:
    """``U`` users uniform over the area."""
    return _uniform(cfg.n_users, 0.0, cfg.side_m, rng)


def ring_ud(cfg: MUNConfig, rng: np.random.Generator) -> np.ndarray:
    """``U`` users on a ring (radius 25-35 % of the side, radial noise 3 % of the side)."""
    side = cfg.side_m
    centre = side / 2 + rng.uniform(-0.1 * side, 0.1 * side, size=2)
    radius = rng.uniform(0.25 * side, 0.35 * side)
    out = np.empty((cfg.n_users, 2))
    filled = 0
    while filled < cfg.n_users:
        m = cfg.n_users - filled
        angle = rng.uniform(0, 2 * np.pi, m)
        rad = radius + rng.normal(0.0, 0.03 * side, m)
        draw = centre + np.stack([rad * np.cos(angle), rad * np.sin(angle)], axis=1)
        keep = draw[np.all((draw >= 0) & (draw <= side), axis=1)]
        out[filled:filled + len(keep)] = keep
        filled += len(keep)
    return out


def line_ud(cfg: MUNConfig, rng: np.random.Generator) -> np.ndarray:
    """``U`` users along a road crossing the area (perpendicular noise 2.5 % of the side)."""
    side = cfg.side_m
    start = np.array([0.0, rng.uniform(0.1 * side, 0.9 * side)])
    end = np.array([side, rng.uniform(0.1 * side, 0.9 * side)])
    if rng.random() < 0.5:  # roads run either way
        start, end = start[::-1], end[::-1]
    direction = end - start
    normal = np.array([-direction[1], direction[0]]) / np.hypot(*direction)
    out = np.empty((cfg.n_users, 2))
    filled = 0
    while filled < cfg.n_users:
        m = cfg.n_users - filled
        t = rng.uniform(0, 1, m)[:, None]
        draw = start + t * direction + rng.normal(0.0, 0.025 * side, (m, 1)) * normal
        keep = draw[np.all((draw >= 0) & (draw <= side), axis=1)]
        out[filled:filled + len(keep)] = keep
        filled += len(keep)
    return out


def many_hotspots_ud(cfg: MUNConfig, rng: np.random.Generator, n_spots: int = 8) -> np.ndarray:
    """``U`` users in ``n_spots`` small hot spots (std 40 m, centres 150 m apart)."""
    sizes = np.full(n_spots, cfg.n_users // n_spots)
    sizes[: cfg.n_users % n_spots] += 1
    centres = _centres(n_spots, 50.0, 150.0, cfg.side_m, rng)
    return np.concatenate([_gaussian_cluster(c, int(s), 40.0, cfg.side_m, rng)
                           for c, s in zip(centres, sizes)], axis=0)


def oversize_hotspot_ud(cfg: MUNConfig, rng: np.random.Generator) -> np.ndarray:
    """60 % of the users in one hot spot (std 60 m: more than one UAV's ``n_rb`` users within
    one footprint), the rest uniform."""
    n_spot = int(round(0.6 * cfg.n_users))
    centre = _centres(1, cfg.hotspot_margin_m, 0.0, cfg.side_m, rng)[0]
    return np.concatenate([_gaussian_cluster(centre, n_spot, 60.0, cfg.side_m, rng),
                           _uniform(cfg.n_users - n_spot, 0.0, cfg.side_m, rng)], axis=0)


GENERATORS: Dict[str, Callable[[MUNConfig, np.random.Generator], np.ndarray]] = {
    "hotspots": hotspot_ud,
    "uniform": uniform_ud,
    "ring": ring_ud,
    "line": line_ud,
    "many_hotspots": many_hotspots_ud,
    "oversize_hotspot": oversize_hotspot_ud,
}


def sample_ud(cfg: MUNConfig, rng: np.random.Generator) -> np.ndarray:
    """One UD of the family ``cfg.ud_family``.

    :param cfg: the scenario
    :param rng: random generator
    :return: ``(U, 2)`` positions (m)
    """
    return GENERATORS[cfg.ud_family](cfg, rng)


def _family_key(cfg: MUNConfig) -> int:
    """A stable number for the generator family and its parameters (mixed into pool seeds)."""
    text = f"{cfg.ud_family}|{cfg.hotspot_sizes}|{cfg.n_scattered}"
    return zlib.crc32(text.encode())


def ud_rng(cfg: MUNConfig, seed: int, split: str, index: int) -> np.random.Generator:
    """The generator of UD ``index`` of a pool (independent of the pool's size).

    :param cfg: the scenario
    :param seed: pool seed
    :param split: ``"train"``, ``"val"`` or ``"test"``
    :param index: position of the UD in the pool
    """
    if split not in SPLITS:
        raise ValueError(f"split={split!r}: expected one of {sorted(SPLITS)}")
    ss = np.random.SeedSequence(entropy=int(seed), spawn_key=(SPLITS[split], _family_key(cfg), index))
    return np.random.default_rng(ss)


def make_pool(cfg: MUNConfig, n: int, seed: int = 0, split: str = "train") -> np.ndarray:
    """A deterministic pool of ``n`` UDs; the ``"train"``, ``"val"`` and ``"test"`` splits never
    share a UD.

    :param cfg: the scenario (its ``ud_family`` and user counts)
    :param n: number of UDs
    :param seed: pool seed
    :param split: ``"train"``, ``"val"`` or ``"test"``
    :return: ``(n, U, 2)`` positions (m)
    """
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise ValueError(f"n={n!r}: a pool needs at least one UD")
    return np.stack([sample_ud(cfg, ud_rng(cfg, seed, split, k)) for k in range(n)])


def paper_pool(settings: Tuple[str, ...] | List[str], split: str, n_per_setting: int = PAPER_POOL_SIZE,
               seed: int = 0) -> np.ndarray:
    """The paper's pools: ``n_per_setting`` UDs of each named preset, concatenated.

    :param settings: preset names, e.g. ``("setting1", "setting2")``
    :param split: ``"train"``, ``"val"`` or ``"test"``
    :param n_per_setting: UDs per setting (75 in the paper)
    :param seed: pool seed
    :return: ``(len(settings) * n_per_setting, U, 2)``; all settings must have the same ``U``
    """
    pools = [make_pool(MUNConfig.preset(s), n_per_setting, seed, split) for s in settings]
    sizes = {p.shape[1] for p in pools}
    if len(sizes) != 1:
        raise ValueError(f"settings={list(settings)} have different user counts {sorted(sizes)}")
    return np.concatenate(pools, axis=0)


# =============================================================================================
# The broad UD stream (training of the general policy) and the UD benchmark
# =============================================================================================
#
# Generators of this part take ``(n_users, side_m, rng)`` and return ``(n_users, 2)`` positions
# (m) inside ``[0, side_m]^2``: a draw that falls outside the area is redrawn (rejection), so
# the shapes are the generators' own truncated distributions, never clipped positions.

#: users of one stream UD: drawn uniformly from this closed range
STREAM_USERS = (50, 200)
#: kinds the training stream draws (each UD: one kind, chosen uniformly)
STREAM_KINDS = ("hotspots", "ring", "road", "uniform", "cluster_grid")
#: benchmark families that no stream UD is ever of: shapes the stream's kinds cannot make
HELD_OUT_FAMILIES = ("spiral", "street_grid", "campus_blocks")
#: benchmark families drawn like the stream (a kind of it, or a special case of its hot spots)
IN_STREAM_FAMILIES = ("hotspots", "corner_clusters", "oversize_hotspot", "ring", "road",
                      "uniform", "cluster_grid")
#: every family of the UD benchmark (:func:`benchmark_pool`), held-out ones last
BENCHMARK_FAMILIES = IN_STREAM_FAMILIES + HELD_OUT_FAMILIES
#: UAV counts of the benchmark and of the general policy
BENCHMARK_N_UAVS = (2, 3, 4, 5, 6)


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


def stream_hotspots(n: int, side_m: float, rng: np.random.Generator) -> np.ndarray:
    """1-8 Gaussian hot spots, standard deviations log-uniform in 20-350 m, centres anywhere
    in the area (borders and corners included), sizes from a flat Dirichlet (a spot may hold
    more users than one UAV serves), plus 0-40 % scattered users."""
    k = int(rng.integers(1, 9))
    n_scatter = _scatter_count(n, rng)
    centres = rng.uniform(0.0, side_m, size=(k, 2))
    stds = np.exp(rng.uniform(math.log(20.0), math.log(350.0), size=k))
    return _with_scatter(_gaussian_spots(n - n_scatter, centres, stds, rng.dirichlet(np.ones(k)),
                                         side_m, rng), n_scatter, side_m, rng)


def stream_ring(n: int, side_m: float, rng: np.random.Generator) -> np.ndarray:
    """A ring or an arc (50-100 % of a turn) of radius 10-45 % of the side around a centre in
    the middle 60 % of the area, radial spread 10-60 m, plus 0-40 % scattered users."""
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


def stream_road(n: int, side_m: float, rng: np.random.Generator) -> np.ndarray:
    """1-2 roads, each a straight or bent line (1-3 segments) from a border point through
    1-2 bends anywhere in the area, users spread 10-40 m across it, plus 0-40 % scattered."""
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


def stream_uniform(n: int, side_m: float, rng: np.random.Generator) -> np.ndarray:
    """Every user uniform over the area."""
    return _uniform(n, 0.0, side_m, rng)


def stream_cluster_grid(n: int, side_m: float, rng: np.random.Generator) -> np.ndarray:
    """A 2-4 x 2-4 grid of small equal clusters (std 15-40 m, spacing 150-350 m, placed
    anywhere the grid fits), plus 0-40 % scattered users."""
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


def bench_corner_clusters(n: int, side_m: float, rng: np.random.Generator) -> np.ndarray:
    """2-4 clusters (std 30-80 m), each within 150 m of a distinct corner: hot spots of the
    stream's kind where a UAV must fly to the border."""
    k = int(rng.integers(2, 5))
    corners = np.array([[0, 0], [0, 1], [1, 0], [1, 1]], dtype=np.float64)[rng.permutation(4)[:k]] * side_m
    centres = np.abs(corners - rng.uniform(0.0, 150.0, size=(k, 2)))
    stds = rng.uniform(30.0, 80.0, size=k)
    return _gaussian_spots(n, centres, stds, rng.dirichlet(np.ones(k) * 3), side_m, rng)


def bench_oversize_hotspot(n: int, side_m: float, rng: np.random.Generator) -> np.ndarray:
    """60 % of the users in one hot spot of std 60 m (more than one UAV can serve), centre
    anywhere at least 150 m from the border; the rest uniform."""
    n_spot = int(round(0.6 * n))
    centre = rng.uniform(150.0, side_m - 150.0, size=2)
    return _with_scatter(_gaussian_spots(n_spot, centre[None], np.array([60.0]), np.ones(1), side_m, rng),
                         n - n_spot, side_m, rng)


def held_out_spiral(n: int, side_m: float, rng: np.random.Generator) -> np.ndarray:
    """Held out: users along an Archimedean spiral (1.5-2.5 turns from the centre region out
    to 30-45 % of the side), 10-25 m across it."""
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


def held_out_street_grid(n: int, side_m: float, rng: np.random.Generator) -> np.ndarray:
    """Held out: a Manhattan grid of 2-4 streets each way running across the whole area,
    users spread 8-20 m across the streets, plus 10 % scattered."""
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


def held_out_campus_blocks(n: int, side_m: float, rng: np.random.Generator) -> np.ndarray:
    """Held out: 2-4 axis-aligned rectangles (sides 100-400 m, anywhere in the area) with
    users uniform inside each (sizes from a flat Dirichlet), plus 5 % scattered."""
    n_scatter = int(round(0.05 * n))
    k = int(rng.integers(2, 5))
    sizes = rng.uniform(100.0, 400.0, size=(k, 2))
    lows = rng.uniform(0.0, 1.0, size=(k, 2)) * (side_m - sizes)
    parts = [lows[i] + rng.uniform(0.0, 1.0, size=(int(c), 2)) * sizes[i]
             for i, c in enumerate(_split_counts(n - n_scatter, rng.dirichlet(np.ones(k))))]
    return _with_scatter(np.concatenate(parts), n_scatter, side_m, rng)


#: the stream's kinds
STREAM_GENERATORS: Dict[str, Callable[[int, float, np.random.Generator], np.ndarray]] = {
    "hotspots": stream_hotspots,
    "ring": stream_ring,
    "road": stream_road,
    "uniform": stream_uniform,
    "cluster_grid": stream_cluster_grid,
}
#: every benchmark family's generator
BENCHMARK_GENERATORS: Dict[str, Callable[[int, float, np.random.Generator], np.ndarray]] = {
    **STREAM_GENERATORS,
    "corner_clusters": bench_corner_clusters,
    "oversize_hotspot": bench_oversize_hotspot,
    "spiral": held_out_spiral,
    "street_grid": held_out_street_grid,
    "campus_blocks": held_out_campus_blocks,
}


def _check_users_range(users_range: Tuple[int, int], min_users: int) -> Tuple[int, int]:
    lo, hi = (int(v) for v in users_range)
    if not (min_users <= lo <= hi):
        raise ValueError(f"users_range={tuple(users_range)}: need {min_users} <= low <= high "
                         f"(a UD never has fewer users than UAVs)")
    return lo, hi


def sample_stream_ud(rng: np.random.Generator, side_m: float = 1000.0,
                     users_range: Tuple[int, int] = STREAM_USERS, min_users: int = 6,
                     kind: str | None = None) -> Tuple[np.ndarray, str]:
    """One UD of the broad training stream: a kind of :data:`STREAM_KINDS` drawn uniformly
    (never one of :data:`HELD_OUT_FAMILIES`), with a user count uniform in ``users_range``.

    :param rng: random generator (a fresh UD per call)
    :param side_m: side of the square area (m)
    :param users_range: ``(low, high)`` users, both included
    :param min_users: the fewest users a UD may have (the largest UAV count it is flown with)
    :param kind: draw this stream kind instead of a random one
    :return: ``((U, 2) positions (m), kind)``
    """
    lo, hi = _check_users_range(users_range, min_users)
    if kind is None:
        kind = STREAM_KINDS[int(rng.integers(len(STREAM_KINDS)))]
    elif kind not in STREAM_GENERATORS:
        raise ValueError(f"kind={kind!r}: expected one of {STREAM_KINDS}")
    n = int(rng.integers(lo, hi + 1))
    return STREAM_GENERATORS[kind](n, float(side_m), rng), kind


def stream_rng(seed: int, split: str, index: int) -> np.random.Generator:
    """The generator of stream UD ``index`` of a split (train / val / test never share one).

    :param seed: stream seed
    :param split: ``"train"``, ``"val"`` or ``"test"``
    :param index: UD number
    """
    if split not in SPLITS:
        raise ValueError(f"split={split!r}: expected one of {sorted(SPLITS)}")
    ss = np.random.SeedSequence(entropy=int(seed), spawn_key=(SPLITS[split], 0x5713EA, int(index)))
    return np.random.default_rng(ss)


def benchmark_pool(family: str, n: int = PAPER_POOL_SIZE, seed: int = 0, split: str = "test",
                   side_m: float = 1000.0, users_range: Tuple[int, int] = STREAM_USERS) -> List[np.ndarray]:
    """A fixed pool of one benchmark family (prefix-stable: the first ``k`` UDs of a pool of
    ``n`` are the pool of ``k``). User counts vary from UD to UD, so it is a list.

    :param family: one of :data:`BENCHMARK_FAMILIES`
    :param n: UDs
    :param seed: pool seed
    :param split: ``"test"`` (the benchmark) or ``"val"`` (model selection); ``"train"`` is
        refused: training draws from the stream, never from a pool
    :param side_m: side of the area (m)
    :param users_range: ``(low, high)`` users per UD
    :return: ``n`` arrays ``(U_k, 2)`` (m)
    """
    if family not in BENCHMARK_GENERATORS:
        raise ValueError(f"family={family!r}: expected one of {BENCHMARK_FAMILIES}")
    if split not in ("test", "val"):
        raise ValueError(f"split={split!r}: a benchmark pool is 'test' or 'val'")
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise ValueError(f"n={n!r}: a pool needs at least one UD")
    lo, hi = _check_users_range(users_range, max(BENCHMARK_N_UAVS))
    key = zlib.crc32(family.encode())
    out = []
    for k in range(int(n)):
        rng = np.random.default_rng(np.random.SeedSequence(entropy=int(seed),
                                                           spawn_key=(SPLITS[split], 0xBE7C, key, k)))
        out.append(BENCHMARK_GENERATORS[family](int(rng.integers(lo, hi + 1)), float(side_m), rng))
    return out
