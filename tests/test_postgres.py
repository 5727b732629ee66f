"""Optuna studies on a real PostgreSQL server: two workers started at the same moment on one
study, both completing trials. The server is the one `.ci/postgres` starts (its URL in
``SB3_MUN_TEST_POSTGRES``); without it, or without psycopg, the tests skip."""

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


def test_two_workers_started_at_once_both_complete_trials_on_postgresql(tmp_path):
    import optuna
    from optuna.trial import TrialState

    from sb3_mun.experiment.optimize import make_storage

    name = f"pg_{uuid.uuid4().hex[:8]}"
    argv = TINY + ["--optimize", "--n-trials", "1", "--storage", URL, "--study-name", name,
                   "--run-dir", str(tmp_path / name), "--pruner", "none", "--sampler", "random"]
    procs = [subprocess.Popen([sys.executable, "-c", WORKER, str(tmp_path), str(w), "2", *argv],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True) for w in range(2)]
    outs = [p.communicate(timeout=600)[0] for p in procs]
    for p, out in zip(procs, outs):
        assert p.returncode == 0, out[-3000:]
    study = optuna.load_study(study_name=name, storage=make_storage(URL))
    trials = study.get_trials(deepcopy=False)
    assert [t.state for t in trials] == [TrialState.COMPLETE, TrialState.COMPLETE]
    assert sorted(t.number for t in trials) == [0, 1]
    for t in trials:  # each trial's run folder, written by its own worker
        assert (tmp_path / name / f"trial_{t.number}" / "evaluations.jsonl").is_file()
