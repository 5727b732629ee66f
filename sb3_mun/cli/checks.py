"""The command lines' one validation layer: every numeric flag in its range and the output
folders usable, checked right after parsing, before any compute or any file is written.

A fault is one line naming the flag and the value (the command exits 2). Counts are bounded by
what exists (UDs in a pool) or by what the machine can hold (:func:`machine_bound`: processes
and threads, env copies).
"""

from __future__ import annotations

import argparse
import math
import os
from contextlib import contextmanager
from typing import Dict, Iterable, Iterator, Optional, Tuple

from sb3_mun.common.files import ensure_writable_dir

#: env copies of one run at most: each copy steps every UAV on every vec step, so more only
#: allocate observations and replay rows beyond what a step can use
MAX_ENV_COPIES = 1024
#: the largest seed numpy and torch take
MAX_SEED = 2**32 - 1
#: timesteps, frequencies and trials at most (a bound that keeps counts finite)
MAX_COUNT = 10**12


def machine_bound() -> int:
    """Processes or threads at most: four per core of this machine (at least 8); more would
    only queue behind each other."""
    return max(8, 4 * (os.cpu_count() or 1))


def flag_name(dest: str) -> str:
    """``n_eval_uds`` -> ``--n-eval-uds``."""
    return "--" + dest.replace("_", "-")


def check_ranges(args: argparse.Namespace, ranges: Dict[str, Tuple[float, Optional[float], str]]) -> None:
    """Check the numeric options of ``args`` (those not ``None``).

    :param args: parsed options
    :param ranges: option dest -> ``(lowest, highest or None, why the bound)``; a float
        option's lowest is exclusive when it is ``0.0`` (a budget, a time)
    :raises ValueError: ``--flag=value: must be ...`` for the first option out of its range
    """
    for dest, (low, high, why) in ranges.items():
        value = getattr(args, dest, None)
        if value is None:
            continue
        name = flag_name(dest)
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"{name}={value}: must be a finite number")
        strict = isinstance(low, float) and low == 0.0
        if value < low or (strict and value == low):
            raise ValueError(f"{name}={value}: must be {'>' if strict else '>='} {low:g}" + (f" ({why})" if why else ""))
        if high is not None and value > high:
            raise ValueError(f"{name}={value}: must be <= {high:g}" + (f" ({why})" if why else ""))


def check_folders(folders: Iterable[Tuple[str, Optional[str]]]) -> None:
    """Check output folders (:func:`~sb3_mun.common.files.ensure_writable_dir`).

    :param folders: ``(flag, path or None)`` pairs
    """
    for name, path in folders:
        if path is not None:
            ensure_writable_dir(path, name)


@contextmanager
def flags_of(fields: Dict[str, str]) -> Iterator[None]:
    """Name the flag in a ``ValueError`` that a library function raised about its parameter:
    ``families=['x']: ...`` from :func:`~sb3_mun.evaluation.benchmarks.ud.benchmark_cells`
    becomes ``--benchmark-families=['x']: ...``.

    :param fields: parameter name -> the flag that gave it
    :raises ValueError: the same message, its leading ``field=`` replaced by the flag's name
    """
    try:
        yield
    except ValueError as exc:
        message = str(exc)
        for field, flag in fields.items():
            if message.startswith(f"{field}="):
                raise ValueError(flag + message[len(field):]) from None
        raise
