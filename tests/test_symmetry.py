"""The square's symmetries: group laws, exact equivariance of mun_v0, and the augmenting buffer."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces
from hypothesis import given, settings
from hypothesis import strategies as st

from sb3_mun.config import MUNConfig
from sb3_mun.core.geometry import apply_moves
from sb3_mun.dqn.buffers import SymmetricNStepReplayBuffer
from sb3_mun.envs import mun_v0
from sb3_mun.policies.symmetry import (
    ELEMENTS,
    action_permutation,
    gather_indices,
    transform_array,
    transform_grid_points,
    transform_points,
)
from sb3_mun.uds import paper_pool

M = 11


def test_eight_distinct_elements_identity_first():
    assert len(set(ELEMENTS)) == 8 and ELEMENTS[0] == (False, False, False)
    a = np.arange(M * M).reshape(M, M)
    images = {transform_array(a, e).tobytes() for e in ELEMENTS}
    assert len(images) == 8  # the eight act differently on the grid


def test_hand_cases():
    # transpose: (x, y) -> (y, x); flip_x: x -> 10 - x; flip_y: y -> 10 - y
    p = np.array([[1, 2]])
    assert transform_grid_points(p, M, (True, False, False)).tolist() == [[2, 1]]
    assert transform_grid_points(p, M, (False, True, False)).tolist() == [[9, 2]]
    assert transform_grid_points(p, M, (False, False, True)).tolist() == [[1, 8]]
    assert transform_grid_points(p, M, (True, True, True)).tolist() == [[8, 9]]
    # moves: 0 +y, 1 -y, 2 -x, 3 +x, 4 hover
    assert action_permutation((False, False, False)).tolist() == [0, 1, 2, 3, 4]
    assert action_permutation((True, False, False)).tolist() == [3, 2, 1, 0, 4]   # +y <-> +x
    assert action_permutation((False, True, False)).tolist() == [0, 1, 3, 2, 4]   # -x <-> +x
    assert action_permutation((False, False, True)).tolist() == [1, 0, 2, 3, 4]   # +y <-> -y
    assert transform_points(np.array([[100.0, 300.0]]), 1000.0, (True, True, False)).tolist() == [[700.0, 100.0]]


@given(st.integers(0, 7), st.lists(st.tuples(st.integers(0, M - 1), st.integers(0, M - 1)),
                                   min_size=1, max_size=6), st.data())
@settings(max_examples=100, deadline=None)
def test_moves_commute_with_symmetries(k, points, data):
    """g(move(p, a)) == move(g(p), perm_g(a)), walls included."""
    e = ELEMENTS[k]
    pos = np.array(points, dtype=np.int64)
    acts = np.array(data.draw(st.lists(st.integers(0, 4), min_size=len(points), max_size=len(points))))
    lhs = transform_grid_points(apply_moves(pos, acts, M), M, e)
    rhs = apply_moves(transform_grid_points(pos, M, e), action_permutation(e)[acts], M)
    np.testing.assert_array_equal(lhs, rhs)


def test_array_and_point_actions_agree():
    """A one-hot at p, transformed as an array, is the one-hot at g(p); gather == transform."""
    idx = gather_indices(M)
    rng = np.random.default_rng(0)
    for k, e in enumerate(ELEMENTS):
        p = rng.integers(0, M, size=(1, 2))
        onehot = np.zeros((M, M))
        onehot[p[0, 0], p[0, 1]] = 1
        q = transform_grid_points(p, M, e)[0]
        assert transform_array(onehot, e)[q[0], q[1]] == 1
        a = rng.random((3, M, M))
        np.testing.assert_array_equal(a.reshape(3, -1)[:, idx[k]].reshape(3, M, M), transform_array(a, e))


@pytest.mark.parametrize("setting", ["setting1", "setting3"])
@pytest.mark.parametrize("reward_mode", ["heatmap", "non_hm"])
def test_env_is_equivariant(setting, reward_mode):
    """Transformed users, positions and moves give transformed observations, same rewards."""
    import dataclasses
    cfg = dataclasses.replace(MUNConfig.preset(setting), reward_mode=reward_mode)
    users = paper_pool([setting], "test", 2, seed=0)[1]
    rng = np.random.default_rng(1)
    start = rng.integers(0, cfg.grid_m, size=(cfg.n_uavs, 2)).astype(np.int64)
    side = cfg.grid_cells * cfg.cell_m
    for e in ELEMENTS[1:]:
        a_env, b_env = mun_v0.parallel_env(cfg=cfg), mun_v0.parallel_env(cfg=cfg)
        obs_a, _ = a_env.reset(seed=0, options={"users": users, "uav_positions": start})
        obs_b, _ = b_env.reset(seed=0, options={"users": transform_points(users, side, e),
                                                "uav_positions": transform_grid_points(start, cfg.grid_m, e)})
        perm = action_permutation(e)
        for _ in range(8):
            for agent in a_env.possible_agents:
                np.testing.assert_allclose(obs_b[agent], transform_array(obs_a[agent], e), atol=1e-5)
            acts = rng.integers(0, 5, size=cfg.n_uavs)
            obs_a, rew_a, _, _, inf_a = a_env.step({a: int(x) for a, x in zip(a_env.possible_agents, acts)})
            obs_b, rew_b, _, _, inf_b = b_env.step({a: int(perm[x]) for a, x in zip(b_env.possible_agents, acts)})
            for agent in a_env.possible_agents:
                assert rew_b[agent] == pytest.approx(rew_a[agent], abs=1e-6)
                assert inf_b[agent]["served"] == inf_a[agent]["served"]
                assert inf_b[agent]["served_total"] == inf_a[agent]["served_total"]


def _buffer(n_steps: int = 1) -> SymmetricNStepReplayBuffer:
    obs_space = spaces.Box(0.0, 1.0, (3, M, M), dtype=np.float32)
    return SymmetricNStepReplayBuffer(64, obs_space, spaces.Discrete(5), device="cpu", n_envs=2,
                                      n_steps=n_steps, gamma=0.9)


def test_buffer_samples_are_transformed_stored_transitions():
    """Each sample is a stored transition under one element; all eight show up; rewards kept."""
    buf = _buffer()
    rng = np.random.default_rng(0)
    stored = []
    for t in range(40):
        obs = rng.random((2, 3, M, M)).astype(np.float32)
        nxt = rng.random((2, 3, M, M)).astype(np.float32)
        act = rng.integers(0, 5, size=(2, 1))
        rew = rng.random(2).astype(np.float32)
        buf.add(obs, nxt, act, rew, np.zeros(2), [{}, {}])
        stored += [(obs[i], nxt[i], int(act[i, 0]), float(rew[i])) for i in range(2)]
    np.random.seed(0)
    s = buf.sample(256)
    seen = set()
    for o, n, a, r in zip(s.observations.numpy(), s.next_observations.numpy(),
                          s.actions.numpy()[:, 0], s.rewards.numpy()[:, 0]):
        match = None
        for so, sn, sa, sr in stored:
            if sr != pytest.approx(r):
                continue
            for k, e in enumerate(ELEMENTS):
                if np.array_equal(transform_array(so, e), o):
                    match = (k, e, sn, sa)
        assert match is not None, "a sample is no stored transition under any symmetry"
        k, e, sn, sa = match
        np.testing.assert_array_equal(transform_array(sn, e), n)  # same element on next obs
        assert a == action_permutation(e)[sa]
        seen.add(k)
    assert seen == set(range(8))


def test_buffer_keeps_nstep_returns():
    """Rewards and discounts are SB3's n-step ones (invariant under the symmetry)."""
    from stable_baselines3.common.buffers import NStepReplayBuffer
    obs_space = spaces.Box(0.0, 1.0, (3, M, M), dtype=np.float32)
    plain = NStepReplayBuffer(64, obs_space, spaces.Discrete(5), device="cpu", n_envs=2, n_steps=3, gamma=0.9)
    sym = _buffer(n_steps=3)
    rng = np.random.default_rng(2)
    for t in range(30):
        args = (rng.random((2, 3, M, M)).astype(np.float32), rng.random((2, 3, M, M)).astype(np.float32),
                rng.integers(0, 5, size=(2, 1)), rng.random(2).astype(np.float32),
                np.array([t % 7 == 6] * 2, dtype=np.float32), [{}, {}])
        plain.add(*args)
        sym.add(*args)
    inds = np.arange(25)
    np.random.seed(3)
    a = plain._get_samples(inds)
    np.random.seed(3)
    b = sym._get_samples(inds)
    torch.testing.assert_close(a.rewards, b.rewards)
    torch.testing.assert_close(a.discounts, b.discounts)
    torch.testing.assert_close(a.dones, b.dones)


def test_buffer_rejects_other_spaces():
    with pytest.raises(ValueError, match="observation shape"):
        SymmetricNStepReplayBuffer(8, spaces.Box(0.0, 1.0, (3, 4, 5)), spaces.Discrete(5), device="cpu")
    with pytest.raises(ValueError, match="Discrete"):
        SymmetricNStepReplayBuffer(8, spaces.Box(0.0, 1.0, (3, M, M)), spaces.Discrete(4), device="cpu")


@pytest.fixture(scope="module")
def tiny_dqn():
    from stable_baselines3 import DQN

    from sb3_mun.envs import make_vec_env
    from sb3_mun.policies import ResNetExtractor
    venv = make_vec_env(MUNConfig.preset("setting1"), n_envs=1, seed=0)
    model = DQN("CnnPolicy", venv, buffer_size=100, learning_starts=10**9, seed=0, device="cpu",
                policy_kwargs=dict(features_extractor_class=ResNetExtractor, normalize_images=False,
                                   features_extractor_kwargs=dict(channels=4, layers=1, blocks=1,
                                                                  features_dim=16)))
    yield model
    venv.close()


def test_symmetrized_q_values_are_exactly_equivariant(tiny_dqn):
    """Q_sym(g s, perm_g a) == Q_sym(s, a); Q_sym is the mean of the eight frames' Q-values."""
    from sb3_mun.policies.symmetry import SymmetrizedPolicy
    pol = SymmetrizedPolicy(tiny_dqn)
    rng = np.random.default_rng(0)
    obs = rng.random((4, 3, M, M)).astype(np.float32)
    q = pol.q_values(obs).numpy()
    tiny_dqn.policy.set_training_mode(False)
    manual = np.zeros_like(q)
    with torch.no_grad():
        for e in ELEMENTS:
            qe = tiny_dqn.q_net(torch.as_tensor(transform_array(obs, e))).numpy()
            manual += qe[:, action_permutation(e)] / 8
    np.testing.assert_allclose(q, manual, rtol=1e-5, atol=1e-6)
    plain = tiny_dqn.q_net(torch.as_tensor(obs)).detach().numpy()
    assert not np.allclose(plain, q, atol=1e-4)  # an untrained net is not symmetric itself
    for e in ELEMENTS:
        qg = pol.q_values(transform_array(obs, e)).numpy()
        np.testing.assert_allclose(qg[:, action_permutation(e)], q, rtol=1e-5, atol=1e-6)


def test_symmetrized_policy_predict(tiny_dqn):
    from sb3_mun.evaluation.rollout import rollout
    from sb3_mun.policies.symmetry import SymmetrizedPolicy
    pol = SymmetrizedPolicy(tiny_dqn)
    obs = np.random.default_rng(1).random((5, 3, M, M)).astype(np.float32)
    acts, state = pol.predict(obs)
    assert state is None and acts.shape == (5,) and set(acts.tolist()) <= set(range(5))
    np.testing.assert_array_equal(acts, pol.q_values(obs).argmax(1).numpy())
    assert pol.predict(obs[0])[0] == acts[0]
    with pytest.raises(ValueError, match="deterministic=False"):
        pol.predict(obs, deterministic=False)
    cfg = MUNConfig.preset("setting1")
    ep = rollout(pol, cfg, paper_pool(["setting1"], "test", 1)[0])
    assert ep.positions.shape == (cfg.episode_steps + 1, 3, 2)
    assert ((ep.positions >= 0) & (ep.positions < M)).all()
