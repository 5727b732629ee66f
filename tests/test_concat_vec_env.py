"""One policy across UAV counts: ConcatVecEnv, make_mixed_vec_env and a mixed training run."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from stable_baselines3 import DQN
from stable_baselines3.common.vec_env import VecMonitor

from sb3_mun.config import MUNConfig
from sb3_mun.envs import ConcatVecEnv, make_mixed_vec_env, make_vec_env
from sb3_mun.experiment.callbacks import ConnectivityCallback
from sb3_mun.experiment.manager import TrainConfig, group_settings, train
from sb3_mun.policies import ResNetExtractor
from sb3_mun.uds import make_pool

S1, S3 = MUNConfig.preset("setting1"), MUNConfig.preset("setting3")
TINY = dict(features_extractor_class=ResNetExtractor, normalize_images=False,
            features_extractor_kwargs=dict(channels=4, layers=1, blocks=1, features_dim=16))


def mixed(seed=0, monitor=False):
    return make_mixed_vec_env([(S1, 2, make_pool(S1, 4)), (S3, 1, make_pool(S3, 4))],
                              seed=seed, monitor=monitor)


def test_sub_envs_are_the_parts_in_order():
    venv = mixed()
    assert venv.num_envs == 2 * 3 + 1 * 5
    obs = venv.reset()
    assert obs.shape == (11, 3, 11, 11)
    # the all-positions channel counts each part's own UAVs: 3 per 3-UAV copy, 5 for the 5-UAV one
    assert [obs[i, 2].sum() for i in (0, 3, 6)] == [3, 3, 5]
    # bounds: the union of the parts' boxes (channel 2 of an I-UAV env is bounded by I)
    assert venv.observation_space.high[2].max() == 5 and venv.observation_space.high[0].max() == 1
    venv.close()


def test_steps_match_the_parts_run_alone():
    """Each part steps exactly as it would alone, with its copies seeded after the previous part's."""
    venv = mixed(seed=7)
    alone = [make_vec_env(S1, n_envs=2, seed=7, ud_pool=make_pool(S1, 4), monitor=False),
             make_vec_env(S3, n_envs=1, seed=7 + 2, ud_pool=make_pool(S3, 4), monitor=False)]
    obs = venv.reset()
    np.testing.assert_array_equal(obs, np.concatenate([a.reset() for a in alone]))
    rng = np.random.default_rng(0)
    for _ in range(31):  # past the 30-step limit: automatic resets line up too
        actions = rng.integers(0, 5, venv.num_envs)
        obs, rewards, dones, infos = venv.step(actions)
        parts = [alone[0].step(actions[:6]), alone[1].step(actions[6:])]
        np.testing.assert_array_equal(obs, np.concatenate([p[0] for p in parts]))
        np.testing.assert_array_equal(rewards, np.concatenate([p[1] for p in parts]))
        np.testing.assert_array_equal(dones, np.concatenate([p[2] for p in parts]))
        assert [i.get("served_total") for i in infos] == [i.get("served_total") for p in parts for i in p[3]]
    for v in [venv, *alone]:
        v.close()


def test_seed_numbers_copies_across_parts():
    venv = mixed()
    seeds = venv.seed(100)
    assert seeds == [100] * 3 + [101] * 3 + [102] * 5  # copy c of the whole gets 100 + c
    venv.close()


def test_attributes_by_global_index():
    venv = mixed()
    assert venv.get_attr("render_mode") == [None] * 11
    assert venv.get_attr("render_mode", [0, 8]) == [None, None]
    with pytest.raises(IndexError, match="11"):
        venv.get_attr("render_mode", [11])
    venv.close()


def test_bad_parts_are_refused():
    small = MUNConfig(grid_cells=5, heatmap_n=51)
    with pytest.raises(ValueError, match=r"observation_space.shape=\(3, 6, 6\)"):
        make_mixed_vec_env([(S1, 1, None), (small, 1, None)], seed=0)
    with pytest.raises(ValueError, match="venvs is empty"):
        ConcatVecEnv([])
    with pytest.raises(ValueError, match="parts is empty"):
        make_mixed_vec_env([], seed=0)
    with pytest.raises(ValueError, match="n_envs=0"):
        make_mixed_vec_env([(S1, 0, None)], seed=0)


def test_dqn_learns_on_a_mixed_env_and_monitor_counts_episodes():
    venv = VecMonitor(mixed())
    model = DQN("CnnPolicy", venv, policy_kwargs=TINY, buffer_size=500, learning_starts=50,
                batch_size=8, train_freq=1, seed=0, verbose=0)
    model.learn(11 * 31)
    assert model.num_timesteps == 11 * 31
    assert len(model.ep_info_buffer) == 11  # every UAV of every copy finished one episode
    venv.close()


def test_connectivity_callback_per_copy_counts_are_checked():
    venv = mixed()
    cb = ConnectivityCallback([3, 3, 4])  # covers 10 sub-envs, the env has 11
    model = DQN("CnnPolicy", venv, policy_kwargs=TINY, buffer_size=100, learning_starts=50, seed=0)
    with pytest.raises(ValueError, match="covers 10 sub-envs"):
        model.learn(20, callback=cb)
    venv.close()


def test_group_settings():
    assert group_settings(["setting1", "setting2"]) == [["setting1", "setting2"]]
    assert group_settings(["setting1", "setting3", "setting2"]) == [["setting1", "setting2"], ["setting3"]]
    with pytest.raises(ValueError, match="settings is empty"):
        group_settings([])


def test_train_across_uav_counts(tmp_path):
    result = train(TrainConfig(["setting1", "setting3"], total_timesteps=16 * 60, n_envs=2, seed=0,
                   run_dir=tmp_path / "mixed", eval_freq=16 * 30, save_freq=10**6, n_eval_uds=2,
                   progress_bar=False, verbose=0, device="cpu",
                   overrides={"learning_starts": 100, "buffer_size": 2000, "batch_size": 16}))
    content = yaml.safe_load((tmp_path / "mixed" / "config.yaml").read_text())
    assert [p["n_uavs"] for p in content["parts"]] == [3, 5]
    assert [p["settings"] for p in content["parts"]] == [["setting1"], ["setting3"]]
    # the evaluation pool holds both UAV counts' test UDs (2 each): K-means' mean over all four
    last = result.evaluations[-1]
    assert last["timesteps"] == result.timesteps
    assert 0 < last["kmeans"] <= (60 + 60 + 100 + 100) / 4
    assert (tmp_path / "mixed" / "best_model.zip").exists()
