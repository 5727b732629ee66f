"""The runner that shares work out (sb3_mun.common.runner): the same results in the tasks'
order on every engine, the context built once per worker, clear errors. Ray itself is
tests/test_ray.py's."""

from __future__ import annotations

import os
import sys

import pytest

from sb3_mun.common.runner import Engine, connect_ray, use_ray


def _setup(shared):
    return {"base": shared, "pid": os.getpid()}


def _task(context, task):
    return context["base"] + task * task, context["pid"]


@pytest.mark.parametrize("n_jobs", [1, 2])
def test_every_engine_gives_the_results_in_the_tasks_order(n_jobs):
    seen, done = [], []
    out = Engine(n_jobs).map(_task, list(range(7)), shared=10, setup=_setup, costs=[1, 5, 2, 2, 9, 1, 3],
                             on_result=lambda i, r: seen.append(i), on_done=lambda d, t: done.append((d, t)))
    assert [r for r, _ in out] == [10 + k * k for k in range(7)]
    assert sorted(seen) == list(range(7)) and done[-1] == (7, 7)
    pids = {pid for _, pid in out}
    assert len(pids) == n_jobs  # one context per worker process (here: this one)
    assert (os.getpid() in pids) == (n_jobs == 1)


def test_bad_engines_and_tasks_are_refused(monkeypatch):
    with pytest.raises(ValueError, match="n_jobs=0"):
        Engine(0)
    with pytest.raises(ValueError, match="ray_address=''"):
        Engine(ray_address="")
    with pytest.raises(ValueError, match="costs: 1 values for 2 tasks"):
        Engine().map(_task, [1, 2], shared=0, setup=_setup, costs=[1.0])
    assert Engine(1).kind == "local" and Engine(3).kind == "processes" and Engine(ray_address="auto").kind == "ray"
    monkeypatch.setitem(sys.modules, "ray", None)  # Ray not installed
    with pytest.raises(ValueError, match=r"--ray auto: Ray is not installed \(pip install 'sb3_mun\[cluster\]'"):
        connect_ray("auto")
    with pytest.raises(ValueError, match="Ray is not installed"):
        use_ray("auto")
    assert Engine(2).kind == "processes"  # use_ray failed: nothing changed


def test_the_clis_refuse_ray_without_ray(monkeypatch, capsys):
    from sb3_mun.cli.evaluate import main as evaluate_main
    from sb3_mun.cli.train import main as train_main

    monkeypatch.setitem(sys.modules, "ray", None)
    assert evaluate_main(["--model", "models/general", "--ray", "auto"]) == 2
    assert "--ray auto: Ray is not installed" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:
        train_main(["--setting", "general", "--ray", "auto"])
    assert stop.value.code == 2 and "--ray auto: Ray is not installed" in capsys.readouterr().err
