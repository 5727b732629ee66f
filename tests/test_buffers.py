"""CompactNStepReplayBuffer: float16 storage of observations, float32 samples, exact save/load,
and a resumed model that updates exactly like the one that saved the buffer."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces

from sb3_mun.dqn.buffers import CompactNStepReplayBuffer, SymmetricNStepReplayBuffer

M = 11


def _fill(buf, n: int, rng: np.random.Generator, scale: float = 1.0):
    stored = []
    for _ in range(n):
        obs = (scale * rng.random((buf.n_envs, 3, M, M))).astype(np.float32)
        nxt = (scale * rng.random((buf.n_envs, 3, M, M))).astype(np.float32)
        buf.add(obs, nxt, rng.integers(0, 5, (buf.n_envs, 1)), rng.random(buf.n_envs).astype(np.float32),
                np.zeros(buf.n_envs, dtype=np.float32), [{} for _ in range(buf.n_envs)])
        stored.append(obs)
    return np.stack(stored)


def _buffer(cls=CompactNStepReplayBuffer, **kw):
    return cls(40, spaces.Box(0.0, 1.0, (3, M, M), np.float32), spaces.Discrete(5), device="cpu",
               n_envs=2, n_steps=2, gamma=0.9, **kw)


def test_float16_storage_float32_samples():
    buf = _buffer()
    assert buf.observations.dtype == np.float16 and buf.next_observations.dtype == np.float16
    # half of SB3's float32 storage
    assert buf.observations.nbytes == 20 * 2 * 3 * M * M * 2
    stored = _fill(buf, 20, np.random.default_rng(0))
    np.testing.assert_array_equal(buf.observations, stored.astype(np.float16))
    np.random.seed(0)
    batch = buf.sample(16)
    assert batch.observations.dtype == torch.float32 and batch.next_observations.dtype == torch.float32
    # every sampled observation is one of the stored ones, as float16 rounded it
    flat = buf.observations.reshape(-1, 3, M, M).astype(np.float32)
    for obs in batch.observations.numpy():
        assert (flat == obs).all(axis=(1, 2, 3)).any()
    # the map in [0, 1] to within float16's relative precision; integers exactly
    assert np.abs(buf.observations.astype(np.float32) - stored).max() <= 2.0 ** -11
    ints = np.arange(0, 2049, dtype=np.float32)
    assert np.array_equal(ints.astype(np.float16).astype(np.float32), ints)


def test_float32_storage_is_sb3s():
    buf = _buffer(obs_dtype="float32")
    stored = _fill(buf, 5, np.random.default_rng(1))
    assert buf.observations.dtype == np.float32
    np.testing.assert_array_equal(buf.observations[:5], stored)


def test_symmetric_buffer_takes_the_storage_dtype():
    assert _buffer(SymmetricNStepReplayBuffer).observations.dtype == np.float32
    buf = _buffer(SymmetricNStepReplayBuffer, obs_dtype="float16")
    _fill(buf, 10, np.random.default_rng(2))
    assert buf.observations.dtype == np.float16
    assert buf.sample(8).observations.dtype == torch.float32


def test_bad_dtype_and_out_of_range_values_raise():
    with pytest.raises(ValueError, match="obs_dtype='float64'"):
        _buffer(obs_dtype="float64")
    with pytest.raises(ValueError, match="not floats"):
        CompactNStepReplayBuffer(10, spaces.Box(0, 255, (3, M, M), np.uint8), spaces.Discrete(5), device="cpu")
    buf = _buffer()
    with pytest.raises(ValueError, match="does not fit the float16"):
        _fill(buf, 1, np.random.default_rng(3), scale=1e6)
    assert buf.pos == 0  # nothing stored


class Grid(gym.Env):
    """(3, 11, 11) observations in [0, 1] as mun_v0's, 5 actions."""

    def __init__(self) -> None:
        self.observation_space = spaces.Box(0.0, 1.0, (3, M, M), np.float32)
        self.action_space = spaces.Discrete(5)
        self._t = 0

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self._t = 0
        return self.observation_space.sample(), {}

    def step(self, action):
        self._t += 1
        return self.observation_space.sample(), float(action == 1), False, self._t >= 10, {}


def test_saved_buffer_resumes_the_same_updates(tmp_path):
    """A checkpoint (model + buffer) reloaded holds exactly the buffer in memory, and one more
    gradient step from it gives exactly the weights the saving model gets."""
    from stable_baselines3 import DQN
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import configure

    from sb3_mun.policies import ResNetDQNPolicy

    env = make_vec_env(Grid, n_envs=2, seed=0)
    kw = dict(buffer_size=200, learning_starts=20, batch_size=8, seed=0, device="cpu",
              replay_buffer_class=CompactNStepReplayBuffer, replay_buffer_kwargs={"n_steps": 2, "gamma": 0.9},
              policy_kwargs=dict(features_extractor_kwargs=dict(channels=4, blocks=1, head_channels=2)))
    model = DQN(ResNetDQNPolicy, env, **kw)
    model.learn(60)
    model.save(tmp_path / "model.zip")
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    resumed = DQN.load(tmp_path / "model.zip", env=env, device="cpu")
    resumed.load_replay_buffer(tmp_path / "buffer.pkl")
    resumed.set_logger(configure(None, []))
    a, b = model.replay_buffer, resumed.replay_buffer
    assert type(b) is CompactNStepReplayBuffer and b.observations.dtype == np.float16
    np.testing.assert_array_equal(a.observations, b.observations)
    np.testing.assert_array_equal(a.next_observations, b.next_observations)
    assert (a.pos, a.full) == (b.pos, b.full)
    for m in (model, resumed):
        np.random.seed(7)
        torch.manual_seed(7)
        m.train(gradient_steps=1, batch_size=8)
    sa, sb = model.q_net.state_dict(), resumed.q_net.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
