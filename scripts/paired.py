"""Paired differences between two rows of an ``evaluate.py`` results file, per column.

Every row of a cell is scored on the same UDs (and the models from the same start positions),
so the per-UD difference ``a - b`` removes the UD-to-UD spread that the rows' own intervals
carry. For each column it prints the mean difference with its 95 % t-interval over the UDs
(``sb3_mun.common.statistics.paired_comparison``), the per-UD wins / ties / losses of ``a``
against ``b``, and the two-sided paired t-test's p-value. A difference whose interval holds 0
is not shown to be one.

    python scripts/paired.py runs/eval/results.json setting3_hm K-means
    python scripts/paired.py docs/results.json "setting3_hm + sym" "setting3_non_hm + sym" --columns teS3
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

from sb3_mun.common.statistics import paired_comparison as paired

ROOT = Path(__file__).resolve().parent.parent


def compare(results: Dict[str, Any], row_a: str, row_b: str,
            columns: Optional[Sequence[str]] = None) -> List[Dict[str, Any]]:
    """:func:`paired` of two rows of a results dict, per column both rows have.

    :param results: the ``results.json`` of ``evaluate.py``
    :param row_a: name of row ``a``
    :param row_b: name of row ``b``
    :param columns: the columns (default: every column of the results)
    :return: one dict per column: ``column`` and :func:`paired`'s fields
    """
    rows = {r["name"]: r for r in results.get("rows", [])}
    for name in (row_a, row_b):
        if name not in rows:
            raise ValueError(f"row {name!r} is not in the results (rows: {sorted(rows)})")
    all_columns = list(results.get("columns", {}))
    wanted = list(columns) if columns else all_columns
    out = []
    for col in wanted:
        if col not in rows[row_a]["cells"] or col not in rows[row_b]["cells"]:
            raise ValueError(f"column {col!r}: not in both rows (columns: {all_columns})")
        out.append({"column": col, **paired(rows[row_a]["cells"][col]["per_ud"],
                                            rows[row_b]["cells"][col]["per_ud"])})
    return out


def table(row_a: str, row_b: str, comparisons: List[Dict[str, Any]]) -> str:
    """Markdown table of :func:`compare`'s output."""
    lines = [f"`{row_a}` - `{row_b}` (per-UD paired difference of final served users)", "",
             "| column | UDs | mean difference ± 95 % CI | W/T/L | paired t-test p |",
             "|---|---|---|---|---|"]
    for c in comparisons:
        ci = "" if c["ci95"] is None else f" ± {c['ci95']:.2f}"
        p = "-" if c["p"] is None else f"{c['p']:.3f}"
        lines.append(f"| {c['column']} | {c['n']} | {c['mean']:+.2f}{ci} | "
                     f"{c['wins']}/{c['ties']}/{c['losses']} | {p} |")
    return "\n".join(lines)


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
        print(table(args.row_a, args.row_b, compare(results, args.row_a, args.row_b, columns)))
    except (ValueError, json.JSONDecodeError) as exc:
        print(f"paired.py: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
