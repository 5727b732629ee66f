"""Training cost of runs: wall time and env steps to reach the K-means level and the best level.

Reads each run's ``evaluations.jsonl`` (the evaluation callback's log: mean final served users
on the run's evaluation pool every ``eval_freq`` timesteps, with K-means on the same UDs; the
pool is ``config.yaml``'s ``eval_pool``) and prints a Markdown table
(:func:`sb3_mun.evaluation.tables.training.cost_table`). Wall times are those of the run
(2 CPU cores, two runs side by side, one torch thread each, unless the run says otherwise).

    python scripts/training_cost.py                      # the shipped models
    python scripts/training_cost.py runs/setting1_hm_0 runs/other_run
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sb3_mun.evaluation.tables.training import cost, cost_table, trained_runs

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="*", type=Path,
                   help="run folders (default: the shipped models of docs/training.md's table)")
    args = p.parse_args(argv)
    runs = args.runs or trained_runs(ROOT / "models")
    try:
        print(cost_table([cost(Path(r)) for r in runs]))
    except ValueError as exc:
        print(f"training_cost.py: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
