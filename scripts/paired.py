"""Paired differences between two rows of an ``evaluate.py`` results file, per column.

Every row of a cell is scored on the same UDs (and the models from the same start positions),
so the per-UD difference ``a - b`` removes the UD-to-UD spread that the rows' own intervals
carry. For each column it prints the mean difference with its 95 % t-interval over the UDs
(``sb3_mun.common.statistics.paired_comparison``), the per-UD wins / ties / losses of ``a``
against ``b``, and the two-sided paired t-test's p-value (:mod:`sb3_mun.evaluation.paired`).
A difference whose interval holds 0 is not shown to be one.

    python scripts/paired.py runs/eval/results.json setting3_hm K-means
    python scripts/paired.py results/table2.json "setting3_hm + sym" "setting3_non_hm + sym" --columns teS3
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import List, Optional

from sb3_mun.evaluation.paired import compare_rows, paired_table


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("results", type=Path, help="results.json written by evaluate.py")
    p.add_argument("row_a", help="row name, e.g. 'setting3_hm + sym'")
    p.add_argument("row_b", help="row name, e.g. K-means")
    p.add_argument("--columns", default=None, help="columns, comma separated (default: all)")
    args = p.parse_args(argv)
    try:
        if not args.results.is_file():
            raise ValueError(f"results file {args.results} does not exist")
        results = json.loads(args.results.read_text())
        columns = [c.strip() for c in args.columns.split(",") if c.strip()] if args.columns else None
        print(paired_table(args.row_a, args.row_b, compare_rows(results, args.row_a, args.row_b, columns)))
    except (ValueError, json.JSONDecodeError) as exc:
        print(f"paired.py: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
