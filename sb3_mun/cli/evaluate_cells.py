"""The cells ``sb3-mun-evaluate`` builds from its ``--benchmark-*``, ``--scale-*`` and ``--city-*``
options."""

from __future__ import annotations

import argparse
import math
from typing import Any, Dict, List, Tuple

from sb3_mun.cli import csv_list
from sb3_mun.cli.checks import flags_of

#: the UD benchmark's parameters and the flags that give them
BENCHMARK_FLAGS = {"families": "--benchmark-families", "n_uavs": "--benchmark-n-uavs"}


def benchmark_options(args: argparse.Namespace, default_n_uds: int) -> Tuple[List[str], List[int], int]:
    """``(families, UAV counts, UDs per family)`` of the ``--benchmark-*`` options."""
    from sb3_mun.uds import BENCHMARK_FAMILIES

    n_uds = default_n_uds if args.benchmark_n_uds is None else args.benchmark_n_uds
    if n_uds < 1:
        raise ValueError(f"--benchmark-n-uds={n_uds}: must be >= 1")
    families = csv_list(args.benchmark_families) if args.benchmark_families else list(BENCHMARK_FAMILIES)
    try:
        counts = [int(k) for k in csv_list(args.benchmark_n_uavs)]
    except ValueError:
        raise ValueError(f"--benchmark-n-uavs={args.benchmark_n_uavs!r}: expected whole numbers, "
                         "comma separated") from None
    return families, counts, n_uds


def benchmark_cells_of(args: argparse.Namespace, rb_model: str, physics: Dict[str, Any]):
    """The benchmark's cells from the ``--benchmark-*`` options, under ``physics`` (``--mun``)."""
    from sb3_mun.evaluation.benchmarks.ud import benchmark_cells
    from sb3_mun.uds import PAPER_POOL_SIZE

    families, counts, n_uds = benchmark_options(args, PAPER_POOL_SIZE)
    with flags_of(BENCHMARK_FLAGS):
        return benchmark_cells(families, counts, n_uds, rb_model=rb_model, physics=physics)


def scale_cells_of(args: argparse.Namespace, rb_model: str, physics: Dict[str, Any]):
    """The scale benchmark's cells from the ``--scale-*`` options, under ``physics`` (``--mun``)."""
    from sb3_mun.evaluation.benchmarks.scale import SCALE_FAMILIES, SCALE_GRIDS, scale_cells

    families = csv_list(args.scale_families) if args.scale_families else list(SCALE_FAMILIES)
    grids = SCALE_GRIDS
    if args.scale_grids:
        try:
            grids = tuple((int(g), tuple(int(k) for k in ks.split("+")))
                          for g, ks in (item.split(":") for item in csv_list(args.scale_grids)))
        except ValueError:
            raise ValueError(f"--scale-grids={args.scale_grids!r}: expected CELLS:UAVS[+UAVS...] items, "
                             "comma separated, e.g. 10:2+4,50:64") from None
        if any(g < 1 or min(ks) < 1 for g, ks in grids):
            raise ValueError(f"--scale-grids={args.scale_grids!r}: cells and UAV counts must be >= 1")
    n_uds = None if args.scale_n_uds is None else {g: args.scale_n_uds for g, _ in grids}
    try:
        with flags_of({"families": "--scale-families"}):
            return scale_cells(families, grids, n_uds, rb_model=rb_model, physics=physics)
    except ValueError as exc:
        if not args.scale_grids or str(exc).startswith("--"):
            raise
        raise ValueError(f"--scale-grids={args.scale_grids!r}: {exc}") from None


def city_altitudes(text: str) -> List[float]:
    """``--city-altitudes``' values (m): positive, finite, distinct."""
    try:
        values = [float(a) for a in csv_list(text)]
    except ValueError:
        values = []
    if not values or not all(math.isfinite(a) and a > 0 for a in values):
        raise ValueError(f"--city-altitudes={text!r}: expected UAV altitudes in m (> 0), comma separated, "
                         "e.g. 120 or 350,120")
    if len(set(values)) != len(values):
        raise ValueError(f"--city-altitudes={text!r}: an altitude given twice")
    return values


def city_cells_of(args: argparse.Namespace, rb_model: str):
    """The city benchmark's cells from the ``--city-*`` options; an altitude without committed
    tables is reported under ``--city-altitudes``."""
    from sb3_mun.evaluation.benchmarks.cities import CITY_ALTITUDES_M, CITY_N_UDS, city_cells

    altitudes = city_altitudes(args.city_altitudes) if args.city_altitudes else CITY_ALTITUDES_M
    try:
        with flags_of({"scenes": "--city-scenes"}):
            return city_cells(csv_list(args.city_scenes) if args.city_scenes else None, altitudes_m=altitudes,
                              n_uds=CITY_N_UDS if args.city_n_uds is None else args.city_n_uds,
                              rb_model=rb_model, users=args.city_users)
    except ValueError as exc:
        if "no committed table for altitude_m=" not in str(exc) or not args.city_altitudes:
            raise
        raise ValueError(f"--city-altitudes={args.city_altitudes!r}: {exc}") from None
