"""``sb3-mun-evaluate``'s input checks, before any compute: every numeric flag's range and the
output folder (:mod:`sb3_mun.cli.checks`), and the files of an earlier evaluation that the
command would replace (refused without ``--overwrite``)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import List

#: UDs per cell at most (a cell of this many UDs takes hours already)
MAX_UDS = 10_000
#: missions per dynamic cell and moves per mission at most
MAX_MISSIONS = 10_000


def check_args(args: argparse.Namespace) -> None:
    """The options' ranges and the output folder (:mod:`sb3_mun.cli.checks`), before any compute.

    :param args: the parsed options
    :raises ValueError: one line naming the flag and the value
    """
    from sb3_mun.cli.checks import MAX_SEED, check_folders, check_ranges, machine_bound

    machine = f"{machine_bound()}: four per core of this machine"
    check_ranges(args, {
        "n_uds": (1, MAX_UDS, "UDs per cell"), "n_uavs": (1, None, ""),  # the cells bound it (intersections, users)
        "seed": (0, MAX_SEED, "numpy's and torch's seeds"), "budget_s": (0.0, 3600.0, "s per UD"),
        "threads": (1, machine_bound(), machine), "n_jobs": (1, machine_bound(), machine),
        "benchmark_n_uds": (1, MAX_UDS, "UDs per family"), "scale_n_uds": (1, MAX_UDS, "UDs per cell"),
        "city_n_uds": (1, MAX_UDS, "UDs per cell"),
        "dynamic_missions": (1, MAX_MISSIONS, "missions per cell"),
        "dynamic_moves": (1, MAX_MISSIONS, "moves per mission")})
    check_folders([("--out", args.out)])


def held_results(args: argparse.Namespace, out: Path) -> List[Path]:
    """The files of an earlier evaluation in ``out`` that this command would replace: the
    results, figures and GIFs of Table II (files directly in ``out``), and everything in the
    folder of each benchmark it runs (``benchmark/``, ``scale/``, ``channels/``, ``dynamic/``,
    ``cities/``).

    :param args: the parsed options
    :param out: the ``--out`` folder
    """
    if args.channels is not None:
        folders, top = ["channels"], False
    elif args.dynamic:
        folders, top = ["dynamic"], False
    elif args.cities:
        folders, top = ["cities"], False
    elif args.scale:
        folders, top = ["scale"], False
    else:
        run_benchmark = not args.no_benchmark and (args.benchmark or args.benchmark_only or not args.model)
        folders, top = (["benchmark"] if run_benchmark else []), not args.benchmark_only
    held = [p for p in sorted(out.iterdir()) if p.is_file() and not p.name.startswith(".")] \
        if top and out.is_dir() else []
    for name in folders:
        if (out / name).is_dir():
            held += [p for p in sorted((out / name).rglob("*")) if p.is_file() and not p.name.startswith(".")]
    return sorted(held, key=lambda p: (p.name != "results.json", p))  # the results first
