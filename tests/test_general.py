"""The general policy's plumbing: distinct starts, the stream env, the extractor's coordinate
channels, the benchmark cells and summary, and tiny runs of both training methods."""

from __future__ import annotations

import dataclasses
import json

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml

from sb3_mun.common.statistics import paired_difference, summarize
from sb3_mun.config import MUNConfig
from sb3_mun.core.geometry import random_start_positions
from sb3_mun.envs.mun_env import MUNParallelEnv
from sb3_mun.evaluation.rollout import start_positions_for
from sb3_mun.evaluation.benchmarks.ud import benchmark_cells, benchmark_summary, format_benchmark
from sb3_mun.policies import ResNetExtractor, arch_kwargs
from sb3_mun.uds import HELD_OUT_FAMILIES, sample_stream_ud


def test_start_intersections_are_distinct():
    rng = np.random.default_rng(0)
    for n in (1, 2, 6, 121):
        pos = random_start_positions(rng, n, 11)
        assert len({tuple(p) for p in pos}) == n
        assert pos.min() >= 0 and pos.max() <= 10
    with pytest.raises(ValueError, match="n_uavs=122"):
        random_start_positions(rng, 122, 11)
    cfg = MUNConfig(n_uavs=6)
    for k in range(200):
        assert len({tuple(p) for p in start_positions_for(cfg, 0, k)}) == 6
    env = MUNParallelEnv(cfg)
    for seed in range(100):
        env.reset(seed=seed)
        assert len({tuple(p) for p in env.uav_positions}) == 6


def test_env_draws_a_fresh_stream_ud_each_episode():
    env = MUNParallelEnv(MUNConfig(n_uavs=4), ud_sampler=lambda rng: sample_stream_ud(rng)[0])
    env.reset(seed=1)
    sizes, first = set(), env.users_xy.copy()
    for _ in range(5):
        sizes.add(len(env.users_xy))
        obs, *_ = env.step({a: 4 for a in env.agents})
        env.reset()
    assert len(sizes) > 1  # user counts vary
    env.reset(seed=1)
    assert np.array_equal(env.users_xy, first)  # a reseed replays the stream
    with pytest.raises(ValueError, match="ud_sampler"):
        MUNParallelEnv(MUNConfig(), ud_sampler=3)


def test_coordinate_channels():
    space = gym.spaces.Box(0.0, 1.0, (3, 11, 11), np.float32)
    ex = ResNetExtractor(space, **arch_kwargs("general"))
    assert ex.cnn[0].in_channels == 5
    assert torch.allclose(ex.coords[0, 0, :, 0], torch.linspace(-1, 1, 11))
    assert torch.allclose(ex.coords[0, 1, 0, :], torch.linspace(-1, 1, 11))
    ex.eval()
    x = torch.rand(4, 3, 11, 11)
    with torch.no_grad():
        a = ex(x)
        ex.to(memory_format=torch.channels_last)
        b = ex(x.contiguous(memory_format=torch.channels_last))
    assert a.shape == (4, 256)
    assert torch.allclose(a, b, atol=1e-5)
    # the state dict of a saved model holds no coordinate buffer (it is rebuilt)
    assert not any("coords" in k for k in ex.state_dict())
    with pytest.raises(ValueError, match="coord_channels"):
        ResNetExtractor(space, coord_channels=1)


def test_paired_difference_hand_computed():
    # differences 1, 2, 3: mean 2, s = 1, t(0.975, 2) = 4.302653
    d = paired_difference([3, 5, 7], [2, 3, 4])
    assert d["mean"] == pytest.approx(2.0)
    assert d["ci95"] == pytest.approx(4.302653 / np.sqrt(3), rel=1e-5)
    assert d["beyond"] == 0
    d = paired_difference([10, 11, 12, 10], [1, 1, 1, 1])
    assert d["beyond"] == 1
    assert summarize([1, 2], kmeans=[2, 3])["paired_diff_kmeans"]["mean"] == pytest.approx(-1.0)


def test_benchmark_cells_mark_held_out_families():
    cells = benchmark_cells(["ring", "spiral"], [2, 6], n_uds=2)
    assert [c.column for c in cells] == ["ring/2", "ring/6", "spiral/2", "spiral/6"]
    assert [c.held_out for c in cells] == [False, False, True, True]
    assert cells[0].uds is cells[1].uds or all(np.array_equal(a, b) for a, b in zip(cells[0].uds, cells[1].uds))
    assert cells[1].cfg.n_uavs == 6 and cells[1].ud_family == "ring"
    with pytest.raises(ValueError, match="families"):
        benchmark_cells(["moon"])
    with pytest.raises(ValueError, match="n_uavs"):
        benchmark_cells(["ring"], [0])


def _fake_results():
    cols = {"a/2": {"ud_family": "a", "n_uavs": 2}, "a/3": {"ud_family": "a", "n_uavs": 3},
            "spiral/2": {"ud_family": "spiral", "n_uavs": 2}, "spiral/3": {"ud_family": "spiral", "n_uavs": 3}}

    def row(name, means, pcts, beyond=None):
        return {"name": name, "kind": "x", "cells": {
            c: {"mean": m, "pct_best_known": p,
                "paired_diff_kmeans": {"mean": 0, "ci95": 1, "beyond": b} if beyond else None}
            for c, m, p, b in zip(cols, means, pcts, beyond or [0] * 4)}}

    return {"columns": cols, "rows": [
        row("K-means", [10, 20, 30, 40], [50, 100, 75, 100]),
        row("policy", [20, 20, 40, 40], [100, 100, 100, 100], beyond=[1, 0, 1, 0]),
        row("best known", [20, 20, 40, 40], [100, 100, 100, 100])]}


def test_benchmark_summary_hand_computed():
    s = benchmark_summary(_fake_results())
    assert s["weak_kmeans_cells"] == ["a/2", "spiral/2"]  # K-means > 1 user below best known
    km = s["rows"]["K-means"]
    assert km["pct_best_known_per_family"] == {"a": 75.0, "spiral": 87.5}
    assert km["pct_best_known"] == pytest.approx(81.25)
    assert km["worst_family"] == "a" and km["held_out_pct"] == 87.5
    assert km["pct_best_known_per_n_uavs"] == {"2": 62.5, "3": 100.0}
    assert s["rows"]["policy"]["beats_kmeans_beyond_ci"] == 2
    text = format_benchmark(_fake_results())
    assert "spiral *" in text and "81.2" in text
    assert "spiral" in HELD_OUT_FAMILIES


#: hyperparameters of a tiny run on the stream, each method's
TINY = {"teacher": dict(first_round_uds=8, uds_per_round=4, gradient_steps=3, n_val_uds=5, eval_every_s=1.0,
                        batch_size=16),
        "dqn": dict(learning_starts=50, batch_size=16, n_val_uds=5, eval_every_s=1.0)}


@pytest.mark.parametrize("method", ["teacher", "dqn"])
def test_tiny_general_run_gives_a_model_for_every_uav_count(tmp_path, monkeypatch, method):
    from sb3_mun.evaluation.loading import load_model
    from sb3_mun.evaluation.rollout import rollout_many
    from sb3_mun.experiment.manager import TrainConfig, train

    monkeypatch.setenv("SB3_MUN_CACHE", str(tmp_path / "cache"))
    run = tmp_path / "run"
    budget = dict(max_minutes=0.05) if method == "teacher" else dict(total_timesteps=400)
    config = TrainConfig(settings=["general"], method=method, run_dir=run, n_jobs=1, verbose=0,
                         progress_bar=False, overrides=TINY[method], **budget)
    out = train(config)
    assert (run / "best_model.zip").is_file() and (run / "final_model.zip").is_file()
    rows = [json.loads(line) for line in (run / "evaluations.jsonl").read_text().splitlines()]
    assert rows and all(0.0 <= r["frac_best_known"] <= 1.0 + 1e-9 for r in rows)
    assert out.method == method and out.score_name == "frac_best_known" and out.eval_pool == "stream-val"
    assert out.best_score == max(r["frac_best_known"] for r in rows)
    conf = yaml.safe_load((run / "config.yaml").read_text())
    assert conf["method"] == method and conf["n_uavs"] == [2, 3, 4, 5, 6] and conf["settings"] == ["general"]
    assert conf["hyperparams"]["batch_size"] == 16 and conf["eval_pool"] == "stream-val"
    model, cfg = load_model(run / "best_model.zip")
    users = sample_stream_ud(np.random.default_rng(0))[0]
    for k in (2, 3, 4, 5, 6):
        ep = rollout_many(model, dataclasses.replace(cfg, n_uavs=k), [users])[0]
        assert ep.positions.shape == (cfg.episode_steps + 1, k, 2)
        assert 0 <= ep.final_served <= min(len(users), 20 * k)
    with pytest.raises(FileExistsError, match="already holds a run"):
        train(dataclasses.replace(config))


def test_evaluate_cli_scores_the_benchmark(tmp_path, monkeypatch):
    from sb3_mun.cli.evaluate import main

    monkeypatch.setenv("SB3_MUN_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "ev"
    args = ["--model", "models/setting123_hm", "--benchmark-only", "--benchmark-n-uds", "2",
            "--benchmark-families", "ring,spiral", "--benchmark-n-uavs", "2,4", "--out", str(out)]
    assert main(args) == 0
    res = json.loads((out / "benchmark" / "results.json").read_text())
    assert list(res["columns"]) == ["ring/2", "ring/4", "spiral/2", "spiral/4"]
    assert res["columns"]["spiral/4"]["held_out"] is True
    names = [r["name"] for r in res["rows"]]
    assert names == ["K-means", "setting123_hm", "best response", "greedy", "best known", "random"]  # no + sym
    assert set(res["summary"]["rows"]) == set(names)
    assert not (out / "results.json").exists()  # --benchmark-only: no Table II


@pytest.mark.parametrize("extra, message", [
    (["--benchmark-only", "--no-benchmark"], "contradict"),
    (["--benchmark", "--benchmark-n-uavs", "2,x"], "--benchmark-n-uavs"),
    (["--benchmark", "--benchmark-n-uavs", "7"], "--benchmark-n-uavs=[7]"),
    (["--benchmark", "--benchmark-families", "moon"], "--benchmark-families=['moon']"),
    (["--benchmark", "--benchmark-n-uds", "0"], "--benchmark-n-uds=0"),
])
def test_evaluate_cli_refuses_bad_benchmark_options(tmp_path, capsys, extra, message):
    from sb3_mun.cli.evaluate import main

    code = main(["--model", "models/setting1_hm", "--setting", "setting1", "--n-uds", "1",
                 "--out", str(tmp_path / "ev")] + extra)
    assert code == 2
    assert message in capsys.readouterr().err
