"""train.py end to end: outputs, TensorBoard tags, resume after a kill, bad model files,
determinism. Tiny timestep counts: these check the plumbing, not learning."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from sb3_mun.common.hyperparams import load_hyperparams
from sb3_mun.config import MUNConfig
from sb3_mun.evaluation.loading import load_dqn
from sb3_mun.experiment.manager import TrainConfig, train

ROOT = Path(__file__).resolve().parent.parent
TINY = ["arch=cpu", "learning_starts=200", "buffer_size=3000", "batch_size=16"]


def run_cli(*args, timeout=300):
    return subprocess.run([sys.executable, str(ROOT / "train.py"), "--threads", "1", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    base = tmp_path_factory.mktemp("runs")
    proc = run_cli("--setting", "setting1", "--total-timesteps", "1800", "--tensorboard-log", str(base),
                   "--eval-freq", "900", "--save-freq", "900", "--n-eval-uds", "3", "--n-envs", "2",
                   "--no-progress-bar", "--params", *TINY)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return base / "setting1_hm_0", proc


def test_run_layout(tiny_run):
    run_dir, proc = tiny_run
    for name in ("final_model.zip", "best_model.zip", "config.yaml", "evaluations.jsonl",
                 "checkpoints/latest.json"):
        assert (run_dir / name).exists(), name
    assert list(run_dir.glob("events.out.tfevents.*"))
    cfg = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert MUNConfig.from_dict(cfg["mun"]) == MUNConfig.preset("setting1")
    assert cfg["hyperparams"]["learning_rate"] == "lin_3.5e-4" and cfg["hyperparams"]["gamma"] == 0.95
    assert cfg["hyperparams"]["batch_size"] == 16  # the --params override
    latest = json.loads((run_dir / "checkpoints/latest.json").read_text())
    assert (run_dir / "checkpoints" / latest["model"]).exists()
    assert (run_dir / "checkpoints" / latest["replay_buffer"]).exists()
    assert "K-means" in proc.stdout and "tensorboard --logdir" in proc.stdout
    assert "best val-pool served users" in proc.stdout
    # one banner line at the start: folder, settings, UAVs, device, threads, budget, TensorBoard
    assert (f"run {run_dir}: setting1 (3 UAVs, heatmap), method dqn, device cpu, 1 torch thread(s), 1800 timesteps; "
            f"TensorBoard logs in {run_dir}") in proc.stdout.splitlines()[0]
    # the last periodic evaluation is at the last timestep: not repeated as the final one
    assert [json.loads(r)["timesteps"] for r in (run_dir / "evaluations.jsonl").read_text().splitlines()] == [900, 1800]
    assert "smoke run" not in proc.stdout


def test_evaluations_use_the_validation_pool(tiny_run):
    """best_model.zip is picked on the validation pool, not on the test pool of Table II."""
    from sb3_mun.experiment.callbacks import KMeansScores
    from sb3_mun.uds import paper_pool

    run_dir, _ = tiny_run
    assert yaml.safe_load((run_dir / "config.yaml").read_text())["eval_pool"] == "val"
    rows = [json.loads(line) for line in (run_dir / "evaluations.jsonl").read_text().splitlines()]
    cfg = MUNConfig.preset("setting1")
    kmeans = {split: np.mean([KMeansScores(cfg, paper_pool(["setting1"], split)[:3]).score(k)
                              for k in range(3)]) for split in ("val", "test")}
    assert kmeans["val"] != kmeans["test"]  # the check below can tell the pools apart
    assert all(row["kmeans"] == pytest.approx(kmeans["val"]) for row in rows)


def test_eval_pool_of_new_and_resumed_runs(tmp_path):
    from sb3_mun.experiment.run_files import resolve_eval_pool

    assert resolve_eval_pool(None, None) == "val"
    assert resolve_eval_pool("test", None) == "test"
    assert resolve_eval_pool(None, tmp_path) == "val"  # a bare checkpoint: nothing recorded
    (tmp_path / "config.yaml").write_text(yaml.safe_dump({"seed": 0}))
    with pytest.raises(ValueError, match="records no eval_pool"):
        resolve_eval_pool(None, tmp_path)
    (tmp_path / "config.yaml").write_text(yaml.safe_dump({"seed": 0, "eval_pool": "test"}))
    assert resolve_eval_pool(None, tmp_path) == "test"
    assert resolve_eval_pool("test", tmp_path) == "test"
    with pytest.raises(ValueError, match="eval_pool='val': the resumed run .* 'test' pool"):
        resolve_eval_pool("val", tmp_path)
    with pytest.raises(ValueError, match="eval_pool='train'"):
        resolve_eval_pool("train", None)


def test_tensorboard_tags(tiny_run):
    run_dir, _ = tiny_run
    acc = EventAccumulator(str(run_dir), size_guidance={"scalars": 0, "images": 0})
    acc.Reload()
    scalars = set(acc.Tags()["scalars"])
    for tag in ("connectivity/served_final", "connectivity/served_mean", "connectivity/kmeans",
                "connectivity/ratio_vs_kmeans", "eval/served_final", "eval/served_mean",
                "eval/kmeans", "eval/ratio_vs_kmeans", "eval/best_served_final",
                "rollout/ep_rew_mean", "train/loss"):
        assert tag in scalars, tag
    assert "eval/deployment" in acc.Tags()["images"]
    served = [e.value for e in acc.Scalars("connectivity/served_final")]
    assert len(served) == 1800 // (2 * 3 * 30)  # one point per finished episode step
    assert all(0 <= v <= 60 for v in served)  # 3 UAVs x 20 RBs
    ratio = acc.Scalars("connectivity/ratio_vs_kmeans")[0].value
    km = acc.Scalars("connectivity/kmeans")[0].value
    assert ratio == pytest.approx(acc.Scalars("connectivity/served_final")[0].value / km, rel=1e-5)


def test_resume_after_kill(tmp_path):
    run_dir = tmp_path / "run"
    args = ["--setting", "setting1", "--total-timesteps", "2400", "--run-dir", str(run_dir),
            "--eval-freq", "100000", "--save-freq", "180", "--n-eval-uds", "2", "--n-envs", "2",
            "--no-progress-bar", "--params", *TINY]
    proc = subprocess.Popen([sys.executable, str(ROOT / "train.py"), "--threads", "1", *args], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    latest = run_dir / "checkpoints" / "latest.json"
    deadline = time.time() + 240
    while time.time() < deadline and proc.poll() is None:
        if latest.exists() and json.loads(latest.read_text())["timesteps"] >= 360:
            break
        time.sleep(0.2)
    assert proc.poll() is None, "training ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed_at = json.loads(latest.read_text())["timesteps"]
    assert 360 <= killed_at < 2400
    assert not (run_dir / "final_model.zip").exists()
    assert not list(run_dir.glob("checkpoints/.*tmp*"))  # nothing half-written left visible
    done = run_cli(*args, "--resume", str(run_dir))
    assert done.returncode == 0, done.stderr[-3000:]
    model = load_dqn(run_dir / "final_model.zip")
    assert model.num_timesteps == 2400  # the count continued from the checkpoint
    # progress.csv continued: the rows logged before the kill are kept, under one header
    with open(run_dir / "progress.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    header, rows = rows[0], rows[1:]
    assert all(len(r) == len(header) for r in rows)
    steps = [int(float(r[header.index("time/total_timesteps")])) for r in rows
             if r[header.index("time/total_timesteps")]]
    assert min(steps) <= killed_at < max(steps)


def test_bad_model_files(tmp_path, tiny_run):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_dqn(tmp_path / "missing.zip")
    junk = tmp_path / "junk.zip"
    junk.write_bytes(os.urandom(2000))
    with pytest.raises(ValueError, match="not a model of this package"):
        load_dqn(junk)
    other = tmp_path / "other.zip"
    with zipfile.ZipFile(other, "w") as zf:
        zf.writestr("hello.txt", "hi")
    with pytest.raises(ValueError, match="lacks data"):
        load_dqn(other)
    truncated = tmp_path / "truncated.zip"
    good = (tiny_run[0] / "final_model.zip").read_bytes()
    with zipfile.ZipFile(tiny_run[0] / "final_model.zip") as src, zipfile.ZipFile(truncated, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            dst.writestr(item, data[: len(data) // 3] if item.filename == "policy.pth" else data)
    assert len(good) > 0
    with pytest.raises(ValueError, match="could not be loaded"):
        load_dqn(truncated)
    with pytest.raises(ValueError, match=r"shape \(3, 11, 11\), not \(3, 6, 6\)"):
        load_dqn(tiny_run[0] / "final_model.zip", expected_shape=(3, 6, 6))


def test_cli_errors_exit_2(tmp_path, train_in_process):
    proc = run_cli("--setting", "setting9", "--tensorboard-log", str(tmp_path))  # one real process
    assert proc.returncode == 2 and "unknown preset" in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    for args, msg in [(["--resume", str(tmp_path / "nope")], "no such file"),
                      (["--params", "learning_rat=1"], "unknown key"),
                      (["--setting", "setting1,setting4"], "unknown preset"),
                      (["--mun", "d_pp=1"], "unknown key(s) ['d_pp']"),
                      (["--mun", "hotspot_std_m=50"], "fixed by the preset"),
                      (["--mun", "d_p=-1"], "MUNConfig.d_p=-1"),
                      (["--device", "tpu"], "device"),
                      (["--eval-pool", "train"], "--eval-pool: invalid choice: 'train'")]:
        code, _, err = train_in_process(*args, "--tensorboard-log", str(tmp_path))
        assert code == 2, (args, err)
        assert msg in err and "Traceback" not in err, err


def test_existing_run_is_not_overwritten(tiny_run):
    run_dir, _ = tiny_run
    with pytest.raises(FileExistsError, match="--resume"):
        train(TrainConfig(["setting1"], run_dir=run_dir, total_timesteps=10, progress_bar=False, verbose=0))


def test_same_seed_same_training(tmp_path):
    kw = dict(total_timesteps=450, n_envs=1, eval_freq=10**6, save_freq=10**6, n_eval_uds=2,
              progress_bar=False, verbose=0, device="cpu",
              overrides=dict(learning_starts=180, buffer_size=1000, batch_size=16))
    a = train(TrainConfig(["setting1"], run_dir=tmp_path / "a", seed=3, **kw))
    b = train(TrainConfig(["setting1"], run_dir=tmp_path / "b", seed=3, **kw))
    pa = load_dqn(a.final_model).q_net.state_dict()
    pb = load_dqn(b.final_model).q_net.state_dict()
    assert all(np.array_equal(pa[k].numpy(), pb[k].numpy()) for k in pa)
    assert a.evaluations[-1] == {**b.evaluations[-1], "wall_s": a.evaluations[-1]["wall_s"]}


def test_hyperparams_file_defaults_are_table_one():
    hp = load_hyperparams(["setting1"])
    # Table I's learning rate as the start of the linear decay
    assert hp["learning_rate"] == "lin_3.5e-4" and hp["gamma"] == 0.95 and hp["batch_size"] == 128
    assert hp["symmetry_augment"] is True
    assert hp["exploration_final_eps"] == 0.1 and hp["tau"] == 0.1
    assert hp["replay_obs_dtype"] == "float16"
    assert hp["buffer_size"] <= 100_000
    assert load_hyperparams(["setting3"])["n_envs"] == 3


def test_resumed_evaluations_keep_counting_wall_time(tmp_path):
    """evaluations.jsonl's wall_s is the run's training time, across a resume."""
    from sb3_mun.experiment.callbacks import EvalConnectivityCallback
    from sb3_mun.uds import make_pool

    (tmp_path / "evaluations.jsonl").write_text(
        json.dumps({"timesteps": 900, "wall_s": 1000.0, "served_final": 40.0, "served_mean": 38.0,
                    "kmeans": 48.0, "ratio_vs_kmeans": 40 / 48}) + "\n")
    cb = EvalConnectivityCallback(MUNConfig(), make_pool(MUNConfig(), 2, 0, "test"), 100, tmp_path)
    cb._on_training_start()
    assert cb.best_served == 40.0
    assert 1000.0 <= time.time() - cb._t0 < 1000.0 + 60


def test_mun_overrides():
    from sb3_mun.experiment.manager import apply_mun_overrides

    cfg = MUNConfig.preset("setting3")
    out = apply_mun_overrides(cfg, {"d_p": 1.0, "coh_r_m": 200.0})
    assert (out.d_p, out.coh_r_m, out.n_uavs, out.hotspot_std_m) == (1.0, 200.0, 5, cfg.hotspot_std_m)
    assert apply_mun_overrides(cfg, None) is cfg
    with pytest.raises(ValueError, match="fixed by the preset"):
        apply_mun_overrides(cfg, {"n_uavs": 4})
    with pytest.raises(ValueError, match=r"MUNConfig.alpha1='x'"):
        apply_mun_overrides(cfg, {"alpha1": "x"})


def test_resume_refuses_another_scenario(tiny_run):
    run_dir, _ = tiny_run
    with pytest.raises(ValueError, match=r"d_p: run 3.0, now 1.0"):
        train(TrainConfig(["setting1"], resume=run_dir, total_timesteps=10, progress_bar=False, verbose=0,
              mun_overrides={"d_p": 1.0}))
    with pytest.raises(ValueError, match="--reward-mode non_hm: the resumed run .* was started with --reward-mode heatmap"):
        train(TrainConfig(["setting1"], reward_mode="non_hm", resume=run_dir, total_timesteps=10,
              progress_bar=False, verbose=0))


def test_resume_check_covers_every_part_of_a_mixed_run(tmp_path):
    from sb3_mun.experiment.run_files import check_resumed_scenario

    s1, s3 = MUNConfig.preset("setting1"), MUNConfig.preset("setting3")
    content = {"mun": s1.to_dict(), "parts": [{"mun": s1.to_dict()}, {"mun": s3.to_dict()}]}
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(json.loads(json.dumps(content))))
    check_resumed_scenario(tmp_path, [s1, s3])  # the same scenarios: accepted
    with pytest.raises(ValueError, match="2 UAV-count group"):
        check_resumed_scenario(tmp_path, [s1])
    with pytest.raises(ValueError, match=r"d_p: run 3.0, now 1.0"):
        check_resumed_scenario(tmp_path, [s1, MUNConfig.preset("setting3", d_p=1.0)])


def test_symmetry_augment_and_linear_learning_rate(tmp_path):
    """symmetry_augment: the run's buffer is the augmenting n-step buffer (resumable);
    lin_<x> decays the learning rate over the run."""
    from sb3_mun.dqn.buffers import SymmetricNStepReplayBuffer
    kw = dict(progress_bar=False, verbose=0, eval_freq=10_000, save_freq=600, n_eval_uds=2, n_envs=1,
              overrides={"learning_starts": 90, "buffer_size": 1000, "batch_size": 8,
                         "symmetry_augment": True, "learning_rate": "lin_1e-3"})
    res = train(TrainConfig(["setting1"], run_dir=tmp_path / "r", total_timesteps=600, **kw))
    model = load_dqn(res.final_model, device="cpu")
    assert model.replay_buffer_class is SymmetricNStepReplayBuffer
    assert model.replay_buffer_kwargs == {"n_steps": 3, "gamma": 0.95, "obs_dtype": "float16"}
    from stable_baselines3.common.save_util import load_from_pkl

    latest = json.loads((tmp_path / "r" / "checkpoints" / "latest.json").read_text())
    saved = load_from_pkl(tmp_path / "r" / "checkpoints" / latest["replay_buffer"])
    assert isinstance(saved, SymmetricNStepReplayBuffer) and saved.observations.dtype == np.float16
    assert model.lr_schedule(1.0) == pytest.approx(1e-3) and model.lr_schedule(0.5) == pytest.approx(5e-4)
    cfg = yaml.safe_load((tmp_path / "r" / "config.yaml").read_text())
    assert cfg["hyperparams"]["symmetry_augment"] is True and cfg["hyperparams"]["learning_rate"] == "lin_1e-3"
    # a resumed run keeps its buffer and its hyperparameters: another storage is refused
    changed = dict(kw, overrides={**kw["overrides"], "replay_obs_dtype": "float32"})
    with pytest.raises(ValueError, match=r"--params \['replay_obs_dtype'\]: a resumed run keeps"):
        train(TrainConfig(["setting1"], resume=tmp_path / "r", total_timesteps=900, **changed))
    res2 = train(TrainConfig(["setting1"], resume=tmp_path / "r", total_timesteps=900, **kw))
    assert res2.timesteps >= 900
    assert yaml.safe_load((tmp_path / "r" / "config.yaml").read_text())["hyperparams"]["replay_obs_dtype"] == "float16"


@pytest.mark.parametrize("key,value,match", [("learning_rate", "lin_x", "learning_rate='lin_x'"),
                                             ("learning_rate", "cos_1e-3", "learning_rate='cos_1e-3'"),
                                             ("learning_rate", -1.0, "learning_rate=-1.0"),
                                             ("symmetry_augment", "yes", "symmetry_augment='yes'")])
def test_bad_schedule_or_augment_values(tmp_path, key, value, match):
    with pytest.raises(ValueError, match=match):
        train(TrainConfig(["setting1"], run_dir=tmp_path / "r", total_timesteps=10, progress_bar=False, verbose=0,
              overrides={key: value}))


# --------------------------------------------------------------------------- CLI frictions
def help_texts(parser):
    """Each option's help as printed, by its last option string."""
    formatter = parser._get_formatter()
    return {a.option_strings[-1]: formatter._expand_help(a) for a in parser._actions
            if a.option_strings and a.help}


def test_help_states_each_default_once():
    from sb3_mun.cli import train as train_cli

    texts = help_texts(train_cli.build_parser())
    for name, text in texts.items():
        assert text.count("default:") <= 1 and "(default: None)" not in text, (name, text)
    assert texts["--n-trials"].endswith("(default: 20)")  # argparse's own defaults still shown
    assert texts["--save-freq"].endswith("(default 100000)")  # a run's own setting: a resumed run keeps its
    assert "(default: False)" not in train_cli.build_parser().format_help()


@pytest.mark.parametrize("args", [["--total", "5"], ["--no-progress"]])
def test_abbreviated_flags_are_refused(args, capsys):
    from sb3_mun.cli import train as train_cli

    with pytest.raises(SystemExit) as exc:
        train_cli.build_parser().parse_args(args)
    assert exc.value.code == 2
    assert "unrecognized arguments" in capsys.readouterr().err


def test_run_folder_choice(tmp_path):
    from sb3_mun.common.run_folder import choose_run_dir

    default = tmp_path / "setting1_hm_0"
    assert choose_run_dir(None, default) == default
    default.mkdir()
    assert choose_run_dir(None, default) == default  # a folder without a run is reused
    (default / "config.yaml").write_text("{}")
    assert choose_run_dir(None, default) == tmp_path / "setting1_hm_0_1"
    (tmp_path / "setting1_hm_0_1").mkdir()
    (tmp_path / "setting1_hm_0_1" / "config.yaml").write_text("{}")
    assert choose_run_dir(None, default) == tmp_path / "setting1_hm_0_2"
    assert choose_run_dir(None, default, overwrite=True) == default
    with pytest.raises(FileExistsError, match="already holds a run: pass --resume"):
        choose_run_dir(default, default)
    assert choose_run_dir(default, default, overwrite=True) == default
    assert choose_run_dir(default, default, resuming=True) == default


def test_smoke_learning_starts():
    from sb3_mun.dqn.hyperparams import smoke_learning_starts

    assert smoke_learning_starts(5000, 5000) == 500
    assert smoke_learning_starts(300, 5000) == 100
    assert smoke_learning_starts(10_000, 5000) == 1000
    assert smoke_learning_starts(10_001, 5000) is None
    assert smoke_learning_starts(90, 50) == 50  # never later than asked


def test_second_default_run_is_numbered_and_a_smoke_run(tiny_run):
    """The default folder holds tiny_run: a new run goes to <name>_1; 300 timesteps with the
    file's learning_starts (5000) is a smoke run that still makes gradient steps."""
    run_dir, _ = tiny_run
    proc = run_cli("--setting", "setting1", "--total-timesteps", "300", "--tensorboard-log", str(run_dir.parent),
                   "--eval-freq", "300", "--n-eval-uds", "2", "--n-envs", "1", "--no-progress-bar")
    assert proc.returncode == 0, proc.stderr[-3000:]
    second = run_dir.parent / "setting1_hm_0_1"
    assert (second / "final_model.zip").is_file() and (run_dir / "final_model.zip").is_file()
    assert "smoke run: 300 timesteps <= 2 x learning_starts=5000: learning starts after 100 timesteps" in proc.stdout
    assert "smoke run: too short to learn; served" in proc.stdout and "best val-pool" not in proc.stdout
    cfg = yaml.safe_load((second / "config.yaml").read_text())
    assert cfg["smoke_run"] == {"learning_starts_from": 5000, "learning_starts": 100}
    assert cfg["hyperparams"]["learning_starts"] == 100
    assert load_dqn(second / "final_model.zip").learning_starts == 100
    with open(second / "progress.csv", newline="") as fh:
        updates = [float(r["train/n_updates"]) for r in csv.DictReader(fh) if r.get("train/n_updates")]
    assert max(updates) > 10


def test_resumed_progress_csv_appends_under_one_header(tmp_path):
    from stable_baselines3.common.logger import CSVOutputFormat

    from sb3_mun.experiment.run_files import AppendingCSVOutputFormat

    path = tmp_path / "progress.csv"
    first = CSVOutputFormat(str(path))
    first.write({"a": 1}, {}, 0)
    first.write({"a": 2, "b": "x"}, {}, 1)
    first.close()
    with open(path, "a") as fh:
        fh.write("3,")  # a row cut short by a kill
    resumed = AppendingCSVOutputFormat(path)
    resumed.write({"a": 4}, {}, 2)
    resumed.write({"a": 5, "c": 6.5}, {}, 3)  # a new key rewrites the header, pads old rows
    resumed.close()
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows == [["a", "b", "c"], ["1", "", ""], ["2", "x", ""], ["4", "", ""], ["5", "", "6.5"]]
    fresh = AppendingCSVOutputFormat(tmp_path / "new.csv")  # no file yet: SB3's behaviour
    fresh.write({"a": 1}, {}, 0)
    fresh.close()
    assert (tmp_path / "new.csv").read_text() == "a\n1\n"


def test_interrupted_run_saves_its_final_model(tmp_path):
    """Ctrl-C (SIGINT) saves final_model.zip and a checkpoint at the same timestep, exits 130;
    a run folder without best/final model is evaluated from its latest checkpoint, with a warning."""
    import sb3_mun.evaluation.loading as mio

    run_dir = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, str(ROOT / "train.py"), "--threads", "1", "--setting", "setting1",
                             "--total-timesteps", "100000", "--run-dir", str(run_dir), "--eval-freq", "100000",
                             "--save-freq", "180", "--n-eval-uds", "2", "--n-envs", "2", "--no-progress-bar",
                             "--params", *TINY], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            # Ctrl-C as in a terminal, whatever the suite was started from (a shell's
                            # background job inherits SIGINT ignored, and Python then never raises it)
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    latest = run_dir / "checkpoints" / "latest.json"
    deadline = time.time() + 240
    while time.time() < deadline and proc.poll() is None and not latest.exists():
        time.sleep(0.2)
    assert proc.poll() is None, "training ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=240)
    assert proc.returncode == 130, err[-3000:]
    assert "Traceback" not in err and "interrupted at" in out
    entry = json.loads(latest.read_text())
    final = load_dqn(run_dir / "final_model.zip")
    assert final.num_timesteps == entry["timesteps"] > 0
    (run_dir / "final_model.zip").unlink()
    assert not (run_dir / "best_model.zip").exists()
    with pytest.warns(UserWarning, match="latest checkpoint"):
        [loaded] = mio.load_models([run_dir])
    assert loaded.path == run_dir / "checkpoints" / entry["model"]
    for p in run_dir.glob("checkpoints/*"):
        p.unlink()
    with pytest.raises(ValueError, match="without best_model.zip, final_model.zip or a checkpoint"):
        mio.load_models([run_dir])
