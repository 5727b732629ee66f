"""The tables of docs/cluster.md: Optuna workers on a real PostgreSQL server."""

from __future__ import annotations

import statistics
from pathlib import Path

from sb3_mun.evaluation.tables.markdown import md_table, read_json
from sb3_mun.evaluation.tables.registry import register


@register("postgres_rounds", "results/postgres_rounds.json", optional=True)
def postgres_rounds(path: Path) -> str:
    """Rounds of two workers started at once on a new database, and how many of them both
    completed their trials (``scripts/postgres_rounds.py``)."""
    data = read_json(path)
    walls = [r["wall_s"] for r in data["per_round"]]
    body = [[f"{data['both_completed']} of {data['rounds']}", f"{statistics.median(walls):.0f} s",
             f"PostgreSQL {data['server_version']}", f"`{data['command']}`"]]
    return md_table(["rounds in which both workers completed their trials", "per round (median)", "server",
                     "command"], body)
