"""Speed of the ray-traced radio-map channel.

1. The link's gain lookup: :func:`sb3_mun.core.channel.link` (coverage, gains, SINR, RBs of every
   user-UAV pair) under ``channel="radio_map"`` (Munich at 350 m, its 11 x 11-cell square) against
   the paper's formula channel and Al-Hourani's urban one on the same users and UAVs, repeats
   alternating in one process; prints each one's microseconds per call and its ratio to the
   paper's (target: the radio map at least as fast as Al-Hourani's, the formula channels' other
   branch, ratio >= 0.5 against the paper's hoisted arithmetic).
2. ``--solve`` (needs Sionna RT, ``pip install -e .[raytracing]``): one radio map of 121 UAV
   positions (11 x 11 intersections, 100 m apart) at 350 m over Munich's central 1 km², 10 m cells,
   10^6 rays per UAV, 3 bounces, timed (target: at most 30 s on two cores).

    python bench/bench_radio_map.py
    python bench/bench_radio_map.py --solve
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time

import numpy as np

from sb3_mun.core.channel import ChannelParams, link
from sb3_mun.core.records import pack
from sb3_mun.evaluation.benchmarks.cities import scene_cfg
from sb3_mun.uds import benchmark_pool


def time_link(users, uavs, cp, calls: int) -> float:
    """Microseconds per ``link`` call."""
    t0 = time.perf_counter()
    for _ in range(calls):
        link(users, uavs, cp)
    return 1e6 * (time.perf_counter() - t0) / calls


def lookup_rows(calls: int, repeats: int) -> dict:
    city = scene_cfg("munich", 350.0)
    users = np.ascontiguousarray(benchmark_pool("hotspots", 1, cfg=city, min_users=city.n_uavs)[0])
    rng = np.random.default_rng(0)
    uavs = rng.integers(0, city.grid_m, size=(city.n_uavs, 2)).astype(np.float64) * city.cell_m
    cfgs = {"paper": dataclasses.replace(city, channel="paper", radio_map=None),
            "al_hourani urban": dataclasses.replace(city, channel="al_hourani", channel_env="urban", radio_map=None),
            "radio_map munich": city}
    cps = {name: pack(ChannelParams.from_config(c)) for name, c in cfgs.items()}
    for cp in cps.values():  # compile / load the cache
        time_link(users, uavs, cp, 10)
    times = {name: [] for name in cps}
    for _ in range(repeats):
        for name, cp in cps.items():
            times[name].append(time_link(users, uavs, cp, calls))
    best = {name: min(v) for name, v in times.items()}
    print(f"link() on {len(users)} users x {len(uavs)} UAVs, best of {repeats} x {calls} calls:")
    for name, v in times.items():
        print(f"  {name:18s} {best[name]:7.2f} us (median {statistics.median(v):.2f}), "
              f"speed ratio to the paper's {best['paper'] / best[name]:.2f}")
    return best


def solve_munich(samples: int = 10**6) -> float:
    from sb3_mun.raytracing.tables import SOLVER, load_scene, solve_windows

    scene = load_scene("munich", 2000.0)
    t0 = time.perf_counter()
    _, _, solve_s = solve_windows(scene, (-500.0, -500.0), 10, 100.0, 350.0, 2000.0, half=21,
                                  solver=dict(SOLVER, samples_per_tx=samples))
    print(f"Munich, 121 UAVs at 350 m over the central 1 km^2, {samples:.0e} rays per UAV, 3 bounces: "
          f"full solve {solve_s:.1f} s, with the line-of-sight solve and the windows {time.perf_counter() - t0:.1f} s")
    return solve_s


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--solve", action="store_true", help="also time a Sionna RT solve (needs the extra)")
    args = ap.parse_args(argv)
    lookup_rows(args.calls, args.repeats)
    if args.solve:
        solve_munich()
    return 0


if __name__ == "__main__":
    sys.exit(main())
