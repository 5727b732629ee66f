"""Optuna studies on a real PostgreSQL server: workers started at the same moment on an empty
database create its schema one after the other, and two of them on one study both complete
trials. The server is the one `.ci/postgres` starts (its URL in ``SB3_MUN_TEST_POSTGRES``);
every test gets a database of its own, empty; without the server, or without psycopg, the
tests skip."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import uuid

import pytest

pytest.importorskip("psycopg", reason="the cluster extra (pip install .[cluster]) is not installed")
URL = os.environ.get("SB3_MUN_TEST_POSTGRES")
pytestmark = pytest.mark.skipif(not URL, reason="no PostgreSQL server (SB3_MUN_TEST_POSTGRES unset; .ci/postgres starts one)")

#: one worker: waits until every worker is ready, then runs ``sb3-mun-train --optimize``
WORKER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from sb3_mun.cli.train import main

    barrier, me, n = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3])
    (barrier / f"ready_{me}").touch()
    while len(list(barrier.glob("ready_*"))) < n:
        time.sleep(0.001)
    sys.exit(main(sys.argv[4:]))
""")

TINY = ["--setting", "setting1", "--total-timesteps", "300", "--n-envs", "1", "--save-freq", "300",
        "--n-eval-uds", "2", "--n-evaluations", "1", "--threads", "1", "--no-progress-bar"]


#: one process: waits until every process is ready, then opens the storage
OPENER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from sb3_mun.experiment.study_storage import make_storage

    barrier, me, n = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3])
    (barrier / f"ready_{me}").touch()
    while len(list(barrier.glob("ready_*"))) < n:
        time.sleep(0.001)
    make_storage(sys.argv[4])
    print("opened")
""")


def _admin():
    import psycopg
    from sqlalchemy.engine import make_url

    url = make_url(URL)
    return psycopg.connect(dbname=url.database, user=url.username, host=url.query.get("host", url.host),
                           port=url.port, autocommit=True)


@pytest.fixture
def database():
    """The SQLAlchemy URL of a new, empty database on the server, dropped afterwards."""
    from sqlalchemy.engine import make_url

    name = f"sb3_mun_{uuid.uuid4().hex[:12]}"
    with _admin() as conn:
        conn.execute(f"CREATE DATABASE {name}")
    yield make_url(URL).set(database=name).render_as_string(hide_password=False)
    with _admin() as conn:
        conn.execute(f"DROP DATABASE IF EXISTS {name} WITH (FORCE)")


def _tables(url):
    import sqlalchemy

    engine = sqlalchemy.create_engine(url, poolclass=sqlalchemy.pool.NullPool)
    try:
        return sorted(sqlalchemy.inspect(engine).get_table_names())
    finally:
        engine.dispose()


def test_workers_opening_an_empty_database_at_once_create_its_schema_one_after_the_other(tmp_path, database):
    procs = [subprocess.Popen([sys.executable, "-c", OPENER, str(tmp_path), str(w), "4", database],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True) for w in range(4)]
    outs = [p.communicate(timeout=300)[0] for p in procs]
    for p, out in zip(procs, outs):
        assert p.returncode == 0 and out.strip().endswith("opened"), out[-3000:]
    assert {"studies", "trials", "version_info"} <= set(_tables(database))


def test_the_schema_waits_for_the_advisory_lock(tmp_path, database):
    import sqlalchemy

    from sb3_mun.experiment.study_storage import SCHEMA_LOCK_KEY

    engine = sqlalchemy.create_engine(database, poolclass=sqlalchemy.pool.NullPool)
    with engine.connect() as holder:
        holder.execute(sqlalchemy.text("SELECT pg_advisory_lock(:k)"), {"k": SCHEMA_LOCK_KEY})
        holder.commit()
        proc = subprocess.Popen([sys.executable, "-c", OPENER, str(tmp_path), "0", "1", database],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        with pytest.raises(subprocess.TimeoutExpired):  # imports, then waits on the lock
            proc.communicate(timeout=10)
        assert _tables(database) == []
        holder.execute(sqlalchemy.text("SELECT pg_advisory_unlock(:k)"), {"k": SCHEMA_LOCK_KEY})
        holder.commit()
    engine.dispose()
    out = proc.communicate(timeout=120)[0]
    assert proc.returncode == 0 and out.strip().endswith("opened"), out[-3000:]
    assert "studies" in _tables(database)


def test_two_workers_started_at_once_both_complete_trials_on_postgresql(tmp_path, database):
    import optuna
    from optuna.trial import TrialState

    from sb3_mun.experiment.optimize import make_storage

    name = f"pg_{uuid.uuid4().hex[:8]}"
    argv = TINY + ["--optimize", "--n-trials", "1", "--storage", database, "--study-name", name,
                   "--run-dir", str(tmp_path / name), "--pruner", "none", "--sampler", "random"]
    procs = [subprocess.Popen([sys.executable, "-c", WORKER, str(tmp_path), str(w), "2", *argv],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True) for w in range(2)]
    outs = [p.communicate(timeout=600)[0] for p in procs]
    for p, out in zip(procs, outs):
        assert p.returncode == 0, out[-3000:]
    study = optuna.load_study(study_name=name, storage=make_storage(database))
    trials = study.get_trials(deepcopy=False)
    assert [t.state for t in trials] == [TrialState.COMPLETE, TrialState.COMPLETE]
    assert sorted(t.number for t in trials) == [0, 1]
    for t in trials:  # each trial's run folder, written by its own worker
        assert (tmp_path / name / f"trial_{t.number}" / "evaluations.jsonl").is_file()
