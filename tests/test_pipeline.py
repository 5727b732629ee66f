"""One training pipeline: presets and methods, one config.yaml, teacher-guided runs that
resume from their last round."""

from __future__ import annotations

import dataclasses
import json

import pytest
import yaml

from sb3_mun.common.hyperparams import HYPERPARAMS, load_hyperparams
from sb3_mun.experiment.manager import TrainConfig, resolve_method, train
from sb3_mun.imitation.config import ImitationConfig
from sb3_mun.imitation.dagger import teacher_checkpoint

TINY = dict(first_round_uds=8, uds_per_round=4, gradient_steps=3, n_val_uds=5, eval_every_s=0.0, batch_size=16)


def test_every_method_has_a_hyperparameter_file_and_the_teacher_file_matches_the_dataclass():
    assert set(HYPERPARAMS) == {"dqn", "teacher"}
    hp = load_hyperparams(["setting1"], method="teacher")  # teacher.yml's default entry alone
    defaults = dataclasses.asdict(ImitationConfig())
    assert {k: (list(v) if isinstance(v, tuple) else v) for k, v in defaults.items()} == \
        {k: hp[k] for k in defaults}
    assert set(hp) - set(defaults) == {"arch"}
    general = load_hyperparams(["general"], method="teacher")
    assert {k for k in general if general[k] != hp[k]} == {"grid_cells", "teacher_restarts"}
    assert general["grid_cells"] == [10, 15, 20] and general["arch"] == "local"
    assert load_hyperparams(["general"])["n_uavs"] == [2, 3, 4, 5, 6]  # dqn.yml's general entry


@pytest.mark.parametrize("settings, method, expected", [
    (["setting1"], None, "dqn"), (["setting1", "setting3"], None, "dqn"), (["general"], None, "teacher"),
    (["general"], "dqn", "dqn"), (["general"], "teacher", "teacher")])
def test_each_preset_has_a_default_method(settings, method, expected):
    assert resolve_method(settings, method) == expected


@pytest.mark.parametrize("settings, method, match", [
    (["setting1"], "teacher", "broad stream"), (["general", "setting1"], None, "mixes with no other"),
    (["setting1"], "ppo", "method='ppo'")])
def test_methods_refused_where_they_cannot_train(settings, method, match):
    with pytest.raises(ValueError, match=match):
        resolve_method(settings, method)


def test_teacher_run_refuses_dqn_options(tmp_path):
    with pytest.raises(ValueError, match="max_minutes"):
        train(TrainConfig(settings=["general"], total_timesteps=100, run_dir=tmp_path / "r", verbose=0))
    with pytest.raises(ValueError, match="hyperparameter .tau.=0.5: unknown key"):
        train(TrainConfig(settings=["general"], overrides={"tau": 0.5}, run_dir=tmp_path / "r", verbose=0))


def test_a_stopped_teacher_run_resumes_from_its_last_round(tmp_path, monkeypatch):
    """Stopped by an interrupt at its third validation (as Ctrl-C or SIGTERM would): the
    final model is saved and the last round's checkpoint is on disk; ``resume`` continues from
    that round with the data set, the counters and the validations so far."""
    monkeypatch.setenv("SB3_MUN_CACHE", str(tmp_path / "cache"))
    run = tmp_path / "run"
    seen = []

    def stop_at_third(row):
        seen.append(row)
        if len(seen) == 3:
            raise KeyboardInterrupt

    config = TrainConfig(settings=["general"], run_dir=run, n_jobs=1, verbose=0, max_minutes=5.0,
                         overrides=TINY)
    with pytest.raises(KeyboardInterrupt):
        train(config, on_evaluation=stop_at_third)
    assert (run / "final_model.zip").is_file()
    entry = teacher_checkpoint(run)
    assert entry["round"] == 2 and entry["model"].is_file() and entry["dataset"].is_file()
    rows = [json.loads(line) for line in (run / "evaluations.jsonl").read_text().splitlines()]
    assert [r["round"] for r in rows] == [0, 1, 2]  # the third was logged, then the run stopped
    budget = dict(max_minutes=5.0, overrides={"max_minutes": 5.0})  # a changed budget is allowed

    def stop_after_two(row):
        seen.append(row)
        return len(seen) < 5

    res = train(dataclasses.replace(config, resume=run, overrides=budget["overrides"]), on_evaluation=stop_after_two)
    rows = [json.loads(line) for line in (run / "evaluations.jsonl").read_text().splitlines()]
    # round 2 (stopped before its checkpoint) runs again; nothing restarts from round 0
    assert [r["round"] for r in rows] == [0, 1, 2, 3]
    assert rows[2]["samples"] > rows[1]["samples"] and rows[3]["updates"] > rows[2]["updates"]
    assert res.method == "teacher" and res.evaluations == rows and teacher_checkpoint(run)["round"] == 4
    assert yaml.safe_load((run / "config.yaml").read_text())["hyperparams"]["batch_size"] == 16
    with pytest.raises(ValueError, match="only max_minutes"):
        train(dataclasses.replace(config, resume=run, overrides={"batch_size": 8}))
    with pytest.raises(ValueError, match="--method dqn: the resumed run .* was started with --method teacher"):
        train(TrainConfig(settings=["general"], method="dqn", resume=run, verbose=0))
