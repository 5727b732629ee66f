"""The PettingZoo environment: API, observations, actions, episodes, rewards, rendering."""

from __future__ import annotations

import math
import warnings

import gymnasium
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pettingzoo.test import parallel_api_test, parallel_seed_test

from sb3_mun.config import MUNConfig
from sb3_mun.core.association import associate
from sb3_mun.core.heatmap import density_map, user_counts
from sb3_mun.envs import MUNParallelEnv, mun_v0
from sb3_mun.uds import make_pool

API_CFGS = {
    "setting1": MUNConfig.preset("setting1"),
    "setting3": MUNConfig.preset("setting3"),
    "non_hm": MUNConfig.preset("setting1", reward_mode="non_hm"),
    "random_rb": MUNConfig.preset("setting2", rb_model="random"),
}


@pytest.fixture(autouse=True)
def _quiet_gym_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        yield


def _users_fixed():
    g = np.random.default_rng(42)
    return np.concatenate([
        np.clip(g.normal([250.0, 250.0], 40.0, (40, 2)), 0, 1000),
        np.clip(g.normal([700.0, 650.0], 60.0, (45, 2)), 0, 1000),
        g.uniform(0, 1000, (15, 2)),
    ])


def _reset(env, positions, users=None, seed=0):
    users = _users_fixed() if users is None else users
    return env.reset(seed=seed, options={"users": users,
                                         "uav_positions": np.array(positions, dtype=np.int64)})


# ----------------------------------------------------------------------------- PettingZoo tests
@pytest.mark.parametrize("name", sorted(API_CFGS))
def test_parallel_api(name):
    env = mun_v0.parallel_env(cfg=API_CFGS[name])
    parallel_api_test(env, num_cycles=100)


@pytest.mark.parametrize("name", sorted(API_CFGS))
def test_parallel_seed(name):
    parallel_seed_test(lambda: mun_v0.parallel_env(cfg=API_CFGS[name]), num_cycles=100)


def test_factory_and_spaces():
    env = mun_v0.parallel_env(cfg=MUNConfig.preset("setting3"))
    assert isinstance(env, MUNParallelEnv)
    assert env.possible_agents == [f"uav_{i}" for i in range(5)]
    for a in env.possible_agents:
        assert env.action_space(a) == gymnasium.spaces.Discrete(5)
        space = env.observation_space(a)
        assert isinstance(space, gymnasium.spaces.Box)
        assert space.shape == (3, 11, 11) and space.dtype == np.float32
        assert np.all(space.low == 0)
    default = MUNParallelEnv()
    assert default.cfg == MUNConfig()
    assert default.possible_agents == ["uav_0", "uav_1", "uav_2"]


def test_bad_constructor_args():
    with pytest.raises(ValueError, match="render_mode"):
        MUNParallelEnv(MUNConfig(), render_mode="ascii")
    with pytest.raises(ValueError):
        MUNParallelEnv(MUNConfig(), episodes_per_ud=0)
    with pytest.raises(ValueError):
        MUNParallelEnv(MUNConfig(), ud_pool=np.full((2, 100, 2), 1200.0))
    with pytest.raises(ValueError):
        MUNParallelEnv("setting1")  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- observations
def test_observation_channels():
    cfg = MUNConfig()
    env = MUNParallelEnv(cfg)
    users = _users_fixed()
    obs, infos = _reset(env, [[2, 3], [2, 3], [9, 0]], users)
    assert set(obs) == set(env.possible_agents) == set(infos)
    dens = density_map(users, cfg)
    for i, a in enumerate(env.possible_agents):
        o = obs[a]
        assert o.shape == (3, 11, 11) and o.dtype == np.float32
        assert env.observation_space(a).contains(o)
        # [0]: the density normalised to a maximum of 1
        assert o[0].min() >= 0 and o[0].max() == pytest.approx(1.0)
        assert np.allclose(o[0], dens / dens.max(), atol=1e-6)
        # [1]: one-hot of this UAV's own position, index [x, y]
        assert o[1].sum() == 1
    assert obs["uav_0"][1][2, 3] == 1 and obs["uav_1"][1][2, 3] == 1
    assert obs["uav_2"][1][9, 0] == 1 and obs["uav_2"][1][0, 9] == 0
    # [2]: UAVs per intersection, the same for everyone
    expected = np.zeros((11, 11))
    expected[2, 3] = 2
    expected[9, 0] = 1
    for a in env.possible_agents:
        assert np.array_equal(obs[a][2], expected)


def test_observation_non_hm_channel0_is_user_counts():
    cfg = MUNConfig(reward_mode="non_hm")
    env = MUNParallelEnv(cfg)
    users = _users_fixed()
    obs, _ = _reset(env, [[0, 0], [5, 5], [10, 10]], users)
    counts = np.zeros((11, 11))
    for x, y in users:  # nearest intersection, by hand
        counts[int(math.floor(x / 100 + 0.5)), int(math.floor(y / 100 + 0.5))] += 1
    assert counts.sum() == 100
    assert np.allclose(obs["uav_0"][0], counts / counts.max())
    assert np.array_equal(env.density, user_counts(users, cfg))


def test_observations_in_space_over_random_resets():
    for name in ("setting1", "setting2", "setting3"):
        env = MUNParallelEnv(MUNConfig.preset(name))
        for seed in range(15):
            obs, _ = env.reset(seed=seed)
            for a, o in obs.items():
                assert env.observation_space(a).contains(o), (name, seed)
                assert o[0].min() >= 0.0 and o[0].max() <= 1.0


# ----------------------------------------------------------------------------- actions
@pytest.mark.parametrize("action, delta", [(0, (0, 1)), (1, (0, -1)), (2, (-1, 0)), (3, (1, 0)),
                                           (4, (0, 0))])
def test_action_semantics(action, delta):
    env = MUNParallelEnv(MUNConfig())
    _reset(env, [[5, 5], [3, 7], [8, 2]])
    obs, *_ = env.step({a: action for a in env.agents})
    expected = np.array([[5, 5], [3, 7], [8, 2]]) + np.array(delta)
    assert np.array_equal(env.uav_positions, expected)
    assert obs["uav_1"][1][tuple(expected[1])] == 1


@pytest.mark.parametrize("corner, blocked", [
    ((0, 0), (1, 2)), ((10, 10), (0, 3)), ((0, 10), (0, 2)), ((10, 0), (1, 3)),
])
def test_off_area_move_keeps_uav_in_place(corner, blocked):
    env = MUNParallelEnv(MUNConfig(n_uavs=1))
    for action in range(5):
        _reset(env, [corner])
        env.step({"uav_0": action})
        pos = tuple(env.uav_positions[0])
        if action in blocked or action == 4:
            assert pos == corner
        else:
            assert pos != corner and max(abs(pos[0] - corner[0]), abs(pos[1] - corner[1])) == 1


def test_simultaneous_moves_one_blocked():
    env = MUNParallelEnv(MUNConfig())
    _reset(env, [[0, 4], [10, 4], [4, 10]])
    env.step({"uav_0": 2, "uav_1": 2, "uav_2": 0})  # uav_0 and uav_2 off the area
    assert env.uav_positions.tolist() == [[0, 4], [9, 4], [4, 10]]


def test_bad_actions_raise():
    env = MUNParallelEnv(MUNConfig())
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step({"uav_0": 5, "uav_1": 0, "uav_2": 0})
    with pytest.raises(ValueError):
        env.step({"uav_0": 0, "uav_1": 0})


@given(st.integers(0, 2**31 - 1), st.sampled_from(["setting1", "setting3"]))
def test_uavs_stay_on_grid(seed, name):
    cfg = MUNConfig.preset(name, episode_steps=40)
    env = MUNParallelEnv(cfg)
    env.reset(seed=seed)
    g = np.random.default_rng(seed)
    # a biased walk that pushes into the borders
    bias = g.integers(0, 4, cfg.n_uavs)
    prev = env.uav_positions
    while env.agents:
        actions = {a: int(bias[i]) if g.random() < 0.7 else int(g.integers(5))
                   for i, a in enumerate(env.agents)}
        env.step(actions)
        pos = env.uav_positions
        assert np.all((pos >= 0) & (pos <= 10))
        assert np.all(np.abs(pos - prev).sum(axis=1) <= 1)  # one cell per step at most
        prev = pos


# ----------------------------------------------------------------------------- episodes
def test_truncation_after_episode_steps():
    cfg = MUNConfig(episode_steps=5)
    env = MUNParallelEnv(cfg)
    env.reset(seed=1)
    for t in range(1, 6):
        obs, rewards, terms, truncs, infos = env.step({a: 4 for a in env.agents})
        assert set(terms) == set(truncs) == set(rewards) == set(env.possible_agents)
        assert not any(terms.values())
        assert all(v == (t == 5) for v in truncs.values())
        assert env.agents == ([] if t == 5 else env.possible_agents)
    with pytest.raises(RuntimeError):
        env.step({a: 4 for a in env.possible_agents})
    env.reset(seed=2)
    assert env.agents == env.possible_agents


def test_default_episode_is_30_steps():
    env = MUNParallelEnv(MUNConfig())
    env.reset(seed=0)
    steps = 0
    while env.agents:
        env.step({a: 0 for a in env.agents})
        steps += 1
    assert steps == 30


def test_reset_options_honoured():
    cfg = MUNConfig()
    env = MUNParallelEnv(cfg)
    users = _users_fixed()
    _reset(env, [[1, 2], [3, 4], [5, 6]], users)
    assert np.array_equal(env.users_xy, users)
    assert env.uav_positions.tolist() == [[1, 2], [3, 4], [5, 6]]
    # positions only: a generated UD; users only: random positions on the grid
    env.reset(seed=3, options={"uav_positions": np.array([[0, 0], [10, 10], [0, 10]])})
    assert env.uav_positions.tolist() == [[0, 0], [10, 10], [0, 10]]
    assert env.users_xy.shape == (100, 2)
    env.reset(seed=3, options={"users": users})
    assert np.array_equal(env.users_xy, users)
    assert np.all((env.uav_positions >= 0) & (env.uav_positions <= 10))
    # a UD of another size is allowed (the reward scales with U)
    env.reset(options={"users": users[:10]})
    assert env.users_xy.shape == (10, 2)


@pytest.mark.parametrize("positions", [
    np.array([[0, 0], [1, 1]]),               # too few
    np.array([[0, 0], [1, 1], [2, 2], [3, 3]]),
    np.array([[0, 0], [1, 1], [11, 2]]),      # off the grid
    np.array([[0, 0], [1, -1], [2, 2]]),
    np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]),  # not grid indices
    np.array([0, 0, 1]),
])
def test_bad_uav_positions_raise(positions):
    env = MUNParallelEnv(MUNConfig())
    with pytest.raises(ValueError):
        env.reset(seed=0, options={"uav_positions": positions})


def test_bad_users_raise():
    env = MUNParallelEnv(MUNConfig())
    with pytest.raises(ValueError):
        env.reset(seed=0, options={"users": np.array([[-1.0, 5.0]])})
    with pytest.raises(ValueError):
        env.reset(seed=0, options={"users": np.zeros((5, 3))})


@pytest.mark.parametrize("name", ["setting1", "setting3"])
def test_infos_match_physics(name):
    cfg = MUNConfig.preset(name)
    env = MUNParallelEnv(cfg)
    obs, infos = env.reset(seed=11)
    g = np.random.default_rng(0)
    for t in range(12):
        serving, _ = associate(env.users_xy, env.uav_positions * cfg.cell_m, cfg)
        for i, a in enumerate(env.possible_agents):
            assert infos[a]["served"] == int((serving == i).sum())
            assert infos[a]["served_total"] == int((serving >= 0).sum())
        assert sum(infos[a]["served"] for a in env.possible_agents) == infos["uav_0"]["served_total"]
        obs, rewards, _, _, infos = env.step({a: int(g.integers(5)) for a in env.agents})


# ----------------------------------------------------------------------------- reward
def _hand_reward(cfg, users, positions, density, serving):
    """The paper's four-part reward (docs/model.md), computed from scratch (own stencil and penalty)."""
    n_uavs = len(positions)
    r = cfg.coverage_radius_m
    U = len(users)
    served = [int((serving == i).sum()) for i in range(n_uavs)]
    total = sum(served)
    covered = 0.0
    for x in range(cfg.grid_m):
        for y in range(cfg.grid_m):
            if any(math.hypot((x - px) * cfg.cell_m, (y - py) * cfg.cell_m) <= r for px, py in positions):
                covered += density[x, y]
    p_max = cfg.d_p * U / n_uavs
    out = []
    for i in range(n_uavs):
        penalty = sum(max(0.0, (1 - math.dist(positions[i], positions[j]) * cfg.cell_m / (2 * r)) * p_max)
                      for j in range(n_uavs) if j != i)
        out.append(cfg.alpha1 * served[i] + cfg.alpha2 * total / n_uavs + cfg.alpha3 * covered - penalty)
    return out, covered


@pytest.mark.parametrize("positions", [
    [[2, 2], [7, 6], [5, 0]],     # 2r = 404 m: (2,2)-(5,0) are 361 m apart -> penalised
    [[2, 2], [2, 2], [8, 8]],     # co-located pair: p_max each
    [[0, 0], [5, 0], [10, 10]],   # >= 500 m apart: no penalty
    [[3, 3], [3, 7], [7, 3]],     # exactly 400 m: (1 - 400/404.1) p_max
])
def test_reward_hand_checked(positions):
    cfg = MUNConfig()
    env = MUNParallelEnv(cfg)
    users = _users_fixed()
    _reset(env, positions, users)
    # move once (hover) and check the step's reward
    _, rewards, _, _, infos = env.step({a: 4 for a in env.agents})
    serving, _ = associate(users, np.array(positions, dtype=float) * 100.0, cfg)
    expected, covered = _hand_reward(cfg, users, positions, env.density, serving)
    for i, a in enumerate(env.possible_agents):
        assert rewards[a] == pytest.approx(expected[i], rel=1e-9, abs=1e-9)
        assert isinstance(rewards[a], float)
    # the density really is the heatmap of these users
    assert np.allclose(env.density, density_map(users, cfg))


def test_reward_penalty_values():
    cfg = MUNConfig()
    env = MUNParallelEnv(cfg)
    users = _users_fixed()
    p_max = 3.0 * 100 / 3  # d_p U / I = 100
    r = 350.0 / math.sqrt(3.0)
    base_positions = [[0, 0], [5, 0], [10, 10]]  # all >= 500 m apart
    _reset(env, base_positions, users)
    _, rewards, _, _, infos = env.step({a: 4 for a in env.agents})
    serving, _ = associate(users, np.array(base_positions, float) * 100, cfg)
    _, covered = _hand_reward(cfg, users, base_positions, env.density, serving)
    served = [int((serving == i).sum()) for i in range(3)]
    total = sum(served)
    for i, a in enumerate(env.possible_agents):  # zero penalty: the first three terms only
        assert rewards[a] == pytest.approx(served[i] + 0.5 * total / 3 + covered, rel=1e-9)
    # co-located UAVs 0 and 1 (UAV 2 far away): each gets exactly p_max subtracted
    pos = [[5, 5], [5, 5], [0, 10]]
    _reset(env, pos, users)
    _, rewards, _, _, _ = env.step({a: 4 for a in env.agents})
    serving, _ = associate(users, np.array(pos, float) * 100, cfg)
    _, covered = _hand_reward(cfg, users, pos, env.density, serving)
    served = [int((serving == i).sum()) for i in range(3)]
    total = sum(served)
    for i, a in enumerate(env.possible_agents):
        no_penalty = served[i] + 0.5 * total / 3 + covered
        assert no_penalty - rewards[a] == pytest.approx(p_max if i < 2 else 0.0, abs=1e-9)
    # 400 m apart (< 2r = 404.1 m): (1 - 400 / 2r) p_max ~ 1.03
    pos = [[3, 5], [7, 5], [0, 10]]
    _reset(env, pos, users)
    _, rewards, _, _, _ = env.step({a: 4 for a in env.agents})
    serving, _ = associate(users, np.array(pos, float) * 100, cfg)
    _, covered = _hand_reward(cfg, users, pos, env.density, serving)
    served = [int((serving == i).sum()) for i in range(3)]
    total = sum(served)
    expected_pen = (1 - 400 / (2 * r)) * p_max
    assert expected_pen == pytest.approx(1.0255, abs=1e-3)
    for i, a in enumerate(env.possible_agents):
        no_penalty = served[i] + 0.5 * total / 3 + covered
        assert no_penalty - rewards[a] == pytest.approx(expected_pen if i < 2 else 0.0, abs=1e-9)


def test_reward_non_hm():
    cfg = MUNConfig(reward_mode="non_hm")
    env = MUNParallelEnv(cfg)
    users = _users_fixed()
    for pos in ([[2, 2], [2, 2], [7, 6]], [[2, 2], [7, 6], [5, 0]]):
        _reset(env, pos, users)
        _, rewards, _, _, infos = env.step({a: 4 for a in env.agents})
        serving, _ = associate(users, np.array(pos, float) * 100, cfg)
        served = [int((serving == i).sum()) for i in range(3)]
        for i, a in enumerate(env.possible_agents):
            assert rewards[a] == pytest.approx(1.0 * served[i] + 0.5 * sum(served) / 3, rel=1e-12)
            assert infos[a]["served"] == served[i]


def test_reward_weights_follow_config():
    cfg = MUNConfig(alpha1=2.0, alpha2=0.0, alpha3=0.0, d_p=0.0)
    env = MUNParallelEnv(cfg)
    users = _users_fixed()
    pos = [[2, 2], [2, 2], [7, 6]]
    _reset(env, pos, users)
    _, rewards, _, _, infos = env.step({a: 4 for a in env.agents})
    for a in env.possible_agents:
        assert rewards[a] == pytest.approx(2.0 * infos[a]["served"])


def test_reward_scales_penalty_with_users():
    # p_max = d_p U / I: with 10 users and 2 co-located UAVs the penalty is 3 * 10 / 2 = 15
    cfg = MUNConfig(n_uavs=2, alpha1=0.0, alpha2=0.0, alpha3=0.0)
    env = MUNParallelEnv(cfg)
    env.reset(seed=0, options={"users": _users_fixed()[:10], "uav_positions": np.array([[4, 4], [4, 4]])})
    _, rewards, _, _, _ = env.step({"uav_0": 4, "uav_1": 4})
    assert rewards == {"uav_0": pytest.approx(-15.0), "uav_1": pytest.approx(-15.0)}


# ----------------------------------------------------------------------------- pools, seeds
def test_ud_pool_and_episodes_per_ud():
    cfg = MUNConfig()
    pool = make_pool(cfg, 4, seed=0)
    env = MUNParallelEnv(cfg, ud_pool=pool, episodes_per_ud=3)
    env.reset(seed=5)
    indices = [env.ud_index]
    assert np.array_equal(env.users_xy, pool[env.ud_index])
    for _ in range(11):
        env.reset()
        indices.append(env.ud_index)
        assert np.array_equal(env.users_xy, pool[env.ud_index])
    # blocks of three consecutive episodes share one UD
    for b in range(4):
        assert len(set(indices[3 * b: 3 * b + 3])) == 1
    assert len(set(indices)) > 1
    # a new seed starts a new block
    env.reset(seed=5)
    assert env.ud_index == indices[0]
    # explicit users override the pool
    env.reset(options={"users": _users_fixed()})
    assert env.ud_index is None
    assert np.array_equal(env.users_xy, _users_fixed())


def test_ud_pool_one_per_episode_draws_from_pool():
    cfg = MUNConfig()
    pool = make_pool(cfg, 3, seed=1)
    env = MUNParallelEnv(cfg, ud_pool=pool)
    seen = set()
    env.reset(seed=0)
    for _ in range(20):
        env.reset()
        seen.add(env.ud_index)
        assert any(np.array_equal(env.users_xy, p) for p in pool)
    assert seen == {0, 1, 2}


def _rollout(env, seed, n_steps=12):
    obs, infos = env.reset(seed=seed)
    g = np.random.default_rng(seed)
    trace = [(obs, infos)]
    for _ in range(n_steps):
        trace.append(env.step({a: int(g.integers(5)) for a in env.agents}))
    return env.users_xy.copy(), trace


def _same(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return np.array_equal(a, b)
    return a == b


@pytest.mark.parametrize("cfg", [MUNConfig(), MUNConfig.preset("setting3", rb_model="random")])
def test_same_seed_identical_episodes(cfg):
    u1, t1 = _rollout(MUNParallelEnv(cfg), seed=17)
    u2, t2 = _rollout(MUNParallelEnv(cfg), seed=17)
    assert np.array_equal(u1, u2) and _same(t1, t2)
    env = MUNParallelEnv(cfg)
    _rollout(env, seed=3)
    u3, t3 = _rollout(env, seed=17)  # reseeding the same env replays it too
    assert np.array_equal(u1, u3) and _same(t1, t3)
    u4, _ = _rollout(MUNParallelEnv(cfg), seed=18)
    assert not np.array_equal(u1, u4)


# ----------------------------------------------------------------------------- rendering
def test_render_rgb_array():
    env = MUNParallelEnv(MUNConfig(), render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert isinstance(img, np.ndarray)
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8
    assert img.shape[0] > 50 and img.shape[1] > 50
    assert img.std() > 0  # something was drawn
    env.step({a: 3 for a in env.agents})
    img2 = env.render()
    assert img2.shape == img.shape
    env.close()


def test_render_without_mode_returns_none():
    env = MUNParallelEnv(MUNConfig())
    env.reset(seed=0)
    assert env.render() is None


def test_render_human_with_agg_does_not_crash():
    env = MUNParallelEnv(MUNConfig(episode_steps=2), render_mode="human")
    env.reset(seed=0)  # renders
    env.step({a: 4 for a in env.agents})
    assert env.render() is None
    env.close()


@pytest.mark.parametrize("positions", [[[2, 2], [7, 6], [5, 0]], [[2, 2], [2, 2], [8, 8]]])
def test_score_placement_is_the_step_reward_and_moves_nothing(positions):
    """score_placement gives the rewards a step to ``positions`` would, hand-checked, and
    leaves the episode (positions, step count, observations, serving) as it was."""
    cfg = MUNConfig()
    env = MUNParallelEnv(cfg)
    users = _users_fixed()
    obs0, _ = _reset(env, [[0, 0], [10, 10], [5, 5]], users)
    before = (env.uav_positions, env.serving, {a: o.copy() for a, o in obs0.items()})
    rewards, served = env.score_placement(np.array(positions))
    serving, _ = associate(users, np.array(positions, dtype=float) * 100.0, cfg)
    expected, _ = _hand_reward(cfg, users, positions, env.density, serving)
    np.testing.assert_allclose(rewards, expected, rtol=1e-9)
    assert served == int((serving >= 0).sum())
    np.testing.assert_array_equal(env.uav_positions, before[0])
    np.testing.assert_array_equal(env.serving, before[1])
    obs1, _, _, _, infos = env.step({a: 4 for a in env.agents})  # the episode goes on unchanged
    assert infos["uav_0"]["step"] == 1
    for a in env.possible_agents:
        np.testing.assert_array_equal(obs1[a], before[2][a])


def test_score_placement_errors():
    env = MUNParallelEnv(MUNConfig())
    with pytest.raises(RuntimeError, match="before reset"):
        env.score_placement(np.zeros((3, 2), dtype=np.int64))
    _reset(env, [[0, 0], [10, 10], [5, 5]], _users_fixed())
    with pytest.raises(ValueError, match="uav_positions"):
        env.score_placement(np.array([[0, 0], [11, 0], [5, 5]]))
