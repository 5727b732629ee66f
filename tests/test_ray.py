"""Work shared out over a real Ray cluster (sb3_mun.common.runner): the same numbers as one
process, per UD, and a worker node killed mid-run costs no result. One small cluster for the
module (``ray.cluster_utils.Cluster``: a head that runs no task and two worker nodes of one CPU
each, small object stores), always shut down at the end; the node-killing test runs last.
Without Ray the tests skip."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray", reason="the cluster extra (pip install .[cluster]) is not installed")
from ray.cluster_utils import Cluster  # noqa: E402

from sb3_mun.common.runner import Engine  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
#: bytes of each node's object store (Ray's floor is about 75 MiB)
STORE = 80 * 1024 ** 2


@pytest.fixture(scope="module")
def cluster():
    """A head node (no CPU: the tasks run on the workers) and two worker nodes of one CPU; the
    workers import this checkout's ``sb3_mun`` and these tests (``PYTHONPATH``)."""
    saved = {k: os.environ.get(k) for k in ("PYTHONPATH", "RAY_USAGE_STATS_ENABLED")}
    os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "tests"), *filter(None, [saved["PYTHONPATH"]])])
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 0, "object_store_memory": STORE,
                                                      "include_dashboard": False})
    try:
        workers = [c.add_node(num_cpus=1, object_store_memory=STORE) for _ in range(2)]
        c.wait_for_nodes()
        ray.init(address=c.address, logging_level="WARNING", log_to_driver=False)
        yield c, workers
    finally:
        ray.shutdown()
        c.shutdown()
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def test_a_benchmark_on_a_cluster_gives_the_numbers_of_one_process_per_ud(cluster, tmp_path):
    from sb3_mun.evaluation.benchmarks.ud import benchmark_cells
    from sb3_mun.evaluation.loading import load_models
    from sb3_mun.evaluation.loop import evaluate
    from sb3_mun.placements.cache import BaselineCache

    c, _ = cluster
    models = load_models([ROOT / "models" / "general"])
    cells = benchmark_cells(families=["ring", "spiral"], n_uavs=[2, 3], n_uds=2)
    runs = {}
    for kind, kwargs in (("here", {"n_jobs": 1}), ("ray", {"ray_address": c.address})):
        cache = BaselineCache(tmp_path / kind, committed_dir=None)
        results, _ = evaluate(models, cells, kmeans_start=True, cache=cache,
                              budget_s=1.0, max_restarts=3, **kwargs)
        files = {p.name: json.loads(p.read_text()) for p in (tmp_path / kind).rglob("*.json")}
        runs[kind] = results, files
    (here, here_files), (there, there_files) = runs["here"], runs["ray"]
    assert [r["name"] for r in there["rows"]] == [r["name"] for r in here["rows"]]
    for a, b in zip(here["rows"], there["rows"]):
        for column in a["cells"]:
            assert b["cells"][column]["per_ud"] == a["cells"][column]["per_ud"], (a["name"], column)
        assert b["cells"] == a["cells"]
    assert there["columns"] == here["columns"]
    # the baselines' cache entries came back to the driver, which wrote them
    assert there_files and there_files == here_files


def test_evaluate_py_with_ray_writes_the_results_of_n_jobs_1(cluster, tmp_path):
    from sb3_mun.cli.evaluate import main

    c, _ = cluster
    args = ["--model", str(ROOT / "models" / "general"), "--setting", "setting1", "--pool", "test", "--n-uds", "2",
            "--no-benchmark", "--no-figures", "--no-cache", "--threads", "1"]
    assert main(args + ["--n-jobs", "1", "--out", str(tmp_path / "here")]) == 0
    assert main(args + ["--ray", c.address, "--out", str(tmp_path / "ray")]) == 0
    here, there = (json.loads(next((tmp_path / k).rglob("results.json")).read_text()) for k in ("here", "ray"))
    assert there["rows"] == here["rows"] and there["columns"] == here["columns"]


def test_teacher_labels_on_a_cluster_are_those_of_one_process(cluster):
    import numpy as np

    from sb3_mun.config import MUNConfig
    from sb3_mun.placements.teacher import teacher_positions_many
    from sb3_mun.uds import sample_stream_ud

    c, _ = cluster
    rng = np.random.default_rng(3)
    uds = [sample_stream_ud(rng)[0] for _ in range(6)]
    counts = [2, 3, 4, 2, 3, 5]
    here = teacher_positions_many(uds, counts, MUNConfig(), n_jobs=1, max_restarts=2)
    there = teacher_positions_many(uds, counts, MUNConfig(), ray_address=c.address, max_restarts=2)
    assert all(np.array_equal(a, b) for a, b in zip(here, there))


def test_daggers_rounds_on_a_cluster_collect_the_states_of_one_process(cluster, tmp_path):
    """The roll-in round and a DAgger round (the policy's episodes, then the teacher's labels),
    here and on the cluster: the same labelled states."""
    import numpy as np

    from sb3_mun.common.runner import use_ray
    from sb3_mun.config import MUNConfig
    from sb3_mun.dqn.dqn import build_dqn
    from sb3_mun.imitation.config import ImitationConfig
    from sb3_mun.imitation.dagger import DAgger
    from sb3_mun.policies import arch_kwargs

    c, _ = cluster
    cfg = MUNConfig()
    icfg = ImitationConfig(n_uavs=(2, 3), first_round_uds=3, uds_per_round=5, n_jobs=1, teacher_restarts=1)

    def two_rounds(name):
        loop = DAgger(build_dqn(cfg, arch_kwargs("cpu"), seed=0), cfg, icfg, tmp_path / name, seed=3,
                      val=object(), verbose=0)  # (no validation here)
        loop.collect()
        n_rollin = len(loop.data)
        loop.round_no = 1
        loop.collect()
        assert 0 < n_rollin < len(loop.data)
        return loop.data._arrays(), loop.data.maps

    here = two_rounds("here")
    use_ray(c.address)
    try:
        there = two_rounds("ray")
    finally:
        use_ray(None)
    assert all(np.array_equal(a, b) for a, b in zip(here[0], there[0]))
    assert all(np.array_equal(a, b) for a, b in zip(here[1], there[1]))


#: a tiny seed-sweep run (a few gradient steps, one evaluation)
SWEEP = ["--setting", "setting1", "--total-timesteps", "60", "--n-envs", "1", "--eval-freq", "60", "--save-freq", "60",
         "--n-eval-uds", "1", "--threads", "1", "--no-progress-bar", "--params", "learning_starts=20", "batch_size=8"]


def test_a_seed_sweep_on_a_cluster_trains_the_runs_of_a_local_sweep(cluster, tmp_path):
    import csv
    import zipfile
    from concurrent.futures import ThreadPoolExecutor

    from sb3_mun.cli.train import main as train_main
    from sb3_mun.common.files import read_jsonl
    from sb3_mun.experiment.seed_sweep import SeedSweep, read_sweep

    c, _ = cluster
    with ThreadPoolExecutor(1) as pool:  # the local sweep at the same time, beside the cluster's
        local = pool.submit(SeedSweep(SWEEP, [0], tmp_path / "here", verbose=0).run)
        assert train_main(SWEEP + ["--seeds", "0", "--ray", c.address, "--run-dir", str(tmp_path / "ray")]) == 0
        assert local.result()["runs"]["0"]["state"] == "done"
    state = read_sweep(tmp_path / "ray")
    assert state["train_args"] == SWEEP and state["runs"]["0"]["state"] == "done"
    assert state["runs"]["0"]["engine"] == f"ray {c.address}"
    # the driver wrote the run folder and the log, nothing else (no temporary folder left)
    assert sorted(p.name for p in (tmp_path / "ray").iterdir()) == ["logs", "seed_0", "sweep.json"]
    assert "final model" in (tmp_path / "ray" / "logs" / "seed_0.log").read_text()
    here, there = tmp_path / "here" / "seed_0", tmp_path / "ray" / "seed_0"
    assert sorted(p.name for p in here.rglob("*") if "tfevents" not in p.name) == \
        sorted(p.name for p in there.rglob("*") if "tfevents" not in p.name)
    for name in ("final_model.zip", "best_model.zip"):  # the same weights, bit for bit
        a, b = (zipfile.ZipFile(d / name) for d in (here, there))
        assert a.read("policy.pth") == b.read("policy.pth"), name
    assert [{k: v for k, v in r.items() if k != "wall_s"} for r in read_jsonl(here / "evaluations.jsonl")] == \
        [{k: v for k, v in r.items() if k != "wall_s"} for r in read_jsonl(there / "evaluations.jsonl")]
    assert [dict(r) for r in csv.DictReader((here / "progress.csv").open())] == \
        [dict(r) for r in csv.DictReader((there / "progress.csv").open())]  # (columns in any order)


def _wait_for_a_child_then_mark(folder, i):
    """Run a child process that writes its pid, sleeps 30 s and leaves a file (as a seed sweep's
    task runs its training), then leave a file."""
    import sys

    from sb3_mun.experiment.remote_run import run_to_end

    child = (f"import os, pathlib, time; d = pathlib.Path({str(folder)!r}); "
             f"(d / 'pid_{i}.tmp').write_text(str(os.getpid())); (d / 'pid_{i}.tmp').rename(d / 'pid_{i}'); "
             f"time.sleep(30); (d / 'child_done_{i}').touch()")
    with open(os.devnull, "wb") as out:
        run_to_end([sys.executable, "-c", child], out, Path(folder))
    (Path(folder) / f"done_{i}").touch()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_sigterm_to_the_driver_cancels_its_tasks_on_the_cluster(cluster, tmp_path):
    import signal
    import threading

    from sb3_mun.common.signals import Terminated, terminate_as_interrupt

    c, _ = cluster

    def stop_once_a_child_runs():  # as a scheduler would: SIGTERM to the driver
        deadline = time.time() + 120
        while not list(tmp_path.glob("pid_?")) and time.time() < deadline:
            time.sleep(0.05)
        os.kill(os.getpid(), signal.SIGTERM)

    with terminate_as_interrupt(), pytest.raises(Terminated):  # (not the plain KeyboardInterrupt of ray.wait)
        threading.Thread(target=stop_once_a_child_runs, daemon=True).start()
        Engine(ray_address=c.address).map(_wait_for_a_child_then_mark, [0, 1, 2], shared=str(tmp_path))
    pids = [int(p.read_text()) for p in tmp_path.glob("pid_?")]
    assert pids
    deadline = time.time() + 20
    while any(_alive(pid) for pid in pids) and time.time() < deadline:
        time.sleep(0.1)
    assert not any(_alive(pid) for pid in pids)  # each running task's child was killed with it
    assert not list(tmp_path.glob("*done_*"))


def _square_slowly(context, task):
    """A task of a known result that takes a while (so a node can die under it)."""
    time.sleep(0.4)
    return context * task * task, os.getpid()


def test_a_killed_worker_node_costs_no_result(cluster):
    c, workers = cluster
    tasks = list(range(8))
    expected = Engine().map(_square_slowly, tasks, shared=3)
    killed = []

    def kill_one(done, total):
        if not killed:  # the first result is in: the other node is in the middle of a task
            assert done < total
            c.remove_node(workers[0], allow_graceful=False)
            killed.append(done)

    got = Engine(ray_address=c.address).map(_square_slowly, tasks, shared=3, on_done=kill_one)
    assert killed
    assert [r for r, _ in got] == [r for r, _ in expected]
