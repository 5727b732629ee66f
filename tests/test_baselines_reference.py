"""The component-local placement searches of sb3_mun.placements.baselines return exactly what
the full-association reference of sb3_mun.placements.full_search returns."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sb3_mun.config import MUNConfig
from sb3_mun.placements.baselines import search
from sb3_mun.placements.baselines import best_known_search, greedy_positions
from sb3_mun.placements.full_search import (
    reference_best_known_search,
    reference_greedy_positions,
    reference_hill_climb,
)


def make_cfg(grid_cells: int, n_uavs: int, n_rb: int, rb_model: str = "full_load") -> MUNConfig:
    return MUNConfig(grid_cells=grid_cells, n_uavs=n_uavs, n_rb=n_rb, rb_model=rb_model,
                     heatmap_n=10 * grid_cells + 1)


def make_users(cfg: MUNConfig, seed: int, n_cluster: int, n_uniform: int, n_on_grid: int) -> np.ndarray:
    """A crowded hot spot (RBs bind), uniform users, users exactly on intersections and their
    mirror images (SINR ties)."""
    rng = np.random.default_rng(seed)
    side = cfg.side_m
    hot = np.clip(rng.normal(rng.uniform(0, side, 2), 60.0, (n_cluster, 2)), 0, side)
    uniform = rng.uniform(0, side, (n_uniform, 2))
    on_grid = cfg.cell_m * rng.integers(0, cfg.grid_cells + 1, (n_on_grid, 2)).astype(float)
    mirror = side - on_grid[: n_on_grid // 2]
    return np.concatenate([hot, uniform, on_grid, mirror])


cases = st.tuples(st.sampled_from([5, 10, 15]),      # grid cells: 6x6, 11x11, 16x16
                  st.integers(1, 10),                 # UAVs
                  st.sampled_from([3, 5, 20]),        # RBs per UAV
                  st.integers(0, 2**16),              # UD seed
                  st.integers(0, 80), st.integers(0, 60), st.integers(0, 12))


@settings(max_examples=40)
@given(cases)
def test_greedy_equals_the_reference(case):
    grid_cells, n_uavs, n_rb, seed, n_cluster, n_uniform, n_on_grid = case
    cfg = make_cfg(grid_cells, n_uavs, n_rb)
    users = make_users(cfg, seed, n_cluster, n_uniform, max(n_on_grid, 1))
    assert np.array_equal(greedy_positions(users, cfg), reference_greedy_positions(users, cfg))


@settings(max_examples=25)
@given(cases)
def test_hill_climb_equals_the_reference(case):
    grid_cells, n_uavs, n_rb, seed, n_cluster, n_uniform, n_on_grid = case
    cfg = make_cfg(grid_cells, min(n_uavs, 8), n_rb)
    users = make_users(cfg, seed, n_cluster, n_uniform, max(n_on_grid, 1))
    prob = search._Problem(users, cfg, 0)
    start = np.random.default_rng(seed).choice(prob.n_points, size=cfg.n_uavs, replace=False)
    saved, search.LOCAL_CLIMB_MIN_PAIRS = search.LOCAL_CLIMB_MIN_PAIRS, 0  # component rounds
    try:
        val, cur, _, finished = prob.hill_climb(start)
    finally:
        search.LOCAL_CLIMB_MIN_PAIRS = saved
    ref_val, ref_cur, _ = reference_hill_climb(users, cfg, start)
    assert finished
    assert val == ref_val and np.array_equal(cur, ref_cur)
    assert val == prob.score(cur)


def assert_same_search(users, cfg, **kwargs):
    new = best_known_search(users, cfg, budget_s=math.inf, **kwargs)
    ref = reference_best_known_search(users, cfg, budget_s=math.inf, **kwargs)
    assert np.array_equal(new.positions, ref["positions"])
    assert (new.served, new.method, new.optimal, new.upper_bound, new.restarts) == \
        (ref["served"], ref["method"], ref["optimal"], ref["upper_bound"], ref["restarts"])


@pytest.mark.parametrize("grid_cells,n_uavs,n_rb,seed", [
    (5, 4, 3, 0), (10, 3, 5, 1), (10, 6, 3, 2), (10, 9, 20, 3), (15, 5, 3, 4), (15, 10, 5, 5),
])
def test_best_known_local_equals_the_reference(grid_cells, n_uavs, n_rb, seed, monkeypatch):
    monkeypatch.setattr(search, "LOCAL_CLIMB_MIN_PAIRS", 0)
    cfg = make_cfg(grid_cells, n_uavs, n_rb)
    users = make_users(cfg, seed, 60, 40, 8)
    assert_same_search(users, cfg, method="local", max_restarts=4, seed=seed)


def test_best_known_with_starts_and_exhaustive_equal_the_reference(monkeypatch):
    monkeypatch.setattr(search, "LOCAL_CLIMB_MIN_PAIRS", 0)
    cfg = make_cfg(10, 4, 3)
    users = make_users(cfg, 7, 50, 30, 6)
    starts = [np.array([[1, 1], [2, 2], [8, 8], [5, 5]]), np.array([[0, 0], [0, 0], [1, 1], [2, 2]])]
    assert_same_search(users, cfg, method="local", max_restarts=5, starts=starts)
    cfg2 = make_cfg(5, 2, 3)
    assert_same_search(make_users(cfg2, 8, 30, 10, 4), cfg2, method="exhaustive")


@pytest.mark.parametrize("grid_cells,n_uavs", [(5, 3), (10, 4)])
def test_random_rb_model_equals_the_reference(grid_cells, n_uavs):
    cfg = make_cfg(grid_cells, n_uavs, 3, rb_model="random")
    users = make_users(cfg, 11, 40, 20, 4)
    assert np.array_equal(greedy_positions(users, cfg, seed=2), reference_greedy_positions(users, cfg, seed=2))
    assert_same_search(users, cfg, method="local", max_restarts=2, seed=2)


def test_paper_settings_equal_the_reference():
    from sb3_mun.uds import make_pool
    for name in ("setting3", "general"):
        cfg = MUNConfig.preset(name)
        users = make_pool(cfg, 1, seed=0, split="test")[0]
        assert_same_search(users, cfg, max_restarts=3)
    cfg = MUNConfig.preset("setting1")
    users = make_pool(cfg, 1, seed=0, split="test")[0]
    assert np.array_equal(greedy_positions(users, cfg), reference_greedy_positions(users, cfg))


def test_a_cut_first_descent_ends_the_search_uncounted(monkeypatch):
    monkeypatch.setattr(search, "LOCAL_CLIMB_MIN_PAIRS", 0)
    cfg = make_cfg(15, 6, 20)
    users = make_users(cfg, 1, 30, 150, 8)  # the greedy placement is not a local optimum here
    r = best_known_search(users, cfg, method="local", descent_budget_s=1e-9)
    assert r.restarts == 0 and not r.optimal
    assert r.served > search.placement_served(users, greedy_positions(users, cfg), cfg)
    assert r.served == search.placement_served(users, r.positions, cfg)
    with pytest.raises(ValueError, match="descent_budget_s"):
        best_known_search(users, cfg, descent_budget_s=0)
