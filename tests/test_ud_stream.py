"""The broad UD stream and the UD benchmark: bounds, determinism, the held-out rule."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sb3_mun.config import UD_FAMILY_NAMES, MUNConfig
from sb3_mun.uds import (
    BENCHMARK_FAMILIES,
    FAMILIES,
    HELD_OUT_FAMILIES,
    STREAM_KINDS,
    STREAM_USERS,
    UDFamily,
    benchmark_pool,
    family,
    register,
    sample_stream_ud,
    shapes,
    stream_rng,
)
from sb3_mun.uds.registry import IN_STREAM_FAMILIES
from sb3_mun.uds.stream import stream_users_range


def test_held_out_families_are_not_stream_kinds():
    assert len(HELD_OUT_FAMILIES) >= 3
    assert not set(HELD_OUT_FAMILIES) & set(STREAM_KINDS)
    assert all(FAMILIES[f].benchmark and not FAMILIES[f].stream for f in HELD_OUT_FAMILIES)
    assert set(BENCHMARK_FAMILIES) == set(IN_STREAM_FAMILIES) | set(HELD_OUT_FAMILIES)
    assert BENCHMARK_FAMILIES[-len(HELD_OUT_FAMILIES):] == HELD_OUT_FAMILIES
    # the held-out generators are none of the stream's functions
    held = {FAMILIES[f].generate for f in HELD_OUT_FAMILIES}
    assert not held & {FAMILIES[k].generate for k in STREAM_KINDS}


def test_every_family_is_defined_once_under_one_name():
    generators = [f.generate for f in FAMILIES.values()]
    assert len(set(generators)) == len(generators)
    assert all(name == f.name for name, f in FAMILIES.items())
    with pytest.raises(ValueError, match="already registered"):
        register(UDFamily("ring", FAMILIES["ring"].generate))
    with pytest.raises(ValueError, match="held-out"):
        UDFamily("x", FAMILIES["ring"].generate, stream=True, benchmark=True, held_out=True)
    with pytest.raises(ValueError, match=r"ud_family='moon'"):
        family("moon")


def test_the_config_accepts_exactly_the_registered_families():
    """``MUNConfig`` knows the families from the registry's own list, without importing
    :mod:`sb3_mun.uds`: in a fresh interpreter, the config alone accepts every family."""
    assert UD_FAMILY_NAMES == list(FAMILIES)
    code = ("from sb3_mun.config import MUNConfig\n"
            f"for name in {list(FAMILIES)!r}:\n    MUNConfig(ud_family=name)\n"
            "try:\n    MUNConfig(ud_family='moon')\nexcept ValueError as e:\n    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "MUNConfig.ud_family='moon': must be one of ('paper_hotspots'" in out.stdout


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_every_family_draws_any_user_count_in_any_area(name):
    cfg = MUNConfig(cell_m=200.0)  # a 2 km square
    rng = np.random.default_rng(0)
    n = cfg.n_users if name == "paper_hotspots" else 37
    users = FAMILIES[name].generate(cfg, n, rng)
    assert users.shape == (n, 2) and np.all((users >= 0) & (users <= cfg.side_m))


def test_stream_never_draws_a_held_out_family_and_draws_every_kind():
    kinds = [sample_stream_ud(stream_rng(0, "train", k))[1] for k in range(600)]
    assert set(kinds) == set(STREAM_KINDS)
    assert not set(kinds) & set(HELD_OUT_FAMILIES)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), side=st.sampled_from([500.0, 1000.0, 2000.0]))
def test_stream_uds_lie_inside_the_area_with_enough_users(seed, side):
    cfg = MUNConfig(cell_m=side / 10)
    users, kind = sample_stream_ud(np.random.default_rng(seed), cfg)
    assert kind in STREAM_KINDS
    lo, hi = STREAM_USERS  # users per km^2, times the area
    assert round(lo * cfg.area_km2) <= len(users) <= round(hi * cfg.area_km2)
    assert users.shape == (len(users), 2) and np.all(np.isfinite(users))
    assert np.all((users >= 0) & (users <= side))


@pytest.mark.parametrize("kind", STREAM_KINDS)
def test_each_stream_kind_is_seeded(kind):
    a, _ = sample_stream_ud(np.random.default_rng(3), kind=kind)
    b, _ = sample_stream_ud(np.random.default_rng(3), kind=kind)
    c, _ = sample_stream_ud(np.random.default_rng(4), kind=kind)
    assert np.array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_stream_splits_differ_and_bad_arguments_are_refused():
    a = sample_stream_ud(stream_rng(0, "train", 5))[0]
    b = sample_stream_ud(stream_rng(0, "val", 5))[0]
    assert a.shape != b.shape or not np.array_equal(a, b)
    with pytest.raises(ValueError, match="split='dev'"):
        stream_rng(0, "dev", 0)
    with pytest.raises(ValueError, match="users_range"):
        sample_stream_ud(np.random.default_rng(0), users_range=(4, 10), min_users=6)
    with pytest.raises(ValueError, match="kind='spiral'"):
        sample_stream_ud(np.random.default_rng(0), kind="spiral")


def test_hotspot_stream_reaches_the_corners():
    """Centres anywhere: some hot-spot UDs crowd a corner (>= 10 users within 100 m of it,
    about 1 under uniform users)."""
    near_corner = 0
    for k in range(300):
        users, _ = sample_stream_ud(np.random.default_rng(k), kind="hotspots")
        corners = np.array([[0, 0], [0, 1000], [1000, 0], [1000, 1000]])
        d = np.min(np.hypot(*(users[:, None, :] - corners[None]).transpose(2, 0, 1)), axis=1)
        near_corner += int(np.sum(d < 100) >= 10)
    assert near_corner >= 10


@pytest.mark.parametrize("family", BENCHMARK_FAMILIES)
def test_benchmark_pools_are_fixed_prefix_stable_and_inside(family):
    a = benchmark_pool(family, 6)
    b = benchmark_pool(family, 3)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert all(np.array_equal(x, y) for x, y in zip(a, benchmark_pool(family, 6)))
    for users in a:
        assert STREAM_USERS[0] <= len(users) <= STREAM_USERS[1]
        assert np.all((users >= 0) & (users <= 1000.0))
    val = benchmark_pool(family, 3, split="val")
    assert not any(x.shape == y.shape and np.array_equal(x, y) for x, y in zip(a, val))


def test_benchmark_pool_refuses_train_split_and_unknown_family():
    with pytest.raises(ValueError, match="split='train'"):
        benchmark_pool("ring", 2, split="train")
    with pytest.raises(ValueError, match="family='moon'"):
        benchmark_pool("moon", 2)
    with pytest.raises(ValueError, match="n=0"):
        benchmark_pool("ring", 0)


def test_inside_raises_when_the_shape_lies_outside():
    with pytest.raises(ValueError, match="could not draw"):
        shapes._inside(lambda m: np.full((m, 2), -5.0), 3, 100.0)


@pytest.mark.parametrize("grid_cells,expected", [(10, (50, 200)), (20, (200, 800)), (50, (1250, 5000))])
def test_stream_users_scale_with_the_area(grid_cells, expected):
    cfg = MUNConfig(grid_cells=grid_cells)
    assert stream_users_range(cfg) == expected
    users, _ = sample_stream_ud(np.random.default_rng(0), cfg)
    assert expected[0] <= len(users) <= expected[1]
    assert np.all((users >= 0) & (users <= cfg.side_m))
