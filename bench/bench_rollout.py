"""Evaluation rollouts: channels-last against the default layout, plain and ``+ sym``.

For each shipped model given (default ``models/setting1_hm`` on teS1 and
``models/setting3_hm`` on teS3) and each policy (plain greedy, :class:`SymmetrizedPolicy`),
one process times :func:`sb3_mun.rollout.rollout_many` on the 75 test UDs of the model's
setting with ``fast_layout=False`` (the reference: SB3's contiguous weights) and
``fast_layout=True`` (channels-last, the default), interleaved, and prints the best of
``--repeats`` times and the ratio. It first checks that both layouts play the same episodes.

Run: ``python bench/bench_rollout.py`` (about a minute; ``--threads 2`` as ``evaluate.py``
uses on 2 cores).
"""

from __future__ import annotations

import argparse
import time
from typing import List, Tuple

import torch

from sb3_mun.evaluation import load_model, make_cells
from sb3_mun.rollout import rollout_many
from sb3_mun.symmetry import SymmetrizedPolicy

DEFAULT_CASES = ["models/setting1_hm:setting1", "models/setting3_hm:setting3"]


def timed(policy, cell, fast_layout: bool) -> Tuple[float, List[int]]:
    t0 = time.perf_counter()
    episodes = rollout_many(policy, cell.cfg, list(cell.uds), fast_layout=fast_layout)
    return time.perf_counter() - t0, [e.final_served for e in episodes]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", nargs="+", default=DEFAULT_CASES, help="MODEL:SETTING pairs")
    parser.add_argument("--n-uds", type=int, default=75)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"torch threads: {torch.get_num_threads()}; {args.n_uds} test UDs per case; best of {args.repeats}")
    print(f"{'model':22s} {'setting':9s} {'policy':6s} {'contiguous s':>13s} {'channels-last s':>16s} {'ratio':>6s}")
    for case in args.cases:
        path, setting = case.rsplit(":", 1)
        model, _ = load_model(path)
        cell = make_cells([setting], ["test"], args.n_uds)[0]
        for name, policy in (("plain", model), ("sym", SymmetrizedPolicy(model))):
            ref, fast = [], []
            for _ in range(args.repeats):
                t_ref, served_ref = timed(policy, cell, False)
                t_fast, served_fast = timed(policy, cell, True)
                if served_ref != served_fast:
                    raise SystemExit(f"{path} {name}: the layouts played different episodes")
                ref.append(t_ref)
                fast.append(t_fast)
            print(f"{path.split('/')[-1]:22s} {setting:9s} {name:6s} {min(ref):13.2f} {min(fast):16.2f} "
                  f"{min(ref) / min(fast):6.2f}", flush=True)


if __name__ == "__main__":
    main()
