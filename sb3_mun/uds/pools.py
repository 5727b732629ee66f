"""Seeded pools of user distributions (UDs): the paper's train / validation / test pools and the
UD benchmark's pools.

A pool is deterministic: UD ``k`` of a pool depends only on the pool's seed, split, family and
``k`` (never on the pool's size), and the ``"train"``, ``"val"`` and ``"test"`` splits never
share a UD.
"""

from __future__ import annotations

import zlib
from typing import List, Optional, Tuple

import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.core.geometry import check_users
from sb3_mun.uds.registry import SPLITS, family
from sb3_mun.uds.stream import check_users_range, stream_users_range

#: UDs per setting and split of the paper's pools (Table II's columns), and of each benchmark family
PAPER_POOL_SIZE = 75
#: UAV counts of the benchmark and of the general policy
BENCHMARK_N_UAVS = (2, 3, 4, 5, 6)


def validate_users(users_xy: np.ndarray, cfg: MUNConfig) -> np.ndarray:
    """Check a UD: shape ``(U, 2)``, finite, inside ``[0, side_m]^2``.

    :param users_xy: user positions (m)
    :param cfg: the scenario
    :return: the positions as a C-contiguous float64 array
    """
    return check_users(users_xy, cfg.side_m)


def sample_ud(cfg: MUNConfig, rng: np.random.Generator) -> np.ndarray:
    """One UD of the family ``cfg.ud_family`` with ``cfg.n_users`` users.

    :param cfg: the scenario
    :param rng: random generator
    :return: ``(U, 2)`` positions (m)
    """
    return family(cfg.ud_family).draw(cfg, cfg.n_users, rng)


def _family_key(cfg: MUNConfig) -> int:
    """A stable number for the generator family and its parameters (mixed into pool seeds)."""
    text = f"{family(cfg.ud_family).key}|{cfg.hotspot_sizes}|{cfg.n_scattered}"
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


def benchmark_pool(name: str, n: int = PAPER_POOL_SIZE, seed: int = 0, split: str = "test",
                   cfg: Optional[MUNConfig] = None, users_range: Optional[Tuple[int, int]] = None,
                   min_users: Optional[int] = None) -> List[np.ndarray]:
    """A fixed pool of one benchmark family (prefix-stable: the first ``k`` UDs of a pool of
    ``n`` are the pool of ``k``). User counts vary from UD to UD, so it is a list.

    :param name: a family of :data:`~sb3_mun.uds.registry.FAMILIES` (the benchmark's are
        :data:`~sb3_mun.uds.registry.BENCHMARK_FAMILIES`)
    :param n: UDs
    :param seed: pool seed
    :param split: ``"test"`` (the benchmark) or ``"val"`` (model selection); ``"train"`` is
        refused: training draws from the stream, never from a pool
    :param cfg: the scenario whose area the UDs fill (default: the paper's 1 km square)
    :param users_range: ``(low, high)`` users per UD (default
        :func:`~sb3_mun.uds.stream.stream_users_range` of ``cfg``: 50-200 per km^2)
    :param min_users: the fewest users a UD may have (default the benchmark's largest UAV count)
    :return: ``n`` arrays ``(U_k, 2)`` (m)
    """
    fam = family(name, "family")
    if split not in ("test", "val"):
        raise ValueError(f"split={split!r}: a benchmark pool is 'test' or 'val'")
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise ValueError(f"n={n!r}: a pool needs at least one UD")
    cfg = cfg if cfg is not None else MUNConfig()
    lo, hi = check_users_range(users_range if users_range is not None else stream_users_range(cfg),
                               max(BENCHMARK_N_UAVS) if min_users is None else min_users)
    key = zlib.crc32(fam.key.encode())
    out = []
    for k in range(int(n)):
        rng = np.random.default_rng(np.random.SeedSequence(entropy=int(seed),
                                                           spawn_key=(SPLITS[split], 0xBE7C, key, k)))
        out.append(fam.draw(cfg, int(rng.integers(lo, hi + 1)), rng))
    return out
