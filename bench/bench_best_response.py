"""Cost of best response per UAV per move, at every size of the scale benchmark.

One refinement move of the fleet is one best-response sweep
(:class:`sb3_mun.placements.best_response.BestResponseRefiner`): every UAV in turn scores its
candidate intersections and takes the best. For each (grid, fleet) of
:data:`sb3_mun.evaluation.benchmarks.scale.SCALE_GRIDS` the script draws a scale-benchmark UD
(hot spots), places the fleet where it refines (the greedy placement, every UAV then shifted by
one random move, so sweeps move UAVs), and prints the best of ``--repeats`` milliseconds per UAV
decision (a sweep's time over the fleet size) for each reach, with its ratio to the paper's grid
with 2 UAVs timed in the same process; and, up to 21 x 21, the same sweep scored by full
associations (``incremental=False``, the same moves) and its ratio to the component-local one.
``setup`` is the per-UD preparation (coverage lists of every intersection), once per UD, or once
per move when users move.

``--heard`` scores by what each UAV hears of (``range_cells``, the shipped controller's scoring;
the sweep's report of the network's served users, which a decision does not need, is left out),
``--shortlist N`` with it scores only the four neighbours and ``N`` farther candidates, and
``--rotate N`` ``N`` more farther ones per sweep.

Run: ``python bench/bench_best_response.py`` (``--reach 1 3``, ``--repeats 5``); the shipped
controller's refinement: ``python bench/bench_best_response.py --heard --reach 1 6 --shortlist 4
--rotate 16``.
"""

from __future__ import annotations

import argparse
import time
from typing import Callable, List

import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.core.geometry import MOVES
from sb3_mun.evaluation.benchmarks.scale import SCALE_GRIDS, scale_pool
from sb3_mun.placements.baselines import greedy_positions
from sb3_mun.placements.best_response import BestResponseRefiner, hearing_range

#: largest grid (intersections per side) on which the full-association sweep is timed too
MAX_FULL_GRID_M = 21


def best_of(fn: Callable[[], object], repeats: int, inner: int = 1) -> float:
    """Best-of-``repeats`` seconds per call of ``fn`` (after one warm-up call)."""
    fn()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        best = min(best, (time.perf_counter() - t0) / inner)
    return best


def shaken(positions: np.ndarray, grid_m: int, rng: np.random.Generator) -> np.ndarray:
    """Every UAV moved by one random move that keeps it inside the area and off the others."""
    out = positions.copy()
    for i in range(len(out)):
        for a in rng.permutation(4):
            p = out[i] + MOVES[a]
            if 0 <= p.min() and p.max() < grid_m and not any((p == q).all() for q in out):
                out[i] = p
                break
    return out


def main(argv: List[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--reach", type=int, nargs="+", default=[1, 3], help="reaches to time (cells)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--heard", action="store_true", help="score by what each UAV hears of (range_cells)")
    parser.add_argument("--shortlist", type=int, default=None,
                        help="with --heard: far candidates scored (models/general/controller.yaml: 4)")
    parser.add_argument("--rotate", type=int, default=0,
                        help="with --shortlist: more far candidates scored per sweep, in turn (controller.yaml: rotate)")
    args = parser.parse_args(argv)
    if any(r < 1 for r in args.reach) or args.repeats < 1:
        parser.error("--reach values and --repeats must be >= 1")
    if args.shortlist is not None and (args.shortlist < 0 or not args.heard):
        parser.error("--shortlist takes an int >= 0, with --heard")
    if args.rotate < 0 or (args.rotate and args.shortlist is None):
        parser.error("--rotate takes an int >= 0, with --shortlist")
    scenarios = list(dict.fromkeys((g, k) for g, fleets in SCALE_GRIDS for k in (fleets[0], fleets[-1])))
    rows = []
    for g, k in scenarios:
        cfg = MUNConfig(grid_cells=g, n_uavs=k)
        users = scale_pool("hotspots", g, 1, max_uavs=k)[0]
        start = shaken(greedy_positions(users, cfg), cfg.grid_m, np.random.default_rng(0))
        t_setup = best_of(lambda: BestResponseRefiner(users, cfg), args.repeats)
        per_reach, full = [], None
        for r in args.reach:
            shortlist = args.shortlist if args.heard and r > 1 else None
            refiner = BestResponseRefiner(users, cfg, reach=r, range_cells=hearing_range(cfg, r) if args.heard else None,
                                          shortlist=shortlist, rotate=args.rotate if shortlist is not None else 0)
            per_reach.append(best_of(lambda: refiner.sweep(start, score=not args.heard), args.repeats) / k)
            if r == 1 and cfg.grid_m <= MAX_FULL_GRID_M and not args.heard:
                slow = BestResponseRefiner(users, cfg, reach=r, incremental=False)
                assert np.array_equal(slow.sweep(start)[0], refiner.sweep(start)[0])
                full = best_of(lambda: slow.sweep(start), args.repeats) / k
        rows.append((f"{cfg.grid_m}x{cfg.grid_m}/{k}", len(users), t_setup, per_reach, full))
    ref = rows[0][3]
    head = f"{'grid/UAVs':14s}{'users':>7s}{'setup (ms)':>12s}"
    for r in args.reach:
        head += f"{f'reach {r} (ms/UAV)':>20s}{'ratio':>8s}"
    scoring = "what each UAV hears of" if args.heard else "the whole network's served users"
    if args.shortlist is not None:
        scoring += f", {args.shortlist} far candidates shortlisted (reach > 1)"
    if args.rotate:
        scoring += f" and {args.rotate} more in turn"
    print(f"best response, one core, scored by {scoring}: milliseconds per UAV decision (a sweep / UAVs)")
    print(head + f"{'full assoc. / local':>21s}")
    for label, n_users, t_setup, per_reach, full in rows:
        line = f"{label:14s}{n_users:7d}{1e3 * t_setup:12.2f}"
        for t, t_ref in zip(per_reach, ref):
            line += f"{1e3 * t:20.3f}{t / t_ref:8.2f}"
        line += f"{full / per_reach[0]:21.2f}" if full is not None else f"{'-':>21s}"
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
