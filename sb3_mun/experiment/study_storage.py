"""The storage of an Optuna study (:mod:`sb3_mun.experiment.optimize`): a journal file with
a heartbeat, or an RDB storage by SQLAlchemy URL, opened with retries when several workers
create it at the same moment; URLs shown without their password."""

from __future__ import annotations

import random
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator, List, Optional, Tuple, TypeVar

T = TypeVar("T")

#: Optuna's name of the journal-file heartbeat attribute of a running trial
HEARTBEAT_ATTR = "sb3_mun:heartbeat"
#: tries of :func:`retry_storage` before it gives up
STORAGE_TRIES = 8
#: the PostgreSQL advisory lock under which workers create Optuna's schema one at a time
SCHEMA_LOCK_KEY = 0x5B3_3C0D
#: SQLSTATEs of a schema object that another worker created first: duplicate_object (an enum
#: type), duplicate_table
DUPLICATE_SQLSTATES = ("42710", "42P07")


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
    ``StorageInternalError`` (its wrapper of the latter) and ``DuplicatedStudyError``.
    A ``ProgrammingError`` is transient only for a duplicate schema object
    (:func:`is_transient_storage_error`)."""
    import optuna

    errors: Tuple[type, ...] = (optuna.exceptions.DuplicatedStudyError, optuna.exceptions.StorageInternalError)
    try:
        from sqlalchemy import exc
    except ImportError:  # a journal-file storage only
        return errors
    return errors + (exc.IntegrityError, exc.OperationalError)


def is_transient_storage_error(exc: BaseException) -> bool:
    """Whether ``exc`` is an error of simultaneous starts: one of
    :func:`_transient_storage_errors`, or a ``ProgrammingError`` whose database error is a
    schema object (an enum type, a table) another worker created first
    (:data:`DUPLICATE_SQLSTATES`).

    :param exc: the error an attempt raised
    """
    if isinstance(exc, _transient_storage_errors()):
        return True
    try:
        from sqlalchemy import exc as sa_exc
    except ImportError:
        return False
    if not isinstance(exc, sa_exc.ProgrammingError):
        return False
    orig = getattr(exc, "orig", None)
    sqlstate = getattr(orig, "sqlstate", None) or getattr(orig, "pgcode", None)
    return sqlstate in DUPLICATE_SQLSTATES


@contextmanager
def schema_lock(storage: str) -> Iterator[None]:
    """Held while an RDB storage is opened: on PostgreSQL, the session-level advisory lock
    :data:`SCHEMA_LOCK_KEY` on a connection of its own, so that workers started at the same
    moment create Optuna's tables and enum types one after the other (SQLAlchemy checks that
    each exists, then creates it: two workers in that gap both create it and one fails);
    other databases: nothing (SQLite locks its file, the errors of the rest are retried).

    :param storage: the SQLAlchemy URL
    """
    from sqlalchemy import create_engine, text
    from sqlalchemy.engine import make_url
    from sqlalchemy.pool import NullPool

    if make_url(storage).get_backend_name() != "postgresql":
        yield
        return
    engine = create_engine(storage, poolclass=NullPool)
    try:
        with engine.connect() as conn:
            conn.execute(text("SELECT pg_advisory_lock(:key)"), {"key": SCHEMA_LOCK_KEY})
            conn.commit()
            try:
                yield
            finally:  # closing the connection would release it too
                conn.execute(text("SELECT pg_advisory_unlock(:key)"), {"key": SCHEMA_LOCK_KEY})
                conn.commit()
    finally:
        engine.dispose()


def retry_storage(fn: Callable[[], T], what: str, tries: int = STORAGE_TRIES, base_s: float = 0.05,
                  max_s: float = 1.0) -> T:
    """``fn()``, called again after the errors of simultaneous starts
    (:func:`is_transient_storage_error`), with a jittered exponential backoff.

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
    jitter = random.SystemRandom()  # workers forked with one random state wait differently
    for attempt in range(tries):
        try:
            return fn()
        except Exception as exc:
            if not is_transient_storage_error(exc):
                raise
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


def check_storage(storage: str) -> None:
    """``--storage``'s form, checked before any compute: a journal path ending in ``.log``, or a
    SQLAlchemy URL whose dialect and database driver are installed (the server itself is
    reached when the study opens: :func:`make_storage`).

    :param storage: ``path/to/study.log`` or ``sqlite:///study.db``, ``postgresql://...``
    :raises ValueError: one line naming ``--storage`` (password hidden) and what is wrong
    """
    if storage.endswith(".log"):
        return
    shown = shown_storage(storage)
    if "://" not in storage:
        raise ValueError(f"--storage={shown!r}: expected a SQLAlchemy URL (sqlite:///study.db, "
                         "postgresql://user:pass@host/db) or a journal file path ending in .log")
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError, NoSuchModuleError

    try:
        make_url(storage).get_dialect().import_dbapi()
    except (ArgumentError, NoSuchModuleError, ImportError) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        if isinstance(exc, ImportError):
            first = f"its database driver is not installed ({first})"
        raise ValueError(f"--storage={shown!r}: {first}") from None


def make_storage(storage: str, heartbeat_s: int = 60) -> Any:
    """An Optuna storage with a heartbeat: a journal file for a path ending in ``.log``, else
    an RDB storage for the SQLAlchemy URL, its schema created under :func:`schema_lock` and
    retried after the errors of other workers opening it at the same moment
    (:func:`retry_storage`).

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
    check_storage(storage)
    import warnings

    def rdb() -> Any:
        with schema_lock(storage), warnings.catch_warnings():  # optuna marks the RDB heartbeat experimental
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return optuna.storages.RDBStorage(storage, heartbeat_interval=heartbeat_s, grace_period=grace)

    return retry_storage(rdb, f"storage {shown_storage(storage)}")
