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
import random
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Tuple, TypeVar

import yaml

from sb3_mun.common.files import PathLike, atomic_write_text
from sb3_mun.common.signals import Terminated, exit_code, terminate_as_interrupt

T = TypeVar("T")

#: search spaces: name -> parameter -> (kind, arguments); kinds ``log`` / ``float`` / ``int``
#: (low, high) and ``cat`` (choices). ``dqn`` and ``teacher`` keys are the method's
#: hyperparameters (``--params``), the others MUNConfig fields (``--mun``)
SEARCH_SPACES: Dict[str, Dict[str, Tuple[str, Any]]] = {
    "dqn": {
        "learning_rate": ("log", (3e-5, 1e-3)),  # initial rate of the linear decay (lin_<value>)
        "batch_size": ("cat", (64, 128, 256)),
        "gamma": ("cat", (0.9, 0.95, 0.98, 0.99)),
        "tau": ("cat", (0.01, 0.05, 0.1, 0.5, 1.0)),
        "exploration_fraction": ("float", (0.05, 0.3)),
        "exploration_final_eps": ("float", (0.01, 0.2)),
        "n_steps": ("cat", (1, 2, 3, 5)),
        "train_freq": ("cat", (1, 2, 4)),
    },
    "teacher": {
        "learning_rate": ("log", (2e-4, 3e-3)),  # Adam's initial rate of the wall-time decay
        "final_lr_fraction": ("log", (0.01, 0.3)),
        "batch_size": ("cat", (128, 256, 512)),
        "gradient_steps": ("cat", (200, 400, 600, 1000)),
        "uds_per_round": ("cat", (100, 200, 400, 800)),
        "epsilon_rollin": ("float", (0.1, 0.5)),
        "epsilon_rollout": ("float", (0.0, 0.3)),
    },
    "reward": {
        "alpha1": ("float", (0.0, 2.0)),
        "alpha2": ("float", (0.0, 2.0)),
        "alpha3": ("float", (0.0, 2.0)),
        "d_p": ("float", (0.0, 6.0)),
    },
    "heatmap": {
        "coh_r_m": ("float", (25.0, 300.0)),
        "broad_r": ("int", (1, 10)),
        "heatmap_iters": ("int", (1, 6)),
    },
}
#: ``--search`` choices
SEARCHES = ("dqn", "teacher", "reward", "heatmap", "all")
#: the spaces each training method can search (``all``: every one of them)
METHOD_SEARCHES = {"dqn": ("dqn", "reward", "heatmap"), "teacher": ("teacher", "heatmap")}
#: what a trial's value is, by the score its runs are judged by
VALUE_TEXT = {"served_final": "best evaluation's mean final served users on the validation pool",
              "frac_best_known": "best validation's served users over the best known on the stream's validation UDs"}
#: Optuna's name of the journal-file heartbeat attribute of a running trial
HEARTBEAT_ATTR = "sb3_mun:heartbeat"
#: tries of :func:`retry_storage` before it gives up
STORAGE_TRIES = 8


def search_keys(search: str, method: str = "dqn") -> Dict[str, Tuple[str, Any]]:
    """The parameters of a ``--search`` choice.

    :param search: ``dqn``, ``teacher``, ``reward``, ``heatmap`` or ``all`` (the method's spaces)
    :param method: the training method, ``dqn`` or ``teacher`` (:data:`METHOD_SEARCHES`)
    """
    if search not in SEARCHES:
        raise ValueError(f"--search={search!r}: expected one of {SEARCHES}")
    if method not in METHOD_SEARCHES:
        raise ValueError(f"method={method!r}: expected one of {tuple(METHOD_SEARCHES)}")
    if search not in ("all",) + METHOD_SEARCHES[method]:
        raise ValueError(f"--search={search!r}: not a space of --method {method} "
                         f"(its spaces: {', '.join(METHOD_SEARCHES[method])}, all)")
    names = list(METHOD_SEARCHES[method]) if search == "all" else [search]
    return {k: v for n in names for k, v in SEARCH_SPACES[n].items()}


def sample_params(trial: Any, search: str, method: str = "dqn") -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """Sample one trial's parameters.

    :param trial: an ``optuna.Trial``
    :param search: the search space (:data:`SEARCHES`)
    :param method: the training method
    :return: ``(hyperparameter overrides, MUNConfig overrides)``
    """
    params: Dict[str, Any] = {}
    for name, (kind, args) in search_keys(search, method).items():
        if kind == "log":
            params[name] = trial.suggest_float(name, *args, log=True)
        elif kind == "float":
            params[name] = trial.suggest_float(name, *args)
        elif kind == "int":
            params[name] = trial.suggest_int(name, *args)
        else:
            params[name] = trial.suggest_categorical(name, list(args))
    return split_params(params, method)


def split_params(params: Dict[str, Any], method: str = "dqn") -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """A trial's ``params`` -> ``(hyperparameters, MUNConfig fields)`` as the run used them (a
    DQN's learning rate as ``lin_<value>``, the decay of ``dqn.yml``).

    :param params: the trial's parameters
    :param method: the training method (whose space holds the hyperparameters)
    """
    space = SEARCH_SPACES[method]
    hp = {k: v for k, v in params.items() if k in space}
    mun = {k: v for k, v in params.items() if k not in space}
    if method == "dqn" and "learning_rate" in hp:
        hp["learning_rate"] = f"lin_{hp['learning_rate']:.6g}"
    return hp, mun


# --------------------------------------------------------------------------- storage
def _journal_storage_class():
    import optuna
    from optuna.storages._heartbeat import BaseHeartbeat
    from optuna.trial import TrialState

    class HeartbeatJournalStorage(optuna.storages.JournalStorage, BaseHeartbeat):
        """Optuna's journal storage with the heartbeat that its RDB storage has: a running
        trial records the time every ``heartbeat_interval`` seconds; one older than
        ``grace_period`` is stale and the next trial started marks it FAIL."""

        def __init__(self, path: str, heartbeat_interval: int, grace_period: int) -> None:
            super().__init__(optuna.storages.journal.JournalFileBackend(path))
            self._heartbeat_interval = heartbeat_interval
            self._grace_period = grace_period

        def record_heartbeat(self, trial_id: int) -> None:
            self.set_trial_system_attr(trial_id, HEARTBEAT_ATTR, time.time())

        def _get_stale_trial_ids(self, study_id: int) -> List[int]:
            now = time.time()
            stale = []
            for t in self.get_all_trials(study_id, deepcopy=False, states=(TrialState.RUNNING,)):
                last = t.system_attrs.get(HEARTBEAT_ATTR)
                if last is None and t.datetime_start is not None:
                    last = t.datetime_start.timestamp()
                if last is not None and now - float(last) > self._grace_period:
                    stale.append(t._trial_id)
            return stale

        def get_heartbeat_interval(self) -> Optional[int]:
            return self._heartbeat_interval

        def get_heartbeat_stale_trial_callback(self):
            return None

    return HeartbeatJournalStorage


class StorageUnavailable(RuntimeError):
    """A storage or study that could not be opened in :data:`STORAGE_TRIES` tries."""


def _transient_storage_errors() -> Tuple[type, ...]:
    """The errors of workers that create one storage or study at the same moment: SQLAlchemy's
    ``IntegrityError`` (a row another worker inserted first, e.g. the schema version) and
    ``OperationalError`` (a table another worker created first, a locked SQLite file), Optuna's
    ``StorageInternalError`` (its wrapper of the latter) and ``DuplicatedStudyError``."""
    import optuna

    errors: Tuple[type, ...] = (optuna.exceptions.DuplicatedStudyError, optuna.exceptions.StorageInternalError)
    try:
        from sqlalchemy import exc
    except ImportError:  # a journal-file storage only
        return errors
    return errors + (exc.IntegrityError, exc.OperationalError)


def retry_storage(fn: Callable[[], T], what: str, tries: int = STORAGE_TRIES, base_s: float = 0.05,
                  max_s: float = 1.0) -> T:
    """``fn()``, called again after the errors of simultaneous starts
    (:func:`_transient_storage_errors`), with a jittered exponential backoff.

    :param fn: opens the storage or study (safe to call again)
    :param what: what it opens (the error message)
    :param tries: calls at most
    :param base_s: the first wait (s), doubled after each failed call (times a random
        factor in [0.5, 1.5])
    :param max_s: the longest wait (s), before the random factor
    :raises StorageUnavailable: every call failed; the last error is its cause
    """
    if not (isinstance(tries, int) and tries >= 1):
        raise ValueError(f"tries={tries!r}: must be an int >= 1")
    errors = _transient_storage_errors()
    jitter = random.SystemRandom()  # workers forked with one random state wait differently
    for attempt in range(tries):
        try:
            return fn()
        except errors as exc:
            if attempt + 1 >= tries:
                first = (str(exc).strip().splitlines() or [""])[0]
                raise StorageUnavailable(f"{what}: failed {tries} times, last with {type(exc).__name__}: "
                                         f"{first}") from exc
        time.sleep(jitter.uniform(0.5, 1.5) * min(max_s, base_s * 2 ** attempt))
    raise AssertionError("unreachable")  # the last try returns or raises


def shown_storage(storage: str) -> str:
    """A storage URL as messages show it: a password replaced by ``***``.

    :param storage: a journal path or SQLAlchemy URL
    """
    if "://" not in storage:
        return storage
    try:
        from sqlalchemy.engine import make_url

        return make_url(storage).render_as_string(hide_password=True)
    except Exception:  # not a URL SQLAlchemy reads: the error that follows says so
        return storage


def make_storage(storage: str, heartbeat_s: int = 60) -> Any:
    """An Optuna storage with a heartbeat: a journal file for a path ending in ``.log``, else
    an RDB storage for the SQLAlchemy URL (its schema creation retried when other workers
    create it at the same moment: :func:`retry_storage`).

    :param storage: ``path/to/study.log`` or ``sqlite:///study.db``, ``postgresql://...``
    :param heartbeat_s: heartbeat interval of running trials (s); a trial without a heartbeat
        for ``3 * heartbeat_s`` is stale
    :raises StorageUnavailable: the RDB storage could not be opened
    """
    import optuna

    if not (isinstance(heartbeat_s, int) and heartbeat_s >= 1):
        raise ValueError(f"--heartbeat-s={heartbeat_s!r}: must be an int >= 1")
    grace = 3 * heartbeat_s
    if storage.endswith(".log"):
        Path(storage).parent.mkdir(parents=True, exist_ok=True)
        return _journal_storage_class()(storage, heartbeat_s, grace)
    if "://" not in storage:
        raise ValueError(f"--storage={storage!r}: expected a SQLAlchemy URL (sqlite:///study.db, "
                         "postgresql://user:pass@host/db) or a journal file path ending in .log")
    import warnings

    def rdb() -> Any:
        with warnings.catch_warnings():  # optuna marks the RDB heartbeat experimental
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return optuna.storages.RDBStorage(storage, heartbeat_interval=heartbeat_s, grace_period=grace)

    return retry_storage(rdb, f"storage {shown_storage(storage)}")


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
    spec.study_dir.mkdir(parents=True, exist_ok=True)
    spec.open_study()  # create it once before the workers race to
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


# --------------------------------------------------------------------------- report
def best_hyperparams_yaml(params: Dict[str, Any], base: Optional[PathLike] = None, method: str = "dqn") -> str:
    """A hyperparameter file (``--hyperparams``) with the best trial's parameters of the method:
    the base file with them in ``default`` and in every setting entry that sets them itself.

    :param params: the best trial's parameters (:func:`split_params` picks the method's)
    :param base: the file the study started from (default: the package's file of the method)
    :param method: the training method
    """
    from sb3_mun.common.hyperparams import HYPERPARAMS

    hp, _ = split_params(params, method)
    data = yaml.safe_load(Path(str(base or HYPERPARAMS[method])).read_text()) or {}
    for name, entry in data.items():
        if isinstance(entry, dict):
            for key, value in hp.items():
                if name == "default" or key in entry:
                    entry[key] = value
    head = f"# the best trial's {method} hyperparameters (sb3-mun-train --optimize); use with --hyperparams\n"
    return head + yaml.safe_dump(data, sort_keys=False)


def throughput(trials: List[Any]) -> Optional[Dict[str, float]]:
    """Finished trials (complete or pruned) per hour of the study's wall time, from the first
    trial's start to the last one's end, and the mean wall time of a trial.

    :param trials: the study's ``FrozenTrial`` list
    """
    done = [t for t in trials if t.state.name in ("COMPLETE", "PRUNED")
            and t.datetime_start is not None and t.datetime_complete is not None]
    if not done:
        return None
    start = min(t.datetime_start for t in done)
    end = max(t.datetime_complete for t in done)
    span_h = max((end - start).total_seconds() / 3600.0, 1e-9)
    mean_min = sum((t.datetime_complete - t.datetime_start).total_seconds() for t in done) / len(done) / 60.0
    return {"finished": len(done), "span_h": round(span_h, 4), "trials_per_hour": round(len(done) / span_h, 2),
            "mean_trial_min": round(mean_min, 2)}


def write_report(spec: StudySpec) -> Dict[str, Any]:
    """``best_hyperparams.yml``, ``best_mun.yml``, ``report.md`` (+ ``report.json``) and
    ``plots/*.png`` in the study folder, from the study's trials so far.

    :param spec: the study
    :return: ``{"n_trials": {state: count}, "best": {...} or None, "files": [...]}``
    """
    import optuna

    study = spec.open_study()
    trials = study.get_trials(deepcopy=False)
    states: Dict[str, int] = {}
    for t in trials:
        states[t.state.name] = states.get(t.state.name, 0) + 1
    complete = [t for t in trials if t.state.name == "COMPLETE"]
    out_dir = spec.study_dir
    summary: Dict[str, Any] = {"study": spec.study_name, "storage": spec.storage, "search": spec.search,
                               "n_trials": states, "throughput": throughput(trials), "best": None, "files": []}
    if not complete:
        atomic_write_text(out_dir / "report.json", json.dumps(summary, indent=2) + "\n")
        return summary
    best = max(complete, key=lambda t: t.value)
    hp, mun = split_params(best.params, spec.method)
    summary["best"] = {"number": best.number, "value": best.value, "params": best.params,
                       "run_dir": best.user_attrs.get("run_dir"),
                       "kmeans_served": best.user_attrs.get("kmeans_served")}
    files = [out_dir / "best_hyperparams.yml", out_dir / "best_mun.yml", out_dir / "report.md",
             out_dir / "report.json"]
    atomic_write_text(files[0], best_hyperparams_yaml(best.params, spec.train_kwargs.get("hyperparams"),
                                                      spec.method))
    atomic_write_text(files[1], "# the best trial's MUNConfig fields; use with --mun " + str(files[1]) + "\n"
                      + yaml.safe_dump({**spec.mun_overrides, **mun}, sort_keys=False))
    importances: Dict[str, float] = {}
    if len(complete) >= 2 and best.params:
        try:
            importances = {k: float(v) for k, v in optuna.importance.get_param_importances(study).items()}
        except (RuntimeError, ValueError):  # too few distinct trials for the evaluator
            importances = {}
    summary["importances"] = importances
    top = sorted(complete, key=lambda t: t.value, reverse=True)[:5]
    lines = [f"# Study `{spec.study_name}`", "",
             f"Storage `{spec.storage}`; method `{spec.method}`; search `{spec.search}`; value: "
             + VALUE_TEXT[spec.score_name] + ".", "",
             "Trials: " + ", ".join(f"{n} {s.lower()}" for s, n in sorted(states.items()))
             + (f"; {summary['throughput']['trials_per_hour']:.1f} finished trials per hour over "
                f"{summary['throughput']['span_h'] * 60:.0f} min, {summary['throughput']['mean_trial_min']:.1f} min "
                "per trial" if summary["throughput"] else ""), "",
             f"Best: trial {best.number}, {best.value:.4g}"
             + (f" (K-means {best.user_attrs['kmeans_served']:.2f})" if "kmeans_served" in best.user_attrs else "")
             + f", run `{best.user_attrs.get('run_dir')}`", "",
             "| param | value | importance |", "|---|---|---|"]
    for k, v in best.params.items():
        imp = f"{importances[k]:.3f}" if k in importances else "-"
        lines.append(f"| `{k}` | {v:.4g} | {imp} |" if isinstance(v, float) else f"| `{k}` | {v} | {imp} |")
    lines += ["", "Top trials:", "", "| trial | value | wall (min) | params |", "|---|---|---|---|"]
    for t in top:
        params = ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in t.params.items())
        lines.append(f"| {t.number} | {t.value:.2f} | {t.user_attrs.get('wall_s', 0) / 60:.1f} | {params} |")
    lines += ["", "Use the best parameters: `sb3-mun-train ... --hyperparams best_hyperparams.yml "
              "--mun best_mun.yml`", ""]
    atomic_write_text(files[2], "\n".join(lines))
    files += _plots(study, out_dir / "plots", len(complete) >= 2 and bool(best.params))
    summary["files"] = [str(f) for f in files]
    atomic_write_text(files[3], json.dumps(summary, indent=2) + "\n")
    return summary


def _plots(study: Any, folder: Path, with_importances: bool) -> List[Path]:
    """Optuna's matplotlib plots as PNG (optimization history, intermediate values, importances)."""
    import warnings

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from optuna import visualization

    from sb3_mun.common.files import atomic_write_with

    plots: List[Tuple[str, Callable[..., Any]]] = [
        ("optimization_history", visualization.matplotlib.plot_optimization_history),
        ("intermediate_values", visualization.matplotlib.plot_intermediate_values)]
    if with_importances:
        plots.append(("param_importances", visualization.matplotlib.plot_param_importances))
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for name, plot in plots:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # optuna marks its matplotlib plots experimental
            try:
                ax = plot(study)
            except (RuntimeError, ValueError):
                continue
        fig = ax.figure if hasattr(ax, "figure") else ax.flat[0].figure
        path = folder / f"{name}.png"
        atomic_write_with(path, lambda p: fig.savefig(p, dpi=100, bbox_inches="tight", format="png"), suffix=".png")
        plt.close(fig)
        out.append(path)
    return out
