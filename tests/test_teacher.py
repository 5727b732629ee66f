"""The teacher's labels, the imitation data set and loss, and a tiny general-policy run."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from sb3_mun.config import MUNConfig
from sb3_mun.core.geometry import apply_moves, random_start_positions
from sb3_mun.core.observation import local_windows, position_channels
from sb3_mun.envs.mun_env import MUNParallelEnv
from sb3_mun.imitation.dagger import LabelledStates, multilabel_loss, rollin_episode
from sb3_mun.placements.baselines import best_known_positions
from sb3_mun.placements.teacher import (
    HOVER,
    follow_labels,
    match_targets,
    move_labels,
    teacher_positions,
    teacher_positions_many,
)
from sb3_mun.policies.symmetry import ELEMENTS, action_permutation, transform_grid_points
from sb3_mun.uds import benchmark_pool

M = 11


def test_match_targets_minimises_total_moves():
    pos = np.array([[0, 0], [10, 10]])
    targets = np.array([[9, 10], [1, 0]])  # listed crosswise
    assert match_targets(pos, targets).tolist() == [[1, 0], [9, 10]]
    # brute force on a random case
    rng = np.random.default_rng(0)
    pos, targets = random_start_positions(rng, 4, M), random_start_positions(rng, 4, M)
    got = np.abs(match_targets(pos, targets) - pos).sum()
    best = min(np.abs(targets[list(p)] - pos).sum() for p in itertools.permutations(range(4)))
    assert got == best


def test_move_labels_hand_cases():
    # UAV 0 at its target hovers; UAV 1 must go +x (action 3); UAV 2 must go +y and -x
    pos = np.array([[0, 0], [4, 4], [8, 2]])
    targets = np.array([[0, 0], [6, 4], [7, 5]])
    lab = move_labels(pos, targets, M)
    assert lab[0].tolist() == [False, False, False, False, True]
    assert lab[1].tolist() == [False, False, False, True, False]
    assert lab[2].tolist() == [True, False, True, False, False]


def test_move_labels_never_step_onto_another_uav():
    # UAV 1 needs +x but UAV 0 stands there (at its own target): a detour, +y, -y or -x
    pos = np.array([[5, 5], [4, 5]])
    targets = np.array([[5, 5], [6, 5]])
    lab = move_labels(pos, targets, M)
    assert lab[0, HOVER]
    assert not lab[1, 3]  # +x is occupied
    assert lab[1].tolist() == [True, True, True, False, False]
    # in a corner with the only sideways move blocked too: hover
    pos = np.array([[1, 0], [0, 0], [0, 1]])
    targets = np.array([[1, 0], [2, 0], [0, 1]])
    lab = move_labels(pos, targets, M)
    assert lab[1].tolist() == [False, False, False, False, True]


@settings(max_examples=60, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10**6), n=st.integers(1, 6))
def test_following_the_labels_reaches_the_teachers_placement(seed, n):
    """Random starts and placements reach the placement by the labels' moves. The rule is local
    and can cycle behind a wall of UAVs that hover at their targets (the test below), about 2
    random states in 10,000 on 11 x 11 with 1-6 UAVs; the examples here are fixed
    (derandomized), so the suite does not draw one of those at random."""
    rng = np.random.default_rng(seed)
    start, targets = random_start_positions(rng, n, M), random_start_positions(rng, n, M)
    pos = start
    for _ in range(3 * 2 * M):
        lab = move_labels(pos, targets, M)
        assert lab.any(axis=1).all()
        # a correct move never leaves the area (then it would be void) nor joins another UAV
        pos = apply_moves(pos, follow_labels(pos, lab, rng), M)
        if {tuple(p) for p in pos} == {tuple(t) for t in targets}:
            break
    assert {tuple(p) for p in pos} == {tuple(t) for t in targets}


@pytest.mark.xfail(strict=True, reason="the labels are a local rule: a UAV whose target lies behind UAVs "
                                        "hovering at theirs goes back and forth")
def test_labels_reach_a_target_behind_a_wall_of_hovering_uavs():
    """UAV 5 at (4, 0) is matched to (1, 0); (3, 0) and (4, 1) hold UAVs at their targets, so
    its one labelled move is back to (5, 0), from where the closer move is (4, 0) again. A path
    around the wall exists ((5, 1), (5, 2), (4, 2), (3, 2), (3, 1), (2, 1), ...)."""
    pos = np.array([[0, 3], [5, 10], [2, 2], [3, 0], [4, 1], [4, 0]])
    targets = np.array([[0, 3], [5, 10], [2, 2], [3, 0], [4, 1], [1, 0]])
    rng = np.random.default_rng(0)
    for _ in range(6 * M):
        pos = apply_moves(pos, follow_labels(pos, move_labels(pos, targets, M), rng), M)
    assert {tuple(p) for p in pos} == {tuple(t) for t in targets}


@pytest.mark.parametrize("k", range(len(ELEMENTS)))
def test_labels_are_equivariant_under_the_squares_symmetries(k):
    """The labels of a transformed state are the transformed labels (what the symmetry
    augmentation of the imitation loop relies on)."""
    g = ELEMENTS[k]
    perm = action_permutation(g)
    rng = np.random.default_rng(k)
    for _ in range(20):
        pos, targets = random_start_positions(rng, 4, M), random_start_positions(rng, 4, M)
        lab = move_labels(pos, targets, M)
        lab_g = move_labels(transform_grid_points(pos, M, g), transform_grid_points(targets, M, g), M)
        expected = np.zeros_like(lab)
        expected[:, perm] = lab
        assert np.array_equal(lab_g, expected)


def test_teacher_is_the_exact_optimum_for_three_uavs_and_is_cached(tmp_path):
    from sb3_mun.placements.cache import BaselineCache

    cfg = MUNConfig()
    uds = benchmark_pool("hotspots", 3)
    for u in uds:
        assert np.array_equal(teacher_positions(u, cfg), best_known_positions(u, cfg))
    cache = BaselineCache(tmp_path)
    served: list = []
    first = teacher_positions_many(uds, [2, 3, 4], cfg, cache=cache, served=served)
    assert cache.misses == 3 and len(served) == 3
    again = teacher_positions_many(uds, [2, 3, 4], cfg, cache=cache)
    assert cache.hits == 3
    assert all(np.array_equal(a, b) for a, b in zip(first, again))
    assert [len(p) for p in first] == [2, 3, 4]
    with pytest.raises(ValueError, match="one count per UD"):
        teacher_positions_many(uds, [2], cfg)


def test_labelled_states_rebuild_the_envs_observations():
    cfg = MUNConfig()
    users = benchmark_pool("ring", 1)[0]
    env = MUNParallelEnv(dataclasses.replace(cfg, n_uavs=4))
    obs, _ = env.reset(seed=0, options={"users": users})
    data = LabelledStates(cfg, 1000, max_uavs=4)
    ud = data.add_map(env._obs_map_f32)
    targets = random_start_positions(np.random.default_rng(1), 4, M)
    pos, lab = rollin_episode(targets, env.uav_positions, 5, M, np.random.default_rng(0), 0.3)
    data.add_episode(ud, pos, lab)
    assert len(data) == 6 * 4
    arrays = data._arrays()
    got = data.observations(*arrays[:4])
    want = np.concatenate([position_channels(env._obs_map_f32, p) for p in pos])
    assert np.array_equal(got, want)
    assert np.array_equal(arrays[4], lab.reshape(-1, 5))
    # the start state is the env's own observation
    assert np.array_equal(got[:4], np.stack([obs[a] for a in env.possible_agents]))


@pytest.mark.parametrize("grid_cells", [10, 14])
def test_labelled_states_rebuild_the_envs_local_windows(grid_cells):
    """Under observation="local" the data set holds UDs of several grids at once and rebuilds
    each sample's window as the env builds it."""
    data = LabelledStates(MUNConfig(observation="local"), 10_000, max_uavs=6)
    other = data.add_map(np.ones((16, 16)))  # a UD of another grid in the same data set
    cfg = MUNConfig(grid_cells=grid_cells, n_uavs=5, observation="local")
    env = MUNParallelEnv(cfg)
    obs, _ = env.reset(seed=3, options={"users": benchmark_pool("ring", 1, cfg=cfg)[0]})
    ud = data.add_map(env._obs_map_f32)
    targets = random_start_positions(np.random.default_rng(1), 5, cfg.grid_m)
    pos, lab = rollin_episode(targets, env.uav_positions, 4, cfg.grid_m, np.random.default_rng(0), 0.3)
    data.add_episode(ud, pos, lab)
    data.add_episode(other, pos[:, :2], lab[:, :2])
    arrays = data._arrays()
    got = data.observations(*(a[:5 * 5] for a in arrays[:4]))
    want = np.concatenate([local_windows(env._obs_map_f32, p, cfg.local_radius, cfg.coarse_cells) for p in pos])
    assert got.shape == (25, 6, 21, 21)
    assert np.array_equal(got, want)
    assert np.array_equal(got[:5], np.stack([obs[a] for a in env.possible_agents]))
    restored = LabelledStates(MUNConfig(observation="local"), 10_000, max_uavs=6)
    restored.load_state_dict(data.state_dict())
    assert np.array_equal(restored.observations(*arrays[:4]), data.observations(*arrays[:4]))
    with pytest.raises(ValueError, match="at most 6"):
        data.add_episode(ud, np.zeros((2, 7, 2), dtype=np.int64), np.ones((2, 7, 5), dtype=bool))


def test_grid_states_refuse_a_map_of_another_grid():
    data = LabelledStates(MUNConfig(), 100, max_uavs=2)
    with pytest.raises(ValueError, match="11x11"):
        data.add_map(np.zeros((15, 15)))


def test_labelled_states_keep_the_newest_samples():
    data = LabelledStates(MUNConfig(), max_samples=10, max_uavs=2)
    ud = data.add_map(np.zeros((M, M)))
    for _ in range(3):
        data.add_episode(ud, np.zeros((2, 2, 2), dtype=np.int64), np.ones((2, 2, 5), dtype=bool))
    data.sample(4, np.random.default_rng(0))
    assert len(data) == 10


def test_multilabel_loss_hand_computed():
    q = torch.tensor([[0.0, 0.0, 0.0, 0.0, 0.0], [2.0, 0.0, 0.0, 0.0, 0.0]])
    lab = torch.tensor([[True, True, False, False, False], [True, False, False, False, False]])
    expected = (np.log(5 / 2) + np.log((np.exp(2) + 4) / np.exp(2))) / 2
    assert float(multilabel_loss(q, lab)) == pytest.approx(expected)


def test_a_uds_policy_episode_is_the_same_whichever_uds_fly_beside_it():
    """DAgger's episodes (sb3_mun.imitation.collect): each UD's random moves come from its own
    generator, so the UDs may be shared out in any groups, to any process."""
    from sb3_mun.dqn.dqn import build_dqn
    from sb3_mun.imitation.collect import Flights, fly
    from sb3_mun.policies import arch_kwargs

    cfg = MUNConfig()
    model = build_dqn(cfg, arch_kwargs("cpu"), seed=0)
    model.policy.set_training_mode(False)
    rng = np.random.default_rng(0)
    counts = (2, 3, 2)
    flights = Flights(cfg, tuple(benchmark_pool("uniform", 3)), counts,
                      tuple(random_start_positions(rng, k, cfg.grid_m) for k in counts), indices=(5, 6, 7), seed=1,
                      epsilon=0.3)
    together = fly(model, flights)
    assert [p.shape for p in together] == [(cfg.episode_steps + 1, k, 2) for k in counts]
    for j in range(3):
        assert np.array_equal(fly(model, flights.subset([j]))[0], together[j])
    other = fly(model, dataclasses.replace(flights, seed=2))  # another run's random moves
    assert not all(np.array_equal(a, b) for a, b in zip(together, other))
