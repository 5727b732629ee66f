"""Evaluation under another channel: ``evaluate.py --mun`` and the cross-channel benchmark
(``evaluate.py --channels``), their cells, baselines and rollouts, the paper's channel
unchanged UD by UD, bad channels, and the committed ``results/channel_benchmark.json``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sb3_mun.config import MUNConfig
from sb3_mun.evaluation.cells import PHYSICS_FIELDS, channel_of, channel_text, check_physics, make_cells, \
    model_cell_cfg
from sb3_mun.evaluation.benchmarks.channels import (
    CHANNEL_NAMES,
    CHANNEL_N_UDS,
    CROSS_CHANNELS,
    channel_cells,
    channel_summary,
    cross_channels,
    excess_loss_range_db,
)
from sb3_mun.evaluation.benchmarks.ud import benchmark_cells

ROOT = Path(__file__).resolve().parents[1]
GENERAL = ROOT / "models" / "general"
COMMITTED = ROOT / "results" / "channel_benchmark.json"
HIGH_RISE = {"channel": "al_hourani", "channel_env": "high_rise"}


# ----------------------------------------------------------------------------- cells
def test_physics_reach_the_cells_and_the_model_config():
    cells = benchmark_cells(["ring"], [2, 3], n_uds=2, physics=HIGH_RISE)
    paper = benchmark_cells(["ring"], [2, 3], n_uds=2)
    for c, p in zip(cells, paper):
        assert (c.cfg.channel, c.cfg.channel_env) == ("al_hourani", "high_rise")
        assert all(np.array_equal(a, b) for a, b in zip(c.uds, p.uds))  # the same UDs
        model_cfg = MUNConfig.preset("general", channel="paper")
        assert channel_of(model_cell_cfg(model_cfg, c.cfg)) == channel_of(c.cfg)  # the cell's channel
    t2 = make_cells(["setting1"], ["test"], n_uds=1, physics={"shadowing_db": 4})
    assert t2[0].cfg.shadowing_db == 4.0 and isinstance(t2[0].cfg.shadowing_db, float)
    assert [c.cfg.channel for c in channel_cells(CROSS_CHANNELS[4], ["road"], [2], 1)] == ["al_hourani"]


def test_check_physics_names_the_field():
    assert check_physics(None) == {} and check_physics({"altitude_m": 300}) == {"altitude_m": 300.0}
    with pytest.raises(ValueError, match="'n_uavs': not a physics field"):
        check_physics({"n_uavs": 3})
    with pytest.raises(ValueError, match=r"MUNConfig\.channel="):
        check_physics({"channel": "moon"})
    with pytest.raises(ValueError, match=r"MUNConfig\.channel_env="):
        check_physics({"channel": "al_hourani"})
    assert "altitude_m" in PHYSICS_FIELDS and "coh_r_m" not in PHYSICS_FIELDS


def test_channel_text():
    assert channel_text(channel_of(MUNConfig())) == "paper"
    assert channel_text(channel_of(MUNConfig(**HIGH_RISE))) == "al_hourani high_rise (expected)"
    assert channel_text(channel_of(MUNConfig(shadowing_db=4.0, channel_seed=3))) == \
        "paper, shadowing 4 dB, channel seed 3"


def test_cross_channels_and_their_excess_loss():
    assert CHANNEL_NAMES[0] == "paper" and CROSS_CHANNELS[0].physics == {}
    assert [c.name for c in cross_channels(["high_rise", "paper"])] == ["paper", "high_rise"]
    with pytest.raises(ValueError, match="moon"):
        cross_channels(["moon"])
    for c in CROSS_CHANNELS:
        MUNConfig(**c.physics)  # every channel is a valid scenario
    # docs/model.md's table: excess loss at 350 m, nadir to the coverage edge
    expected = {"paper": (1.0, 1.0), "suburban": (0.1, 0.1), "urban": (1.0, 1.06), "dense_urban": (1.65, 2.85),
                "high_rise": (7.13, 23.36), "urban_shadowing": (1.0, 1.06)}
    for c in CROSS_CHANNELS:
        if c.name in expected:
            ex = excess_loss_range_db(c.physics)
            assert (round(ex["nadir"], 2), round(ex["edge"], 2)) == pytest.approx(expected[c.name], abs=0.006)


# ----------------------------------------------------------------------------- the CLI
def _spy(monkeypatch):
    """Record the config of every baseline placement and every rollout of the evaluation loop."""
    from sb3_mun.evaluation import loop

    seen = {"baselines": [], "rollouts": []}
    place, roll = loop.baseline_placements, loop.rollout_network_and_controller

    def baseline_placements(cfg, *a, **k):
        seen["baselines"].append(cfg)
        return place(cfg, *a, **k)

    def rollout_network_and_controller(policy, cfg, *a, **k):
        seen["rollouts"].append(cfg)
        return roll(policy, cfg, *a, **k)

    monkeypatch.setattr(loop, "baseline_placements", baseline_placements)
    monkeypatch.setattr(loop, "rollout_network_and_controller", rollout_network_and_controller)
    return seen


def test_channels_cli_runs_cells_baselines_and_rollouts_under_the_channel(tmp_path, monkeypatch, capsys):
    from sb3_mun.cli.evaluate import main

    monkeypatch.setenv("SB3_MUN_CACHE", str(tmp_path / "cache"))
    seen = _spy(monkeypatch)
    out = tmp_path / "ev"
    assert main(["--channels", "high_rise", "--model", str(GENERAL), "--benchmark-families", "ring",
                 "--benchmark-n-uds", "2", "--benchmark-n-uavs", "3", "--n-jobs", "1", "--out", str(out)]) == 0
    assert seen["baselines"] and seen["rollouts"]
    for cfg in seen["baselines"] + seen["rollouts"]:
        assert (cfg.channel, cfg.channel_env, cfg.n_uavs) == ("al_hourani", "high_rise", 3)
    data = json.loads((out / "channels" / "results.json").read_text())
    assert list(data["channels"]) == ["high_rise"] and data["protocol"]["n_uds_per_family"] == 2
    results = data["channels"]["high_rise"]["results"]
    assert results["protocol"]["channel"] == channel_of(MUNConfig(**HIGH_RISE))
    assert [r["name"] for r in results["rows"]] == ["K-means", "general", "general (network)", "best response",
                                                    "greedy", "best known", "random"]
    assert results["rows"][1]["path"] == "models/general/best_model.zip"
    # the baselines are those placed under the channel
    from sb3_mun.placements.cache import baseline_placements

    cell = channel_cells(CROSS_CHANNELS[CHANNEL_NAMES.index("high_rise")], ["ring"], [3], 2)[0]
    base = baseline_placements(cell.cfg, cell.uds, None, ("greedy",))
    greedy = next(r for r in results["rows"] if r["name"] == "greedy")
    assert greedy["cells"]["ring/3"]["per_ud"] == base["greedy"]["served"].tolist()
    s = data["summary"]["rows"]["high_rise"]
    assert set(s["pct_best_known"]) >= {"K-means", "general", "greedy", "best known"} and "general" in s["pct_greedy"]
    assert "Al-Hourani high-rise" in capsys.readouterr().out


def test_mun_option_runs_the_ud_benchmark_under_the_channel(tmp_path, monkeypatch):
    from sb3_mun.cli.evaluate import main

    monkeypatch.setenv("SB3_MUN_CACHE", str(tmp_path / "cache"))
    seen = _spy(monkeypatch)
    out = tmp_path / "ev"
    assert main(["--benchmark-only", "--model", str(GENERAL), "--mun", "channel=al_hourani", "channel_env=urban",
                 "shadowing_db=4", "--benchmark-families", "road", "--benchmark-n-uds", "1", "--benchmark-n-uavs", "2",
                 "--n-jobs", "1", "--out", str(out)]) == 0
    for cfg in seen["baselines"] + seen["rollouts"]:
        assert (cfg.channel, cfg.channel_env, cfg.shadowing_db) == ("al_hourani", "urban", 4.0)
    results = json.loads((out / "benchmark" / "results.json").read_text())
    assert results["protocol"]["channel"] == {"channel": "al_hourani", "channel_env": "urban",
                                              "channel_form": "expected", "shadowing_db": 4.0, "channel_seed": 0}


@pytest.mark.parametrize("argv,named", [
    (["--benchmark-only", "--mun", "channel=moon"], "MUNConfig.channel="),
    (["--benchmark-only", "--mun", "channel=al_hourani"], "MUNConfig.channel_env="),
    (["--benchmark-only", "--mun", "channel=3gpp_uma_av"], "MUNConfig.altitude_m="),
    (["--benchmark-only", "--mun", "n_uavs=3"], "'n_uavs': not a physics field"),
    (["--benchmark-only", "--mun", "channel"], "expected KEY=VALUE"),
    (["--channels", "moon"], "--channels=['moon']"),
])
def test_bad_channel_exits_2_naming_the_field(argv, named, capsys):
    from sb3_mun.cli.evaluate import main

    assert main(argv + ["--model", str(GENERAL)]) == 2
    err = capsys.readouterr().err
    assert named in err and "error:" in err


def test_channels_refuses_other_benchmarks(capsys):
    from sb3_mun.cli.evaluate import main

    assert main(["--channels", "--scale", "--model", str(GENERAL)]) == 2
    assert main(["--channels", "--mun", "eta_db=2", "--model", str(GENERAL)]) == 2
    assert "--channels runs the cross-channel benchmark only" in capsys.readouterr().err


# ----------------------------------------------------------------------------- the paper's channel
def _rows(results):
    return {r["name"]: r for r in results["rows"]}


def test_paper_channel_gives_the_ud_benchmark_ud_by_ud(tmp_path):
    """The paper's channel of the cross-channel benchmark is the UD benchmark: the same served
    users on the same UDs, for the policy and every baseline."""
    from sb3_mun.evaluation.benchmarks.channels import channel_evaluate
    from sb3_mun.evaluation.loading import load_models
    from sb3_mun.placements.cache import BaselineCache

    committed = json.loads((ROOT / "results" / "ud_benchmark.json").read_text())
    models = load_models([str(GENERAL)])
    n = 3
    data = channel_evaluate(models, cross_channels(["paper"]), ["ring", "spiral"], [2, 5], n,
                            cache=BaselineCache(tmp_path / "cache"))
    new = _rows(data["channels"]["paper"]["results"])
    old = _rows(committed)
    for column in ("ring/2", "ring/5", "spiral/2", "spiral/5"):
        for name in ("general", "K-means", "greedy", "best known"):
            assert new[name]["cells"][column]["per_ud"] == old[name]["cells"][column]["per_ud"][:n], (column, name)


# ----------------------------------------------------------------------------- the committed results
@pytest.fixture(scope="module")
def committed():
    if not COMMITTED.exists():
        pytest.skip(f"{COMMITTED} not generated")
    return json.loads(COMMITTED.read_text())


def test_committed_results_hold_every_channel_and_row(committed):
    assert list(committed["channels"]) == list(CHANNEL_NAMES)
    assert 1 <= committed["protocol"]["n_uds_per_family"] <= CHANNEL_N_UDS  # the first UDs of each family
    for name, ch in committed["channels"].items():
        rows = _rows(ch["results"])
        assert {"K-means", "general", "greedy", "best known"} <= set(rows), name
        assert len(ch["results"]["columns"]) == 50 and ch["physics"] == dict(cross_channels([name])[0].physics)
        assert ch["results"]["protocol"]["channel"] == channel_of(MUNConfig(**ch["physics"]))
        assert not rows["general"]["path"].startswith("/") and rows["general"]["path"].startswith("models/")
        s = committed["summary"]["rows"][name]
        for key in ("pct_best_known", "pct_greedy", "families_beating_kmeans", "weak_kmeans_families", "target_met",
                    "excess_loss_db"):
            assert key in s, (name, key)
    assert channel_summary(committed) == committed["summary"]  # the summary is the results'
    assert "/tmp" not in COMMITTED.read_text() and "/work" not in COMMITTED.read_text()


def test_committed_paper_channel_equals_the_ud_benchmark(committed):
    old = _rows(json.loads((ROOT / "results" / "ud_benchmark.json").read_text()))
    new = _rows(committed["channels"]["paper"]["results"])
    assert set(new) == {"K-means", "general", "general (network)", "best response", "greedy", "best known", "random"}
    n = committed["protocol"]["n_uds_per_family"]
    for name in new:
        for column, cell in new[name]["cells"].items():
            assert cell["per_ud"] == old[name]["cells"][column]["per_ud"][:n], (name, column)


def test_docs_table_names_every_channel(committed):
    from sb3_mun.evaluation import tables

    text = tables.TABLES["channel_summary"].markdown(ROOT)
    for ch in committed["channels"].values():
        assert ch["label"] in text
    assert "`general` % of greedy" in text and "target" in text
