"""Speed of the placement baselines ``greedy_positions`` and ``best_known_search`` of
``sb3_mun.placements.baselines`` against the full-association reference of
``sb3_mun.placements.full_search``.

Sizes (users: 60 % in eight Gaussian clusters, 40 % uniform over the area): 11 x 11 with 6 UAVs
and 100 users (the paper's grid), 21 x 21 / 12 UAVs / 400 users, 31 x 31 / 24 / 900 and
51 x 51 / 64 / 2,500 (``MUNConfig(grid_cells=50, heatmap_n=501, n_uavs=64)``). The reference
runs where it finishes in reasonable time (``--ref-up-to``, default the 21 x 21 size); where it
runs, the results must be identical (positions and served users). Best known runs with
``budget_s=inf`` and ``max_restarts`` (default 20; ``--ref-restarts`` descents, default 3,
where the reference runs too) and the default first-descent cap. Prints seconds per UD and
the ratio reference / package. Targets at 51 x 51: greedy <= 10 s, best known <= 60 s.

Run: ``python bench/bench_baselines.py`` (about 2 minutes, one core).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from sb3_mun.config import MUNConfig  # noqa: E402
from sb3_mun.placements.baselines import best_known_search, greedy_positions  # noqa: E402
from sb3_mun.placements.full_search import (  # noqa: E402
    reference_best_known_search,
    reference_greedy_positions,
)

#: (grid cells, UAVs, users)
SIZES = ((10, 6, 100), (20, 12, 400), (30, 24, 900), (50, 64, 2500))
TARGETS_S = {50: (10.0, 60.0)}


def bench_users(cfg: MUNConfig, n_users: int, seed: int) -> np.ndarray:
    """60 % of the users in eight Gaussian clusters, the rest uniform over the area."""
    rng = np.random.default_rng(seed)
    side = cfg.side_m
    n_cl = n_users * 3 // 5
    centers = rng.uniform(0.1 * side, 0.9 * side, (8, 2))
    cl = np.clip(centers[rng.integers(0, 8, n_cl)] + rng.normal(0, 0.04 * side, (n_cl, 2)), 0, side)
    return np.concatenate([cl, rng.uniform(0, side, (n_users - n_cl, 2))])


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--uds", type=int, default=1, help="UDs per size")
    ap.add_argument("--max-restarts", type=int, default=20)
    ap.add_argument("--ref-restarts", type=int, default=3)
    ap.add_argument("--ref-up-to", type=int, default=20, help="largest grid_cells the reference runs on")
    ap.add_argument("--sizes", type=str, default="", help="grid cells to run, e.g. 10,50 (default all)")
    args = ap.parse_args(argv)
    try:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    except (AttributeError, OSError):
        pass
    wanted = {int(x) for x in args.sizes.split(",") if x} or {s[0] for s in SIZES}
    # compile / load the numba caches outside the timings
    warm_cfg = MUNConfig(grid_cells=4, n_uavs=2, heatmap_n=41)
    warm = bench_users(warm_cfg, 20, 0)
    greedy_positions(warm, warm_cfg), reference_greedy_positions(warm, warm_cfg)
    best_known_search(warm, warm_cfg, method="local", max_restarts=2)
    reference_best_known_search(warm, warm_cfg, method="local", max_restarts=2)
    print("bench_baselines: one core; seconds per UD (mean over UDs); ratio = reference / package")
    print(f"{'size':24} {'baseline':28} {'package':>10} {'reference':>10} {'ratio':>8} {'same':>5}")
    ok = True
    for grid_cells, n_uavs, n_users in SIZES:
        if grid_cells not in wanted:
            continue
        cfg = MUNConfig(grid_cells=grid_cells, heatmap_n=10 * grid_cells + 1, n_uavs=n_uavs)
        with_ref = grid_cells <= args.ref_up_to
        restarts = args.ref_restarts if with_ref and grid_cells > 10 else args.max_restarts
        label = f"{grid_cells + 1}x{grid_cells + 1}, {n_uavs} UAVs, {n_users} users"
        rows = {"greedy": [[], [], True], f"best known (restarts={restarts})": [[], [], True]}
        served = []
        for ud in range(args.uds):
            users = bench_users(cfg, n_users, ud)
            g, t = timed(lambda: greedy_positions(users, cfg))
            rows["greedy"][0].append(t)
            b, t = timed(lambda: best_known_search(users, cfg, budget_s=math.inf, max_restarts=restarts))
            rows[f"best known (restarts={restarts})"][0].append(t)
            served.append((b.served, b.restarts, b.optimal))
            if with_ref:
                g_ref, t = timed(lambda: reference_greedy_positions(users, cfg))
                rows["greedy"][1].append(t)
                rows["greedy"][2] &= bool(np.array_equal(g, g_ref))
                b_ref, t = timed(lambda: reference_best_known_search(users, cfg, budget_s=math.inf,
                                                                     max_restarts=restarts))
                rows[f"best known (restarts={restarts})"][1].append(t)
                rows[f"best known (restarts={restarts})"][2] &= bool(
                    np.array_equal(b.positions, b_ref["positions"]) and b.served == b_ref["served"])
        for name, (ours, ref, same) in rows.items():
            mean = float(np.mean(ours))
            ref_s = f"{np.mean(ref):10.3f}" if ref else f"{'-':>10}"
            ratio = f"{np.mean(ref) / mean:7.1f}x" if ref else f"{'-':>8}"
            same_s = str(same) if ref else "-"
            print(f"{label:24} {name:28} {mean:10.3f} {ref_s} {ratio} {same_s:>5}")
            ok &= same
        print(f"{'':24} best known: served, descents, optimal per UD: {served}")
        if grid_cells in TARGETS_S:
            tg, tb = TARGETS_S[grid_cells]
            mg = float(np.mean(rows["greedy"][0]))
            mb = float(np.mean(rows[f"best known (restarts={restarts})"][0]))
            print(f"{'':24} targets: greedy <= {tg:.0f} s: {'ok' if mg <= tg else 'MISS'}; "
                  f"best known <= {tb:.0f} s: {'ok' if mb <= tb else 'MISS'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
