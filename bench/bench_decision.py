"""Decision latency: one UAV's greedy action from its own state, per network.

Times ``model.predict`` on one ``(3, M, M)`` state (a UAV deciding on its own, as in
distributed execution) and on a batch of 64 states (per state), with one torch thread, for
each model given (default: the general policy ``models/general`` and the paper-setting
``models/setting1_hm`` as the reference), and prints each model's time and its ratio to the
reference's in the same process (best of ``--repeats``).

Run: ``python bench/bench_decision.py``
"""

from __future__ import annotations

import argparse
import time
from typing import List

import numpy as np
import torch

from sb3_mun.evaluation.loading import load_model
from sb3_mun.policies.symmetry import SymmetrizedPolicy


def time_per_state(policy, obs: np.ndarray, repeats: int, inner: int) -> float:
    """Best-of-``repeats`` seconds per state of ``policy.predict(obs)``."""
    policy.predict(obs, deterministic=True)  # warm-up
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            policy.predict(obs, deterministic=True)
        best = min(best, (time.perf_counter() - t0) / inner)
    return best / (1 if obs.ndim == 3 else len(obs))


def main(argv: List[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", action="append", default=None,
                        help="model folders or zips (first: the reference); default "
                             "models/setting1_hm and models/general")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    paths = args.model or ["models/setting1_hm", "models/general"]
    rng = np.random.default_rng(0)
    rows = []
    for path in paths:
        model, cfg = load_model(path)
        obs = rng.random((64, *model.observation_space.shape)).astype(np.float32)
        sym = SymmetrizedPolicy(model)
        rows.append((path, time_per_state(model, obs[0], args.repeats, 200),
                     time_per_state(model, obs, args.repeats, 20),
                     time_per_state(sym, obs[0], args.repeats, 100)))
    ref = rows[0]
    print(f"{'model':28s}{'1 state (ms)':>14s}{'ratio':>8s}{'batch 64 (ms/state)':>21s}{'ratio':>8s}"
          f"{'+ sym, 1 state (ms)':>21s}{'ratio':>8s}")
    for path, one, batch, sym in rows:
        print(f"{path:28s}{1e3 * one:14.3f}{one / ref[1]:8.2f}{1e3 * batch:21.4f}{batch / ref[2]:8.2f}"
              f"{1e3 * sym:21.3f}{sym / ref[3]:8.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
