"""ResNetExtractor: shapes, the paper's 37 conv layers, reuse in other SB3 algorithms and envs,
and BatchNorm train/eval handling inside DQN."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env

from sb3_mun.policies import ARCH_PRESETS, ResNetExtractor, arch_kwargs


class GridWorld(gym.Env):
    """An unrelated grid env: 4 channels of a 6x8 map, 3 actions, reward for action 1."""

    def __init__(self) -> None:
        self.observation_space = gym.spaces.Box(0.0, 1.0, (4, 6, 8), np.float32)
        self.action_space = gym.spaces.Discrete(3)
        self._t = 0

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self._t = 0
        return self.observation_space.sample(), {}

    def step(self, action):
        self._t += 1
        return self.observation_space.sample(), float(action == 1), False, self._t >= 20, {}


def n_convs(module: torch.nn.Module) -> int:
    return sum(isinstance(m, torch.nn.Conv2d) for m in module.modules())


def test_paper_defaults_have_37_conv_layers():
    space = gym.spaces.Box(0, 1, (3, 11, 11), np.float32)
    ext = ResNetExtractor(space)
    assert n_convs(ext) == 1 + 3 * 6 * 2 == 37
    assert ext.features_dim == 256
    convs = [m for m in ext.modules() if isinstance(m, torch.nn.Conv2d)]
    assert all(c.stride == (1, 1) for c in convs)
    assert convs[0].in_channels == 3 and all(c.out_channels == 64 for c in convs)
    assert n_convs(ResNetExtractor(space, **arch_kwargs("paper"))) == 37


@pytest.mark.parametrize("shape", [(3, 11, 11), (2, 1, 1), (5, 7, 4), (1, 1, 9)])
def test_any_small_grid_keeps_its_resolution(shape):
    space = gym.spaces.Box(0, 1, shape, np.float32)
    ext = ResNetExtractor(space, channels=8, layers=2, blocks=1, features_dim=16)
    out = ext(torch.rand(4, *shape))
    assert out.shape == (4, 16)
    # no stride: the flattened size is channels * H * W
    assert ext.linear[0].in_features == 8 * shape[1] * shape[2]


def test_head_channels_shrink_the_linear_layer():
    space = gym.spaces.Box(0, 1, (3, 11, 11), np.float32)
    ext = ResNetExtractor(space, **arch_kwargs("cpu"))
    assert ext.linear[0].in_features == ARCH_PRESETS["cpu"]["head_channels"] * 121
    assert n_convs(ext) == 1 + 2 * 2 + 1


@pytest.mark.parametrize("kwargs", [dict(channels=0), dict(layers=-1), dict(features_dim=0),
                                    dict(head_channels=0)])
def test_bad_arguments_raise(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        ResNetExtractor(gym.spaces.Box(0, 1, (3, 11, 11), np.float32), **kwargs)


def test_non_image_space_raises():
    with pytest.raises(ValueError, match="channel-first Box"):
        ResNetExtractor(gym.spaces.Box(0, 1, (10,), np.float32))
    with pytest.raises(ValueError, match="unknown architecture"):
        arch_kwargs("huge")


SMALL = dict(features_extractor_class=ResNetExtractor,
             features_extractor_kwargs=dict(channels=8, layers=1, blocks=1, features_dim=32),
             normalize_images=False)


def test_reuse_in_dqn_on_another_env():
    env = sb3_make_vec_env(GridWorld, n_envs=2, seed=0)
    model = DQN("CnnPolicy", env, policy_kwargs=SMALL, buffer_size=500, learning_starts=50,
                batch_size=16, seed=0)
    model.learn(200)
    assert isinstance(model.q_net.features_extractor, ResNetExtractor)
    action, _ = model.predict(env.reset(), deterministic=True)
    assert action.shape == (2,)


def test_reuse_in_ppo_on_another_env():
    env = sb3_make_vec_env(GridWorld, n_envs=2, seed=0)
    model = PPO("CnnPolicy", env, policy_kwargs=SMALL, n_steps=32, batch_size=16, n_epochs=1, seed=0)
    model.learn(64)
    assert isinstance(model.policy.features_extractor, ResNetExtractor)


def test_reuse_in_qrdqn():
    sb3_contrib = pytest.importorskip("sb3_contrib")
    env = sb3_make_vec_env(GridWorld, n_envs=1, seed=0)
    model = sb3_contrib.QRDQN("CnnPolicy", env, policy_kwargs=SMALL, buffer_size=200,
                              learning_starts=20, batch_size=8, seed=0)
    model.learn(60)
    assert isinstance(model.quantile_net.features_extractor, ResNetExtractor)


def test_batchnorm_modes_inside_dqn():
    env = sb3_make_vec_env(GridWorld, n_envs=2, seed=0)
    model = DQN("CnnPolicy", env, policy_kwargs=SMALL, buffer_size=500, learning_starts=40,
                batch_size=16, train_freq=1, target_update_interval=2, tau=1.0, seed=0)
    before = {k: v.clone() for k, v in model.q_net.state_dict().items() if "running_mean" in k}
    model.learn(200)
    # gradient updates ran in train mode: running statistics moved
    after = {k: v for k, v in model.q_net.state_dict().items() if "running_mean" in k}
    assert any(not torch.equal(before[k], after[k]) for k in before)
    # the target network is never put in train mode
    assert not model.q_net_target.training
    assert all(not m.training for m in model.q_net_target.modules())
    # the hard target update (tau=1) copied the BatchNorm running statistics too
    model.train(gradient_steps=1, batch_size=16)
    model._on_step()  # interval 2 // n_envs 2 = every call: copy now
    for (k, a), (_, b) in zip(model.q_net.state_dict().items(), model.q_net_target.state_dict().items()):
        if k.endswith("num_batches_tracked"):  # not copied by SB3; unused with momentum=0.1
            continue
        assert torch.equal(a, b), k
    # action selection uses eval mode: an action does not depend on the rest of the batch
    obs = np.stack([env.observation_space.sample() for _ in range(8)])
    batch_actions, _ = model.predict(obs, deterministic=True)
    single = [model.predict(obs[i:i + 1], deterministic=True)[0][0] for i in range(8)]
    np.testing.assert_array_equal(batch_actions, single)
    assert not model.q_net.training


def test_reuse_in_a2c_on_another_env():
    from stable_baselines3 import A2C

    env = sb3_make_vec_env(GridWorld, n_envs=2, seed=0)
    model = A2C("CnnPolicy", env, policy_kwargs=SMALL, n_steps=8, seed=0)
    model.learn(32)
    assert isinstance(model.policy.features_extractor, ResNetExtractor)


# --------------------------------------------------------------------------- pre-wired policies
@pytest.mark.parametrize("shape", [(3, 11, 11), (4, 6, 8), (5, 7, 4), (1, 1, 9), (2, 1, 1), (8, 84, 84),
                                   (4, 8, 8), (16, 11, 11)])
def test_channel_first_shapes_are_accepted(shape):
    ResNetExtractor(gym.spaces.Box(0, 1, shape, np.float32), channels=4, layers=0, blocks=0, features_dim=8)


@pytest.mark.parametrize("shape", [(84, 84, 3), (11, 11, 3), (64, 64, 1), (96, 96, 4)])
def test_channel_last_shapes_raise_and_say_transpose(shape):
    with pytest.raises(ValueError, match=r"looks channel-last .*VecTransposeImage") as info:
        ResNetExtractor(gym.spaces.Box(0, 1, shape, np.float32))
    h, w, c = shape
    assert f"transpose it to {(c, h, w)}" in str(info.value)


def test_prewired_policies_default_to_the_cpu_preset():
    from sb3_mun.policies import ResNetActorCriticPolicy, ResNetDQNPolicy

    env = sb3_make_vec_env(GridWorld, n_envs=2, seed=0)
    dqn = DQN(ResNetDQNPolicy, env, buffer_size=300, learning_starts=40, batch_size=8, seed=0)
    dqn.learn(100)
    ppo = PPO(ResNetActorCriticPolicy, env, n_steps=16, batch_size=16, n_epochs=1, seed=0)
    ppo.learn(32)
    cpu = ARCH_PRESETS["cpu"]
    for policy, extractor in ((dqn.policy, dqn.q_net.features_extractor), (ppo.policy, ppo.policy.features_extractor)):
        assert isinstance(extractor, ResNetExtractor) and not policy.normalize_images
        assert extractor.linear[0].in_features == cpu["head_channels"] * 6 * 8
        assert n_convs(extractor) == 1 + cpu["layers"] * cpu["blocks"] * 2 + 1
    # features_extractor_kwargs refine the preset; another extractor class is left alone
    small = DQN(ResNetDQNPolicy, env, policy_kwargs=dict(features_extractor_kwargs=dict(channels=4)),
                buffer_size=100, seed=0)
    ext = small.q_net.features_extractor
    assert ext.cnn[0].out_channels == 4 and ext.linear[0].in_features == cpu["head_channels"] * 6 * 8
    from stable_baselines3.common.torch_layers import FlattenExtractor

    flat = PPO(ResNetActorCriticPolicy, env, policy_kwargs=dict(features_extractor_class=FlattenExtractor),
               n_steps=16, batch_size=16, seed=0)
    assert isinstance(flat.policy.features_extractor, FlattenExtractor)


def test_prewired_policy_survives_save_and_load(tmp_path):
    from sb3_mun.policies import ResNetDQNPolicy

    env = sb3_make_vec_env(GridWorld, n_envs=1, seed=0)
    model = DQN(ResNetDQNPolicy, env, buffer_size=100, seed=0)
    model.save(tmp_path / "m.zip")
    loaded = DQN.load(tmp_path / "m.zip")
    assert loaded.policy_class is ResNetDQNPolicy
    obs = np.stack([env.observation_space.sample() for _ in range(4)])
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0],
                                  loaded.predict(obs, deterministic=True)[0])


def test_rl_zoo3_resolves_the_policy_path():
    """rl-baselines3-zoo imports a policy given as a dotted path (``-params policy:"'...'"``)
    with ``rl_zoo3.utils.get_class_by_name``."""
    utils = pytest.importorskip("rl_zoo3.utils")
    from sb3_mun.policies import ResNetActorCriticPolicy, ResNetDQNPolicy

    assert utils.get_class_by_name("sb3_mun.policies.ResNetDQNPolicy") is ResNetDQNPolicy
    assert utils.get_class_by_name("sb3_mun.policies.ResNetActorCriticPolicy") is ResNetActorCriticPolicy
    env = sb3_make_vec_env(GridWorld, n_envs=1, seed=0)
    model = utils.ALGOS["dqn"](utils.get_class_by_name("sb3_mun.policies.ResNetDQNPolicy"), env,
                               buffer_size=100, learning_starts=20, batch_size=8, seed=0)
    model.learn(40)
    assert isinstance(model.q_net.features_extractor, ResNetExtractor)
