"""Seed sweeps: one training configuration over several seeds, in parallel processes or on a
Ray cluster.

``sb3-mun-train --seeds 0,1,2 --n-workers 2 <the run's other options>`` trains one run per
seed, each an ordinary ``sb3-mun-train`` process with ``--seed <s>`` and ``--run-dir
<sweep folder>/seed_<s>``, at most ``n_workers`` at once. The sweep folder holds
``sweep.json`` (the shared options, the seeds, each run's state, exit code, wall time and log
file), rewritten atomically after every change. Ctrl-C or SIGTERM to the sweep sends the same
signal to each running run's process group; each saves its final model and a checkpoint, and
the sweep records it as interrupted. Running the same command again continues the sweep:
finished runs are kept, interrupted DQN runs resume from their last checkpoint, the others
start again. ``sb3-mun-evaluate --model <sweep folder>`` scores every seed's model and
reports the mean over seeds with a 95 % interval across seeds (:mod:`sb3_mun.evaluation.seed_stats`).

On a Ray cluster (``--ray ADDRESS``: :class:`sb3_mun.common.runner.Engine`), each run is one
task: the same command in a temporary folder of a worker (:mod:`sb3_mun.experiment.remote_run`),
whose run folder and log come back to this process as bytes; it alone writes them, each run
folder atomically, as each run ends. Stopped, the sweep cancels the runs on the cluster and
records them as interrupted: the finished runs are kept, the interrupted ones start again
from their start (or from a checkpoint the sweep folder holds) when the same command runs again.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

from sb3_mun.common.files import PathLike, atomic_write_folder, atomic_write_text
from sb3_mun.common.signals import Terminated
from sb3_mun.experiment.remote_run import RemoteRun, run_options, train_remotely

#: name of a sweep's manifest inside its folder
SWEEP_FILE = "sweep.json"
#: options of the sweep itself or that it sets per run (so they may not be in its shared options)
PER_RUN_OPTIONS = ("--seed", "--run-dir", "--resume", "--overwrite", "--seeds", "--n-workers", "--ray")


def parse_seeds(text: str) -> List[int]:
    """``"0,1,2"`` -> ``[0, 1, 2]``; ``"0-4"`` -> ``[0, 1, 2, 3, 4]``.

    :param text: comma-separated seeds or ``first-last`` ranges
    :raises ValueError: an empty list or range, a non-integer, a negative or a repeated seed
    """
    seeds: List[int] = []
    for part in (p.strip() for p in str(text).split(",")):
        if not part:
            continue
        first, _, last = part.partition("-")
        if not first.isdigit() or not (last.isdigit() or last == "" and "-" not in part):
            raise ValueError(f"--seeds={text!r}: {part!r} is not a seed >= 0 or a first-last range")
        lo, hi = int(first), int(last or first)
        if hi < lo:
            raise ValueError(f"--seeds={text!r}: the range {part!r} is empty")
        seeds.extend(range(lo, hi + 1))
    if not seeds:
        raise ValueError(f"--seeds={text!r}: no seed given")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds={text!r}: a seed is repeated")
    return seeds


def strip_options(argv: Sequence[str], options: Sequence[str]) -> List[str]:
    """``argv`` without the given options and their values (``--opt v`` and ``--opt=v``).

    Used to pass a sweep's shared options on to each run. The listed options take exactly one
    value or none (``--overwrite``).

    :param argv: command-line arguments
    :param options: option names to drop
    """
    flags = {"--overwrite"}
    out: List[str] = []
    skip = False
    for item in argv:
        if skip:
            skip = False
            continue
        name = item.split("=", 1)[0]
        if name in options:
            skip = "=" not in item and name not in flags
            continue
        out.append(item)
    return out


def seed_run_dir(sweep_dir: PathLike, seed: int) -> Path:
    """The run folder of one seed of a sweep: ``<sweep_dir>/seed_<seed>``."""
    return Path(sweep_dir) / f"seed_{seed}"


def read_sweep(sweep_dir: PathLike) -> Optional[Dict[str, Any]]:
    """A sweep folder's ``sweep.json`` (``None`` when the folder holds no sweep)."""
    path = Path(sweep_dir) / SWEEP_FILE
    return json.loads(path.read_text()) if path.is_file() else None


def sweep_model_paths(sweep_dir: PathLike, finished_only: bool = True) -> List[Path]:
    """The run folders of a sweep, in seed order (those that finished, by default).

    :param sweep_dir: a folder holding ``sweep.json``
    :param finished_only: leave out runs that have not finished
    :raises FileNotFoundError: no ``sweep.json`` in the folder
    """
    sweep = read_sweep(sweep_dir)
    if sweep is None:
        raise FileNotFoundError(f"{sweep_dir}: no {SWEEP_FILE} (not a seed sweep folder)")
    runs = sorted(sweep["runs"].values(), key=lambda r: r["seed"])
    return [Path(sweep_dir) / r["run_dir"] for r in runs if r["state"] == "done" or not finished_only]


class SeedSweep:
    """Run one configuration over several seeds, ``n_workers`` processes at a time, or each
    run as one task of a Ray cluster.

    :param train_args: the shared ``sb3-mun-train`` options (no per-run option of
        :data:`PER_RUN_OPTIONS`)
    :param seeds: the seeds, one run each
    :param sweep_dir: the sweep folder (runs in ``seed_<s>/``, logs in ``logs/``)
    :param n_workers: runs at the same time (one process each)
    :param python: the interpreter that runs ``sb3_mun.cli.train`` (on a cluster: each worker's own)
    :param verbose: 0 silent, 1 a line per started and finished run
    :param ray_address: a Ray cluster that trains the runs (:func:`sb3_mun.common.runner.connect_ray`;
        ``n_workers`` is then ignored), or ``None``: local processes
    :param cpus_per_run: the cluster's CPUs each run holds (its torch threads, its processes)
    """

    def __init__(self, train_args: Sequence[str], seeds: Sequence[int], sweep_dir: PathLike,
                 n_workers: int = 1, python: str = sys.executable,
                 verbose: int = 1, ray_address: Optional[str] = None, cpus_per_run: int = 1) -> None:
        if not (isinstance(n_workers, int) and n_workers >= 1):
            raise ValueError(f"--n-workers={n_workers!r}: must be an int >= 1")
        clash = sorted({a.split("=", 1)[0] for a in train_args} & set(PER_RUN_OPTIONS))
        if clash:
            raise ValueError(f"{clash}: a seed sweep sets these per run itself")
        self.train_args = list(train_args)
        self.seeds = list(seeds)
        self.sweep_dir = Path(sweep_dir)
        self.n_workers = n_workers
        self.python = python
        self.verbose = verbose
        self.ray_address = ray_address
        self.cpus_per_run = cpus_per_run
        self.state = self._load_or_create()

    @staticmethod
    def _new_entry(seed: int) -> Dict[str, Any]:
        """The manifest entry of a run not started yet (paths relative to the sweep folder)."""
        return {"seed": seed, "run_dir": seed_run_dir(".", seed).name, "state": "pending",
                "returncode": None, "wall_s": 0.0, "log": f"logs/seed_{seed}.log"}

    def _load_or_create(self) -> Dict[str, Any]:
        old = read_sweep(self.sweep_dir)
        if old is None:
            return {"train_args": self.train_args, "seeds": self.seeds,
                    "runs": {str(s): self._new_entry(s) for s in self.seeds}}
        if old["train_args"] != self.train_args:
            raise ValueError(f"{self.sweep_dir} holds a sweep of other options ({' '.join(old['train_args'])}); "
                             "continue it with the same options or pass another --run-dir")
        for s in self.seeds:  # more seeds for the same configuration
            old["runs"].setdefault(str(s), self._new_entry(s))
        old["seeds"] = sorted(set(old["seeds"]) | set(self.seeds))
        return old

    def _save(self) -> None:
        atomic_write_text(self.sweep_dir / SWEEP_FILE, json.dumps(self.state, indent=2) + "\n")

    def command(self, seed: int) -> List[str]:
        """The ``sb3-mun-train`` command of one seed's run (resuming an interrupted one from its
        last checkpoint, whatever its method)."""
        return [self.python, "-m", "sb3_mun.cli.train", *self.train_args,
                *run_options(seed_run_dir(self.sweep_dir, seed), seed)]

    def run(self) -> Dict[str, Any]:
        """Train every seed that has not finished; returns the manifest (``sweep.json``)."""
        self.sweep_dir.mkdir(parents=True, exist_ok=True)
        (self.sweep_dir / "logs").mkdir(exist_ok=True)
        todo = [s for s in self.seeds if self.state["runs"][str(s)]["state"] != "done"]
        if self.ray_address is not None:
            return self._run_on_ray(todo)
        running: Dict[int, Any] = {}
        try:
            while todo or running:
                while todo and len(running) < self.n_workers:
                    seed = todo.pop(0)
                    entry = self.state["runs"][str(seed)]
                    log = open(self.sweep_dir / entry["log"], "a")
                    cmd = self.command(seed)
                    env = dict(os.environ, PYTHONUNBUFFERED="1")
                    start = time.time()
                    # its own process group: a signal reaches each run once, forwarded below
                    # (one statement: an interrupt cannot fall between the start and the record)
                    running[seed] = (subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env,
                                                      start_new_session=True), log, start)
                    entry.update(state="running", command=cmd[1:])
                    self._save()
                    if self.verbose:
                        print(f"seed {seed}: started ({self.sweep_dir / entry['log']})", flush=True)
                time.sleep(0.5)
                for seed, (proc, log, start) in list(running.items()):
                    code = proc.poll()
                    if code is None:
                        continue
                    log.close()
                    del running[seed]
                    entry = self.state["runs"][str(seed)]
                    entry.update(state="done" if code == 0 else "failed", returncode=code,
                                 wall_s=round(entry["wall_s"] + time.time() - start, 1))
                    self._save()
                    if self.verbose:
                        print(f"seed {seed}: {entry['state']} (exit {code}, {entry['wall_s'] / 60:.1f} min)",
                              flush=True)
        except KeyboardInterrupt as exc:
            # the same signal to each run's process group: each saves its final model and a checkpoint
            signum = exc.signum if isinstance(exc, Terminated) else int(signal.SIGINT)
            for seed, (proc, log, start) in running.items():
                _signal_group(proc, signum)
            for seed, (proc, log, start) in running.items():
                proc.wait()
                log.close()
                entry = self.state["runs"][str(seed)]
                entry.update(state="done" if proc.returncode == 0 else "interrupted", returncode=proc.returncode,
                             wall_s=round(entry["wall_s"] + time.time() - start, 1))
            self._save()
            if self.verbose:
                print(f"sweep {self.sweep_dir}: {signal.Signals(signum).name}: {len(running)} running run(s) "
                      "stopped and saved; the same command continues the sweep", flush=True)
            raise
        return self.state

    def _run_on_ray(self, todo: List[int]) -> Dict[str, Any]:
        """:meth:`run` on the Ray cluster: one task per run, each run folder written here as its
        task ends."""
        from sb3_mun.common.runner import Engine

        runs = [RemoteRun.of(s, self.train_args, seed_run_dir(self.sweep_dir, s)) for s in todo]
        for seed in todo:
            self.state["runs"][str(seed)].update(state="running", engine=f"ray {self.ray_address}")
        self._save()
        if self.verbose and todo:
            print(f"seeds {todo}: sent to the Ray cluster at {self.ray_address} ({self.cpus_per_run} CPU(s) each)",
                  flush=True)

        def store(i: int, outcome) -> None:
            entry = self.state["runs"][str(outcome.seed)]
            with open(self.sweep_dir / entry["log"], "ab") as log:
                log.write(outcome.log)
            if outcome.folder is not None:
                atomic_write_folder(seed_run_dir(self.sweep_dir, outcome.seed), outcome.folder)
            entry.update(state="done" if outcome.returncode == 0 else "failed", returncode=outcome.returncode,
                         wall_s=round(entry["wall_s"] + outcome.wall_s, 1), command=outcome.command)
            self._save()
            if self.verbose:
                print(f"seed {outcome.seed}: {entry['state']} (exit {outcome.returncode}, "
                      f"{outcome.wall_s / 60:.1f} min on the cluster)", flush=True)

        engine = Engine(ray_address=self.ray_address, cpus_per_task=self.cpus_per_run)
        try:
            engine.map(train_remotely, runs, on_result=store)
        except BaseException as exc:  # an interrupt (or a lost cluster): the runs not back are cancelled
            left = [s for s in todo if self.state["runs"][str(s)]["state"] == "running"]
            for seed in left:
                self.state["runs"][str(seed)].update(state="interrupted", returncode=None)
            self._save()
            if self.verbose and isinstance(exc, KeyboardInterrupt):
                signum = exc.signum if isinstance(exc, Terminated) else int(signal.SIGINT)
                print(f"sweep {self.sweep_dir}: {signal.Signals(signum).name}: {len(left)} run(s) on the cluster "
                      "cancelled (finished runs kept); the same command trains them again", flush=True)
            raise
        return self.state


def _signal_group(proc: subprocess.Popen, signum: int) -> None:
    """Send ``signum`` to the process group of ``proc`` (started with its own session), unless
    it has ended."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signum)
    except ProcessLookupError:  # ended in the meantime
        pass
