"""The paper's baseline: K-means centroids of the users, snapped to the nearest intersection."""

from __future__ import annotations

import numpy as np
from sklearn.cluster import KMeans

from sb3_mun.config import MUNConfig
from sb3_mun.uds import validate_users


def kmeans_centroids(users_xy: np.ndarray, cfg: MUNConfig, seed: int = 0,
                     n_init: int = 10) -> np.ndarray:
    """K-means centroids of the users, ``k = n_uavs``, not snapped (m).

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :param seed: KMeans ``random_state``
    :param n_init: KMeans restarts (>= 10 for the baseline)
    :return: ``(I, 2)`` centroids (m)
    """
    users = validate_users(users_xy, cfg)
    if users.shape[0] < cfg.n_uavs:
        raise ValueError(f"K-means needs at least n_uavs={cfg.n_uavs} users, got {users.shape[0]}")
    km = KMeans(n_clusters=cfg.n_uavs, n_init=n_init, random_state=seed).fit(users)
    return km.cluster_centers_


def kmeans_positions(users_xy: np.ndarray, cfg: MUNConfig, seed: int = 0,
                     n_init: int = 10) -> np.ndarray:
    """The paper's K-means baseline: centroids snapped to the nearest intersection.

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :param seed: KMeans ``random_state``
    :param n_init: KMeans restarts
    :return: ``(I, 2)`` int grid indices
    """
    centroids = kmeans_centroids(users_xy, cfg, seed, n_init)
    # centroids are means of users inside the area, so rounding stays on the grid
    return np.rint(centroids / cfg.cell_m).astype(np.int64)

