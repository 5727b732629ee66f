"""The UD benchmark: every benchmark family x UAV counts 2-6, held-out families marked.

A cell is one family's fixed test pool (:func:`sb3_mun.uds.pools.benchmark_pool`,
75 UDs by default, 50-200 users each) flown by ``k`` UAVs under the paper's physics (Table I; or another
channel, ``physics=``, :mod:`sb3_mun.evaluation.benchmarks.channels`); its column is ``<family>/<k>``. Cells are evaluated by :func:`sb3_mun.evaluation.loop.evaluate`
like Table II's, so every row has a mean with its 95 % interval, % of best known, W/T/L and
the paired difference to K-means on the same UDs. :func:`benchmark_summary` condenses a
results dict into the targets' terms (per row: % of best known averaged over the families,
the worst family, where it beats K-means beyond the interval).
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from sb3_mun.common.statistics import paired_difference
from sb3_mun.config import MUNConfig
from sb3_mun.evaluation.cells import Cell, check_physics, make_cells
from sb3_mun.uds import (
    BENCHMARK_FAMILIES,
    BENCHMARK_N_UAVS,
    HELD_OUT_FAMILIES,
    PAPER_POOL_SIZE,
    benchmark_pool,
)

#: benchmark UDs per family (the pool is prefix-stable: fewer UDs are its first ones)
BENCHMARK_N_UDS = PAPER_POOL_SIZE


def benchmark_column(family: str, n_uavs: int) -> str:
    """``("ring", 4) -> "ring/4"``."""
    return f"{family}/{n_uavs}"


def benchmark_cells(families: Sequence[str] = BENCHMARK_FAMILIES,
                    n_uavs: Sequence[int] = BENCHMARK_N_UAVS, n_uds: int = BENCHMARK_N_UDS,
                    split: str = "test", rb_model: str = "full_load",
                    physics: Optional[Dict[str, Any]] = None) -> List[Cell]:
    """The benchmark's cells, families outer, UAV counts inner.

    :param families: names of :data:`~sb3_mun.uds.registry.BENCHMARK_FAMILIES`
    :param n_uavs: UAV counts
    :param n_uds: UDs per family (the same UDs for every UAV count)
    :param split: ``"test"`` (the benchmark) or ``"val"``
    :param rb_model: ``"full_load"`` or ``"random"``
    :param physics: :data:`~sb3_mun.evaluation.cells.PHYSICS_FIELDS` overriding the paper's
        (e.g. ``{"channel": "al_hourani", "channel_env": "urban"}``; the UDs stay the same)
    """
    physics = check_physics(physics)
    unknown = [f for f in families if f not in BENCHMARK_FAMILIES]
    if unknown or not families:
        raise ValueError(f"families={list(families)}: expected names from {BENCHMARK_FAMILIES}")
    bad = [k for k in n_uavs if not (isinstance(k, (int, np.integer)) and 1 <= k <= min(BENCHMARK_N_UAVS[-1], 50))]
    if bad or not n_uavs:
        raise ValueError(f"n_uavs={list(n_uavs)}: UAV counts must lie in 1..{BENCHMARK_N_UAVS[-1]} "
                         "(a benchmark UD has at least that many users)")
    cells = []
    for family in families:
        uds = benchmark_pool(family, n_uds, split=split)
        for k in n_uavs:
            cfg = MUNConfig(n_uavs=int(k), rb_model=rb_model, **physics)
            cells.append(Cell(benchmark_column(family, int(k)), "benchmark", split, cfg, uds,
                              ud_family=family, held_out=family in HELD_OUT_FAMILIES))
    return cells


def default_cells(rb_model: str = "full_load") -> List[Tuple[str, Cell]]:
    """The cells of ``evaluate.py`` without arguments: Table II's six (settings 1-3, train and
    test pools, 75 UDs) and the benchmark's 50, each with a file stem (``table2_trS1``,
    ``benchmark_ring_4``) for ``results/baseline_placements/``.

    :param rb_model: ``"full_load"`` (the shipped models') or ``"random"``
    """
    table2 = [(f"table2_{c.column}", c) for c in make_cells(rb_model=rb_model)]
    bench = [(f"benchmark_{c.column.replace('/', '_')}", c) for c in benchmark_cells(rb_model=rb_model)]
    return table2 + bench


def benchmark_summary(results: Dict[str, Any], margin_users: float = 1.0) -> Dict[str, Any]:
    """Each row of a benchmark evaluation in the targets' terms.

    Per row: ``pct_best_known`` (per UAV count and overall: the mean over families of the
    cells' % of best known), ``worst_family`` (lowest family mean over UAV counts),
    ``beats_kmeans_beyond_ci``: on the cells where K-means is more than ``margin_users`` below
    best known, how many the row beats K-means on beyond the paired 95 % interval, and the
    same per family (``families_beating_kmeans`` of ``weak_kmeans_families``): each family's
    UDs of all its UAV counts pooled, the paired difference to K-means and its interval.

    :param results: :func:`sb3_mun.evaluation.loop.evaluate`'s results on :func:`benchmark_cells`
    :param margin_users: K-means' gap to best known (users) that makes a cell count
    """
    columns = results["columns"]
    rows = {r["name"]: r for r in results["rows"]}
    kmeans, best = rows["K-means"]["cells"], rows["best known"]["cells"]
    weak_cells = [c for c in columns if best[c]["mean"] - kmeans[c]["mean"] > margin_users]
    families = list(dict.fromkeys(columns[c]["ud_family"] for c in columns))
    cols_of = {f: [c for c in columns if columns[c]["ud_family"] == f] for f in families}

    def pooled(row_cells: Dict[str, Any], f: str) -> np.ndarray:
        return np.concatenate([np.asarray(row_cells[c].get("per_ud", [row_cells[c]["mean"]]), dtype=float)
                               for c in cols_of[f]])

    weak_families = [f for f in families
                     if np.mean(pooled(best, f)) - np.mean(pooled(kmeans, f)) > margin_users]
    out: Dict[str, Any] = {"weak_kmeans_cells": weak_cells, "weak_kmeans_families": weak_families,
                           "rows": {}}
    counts = sorted({columns[c]["n_uavs"] for c in columns})
    for name, row in rows.items():
        cells = row["cells"]
        per_family = {f: float(np.mean([cells[c]["pct_best_known"] for c in columns
                                        if columns[c]["ud_family"] == f]))
                      for f in families}
        per_count = {str(k): float(np.mean([cells[c]["pct_best_known"] for c in columns
                                            if columns[c]["n_uavs"] == k]))
                     for k in counts}
        beyond = [c for c in weak_cells
                  if (cells[c].get("paired_diff_kmeans") or {}).get("beyond") == 1]
        worst = min(per_family, key=per_family.get)
        family_diff = {f: paired_difference(pooled(cells, f), pooled(kmeans, f)) for f in families}
        out["rows"][name] = {
            "pct_best_known": float(np.mean(list(per_family.values()))),
            "pct_best_known_per_family": per_family,
            "pct_best_known_per_n_uavs": per_count,
            "worst_family": worst, "worst_family_pct": per_family[worst],
            "held_out_pct": (float(np.mean([per_family[f] for f in families if f in HELD_OUT_FAMILIES]))
                             if any(f in HELD_OUT_FAMILIES for f in families) else None),
            "mean_served": float(np.mean([cells[c]["mean"] for c in columns])),
            "beats_kmeans_beyond_ci": len(beyond) if name != "K-means" else None,
            "weak_kmeans_cells": len(weak_cells),
            "paired_diff_kmeans_per_family": family_diff,
            "families_beating_kmeans": (None if name == "K-means" else
                                        [f for f in weak_families if family_diff[f]["beyond"] == 1]),
        }
    return out


def format_benchmark(results: Dict[str, Any], rows: Optional[Sequence[str]] = None) -> str:
    """A plain-text table: families (held-out marked ``*``) x rows, % of best known averaged
    over the UAV counts, then the summary per row.

    :param results: the benchmark's results
    :param rows: row names to show (default all)
    """
    summary = benchmark_summary(results)
    names = list(rows) if rows is not None else [r["name"] for r in results["rows"]]
    columns = results["columns"]
    families = list(dict.fromkeys(columns[c]["ud_family"] for c in columns))
    width = max([18] + [len(f) + 2 for f in families])
    cw = max(12, *(len(n) + 2 for n in names))
    lines = ["% of best known, mean over UAV counts (* held out from training)",
             "".ljust(width) + "".join(n.rjust(cw) for n in names)]
    for f in families:
        label = f + (" *" if f in HELD_OUT_FAMILIES else "")
        lines.append(label.ljust(width) + "".join(
            f"{summary['rows'][n]['pct_best_known_per_family'][f]:.1f}".rjust(cw) for n in names))
    lines.append("mean".ljust(width) + "".join(f"{summary['rows'][n]['pct_best_known']:.1f}".rjust(cw)
                                                for n in names))
    lines.append("served users".ljust(width) + "".join(f"{summary['rows'][n]['mean_served']:.2f}".rjust(cw)
                                                        for n in names))
    n_weak = len(summary["weak_kmeans_cells"])
    lines.append(f"beats K-means beyond the 95 % interval (of {n_weak} cells where K-means is > 1 user "
                 "below best known)".ljust(0))
    lines.append("".ljust(width) + "".join(
        ("-" if summary["rows"][n]["beats_kmeans_beyond_ci"] is None
         else str(summary["rows"][n]["beats_kmeans_beyond_ci"])).rjust(cw) for n in names))
    return "\n".join(lines)
