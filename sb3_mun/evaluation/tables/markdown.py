"""Markdown and data-file helpers shared by the table renderers."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Sequence

from sb3_mun.common.statistics import paired_comparison


def md_table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """A Markdown table (``|`` inside a cell is escaped)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in rows]
    return "\n".join(lines)


def read_csv(path: Path) -> List[Dict[str, str]]:
    """The rows of a CSV file, as dicts."""
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def read_json(path: Path) -> Dict[str, Any]:
    """A JSON file; a malformed one raises ``ValueError`` naming it."""
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from None


def mean_ci(mean: Optional[float], ci: Optional[float], signed: bool = False) -> str:
    """``"51.09 ± 0.95"`` (``signed``: ``"+2.32 ± 0.84"``; no interval: the mean alone)."""
    if mean is None:
        return "-"
    m = f"{mean:+.2f}" if signed else f"{mean:.2f}"
    return m if ci is None else f"{m} ± {ci:.2f}"


def paired(a: Sequence[float], b: Sequence[float]) -> Dict[str, Any]:
    """Per-UD paired difference ``a - b``: mean, 95 % CI, wins / ties / losses of ``a``."""
    if len(a) != len(b):
        raise ValueError(f"paired rows have {len(a)} and {len(b)} UDs: they must share the UDs")
    return paired_comparison(a, b)


def row_label(row: Dict[str, Any]) -> str:
    """A results row's name: plain for a baseline, in backticks for a model."""
    return row["name"] if row.get("kind") == "baseline" else f"`{row['name']}`"


def results_cell(stats: Optional[Dict[str, Any]]) -> str:
    """``mean ± ci (pct %)`` of one results cell."""
    if not stats:
        return "-"
    pct = stats.get("pct_best_known")
    return mean_ci(stats["mean"], stats.get("ci95")) + ("" if pct is None else f" ({pct:.1f} %)")


def created_note(results: Dict[str, Any]) -> str:
    """`` Results file created <date>.`` from a results file's ``created`` (or nothing)."""
    created = str(results.get("created", ""))[:10]
    return f" Results file created {created}." if created else ""


def check_results(results: Dict[str, Any], path: Path) -> None:
    """Raise ``ValueError`` naming ``path`` unless ``results`` has ``evaluate.py``'s schema."""
    if not isinstance(results.get("columns"), dict) or not isinstance(results.get("rows"), list):
        raise ValueError(f"{path}: expected a results dict with 'columns' (a mapping) and 'rows' (a list), "
                         "the schema of evaluate.py's results.json")


def per_ud(row: Dict[str, Any], column: str) -> Optional[List[float]]:
    """The per-UD values of a row's cell, or ``None``."""
    cell = row.get("cells", {}).get(column) or {}
    return cell.get("per_ud")

