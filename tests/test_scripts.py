"""The result scripts' logic in the package (fast, on hand-made inputs): the heatmap sweep's
density-greedy placement and the trained sweep's command lines
(sb3_mun.evaluation.benchmarks.heatmap_sweeps), the training-cost table
(sb3_mun.evaluation.tables.training), the reward landscape's climb
(sb3_mun.evaluation.benchmarks.reward_landscape) and paired differences (sb3_mun.evaluation.paired);
the scripts themselves run as processes."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from sb3_mun.cli import train as train_cli
from sb3_mun.common.statistics import paired_comparison
from sb3_mun.config import MUNConfig
from sb3_mun.core.geometry import coverage_stencil
from sb3_mun.evaluation.benchmarks import heatmap_sweeps as hs
from sb3_mun.evaluation import paired as pr
from sb3_mun.evaluation.benchmarks import reward_landscape as land
from sb3_mun.evaluation.tables import training as tc

ROOT = Path(__file__).resolve().parent.parent


def test_density_greedy_covers_the_peaks():
    cfg = MUNConfig()  # 11 x 11 intersections, 100 m apart; coverage radius 202 m
    stencil = coverage_stencil(cfg)
    density = np.zeros((11, 11))
    density[2, 2], density[8, 7] = 5.0, 3.0  # two isolated peaks, the first one heavier
    placed = hs.density_greedy(density, stencil, 2)
    assert stencil[tuple(placed[0])][2, 2] and not stencil[tuple(placed[0])][8, 7]
    assert stencil[tuple(placed[1])][8, 7]
    # a third UAV adds nothing, but is still placed inside the area
    third = hs.density_greedy(density, stencil, 3)[2]
    assert ((0 <= third) & (third < 11)).all()


def run_script(name, *args):
    """``python scripts/<name> args...``: its exit status and output."""
    return subprocess.run([sys.executable, str(ROOT / "scripts" / name), *args], capture_output=True, text=True,
                          timeout=300)


def write_evals(folder: Path, rows):
    folder.mkdir()
    (folder / "evaluations.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows) + '{"torn')


def test_training_cost_reach_and_best(tmp_path):
    rows = [{"timesteps": 30_000 * k, "wall_s": 600.0 * k, "served_final": v, "kmeans": 49.0}
            for k, v in enumerate([30.0, 45.0, 49.5, 48.0, 51.0], start=1)]
    write_evals(tmp_path / "run", rows)
    c = tc.cost(tmp_path / "run")
    assert c["reach_steps"] == 90_000 and c["reach_min"] == pytest.approx(30.0)
    assert c["best"] == 51.0 and c["best_steps"] == 150_000
    assert c["end_min"] == pytest.approx(50.0)
    assert "| run |" in tc.cost_table([c]) and "30 min, 90k steps" in tc.cost_table([c])
    assert c["pool"] == "?"  # no config.yaml: the pool is unknown
    (tmp_path / "run" / "config.yaml").write_text(yaml.safe_dump({"settings": ["setting1"]}))
    assert tc.cost(tmp_path / "run")["pool"] == "?"  # a config without eval_pool: unknown
    (tmp_path / "run" / "config.yaml").write_text(yaml.safe_dump({"eval_pool": "val"}))
    assert "| 49.00 (val) |" in tc.cost_table([tc.cost(tmp_path / "run")])


def test_training_cost_not_reached_and_bad_folder(tmp_path):
    write_evals(tmp_path / "slow", [{"timesteps": 1000, "wall_s": 60.0, "served_final": 40.0, "kmeans": 49.0}])
    assert "not reached" in tc.cost_table([tc.cost(tmp_path / "slow")])
    with pytest.raises(ValueError, match="no evaluations.jsonl"):
        tc.cost(tmp_path / "missing")
    proc = run_script("training_cost.py", str(tmp_path / "missing"))
    assert proc.returncode == 2 and "no evaluations.jsonl" in proc.stderr


def test_reward_landscape_climb_stops_at_a_local_optimum():
    """A lone UAV next to a lone cluster climbs onto it; far from it the reward is flat and the
    climb stays (the myopic limit the script measures); climbs serve a valid count."""
    from sb3_mun.envs.mun_env import MUNParallelEnv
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


def test_trained_heatmap_sweep_commands_and_errors(tmp_path):
    """Each point's train.py arguments parse as valid scenario overrides; finished points are
    skipped; scoring without the runs, or with an unknown point, exits 2."""
    (tmp_path / "default").mkdir()
    (tmp_path / "default" / "final_model.zip").write_bytes(b"")
    cmds = hs.train_commands(tmp_path, 1234, list(hs.POINTS))
    names = [Path(c[-1]).name for c in cmds]
    assert names == [n for n in hs.POINTS if n != "default"]
    parser = train_cli.build_parser()
    for cmd in cmds:
        assert cmd[1:4] == ["-u", "-m", "sb3_mun.cli.train"]
        args = parser.parse_args(cmd[4:])
        assert args.setting == "setting1" and args.total_timesteps == 1234 and args.threads == 1
        MUNConfig.preset("setting1", **train_cli.parse_params(args.mun, "--mun"))  # valid fields
    changed = {Path(c[-1]).name: c[4:] for c in cmds}
    assert "coh_r_m=200" in changed["coh_r_200m"] and "non_hm" in changed["non_hm"]
    assert train_cli.parse_params(parser.parse_args(changed["episodes_per_ud_150"]).params) == {
        "episodes_per_ud": 150}
    proc = run_script("heatmap_sweep_trained.py", "--run-root", str(tmp_path / "none"), "--points", "default")
    assert proc.returncode == 2 and "run with --train" in proc.stderr
    proc = run_script("heatmap_sweep_trained.py", "--points", "default,nope")
    assert proc.returncode == 2 and "'nope'" in proc.stderr


def test_atomic_write_csv_round_trip_and_errors(tmp_path):
    """The result scripts' CSV writer: header from the first row, values read back as written,
    no temporary file left, and an empty table refused by name."""
    import csv

    from sb3_mun.common.files import atomic_write_csv

    rows = [{"row": "K-means", "mean": 49.6}, {"row": "best known", "mean": 56.65}]
    path = tmp_path / "table.csv"
    atomic_write_csv(path, rows)
    with open(path, newline="") as fh:
        back = list(csv.DictReader(fh))
    assert back == [{"row": "K-means", "mean": "49.6"}, {"row": "best known", "mean": "56.65"}]
    assert [p.name for p in tmp_path.iterdir()] == ["table.csv"]
    with pytest.raises(ValueError, match="table.csv"):
        atomic_write_csv(path, [])


def test_paired_difference_hand_computed():
    """d = a - b = (2, 0, 3): mean 5/3, s = sqrt(7/3), half-width t_{0.975,2} s / sqrt(3); for 2
    degrees of freedom the two-sided p-value is 1 - t / sqrt(t^2 + 2), t = mean / (s / sqrt(3))."""
    out = paired_comparison([3, 5, 7], [1, 5, 4])
    s = np.sqrt(7 / 3)
    t = (5 / 3) / (s / np.sqrt(3))
    assert out["mean"] == pytest.approx(5 / 3)
    assert out["ci95"] == pytest.approx(4.302652729911275 * s / np.sqrt(3))
    assert (out["wins"], out["ties"], out["losses"], out["n"]) == (2, 1, 0, 3)
    assert out["p"] == pytest.approx(1 - t / np.sqrt(t * t + 2))
    assert paired_comparison([4, 4], [4, 4])["p"] is None  # no spread: no test
    with pytest.raises(ValueError, match="the same UDs"):
        paired_comparison([1, 2, 3], [1, 2])


def test_paired_compare_rows_and_errors(tmp_path):
    cell = lambda v: {"per_ud": v, "mean": float(np.mean(v))}  # noqa: E731
    results = {"columns": {"teS1": {}, "teS3": {}},
               "rows": [{"name": "A", "cells": {"teS1": cell([50, 52]), "teS3": cell([80, 79])}},
                        {"name": "K-means", "cells": {"teS1": cell([49, 52]), "teS3": cell([80, 81])}}]}
    rows = pr.compare_rows(results, "A", "K-means")
    assert [r["column"] for r in rows] == ["teS1", "teS3"]
    assert rows[0]["mean"] == pytest.approx(0.5) and rows[1]["mean"] == pytest.approx(-1.0)
    assert "| teS3 | 2 | -1.00 ± " in pr.paired_table("A", "K-means", rows)
    with pytest.raises(ValueError, match="row 'B' is not in the results"):
        pr.compare_rows(results, "A", "B")
    with pytest.raises(ValueError, match="column 'vaS1'"):
        pr.compare_rows(results, "A", "K-means", ["vaS1"])
    path = tmp_path / "results.json"
    path.write_text(json.dumps(results))
    proc = run_script("paired.py", str(path), "A", "K-means", "--columns", "teS1")
    assert proc.returncode == 0 and "| teS1 | 2 | +0.50 ± " in proc.stdout
    proc = run_script("paired.py", str(tmp_path / "none.json"), "A", "K-means")
    assert proc.returncode == 2 and "does not exist" in proc.stderr
