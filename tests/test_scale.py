"""Scenarios of any size: fields that follow the grid, the window state centred on each UAV,
and the scale benchmark's cells."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from sb3_mun.config import MUNConfig
from sb3_mun.core.observation import capacity_density, local_windows, observation_map, observation_shape
from sb3_mun.envs.mun_env import MUNParallelEnv, observation_space
from sb3_mun.evaluation.benchmarks.scale import (
    SCALE_GRIDS,
    scale_cells,
    scale_column,
    scale_summary,
    scale_users_range,
    trained_cells,
)
from sb3_mun.policies.symmetry import ELEMENTS, symmetry_tables, transform_observations


# ----------------------------------------------------------------------------- the config
@pytest.mark.parametrize("grid_cells,heatmap_n,steps", [(10, 101, 30), (20, 201, 60), (30, 301, 90),
                                                        (50, 501, 150), (4, 41, 12)])
def test_heatmap_n_and_episode_steps_follow_the_grid(grid_cells, heatmap_n, steps):
    cfg = MUNConfig(grid_cells=grid_cells)
    assert (cfg.heatmap_n, cfg.episode_steps) == (heatmap_n, steps)
    assert cfg.derived_fields == ("heatmap_n", "episode_steps")


def test_replace_derives_the_grid_fields_again():
    cfg = MUNConfig.preset("general")
    big = dataclasses.replace(cfg, grid_cells=50, n_uavs=64)
    assert (big.grid_m, big.heatmap_n, big.episode_steps, big.n_uavs) == (51, 501, 150, 64)
    back = dataclasses.replace(big, grid_cells=10, n_uavs=6)
    assert back == cfg and (back.heatmap_n, back.episode_steps) == (101, 30)


def test_given_fields_do_not_follow_the_grid():
    cfg = MUNConfig(heatmap_n=101, episode_steps=40)
    assert cfg.derived_fields == ()
    assert dataclasses.replace(cfg, grid_cells=20).episode_steps == 40
    with pytest.raises(ValueError, match=r"heatmap_n=101.*grid_cells=30"):
        dataclasses.replace(cfg, grid_cells=30)
    # a given value equal to the derived one compares equal
    assert cfg == MUNConfig(episode_steps=40)


def test_derived_fields_save_as_none_and_load_following():
    cfg = MUNConfig(grid_cells=20, n_uavs=12, observation="local")
    data = cfg.to_dict()
    assert data["heatmap_n"] is None and data["episode_steps"] is None
    assert cfg.to_dict(resolved=True)["heatmap_n"] == 201
    loaded = MUNConfig.from_yaml(cfg.to_yaml())
    assert loaded == cfg and loaded.derived_fields == cfg.derived_fields
    assert dataclasses.replace(loaded, grid_cells=30).heatmap_n == 301
    assert yaml.safe_load(cfg.to_yaml())["heatmap_n"] is None
    again = pickle.loads(pickle.dumps(cfg))
    assert dataclasses.replace(again, grid_cells=40).heatmap_n == 401


@pytest.mark.parametrize("field,value", [("observation", "global"), ("local_radius", 0), ("coarse_cells", 2),
                                         ("coarse_cells", 0), ("local_radius", 1.5)])
def test_bad_observation_fields_are_refused(field, value):
    with pytest.raises(ValueError, match=rf"MUNConfig\.{field}={value!r}"):
        MUNConfig(**{field: value})


@pytest.mark.parametrize("grid_cells,n_uavs", [(10, 1), (10, 64), (50, 64), (60, 100)])
def test_scenarios_from_1_km_to_beyond_5_km(grid_cells, n_uavs):
    cfg = MUNConfig(grid_cells=grid_cells, n_uavs=n_uavs, observation="local")
    env = MUNParallelEnv(cfg)
    obs, _ = env.reset(seed=0, options={"users": np.random.default_rng(0).uniform(0, cfg.side_m, (300, 2))})
    assert len(obs) == n_uavs
    assert all(o.shape == (6, 21, 21) for o in obs.values())
    _, _, _, trunc, infos = env.step({a: 3 for a in env.agents})
    pos = env.uav_positions
    assert pos.min() >= 0 and pos.max() <= cfg.grid_m - 1  # UAVs inside the area
    assert len(np.unique(pos[:, 0] * cfg.grid_m + pos[:, 1])) <= n_uavs


def test_the_local_space_is_the_same_on_every_grid_and_fleet():
    spaces = [observation_space(MUNConfig(grid_cells=g, n_uavs=k, observation="local"))
              for g, k in ((10, 2), (10, 6), (20, 12), (50, 64))]
    space = spaces[0]
    assert all(s == space for s in spaces)
    assert space.shape == (6, 21, 21) and np.isinf(space.high[0]).all() and (space.high[2] == 1).all()
    assert observation_shape(MUNConfig(observation="local", local_radius=4)) == (6, 9, 9)
    assert observation_space(MUNConfig()).shape == (3, 11, 11)


# ----------------------------------------------------------------------------- the window
def test_local_windows_hand_computed():
    """A 3 x 3 grid, UAVs at (0, 0) and (1, 2), radius 1, blocks of 3."""
    obs_map = np.arange(9, dtype=np.float32).reshape(3, 3)  # [x, y] = 3 x + y
    pos = np.array([[0, 0], [1, 2]])
    w = local_windows(obs_map, pos, 1, 3)
    assert w.shape == (2, 6, 3, 3)
    nan = 0.0
    # UAV 0: window rows x = -1..1, columns y = -1..1
    assert w[0, 0].tolist() == [[nan, nan, nan], [nan, 0, 1], [nan, 3, 4]]
    assert w[0, 2].tolist() == [[0, 0, 0], [0, 1, 1], [0, 1, 1]]
    assert w[0, 1].sum() == 0  # UAV 1 at offset (1, 2): outside the 3 x 3 window
    # UAV 1: window x = 0..2, y = 1..3; UAV 0 at offset (-1, -2): outside too
    assert w[1, 0].tolist() == [[1, 2, 0], [4, 5, 0], [7, 8, 0]]
    assert w[1, 1].sum() == 0
    # coarse: block centred on the UAV covers x, y in [-1, 1] around it
    assert w[0, 3, 1, 1] == pytest.approx((0 + 1 + 3 + 4) / 9)
    assert w[0, 5, 1, 1] == pytest.approx(4 / 9)
    assert w[0, 4, 1, 1] == 0  # only itself in its block
    # UAV 0's block one step in +y is centred on (0, 3): y 2..4, x -1..1 -> cells (0,2), (1,2)
    assert w[0, 3, 1, 2] == pytest.approx((2 + 5) / 9)
    assert w[0, 4, 1, 2] == 1  # UAV 1 stands at (1, 2)
    assert w[1, 4, 1, 0] == 1  # and UAV 0 lies in UAV 1's block centred on (1, -1)


@settings(max_examples=40, deadline=None)
@given(m=st.integers(2, 14), radius=st.integers(1, 6), coarse=st.sampled_from([1, 3, 5]),
       n=st.integers(1, 8), seed=st.integers(0, 10_000))
def test_local_window_properties(m, radius, coarse, n, seed):
    rng = np.random.default_rng(seed)
    obs_map = rng.random((m, m)).astype(np.float32)
    flat = rng.choice(m * m, size=min(n, m * m), replace=False)
    pos = np.stack([flat // m, flat % m], axis=1)
    w = local_windows(obs_map, pos, radius, coarse)
    for i, (x, y) in enumerate(pos):
        assert w[i, 0, radius, radius] == obs_map[x, y]  # the centre is the UAV's intersection
        xs = range(max(0, x - radius), min(m, x + radius + 1))
        ys = range(max(0, y - radius), min(m, y + radius + 1))
        assert w[i, 2].sum() == len(xs) * len(ys)  # the intersections of the area in view
        near = [j for j in range(len(pos)) if j != i and abs(pos[j, 0] - x) <= radius and abs(pos[j, 1] - y) <= radius]
        assert w[i, 1].sum() == len(near) and w[i, 1].min() >= 0  # the others in view, never itself
        far = coarse * radius + coarse // 2
        seen = [j for j in range(len(pos)) if j != i and abs(pos[j, 0] - x) <= far and abs(pos[j, 1] - y) <= far]
        assert w[i, 4].sum() == len(seen)
        assert 0.0 <= w[i, 5].min() and w[i, 5].max() <= 1.0 + 1e-6
        assert w[i, 0][w[i, 2] == 0].sum() == 0  # nothing outside the area


def test_a_uav_sees_only_its_window():
    """The state of a UAV does not change when UAVs beyond its coarse view move, so its
    decision is the same for any fleet around it."""
    obs_map = np.random.default_rng(0).random((51, 51)).astype(np.float32)
    pos = np.array([[5, 5], [6, 7], [45, 45]])
    moved = pos.copy()
    moved[2] = [48, 40]
    assert np.array_equal(local_windows(obs_map, pos, 10, 3)[0], local_windows(obs_map, moved, 10, 3)[0])
    alone = local_windows(obs_map, pos[:2], 10, 3)[0]
    assert np.array_equal(local_windows(obs_map, pos, 10, 3)[0], alone)


@pytest.mark.parametrize("g", range(len(ELEMENTS)))
def test_windows_turn_with_the_area(g):
    """Turning or mirroring the area (map and UAVs) turns every UAV's window the same way:
    the symmetry augmentation of training is exact for the window state."""
    m, radius = 13, 4
    rng = np.random.default_rng(g)
    obs_map = rng.random((m, m)).astype(np.float32)
    pos = np.array([[1, 2], [6, 6], [11, 3], [7, 12]])
    gather_grid, _ = symmetry_tables(m, "cpu")
    gather_win, _ = symmetry_tables(2 * radius + 1, "cpu")
    import torch

    turned_map = transform_observations(torch.as_tensor(obs_map)[None, None], gather_grid,
                                        torch.tensor([g]))[0, 0].numpy()
    # where each UAV lands: transform a one-hot of its intersection
    turned_pos = []
    for x, y in pos:
        one = np.zeros((1, 1, m, m), dtype=np.float32)
        one[0, 0, x, y] = 1
        t = transform_observations(torch.as_tensor(one), gather_grid, torch.tensor([g]))[0, 0].numpy()
        turned_pos.append(np.argwhere(t == 1)[0])
    want = transform_observations(torch.as_tensor(local_windows(obs_map, pos, radius, 3)), gather_win,
                                  torch.full((len(pos),), g)).numpy()
    got = local_windows(turned_map, np.array(turned_pos), radius, 3)
    assert np.allclose(got, want)


def test_the_load_of_a_crowd_is_the_same_on_every_area():
    """Channel 0 of the window is users per cell over the capacity density: the same crowd
    reads the same in a 1 km and a 3 km square (away from the borders)."""
    rng = np.random.default_rng(0)
    crowd = rng.normal(0.0, 80.0, (60, 2))
    small = MUNConfig(observation="local")
    large = MUNConfig(grid_cells=30, observation="local")
    win_small = local_windows(observation_map(crowd + 500.0, small)[0].astype(np.float32), np.array([[5, 5]]), 10, 3)
    win_large = local_windows(observation_map(crowd + 1500.0, large)[0].astype(np.float32), np.array([[15, 15]]), 10, 3)
    assert np.allclose(win_small[0, 0], win_large[0, 0][:, :] * (win_small[0, 2] > 0), atol=1e-5)
    # Table I: 20 RBs over a footprint of pi * 202 m^2 = 12.8 cells
    assert capacity_density(small) == pytest.approx(20 / (np.pi * (350 * np.tan(np.pi / 6) / 100) ** 2))
    # the paper's state divides by the maximum instead
    grid_small = observation_map(crowd + 500.0, MUNConfig())[0]
    assert grid_small.max() == pytest.approx(1.0)


# ----------------------------------------------------------------------------- the benchmark
def test_scale_cells_cover_the_grids_and_scale_the_users():
    cells = scale_cells(["ring", "spiral"], grids=((10, (2, 4)), (50, (64,))), n_uds={10: 3, 50: 2},
                        grid_families={})
    assert [c.column for c in cells] == ["ring/11x11/2", "ring/11x11/4", "ring/51x51/64",
                                         "spiral/11x11/2", "spiral/11x11/4", "spiral/51x51/64"]
    big = cells[2]
    assert big.cfg.grid_m == 51 and big.cfg.heatmap_n == 501 and big.cfg.episode_steps == 150
    lo, hi = scale_users_range(big.cfg)
    assert (lo, hi) == (1875, 3125)
    assert all(lo <= len(u) <= hi for u in big.uds)
    assert all(np.all((u >= 0) & (u <= big.cfg.side_m)) for u in big.uds)
    # the UDs of a grid are the same for every fleet on it
    assert all(np.array_equal(a, b) for a, b in zip(cells[0].uds, cells[1].uds))
    assert cells[3].held_out and not cells[0].held_out
    assert [g for g, _ in SCALE_GRIDS] == [10, 20, 30, 50]
    assert [c.column for c in scale_cells(grids=((50, (64,)),), n_uds={50: 1})] == [
        "hotspots/51x51/64", "uniform/51x51/64", "campus_blocks/51x51/64"]  # SCALE_GRID_FAMILIES
    with pytest.raises(ValueError, match="families"):
        scale_cells(["nope"])
    fewer = scale_cells(["ring", "spiral"], grids=((10, (2,)), (50, (64,))), n_uds={10: 1, 50: 1},
                        grid_families={50: ("spiral",)})
    assert [c.column for c in fewer] == ["ring/11x11/2", "spiral/11x11/2", "spiral/51x51/64"]
    with pytest.raises(ValueError, match="more UAVs than intersections"):
        scale_cells(["ring"], grids=((4, (30,)),), n_uds={4: 1})


def test_trained_cells_follow_the_runs_hyperparameters():
    cells = scale_cells(["ring"], grids=((10, (2, 8)), (14, (12,)), (20, (12,))), n_uds={10: 1, 14: 1, 20: 1})
    run = {"hyperparams": {"grid_cells": [10, 14], "n_uavs": [2, 3, 4, 5, 6]}}
    assert trained_cells(run, cells) == {"ring/11x11/2", "ring/15x15/12"}  # 6 per km^2 x 1.96 km^2
    assert scale_column("ring", MUNConfig(grid_cells=20, n_uavs=12)) == "ring/21x21/12"


def test_scale_summary_per_scenario():
    def row(name, means):
        return {"name": name, "cells": {c: {"mean": m, "pct_best_known": 100.0 * m / 10.0,
                                            "per_ud": [m - 1, m, m + 1]} for c, m in means.items()}}

    columns = {"a/11x11/2": {"grid_m": 11, "n_uavs": 2, "ud_family": "a"},
               "b/11x11/2": {"grid_m": 11, "n_uavs": 2, "ud_family": "b"}}
    results = {"columns": columns, "rows": [row("K-means", {"a/11x11/2": 6, "b/11x11/2": 8}),
                                            row("greedy", {"a/11x11/2": 9, "b/11x11/2": 9}),
                                            row("best known", {"a/11x11/2": 10, "b/11x11/2": 10}),
                                            row("policy", {"a/11x11/2": 9, "b/11x11/2": 8})]}
    s = scale_summary(results, {"policy": {"a/11x11/2"}})
    p = s["rows"]["policy"]["11x11/2"]
    assert p["pct_best_known"] == pytest.approx(85.0)
    assert p["pct_greedy"] == pytest.approx(100 * 17 / 18)
    assert p["families_beating_kmeans"] == ["a"] and p["trained"]
    assert not s["rows"]["greedy"]["11x11/2"]["trained"]


# ----------------------------------------------------------------------------- one model, every size
@pytest.fixture(scope="module")
def window_model(tmp_path_factory):
    """An (untrained) window model saved as a run would save it: model zip + config.yaml."""
    from sb3_mun.dqn.dqn import build_dqn
    from sb3_mun.policies.resnet import arch_kwargs

    run = tmp_path_factory.mktemp("window_run")
    cfg = MUNConfig.preset("general")
    model = build_dqn(cfg, dict(arch_kwargs("local"), channels=8, head_channels=4, features_dim=16), seed=0)
    model.save(run / "best_model.zip")
    (run / "config.yaml").write_text(yaml.safe_dump({"mun": cfg.to_dict(), "settings": ["general"],
                                                     "hyperparams": {"grid_cells": [10], "n_uavs": [2, 4]}}))
    return run


@pytest.mark.parametrize("n_uavs,grid_cells", [(2, 10), (12, 20), (64, 50)])
def test_load_model_and_replace_fly_every_size(window_model, n_uavs, grid_cells):
    from sb3_mun.evaluation.loading import load_model
    from sb3_mun.evaluation.rollout import rollout

    model, cfg = load_model(window_model)
    assert cfg.derived_fields == ("heatmap_n", "episode_steps")
    scenario = dataclasses.replace(cfg, n_uavs=n_uavs, grid_cells=grid_cells)
    assert scenario.heatmap_n == 10 * grid_cells + 1 and scenario.episode_steps == 3 * grid_cells
    users = scale_cells(["spiral"], grids=((grid_cells, (n_uavs,)),), n_uds={grid_cells: 1},
                        grid_families={})[0].uds[0]
    ep = rollout(model, scenario, users)
    assert ep.positions.shape == (scenario.episode_steps + 1, n_uavs, 2)
    assert ep.positions.min() >= 0 and ep.positions.max() <= scenario.grid_m - 1
    assert 0 <= ep.final_served <= len(users)


def test_scale_restarts_one_descent_for_large_fleets():
    from sb3_mun.evaluation.benchmarks.scale import ONE_DESCENT_FROM_UAVS, scale_restarts

    assert scale_restarts(MUNConfig(n_uavs=10)) == 20 and ONE_DESCENT_FROM_UAVS == 12
    assert scale_restarts(MUNConfig(grid_cells=30, n_uavs=ONE_DESCENT_FROM_UAVS)) == 1


def test_evaluate_scale_cli(window_model, tmp_path, capsys):
    import json

    from sb3_mun.cli.evaluate import main

    model = str(window_model / "best_model.zip")
    assert main(["--scale", "--model", model, "--scale-grids", "10:x"]) == 2
    assert "--scale-grids" in capsys.readouterr().err
    assert main(["--scale", "--model", model, "--scale-n-uds", "0"]) == 2
    assert main(["--scale", "--benchmark", "--model", model]) == 2
    out = tmp_path / "ev"
    assert main(["--scale", "--model", model, "--scale-grids", "10:2,12:3", "--scale-n-uds", "2",
                 "--scale-families", "spiral", "--out", str(out), "--no-cache"]) == 0
    results = json.loads((out / "scale" / "results.json").read_text())
    assert list(results["columns"]) == ["spiral/11x11/2", "spiral/13x13/3"]
    assert results["columns"]["spiral/13x13/3"]["grid_m"] == 13
    assert set(results["summary"]["rows"]) == {"K-means", "best response", "greedy", "best known", "random",
                                               "window_run0"}
    assert results["summary"]["rows"]["window_run0"]["11x11/2"]["trained"]
    assert not results["summary"]["rows"]["window_run0"]["13x13/3"]["trained"]
    assert "13x13/3" in capsys.readouterr().out
