"""Optuna studies (sb3_mun.experiment.optimize, sb3-mun-train --optimize): tiny budgets only."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import optuna
import pytest
import yaml
from optuna.trial import TrialState

from sb3_mun.cli.train import main as train_main
from sb3_mun.common.hyperparams import load_hyperparams
from sb3_mun.experiment.optimize import (
    SEARCH_SPACES,
    StudySpec,
    best_hyperparams_yaml,
    make_storage,
    optimize,
    sample_params,
    search_keys,
    split_params,
)

TINY = ["--setting", "setting1", "--total-timesteps", "300", "--n-envs", "1", "--save-freq", "300",
        "--n-eval-uds", "2", "--n-evaluations", "1", "--threads", "1", "--no-progress-bar"]


def _states(storage: str, name: str):
    study = optuna.load_study(study_name=name, storage=make_storage(storage))
    return study, [t.state for t in study.get_trials(deepcopy=False)]


def test_search_spaces_sample_in_range_and_split_back():
    assert set(search_keys("all")) == {k for n in ("dqn", "reward", "heatmap") for k in SEARCH_SPACES[n]}
    assert set(search_keys("all", "teacher")) == set(SEARCH_SPACES["teacher"]) | set(SEARCH_SPACES["heatmap"])
    with pytest.raises(ValueError, match="not a space of --method teacher"):
        search_keys("dqn", "teacher")
    with pytest.raises(ValueError, match="--search='x'"):
        search_keys("x")
    params = {"learning_rate": 1e-4, "batch_size": 64, "gamma": 0.98, "tau": 0.1, "exploration_fraction": 0.1,
              "exploration_final_eps": 0.05, "n_steps": 3, "train_freq": 2, "alpha1": 0.5, "alpha2": 1.0,
              "alpha3": 1.5, "d_p": 2.0, "coh_r_m": 120.0, "broad_r": 4, "heatmap_iters": 2}
    hp, mun = sample_params(optuna.trial.FixedTrial(params), "all")
    assert hp["learning_rate"] == "lin_0.0001" and hp["batch_size"] == 64 and hp["train_freq"] == 2
    assert mun == {"alpha1": 0.5, "alpha2": 1.0, "alpha3": 1.5, "d_p": 2.0, "coh_r_m": 120.0, "broad_r": 4,
                   "heatmap_iters": 2}
    assert split_params(params) == (hp, mun)
    # every sampled value lies in its declared range
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(20):
        trial = study.ask()
        sample_params(trial, "all")
        for name, (kind, args) in search_keys("all").items():
            value = trial.params[name]
            assert value in args if kind == "cat" else args[0] <= value <= args[1]
        study.tell(trial, 0.0)


def test_storage_and_spec_refuse_bad_input(tmp_path):
    with pytest.raises(ValueError, match="--storage='study.db'"):
        make_storage("study.db")
    with pytest.raises(ValueError, match="--heartbeat-s=0"):
        make_storage(str(tmp_path / "s.log"), heartbeat_s=0)
    assert isinstance(make_storage(f"sqlite:///{tmp_path / 's.db'}"), optuna.storages.RDBStorage)
    base = dict(study_name="s", study_dir=tmp_path, storage=str(tmp_path / "s.log"),
                train_kwargs={"total_timesteps": 300})
    with pytest.raises(ValueError, match="--sampler='grid'"):
        StudySpec(**base, sampler="grid")
    with pytest.raises(ValueError, match="--n-evaluations=0"):
        StudySpec(**base, n_evaluations=0)
    with pytest.raises(ValueError, match="gamma"):
        StudySpec(**base, overrides={"gamma": 0.9})
    StudySpec(**base).open_study()
    with pytest.raises(ValueError, match="other options"):
        StudySpec(**base, search="reward").open_study()


def test_train_cli_refuses_bad_studies(capsys):
    for argv, match in [(["--optimize", "--setting", "general", "--search", "reward"], "not a space of --method teacher"),
                        (["--optimize", "--n-trials", "0", "--total-timesteps", "10"], "--n-trials=0"),
                        (["--optimize", "--seeds", "0,1"], "--seeds and --optimize")]:
        with pytest.raises(SystemExit) as exc:
            train_main(argv)
        assert exc.value.code == 2
        assert match in capsys.readouterr().err


def test_best_hyperparams_file_is_a_complete_hyperparameter_file(tmp_path):
    path = tmp_path / "best.yml"
    path.write_text(best_hyperparams_yaml({"learning_rate": 2e-4, "gamma": 0.9, "alpha1": 0.3}))
    for settings in (["setting1"], ["setting3"], ["setting1", "setting2"]):
        hp = load_hyperparams(settings, path)
        assert hp["learning_rate"] == "lin_0.0002" and hp["gamma"] == 0.9
        assert "alpha1" not in hp
        assert hp["n_timesteps"] == load_hyperparams(settings)["n_timesteps"]


@pytest.fixture(scope="module")
def sqlite_study(tmp_path_factory):
    """Two worker processes on one SQLite study, 3 trials each at most, 4 in all."""
    root = tmp_path_factory.mktemp("study")
    storage = f"sqlite:///{root / 'study.db'}"
    code = train_main(TINY + ["--optimize", "--n-jobs", "2", "--n-trials", "3", "--max-total-trials", "4",
                              "--storage", storage, "--study-name", "tiny", "--run-dir", str(root / "tiny"),
                              "--pruner", "none", "--sampler", "random"])
    assert code == 0
    return root, storage


def test_two_workers_share_one_study_and_honour_max_total_trials(sqlite_study):
    root, storage = sqlite_study
    study, states = _states(storage, "tiny")
    finished = [t for t in study.get_trials(deepcopy=False) if t.state in (TrialState.COMPLETE, TrialState.PRUNED)]
    assert len(finished) == 4
    numbers = [t.number for t in study.get_trials(deepcopy=False)]
    assert len(numbers) == len(set(numbers))
    assert TrialState.RUNNING not in states
    for t in finished:  # each trial an ordinary run folder with the sampled parameters
        run = root / "tiny" / f"trial_{t.number}"
        config = yaml.safe_load((run / "config.yaml").read_text())
        assert config["hyperparams"]["gamma"] == t.params["gamma"]
        assert (run / "evaluations.jsonl").is_file()
    report = (root / "tiny" / "report.md").read_text()
    assert "Best: trial" in report
    assert (root / "tiny" / "plots" / "optimization_history.png").is_file()


def test_best_parameters_round_trip_into_a_run(sqlite_study, tmp_path):
    root, storage = sqlite_study
    study, _ = _states(storage, "tiny")
    best = study.best_trial
    run = tmp_path / "rerun"
    i = TINY.index("--n-evaluations")
    run_args = TINY[:i] + TINY[i + 2:]
    code = train_main(run_args + ["--eval-freq", "300",
                                   "--hyperparams", str(root / "tiny" / "best_hyperparams.yml"),
                                   "--mun", str(root / "tiny" / "best_mun.yml"), "--run-dir", str(run)])
    assert code == 0
    hp = yaml.safe_load((run / "config.yaml").read_text())["hyperparams"]
    expected, _ = split_params(best.params)
    assert {k: hp[k] for k in expected} == expected


def test_a_killed_worker_leaves_a_failed_trial_and_the_study_goes_on(tmp_path):
    storage = str(tmp_path / "study.log")
    argv = [sys.executable, "-m", "sb3_mun.cli.train", *TINY, "--optimize", "--n-trials", "1",
            "--storage", storage, "--study-name", "k", "--run-dir", str(tmp_path / "k"), "--heartbeat-s", "1"]
    worker = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.time() + 120
        while time.time() < deadline:
            if os.path.exists(storage):
                try:
                    _, states = _states(storage, "k")
                except KeyError:  # the study is not created yet
                    states = []
                if TrialState.RUNNING in states:  # killed within 0.1 s of the start: mid-trial
                    break
            assert worker.poll() is None, "the worker finished before it could be killed"
            time.sleep(0.1)
        os.killpg(worker.pid, signal.SIGKILL)
    finally:
        worker.wait()
    _, states = _states(storage, "k")
    assert states == [TrialState.RUNNING]
    time.sleep(3.5)  # past the grace period (3 heartbeats)
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, timeout=300)
    _, states = _states(storage, "k")
    assert states == [TrialState.FAIL, TrialState.COMPLETE]


def test_a_study_of_teacher_guided_runs(tmp_path, monkeypatch):
    """``--setting general --optimize``: trials of the teacher method, judged by served users over
    the best known, each validation reported to the pruner, the best parameters as files."""
    monkeypatch.setenv("SB3_MUN_CACHE", str(tmp_path / "cache"))
    spec = StudySpec(study_name="t", study_dir=tmp_path / "study", storage=str(tmp_path / "study" / "s.log"),
                     train_kwargs={"settings": ["general"], "method": "teacher", "max_minutes": 0.05, "n_jobs": 1,
                                   "tensorboard_log": str(tmp_path)},
                     overrides=dict(first_round_uds=8, uds_per_round=4, gradient_steps=3, n_val_uds=5,
                                    batch_size=16),
                     search="heatmap", n_evaluations=2, n_startup_trials=1)
    assert spec.method == "teacher" and spec.score_name == "frac_best_known"
    summary = optimize(spec, n_trials=1, verbose=0)
    assert summary["n_trials"] == {"COMPLETE": 1}
    assert 0.0 <= summary["best"]["value"] <= 1.0
    trial_run = tmp_path / "study" / "trial_0"
    conf = yaml.safe_load((trial_run / "config.yaml").read_text())
    assert conf["method"] == "teacher" and conf["hyperparams"]["eval_every_s"] == pytest.approx(1.5)
    assert "method `teacher`" in (tmp_path / "study" / "report.md").read_text()
    with pytest.raises(ValueError, match="not a space of --method teacher"):
        StudySpec(**{**spec.__dict__, "search": "reward"})
