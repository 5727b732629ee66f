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


def paper_pool(settings: Tuple[str, ...] | List[str], split: str, n_per_setting: int = 75,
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
