"""Condense the evaluations of seed sweeps into ``results/seed_sweeps.json`` (the README's rows
over seeds).

    python evaluate.py --model runs/sweeps/setting1-setting2_hm --model runs/sweeps/setting1-setting2_non_hm \\
        --model runs/sweeps/general_teacher_hm --pool test --no-benchmark --no-figures --out evaluations/seeds
    python evaluate.py --model runs/sweeps/general_teacher_hm --benchmark-only --out evaluations/seeds_benchmark
    python scripts/seed_summary.py --table2 evaluations/seeds/results.json \\
        --benchmark evaluations/seeds_benchmark/benchmark/results.json \\
        --sweeps runs/sweeps/setting1-setting2_hm runs/sweeps/setting1-setting2_non_hm runs/sweeps/general_teacher_hm

It keeps, per seed group (a sweep, and its ``+ sym`` rows), each Table II column's mean over
seeds with its across-seed and over-UD intervals and the per-seed means; the UD benchmark's
% of best known per seed; K-means' and best known's values beside them; and each sweep's
options and wall time per run (from its ``sweep.json``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any, Dict, List, Optional

from sb3_mun.common.files import atomic_write_text
from sb3_mun.experiment.seed_sweep import read_sweep

ROOT = Path(__file__).resolve().parent.parent


def summary(table2: Dict[str, Any], benchmark: Optional[Dict[str, Any]], sweeps: List[Path]) -> Dict[str, Any]:
    """The content of ``results/seed_sweeps.json``.

    :param table2: ``evaluate.py``'s ``results.json`` with ``seed_groups``
    :param benchmark: the benchmark's ``results.json`` with ``summary.seed_groups`` (or ``None``)
    :param sweeps: the sweep folders (their ``sweep.json``)
    """
    if "seed_groups" not in table2:
        raise ValueError("the Table II results hold no seed_groups: evaluate a sweep folder (--model <sweep>)")
    rows = {r["name"]: r for r in table2["rows"]}
    out: Dict[str, Any] = {
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "table2": {"columns": list(table2["columns"]), "n_uds": {c: v["n_uds"] for c, v in table2["columns"].items()},
                   "groups": table2["seed_groups"],
                   "baselines": {name: {c: {"mean": s["mean"], "ci95": s["ci95"], "pct_best_known": s["pct_best_known"]}
                                        for c, s in rows[name]["cells"].items()}
                                 for name in ("K-means", "greedy", "best known")}},
        "benchmark": None, "sweeps": {}}
    if benchmark is not None:
        summ = benchmark["summary"]
        out["benchmark"] = {"groups": summ["seed_groups"],
                            "baselines": {n: {"pct_best_known": summ["rows"][n]["pct_best_known"],
                                              "worst_family_pct": summ["rows"][n]["worst_family_pct"]}
                                          for n in ("K-means", "greedy")},
                            "n_cells": len(benchmark["columns"])}
    for folder in sweeps:
        sweep = read_sweep(folder)
        if sweep is None:
            raise ValueError(f"{folder}: no sweep.json")
        runs = sorted(sweep["runs"].values(), key=lambda r: r["seed"])
        out["sweeps"][Path(folder).name] = {
            "train_args": sweep["train_args"], "seeds": [r["seed"] for r in runs],
            "states": [r["state"] for r in runs], "wall_min": [round(r["wall_s"] / 60, 1) for r in runs]}
    return out


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--table2", required=True, help="results.json of the Table II evaluation of the sweeps")
    p.add_argument("--benchmark", default=None, help="benchmark/results.json of the sweeps' benchmark evaluation")
    p.add_argument("--sweeps", nargs="+", required=True, help="the sweep folders")
    p.add_argument("--out", default=str(ROOT / "results" / "seed_sweeps.json"))
    args = p.parse_args(argv)
    table2 = json.loads(Path(args.table2).read_text())
    bench = json.loads(Path(args.benchmark).read_text()) if args.benchmark else None
    data = summary(table2, bench, [Path(s) for s in args.sweeps])
    atomic_write_text(args.out, json.dumps(data, indent=1) + "\n")
    print(f"wrote {args.out}: groups {', '.join(data['table2']['groups'])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
