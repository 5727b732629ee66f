"""Evaluation rollouts: the default against stepping every episode to its end.

For each shipped model given (default ``models/setting1_hm`` on teS1 and
``models/setting3_hm`` on teS3) and each policy (plain greedy, :class:`SymmetrizedPolicy`),
one process times :func:`sb3_mun.evaluation.rollout.rollout_many` on the 75 test UDs of the model's
setting in two ways, interleaved:

- ``reference``: ``stop_on_cycle=False`` (every episode stepped to the end);
- ``default``: ``stop_on_cycle=True`` (episodes stop at their first repeated placement and
  the cycle is filled in),

and prints the best of ``--repeats`` times and the ratio to the reference. It first checks
that both play the same episodes (positions and served users at every step). Both take the
greedy moves of the package's DQN and of :class:`SymmetrizedPolicy` from their channels-last
inference copy of the Q-network (:mod:`sb3_mun.policies.greedy`).

Run: ``python bench/bench_rollout.py`` (about a minute; ``--threads 2`` as ``evaluate.py``
uses on 2 cores).
"""

from __future__ import annotations

import argparse
import time
from typing import List, Tuple

import numpy as np
import torch

from sb3_mun.evaluation.cells import make_cells
from sb3_mun.evaluation.loading import load_model
from sb3_mun.evaluation.rollout import rollout_many
from sb3_mun.policies.symmetry import SymmetrizedPolicy

DEFAULT_CASES = ["models/setting1_hm:setting1", "models/setting3_hm:setting3"]


VARIANTS = {"reference": dict(stop_on_cycle=False), "default": dict(stop_on_cycle=True)}


def timed(policy, cell, **kwargs) -> Tuple[float, List[np.ndarray]]:
    t0 = time.perf_counter()
    episodes = rollout_many(policy, cell.cfg, list(cell.uds), **kwargs)
    elapsed = time.perf_counter() - t0
    return elapsed, [np.concatenate([e.positions.ravel(), e.served_total]) for e in episodes]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", nargs="+", default=DEFAULT_CASES, help="MODEL:SETTING pairs")
    parser.add_argument("--n-uds", type=int, default=75)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"torch threads: {torch.get_num_threads()}; {args.n_uds} test UDs per case; best of {args.repeats}")
    print(f"{'model':22s} {'setting':9s} {'policy':6s} {'reference s':>12s} {'default s':>10s} "
          f"{'default x':>10s}")
    for case in args.cases:
        path, setting = case.rsplit(":", 1)
        model, _ = load_model(path)
        cell = make_cells([setting], ["test"], args.n_uds)[0]
        for name, policy in (("plain", model), ("sym", SymmetrizedPolicy(model))):
            best = {v: float("inf") for v in VARIANTS}
            for _ in range(args.repeats):
                played = {}
                for variant, kwargs in VARIANTS.items():
                    t, played[variant] = timed(policy, cell, **kwargs)
                    best[variant] = min(best[variant], t)
                for variant in VARIANTS:
                    if not all(np.array_equal(a, b) for a, b in zip(played[variant], played["reference"])):
                        raise SystemExit(f"{path} {name}: {variant} played different episodes")
            ref = best["reference"]
            print(f"{path.split('/')[-1]:22s} {setting:9s} {name:6s} {ref:12.2f} {best['default']:10.2f} "
                  f"{ref / best['default']:10.2f}", flush=True)


if __name__ == "__main__":
    main()
