"""Moving users and a changing fleet: fleet events, the dynamic env, missions, trace replay,
the tracking baselines and their metrics."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from sb3_mun.config import MUNConfig
from sb3_mun.core.fleet import FleetEvent, apply_fleet_events, fleet_events, fleet_size_after, total_uavs
from sb3_mun.core.mobility import UserChurn, make_mobility
from sb3_mun.core.observation import observation_map
from sb3_mun.envs import PaddedFleet, make_dynamic_vec_env, mun_dynamic_v0
from sb3_mun.evaluation.benchmarks.dynamic import dynamic_cells, dynamic_evaluate, dynamic_summary, schedule_events
from sb3_mun.evaluation.missions import DynamicEpisode, Mission, make_mission, trace_mission
from sb3_mun.evaluation.rollout import rollout
from sb3_mun.evaluation.tracking import (
    Scorer,
    SnapshotBounds,
    bound_served,
    fly_baseline,
    flight_metrics,
    handoffs,
    recovery_moves,
)
from sb3_mun.uds import benchmark_pool

LOCAL = MUNConfig(n_uavs=3, observation="local")


# ----------------------------------------------------------------------------- fleet events
def test_fleet_events_sorted_and_counted():
    ev = fleet_events([(9, "arrive", (2, 3)), (4, "lose", 1), (9, "lose", 3)], n_uavs=3, grid_m=11, horizon=20)
    assert ev == [FleetEvent(4, "lose", 1), FleetEvent(9, "arrive", (2, 3)), FleetEvent(9, "lose", 3)]
    assert total_uavs(ev, 3) == 4
    assert [fleet_size_after(ev, 3, m) for m in (1, 4, 8, 9, 20)] == [3, 2, 2, 2, 2]


@pytest.mark.parametrize("event, match", [
    ((0, "lose", 0), "move"), ((21, "lose", 0), "move"), ((2.0, "lose", 0), "move"),
    ((2, "crash", 0), "kind"), ((2, "arrive", (11, 0)), "intersection"), ((2, "arrive", (1.5, 0)), "intersection"),
    ((2, "lose", -1), "UAV number"), ((2, "lose", 3), "never joined"), ((2,), "expected"),
])
def test_bad_fleet_events_name_the_event(event, match):
    with pytest.raises(ValueError, match=match):
        fleet_events([event], n_uavs=3, grid_m=11, horizon=20)


def test_apply_fleet_events_numbers_arrivals_in_order():
    ev = fleet_events([(2, "arrive", (1, 1)), (4, "lose", 0), (4, "arrive", None)], n_uavs=2, grid_m=11)
    start = np.array([[0, 0], [5, 5]])
    numbers, pos, lost, arrived = apply_fleet_events(ev, 2, 2, [0, 1], start)
    assert (numbers, pos.tolist(), lost, arrived) == ([0, 1, 2], [[0, 0], [5, 5], [1, 1]], [], [2])
    numbers, pos, lost, arrived = apply_fleet_events(ev, 4, 2, numbers, pos, np.random.default_rng(0), 11)
    assert numbers == [1, 2, 3] and lost == [0] and arrived == [3] and pos.shape == (3, 2)
    assert apply_fleet_events(ev, 3, 2, [0, 1], start)[0] == [0, 1]  # no events at move 3
    with pytest.raises(ValueError, match="rng"):
        apply_fleet_events(ev, 4, 2, [0, 1, 2], np.zeros((3, 2), dtype=np.int64))


def test_a_uav_is_lost_once():
    with pytest.raises(ValueError, match="lost already"):
        fleet_events([(2, "lose", 1), (5, "lose", 1)], n_uavs=3, grid_m=11)


# ----------------------------------------------------------------------------- the env
def make_env(**kwargs):
    kwargs.setdefault("cfg", LOCAL)
    return mun_dynamic_v0.parallel_env(**kwargs)


def test_pettingzoo_api_with_losses_arrivals_and_churn():
    churn = UserChurn(arrival_rate_per_s=0.5, mean_stay_s=200.0)
    env = make_env(mobility=make_mobility("random_waypoint", speed_mps="pedestrian", churn=churn),
                   fleet_events=[(3, "lose", 0), (5, "arrive", None), (7, "lose", 3)], horizon=12)
    parallel_api_test(env, num_cycles=30)
    parallel_seed_test(lambda: make_env(mobility="gauss_markov", fleet_events=[(4, "arrive", None)], horizon=10))


def test_agent_set_follows_the_events():
    env = make_env(mobility="static", fleet_events=[(1, "arrive", (0, 0)), (4, "lose", 1), (6, "arrive", None)],
                   horizon=8)
    assert env.possible_agents == [f"uav_{k}" for k in range(5)]
    obs, infos = env.reset(seed=1)
    assert env.agents == ["uav_0", "uav_1", "uav_2", "uav_3"] and set(obs) == set(env.agents)
    assert env.uav_positions[-1].tolist() == [0, 0]
    seen = []
    for t in range(1, 9):
        obs, rewards, terms, truncs, infos = env.step({a: 4 for a in env.agents})
        seen.append(list(env.agents))
        if t == 3:  # the step before move 4 ends uav_1 and returns its last observation
            assert terms["uav_1"] and not any(v for a, v in terms.items() if a != "uav_1")
            assert "uav_1" in obs and "uav_1" not in env.agents
        if t == 5:  # uav_4 arrives for move 6: its first observation, reward 0
            assert "uav_4" in obs and rewards["uav_4"] == 0.0 and not terms["uav_4"]
        assert all(truncs.values()) == (t == 8)
        assert set(env.agents) <= set(obs)
        assert env.scored_positions.shape == (len(env.scored_uavs), 2)
    assert seen[2] == ["uav_0", "uav_2", "uav_3"] and seen[4][-1] == "uav_4"
    assert env.agents == []


def test_losing_the_whole_fleet_ends_the_mission():
    env = make_env(cfg=MUNConfig(n_uavs=1, observation="local"), fleet_events=[(3, "lose", 0)], horizon=6)
    env.reset(seed=0)
    env.step({"uav_0": 4})
    obs, rewards, terms, truncs, infos = env.step({"uav_0": 4})
    assert terms == {"uav_0": True} and "uav_0" in obs and env.agents == []
    assert env.served_total == 0 and np.all(env.serving == -1) and env.scored_served_total >= 0
    mission = trace_mission(MUNConfig(n_uavs=1), [benchmark_pool("ring", 1)[0]] * 5, events=[(3, "lose", 0)])
    ep = fly_baseline("greedy", mission, MUNConfig(n_uavs=1), Scorer(MUNConfig(n_uavs=1)),
                      SnapshotBounds(MUNConfig(n_uavs=1)))
    assert ep.served_total[3:].tolist() == [0, 0] and all(np.all(s == -1) for s in ep.serving[3:])


def test_users_move_stay_inside_and_the_heatmap_follows_them():
    cfg = MUNConfig(n_uavs=2, observation="local")
    env = make_env(cfg=cfg, mobility="random_waypoint", mobility_params={"speed_mps": "vehicle"}, horizon=6)
    obs, _ = env.reset(seed=3)
    before = env.users_xy.copy()
    for _ in range(6):
        obs, *_ = env.step({a: 0 for a in env.agents})
        users = env.users_xy
        assert np.all((users >= 0) & (users <= cfg.side_m))
        channel0, dens = observation_map(users, cfg)
        assert np.allclose(env._maps[1], dens, rtol=1e-10, atol=1e-12)
        assert np.allclose(env._maps[0], channel0.astype(np.float32), rtol=1e-6)
    moved = np.linalg.norm(env.users_xy - before, axis=1)
    assert moved.max() > 0 and moved.max() <= 6 * 10.0 * 15.0 + 1e-9  # 6 moves of 10 s at <= 15 m/s


def test_user_count_changes_under_churn():
    env = make_env(mobility="static", mobility_params={"churn": UserChurn(arrival_rate_per_s=2.0, mean_stay_s=20.0)},
                   horizon=10)
    env.reset(seed=0)
    counts = {len(env.users_xy)}
    for _ in range(10):
        env.step({a: 4 for a in env.agents})
        counts.add(len(env.users_xy))
        assert len(env.serving) == len(env.users_xy) == len(env.user_ids)
    assert len(counts) > 1


def test_trace_replay_uses_the_given_users():
    g = np.random.default_rng(0)
    trace = [g.uniform(0, 1000, (n, 2)) for n in (40, 41, 39, 50)]
    env = make_env(horizon=10)
    env.reset(seed=0, options={"users_per_move": trace})
    assert np.array_equal(env.users_xy, trace[0])
    for t in (1, 2, 3):
        _, _, _, truncs, _ = env.step({a: 4 for a in env.agents})
        assert np.array_equal(env.users_xy, trace[t])
    assert all(truncs.values()) and env.agents == []  # a 3-move trace is a 3-move mission


@pytest.mark.parametrize("kwargs, match", [
    (dict(horizon=0), "horizon"), (dict(uav_speed_mps=0.0), "uav_speed_mps"), (dict(mobility="teleport"), "mobility"),
    (dict(render_mode="ascii"), "render_mode"),
])
def test_bad_env_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_env(**kwargs)


def test_padded_fleet_trains_with_sb3():
    from stable_baselines3 import DQN

    from sb3_mun.policies import ResNetDQNPolicy, arch_kwargs

    padded = PaddedFleet(make_env(mobility="group", fleet_events=[(2, "lose", 0), (3, "arrive", None)], horizon=5))
    obs, _ = padded.reset(seed=0)
    assert set(obs) == set(padded.possible_agents)
    for _ in range(5):
        obs, rew, terms, truncs, _ = padded.step({a: 4 for a in padded.possible_agents})
        assert set(obs) == set(rew) == set(truncs) == set(padded.possible_agents)
    assert all(truncs.values()) and not any(terms.values())
    assert not obs["uav_0"].any()  # lost: zeros
    venv = make_dynamic_vec_env(LOCAL, n_envs=2, seed=0, mobility="static",
                                fleet_events=[(3, "lose", 1)], horizon=6)
    assert venv.num_envs == 2 * 3
    model = DQN(ResNetDQNPolicy, venv, buffer_size=500, learning_starts=10, batch_size=8, seed=0,
                policy_kwargs=dict(features_extractor_kwargs=arch_kwargs("local")))
    model.learn(60)


# ----------------------------------------------------------------------------- missions, replay
@pytest.fixture(scope="module")
def general():
    from sb3_mun.evaluation.loading import load_model

    return load_model("models/general")


def test_rollout_of_unchanging_users_equals_the_static_rollout(general):
    model, cfg = general
    c = dataclasses.replace(cfg, n_uavs=3)
    for users in benchmark_pool("ring", 2):
        static = rollout(model, c, users, seed=2)
        dynamic = rollout(model, c, [users] * (c.episode_steps + 1), seed=2)
        assert isinstance(dynamic, DynamicEpisode)
        assert np.array_equal(static.served_total, dynamic.served_total)
        assert np.array_equal(static.positions, np.stack(dynamic.positions))


def test_rollout_replays_traces_and_fleet_events(general):
    model, cfg = general
    c = dataclasses.replace(cfg, n_uavs=3)
    g = np.random.default_rng(1)
    trace = [g.uniform(0, 1000, (int(n), 2)) for n in g.integers(60, 90, 13)]
    ep = rollout(model, c, trace, fleet_events=[(4, "lose", 1), (8, "arrive", (5, 5))])
    assert len(ep.positions) == len(ep.served_total) == 13
    assert [len(p) for p in ep.positions] == [3] * 4 + [2] * 4 + [3] * 5
    assert ep.uav_numbers[4].tolist() == [0, 2] and ep.uav_numbers[8].tolist() == [0, 2, 3]
    assert ep.positions[8][-1].tolist() in ([5, 5], [5, 6], [5, 4], [4, 5], [6, 5])  # arrived, then one move
    for t in range(1, 13):
        assert len(ep.serving[t]) == len(trace[t])
        served, serving = Scorer(c)(trace[t], ep.positions[t])
        assert ep.served_total[t] == served
        same = [k for k, n in enumerate(ep.uav_numbers[t]) if n in ep.uav_numbers[t - 1]]
        prev = {n: p for n, p in zip(ep.uav_numbers[t - 1], ep.positions[t - 1])}
        for k in same:  # one cell per move at most, inside the area
            step = np.abs(ep.positions[t][k] - prev[ep.uav_numbers[t][k]]).sum()
            assert step <= 1 and np.all((ep.positions[t][k] >= 0) & (ep.positions[t][k] < c.grid_m))


def test_make_mission_is_seeded_and_draws_arrivals():
    cfg = MUNConfig(n_uavs=3)
    users = benchmark_pool("hotspots", 1)[0]
    a = make_mission(cfg, users, "group", n_moves=5, seed=4, events=[(3, "arrive", None)])
    b = make_mission(cfg, users, "group", n_moves=5, seed=4, events=[(3, "arrive", None)])
    c = make_mission(cfg, users, "group", n_moves=5, seed=5, events=[(3, "arrive", None)])
    assert all(np.array_equal(x, y) for x, y in zip(a.users_per_move, b.users_per_move))
    assert a.fleet_events == b.fleet_events and a.fleet_events[0].target is not None
    assert not all(np.array_equal(x, y) for x, y in zip(a.users_per_move[1:], c.users_per_move[1:]))
    assert a.n_moves == 5 and a.move_s == 10.0


def test_deployed_is_checked():
    cfg = MUNConfig(n_uavs=2)
    users = benchmark_pool("hotspots", 1)[0]
    mission = make_mission(cfg, users, n_moves=2)
    assert mission.deployed is False
    with pytest.raises(ValueError, match="deployed='yes'"):
        dataclasses.replace(mission, deployed="yes")
    with pytest.raises(ValueError, match="deployed=True"):
        trace_mission(cfg, mission.users_per_move, deployed=True)
    traced = trace_mission(cfg, mission.users_per_move, start_positions=[[1, 1], [5, 5]], deployed=True)
    assert traced.deployed is True
    from sb3_mun.evaluation.benchmarks.dynamic import cell_missions

    cell = dynamic_cells(n_missions=2, n_moves=3, mobility=["static"])[0]
    test, val = cell_missions(cell), cell_missions(cell, split="val", first_seed=10)
    assert all(m.deployed for m in test + val)
    assert not np.array_equal(test[0].users_per_move[0], val[0].users_per_move[0])


# ----------------------------------------------------------------------------- metrics
def _episode(serving, ids):
    return DynamicEpisode([np.zeros((1, 2), dtype=np.int64)] * len(serving), [np.array([0])] * len(serving),
                          np.array([int((np.asarray(s) >= 0).sum()) for s in serving]),
                          [np.asarray(s) for s in serving], [np.asarray(i) for i in ids])


def test_handoffs_hand_counted():
    # user 7: UAV 0 -> 1 (a handoff) -> unserved -> 1 (pick-up: none); user 8 leaves, user 9 arrives
    ep = _episode([[0, 0], [1, 0], [-1, 1], [1, 1]], [[7, 8], [7, 8], [7, 9], [7, 9]])
    assert handoffs(ep) == 1
    ep = _episode([[0, 1], [1, 0]], [[7, 8], [8, 7]])  # ids, not order, identify users
    assert handoffs(ep) == 0


def test_recovery_moves_hand_computed():
    mission = Mission([np.zeros((1, 2))] * 9, [np.zeros(1, dtype=np.int64)] * 9,
                      [FleetEvent(3, "lose", 0), FleetEvent(6, "arrive", (0, 0))], np.zeros((2, 2), dtype=np.int64))
    bound = np.full(9, 10)
    served = np.array([10, 10, 10, 5, 8, 9, 7, 7, 7])
    assert recovery_moves(mission, served, bound) == [(3, 2), (6, None)]
    metrics = flight_metrics(mission, _episode([[0]] * 9, [[0]] * 9), bound)
    assert metrics["recovery"] == [(3, None), (6, None)] and metrics["mean_bound"] == 10.0


def test_flown_baselines_obey_the_rules():
    cfg = MUNConfig(n_uavs=4)
    users = benchmark_pool("hotspots", 1)[0]
    mission = make_mission(cfg, users, "random_waypoint", n_moves=8, seed=0,
                           events=[(3, "lose", 2), (6, "arrive", (10, 10))])
    scorer, bounds = Scorer(cfg), SnapshotBounds(cfg)
    bound = None
    for kind, period in (("greedy", 1), ("kmeans", 3), ("held", 1), ("bound", 1)):
        ep = fly_baseline(kind, mission, cfg, scorer, bounds, period=period)
        assert [len(p) for p in ep.positions] == [4, 4, 4, 3, 3, 3, 4, 4, 4]
        for t in range(1, 9):
            assert np.all((ep.positions[t] >= 0) & (ep.positions[t] < cfg.grid_m))
            assert ep.served_total[t] == scorer(mission.users_per_move[t], ep.positions[t])[0]
            if kind != "bound":
                prev = dict(zip(ep.uav_numbers[t - 1].tolist(), ep.positions[t - 1]))
                for n, p in zip(ep.uav_numbers[t].tolist(), ep.positions[t]):
                    if n in prev:
                        assert np.abs(p - prev[n]).sum() <= (0 if kind == "held" else 1)
        if kind == "bound":
            bound = bound_served(mission, ep, bounds)
            assert np.array_equal(ep.served_total, bound)
    with pytest.raises(ValueError, match="kind"):
        fly_baseline("oracle", mission, cfg, scorer, bounds)


def test_dynamic_benchmark_cells_and_summary(general):
    assert schedule_events("loss+arrival", 45) == [(16, "lose", 0), (31, "arrive", None)]
    cells = dynamic_cells(n_missions=2, n_moves=4, mobility=["group"])
    assert {c.schedule for c in cells} == {"none", "loss", "loss+arrival"}
    small = [c for c in cells if c.cfg.n_uavs == 2]
    results = dynamic_evaluate([("general", "models/general/best_model.zip")], small, symmetrize=["general"])
    summary = dynamic_summary(results)
    for column, cell in summary.items():
        assert cell["rows"]["upper bound"]["pct_bound"] == pytest.approx(100.0)
        assert set(cell["rows"]) >= {"general", "general + sym", "greedy re-planner", "held"}
    with pytest.raises(ValueError, match="mobility"):
        dynamic_cells(mobility=["teleport"])


@pytest.mark.parametrize("column", ["pedestrian/11x11/3/loss", "road/11x11/5/loss+arrival"])
def test_committed_dynamic_results_reproduce_per_mission(column):
    """results/dynamic_benchmark.json, mission by mission, on the first 3 missions of two cells."""
    import json
    from pathlib import Path

    from sb3_mun.evaluation.benchmarks.dynamic import run_cell
    from sb3_mun.evaluation.controller import NetworkAlone
    from sb3_mun.evaluation.loading import load_dqn

    root = Path(__file__).resolve().parents[1]
    committed = {c["column"]: c for c in json.loads((root / "results" / "dynamic_benchmark.json").read_text())["cells"]}
    cell = next(c for c in dynamic_cells(n_missions=3) if c.column == column)
    model = load_dqn(str(root / "models" / "general" / "best_model.zip"))
    out = run_cell(cell, [("general", model), ("general (network)", NetworkAlone(model))])
    for row in ("general", "general (network)", "greedy re-planner", "best response", "K-means every 5", "held",
                "upper bound"):
        assert [round(v, 4) for v in out["rows"][row]["mean_served"]] == committed[column]["rows"][row]["mean_served"][:3]
