"""Best response (sb3_mun.placements.best_response): the definition, by a literal reference;
its invariants; hand-computed cases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sb3_mun import MUNConfig
from sb3_mun.core.geometry import MOVES, grid_to_xy, random_start_positions
from sb3_mun.placements.baselines import placement_served
from sb3_mun.placements.best_response import (
    STAY,
    BestResponseRefiner,
    best_response_positions,
    best_response_search,
    hearing_range,
    moves_toward,
)
from sb3_mun.uds import benchmark_pool


def _covered(users: np.ndarray, xy: np.ndarray, cfg: MUNConfig) -> np.ndarray:
    """(U,) bool: users within the coverage radius of intersection ``xy`` (m)."""
    return ((users - xy) ** 2).sum(axis=1) <= cfg.coverage_radius_m ** 2


def _literal_sweep(users: np.ndarray, cfg: MUNConfig, pos: np.ndarray, seed: int = 0):
    """One sweep by the definition: every candidate scored by a full association
    (placement_served) and the tie counts recomputed from scratch."""
    pos = pos.copy()
    m = cfg.grid_m
    for i in range(len(pos)):
        others = np.delete(pos, i, axis=0)
        other_cover = np.zeros(len(users), dtype=np.int64)
        for q in others:
            other_cover += _covered(users, grid_to_xy(q, cfg), cfg)

        def unique(p):
            return int((_covered(users, grid_to_xy(p, cfg), cfg) & (other_cover == 0)).sum())

        best = (placement_served(users, pos, cfg, seed), unique(pos[i]), 1, -STAY)  # staying wins ties
        best_pos = pos[i].copy()
        for a in range(4):
            p = pos[i] + MOVES[a]
            if not (0 <= p[0] < m and 0 <= p[1] < m) or any((p == q).all() for q in others):
                continue
            trial = pos.copy()
            trial[i] = p
            key = (placement_served(users, trial, cfg, seed), unique(p), 0, -a)
            if key > best:
                best, best_pos = key, p
        pos[i] = best_pos
    return pos


def _pool(n_uavs: int, grid_cells: int = 10, family: str = "hotspots", n: int = 2, users=(60, 140)):
    cfg = MUNConfig(grid_cells=grid_cells, n_uavs=n_uavs)
    return cfg, benchmark_pool(family, n, split="val", cfg=cfg, users_range=users, min_users=n_uavs)


@settings(max_examples=12)
@given(seed=st.integers(0, 10_000), n_uavs=st.integers(1, 6),
       family=st.sampled_from(["hotspots", "uniform", "campus_blocks", "ring"]))
def test_a_sweep_is_the_definition(seed, n_uavs, family):
    """Component-local scoring and incremental coverage counts give the literal sweep."""
    cfg, uds = _pool(n_uavs, family=family, n=1)
    users = uds[0]
    start = random_start_positions(np.random.default_rng(seed), n_uavs, cfg.grid_m)
    refiner = BestResponseRefiner(users, cfg)
    pos = start
    for _ in range(3):
        new, served, _ = refiner.sweep(pos)
        expected = _literal_sweep(users, cfg, pos)
        assert np.array_equal(new, expected)
        assert served == placement_served(users, new, cfg)
        pos = new


@settings(max_examples=15)
@given(seed=st.integers(0, 10_000), n_uavs=st.integers(1, 8), reach=st.sampled_from([1, 2, 3]),
       family=st.sampled_from(["hotspots", "uniform", "spiral"]))
def test_it_never_lowers_the_served_users_and_stops(seed, n_uavs, reach, family):
    cfg, uds = _pool(n_uavs, family=family, n=1)
    users = uds[0]
    start = random_start_positions(np.random.default_rng(seed), n_uavs, cfg.grid_m)
    res = best_response_search(users, cfg, start, reach=reach)
    assert res.converged
    assert np.all(np.diff(res.served_by_sweep) >= 0)
    assert res.served == placement_served(users, res.positions, cfg)
    for before, after, served in zip(res.positions_by_sweep[:-1], res.positions_by_sweep[1:], res.served_by_sweep[1:]):
        assert served == placement_served(users, after, cfg)
        assert np.abs(after - before).max() <= reach  # within reach along each axis
        if reach == 1:
            assert np.abs(after - before).sum(axis=1).max() <= 1  # one move per UAV
    # the paper's constraints: inside the area, distinct intersections (never onto another UAV)
    assert res.positions.min() >= 0 and res.positions.max() < cfg.grid_m
    assert len({tuple(p) for p in res.positions}) == n_uavs
    # a fixed point: one more sweep moves nobody
    again, served, n_moved = BestResponseRefiner(users, cfg, reach=reach).sweep(res.positions)
    assert n_moved == 0 and np.array_equal(again, res.positions) and served == res.served


@pytest.mark.parametrize("grid_cells,n_uavs,family", [(10, 6, "hotspots"), (20, 12, "campus_blocks"),
                                                      (20, 12, "uniform")])
def test_incremental_and_full_association_give_the_same_result(grid_cells, n_uavs, family):
    cfg, uds = _pool(n_uavs, grid_cells, family, n=2, users=(300, 500))
    for k, users in enumerate(uds):
        start = random_start_positions(np.random.default_rng(k), n_uavs, cfg.grid_m)
        for reach in (1, 2):
            a = best_response_search(users, cfg, start, reach=reach)
            b = best_response_search(users, cfg, start, reach=reach, incremental=False)
            assert np.array_equal(a.positions_by_sweep, b.positions_by_sweep)
            assert np.array_equal(a.served_by_sweep, b.served_by_sweep)


def test_random_rb_mode_scores_with_the_seeded_draw():
    cfg = MUNConfig(n_uavs=4, rb_model="random")
    users = benchmark_pool("hotspots", 1, split="val", cfg=cfg)[0]
    start = random_start_positions(np.random.default_rng(3), 4, cfg.grid_m)
    res = best_response_search(users, cfg, start, seed=5)
    assert res.converged and np.all(np.diff(res.served_by_sweep) >= 0)
    assert res.served == placement_served(users, res.positions, cfg, seed=5)


def test_a_uav_moves_toward_its_users():
    """Hand case: one UAV at (2, 5) = (200, 500) m; 20 users 250-255 m east of it, beyond its
    202 m radius; one move east, 150-155 m from them, covers them (20 RBs, one each)."""
    cfg = MUNConfig(n_uavs=1)
    users = np.tile([[450.0, 500.0]], (20, 1)) + np.linspace(0, 5, 20)[:, None] * [1, 0]
    res = best_response_search(users, cfg, np.array([[2, 5]]))
    assert res.served_by_sweep[0] == 0
    assert res.positions_by_sweep[1].tolist() == [[3, 5]] and res.served_by_sweep[1] == 20
    assert res.converged and res.positions.tolist() == [[3, 5]]


def test_ties_go_to_the_most_users_no_other_uav_covers_then_to_staying():
    """Hand case: 2 RBs, each user needs one. At (5, 5) the UAV covers the 2 users below it;
    one move north, (5, 6), it covers them and 2 more 160 m away: still 2 served (the RB
    budget), a tie broken north (4 covered users against 2). From there (5, 7) covers the
    same 4: a tie on both counts, so it stays."""
    cfg = MUNConfig(n_uavs=1, n_rb=2)
    users = np.array([[500.0, 500.0], [501.0, 500.0], [500.0, 760.0], [501.0, 760.0]])
    refiner = BestResponseRefiner(users, cfg)
    assert refiner.served(np.array([[5, 5]])) == 2 == refiner.served(np.array([[5, 6]]))
    res = best_response_search(users, cfg, np.array([[5, 5]]))
    assert res.positions_by_sweep.tolist() == [[[5, 5]], [[5, 6]]]
    assert res.served_by_sweep.tolist() == [2, 2] and res.converged
    # nothing to gain anywhere: it stays
    new, served, moved = BestResponseRefiner(users[:2], cfg).sweep(np.array([[5, 5]]))
    assert moved == 0 and new.tolist() == [[5, 5]] and served == 2


def test_it_never_moves_onto_another_uav_or_off_the_area():
    cfg = MUNConfig(n_uavs=2)
    users = np.tile([[0.0, 0.0]], (5, 1))
    # UAV 1 is on the users' corner; UAV 0 next to it would gain nothing by moving onto it
    res = best_response_search(users, cfg, np.array([[1, 0], [0, 0]]))
    for pos in res.positions_by_sweep:
        assert len({tuple(p) for p in pos}) == 2
        assert pos.min() >= 0 and pos.max() < cfg.grid_m


def test_moves_toward():
    pos = np.array([[2, 2], [2, 2], [2, 2], [2, 2], [2, 2]])
    targets = np.array([[2, 4], [2, 0], [0, 2], [5, 1], [2, 2]])
    assert moves_toward(pos, targets).tolist() == [0, 1, 2, 3, STAY]


def test_bad_input():
    cfg = MUNConfig(n_uavs=2)
    users = np.array([[100.0, 100.0], [200.0, 300.0]])
    with pytest.raises(ValueError, match="start_positions"):
        best_response_search(users, cfg, np.array([[0, 0], [11, 0]]))
    with pytest.raises(ValueError, match="reach"):
        BestResponseRefiner(users, cfg, reach=0)
    with pytest.raises(ValueError, match="max_sweeps"):
        best_response_search(users, cfg, np.array([[0, 0], [1, 0]]), max_sweeps=-1)
    assert best_response_positions(users, cfg, np.array([[0, 0], [1, 0]])).shape == (2, 2)


@settings(max_examples=10)
@given(seed=st.integers(0, 10_000), n_uavs=st.integers(2, 8), reach=st.sampled_from([1, 2, 3]),
       shortlist=st.sampled_from([None, 0, 2]))
def test_scoring_by_what_a_uav_hears_of_keeps_the_rules(seed, n_uavs, reach, shortlist):
    """Scored by the UAVs within the hearing range and their users: the same constraints, and
    the served users it reports are the network's. (It need not stop: a move that raises what
    one UAV hears of may lower the network's served users, so there is no potential.)"""
    cfg, uds = _pool(n_uavs, family="hotspots", n=1)
    users = uds[0]
    start = random_start_positions(np.random.default_rng(seed), n_uavs, cfg.grid_m)
    res = best_response_search(users, cfg, start, reach=reach, range_cells=hearing_range(cfg, reach),
                               shortlist=shortlist, max_sweeps=20)
    for before, after, served in zip(res.positions_by_sweep[:-1], res.positions_by_sweep[1:], res.served_by_sweep[1:]):
        assert served == placement_served(users, after, cfg)
        assert np.abs(after - before).max() <= reach
        assert len({tuple(p) for p in after}) == n_uavs
        assert after.min() >= 0 and after.max() < cfg.grid_m


@pytest.mark.parametrize("reach", [1, 3])
def test_a_lone_uav_hears_all_there_is(reach):
    """One UAV: what it hears of is the whole network, so both scorings agree."""
    cfg, uds = _pool(1, family="campus_blocks", n=3)
    for k, users in enumerate(uds):
        start = random_start_positions(np.random.default_rng(k), 1, cfg.grid_m)
        exact = best_response_search(users, cfg, start, reach=reach)
        heard = best_response_search(users, cfg, start, reach=reach, range_cells=hearing_range(cfg, reach))
        assert np.array_equal(exact.positions_by_sweep, heard.positions_by_sweep)


def test_hearing_range():
    cfg = MUNConfig()  # 202 m radius, 100 m cells: ceil(4.04) = 5 cells
    assert hearing_range(cfg, 1) == 6 and hearing_range(cfg, 3) == 8
    with pytest.raises(ValueError, match="range_cells"):
        BestResponseRefiner(np.array([[1.0, 1.0]]), MUNConfig(n_uavs=1), reach=3, range_cells=2)
    with pytest.raises(ValueError, match="shortlist"):
        BestResponseRefiner(np.array([[1.0, 1.0]]), MUNConfig(n_uavs=1), shortlist=2)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000), n_uavs=st.integers(2, 8), reach=st.sampled_from([2, 3]),
       shortlist=st.sampled_from([0, 2]))
def test_rotating_every_far_candidate_in_is_the_unshortlisted_sweep(seed, n_uavs, reach, shortlist):
    """A shortlist plus ``rotate`` at least the candidates left scores every candidate: the
    same sweep as no shortlist (ties to the lower candidate number, whatever the order)."""
    cfg, uds = _pool(n_uavs, family="hotspots", n=1)
    users = uds[0]
    start = random_start_positions(np.random.default_rng(seed), n_uavs, cfg.grid_m)
    span = hearing_range(cfg, reach)
    every = BestResponseRefiner(users, cfg, reach=reach, range_cells=span)
    rotated = BestResponseRefiner(users, cfg, reach=reach, range_cells=span, shortlist=shortlist,
                                  rotate=(2 * reach + 1) ** 2)
    pos = start
    for offset in range(4):
        want = every.sweep(pos)
        got = rotated.sweep(pos, offset=offset)
        assert np.array_equal(want[0], got[0]) and want[1:] == got[1:]
        pos = want[0]


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000), n_uavs=st.integers(2, 6), rotate=st.integers(1, 6))
def test_rotated_candidates_cover_every_candidate_over_a_turn(seed, n_uavs, rotate):
    """From a fixed placement, sweeps at offsets 0..m-1 (m * rotate >= the candidates left
    after the shortlist) together score every candidate: a UAV that one candidate of the
    unshortlisted sweep would move takes some move in one of them, and none moves anywhere the
    unshortlisted sweep would not rank at least as high (its served users then are at most)."""
    reach, shortlist = 2, 1
    cfg, uds = _pool(n_uavs, family="hotspots", n=1)
    users = uds[0]
    start = random_start_positions(np.random.default_rng(seed), n_uavs, cfg.grid_m)
    span = hearing_range(cfg, reach)
    rotated = BestResponseRefiner(users, cfg, reach=reach, range_cells=span, shortlist=shortlist, rotate=rotate)
    every = BestResponseRefiner(users, cfg, reach=reach, range_cells=span)
    turn = -(-((2 * reach + 1) ** 2 - 5 - shortlist) // rotate)
    moved_any = [rotated.sweep(start, offset=o)[2] > 0 for o in range(turn)]
    assert any(moved_any) == (every.sweep(start)[2] > 0)


def test_rotate_needs_a_shortlist():
    users = np.array([[1.0, 1.0]])
    cfg = MUNConfig(n_uavs=1)
    with pytest.raises(ValueError, match="rotate=4"):
        BestResponseRefiner(users, cfg, reach=3, range_cells=hearing_range(cfg, 3), rotate=4)
    with pytest.raises(ValueError, match="rotate=-1"):
        BestResponseRefiner(users, cfg, reach=3, range_cells=hearing_range(cfg, 3), shortlist=2, rotate=-1)
    assert BestResponseRefiner(users, cfg, reach=3, range_cells=hearing_range(cfg, 3), shortlist=2).sweep(
        np.array([[0, 0]]), score=False)[1] is None
