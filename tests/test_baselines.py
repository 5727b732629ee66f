"""Greedy, random and best-known placements (sb3_mun.placements.baselines)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from sb3_mun.config import MUNConfig
from sb3_mun.core.association import served_count
from sb3_mun.core.geometry import grid_to_xy
from sb3_mun.placements.baselines import (
    MAX_EXHAUSTIVE,
    best_known_positions,
    best_known_search,
    greedy_positions,
    kmeans_positions,
    n_placements,
    placement_served,
    random_positions,
)
from sb3_mun.uds import make_pool


def tiny_cfg(grid_cells: int = 4, n_uavs: int = 3, cell_m: float = 100.0, n_rb: int = 4,
             rb_model: str = "full_load") -> MUNConfig:
    """A small grid (few placements) with few RBs, so capacity and interference both bind."""
    return MUNConfig(grid_cells=grid_cells, cell_m=cell_m, n_uavs=n_uavs, n_rb=n_rb,
                     rb_model=rb_model, heatmap_n=10 * grid_cells + 1, hotspot_sizes=(10, 8), n_scattered=8,
                     hotspot_margin_m=min(150.0, grid_cells * cell_m / 2))


def tiny_users(cfg: MUNConfig, seed: int) -> np.ndarray:
    """Two tight clusters plus scattered users inside the area."""
    rng = np.random.default_rng(seed)
    side = cfg.side_m
    parts = [np.clip(rng.uniform(0.2, 0.8, 2) * side + rng.normal(0, 0.08 * side, (n, 2)), 0, side)
             for n in cfg.hotspot_sizes]
    parts.append(rng.uniform(0, side, (cfg.n_scattered, 2)))
    return np.concatenate(parts)


def brute_force(users: np.ndarray, cfg: MUNConfig, seed: int = 0) -> int:
    """Best served count over every placement on distinct intersections (itertools)."""
    m = cfg.grid_m
    points = [(x, y) for x in range(m) for y in range(m)]  # ascending flat index x * M + y
    best = -1
    for combo in itertools.combinations(points, cfg.n_uavs):
        pos = np.array(combo, dtype=np.int64)
        best = max(best, served_count(users, grid_to_xy(pos, cfg), cfg, np.random.default_rng(seed)))
    return best


def check_positions(pos: np.ndarray, cfg: MUNConfig) -> None:
    assert pos.shape == (cfg.n_uavs, 2)
    assert pos.dtype == np.int64
    assert np.all((pos >= 0) & (pos <= cfg.grid_cells))
    assert len({tuple(p) for p in pos}) == cfg.n_uavs, "intersections must be distinct"


# --------------------------------------------------------------------------- exhaustive
@pytest.mark.parametrize("grid_cells,n_uavs,cell_m,rb_model,seed", [
    (4, 2, 100.0, "full_load", 0),
    (4, 3, 100.0, "full_load", 1),
    (4, 3, 100.0, "full_load", 2),
    (4, 3, 150.0, "full_load", 3),
    (3, 4, 150.0, "full_load", 4),
    (4, 3, 100.0, "random", 5),
    (3, 2, 150.0, "random", 6),
])
def test_exhaustive_equals_brute_force(grid_cells, n_uavs, cell_m, rb_model, seed):
    cfg = tiny_cfg(grid_cells, n_uavs, cell_m, rb_model=rb_model)
    users = tiny_users(cfg, seed)
    result = best_known_search(users, cfg, method="exhaustive")
    assert result.method == "exhaustive" and result.optimal
    assert result.served == brute_force(users, cfg)
    check_positions(result.positions, cfg)
    # the returned positions score what the search says (same scoring as served_count)
    assert placement_served(users, result.positions, cfg) == result.served
    assert result.served <= result.upper_bound


def test_auto_picks_exhaustive_for_three_uavs_on_the_paper_grid():
    cfg = MUNConfig.preset("setting1")
    assert n_placements(cfg) == math.comb(121, 3) <= MAX_EXHAUSTIVE
    assert n_placements(MUNConfig.preset("setting3")) > MAX_EXHAUSTIVE
    users = make_pool(cfg, 1, seed=0, split="test")[0]
    result = best_known_search(users, cfg)
    assert result.method == "exhaustive" and result.optimal


# --------------------------------------------------------------------------- local search
@pytest.mark.parametrize("name", ["setting1", "setting2"])
def test_local_search_reaches_the_exhaustive_optimum_with_three_uavs(name):
    # documented tolerance: within 1 user of the optimum; on these UDs it finds it exactly
    cfg = MUNConfig.preset(name)
    exact = 0
    for users in make_pool(cfg, 6, seed=0, split="test"):
        opt = best_known_search(users, cfg, method="exhaustive").served
        local = best_known_search(users, cfg, method="local", max_restarts=20)
        assert local.method == "local"
        assert opt - 1 <= local.served <= opt
        exact += local.served == opt
    assert exact >= 5


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_local_search_on_a_small_grid_matches_exhaustive(seed):
    cfg = tiny_cfg(grid_cells=5, n_uavs=4, cell_m=120.0, n_rb=5)
    users = tiny_users(cfg, 10 + seed)
    opt = best_known_search(users, cfg, method="exhaustive").served
    local = best_known_search(users, cfg, method="local", max_restarts=20)
    assert opt - 1 <= local.served <= opt
    assert placement_served(users, local.positions, cfg) == local.served


def test_local_search_is_deterministic_for_a_seed():
    cfg = MUNConfig.preset("setting3")
    users = make_pool(cfg, 1, seed=0, split="test")[0]
    a = best_known_search(users, cfg, seed=3, max_restarts=6, budget_s=60.0)
    b = best_known_search(users, cfg, seed=3, max_restarts=6, budget_s=60.0)
    assert a.method == "local"
    assert np.array_equal(a.positions, b.positions) and a.served == b.served
    assert a.restarts == b.restarts and a.n_scored == b.n_scored
    check_positions(a.positions, cfg)


# --------------------------------------------------------------------------- ordering of baselines
@pytest.mark.parametrize("name", ["setting1", "setting2", "setting3"])
def test_best_known_beats_kmeans_and_greedy_on_every_ud(name):
    cfg = MUNConfig.preset(name)
    for users in make_pool(cfg, 3, seed=0, split="test"):
        best = best_known_search(users, cfg, max_restarts=10)
        km = placement_served(users, kmeans_positions(users, cfg), cfg)
        gr = placement_served(users, greedy_positions(users, cfg), cfg)
        rnd = placement_served(users, random_positions(users, cfg, seed=0), cfg)
        assert best.served >= km and best.served >= gr and best.served >= rnd
        assert best.served <= best.upper_bound


def test_starts_are_matched_or_beaten_and_checked():
    cfg = MUNConfig.preset("setting3")
    users = make_pool(cfg, 1, seed=0, split="train")[0]
    km = kmeans_positions(users, cfg)
    r = best_known_search(users, cfg, max_restarts=3, starts=[km])
    assert r.served >= placement_served(users, km, cfg)
    # a placement that repeats an intersection is outside the search space: skipped
    dup = np.repeat(km[:1], cfg.n_uavs, axis=0)
    assert best_known_search(users, cfg, max_restarts=2, starts=[dup]).method == "local"
    with pytest.raises(ValueError, match="starts"):
        best_known_search(users, cfg, starts=[km[:2]])
    with pytest.raises(ValueError, match="starts"):
        best_known_search(users, cfg, starts=[km + 100])
    cfg1 = MUNConfig.preset("setting1")
    users1 = make_pool(cfg1, 1, seed=0, split="train")[0]
    plain = best_known_search(users1, cfg1)
    seeded = best_known_search(users1, cfg1, starts=[kmeans_positions(users1, cfg1)])
    assert seeded.served == plain.served and seeded.optimal


def test_best_known_positions_returns_the_search_result():
    cfg = MUNConfig.preset("setting1")
    users = make_pool(cfg, 1, seed=0, split="train")[0]
    pos = best_known_positions(users, cfg)
    check_positions(pos, cfg)
    assert np.array_equal(pos, best_known_positions(users, cfg))
    assert placement_served(users, pos, cfg) == best_known_search(users, cfg).served
    flat = pos[:, 0] * cfg.grid_m + pos[:, 1]
    assert np.all(np.diff(flat) > 0), "ascending flat index"


# --------------------------------------------------------------------------- greedy / random
def greedy_reference(users: np.ndarray, cfg: MUNConfig) -> np.ndarray:
    m = cfg.grid_m
    chosen: list = []
    for _ in range(cfg.n_uavs):
        best, best_p = -1, None
        for x in range(m):
            for y in range(m):
                if (x, y) in chosen:
                    continue
                pos = np.array(chosen + [(x, y)], dtype=np.int64)
                v = served_count(users, grid_to_xy(pos, cfg), cfg, np.random.default_rng(0))
                if v > best:
                    best, best_p = v, (x, y)
        chosen.append(best_p)
    return np.array(chosen, dtype=np.int64)


@pytest.mark.parametrize("seed", [0, 1])
def test_greedy_matches_a_reference_implementation(seed):
    cfg = tiny_cfg(grid_cells=4, n_uavs=3)
    users = tiny_users(cfg, 20 + seed)
    pos = greedy_positions(users, cfg)
    check_positions(pos, cfg)
    assert np.array_equal(pos, greedy_reference(users, cfg))


def test_greedy_and_random_are_deterministic():
    cfg = MUNConfig.preset("setting2")
    users = make_pool(cfg, 1, seed=0, split="test")[0]
    assert np.array_equal(greedy_positions(users, cfg), greedy_positions(users, cfg))
    a, b = random_positions(users, cfg, seed=7), random_positions(users, cfg, seed=7)
    check_positions(a, cfg)
    assert np.array_equal(a, b)
    draws = {tuple(random_positions(users, cfg, seed=s).ravel()) for s in range(5)}
    assert len(draws) > 1


# --------------------------------------------------------------------------- errors
def test_bad_arguments_raise_value_errors_naming_them():
    cfg = MUNConfig.preset("setting1")
    users = make_pool(cfg, 1, seed=0)[0]
    with pytest.raises(ValueError, match="method"):
        best_known_search(users, cfg, method="annealing")
    with pytest.raises(ValueError, match="budget_s"):
        best_known_search(users, cfg, budget_s=0)
    with pytest.raises(ValueError, match="max_restarts"):
        best_known_search(users, cfg, max_restarts=0)
    with pytest.raises(ValueError, match="seed"):
        random_positions(users, cfg, seed=-1)
    crowded = MUNConfig(grid_cells=1, n_uavs=5, heatmap_n=11, hotspot_sizes=(3,), n_scattered=0,
                        hotspot_margin_m=50.0)
    with pytest.raises(ValueError, match="n_uavs"):
        greedy_positions(np.full((3, 2), 50.0), crowded)
    with pytest.raises(ValueError, match="outside"):
        best_known_positions(np.array([[-1.0, 5.0]]), cfg)
