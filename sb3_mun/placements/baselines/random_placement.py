"""The random placement: distinct intersections drawn uniformly (a floor for the tables)."""

from __future__ import annotations

import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.placements.baselines.search import _check_room, _check_seed
from sb3_mun.uds import validate_users


def random_positions(users_xy: np.ndarray, cfg: MUNConfig, seed: int = 0) -> np.ndarray:
    """Random placement: ``n_uavs`` distinct intersections drawn uniformly (a floor for the
    tables; the users are only validated).

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :param seed: seed of ``np.random.default_rng``
    :return: ``(I, 2)`` int64 grid indices
    """
    seed = _check_seed(seed)
    _check_room(cfg)
    validate_users(users_xy, cfg)
    m = cfg.grid_m
    flat = np.random.default_rng(seed).choice(m * m, size=cfg.n_uavs, replace=False)
    return np.stack([flat // m, flat % m], axis=1).astype(np.int64)
