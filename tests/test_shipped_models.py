"""Every model shipped in models/ loads with its config, reproduces its expected episodes on
fixed test UDs exactly, and beats K-means there wherever those say it does."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from sb3_mun.evaluation.loading import load_model
from sb3_mun.evaluation.rollout import rollout_many
from sb3_mun.evaluation.shipped import expected_scenarios
from sb3_mun.placements.baselines import kmeans_positions, placement_served
from sb3_mun.policies.symmetry import SymmetrizedPolicy
from sb3_mun.uds import paper_pool

#: the UDs per entry whose symmetrized episodes are flown again
SYM_UDS = 2
MODELS = sorted(p for p in (Path(__file__).resolve().parent.parent / "models").glob("*")
                if (p / "best_model.zip").exists())


@pytest.mark.skipif(not MODELS, reason="no shipped models")
@pytest.mark.parametrize("folder", MODELS, ids=[p.name for p in MODELS])
def test_shipped_model_reproduces_its_expected_episodes(folder):
    assert (folder / "best_model.zip").stat().st_size < 6e6  # small enough to ship (no Adam moments)
    record = json.loads((folder / "expected_episodes.json").read_text())
    model, cfg = load_model(folder / "best_model.zip")
    conf = yaml.safe_load((folder / "config.yaml").read_text())
    scenarios = list(expected_scenarios(conf, cfg, record["n_uds"]))
    assert set(record["settings"]) == {name for name, _, _ in scenarios}
    for setting, scfg, uds in scenarios:
        rec = record["settings"][setting]
        served = [e.final_served for e in rollout_many(model, scfg, list(uds), seed=record["seed"])]
        assert served == rec["model_final_served"]
        km = [placement_served(u, kmeans_positions(u, scfg), scfg)
              for u in uds]
        assert km == rec["kmeans_served"]
        if rec["beats_kmeans"]:
            assert np.mean(served) > np.mean(km)
        # the symmetrized policy (8 forward passes per state): its first SYM_UDS episodes, and
        # the recorded means against K-means
        sym = [e.final_served for e in rollout_many(SymmetrizedPolicy(model), scfg, list(uds)[:SYM_UDS],
                                                    seed=record["seed"])]
        assert sym == rec["sym_final_served"][:SYM_UDS]
        assert len(rec["sym_final_served"]) == len(uds)
        if rec["sym_beats_kmeans"]:
            assert np.mean(rec["sym_final_served"]) > np.mean(km)


@pytest.mark.skipif(not MODELS, reason="no shipped models")
def test_stopping_episodes_at_their_first_cycle_changes_nothing():
    """Trained policies settle (or fall into a cycle) early: filling the cycle in gives the
    same positions, served users and association as stepping every episode to the end."""
    folder = next(p for p in MODELS if p.name.startswith("setting3"))
    model, cfg = load_model(folder / "best_model.zip")
    uds = list(paper_pool(["setting3"], "test", 6, seed=0))
    for policy in (model, SymmetrizedPolicy(model)):
        fast = rollout_many(policy, cfg, uds, stop_on_cycle=True)
        full = rollout_many(policy, cfg, uds, stop_on_cycle=False)
        for a, b in zip(fast, full):
            assert np.array_equal(a.positions, b.positions)
            assert np.array_equal(a.served_total, b.served_total)
            assert np.array_equal(a.serving, b.serving)


@pytest.mark.skipif(not MODELS, reason="no shipped models")
@pytest.mark.parametrize("setting", ["setting1", "setting2", "setting3"])
def test_each_paper_setting_has_a_shipped_heatmap_model_that_beats_kmeans(setting):
    """The claim the README makes, as an invariant of what is shipped: for every setting of
    Table II some w/ HM model trained on it beats K-means on the fixed test UDs of its record
    (plain or + sym; the records themselves are reproduced by the test above)."""
    margins = {}
    for folder in MODELS:
        conf = yaml.safe_load((folder / "config.yaml").read_text())
        rec = json.loads((folder / "expected_episodes.json").read_text())["settings"].get(setting)
        if conf["mun"]["reward_mode"] != "heatmap" or rec is None:
            continue
        km = np.mean(rec["kmeans_served"])
        margins[folder.name] = max(np.mean(rec["model_final_served"]), np.mean(rec["sym_final_served"])) - km
    assert margins, f"no shipped w/ HM model trained on {setting}"
    assert max(margins.values()) > 0, f"{setting}: no w/ HM model beats K-means: {margins}"
