"""Speed of one step of each user mobility model of ``sb3_mun.core.mobility``.

Users uniform over a 5 km side (2,500 by default, the 51 x 51 grid's scale), each model with its
defaults, one move (``move_duration_s()``, 10 s) per step, with and without churn (arrivals
and departures that keep the count at the initial one, mean stay 600 s). Prints the best and
the median of ``--repeats`` timings of ``--steps`` steps each, in microseconds per step. Target:
well under 1 ms per step.

Run: ``python bench/bench_mobility.py`` (a few seconds, one core).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from sb3_mun.core.mobility import MOBILITY_MODELS, UserChurn, make_mobility, move_duration_s  # noqa: E402


def time_model(name: str, n_users: int, side_m: float, churn: bool, steps: int, repeats: int) -> np.ndarray:
    """Seconds per step of ``repeats`` runs of ``steps`` steps, after a warm-up (compilation)."""
    xy = np.random.default_rng(0).uniform(0.0, side_m, (n_users, 2))
    extra = {"churn": UserChurn(arrival_rate_per_s=n_users / 600.0, mean_stay_s=600.0)} if churn else {}
    model = make_mobility(name, **extra)
    model.reset(xy, side_m, np.random.default_rng(1))
    dt = move_duration_s()
    for _ in range(20):
        model.step(dt)
    out = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(steps):
            model.step(dt)
        out.append((time.perf_counter() - start) / steps)
    return np.array(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--users", type=int, default=2500)
    parser.add_argument("--side-m", type=float, default=5000.0)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"{args.users} users on a {args.side_m:g} m side, dt = {move_duration_s():g} s; us per step")
    print(f"{'model':16s} {'best':>7s} {'median':>7s} {'churn best':>11s} {'median':>7s}")
    for name in MOBILITY_MODELS:
        plain = time_model(name, args.users, args.side_m, False, args.steps, args.repeats) * 1e6
        churn = time_model(name, args.users, args.side_m, True, args.steps, args.repeats) * 1e6
        print(f"{name:16s} {plain.min():7.0f} {np.median(plain):7.0f} {churn.min():11.0f} {np.median(churn):7.0f}")


if __name__ == "__main__":
    main()
