"""The result scripts' logic: the heatmap sweep's density-greedy placement, the trained
sweep's command lines, the training-cost table and the reward landscape's climb (fast, on
hand-made inputs)."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from sb3_mun.config import MUNConfig
from sb3_mun.envs.mun_env import coverage_stencil

ROOT = Path(__file__).resolve().parent.parent


def load_script(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_density_greedy_covers_the_peaks():
    sweep = load_script("heatmap_sweep")
    cfg = MUNConfig()  # 11 x 11 intersections, 100 m apart; coverage radius 202 m
    stencil = coverage_stencil(cfg)
    density = np.zeros((11, 11))
    density[2, 2], density[8, 7] = 5.0, 3.0  # two isolated peaks, the first one heavier
    placed = sweep.density_greedy(density, stencil, 2)
    assert stencil[tuple(placed[0])][2, 2] and not stencil[tuple(placed[0])][8, 7]
    assert stencil[tuple(placed[1])][8, 7]
    # a third UAV adds nothing, but is still placed inside the area
    third = sweep.density_greedy(density, stencil, 3)[2]
    assert ((0 <= third) & (third < 11)).all()


def write_evals(folder: Path, rows):
    folder.mkdir()
    (folder / "evaluations.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows) + '{"torn')


def test_training_cost_reach_and_best(tmp_path):
    tc = load_script("training_cost")
    rows = [{"timesteps": 30_000 * k, "wall_s": 600.0 * k, "served_final": v, "kmeans": 49.0}
            for k, v in enumerate([30.0, 45.0, 49.5, 48.0, 51.0], start=1)]
    write_evals(tmp_path / "run", rows)
    c = tc.cost(tmp_path / "run")
    assert c["reach_steps"] == 90_000 and c["reach_min"] == pytest.approx(30.0)
    assert c["best"] == 51.0 and c["best_steps"] == 150_000
    assert c["end_min"] == pytest.approx(50.0)
    assert "| run |" in tc.table([c]) and "30 min, 90k steps" in tc.table([c])
    assert c["pool"] == "?"  # no config.yaml: the pool is unknown
    (tmp_path / "run" / "config.yaml").write_text(yaml.safe_dump({"settings": ["setting1"]}))
    assert tc.cost(tmp_path / "run")["pool"] == "test"  # a run from before the validation pool
    (tmp_path / "run" / "config.yaml").write_text(yaml.safe_dump({"eval_pool": "val"}))
    assert "| 49.00 (val) |" in tc.table([tc.cost(tmp_path / "run")])


def test_training_cost_not_reached_and_bad_folder(tmp_path, capsys):
    tc = load_script("training_cost")
    write_evals(tmp_path / "slow", [{"timesteps": 1000, "wall_s": 60.0, "served_final": 40.0, "kmeans": 49.0}])
    assert "not reached" in tc.table([tc.cost(tmp_path / "slow")])
    assert tc.main([str(tmp_path / "missing")]) == 2
    assert "no evaluations.jsonl" in capsys.readouterr().err


def test_reward_landscape_climb_stops_at_a_local_optimum():
    """A lone UAV next to a lone cluster climbs onto it; far from it the reward is flat and the
    climb stays (the myopic limit the script measures); climbs serve a valid count."""
    land = load_script("reward_landscape")
    from sb3_mun.envs.mun_env import MUNParallelEnv
    from sb3_mun.envs.reward import apply_moves
    cfg = MUNConfig()
    rng = np.random.default_rng(0)
    users = np.clip(rng.normal([750.0, 250.0], 40.0, size=(20, 2)), 0, 1000)
    env = MUNParallelEnv(dataclasses.replace(cfg, n_uavs=1, n_scattered=0, hotspot_sizes=(20,)))
    far, near = np.array([[1, 9]]), np.array([[5, 4]])
    env.reset(seed=0, options={"users": users, "uav_positions": far})
    assert env.score_placement(far)[1] == 0 and env.score_placement(near)[1] == 0
    assert land.climb(env, far, team=False) == 0      # no gradient 700 m away
    assert land.climb(env, near, team=False) == 20    # the heatmap pulls it onto the cluster
    env3 = MUNParallelEnv(cfg)
    users3 = rng.uniform(0, 1000, size=(cfg.n_users, 2))
    start3 = np.array([[0, 0], [5, 5], [10, 0]])
    env3.reset(seed=0, options={"users": users3, "uav_positions": start3})
    for team in (False, True):
        served = land.climb(env3, start3, team=team, max_rounds=500)
        assert 0 < served <= cfg.n_users
    assert land.label({}) == "default" and land.label({"alpha3": 5.0, "broad_r": 2}) == "alpha3=5, broad_r=2"


def test_trained_heatmap_sweep_commands_and_errors(tmp_path, capsys):
    """Each point's train.py arguments parse as valid scenario overrides; finished points are
    skipped; scoring without the runs, or with an unknown point, exits 2."""
    hs = load_script("heatmap_sweep_trained")
    import train as train_cli

    (tmp_path / "default").mkdir()
    (tmp_path / "default" / "final_model.zip").write_bytes(b"")
    cmds = hs.train_commands(tmp_path, 1234, list(hs.POINTS))
    names = [Path(c[-1]).name for c in cmds]
    assert names == [n for n in hs.POINTS if n != "default"]
    parser = train_cli.build_parser()
    for cmd in cmds:
        args = parser.parse_args(cmd[3:])
        assert args.setting == "setting1" and args.total_timesteps == 1234 and args.threads == 1
        MUNConfig.preset("setting1", **train_cli.parse_params(args.mun, "--mun"))  # valid fields
    changed = {Path(c[-1]).name: c[3:] for c in cmds}
    assert "coh_r_m=200" in changed["coh_r_200m"] and "non_hm" in changed["non_hm"]
    assert train_cli.parse_params(parser.parse_args(changed["episodes_per_ud_150"]).params) == {
        "episodes_per_ud": 150}
    assert hs.main(["--run-root", str(tmp_path / "none"), "--points", "default"]) == 2
    assert "run with --train" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        hs.main(["--points", "default,nope"])
    assert exc.value.code == 2


def test_atomic_write_csv_round_trip_and_errors(tmp_path):
    """The result scripts' CSV writer: header from the first row, values read back as written,
    no temporary file left, and an empty table refused by name."""
    import csv

    from sb3_mun.io_utils import atomic_write_csv

    rows = [{"row": "K-means", "mean": 49.6}, {"row": "best known", "mean": 56.65}]
    path = tmp_path / "table.csv"
    atomic_write_csv(path, rows)
    with open(path, newline="") as fh:
        back = list(csv.DictReader(fh))
    assert back == [{"row": "K-means", "mean": "49.6"}, {"row": "best known", "mean": "56.65"}]
    assert [p.name for p in tmp_path.iterdir()] == ["table.csv"]
    with pytest.raises(ValueError, match="table.csv"):
        atomic_write_csv(path, [])
