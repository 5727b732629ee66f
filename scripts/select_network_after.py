"""Variants of the controller's ``network_after`` on the dynamic benchmark's *validation*
missions: after which occasions (a deployed start, a UAV lost, a UAV arriving) the network
flies its moves before best response takes over. Every cell of the benchmark
(:func:`sb3_mun.evaluation.benchmarks.dynamic.dynamic_cells`), its missions built from the
``val`` split of the UD pools and seeded from
:data:`~sb3_mun.evaluation.benchmarks.dynamic.VALIDATION_FIRST_SEED` on (disjoint from the
benchmark's test UDs and seeds), each fleet deployed at the best placement found for its first
users as in the benchmark. Per cell and variant: served users averaged over the mission as %
of the per-snapshot upper bound (ratio of the means over the missions), and the mean moves
back above 90 % of the bound after the loss and after the arrival (censored at the mission's
end); the greedy re-planner and best response alone beside them. This is where
``models/general/controller.yaml``'s ``network_after`` was chosen (the variant with the
highest mean % of the bound over the cells; the cells meeting the targets are printed beside
it); the benchmark's own missions are never used.

Run: ``python scripts/select_network_after.py`` (``--n-missions 10``, ``--n-jobs 2``,
``--variants all deployed_start- start``: each a comma-separated ``network_after``, ``all``
for every occasion; ``--out results/network_after_selection.csv``).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import time
from pathlib import Path
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np

from sb3_mun.common.files import atomic_write_with
from sb3_mun.common.runner import Engine
from sb3_mun.evaluation.benchmarks.dynamic import (
    VALIDATION_FIRST_SEED,
    DynamicCell,
    cell_missions,
    dynamic_cells,
    recovery_mean,
)
from sb3_mun.evaluation.controller import NETWORK_OCCASIONS, WithRefinement, refinement_of
from sb3_mun.evaluation.missions import fly_missions
from sb3_mun.evaluation.tracking import Scorer, SnapshotBounds, bound_served, fly_baseline, flight_metrics

#: the variants compared by default: (name, ``network_after``)
VARIANTS: Tuple[Tuple[str, Tuple[str, ...]], ...] = (
    ("a: every occasion", NETWORK_OCCASIONS),
    ("b: start, loss, arrival", ("start", "loss", "arrival")),
    ("c: start", ("start",)),
    ("d: start, arrival", ("start", "arrival")),
    ("e: start, loss", ("start", "loss")),
)
#: the baselines flown beside them
BASELINES = ("greedy re-planner", "best response")
#: the targets: % of the upper bound, moves back to 90 % after an event
TARGET_PCT, TARGET_RECOVERY = 97.0, 2.0


def parse_variant(text: str) -> Tuple[str, Tuple[str, ...]]:
    """``"start,loss"`` -> ``("start,loss", ("start", "loss"))``; ``"all"``: every occasion;
    ``"-"``: none."""
    after = NETWORK_OCCASIONS if text == "all" else () if text == "-" else tuple(text.split(","))
    bad = [o for o in after if o not in NETWORK_OCCASIONS]
    if bad:
        raise argparse.ArgumentTypeError(f"{text!r}: {bad} not among the occasions {NETWORK_OCCASIONS}")
    return text, after


def _setup(shared: Tuple[str, Sequence[Tuple[str, Tuple[str, ...]]]]):
    """A worker's controller variants: the model loaded once, one torch thread."""
    import torch

    from sb3_mun.evaluation.loading import load_model

    path, variants = shared
    torch.set_num_threads(1)
    model, _ = load_model(path)
    ref = refinement_of(model)
    if ref is None:
        raise ValueError(f"{path}: the model has no controller.yaml (no refinement phase to vary)")
    return [(name, WithRefinement(model, dataclasses.replace(ref, network_after=after))) for name, after in variants]


def _run_group(policies, cells: Sequence[DynamicCell]) -> List[Dict[str, Any]]:
    """The validation rows of the cells of one mobility and grid (sharing their bounds)."""
    from threadpoolctl import threadpool_limits

    out = []
    bounds = SnapshotBounds(cells[0].cfg)
    for cell in cells:
        t0 = time.perf_counter()
        missions = cell_missions(cell, bounds, split="val", first_seed=VALIDATION_FIRST_SEED)
        scorer = Scorer(cell.cfg)
        flights = {name: fly_missions(policy, cell.cfg, missions) for name, policy in policies}
        with threadpool_limits(1):
            for name, kind in zip(BASELINES, ("greedy", "best_response")):
                flights[name] = [fly_baseline(kind, m, cell.cfg, scorer, bounds) for m in missions]
        row: Dict[str, Any] = {"cell": cell.column, "n_missions": len(missions)}
        for name, episodes in flights.items():
            per = [flight_metrics(m, e, bound_served(m, e, bounds)) for m, e in zip(missions, episodes)]
            pct = 100.0 * np.mean([p["mean_served"] for p in per]) / np.mean([p["mean_bound"] for p in per])
            row[f"{name} pct_bound"] = round(float(pct), 2)
            for index, event in ((0, "loss"), (1, "arrival")):
                value, _ = recovery_mean([p["recovery"] for p in per], index, cell.n_moves)
                row[f"{name} moves_to_90_{event}"] = "" if value is None else round(value, 2)
        row["s"] = round(time.perf_counter() - t0, 1)
        print(cell.column + ": " + ", ".join(f"{k.removesuffix(' pct_bound')} {v}" for k, v in row.items()
                                            if k.endswith("pct_bound")) + f" ({row['s']} s)", flush=True)
        out.append(row)
    return out


def summary(rows: Sequence[Dict[str, Any]], names: Sequence[str]) -> List[str]:
    """Per variant, over the cells: mean % of the bound, the lowest, cells at the served target,
    above the greedy re-planner, and within the recovery target."""
    lines = []
    for name in names:
        pct = np.array([r[f"{name} pct_bound"] for r in rows])
        greedy = np.array([r["greedy re-planner pct_bound"] for r in rows])
        rec = [r[f"{name} moves_to_90_{e}"] for r in rows for e in ("loss", "arrival")]
        rec = np.array([v for v in rec if v != ""], dtype=float)
        lines.append(f"{name}: mean {pct.mean():.2f} % of the bound, lowest {pct.min():.2f}; "
                     f"{int((pct >= TARGET_PCT).sum())}/{len(pct)} cells >= {TARGET_PCT:g} %, "
                     f"{int((pct > greedy).sum())}/{len(pct)} above greedy; recovery mean {rec.mean():.2f}, "
                     f"{int((rec <= TARGET_RECOVERY).sum())}/{len(rec)} events within {TARGET_RECOVERY:g} moves")
    return lines


def main(argv: List[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", default="models/general")
    parser.add_argument("--n-missions", type=int, default=10, help="validation missions per cell")
    parser.add_argument("--mobility", nargs="+", default=None, help="only these mobility names")
    parser.add_argument("--variants", nargs="+", type=parse_variant, default=None,
                        help="network_after per variant, comma separated ('all': every occasion)")
    parser.add_argument("--n-jobs", type=int, default=1)
    parser.add_argument("--out", type=Path, default=None, help="a CSV of the rows")
    args = parser.parse_args(argv)
    if args.n_missions < 2:
        parser.error(f"--n-missions={args.n_missions}: must be >= 2")
    if args.n_jobs < 1:
        parser.error(f"--n-jobs={args.n_jobs}: must be >= 1")
    variants = list(VARIANTS) if args.variants is None else args.variants
    try:
        cells = dynamic_cells(n_missions=args.n_missions, mobility=args.mobility)
    except ValueError as exc:
        parser.error(str(exc))
    groups: Dict[Tuple[str, int], List[DynamicCell]] = {}
    for c in cells:
        groups.setdefault((c.mobility, c.cfg.grid_cells), []).append(c)
    members = list(groups.values())
    costs = [sum(c.cfg.n_uavs * c.cfg.grid_m ** 2 for c in g) for g in members]
    done: Dict[int, List[Dict[str, Any]]] = {}

    def keep(index: int, part: List[Dict[str, Any]]) -> None:  # the rows so far, in cell order
        done[index] = part
        if args.out is not None:
            write_rows(args.out, [r for i in sorted(done) for r in done[i]])

    parts = Engine(args.n_jobs).map(_run_group, members, shared=(args.model, variants), setup=_setup, costs=costs,
                                    on_result=keep)
    rows = [r for part in parts for r in part]
    print("\n".join(summary(rows, [n for n, _ in variants] + list(BASELINES))))
    if args.out is not None:
        write_rows(args.out, rows)
        print(f"wrote {args.out}")
    return 0


def write_rows(path: Path, rows: Sequence[Dict[str, Any]]) -> None:
    """The rows as a CSV, written atomically."""
    def write(tmp: Path) -> None:
        with open(tmp, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    atomic_write_with(path, write)


if __name__ == "__main__":
    raise SystemExit(main())
