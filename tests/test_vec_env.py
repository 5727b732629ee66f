"""The parameter-shared SB3 vec env: agent count, truncation bootstrapping, seeding, copies.

Several tests pin SuperSuit 3.11 behaviour our wrapper works around; if one of those
"stock" tests starts failing after an upgrade, SuperSuit fixed the quirk and the matching
fix in ``sb3_mun/envs/vec_env.py`` can go.
"""

from __future__ import annotations

import numpy as np
import pytest
import supersuit as ss
from stable_baselines3 import DQN

from sb3_mun.config import MUNConfig
from sb3_mun.envs import MUNParallelEnv, make_vec_env
from sb3_mun.policies import ResNetExtractor
from sb3_mun.uds import make_pool

TINY = dict(features_extractor_class=ResNetExtractor, normalize_images=False,
            features_extractor_kwargs=dict(channels=4, layers=1, blocks=1, features_dim=16))


def stock_sb3_vec_env(cfg, n_envs):
    return ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(MUNParallelEnv(cfg)), n_envs,
                                 base_class="stable_baselines3")


def run_episode(venv, n_actions=4):
    for _ in range(MUNConfig().episode_steps):
        obs, rewards, dones, infos = venv.step(np.full(venv.num_envs, n_actions))
    return obs, rewards, dones, infos


@pytest.mark.parametrize("setting,n_envs", [("setting1", 2), ("setting3", 1)])
def test_one_sub_env_per_uav(setting, n_envs):
    cfg = MUNConfig.preset(setting)
    venv = make_vec_env(cfg, n_envs=n_envs, seed=0)
    obs = venv.reset()
    assert venv.num_envs == n_envs * cfg.n_uavs
    assert obs.shape == (n_envs * cfg.n_uavs, 3, cfg.grid_m, cfg.grid_m)
    # sub-env c * I + i is UAV i of copy c: its own-position channel differs, the map not
    for c in range(n_envs):
        block = obs[c * cfg.n_uavs:(c + 1) * cfg.n_uavs]
        assert all(np.array_equal(block[0, 0], b[0]) for b in block)
        assert all(block[i, 1].sum() == 1 for i in range(cfg.n_uavs))
    venv.close()


def test_truncation_is_flagged_for_bootstrapping():
    venv = make_vec_env(MUNConfig(), n_envs=2, seed=1)
    venv.reset()
    for t in range(MUNConfig().episode_steps - 1):
        _, _, dones, infos = venv.step(np.full(venv.num_envs, 4))
        assert not dones.any()
        assert not any("TimeLimit.truncated" in i for i in infos)
    _, _, dones, infos = venv.step(np.full(venv.num_envs, 4))
    assert dones.all()
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == (3, 11, 11)
        assert "episode" in info and info["episode"]["l"] == 30  # VecMonitor, per UAV
    venv.close()


def test_stock_supersuit_drops_truncation():
    venv = stock_sb3_vec_env(MUNConfig(), 1)
    venv.reset()
    _, _, dones, infos = run_episode(venv)
    assert dones.all()
    assert not any(i.get("TimeLimit.truncated", False) for i in infos)


def test_dqn_replay_buffer_bootstraps_on_truncation():
    venv = make_vec_env(MUNConfig(), n_envs=1, seed=2)
    model = DQN("CnnPolicy", venv, policy_kwargs=TINY, buffer_size=1000, learning_starts=10**6, seed=0)
    model.learn(3 * 30 * 2)  # two episodes of 3 UAVs
    rb = model.replay_buffer
    n = rb.pos
    assert n == 2 * 30
    dones, timeouts = rb.dones[:n], rb.timeouts[:n]
    assert dones.sum() == 2 * 3 and np.array_equal(dones, timeouts)
    # what DQN's TD target uses: done * (1 - timeout) == 0 everywhere -> always bootstrap
    assert (dones * (1 - timeouts)).sum() == 0


def test_dqn_seed_works_and_stock_wrapper_crashes():
    venv = make_vec_env(MUNConfig(), n_envs=1, seed=0)
    DQN("CnnPolicy", venv, policy_kwargs=TINY, buffer_size=100, seed=0)  # no exception
    with pytest.raises(Exception):
        DQN("CnnPolicy", stock_sb3_vec_env(MUNConfig(), 1), policy_kwargs=TINY, buffer_size=100, seed=0)


@pytest.mark.parametrize("num_cpus", [0, 2])
def test_copies_play_distinct_uds(num_cpus):
    cfg = MUNConfig()
    venv = make_vec_env(cfg, n_envs=4, seed=5, num_cpus=num_cpus)
    obs = venv.reset()
    maps = [obs[c * cfg.n_uavs, 0] for c in range(4)]
    for a in range(4):
        for b in range(a + 1, 4):
            assert not np.array_equal(maps[a], maps[b]), (a, b)
    assert len(venv.venv.reset_infos) == venv.num_envs  # one per sub-env, any backend
    # and they stay distinct after the automatic reset
    obs, _, _, _ = run_episode(venv)
    maps = [obs[c * cfg.n_uavs, 0] for c in range(4)]
    assert len({m.tobytes() for m in maps}) == 4
    venv.close()


def test_stock_supersuit_multiprocess_seeds_overlap():
    """SuperSuit seeds process p with seed + p and its k-th copy with seed + p + k."""
    cfg = MUNConfig()
    venv = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(MUNParallelEnv(cfg)), 4,
                                 num_cpus=2, base_class="gymnasium")
    obs, infos = venv.reset(seed=5)
    maps = [obs[c * cfg.n_uavs, 0].tobytes() for c in range(4)]
    assert len(set(maps)) < 4  # copy 1 (process 0) and copy 2 (process 1) both get seed 6
    assert len(infos) != venv.num_envs  # reset infos come back one per process
    venv.close()


def test_same_seed_same_streams_and_multiprocess_matches_single():
    cfg = MUNConfig()
    a = make_vec_env(cfg, n_envs=2, seed=9)
    b = make_vec_env(cfg, n_envs=2, seed=9, num_cpus=2)
    np.testing.assert_array_equal(a.reset(), b.reset())
    rng = np.random.default_rng(0)
    for _ in range(40):
        act = rng.integers(0, 5, a.num_envs)
        oa, ra, da, _ = a.step(act)
        ob, rb, db, _ = b.step(act)
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_allclose(ra, rb)
    a.close()
    b.close()


def test_pool_and_reward_scale():
    cfg = MUNConfig()
    pool = make_pool(cfg, 3, seed=0)
    plain = make_vec_env(cfg, n_envs=1, seed=3, ud_pool=pool)
    scaled = make_vec_env(cfg, n_envs=1, seed=3, ud_pool=pool, reward_scale=0.5)
    plain.reset()
    scaled.reset()
    act = np.array([0, 1, 2])
    _, r1, _, _ = plain.step(act)
    _, r2, _, infos = scaled.step(act)
    np.testing.assert_allclose(r2, 0.5 * r1, rtol=1e-6)
    assert infos[0]["ud_index"] in (0, 1, 2)
    plain.close()
    scaled.close()


@pytest.mark.parametrize("kwargs,field", [(dict(n_envs=0), "n_envs"), (dict(num_cpus=-1), "num_cpus"),
                                          (dict(reward_scale=0.0), "reward_scale")])
def test_bad_arguments(kwargs, field):
    with pytest.raises(ValueError, match=field):
        make_vec_env(MUNConfig(), **kwargs)


def test_final_step_infos_survive_the_automatic_reset():
    """SuperSuit merges the reset's infos over the last step's: ``final`` keeps the latter."""
    cfg = MUNConfig()
    pool = make_pool(cfg, 4, seed=1)
    venv = make_vec_env(cfg, n_envs=1, seed=11, ud_pool=pool)
    twin = MUNParallelEnv(cfg, ud_pool=pool)
    venv.reset()
    twin.reset(seed=11)  # copy 0 is seeded seed + 0
    rng = np.random.default_rng(3)
    for _ in range(cfg.episode_steps):
        act = rng.integers(0, 5, cfg.n_uavs)
        _, _, dones, infos = venv.step(act)
        _, _, _, _, twin_infos = twin.step({a: int(act[i]) for i, a in enumerate(twin.possible_agents)})
    assert dones.all()
    final = infos[0]["final"]
    assert final["served_total"] == twin_infos["uav_0"]["served_total"]
    assert final["ud_index"] == twin.ud_index
    assert [infos[i]["final"]["served"] for i in range(3)] == [twin_infos[a]["served"] for a in twin.possible_agents]
    venv.close()
