"""The resume contract: a run stopped and resumed with ``--resume DIR`` alone finishes at its own
target with its own evaluation and save frequencies; ``config.yaml`` keeps what the run was
started with and records each resume (and each change) in its ``history``; a flag that cannot
change is refused; a write killed with the run leaves no temp file after the resume."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from sb3_mun.common.files import read_jsonl
from sb3_mun.evaluation.loading import load_dqn

ROOT = Path(__file__).resolve().parent.parent
TINY = ["arch=cpu", "learning_starts=200", "buffer_size=3000", "batch_size=16"]


def train_cli(*args, timeout=300):
    return subprocess.run([sys.executable, str(ROOT / "train.py"), "--threads", "1", "--no-progress-bar", *args],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def start_and_stop(run_dir: Path, args, at: int, sig=signal.SIGTERM) -> int:
    """Start ``train.py args``, stop it with ``sig`` once a checkpoint at ``>= at`` timesteps is
    written; the checkpoint's timesteps."""
    proc = subprocess.Popen([sys.executable, str(ROOT / "train.py"), "--threads", "1", "--no-progress-bar", *args],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    latest = run_dir / "checkpoints" / "latest.json"
    deadline = time.time() + 240
    while time.time() < deadline and proc.poll() is None:
        if latest.exists() and json.loads(latest.read_text())["timesteps"] >= at:
            break
        time.sleep(0.1)
    assert proc.poll() is None, "training ended before it could be stopped"
    proc.send_signal(sig)
    proc.wait(timeout=240)
    return json.loads(latest.read_text())["timesteps"]


def test_resume_alone_keeps_the_runs_settings(tmp_path, capsys, train_in_process):
    from sb3_mun.cli.train import main as train_main

    run_dir = tmp_path / "run"
    args = ["--setting", "setting1", "--total-timesteps", "1800", "--run-dir", str(run_dir), "--eval-freq", "600",
            "--save-freq", "300", "--n-eval-uds", "2", "--n-envs", "2", "--seed", "3", "--params", *TINY]
    stopped = start_and_stop(run_dir, args, 300)
    assert stopped < 1800
    started = yaml.safe_load((run_dir / "config.yaml").read_text())
    code, _, err = train_in_process("--resume", str(run_dir))  # the README's resume: the folder alone
    assert code == 0, err[-3000:]
    assert load_dqn(run_dir / "final_model.zip").num_timesteps == 1800  # its own target
    conf = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert {k: conf[k] for k in started} == started  # config.yaml still says what the run was started with
    assert (conf["total_timesteps"], conf["eval_freq"], conf["save_freq"], conf["seed"]) == (1800, 600, 300, 3)
    [entry] = conf["history"]
    assert entry["resumed"] == {"timesteps": stopped} and entry["changes"] == {}
    # its own evaluation frequency: every 600 timesteps, across the resume
    steps = [r["timesteps"] for r in read_jsonl(run_dir / "evaluations.jsonl")]
    assert steps == [600, 1200, 1800]
    # its own save frequency: checkpoints went on being written every 300 timesteps after the resume
    assert json.loads((run_dir / "checkpoints" / "latest.json").read_text())["timesteps"] == 1800
    assert not list(run_dir.rglob(".*.tmp*"))

    # a changeable setting given again: printed and appended to the history
    code, out, err = train_in_process("--resume", str(run_dir), "--total-timesteps", "2100", "--eval-freq", "600")
    assert code == 0, err[-3000:]
    assert "total_timesteps 1800 -> 2100" in out
    conf = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert conf["total_timesteps"] == 1800 and conf["history"][-1]["changes"] == {"total_timesteps": [1800, 2100]}
    assert load_dqn(run_dir / "final_model.zip").num_timesteps == 2100

    # settings that define the run are refused, with one line, nothing changed
    before = (run_dir / "config.yaml").read_text()
    for flag, value, match in [("--seed", "4", "--seed 4: the resumed run"), ("--n-envs", "3", "--n-envs 3"),
                               ("--setting", "setting2", "--setting setting2"),
                               ("--params", "gamma=0.5", "--params ['gamma']"),
                               ("--arch", "paper", "--arch paper"), ("--n-eval-uds", "3", "--n-eval-uds 3")]:
        with pytest.raises(SystemExit) as exc:
            train_main(["--resume", str(run_dir), flag, value, "--no-progress-bar"])
        err = capsys.readouterr().err
        assert exc.value.code == 2, (flag, err)
        assert match in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert (run_dir / "config.yaml").read_text() == before


def test_kill_in_a_write_then_resume_leaves_no_temp_file(tmp_path):
    """A checkpoint write killed half-way leaves a hidden temp file; the next start of the same
    run removes it."""
    from sb3_mun.experiment.resume import recorded_settings

    run_dir = tmp_path / "run"
    args = ["--setting", "setting1", "--total-timesteps", "900", "--run-dir", str(run_dir), "--eval-freq", "900",
            "--save-freq", "300", "--n-eval-uds", "2", "--n-envs", "2", "--params", *TINY]
    start_and_stop(run_dir, args, 300, sig=signal.SIGKILL)
    # what a kill -9 inside atomic_path leaves: the temp files of the model and the buffer
    for name in (".model_600_steps.zip.abc123.tmp.zip", ".replay_buffer_600_steps.pkl.def456.tmp.pkl"):
        (run_dir / "checkpoints" / name).write_bytes(b"partial")
    (run_dir / ".best_model.zip.x1.tmp.zip").write_bytes(b"")
    done = train_cli("--resume", str(run_dir))
    assert done.returncode == 0, done.stderr[-3000:]
    assert not list(run_dir.rglob(".*.tmp*"))
    assert recorded_settings(yaml.safe_load((run_dir / "config.yaml").read_text()))["total_timesteps"] == 900


def test_corrupt_records_are_one_line(tmp_path):
    """A resumed run whose config.yaml or latest.json is broken: one line naming the file."""
    from sb3_mun.common.run_folder import latest_checkpoint
    from sb3_mun.experiment.run_files import read_run_config

    (tmp_path / "config.yaml").write_text("settings: [setting1\nseed: 0\n")
    with pytest.raises(ValueError, match=r"config.yaml, line \d+, column \d+: not valid YAML"):
        read_run_config(tmp_path)
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "latest.json").write_text('{"model": "model_')
    with pytest.raises(ValueError, match=r"latest.json: not a checkpoint index"):
        latest_checkpoint(tmp_path)
    proc = train_cli("--resume", str(tmp_path))
    assert proc.returncode == 2 and "config.yaml, line 2" in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    (tmp_path / "config.yaml").write_text("settings: [setting1]\nseed: 0\n")
    proc = train_cli("--resume", str(tmp_path))
    assert proc.returncode == 2 and "latest.json: not a checkpoint index" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_teacher_budget_holds_inside_a_round(tmp_path, monkeypatch, capsys):
    """A round whose labelling outlasts the budget stops inside the round (its labelled UDs
    kept), then trains, validates and saves as at the end of any run; the labelling shows its
    progress, one plain line per stage off a terminal; a resume alone keeps the budget."""
    import csv

    from sb3_mun.experiment.manager import TrainConfig, train

    monkeypatch.setenv("SB3_MUN_CACHE", str(tmp_path / "cache"))
    run = tmp_path / "run"
    tiny = dict(first_round_uds=4000, uds_per_round=4, gradient_steps=3, n_val_uds=5, eval_every_s=1.0,
                batch_size=16, grid_cells=[10])
    out = train(TrainConfig(settings=["general"], run_dir=run, n_jobs=1, verbose=1, progress_bar=False,
                            max_minutes=0.02, overrides=tiny))
    assert (run / "final_model.zip").is_file() and (run / "best_model.zip").is_file()
    with open(run / "progress.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    from sb3_mun.config import MUNConfig

    steps = 1 + MUNConfig.preset("general").episode_steps  # the roll-in's states per UD
    assert 0 < int(float(rows[0]["train/samples"])) < 4000 * steps  # round 0 was cut short
    err = capsys.readouterr().err
    assert "round 0: labelling: 0/4000" in err and "stopped: the time budget is spent" in err, err
    assert out.timesteps >= 1
    conf = yaml.safe_load((run / "config.yaml").read_text())
    assert conf["max_minutes"] == 0.02 and conf["hyperparams"]["max_minutes"] == 0.02
    again = train(TrainConfig(resume=run, n_jobs=1, verbose=0, progress_bar=False))  # its own settings
    assert again.method == "teacher"
    conf = yaml.safe_load((run / "config.yaml").read_text())
    assert conf["max_minutes"] == 0.02 and conf["history"][-1]["changes"] == {}
    with pytest.raises(ValueError, match="--setting setting1: the resumed run"):
        train(TrainConfig(["setting1"], resume=run, verbose=0))
    train(TrainConfig(resume=run, n_jobs=1, verbose=0, progress_bar=False, max_minutes=0.03))
    conf = yaml.safe_load((run / "config.yaml").read_text())
    assert conf["max_minutes"] == 0.02 and conf["history"][-1]["changes"] == {"max_minutes": [0.02, 0.03]}
