"""The broad UD stream: a fresh UD of a random stream kind for every training episode.

The stream's kinds are the families of :data:`~sb3_mun.uds.registry.FAMILIES` with
``stream=True``; it never draws a held-out family.
"""

from __future__ import annotations

from typing import Optional, Tuple

import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.uds.registry import SPLITS, STREAM_KINDS, family

#: users of one stream UD (and of one benchmark UD) on 1 km^2: drawn uniformly from this
#: closed range, scaled by the area (:func:`stream_users_range`)
STREAM_USERS = (50, 200)


def stream_users_range(cfg: Optional[MUNConfig] = None, per_km2: Tuple[int, int] = STREAM_USERS) -> Tuple[int, int]:
    """The closed range of users of a UD on ``cfg``'s area: ``per_km2`` times the area (km^2),
    rounded; ``(50, 200)`` on the paper's 1 km square.

    :param cfg: the scenario (default: the paper's)
    :param per_km2: ``(low, high)`` users per km^2
    """
    area = (cfg if cfg is not None else MUNConfig()).area_km2
    return int(round(per_km2[0] * area)), int(round(per_km2[1] * area))


def check_users_range(users_range: Tuple[int, int], min_users: int) -> Tuple[int, int]:
    """``users_range`` as two ints, checked against the fewest users a UD may have."""
    lo, hi = (int(v) for v in users_range)
    if not (min_users <= lo <= hi):
        raise ValueError(f"users_range={tuple(users_range)}: need {min_users} <= low <= high "
                         f"(a UD never has fewer users than UAVs)")
    return lo, hi


def sample_stream_ud(rng: np.random.Generator, cfg: Optional[MUNConfig] = None,
                     users_range: Optional[Tuple[int, int]] = None, min_users: int = 6,
                     kind: str | None = None) -> Tuple[np.ndarray, str]:
    """One UD of the broad training stream: a kind of
    :data:`~sb3_mun.uds.registry.STREAM_KINDS` drawn uniformly (never a held-out family), with
    a user count uniform in ``users_range``.

    :param rng: random generator (a fresh UD per call)
    :param cfg: the scenario whose area the UD fills (default: the paper's 1 km square)
    :param users_range: ``(low, high)`` users, both included (default
        :func:`stream_users_range` of ``cfg``: 50-200 users per km^2)
    :param min_users: the fewest users a UD may have (the largest UAV count it is flown with)
    :param kind: draw this stream kind instead of a random one
    :return: ``((U, 2) positions (m), kind)``
    """
    lo, hi = check_users_range(users_range if users_range is not None else stream_users_range(cfg), min_users)
    if kind is None:
        kind = STREAM_KINDS[int(rng.integers(len(STREAM_KINDS)))]
    elif kind not in STREAM_KINDS:
        raise ValueError(f"kind={kind!r}: expected one of {STREAM_KINDS}")
    n = int(rng.integers(lo, hi + 1))
    cfg = cfg if cfg is not None else MUNConfig()
    return family(kind).draw(cfg, n, rng), kind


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


