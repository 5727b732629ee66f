"""Hyperparameter studies with Optuna (``sb3-mun-train --optimize``), rl-baselines3-zoo style.

A study lives in a storage that every worker opens by the same URL: a journal file
(``<study folder>/study.log`` by default, or any path ending in ``.log``; safe on a shared file
system) or any SQLAlchemy URL (``sqlite:///study.db`` on one machine, PostgreSQL or MySQL for
many). Each trial is an ordinary run folder ``<study folder>/trial_<number>/`` (its
``config.yaml``, TensorBoard events, ``evaluations.jsonl``) of either method; its value is
the best evaluation's score (what picks ``best_model.zip``: mean final served users on the
validation pool, or served users over the best known on the stream's validation UDs),
reported after every evaluation to the pruner. A worker that dies leaves its trial RUNNING
until its heartbeat is older than the grace period; the next trial any worker starts then
marks it FAIL, so a killed worker never blocks or corrupts the study, and the same command
again continues it. Ctrl-C or SIGTERM stops a study like a run: the trial in training saves
its final model and a checkpoint and ends as FAIL (SIGTERM to the command is passed on to its
worker processes), and the same command again continues the study. Workers that open a new
storage at the same moment (several commands started together) retry the creation of the
schema and of the study (:func:`retry_storage`). At the end a worker writes the best trial's
parameters as ``best_hyperparams.yml`` (for ``--hyperparams``) and ``best_mun.yml`` (for
``--mun``), ``report.md`` and the plots in ``plots/``.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple


from sb3_mun.common.signals import Terminated, exit_code, terminate_as_interrupt
from sb3_mun.experiment.study_storage import (  # noqa: F401 - the study's API, imported from here too
    HEARTBEAT_ATTR,
    STORAGE_TRIES,
    StorageUnavailable,
    make_storage,
    retry_storage,
    shown_storage,
)
from sb3_mun.experiment.search_spaces import (  # noqa: F401 - the study's API, imported from here too
    METHOD_SEARCHES,
    SEARCH_SPACES,
    SEARCHES,
    VALUE_TEXT,
    sample_params,
    search_keys,
    split_params,
)
from sb3_mun.experiment.study_report import best_hyperparams_yaml, throughput, write_report  # noqa: F401


# --------------------------------------------------------------------------- trials
class StudyFull(Exception):
    """The study already has ``--max-total-trials`` trials (a race of two workers)."""


def _counted(study: Any, before: Optional[int] = None) -> int:
    """Trials that count toward ``--max-total-trials``: complete, pruned or running (of those
    numbered below ``before``, when given)."""
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED, TrialState.RUNNING))
    return len(trials) if before is None else sum(t.number < before for t in trials)


@dataclass
class StudySpec:
    """What a study's workers share.

    :param study_name: the study's name in the storage
    :param study_dir: folder of the trials' run folders and the report
    :param storage: storage URL or journal path (:func:`make_storage`)
    :param train_kwargs: :class:`sb3_mun.experiment.manager.TrainConfig` fields of every trial (no
        ``run_dir``, ``overrides``, ``mun_overrides``)
    :param overrides: fixed hyperparameter overrides (``--params``) under the sampled ones
    :param mun_overrides: fixed MUNConfig overrides (``--mun``) under the sampled ones
    :param search: search space (:data:`SEARCHES`)
    :param n_evaluations: evaluations per trial (reports to the pruner)
    :param sampler: ``tpe`` or ``random``
    :param pruner: ``median`` or ``none``
    :param n_startup_trials: trials before the TPE sampler models and the pruner prunes
    :param heartbeat_s: heartbeat interval of running trials (s)
    :param threads: torch threads of each worker
    """

    study_name: str
    study_dir: Path
    storage: str
    train_kwargs: Dict[str, Any]
    overrides: Dict[str, Any] = field(default_factory=dict)
    mun_overrides: Dict[str, Any] = field(default_factory=dict)
    search: str = "dqn"
    n_evaluations: int = 4
    sampler: str = "tpe"
    pruner: str = "median"
    n_startup_trials: int = 5
    heartbeat_s: int = 60
    threads: int = 1

    def __post_init__(self) -> None:
        search_keys(self.search, self.method)
        if self.sampler not in ("tpe", "random"):
            raise ValueError(f"--sampler={self.sampler!r}: expected tpe or random")
        if self.pruner not in ("median", "none"):
            raise ValueError(f"--pruner={self.pruner!r}: expected median or none")
        for name in ("n_evaluations", "n_startup_trials", "threads"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= (0 if name == "n_startup_trials" else 1)):
                raise ValueError(f"--{name.replace('_', '-')}={value!r}: must be an int >= "
                                 f"{0 if name == 'n_startup_trials' else 1}")
        keys = set(search_keys(self.search, self.method))
        clash = sorted(set(self.overrides) & keys | set(self.mun_overrides) & keys)
        if clash:
            raise ValueError(f"{clash}: fixed by --params/--mun and searched by --search {self.search}; "
                             "drop them from one of the two")

    @property
    def method(self) -> str:
        """The trials' training method."""
        from sb3_mun.experiment.manager import resolve_method

        return resolve_method(self.train_kwargs.get("settings") or ("setting1",), self.train_kwargs.get("method"))

    @property
    def score_name(self) -> str:
        """The evaluation value a trial is judged by (:data:`sb3_mun.experiment.manager.SCORES`)."""
        from sb3_mun.config import on_stream
        from sb3_mun.experiment.manager import SCORES

        return SCORES["stream" if on_stream(self.train_kwargs.get("settings")) else "pools"]

    def recorded_config(self) -> Dict[str, Any]:
        """What every trial of the study shares, as the study records it (machine-specific
        options such as the device left out)."""
        local = ("device", "num_cpus", "tensorboard_log")
        kwargs = {k: v for k, v in self.train_kwargs.items() if k not in local}
        return json.loads(json.dumps({"train": kwargs, "params": self.overrides, "mun": self.mun_overrides,
                                      "search": self.search, "n_evaluations": self.n_evaluations}, default=str))

    def open_study(self) -> Any:
        """Create or load the study (the same call on every worker and machine; workers that
        make it at the same moment retry, :func:`retry_storage`).

        :raises ValueError: the storage holds a study of this name with another configuration
        :raises StorageUnavailable: the storage or study could not be opened
        """
        import optuna

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        sampler = (optuna.samplers.TPESampler(n_startup_trials=self.n_startup_trials, multivariate=True)
                   if self.sampler == "tpe" else optuna.samplers.RandomSampler())
        pruner = (optuna.pruners.MedianPruner(n_startup_trials=self.n_startup_trials,
                                              n_warmup_steps=self.n_evaluations // 3)
                  if self.pruner == "median" else optuna.pruners.NopPruner())
        storage = make_storage(self.storage, self.heartbeat_s)
        mine = self.recorded_config()

        def create() -> Tuple[Any, Any]:
            study = optuna.create_study(study_name=self.study_name, storage=storage, sampler=sampler,
                                        pruner=pruner, direction="maximize", load_if_exists=True)
            recorded = study.user_attrs.get("config")
            if recorded is None:
                study.set_user_attr("config", mine)
            return study, recorded

        study, recorded = retry_storage(create, f"study {self.study_name!r} in {shown_storage(self.storage)}")
        if recorded is not None and recorded != mine:
            differ = sorted(k for k in set(mine) | set(recorded) if mine.get(k) != recorded.get(k))
            raise ValueError(f"study {self.study_name!r} in {self.storage} was started with other options "
                             f"({', '.join(differ)} differ: {recorded} vs {mine}); run it with the same "
                             "options or pass another --study-name")
        return study

    def objective(self, trial: Any, max_total_trials: Optional[int] = None) -> float:
        """Train one trial's run; its value is its best evaluation's :attr:`score_name` (mean
        final served users on the paper's validation pool, or served users over the best known
        on the stream's validation UDs), each evaluation reported to the pruner."""
        import optuna

        from sb3_mun.experiment.manager import TrainConfig, train

        if max_total_trials is not None:
            earlier = _counted(trial.study, before=trial.number)
            if earlier >= max_total_trials:
                trial.study.stop()
                raise StudyFull(f"the study has {earlier} trials (--max-total-trials {max_total_trials})")
        hp, mun = sample_params(trial, self.search, self.method)
        run_dir = self.study_dir / f"trial_{trial.number}"
        trial.set_user_attr("run_dir", str(run_dir))
        kwargs = dict(self.train_kwargs, run_dir=run_dir, overwrite=True, overrides={**self.overrides, **hp},
                      mun_overrides={**self.mun_overrides, **mun}, progress_bar=False, verbose=0)
        if self.score_name == "served_final":  # evaluations every total / n_evaluations timesteps
            kwargs["eval_freq"] = max(1, int(self.train_kwargs["total_timesteps"]) // self.n_evaluations)
        elif kwargs.get("max_minutes") and "eval_every_s" not in self.overrides:  # in wall time
            kwargs["overrides"]["eval_every_s"] = 60.0 * float(kwargs["max_minutes"]) / self.n_evaluations
        reported: List[float] = []
        pruned: List[int] = []

        def on_evaluation(row: Dict[str, float]) -> bool:
            reported.append(float(row[self.score_name]))
            trial.report(reported[-1], len(reported))
            if trial.should_prune():
                pruned.append(len(reported))
                return False
            return True

        result = train(TrainConfig(**kwargs), on_evaluation=on_evaluation)
        if result.kmeans_served is not None:
            trial.set_user_attr("kmeans_served", float(result.kmeans_served))
        trial.set_user_attr("timesteps", int(result.timesteps))
        trial.set_user_attr("wall_s", round(float(result.wall_s), 1))
        if pruned:
            raise optuna.TrialPruned(f"pruned after {pruned[0]} evaluations")
        return float(result.best_score)


def run_worker(spec: StudySpec, n_trials: Optional[int], max_total_trials: Optional[int],
               worker: int = 0, verbose: int = 1) -> int:
    """One worker: run trials until ``n_trials`` of its own or the study has
    ``max_total_trials`` (COMPLETE, PRUNED or RUNNING).

    :param spec: the study
    :param n_trials: this worker's trials (``None``: no limit of its own)
    :param max_total_trials: the whole study's (``None``: no limit)
    :param worker: index of this worker on this machine (messages)
    :param verbose: 1: a line per finished trial
    :return: the trials this worker ran
    """
    import torch

    torch.set_num_threads(spec.threads)
    study = spec.open_study()
    done = 0
    while n_trials is None or done < n_trials:
        if max_total_trials is not None and _counted(study) >= max_total_trials:
            break
        study.optimize(lambda t: spec.objective(t, max_total_trials), n_trials=1, catch=(StudyFull,))
        done += 1
        if verbose:
            finished = [t for t in study.get_trials(deepcopy=False) if t.state.name != "RUNNING"]
            best = study.best_value if any(t.state.name == "COMPLETE" for t in finished) else None
            print(f"[worker {worker}] {done} trial(s) here; study: {len(finished)} finished"
                  + (f", best {best:.4g} {spec.score_name}" if best is not None else ""), flush=True)
    return done


def _worker_main(spec: StudySpec, n_trials: Optional[int], max_total_trials: Optional[int],
                 worker: int) -> None:
    """A worker process of :func:`optimize`: SIGTERM handled as Ctrl-C; an interrupted worker
    exits with :func:`sb3_mun.common.signals.exit_code` (130 or 143) and a line on stderr
    instead of a traceback (Optuna logs the failed trial's)."""
    with terminate_as_interrupt():
        try:
            run_worker(spec, n_trials, max_total_trials, worker)
        except KeyboardInterrupt as exc:
            print(f"[worker {worker}] stopped: {exc or 'Ctrl-C'}", file=sys.stderr, flush=True)
            sys.exit(exit_code(exc))


def optimize(spec: StudySpec, n_trials: Optional[int] = 20, max_total_trials: Optional[int] = None,
             n_jobs: int = 1, verbose: int = 1) -> Dict[str, Any]:
    """Run ``n_jobs`` workers of the study on this machine (processes), then write the report.

    Ctrl-C (the terminal's SIGINT reaches every worker) or SIGTERM (passed on to each worker
    here) stops the trials in training: each saves its run and ends as FAIL, then the
    :class:`KeyboardInterrupt` (:class:`~sb3_mun.common.signals.Terminated` for SIGTERM) is
    raised again, without a report.

    :param spec: the study
    :param n_trials: trials per worker
    :param max_total_trials: trials of the whole study (all workers, all machines)
    :param n_jobs: worker processes here
    :param verbose: 1: a line per finished trial
    :return: :func:`write_report`'s summary
    """
    if not (isinstance(n_jobs, int) and n_jobs >= 1):
        raise ValueError(f"--n-jobs={n_jobs!r}: must be an int >= 1")
    for name, value in (("--n-trials", n_trials), ("--max-total-trials", max_total_trials)):
        if value is not None and not (isinstance(value, int) and value >= 1):
            raise ValueError(f"{name}={value!r}: must be an int >= 1")
    spec.open_study()  # create it once before the workers race to (nothing is written if it fails)
    spec.study_dir.mkdir(parents=True, exist_ok=True)
    if n_jobs == 1:
        run_worker(spec, n_trials, max_total_trials, 0, verbose)
    else:
        ctx = multiprocessing.get_context("spawn")
        procs = [ctx.Process(target=_worker_main, args=(spec, n_trials, max_total_trials, w))
                 for w in range(n_jobs)]
        try:
            for p in procs:
                p.start()
            for p in procs:
                p.join()
        except KeyboardInterrupt as exc:
            started = [p for p in procs if p.pid is not None]
            if isinstance(exc, Terminated):  # Ctrl-C reached every worker from the terminal already
                for p in started:
                    if p.is_alive():
                        try:
                            os.kill(p.pid, exc.signum)
                        except ProcessLookupError:
                            pass
            for p in started:
                p.join()
            raise
    return write_report(spec)
