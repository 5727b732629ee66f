#!/usr/bin/env python
"""Two Optuna workers started at the same moment on a new PostgreSQL database, N rounds in a
row: how many rounds both complete their trials. Writes ``results/postgres_rounds.json``
(docs/cluster.md's table, by ``scripts/make_docs.py``).

    source .ci/postgres                 # a throwaway server; exports SB3_MUN_TEST_POSTGRES
    python scripts/postgres_rounds.py --rounds 10
    pg_stop

Each round is one run of ``tests/test_postgres.py``'s two-worker test in a fresh pytest
process: a new, empty database (the test's fixture), two ``sb3-mun-train --optimize``
processes released by one barrier, one tiny trial each; the round counts when both exit 0 and
the study holds two complete trials (the test passes). A round the test skips (no server, no
psycopg) stops the script.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Dict

from sb3_mun.common.files import atomic_write_text

ROOT = Path(__file__).resolve().parent.parent
#: the test each round runs
TEST = "tests/test_postgres.py::test_two_workers_started_at_once_both_complete_trials_on_postgresql"


def server_version(url: str) -> str:
    """``SHOW server_version`` of the server at the SQLAlchemy ``url``."""
    import sqlalchemy

    engine = sqlalchemy.create_engine(url, poolclass=sqlalchemy.pool.NullPool)
    try:
        with engine.connect() as conn:
            return str(conn.execute(sqlalchemy.text("SHOW server_version")).scalar())
    finally:
        engine.dispose()


def one_round() -> Dict[str, Any]:
    """One run of :data:`TEST`: whether it passed, its wall time and the tail of its output."""
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", TEST], cwd=ROOT,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wall = time.perf_counter() - t0
    if re.search(r"\b1 skipped\b", proc.stdout):
        raise SystemExit(f"{TEST} skipped (no server or no psycopg):\n{proc.stdout[-2000:]}")
    passed = proc.returncode == 0 and re.search(r"\b1 passed\b", proc.stdout) is not None
    return {"passed": passed, "wall_s": round(wall, 1), "output_tail": "" if passed else proc.stdout[-3000:]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=10, help="rounds in a row")
    parser.add_argument("--out", default=str(ROOT / "results" / "postgres_rounds.json"))
    args = parser.parse_args()
    if args.rounds < 1:
        parser.error(f"--rounds={args.rounds}: must be >= 1")
    url = os.environ.get("SB3_MUN_TEST_POSTGRES")
    if not url:
        parser.error("SB3_MUN_TEST_POSTGRES is unset: `source .ci/postgres` starts a server and sets it")
    rounds = []
    for k in range(args.rounds):
        rounds.append(one_round())
        print(f"round {k + 1}/{args.rounds}: {'both workers completed' if rounds[-1]['passed'] else 'FAILED'} "
              f"({rounds[-1]['wall_s']:.0f} s)", flush=True)
    passed = sum(r["passed"] for r in rounds)
    out = {"created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "command": "python scripts/postgres_rounds.py "
           f"--rounds {args.rounds}", "test": TEST, "server_version": server_version(url),
           "rounds": len(rounds), "both_completed": passed, "per_round": rounds}
    atomic_write_text(args.out, json.dumps(out, indent=2) + "\n")
    print(f"{passed} of {len(rounds)} rounds: both workers completed their trials ({args.out})")
    return 0 if passed == len(rounds) else 1


if __name__ == "__main__":
    sys.exit(main())
