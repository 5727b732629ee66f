"""Seed sweeps (sb3_mun.experiment.seed_sweep, sb3-mun-train --seeds) and their evaluation over seeds."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from sb3_mun.cli.evaluate import main as evaluate_main
from sb3_mun.cli.train import main as train_main
from sb3_mun.experiment.seed_sweep import (
    SWEEP_FILE,
    SeedSweep,
    parse_seeds,
    read_sweep,
    strip_options,
    sweep_model_paths,
)

TINY = ["--setting", "setting1", "--total-timesteps", "300", "--n-envs", "1", "--eval-freq", "300",
        "--save-freq", "300", "--n-eval-uds", "2", "--threads", "1"]


def test_parse_seeds():
    assert parse_seeds("0,1,2") == [0, 1, 2]
    assert parse_seeds("3-5, 9") == [3, 4, 5, 9]
    assert parse_seeds("7") == [7]
    for bad, match in [("", "no seed"), ("a", "'a'"), ("-1", "'-1'"), ("1,1", "repeated"),
                       ("5-3", "empty"), ("1-2-3", "'1-2-3'")]:
        with pytest.raises(ValueError, match=match):
            parse_seeds(bad)


def test_strip_options_drops_per_run_options_in_both_forms():
    argv = ["--setting", "setting1", "--seeds", "0,1", "--run-dir=x", "--overwrite", "--n-workers", "2",
            "--mun", "d_p=1"]
    assert strip_options(argv, ["--seeds", "--run-dir", "--overwrite", "--n-workers"]) == [
        "--setting", "setting1", "--mun", "d_p=1"]


def test_seed_sweep_refuses_per_run_options_and_other_options(tmp_path):
    with pytest.raises(ValueError, match="--seed"):
        SeedSweep(["--seed", "3"], [0], tmp_path)
    with pytest.raises(ValueError, match="n-workers"):
        SeedSweep([], [0], tmp_path, n_workers=0)
    SeedSweep(["--setting", "setting1"], [0], tmp_path)._save()
    with pytest.raises(ValueError, match="other options"):
        SeedSweep(["--setting", "setting3"], [0], tmp_path)


def test_command_resumes_every_interrupted_run(tmp_path):
    sweep = SeedSweep(["--setting", "setting1"], [0, 1], tmp_path, python="py")
    assert sweep.command(0) == ["py", "-m", "sb3_mun.cli.train", "--setting", "setting1", "--seed", "0",
                                "--run-dir", str(tmp_path / "seed_0")]
    (tmp_path / "seed_1" / "checkpoints").mkdir(parents=True)
    (tmp_path / "seed_1" / "checkpoints" / "latest.json").write_text("{}")
    (tmp_path / "seed_1" / "config.yaml").write_text("mun: {}\n")
    assert sweep.command(1)[-4:] == ["--resume", str(tmp_path / "seed_1"), "--seed", "1"]
    # a teacher-guided run resumes from its last round the same way
    general = SeedSweep(["--setting", "general"], [1], tmp_path / "g", python="py")
    (tmp_path / "g" / "seed_1" / "checkpoints").mkdir(parents=True)
    (tmp_path / "g" / "seed_1" / "config.yaml").write_text("mun: {}\n")
    assert general.command(1)[-1] == "--overwrite"  # started, no checkpoint yet: again afresh
    (tmp_path / "g" / "seed_1" / "checkpoints" / "latest.json").write_text('{"method": "teacher"}')
    assert general.command(1)[-4:] == ["--resume", str(tmp_path / "g" / "seed_1"), "--seed", "1"]


def test_train_cli_rejects_bad_sweeps(capsys):
    for argv, match in [(["--seeds", "x"], "--seeds='x'"), (["--seeds", "0", "--n-workers", "0"], "--n-workers=0"),
                        (["--seeds", "0", "--resume", "runs/x"], "--resume")]:
        with pytest.raises(SystemExit) as exc:
            train_main(argv)
        assert exc.value.code == 2
        assert match in capsys.readouterr().err


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    """Two tiny runs of one configuration, trained by two worker processes at once."""
    root = tmp_path_factory.mktemp("sweep")
    code = train_main(TINY + ["--seeds", "0,1", "--n-workers", "2", "--run-dir", str(root / "tiny")])
    assert code == 0
    return root / "tiny"


def test_sweep_trains_every_seed_in_its_own_run(sweep_dir):
    state = read_sweep(sweep_dir)
    assert [r["state"] for r in state["runs"].values()] == ["done", "done"]
    assert state["seeds"] == [0, 1]
    for seed in (0, 1):
        run = sweep_dir / f"seed_{seed}"
        assert (run / "final_model.zip").is_file() and (run / "config.yaml").is_file()
        import yaml

        assert yaml.safe_load((run / "config.yaml").read_text())["seed"] == seed
        assert (sweep_dir / "logs" / f"seed_{seed}.log").read_text()
    assert sweep_model_paths(sweep_dir) == [sweep_dir / "seed_0", sweep_dir / "seed_1"]
    assert "--threads" in state["train_args"] and "--no-progress-bar" in state["train_args"]


def test_sweep_again_keeps_finished_runs_and_adds_new_seeds(sweep_dir, tmp_path):
    before = (sweep_dir / "seed_0" / "final_model.zip").stat().st_mtime_ns
    sweep = SeedSweep(json.loads((sweep_dir / SWEEP_FILE).read_text())["train_args"], [0, 1], sweep_dir,
                      python=sys.executable, verbose=0)
    state = sweep.run()  # nothing to do
    assert [r["state"] for r in state["runs"].values()] == ["done", "done"]
    assert (sweep_dir / "seed_0" / "final_model.zip").stat().st_mtime_ns == before


def test_evaluate_reports_the_mean_over_seeds(sweep_dir, tmp_path, capsys):
    out = tmp_path / "eval"
    code = evaluate_main(["--model", str(sweep_dir), "--setting", "setting1", "--pool", "test", "--n-uds", "2",
                          "--no-figures", "--no-cache", "--threads", "1", "--out", str(out)])
    assert code == 0
    results = json.loads((out / "results.json").read_text())
    names = [r["name"] for r in results["rows"]]
    assert "tiny/seed_0" in names and "tiny/seed_1 + sym" in names
    group = results["seed_groups"]["tiny"]
    rows = {r["name"]: r for r in results["rows"]}
    per_seed = [rows[f"tiny/seed_{s}"]["cells"]["teS1"]["mean"] for s in (0, 1)]
    assert group["cells"]["teS1"]["per_seed"] == per_seed
    assert group["cells"]["teS1"]["mean"] == pytest.approx(sum(per_seed) / 2)
    assert "tiny + sym" in results["seed_groups"]
    assert "Mean over training seeds" in capsys.readouterr().out


def test_evaluate_refuses_a_sweep_without_finished_runs(tmp_path, capsys):
    SeedSweep(["--setting", "setting1"], [0], tmp_path / "empty")._save()
    code = evaluate_main(["--model", str(tmp_path / "empty"), "--setting", "setting1", "--n-uds", "1"])
    assert code == 2
    assert "no finished run" in capsys.readouterr().err
    assert not Path("evaluations/empty").exists()


# --------------------------------------------------------------------------- on a cluster, without one
def test_a_folder_travels_as_bytes_and_replaces_the_old_one_whole(tmp_path):
    from sb3_mun.common.files import atomic_write_folder, folder_bytes

    src = tmp_path / "run"
    (src / "checkpoints").mkdir(parents=True)
    (src / "config.yaml").write_text("seed: 0\n")
    (src / "checkpoints" / "latest.json").write_text("{}")
    dest = tmp_path / "sweep" / "seed_0"
    (dest / "old").mkdir(parents=True)
    atomic_write_folder(dest, folder_bytes(src))
    assert sorted(p.relative_to(dest).as_posix() for p in dest.rglob("*")) == [
        "checkpoints", "checkpoints/latest.json", "config.yaml"]
    assert [p.name for p in dest.parent.iterdir()] == ["seed_0"]  # no temporary folder left
    with pytest.raises(FileNotFoundError, match="not a folder"):
        folder_bytes(tmp_path / "none")


def test_a_remote_run_ships_the_files_its_options_name_and_a_checkpointed_folder(tmp_path):
    from sb3_mun.experiment.remote_run import RemoteRun, run_options

    hp = tmp_path / "best.yml"
    hp.write_text("default: {}\n")
    args = ["--setting", "setting1", "--hyperparams", str(hp), f"--mun={hp}", "--params", "batch_size=8"]
    run = RemoteRun.of(3, args, tmp_path / "seed_3")
    assert [i for i, _, _ in run.files] == [3, 4] and run.folder is None
    there = run.arguments(tmp_path / "worker")
    assert there[:3] == args[:3] and there[5:] == args[5:]
    assert Path(there[3]).read_text() == "default: {}\n" and there[4].startswith("--mun=")
    assert Path(there[4].split("=", 1)[1]).read_text() == "default: {}\n"
    (tmp_path / "seed_3" / "checkpoints").mkdir(parents=True)
    assert RemoteRun.of(3, args, tmp_path / "seed_3").folder is None  # no checkpoint: a fresh run
    (tmp_path / "seed_3" / "checkpoints" / "latest.json").write_text("{}")
    assert RemoteRun.of(3, args, tmp_path / "seed_3").folder is not None
    assert run_options(tmp_path / "seed_3", 3) == ["--resume", str(tmp_path / "seed_3"), "--seed", "3"]


def test_a_stopped_sweep_on_a_cluster_keeps_the_runs_that_came_back(tmp_path, monkeypatch):
    """The engine (patched: no cluster) returns seed 0's run, then the sweep is interrupted."""
    from sb3_mun.common.files import folder_bytes
    from sb3_mun.common.runner import Engine
    from sb3_mun.experiment.remote_run import RunOutcome

    (tmp_path / "made" / "seed_0").mkdir(parents=True)
    (tmp_path / "made" / "seed_0" / "final_model.zip").write_bytes(b"zip")

    def map_then_stop(self, fn, tasks, on_result=None, **kwargs):
        assert self.ray_address == "host:6379" and self.cpus_per_task == 2 and [t.seed for t in tasks] == [0, 1]
        on_result(0, RunOutcome(0, 0, b"seed 0 log\n", folder_bytes(tmp_path / "made" / "seed_0"), 12.0, ["x"]))
        raise KeyboardInterrupt

    monkeypatch.setattr(Engine, "map", map_then_stop)
    sweep = SeedSweep(["--setting", "setting1"], [0, 1], tmp_path / "s", verbose=0, ray_address="host:6379",
                      cpus_per_run=2)
    with pytest.raises(KeyboardInterrupt):
        sweep.run()
    state = read_sweep(tmp_path / "s")
    assert state["runs"]["0"]["state"] == "done" and state["runs"]["0"]["wall_s"] == 12.0
    assert state["runs"]["1"]["state"] == "interrupted" and state["runs"]["1"]["returncode"] is None
    assert (tmp_path / "s" / "seed_0" / "final_model.zip").read_bytes() == b"zip"
    assert (tmp_path / "s" / "logs" / "seed_0.log").read_text() == "seed 0 log\n"
    assert not (tmp_path / "s" / "seed_1").exists()
