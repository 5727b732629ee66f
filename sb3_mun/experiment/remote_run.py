"""One training run of a seed sweep on another machine, no shared filesystem assumed.

A :class:`RemoteRun` holds what a worker needs: the seed, the sweep's shared ``sb3-mun-train``
options, the files those options name on the driver (``--hyperparams``, a YAML ``--params`` or
``--mun``) and, for a run to resume, its run folder as a zip (:func:`sb3_mun.common.files.folder_bytes`).
:func:`train_remotely` (a task of :class:`sb3_mun.common.runner.Engine`) unpacks them into a
temporary folder of the worker, runs the same ``sb3-mun-train`` command a local sweep runs
there, and returns a :class:`RunOutcome`: the exit code, the log and the run folder as a zip,
which the driver alone writes (:func:`sb3_mun.common.files.atomic_write_folder`). The
temporary folder is removed at the end, and an interrupted task (a cancelled one: the
driver was stopped) kills its run.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, List, Optional, Sequence, Tuple

from sb3_mun.common.files import atomic_write_folder, folder_bytes
from sb3_mun.common.run_folder import LATEST_CHECKPOINT

#: options whose values may name files of the driver, shipped with the run
FILE_OPTIONS = ("--hyperparams", "--params", "--mun")


def run_options(run_dir: Path, seed: int) -> List[str]:
    """The per-run options of one seed's run in ``run_dir``: ``--resume`` from its last
    checkpoint when it has one (whatever its method), else a fresh run there (``--overwrite``
    when the folder holds a run already).

    :param run_dir: the run folder
    :param seed: the run's seed
    """
    run_dir = Path(run_dir)
    if (run_dir / LATEST_CHECKPOINT).is_file():
        return ["--resume", str(run_dir), "--seed", str(seed)]
    overwrite = ["--overwrite"] if (run_dir / "config.yaml").exists() else []
    return ["--seed", str(seed), "--run-dir", str(run_dir), *overwrite]


@dataclass(frozen=True)
class RemoteRun:
    """What a worker needs to train one seed's run.

    :param seed: the run's seed
    :param train_args: the sweep's shared ``sb3-mun-train`` options
    :param files: ``(index in train_args, file name, content)`` of each option value that names
        a file on the driver
    :param folder: the run folder to resume as a zip (:func:`~sb3_mun.common.files.folder_bytes`),
        or ``None``: a fresh run
    """

    seed: int
    train_args: Tuple[str, ...]
    files: Tuple[Tuple[int, str, bytes], ...] = ()
    folder: Optional[bytes] = None

    @classmethod
    def of(cls, seed: int, train_args: Sequence[str], run_dir: Path) -> "RemoteRun":
        """The run of ``seed`` with the files its options name and, when ``run_dir`` holds a
        checkpoint, that folder to resume from.

        :param seed: the run's seed
        :param train_args: the sweep's shared options
        :param run_dir: the run's folder on the driver
        """
        files, option = [], None
        for i, item in enumerate(train_args):
            if item.startswith("--"):
                option, _, value = item.partition("=")
                if not value:
                    continue
            else:
                value = item
            if option in FILE_OPTIONS and Path(value).is_file():
                files.append((i, Path(value).name, Path(value).read_bytes()))
        folder = folder_bytes(run_dir) if (Path(run_dir) / LATEST_CHECKPOINT).is_file() else None
        return cls(int(seed), tuple(train_args), tuple(files), folder)

    def arguments(self, workdir: Path) -> List[str]:
        """The shared options with the shipped files written under ``workdir`` and named there."""
        args = list(self.train_args)
        for k, (i, name, data) in enumerate(self.files):
            path = workdir / "inputs" / str(k) / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
            option, eq, _ = args[i].partition("=")
            args[i] = f"{option}={path}" if eq and option.startswith("--") else str(path)
        return args


@dataclass(frozen=True)
class RunOutcome:
    """What a worker sends back of one run.

    :param seed: the run's seed
    :param returncode: the exit code of ``sb3-mun-train`` (0: done)
    :param log: its output (stdout and stderr)
    :param folder: its run folder as a zip, or ``None`` when it made none
    :param wall_s: the run's wall time on the worker (s)
    :param command: the command it ran (paths of the worker's temporary folder)
    """

    seed: int
    returncode: int
    log: bytes
    folder: Optional[bytes]
    wall_s: float
    command: List[str]


def train_remotely(context, run: RemoteRun) -> RunOutcome:
    """Train ``run`` in a temporary folder of this machine (a task of
    :class:`sb3_mun.common.runner.Engine`; ``context`` is unused).

    :param context: unused
    :param run: the run
    """
    with tempfile.TemporaryDirectory(prefix=f"sb3_mun_seed_{run.seed}_") as tmp:
        workdir = Path(tmp)
        run_dir = workdir / f"seed_{run.seed}"
        if run.folder is not None:
            atomic_write_folder(run_dir, run.folder)
        cmd = [sys.executable, "-m", "sb3_mun.cli.train", *run.arguments(workdir), *run_options(run_dir, run.seed)]
        log = workdir / "train.log"
        start = time.time()
        with open(log, "wb") as out:
            code = run_to_end(cmd, out, workdir)
        return RunOutcome(run.seed, code, log.read_bytes(), folder_bytes(run_dir) if run_dir.is_dir() else None,
                          round(time.time() - start, 1), cmd[1:])


def run_to_end(cmd: Sequence[str], out: IO[bytes], cwd: Path) -> int:
    """Run ``cmd`` in a process group of its own, its output to ``out``, and return its exit
    code. Interrupted meanwhile (a cancelled Ray task), the group is killed first: the command
    goes with the task. The wait is in short steps, since Ray cancels a running task by raising
    ``KeyboardInterrupt`` in it, which reaches Python code only, not a thread blocked in one
    ``waitpid``.

    :param cmd: the command
    :param out: where its stdout and stderr go
    :param cwd: its working folder
    """
    proc = subprocess.Popen(list(cmd), stdout=out, stderr=subprocess.STDOUT, cwd=cwd,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"), start_new_session=True,
                            preexec_fn=_die_with_parent)
    try:
        while True:
            try:
                return proc.wait(timeout=0.5)
            except subprocess.TimeoutExpired:
                continue
    except BaseException:
        _kill_group(proc)
        raise


def _die_with_parent() -> None:
    """In the child, before it runs: SIGKILL when the worker that started it dies (Linux's
    ``PR_SET_PDEATHSIG``; elsewhere nothing), so a killed worker leaves no run behind."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass


def _kill_group(proc: subprocess.Popen) -> None:
    """SIGKILL to the process group of ``proc`` (started in its own session), then reap it."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()
