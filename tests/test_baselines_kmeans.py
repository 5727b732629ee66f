"""The K-means placement baseline."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.cluster import KMeans

from sb3_mun.config import MUNConfig
from sb3_mun.core.geometry import grid_to_xy
from sb3_mun.placements.baselines import kmeans_centroids, kmeans_positions
from sb3_mun.uds import make_pool


@pytest.mark.parametrize("name", ["setting1", "setting2", "setting3"])
def test_kmeans_positions_shape_and_grid(name):
    cfg = MUNConfig.preset(name)
    for users in make_pool(cfg, 3, seed=2):
        pos = kmeans_positions(users, cfg, seed=0)
        assert pos.shape == (cfg.n_uavs, 2)
        assert np.issubdtype(pos.dtype, np.integer)
        assert np.all((pos >= 0) & (pos <= cfg.grid_cells))


def test_kmeans_deterministic():
    cfg = MUNConfig()
    users = make_pool(cfg, 1, seed=4)[0]
    assert np.array_equal(kmeans_positions(users, cfg, seed=3), kmeans_positions(users, cfg, seed=3))
    assert np.array_equal(kmeans_centroids(users, cfg, seed=3), kmeans_centroids(users, cfg, seed=3))


def test_kmeans_equals_snapped_sklearn_centroids():
    cfg = MUNConfig.preset("setting3")
    for seed, users in enumerate(make_pool(cfg, 3, seed=9)):
        km = KMeans(n_clusters=cfg.n_uavs, n_init=10, random_state=seed).fit(users)
        c = km.cluster_centers_
        # snap by hand: the nearest of the 11 x 11 intersections (100 m apart)
        grid = np.stack(np.meshgrid(np.arange(11), np.arange(11), indexing="ij"), -1).reshape(-1, 2)
        d = ((c[:, None, :] - grid[None, :, :] * 100.0) ** 2).sum(-1)
        expected = grid[np.argmin(d, axis=1)]
        got = kmeans_positions(users, cfg, seed=seed)
        assert got.tolist() == expected.tolist()
        assert np.allclose(kmeans_centroids(users, cfg, seed=seed), c)


def test_kmeans_finds_obvious_clusters():
    cfg = MUNConfig()
    g = np.random.default_rng(0)
    centres = np.array([[200.0, 300.0], [800.0, 800.0], [600.0, 100.0]])
    users = np.concatenate([g.normal(c, 15.0, (30, 2)) for c in centres])
    pos = kmeans_positions(users, cfg)
    assert sorted(map(tuple, pos.tolist())) == [(2, 3), (6, 1), (8, 8)]


def test_kmeans_too_few_users_raises():
    cfg = MUNConfig.preset("setting3")  # 5 UAVs
    with pytest.raises(ValueError, match="n_uavs"):
        kmeans_positions(np.array([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0], [4.0, 4.0]]), cfg)


def test_kmeans_rejects_users_outside():
    with pytest.raises(ValueError):
        kmeans_positions(np.array([[1.0, 1.0], [2.0, 2.0], [1300.0, 3.0]]), MUNConfig())


def test_grid_to_xy():
    assert np.array_equal(grid_to_xy(np.array([[0, 10], [3, 4]]), MUNConfig()),
                          np.array([[0.0, 1000.0], [300.0, 400.0]]))
