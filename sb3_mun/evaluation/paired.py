"""Paired differences between two rows of an ``evaluate.py`` results file, per column
(``scripts/paired.py``).

Every row of a cell is scored on the same UDs (and the models from the same start positions),
so the per-UD difference ``a - b`` removes the UD-to-UD spread that the rows' own intervals
carry (:func:`sb3_mun.common.statistics.paired_comparison`: the mean difference with its 95 %
t-interval, the per-UD wins / ties / losses of ``a`` against ``b`` and the two-sided paired
t-test's p-value)."""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence

from sb3_mun.common.statistics import paired_comparison


def compare_rows(results: Dict[str, Any], row_a: str, row_b: str,
                 columns: Optional[Sequence[str]] = None) -> List[Dict[str, Any]]:
    """:func:`~sb3_mun.common.statistics.paired_comparison` of two rows of a results dict, per
    column.

    :param results: the ``results.json`` of ``evaluate.py``
    :param row_a: name of row ``a``
    :param row_b: name of row ``b``
    :param columns: the columns (default: every column of the results)
    :return: one dict per column: ``column`` and ``paired_comparison``'s fields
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
        out.append({"column": col, **paired_comparison(rows[row_a]["cells"][col]["per_ud"],
                                                       rows[row_b]["cells"][col]["per_ud"])})
    return out


def paired_table(row_a: str, row_b: str, comparisons: List[Dict[str, Any]]) -> str:
    """Markdown table of :func:`compare_rows`'s output."""
    lines = [f"`{row_a}` - `{row_b}` (per-UD paired difference of final served users)", "",
             "| column | UDs | mean difference ± 95 % CI | W/T/L | paired t-test p |",
             "|---|---|---|---|---|"]
    for c in comparisons:
        ci = "" if c["ci95"] is None else f" ± {c['ci95']:.2f}"
        p = "-" if c["p"] is None else f"{c['p']:.3f}"
        lines.append(f"| {c['column']} | {c['n']} | {c['mean']:+.2f}{ci} | "
                     f"{c['wins']}/{c['ties']}/{c['losses']} | {p} |")
    return "\n".join(lines)
