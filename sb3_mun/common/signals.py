"""SIGTERM as Ctrl-C: the signal that schedulers and containers stop a process with.

SLURM, Kubernetes, systemd and ``docker stop`` end a process with SIGTERM, then SIGKILL
after a grace period. While :func:`terminate_as_interrupt` is active, SIGTERM raises
:class:`Terminated` in the main thread. It is a :class:`KeyboardInterrupt`, so every path
that handles Ctrl-C handles SIGTERM the same way: a training run saves ``final_model.zip``
and a checkpoint, a seed sweep stops its runs, an Optuna trial ends as FAIL.

Only the first SIGTERM raises. A repeated one is ignored, so that it cannot cut the save
short: a scheduler that signals every process of a job and a parent that forwards the
signal as well deliver it twice. A command ended this way exits with :func:`exit_code`:
130 (128 + SIGINT) after Ctrl-C, 143 (128 + SIGTERM) after SIGTERM.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Any, Dict, Iterator, Optional, Sequence

#: exit code of a command stopped by Ctrl-C (128 + SIGINT)
SIGINT_EXIT_CODE = 128 + int(signal.SIGINT)
#: exit code of a command stopped by SIGTERM (128 + SIGTERM)
SIGTERM_EXIT_CODE = 128 + int(signal.SIGTERM)


class Terminated(KeyboardInterrupt):
    """A termination signal (SIGTERM) raised as an exception in the main thread.

    A :class:`KeyboardInterrupt`, so that code that saves on Ctrl-C saves on it too.

    :param signum: the signal received
    """

    def __init__(self, signum: int = int(signal.SIGTERM)) -> None:
        self.signum = int(signum)
        super().__init__(f"terminated by {signal.Signals(self.signum).name}")

    def __reduce__(self) -> Any:  # pickled across processes with its signal
        return (type(self), (self.signum,))


def exit_code(exc: BaseException) -> int:
    """The exit code of a command ended by ``exc``: ``128 + signal`` for :class:`Terminated`
    (143 for SIGTERM), :data:`SIGINT_EXIT_CODE` (130) for another :class:`KeyboardInterrupt`.

    :param exc: the interrupt that ended the command
    """
    if isinstance(exc, Terminated):
        return 128 + exc.signum
    return SIGINT_EXIT_CODE


def interrupt_of(exc: BaseException) -> Optional[KeyboardInterrupt]:
    """The interrupt behind ``exc``: ``exc`` itself when it is a :class:`KeyboardInterrupt`, else
    the first one in its chain of causes and contexts, else ``None``.

    A signal handler's exception raised while a compiled extension (numba, torch) has control
    reaches Python as that extension's ``SystemError`` ("returned a result with an exception
    set") with the interrupt as its cause: that error is the interrupt.

    :param exc: the exception caught
    """
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def received_termination() -> Optional[int]:
    """The signal the active :func:`terminate_as_interrupt` handler of SIGTERM has received, if
    any: for code whose interrupt reaches it as a plain ``KeyboardInterrupt`` (Ray's ``wait``
    reports any signal handler's exception so).
    """
    handler = signal.getsignal(signal.SIGTERM)
    return handler.received if isinstance(handler, _Handler) else None


class _Handler:
    """The installed handler: raises :class:`Terminated` for the first signal, ignores the rest."""

    def __init__(self) -> None:
        self.received: Optional[int] = None

    def __call__(self, signum: int, frame: Any) -> None:
        if self.received is not None:
            return  # already stopping: the save goes on
        self.received = int(signum)
        raise Terminated(signum)


@contextmanager
def terminate_as_interrupt(signums: Sequence[int] = (signal.SIGTERM,)) -> Iterator[None]:
    """While active, each of ``signums`` raises :class:`Terminated` in the main thread (the
    first one only; repeats are ignored); the previous handlers come back on exit.

    Nothing is installed outside the main thread (Python runs signal handlers there only),
    for a signal that is ignored (``SIG_IGN``, e.g. inherited from ``nohup``-like parents),
    or inside an active ``terminate_as_interrupt`` of the same signal.

    :param signums: the signals to raise (default: SIGTERM)
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    handler = _Handler()
    previous: Dict[int, Any] = {}
    try:
        for signum in signums:
            current = signal.getsignal(signum)
            if current is signal.SIG_IGN or isinstance(current, _Handler):
                continue
            previous[signum] = current
            signal.signal(signum, handler)
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, signal.SIG_DFL if old is None else old)
