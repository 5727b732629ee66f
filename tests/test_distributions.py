"""User-distribution generators and pools."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sb3_mun.config import MUNConfig
from sb3_mun.uds import FAMILIES, make_pool, paper_pool, sample_ud, shapes, validate_users

PRESETS = ("setting1", "setting2", "setting3")


def test_every_family_is_a_valid_ud_family_of_the_config():
    for name in FAMILIES:
        assert MUNConfig(ud_family=name).ud_family == name
    assert MUNConfig().ud_family == "paper_hotspots"


@pytest.mark.parametrize("name", PRESETS)
def test_pool_deterministic_and_shaped(name):
    cfg = MUNConfig.preset(name)
    a = make_pool(cfg, 8, seed=3)
    b = make_pool(cfg, 8, seed=3)
    assert a.shape == (8, 100, 2) and a.dtype == np.float64
    assert np.array_equal(a, b)
    assert np.all((a >= 0) & (a <= cfg.side_m))
    c = make_pool(cfg, 8, seed=4)
    assert not np.array_equal(a, c)
    # every UD of a pool differs from every other
    for i, j in itertools.combinations(range(8), 2):
        assert not np.array_equal(a[i], a[j])


@pytest.mark.parametrize("family", sorted(FAMILIES))
@pytest.mark.parametrize("name", PRESETS)
def test_every_family_every_preset(family, name):
    cfg = MUNConfig.preset(name, ud_family=family)
    pool = make_pool(cfg, 4, seed=1)
    assert pool.shape == (4, cfg.n_users, 2)
    assert np.all(np.isfinite(pool))
    assert np.all((pool >= 0) & (pool <= cfg.side_m))
    assert np.array_equal(pool, make_pool(cfg, 4, seed=1))
    for ud in pool:
        validate_users(ud, cfg)  # does not raise


def test_pool_prefix_independent_of_size():
    cfg = MUNConfig.preset("setting2")
    assert np.array_equal(make_pool(cfg, 10, seed=7)[:4], make_pool(cfg, 4, seed=7))


@pytest.mark.parametrize("name", PRESETS)
def test_train_val_and_test_pools_disjoint(name):
    cfg = MUNConfig.preset(name)
    pools = {split: make_pool(cfg, 75, seed=0, split=split) for split in ("train", "val", "test")}
    keys = {split: {ud.tobytes() for ud in pool} for split, pool in pools.items()}
    points = {split: {tuple(p) for p in pool.reshape(-1, 2)} for split, pool in pools.items()}
    assert all(len(k) == 75 for k in keys.values())
    for a, b in (("train", "val"), ("train", "test"), ("val", "test")):
        assert not keys[a] & keys[b], (a, b)
        # not even a single user position in common
        assert not points[a] & points[b], (a, b)


def test_families_give_different_pools():
    pools = {f: make_pool(MUNConfig(ud_family=f), 2, seed=0) for f in FAMILIES}
    for a, b in itertools.combinations(pools, 2):
        assert not np.array_equal(pools[a], pools[b])


def test_paper_pool():
    p = paper_pool(("setting1", "setting2"), "train", n_per_setting=5, seed=2)
    assert p.shape == (10, 100, 2)
    assert np.array_equal(p[:5], make_pool(MUNConfig.preset("setting1"), 5, 2, "train"))
    assert np.array_equal(p[5:], make_pool(MUNConfig.preset("setting2"), 5, 2, "train"))


def test_bad_pool_args():
    cfg = MUNConfig()
    with pytest.raises(ValueError):
        make_pool(cfg, 0)
    with pytest.raises(ValueError):
        make_pool(cfg, 2, split="validation")
    with pytest.raises(ValueError):
        paper_pool(("setting1",), "train", n_per_setting=0)


def test_sample_ud_uses_given_rng():
    cfg = MUNConfig()
    a = sample_ud(cfg, np.random.default_rng(9))
    b = sample_ud(cfg, np.random.default_rng(9))
    assert np.array_equal(a, b)
    assert a.shape == (100, 2)


# ----------------------------------------------------------------------------- hot-spot shape
def test_hotspot_layout_setting3():
    # setting 3: four tight hot spots (std 35 m), generated in order of hotspot_sizes, no
    # scattered users; cluster means are (almost) the centres, >= 250 m apart
    cfg = MUNConfig.preset("setting3")
    for ud in make_pool(cfg, 10, seed=5):
        bounds = np.cumsum((0,) + cfg.hotspot_sizes)
        means = []
        for lo, hi in zip(bounds[:-1], bounds[1:]):
            cluster = ud[lo:hi]
            means.append(cluster.mean(axis=0))
            # spread of a 35 m Gaussian (maybe truncated at the border)
            assert 10.0 < np.sqrt(((cluster - cluster.mean(0)) ** 2).sum(1).mean() / 2) < 60.0
        for a, b in itertools.combinations(means, 2):
            assert math.dist(a, b) >= cfg.hotspot_min_sep_m - 40.0


@given(st.integers(1, 6), st.floats(0, 400), st.floats(0, 300), st.integers(0, 2**32 - 1))
def test_centres_respect_separation_and_margin(k, min_sep, margin, seed):
    rng = np.random.default_rng(seed)
    try:
        c = shapes._centres(k, margin, min_sep, 1000.0, rng, max_tries=20)
    except ValueError:
        # allowed only when it is genuinely hard: many wide-apart centres in a small square
        assert k >= 3 and min_sep > 0.35 * (1000.0 - 2 * margin)
        return
    assert c.shape == (k, 2)
    assert np.all((c >= margin) & (c <= 1000.0 - margin))
    for a, b in itertools.combinations(c, 2):
        assert math.dist(a, b) >= min_sep


def test_centres_zero():
    assert shapes._centres(0, 100.0, 100.0, 1000.0, np.random.default_rng(0)).shape == (0, 2)


def test_impossible_separation_raises():
    rng = np.random.default_rng(0)
    # 3 centres pairwise 2 km apart in a 700 m square: impossible
    with pytest.raises(ValueError, match="hot spots"):
        shapes._centres(3, 150.0, 2000.0, 1000.0, rng, max_tries=3)
    # through the public generator: all centres forced onto the middle (margin = side / 2)
    cfg = MUNConfig(hotspot_sizes=(50, 40), hotspot_margin_m=500.0, hotspot_min_sep_m=10.0)
    with pytest.raises(ValueError):
        shapes.paper_hotspots(cfg, cfg.n_users, rng)


def test_oversize_hotspot_exceeds_one_uav():
    # "one hot spot larger than a UAV's capacity": more than n_rb users in one footprint
    cfg = MUNConfig(ud_family="oversize_hotspot")
    r = cfg.coverage_radius_m
    grid = np.stack(np.meshgrid(np.arange(11), np.arange(11), indexing="ij"), -1).reshape(-1, 2) * 100.0
    for ud in make_pool(cfg, 5, seed=0):
        within = (np.hypot(ud[:, None, 0] - grid[None, :, 0], ud[:, None, 1] - grid[None, :, 1]) <= r)
        assert within.sum(axis=0).max() > cfg.n_rb


def test_uniform_spreads_over_area():
    ud = make_pool(MUNConfig(ud_family="uniform"), 20, seed=0).reshape(-1, 2)
    # each quadrant gets about a quarter of 2000 users
    q = (ud[:, 0] > 500).astype(int) * 2 + (ud[:, 1] > 500)
    counts = np.bincount(q, minlength=4)
    assert np.all(np.abs(counts - 500) < 100)


# ----------------------------------------------------------------------------- validation
@pytest.mark.parametrize("users", [
    np.array([[-0.1, 5.0]]),
    np.array([[5.0, 1000.01]]),
    np.array([[1001.0, 1001.0], [3.0, 3.0]]),
    np.array([[np.nan, 5.0]]),
    np.array([[np.inf, 5.0]]),
    np.zeros((3, 3)),
    np.zeros(4),
    np.zeros((0, 2)),
    np.zeros((2, 2, 2)),
])
def test_validate_users_rejects(users):
    with pytest.raises(ValueError):
        validate_users(users, MUNConfig())


def test_validate_users_names_the_user():
    with pytest.raises(ValueError, match=r"users\[1\]"):
        validate_users(np.array([[1.0, 1.0], [-5.0, 2.0]]), MUNConfig())


def test_validate_users_accepts_border_and_lists():
    out = validate_users([[0.0, 0.0], [1000.0, 1000.0], [0, 1000]], MUNConfig())
    assert out.dtype == np.float64 and out.shape == (3, 2) and out.flags.c_contiguous
    # the area follows the config
    with pytest.raises(ValueError):
        validate_users([[1500.0, 10.0]], MUNConfig())
    validate_users([[1500.0, 10.0]], MUNConfig(grid_cells=20, heatmap_n=201))
