"""The one place that shares work out, whatever the engine: this process, local worker
processes (joblib, ``--n-jobs N``) or a Ray cluster (``--ray ADDRESS``, the ``cluster`` extra).

Work is a list of *tasks* and one function ``fn(context, task) -> result``; the *context* is
what every task needs and is the same for all of them (e.g. the models), built once per
worker process by ``setup(shared)`` from the ``shared`` value. :meth:`Engine.map` returns
the results in the tasks' order, whatever the engine, so a caller's numbers do not depend on
it.

- ``"local"`` (``n_jobs=1``, no Ray): the tasks run here, one after the other.
- ``"processes"`` (``n_jobs > 1``): the tasks are shared out in ``n_jobs`` bins by their cost
  (:func:`sb3_mun.common.scheduling.share_out`, longest first) and each bin runs in one joblib
  process, which builds the context once.
- ``"ray"``: one Ray task per task, submitted costliest first and scheduled by Ray over every
  node of the cluster; ``shared`` goes once into Ray's object store (no shared filesystem
  assumed) and each worker process builds its context once; the results come back to the
  driver, which alone writes files. A task whose node dies runs again elsewhere
  (``max_retries``), so a lost node costs time, not results. A task holds ``cpus_per_task``
  of the cluster's CPUs while it runs. An interrupt of the driver (Ctrl-C, SIGTERM) cancels
  the tasks not done yet: a running one gets a ``KeyboardInterrupt`` on its worker.
"""

from __future__ import annotations

import signal
import threading
import uuid
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Optional, Sequence

from sb3_mun.common.scheduling import share_out
from sb3_mun.common.signals import Terminated, received_termination

#: an engine's kinds, by :attr:`Engine.kind`
ENGINES = ("local", "processes", "ray")
#: tries of a Ray task after its worker or node died (Ray's ``max_retries``)
RAY_TASK_RETRIES = 4
#: seconds an interrupted driver waits for its cancelled Ray tasks to end (their clean-up)
RAY_CANCEL_WAIT_S = 10.0

#: per worker process: the contexts built by ``setup``, by the key of their ``shared`` value
_CONTEXTS: Dict[str, Any] = {}
#: the Ray cluster of every :class:`Engine` of this process that names none (:func:`use_ray`)
_DEFAULT_RAY: Optional[str] = None


def _context(key: str, setup: Optional[Callable[[Any], Any]], shared: Any) -> Any:
    """The context of ``shared`` in this process, built once (the last two kept)."""
    if setup is None:
        return shared
    if key not in _CONTEXTS:
        while len(_CONTEXTS) >= 2:
            _CONTEXTS.pop(next(iter(_CONTEXTS)))
        _CONTEXTS[key] = setup(shared)
    return _CONTEXTS[key]


def _run_bin(fn: Callable[[Any, Any], Any], setup: Optional[Callable[[Any], Any]], shared: Any,
             key: str, tasks: List[Any]) -> List[Any]:
    context = _context(key, setup, shared)
    return [fn(context, task) for task in tasks]


def _run_one(fn: Callable[[Any, Any], Any], setup: Optional[Callable[[Any], Any]], shared: Any,
             key: str, task: Any) -> Any:
    return fn(_context(key, setup, shared), task)


def connect_ray(address: str, **init_kwargs: Any) -> None:
    """Connect this process to the Ray cluster at ``address`` (``"auto"``: the one
    ``ray start --head`` started on this machine; ``"host:6379"``; ``"ray://host:10001"``),
    unless it is connected already. A SIGTERM handler of this process stays in place (``ray.init``
    puts one that exits at once in its stead), so that SIGTERM still stops a command as Ctrl-C does
    (:func:`sb3_mun.common.signals.terminate_as_interrupt`).

    :param address: the cluster's address
    :param init_kwargs: further arguments of ``ray.init``
    :raises ValueError: Ray is not installed (``pip install .[cluster]``)
    """
    try:
        import ray
    except ImportError:
        raise ValueError(f"--ray {address}: Ray is not installed (pip install 'sb3_mun[cluster]' "
                         "or pip install ray)") from None
    if ray.is_initialized():
        return
    main = threading.current_thread() is threading.main_thread()
    previous = signal.getsignal(signal.SIGTERM) if main else None
    ray.init(address=address, logging_level="WARNING", log_to_driver=False, **init_kwargs)
    if callable(previous) and signal.getsignal(signal.SIGTERM) is not previous:
        # ray.init's handler exits at once: the caller's stays (SIGTERM as Ctrl-C: sb3_mun.common.signals)
        signal.signal(signal.SIGTERM, previous)


def use_ray(address: Optional[str]) -> None:
    """Connect this process to a Ray cluster and share all its work out there: every
    :class:`Engine` that names no cluster then uses this one (``train.py --ray``: the teacher's
    labels and the validation's placements, wherever they are computed); ``None``: back to
    local processes.

    :param address: the cluster's address (:func:`connect_ray`), or ``None``
    """
    global _DEFAULT_RAY
    if address is not None:
        connect_ray(address)
    _DEFAULT_RAY = address


@dataclass(frozen=True)
class Engine:
    """Where work runs: here, ``n_jobs`` local processes or a Ray cluster.

    :param n_jobs: local worker processes (1: this process); ignored with ``ray_address``
    :param ray_address: a Ray cluster's address (:func:`connect_ray`), or ``None``: the one
        :func:`use_ray` set, if any
    :param cpus_per_task: the cluster's CPUs each Ray task holds (e.g. a training run's torch
        threads); ignored without Ray
    """

    n_jobs: int = 1
    ray_address: Optional[str] = None
    cpus_per_task: int = 1

    def __post_init__(self) -> None:
        if not (isinstance(self.n_jobs, int) and not isinstance(self.n_jobs, bool) and self.n_jobs >= 1):
            raise ValueError(f"n_jobs={self.n_jobs!r}: must be an int >= 1")
        if self.ray_address is not None and not (isinstance(self.ray_address, str) and self.ray_address):
            raise ValueError(f"ray_address={self.ray_address!r}: must be a non-empty address or 'auto'")
        if not (isinstance(self.cpus_per_task, int) and not isinstance(self.cpus_per_task, bool)
                and self.cpus_per_task >= 1):
            raise ValueError(f"cpus_per_task={self.cpus_per_task!r}: must be an int >= 1")

    @property
    def address(self) -> Optional[str]:
        """The Ray cluster's address, or ``None``: local."""
        return self.ray_address if self.ray_address is not None else _DEFAULT_RAY

    @property
    def kind(self) -> str:
        """``"ray"``, ``"processes"`` or ``"local"``."""
        return "ray" if self.address is not None else "processes" if self.n_jobs > 1 else "local"

    @property
    def workers(self) -> int:
        """How many tasks run at once: ``n_jobs``, or the Ray cluster's CPUs."""
        if self.kind != "ray":
            return self.n_jobs
        import ray

        connect_ray(self.address)
        return max(1, int(ray.cluster_resources().get("CPU", 1)))

    def map(self, fn: Callable[[Any, Any], Any], tasks: Sequence[Any], shared: Any = None,
            setup: Optional[Callable[[Any], Any]] = None, costs: Optional[Sequence[float]] = None,
            progress: bool = False, desc: str = "tasks",
            on_done: Optional[Callable[[int, int], None]] = None,
            on_result: Optional[Callable[[int, Any], None]] = None) -> List[Any]:
        """``[fn(context, task) for task in tasks]``, in the tasks' order, on this engine.

        :param fn: a module-level function ``fn(context, task) -> result`` (picklable)
        :param tasks: the tasks (picklable)
        :param shared: what every task needs, sent once per worker (Ray: once to the cluster)
        :param setup: ``setup(shared) -> context``, run once per worker process (``None``: the
            context is ``shared``)
        :param costs: each task's expected cost (any unit): the costliest start first
        :param progress: a progress bar over every task, wherever it runs
        :param desc: the progress bar's label
        :param on_done: called with ``(done, total)`` on the driver after each finished task
            (after each finished bin with processes)
        :param on_result: called with ``(index, result)`` on the driver as each result comes in
            (e.g. to store it before the others are done)
        :return: the results, in the tasks' order
        """
        tasks = list(tasks)
        costs = [1.0] * len(tasks) if costs is None else [float(c) for c in costs]
        if len(costs) != len(tasks):
            raise ValueError(f"costs: {len(costs)} values for {len(tasks)} tasks")
        key = uuid.uuid4().hex
        bar = progress_bar(progress, len(tasks), desc)
        try:
            if self.kind == "ray":
                return self._map_ray(fn, tasks, shared, setup, costs, key, bar, on_done, on_result)
            if self.kind == "processes" and len(tasks) > 1:
                return self._map_processes(fn, tasks, shared, setup, costs, key, bar, on_done, on_result)
            context = setup(shared) if setup is not None else shared
            out = []
            for i, task in enumerate(tasks):
                out.append(fn(context, task))
                if on_result is not None:
                    on_result(i, out[-1])
                _advance(bar, 1, len(out), len(tasks), on_done)
            return out
        finally:
            if bar is not None:
                bar.close()

    def _map_processes(self, fn, tasks, shared, setup, costs, key, bar, on_done, on_result) -> List[Any]:
        from joblib import Parallel, delayed

        bins = share_out(costs, min(self.n_jobs, len(tasks)))
        parts = Parallel(n_jobs=len(bins), return_as="generator")(
            delayed(_run_bin)(fn, setup, shared, key, [tasks[i] for i in b]) for b in bins)
        out: List[Any] = [None] * len(tasks)
        done = 0
        for b, results in zip(bins, parts):
            for i, r in zip(b, results):
                out[i] = r
                if on_result is not None:
                    on_result(i, r)
            done += len(b)
            _advance(bar, len(b), done, len(tasks), on_done)
        return out

    def _map_ray(self, fn, tasks, shared, setup, costs, key, bar, on_done, on_result) -> List[Any]:
        import ray

        connect_ray(self.address)
        shared_ref = ray.put(shared)
        remote = ray.remote(_run_one).options(num_cpus=self.cpus_per_task, max_retries=RAY_TASK_RETRIES)
        order = sorted(range(len(tasks)), key=lambda i: -costs[i])
        index = {}
        for i in order:
            index[remote.remote(fn, setup, shared_ref, key, tasks[i])] = i
        out: List[Any] = [None] * len(tasks)
        pending = list(index)
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                for ref in ready:
                    out[index[ref]] = ray.get(ref)
                    if on_result is not None:
                        on_result(index[ref], out[index[ref]])
                _advance(bar, len(ready), len(tasks) - len(pending), len(tasks), on_done)
        except BaseException as exc:
            for ref in pending:  # a queued task never starts; a running one gets a KeyboardInterrupt
                ray.cancel(ref)
            if pending:  # the running ones a moment to clean up before this driver leaves
                ray.wait(pending, num_returns=len(pending), timeout=RAY_CANCEL_WAIT_S)
            signum = received_termination()
            if isinstance(exc, KeyboardInterrupt) and not isinstance(exc, Terminated) and signum is not None:
                raise Terminated(signum) from None  # (ray.wait reports SIGTERM as a plain KeyboardInterrupt)
            raise
        return out


def progress_bar(progress: bool, total: int, desc: str):
    """A tqdm bar over ``total`` tasks, or ``None`` when ``progress`` is off (or nothing to do)."""
    if not progress or total == 0:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="task")


def _advance(bar, n: int, done: int, total: int, on_done: Optional[Callable[[int, int], None]]) -> None:
    if bar is not None:
        bar.update(n)
    if on_done is not None:
        on_done(done, total)
