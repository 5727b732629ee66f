"""What the API's input checks cost on the hot paths: ``env.step`` and evaluation rollouts, with
the checks as shipped against the same code with the checks replaced by unchecked conversions.

One process, repeats of the two alternating, the best of ``--repeats`` for each:

* ``env.step``: :class:`~sb3_mun.envs.MUNParallelEnv` steps on one fixed UD of setting1 (the
  paper's 3 UAVs) and of the 15 x 15 general scenario (10 UAVs), fixed random action
  sequences, the reset between episodes not timed. ``checked``: the shipped
  :func:`~sb3_mun.envs.mun_env.action_array` (every agent's action, integers only, no unknown
  agent); ``unchecked``: ``np.fromiter`` of the agents' actions as int64, no check.
* ``rollout``: :func:`~sb3_mun.evaluation.rollout.rollout_many` of ``models/setting1_hm``
  on setting1's 75 test UDs. ``unchecked``: the checks it reaches
  (:func:`~sb3_mun.evaluation.rollout.check_model_and_scenario`, and
  :func:`~sb3_mun.core.geometry.check_grid_positions` / :func:`~sb3_mun.core.geometry.check_users`
  where the env, the missions and the association model call them) replaced by pass-throughs.

The ratio is ``checked / unchecked`` throughput: 1.00 means the checks cost nothing measurable.
It first checks that both variants give the same served users. Rollouts vary more than the
checks cost between repeats, so it also prints the checks' own time inside one rollout (each
check wrapped in a timer) as a share of the rollout's.

Run: ``python bench/bench_checks.py`` (about a minute; ``--repeats``, ``--steps``).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import contextlib  # noqa: E402
import time  # noqa: E402
from typing import Callable, Dict, Iterator, List, Tuple  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402

import sb3_mun.core.model as core_model  # noqa: E402
import sb3_mun.envs.mun_env as mun_env  # noqa: E402
import sb3_mun.evaluation.missions as missions  # noqa: E402
import sb3_mun.evaluation.rollout as rollout_module  # noqa: E402
from sb3_mun.config import MUNConfig  # noqa: E402
from sb3_mun.envs import MUNParallelEnv  # noqa: E402
from sb3_mun.evaluation.cells import make_cells  # noqa: E402
from sb3_mun.evaluation.loading import load_model  # noqa: E402
from sb3_mun.uds import sample_stream_ud, stream_rng  # noqa: E402


def unchecked_actions(actions: Dict[str, int], agents) -> np.ndarray:
    """The agents' actions as int64, no check (the reference of ``action_array``)."""
    return np.fromiter((actions[a] for a in agents), np.int64, len(agents))


def passthrough_positions(positions, *args, **kwargs) -> np.ndarray:
    """``check_grid_positions`` without its checks."""
    return np.asarray(positions, dtype=np.int64)


def passthrough_users(users_xy, *args, **kwargs) -> np.ndarray:
    """``check_users`` without its checks."""
    return np.asarray(users_xy, dtype=np.float64)


@contextlib.contextmanager
def unchecked() -> Iterator[None]:
    """Every check of the measured paths replaced by its unchecked conversion."""
    patches = [(mun_env, "action_array", unchecked_actions),
               (mun_env, "check_grid_positions", passthrough_positions),
               (missions, "check_grid_positions", passthrough_positions),
               (core_model, "check_grid_positions", passthrough_positions),
               (core_model, "check_users", passthrough_users),
               (rollout_module, "check_model_and_scenario", lambda model, cfg: None)]
    saved = [(m, name, getattr(m, name)) for m, name, _ in patches]
    try:
        for m, name, fn in patches:
            setattr(m, name, fn)
        yield
    finally:
        for m, name, fn in saved:
            setattr(m, name, fn)


@contextlib.contextmanager
def timed_checks(totals: Dict[str, List[float]]) -> Iterator[None]:
    """Every check of the measured paths wrapped in a timer: ``totals[name] = [calls, seconds]``."""
    names = [(mun_env, "action_array"), (mun_env, "check_grid_positions"), (missions, "check_grid_positions"),
             (core_model, "check_grid_positions"), (core_model, "check_users"),
             (rollout_module, "check_model_and_scenario")]
    saved = [(m, name, getattr(m, name)) for m, name in names]

    def timer(key: str, fn: Callable) -> Callable:
        def wrapped(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                entry = totals.setdefault(key, [0, 0.0])
                entry[0] += 1
                entry[1] += time.perf_counter() - t0
        return wrapped

    try:
        for m, name, fn in saved:
            setattr(m, name, timer(f"{m.__name__.rsplit('.', 1)[-1]}.{name}", fn))
        yield
    finally:
        for m, name, fn in saved:
            setattr(m, name, fn)


def time_steps(cfg: MUNConfig, users: np.ndarray, actions: np.ndarray) -> Tuple[float, int]:
    """Seconds for ``len(actions)`` steps (episodes of ``cfg.episode_steps``; resets not timed)
    and the served users summed over them."""
    env = MUNParallelEnv(cfg)
    agents = env.possible_agents
    elapsed, served = 0.0, 0
    for start in range(0, len(actions), cfg.episode_steps):
        env.reset(seed=0, options={"users": users})
        t0 = time.perf_counter()
        for row in actions[start:start + cfg.episode_steps]:
            _, _, _, _, infos = env.step({a: int(k) for a, k in zip(agents, row)})
        elapsed += time.perf_counter() - t0
        served += int(infos[agents[0]]["served_total"])
    return elapsed, served


def best_of(fn: Callable[[], Tuple[float, int]], repeats: int) -> Tuple[List[float], int]:
    """The times of ``repeats`` calls of ``fn`` (a fresh call each) and its served-users sum."""
    times, served = [], None
    for _ in range(repeats):
        t, s = fn()
        times.append(t)
        served = s
    return times, served


def compare(label: str, run: Callable[[], Tuple[float, int]], repeats: int, units: float, unit: str) -> None:
    """Time ``run`` checked and unchecked, alternating, and print the best and the ratio."""
    checked_t, unchecked_t, served = [], [], {}
    run()  # warm-up (numba compilation, torch's first call)
    for _ in range(repeats):
        t, s = run()
        checked_t.append(t)
        served["checked"] = s
        with unchecked():
            t, s = run()
        unchecked_t.append(t)
        served["unchecked"] = s
    if served["checked"] != served["unchecked"]:
        raise SystemExit(f"{label}: the variants serve different users: {served}")
    best_c, best_u = min(checked_t), min(unchecked_t)
    print(f"{label:<34} {units / best_c:>12,.0f} {units / best_u:>12,.0f} {unit:<10} "
          f"{best_u / best_c:>6.3f}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="alternating repeats of each variant")
    parser.add_argument("--steps", type=int, default=6000, help="env steps per repeat")
    args = parser.parse_args()
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    print(f"{'case':<34} {'checked':>12} {'unchecked':>12} {'':<10} {'ratio':>6}")
    scenarios = [("env.step, setting1 (3 UAVs)", MUNConfig.preset("setting1")),
                 ("env.step, 15 x 15 (10 UAVs)", MUNConfig.preset("setting1", grid_cells=15, n_uavs=10))]
    for label, cfg in scenarios:
        users, _ = sample_stream_ud(stream_rng(0, "val", 0), cfg)
        steps = args.steps - args.steps % cfg.episode_steps
        actions = rng.integers(0, 5, size=(steps, cfg.n_uavs))
        compare(label, lambda: time_steps(cfg, users, actions), args.repeats, steps, "steps/s")
    model, cfg = load_model("models/setting1_hm")
    cell = make_cells(["setting1"], ["test"], 75)[0]

    def run_rollouts() -> Tuple[float, int]:
        t0 = time.perf_counter()
        episodes = rollout_module.rollout_many(model, cell.cfg, cell.uds, seed=0)
        return time.perf_counter() - t0, int(sum(int(ep.served_total[-1]) for ep in episodes))

    compare("rollout_many, setting1_hm on teS1", run_rollouts, args.repeats, len(cell.uds), "UDs/s")
    totals: Dict[str, List[float]] = {}
    with timed_checks(totals):
        elapsed, _ = run_rollouts()
    spent = sum(t for _, t in totals.values())
    calls = ", ".join(f"{k} x{n}" for k, (n, _) in sorted(totals.items()))
    print(f"the checks' own time in one rollout_many of {len(cell.uds)} UDs: {spent * 1e3:.3f} ms of "
          f"{elapsed * 1e3:.0f} ms ({100 * spent / elapsed:.3f} %; {calls})")
    print("ratio: checked / unchecked throughput (best of the repeats; 1.00: the checks cost nothing measurable)")


if __name__ == "__main__":
    main()
