"""SIGTERM ends a run, a seed sweep and an Optuna study the way Ctrl-C does (real signals to
real processes), and workers started together on a new storage all join the study."""

from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import sys
import textwrap
import threading
import time
import zipfile
from pathlib import Path
from typing import Callable, List

import pytest

from sb3_mun.common.signals import (
    SIGINT_EXIT_CODE,
    SIGTERM_EXIT_CODE,
    Terminated,
    exit_code,
    terminate_as_interrupt,
)

TRAIN = [sys.executable, "-m", "sb3_mun.cli.train"]
#: options of a tiny run without gradient steps (fast on a CPU), the budget aside
BASE = ["--setting", "setting1", "--n-envs", "1", "--save-freq", "100000", "--n-eval-uds", "1", "--threads", "1",
        "--no-progress-bar", "--params", "learning_starts=100000"]
#: a run long enough to be stopped mid-way
LONG = BASE + ["--total-timesteps", "20000", "--eval-freq", "100000"]
#: seconds a subprocess may take to reach a state before the test gives up on it
PATIENCE = 300


# --------------------------------------------------------------------------- the module
@pytest.fixture
def sigterm_recorder():
    """SIGTERM handled by a recorder while the test runs (never the default: it would end pytest)."""
    seen: List[int] = []
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: seen.append(signum))
    yield seen
    signal.signal(signal.SIGTERM, previous)


def _until(done: Callable[[], bool], timeout: float = 5.0) -> None:
    """Sleep until ``done()`` or ``timeout`` (s); a handler that raises ends the sleep early."""
    deadline = time.time() + timeout
    while not done() and time.time() < deadline:
        time.sleep(0.01)


def test_terminated_is_an_interrupt_with_its_exit_code():
    exc = Terminated()
    assert isinstance(exc, KeyboardInterrupt) and exc.signum == signal.SIGTERM
    assert "SIGTERM" in str(exc)
    assert exit_code(exc) == SIGTERM_EXIT_CODE == 143
    assert exit_code(KeyboardInterrupt()) == SIGINT_EXIT_CODE == 130
    again = pickle.loads(pickle.dumps(Terminated(signal.SIGTERM)))
    assert isinstance(again, Terminated) and again.signum == signal.SIGTERM


def test_the_first_sigterm_raises_a_repeat_is_ignored_and_the_handler_comes_back(sigterm_recorder):
    before = signal.getsignal(signal.SIGTERM)
    with terminate_as_interrupt():
        with pytest.raises(Terminated):
            os.kill(os.getpid(), signal.SIGTERM)
            _until(lambda: False)
        os.kill(os.getpid(), signal.SIGTERM)  # a repeat while saving: ignored
        time.sleep(0.05)
        with terminate_as_interrupt():  # nested: the outer handler stays
            assert signal.getsignal(signal.SIGTERM) is not before
    assert signal.getsignal(signal.SIGTERM) is before
    os.kill(os.getpid(), signal.SIGTERM)
    _until(lambda: bool(sigterm_recorder))
    assert sigterm_recorder == [signal.SIGTERM]  # the recorder again, not the interrupt


def test_nothing_is_installed_outside_the_main_thread_or_for_an_ignored_signal(sigterm_recorder):
    before = signal.getsignal(signal.SIGTERM)
    seen = []

    def in_thread() -> None:
        with terminate_as_interrupt():
            seen.append(signal.getsignal(signal.SIGTERM))

    thread = threading.Thread(target=in_thread)
    thread.start()
    thread.join()
    assert seen == [before]
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    with terminate_as_interrupt():
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN


# --------------------------------------------------------------------------- helpers
def _rows(csv_path: Path) -> int:
    """Data rows of a ``progress.csv`` so far (0 when missing)."""
    try:
        return max(0, len(csv_path.read_text().splitlines()) - 1)
    except FileNotFoundError:
        return 0


def _wait(until: Callable[[], bool], procs: List[subprocess.Popen], what: str) -> None:
    """Poll ``until()`` while every process runs."""
    deadline = time.time() + PATIENCE
    while not until():
        for p in procs:
            assert p.poll() is None, f"ended (exit {p.returncode}) before {what}"
        assert time.time() < deadline, f"no {what} after {PATIENCE} s"
        time.sleep(0.05)


def _timesteps(model_zip: Path) -> int:
    """``num_timesteps`` recorded in an SB3 model zip."""
    with zipfile.ZipFile(model_zip) as z:
        return int(json.loads(z.read("data"))["num_timesteps"])


def _stop(proc: subprocess.Popen) -> str:
    """SIGTERM to ``proc`` (not its children); its output once it has ended."""
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=PATIENCE)
    return out


def _assert_saved_at_the_stop(run_dir: Path) -> int:
    """``final_model.zip`` and the latest checkpoint of a stopped run, at one timestep > 0."""
    entry = json.loads((run_dir / "checkpoints" / "latest.json").read_text())
    stopped = _timesteps(run_dir / "final_model.zip")
    assert stopped == entry["timesteps"] == _timesteps(run_dir / "checkpoints" / entry["model"]) > 0
    assert (run_dir / "checkpoints" / entry["replay_buffer"]).is_file()
    return stopped


# --------------------------------------------------------------------------- a run
def test_sigterm_saves_a_run_exits_143_and_resume_continues(tmp_path, capsys):
    from sb3_mun.cli.train import main as train_main

    run_dir = tmp_path / "run"
    proc = subprocess.Popen(TRAIN + LONG + ["--run-dir", str(run_dir)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        _wait(lambda: _rows(run_dir / "progress.csv") >= 1, [proc], "a progress.csv row")  # training
        out = _stop(proc)
    finally:
        proc.kill()
    assert proc.returncode == SIGTERM_EXIT_CODE, out[-3000:]
    assert "Traceback" not in out and "interrupted at" in out and "SIGTERM" in out
    stopped = _assert_saved_at_the_stop(run_dir)
    assert stopped < 20000
    more = stopped + 90
    code = train_main(BASE + ["--total-timesteps", str(more), "--eval-freq", "100000", "--resume", str(run_dir)])
    assert code == 0
    assert f"(resumed at {stopped})" in capsys.readouterr().out
    assert _timesteps(run_dir / "final_model.zip") >= more


# --------------------------------------------------------------------------- a seed sweep
def test_sigterm_stops_a_sweep_whose_runs_save_and_resume(tmp_path):
    from sb3_mun.experiment.seed_sweep import SeedSweep, read_sweep

    sweep_dir = tmp_path / "sweep"
    proc = subprocess.Popen(TRAIN + LONG + ["--seeds", "0,1", "--n-workers", "2", "--run-dir", str(sweep_dir)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        _wait(lambda: all(_rows(sweep_dir / f"seed_{s}" / "progress.csv") >= 1 for s in (0, 1)), [proc],
              "both runs training")
        out = _stop(proc)  # the sweep only, as a container's stop does: it passes SIGTERM on
    finally:
        proc.kill()
    assert proc.returncode == SIGTERM_EXIT_CODE, out[-3000:]
    assert "SIGTERM: 2 running run(s) stopped and saved" in out
    state = read_sweep(sweep_dir)
    for seed in (0, 1):
        entry = state["runs"][str(seed)]
        assert entry["state"] == "interrupted" and entry["returncode"] == SIGTERM_EXIT_CODE, entry
        _assert_saved_at_the_stop(sweep_dir / f"seed_{seed}")
        assert "SIGTERM" in (sweep_dir / entry["log"]).read_text()
    # the same command again resumes each run from its checkpoint
    sweep = SeedSweep(state["train_args"], [0, 1], sweep_dir, python="py")
    for seed in (0, 1):
        assert sweep.command(seed)[-4:] == ["--resume", str(sweep_dir / f"seed_{seed}"), "--seed", str(seed)]


# --------------------------------------------------------------------------- a study
def test_sigterm_to_a_study_reaches_its_workers_fails_their_trials_and_the_study_goes_on(tmp_path):
    import optuna
    from optuna.trial import TrialState

    from sb3_mun.cli.train import main as train_main
    from sb3_mun.experiment.optimize import make_storage

    storage, study_dir = str(tmp_path / "study.log"), tmp_path / "s"
    # trials long enough that neither ends between "both training" and the signal on an idle machine
    study = BASE + ["--total-timesteps", "20000", "--optimize", "--n-trials", "1", "--n-evaluations", "1",
                    "--storage", storage, "--study-name", "s", "--run-dir", str(study_dir), "--sampler", "random",
                    "--pruner", "none"]

    def trials() -> list:
        try:
            return optuna.load_study(study_name="s", storage=make_storage(storage)).get_trials(deepcopy=False)
        except KeyError:  # not created yet
            return []

    def started() -> bool:
        """Both workers in their trial's objective, one of them training."""
        if not any(_rows(study_dir / f"trial_{n}" / "progress.csv") >= 1 for n in (0, 1)):
            return False  # (cheap to ask: the files first, the storage then)
        running = [t for t in trials() if t.state == TrialState.RUNNING and "run_dir" in t.user_attrs]
        return len(running) == 2 and any(_rows(Path(t.user_attrs["run_dir"]) / "progress.csv") >= 1
                                         for t in running)

    proc = subprocess.Popen(TRAIN + study + ["--n-jobs", "2"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    try:
        _wait(started, [proc], "two trials started")
        out = _stop(proc)  # the command's process only: it passes SIGTERM on to its workers
    finally:
        proc.kill()
    assert proc.returncode == SIGTERM_EXIT_CODE, out[-3000:]
    assert [t.state for t in trials()] == [TrialState.FAIL, TrialState.FAIL], out[-3000:]
    training = [n for n in (0, 1) if _rows(study_dir / f"trial_{n}" / "progress.csv") >= 1]
    assert training  # a trial in training saved its run where it stopped
    for n in training:
        _assert_saved_at_the_stop(study_dir / f"trial_{n}")
    assert out.count("stopped: terminated by SIGTERM") == 2  # each worker, without a traceback of its own
    assert train_main(study) == 0  # the same command again
    assert [t.state for t in trials()] == [TrialState.FAIL, TrialState.FAIL, TrialState.COMPLETE]


# --------------------------------------------------------------------------- workers starting together
JOIN = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from sb3_mun.experiment.optimize import StudySpec

    root, me, n, rounds = Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
    for r in range(rounds):
        for kind, storage in (("sqlite", f"sqlite:///{root}/r{r}.db"), ("journal", str(root / f"r{r}.log"))):
            # a barrier: every process opens the new storage at the same moment
            (root / f"ready_{kind}_{r}_{me}").touch()
            while len(list(root.glob(f"ready_{kind}_{r}_*"))) < n:
                time.sleep(0.001)
            spec = StudySpec(study_name="race", study_dir=root, storage=storage,
                             train_kwargs={"total_timesteps": 300})
            spec.open_study()
            print(kind, r, "joined", flush=True)
""")


def test_workers_started_together_on_a_new_storage_all_join_the_study(tmp_path):
    import optuna

    from sb3_mun.experiment.optimize import make_storage

    n, rounds = 4, 5
    procs = [subprocess.Popen([sys.executable, "-c", JOIN, str(tmp_path), str(w), str(n), str(rounds)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for w in range(n)]
    results = [p.communicate(timeout=PATIENCE) for p in procs]
    for p, (out, err) in zip(procs, results):
        assert p.returncode == 0, err[-3000:]
        assert out.count("joined") == 2 * rounds
    for r in range(rounds):
        for storage in (f"sqlite:///{tmp_path}/r{r}.db", str(tmp_path / f"r{r}.log")):
            [summary] = optuna.get_all_study_summaries(make_storage(storage))
            assert summary.study_name == "race" and "config" in summary.user_attrs


def test_a_storage_that_never_opens_gives_one_clear_error_without_its_password():
    import sqlalchemy

    from sb3_mun.experiment import optimize

    calls = []

    def locked():
        calls.append(1)
        raise sqlalchemy.exc.OperationalError("INSERT", {}, Exception("database is locked"))

    with pytest.raises(optimize.StorageUnavailable, match="study 'x': failed 8 times, last with OperationalError"):
        optimize.retry_storage(locked, "study 'x'", base_s=0.0)
    assert len(calls) == optimize.STORAGE_TRIES == 8
    assert optimize.shown_storage("postgresql://u:secret@host/db") == "postgresql://u:***@host/db"
    assert optimize.retry_storage(lambda: 5, "y") == 5
    with pytest.raises(ValueError, match="bad input"):  # other errors are not retried
        optimize.retry_storage(lambda: (_ for _ in ()).throw(ValueError("bad input")), "z")


def test_a_schema_object_another_worker_created_first_is_retried_and_other_sql_errors_are_not():
    import sqlalchemy

    from sb3_mun.experiment import optimize

    class DatabaseError(Exception):
        def __init__(self, sqlstate):
            super().__init__(f"sqlstate {sqlstate}")
            self.sqlstate = sqlstate

    def failing(sqlstate, calls):
        def fn():
            calls.append(1)
            if len(calls) == 1:
                raise sqlalchemy.exc.ProgrammingError("CREATE TYPE studydirection", {}, DatabaseError(sqlstate))
            return "opened"
        return fn

    for duplicate in ("42710", "42P07"):  # duplicate_object (an enum type), duplicate_table
        calls = []
        assert optimize.retry_storage(failing(duplicate, calls), "s", base_s=0.0) == "opened"
        assert len(calls) == 2
    calls = []
    with pytest.raises(sqlalchemy.exc.ProgrammingError, match="42601"):  # a syntax error: raised at once
        optimize.retry_storage(failing("42601", calls), "s", base_s=0.0)
    assert len(calls) == 1


def test_an_interrupt_inside_an_extension_is_still_the_interrupt():
    """numba (or torch) turns an exception of a signal handler into its own SystemError with the
    interrupt as the cause; the run treats it as that interrupt."""
    from sb3_mun.common.signals import Terminated, interrupt_of

    try:
        try:
            raise Terminated()
        except Terminated as inner:
            raise SystemError("returned a result with an exception set") from inner
    except SystemError as exc:
        found = interrupt_of(exc)
    assert isinstance(found, Terminated) and exit_code(found) == SIGTERM_EXIT_CODE
    assert interrupt_of(SystemError("no cause")) is None
    assert isinstance(interrupt_of(KeyboardInterrupt()), KeyboardInterrupt)
