"""One move of the dynamic env on a 5 km area: 2,500 users on 51 x 51 intersections, 64 UAVs.

In one process, for ``--moves`` moves of random-waypoint users (pedestrians) and the shipped
window state: the whole ``mun_dynamic_v0`` step (users move, the heatmap is recomputed,
association, rewards and the 64 windows), and its parts: the mobility step, the per-move
density map (:func:`sb3_mun.core.heatmap.density_map_per_move`) against the summed-area-table
version ``density_map`` that ``mun_v0`` computes once per UD (checked equal), and the fused
association and observation kernel. Prints the median of each (ms) and the ratio of the two
heatmaps.

Run: ``python bench/bench_dynamic_step.py`` (about 30 s, one core).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from sb3_mun.config import MUNConfig  # noqa: E402
from sb3_mun.core.heatmap import density_map, density_map_per_move  # noqa: E402
from sb3_mun.envs import mun_dynamic_v0  # noqa: E402


def median_ms(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--users", type=int, default=2500)
    parser.add_argument("--grid-cells", type=int, default=50)
    parser.add_argument("--uavs", type=int, default=64)
    parser.add_argument("--moves", type=int, default=40)
    args = parser.parse_args()
    cfg = MUNConfig(grid_cells=args.grid_cells, n_uavs=args.uavs, observation="local")
    users = np.random.default_rng(0).uniform(0, cfg.side_m, (args.users, 2))
    env = mun_dynamic_v0.parallel_env(cfg=cfg, mobility="random_waypoint", horizon=10 * args.moves + 10)
    env.reset(seed=0, options={"users": users})
    hover = {a: 4 for a in env.agents}
    env.step(hover)  # compile / load caches
    step_ms = median_ms(lambda: env.step(hover), args.moves)
    now = env.users_xy
    assert np.allclose(density_map_per_move(now, cfg), density_map(now, cfg), rtol=1e-10, atol=1e-12)
    per_move = median_ms(lambda: density_map_per_move(now, cfg), args.moves)
    reference = median_ms(lambda: density_map(now, cfg), max(5, args.moves // 4))
    mobility = median_ms(lambda: env.mobility.step(env.move_s), args.moves)
    kernel = median_ms(env._evaluate, args.moves)
    print(f"{args.users} users, {cfg.grid_m} x {cfg.grid_m} intersections ({cfg.heatmap_n} x {cfg.heatmap_n} "
          f"heatmap pixels), {args.uavs} UAVs; median of {args.moves} moves, one core")
    print(f"  mun_dynamic_v0 step          {step_ms:8.2f} ms")
    print(f"  mobility step                {mobility:8.2f} ms")
    print(f"  per-move density map         {per_move:8.2f} ms")
    print(f"  density_map (reference)      {reference:8.2f} ms   ratio {reference / per_move:.1f}x")
    print(f"  association + windows        {kernel:8.2f} ms")


if __name__ == "__main__":
    main()
