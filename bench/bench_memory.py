"""Rollouts with glibc's default allocator thresholds against :func:`sb3_mun.common.memory.retain_freed_memory`.

One process rolls the shipped general policy (plain, and ``+ sym``: eight copies of every
state in one batch) out on one UD-benchmark cell: after one untimed warm-up, ``--repeats``
times under glibc's own adaptive thresholds (``reference``), then, once
:func:`~sb3_mun.common.memory.retain_freed_memory` has set them (it cannot be undone in a
process), ``--repeats`` times again (``retained``). It checks that both play the same episodes
and prints the best CPU time of each, the page faults of that run and the ratio.

Run: ``python bench/bench_memory.py`` (about two minutes).
"""

from __future__ import annotations

import argparse
import resource
import time
from typing import List, Tuple

import numpy as np
import torch

from sb3_mun.common.memory import retain_freed_memory
from sb3_mun.evaluation.cells import model_cell_cfg
from sb3_mun.evaluation.loading import load_model
from sb3_mun.evaluation.rollout import rollout_many
from sb3_mun.evaluation.benchmarks.ud import benchmark_cells
from sb3_mun.policies.symmetry import SymmetrizedPolicy

def timed(policy, cfg, uds) -> Tuple[float, int, List[np.ndarray]]:
    faults0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    t0 = time.process_time()
    episodes = rollout_many(policy, cfg, uds)
    cpu = time.process_time() - t0
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults0
    return cpu, faults, [np.concatenate([e.positions.ravel(), e.served_total]) for e in episodes]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", default="models/general")
    parser.add_argument("--cell", default="ring:6", help="FAMILY:UAVS of the UD benchmark")
    parser.add_argument("--n-uds", type=int, default=40)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(1)
    family, n_uavs = args.cell.split(":")
    model, train_cfg = load_model(args.model)
    cell = benchmark_cells([family], [int(n_uavs)], args.n_uds)[0]
    cfg = model_cell_cfg(train_cfg, cell.cfg)
    uds = list(cell.uds)
    print(f"{args.model} on {cell.column}, {args.n_uds} UDs, one torch thread; best CPU time of {args.repeats}")
    print(f"{'policy':6s} {'reference s':>12s} {'faults':>10s} {'retained s':>11s} {'faults':>10s} {'ratio':>6s}")
    policies = (("plain", model), ("sym", SymmetrizedPolicy(model)))
    for _, policy in policies:
        timed(policy, cfg, uds)  # warm-up: compilation, inference copies
    best = {}
    for variant in ("reference", "retained"):
        if variant == "retained":
            retain_freed_memory()
        for name, policy in policies:
            runs = [timed(policy, cfg, uds) for _ in range(args.repeats)]
            best[variant, name] = min(runs, key=lambda r: r[0])
    for name, _ in policies:
        (ref, ref_f, ref_eps), (ret, ret_f, ret_eps) = best["reference", name], best["retained", name]
        if not all(np.array_equal(a, b) for a, b in zip(ref_eps, ret_eps)):
            raise SystemExit(f"{name}: the thresholds changed the episodes")
        print(f"{name:6s} {ref:12.2f} {ref_f:10d} {ret:11.2f} {ret_f:10d} {ref / ret:6.2f}", flush=True)


if __name__ == "__main__":
    main()
