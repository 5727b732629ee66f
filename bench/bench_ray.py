"""The Ray path of ``evaluate.py`` against ``--n-jobs 2`` on the scale benchmark, in one process.

Part 1 (overhead): the shipped general policy on a subset of the scale benchmark's cells (by
default uniform and spiral users on 11 x 11 with 2 and 6 UAVs, 10 UDs each, and on 21 x 21
with 12 UAVs, 5 UDs; the baselines from the committed placements, as ``evaluate.py --scale``
takes them), run by :func:`sb3_mun.evaluation.loop.evaluate` with ``n_jobs=2`` (joblib
processes) and on a Ray cluster of two CPUs started in this process (``ray.init``),
alternately: the first run of each engine starts its workers (cold), the ``--repeats`` next
reuse them (warm; best and median). It checks that every run gives the same numbers, per UD, and prints the wall
times and the ratio Ray / processes.

Part 2 (``--split-cell``): one UD of the 51 x 51 / 64 cell with no cache, its parts timed in
this process: each baseline placement and the policy's rollout, and the cell's time on N
machines on paper.

Run: ``python bench/bench_ray.py`` (a few minutes on 2 cores; needs ``pip install ray``),
``python bench/bench_ray.py --split-cell`` (about a minute more).
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def overhead(families, n_uds_small: int, n_uds_large: int, repeats: int) -> None:
    import ray

    from sb3_mun.evaluation.benchmarks.scale import scale_cells, scale_restarts
    from sb3_mun.evaluation.loading import load_models
    from sb3_mun.evaluation.loop import evaluate
    from sb3_mun.placements.cache import BaselineCache

    models = load_models([ROOT / "models" / "general"])
    cells = scale_cells(families=families, grids=((10, (2, 6)), (20, (12,))),
                        n_uds={10: n_uds_small, 20: n_uds_large}, grid_families={})
    # idle workers kept (Ray's default kills them after 1 s): a warm run reuses them as loky
    # does; and at this process's niceness (Ray's default adds 15: on a machine shared with
    # other work its workers would then get a smaller share of the cores than loky's)
    ray.init(num_cpus=2, object_store_memory=100 * 1024 ** 2, include_dashboard=False,
             logging_level="WARNING", log_to_driver=False,
             _system_config={"idle_worker_killing_time_threshold_ms": 600_000, "worker_niceness": 0})
    print(f"{len(cells)} cells: {', '.join(c.column for c in cells)}", flush=True)
    times = {"processes": [], "ray": []}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for round_ in ["cold"] + ["warm"] * repeats:
            for kind, kwargs in (("processes", {"n_jobs": 2}), ("ray", {"ray_address": "auto"})):
                cache = BaselineCache(Path(tmp) / kind)  # the committed placements, nothing else
                t0 = time.perf_counter()
                results, _ = evaluate(models, cells, cache=cache, max_restarts=scale_restarts, **kwargs)
                times[kind].append(time.perf_counter() - t0)
                rows.append([(r["name"], c, v["per_ud"]) for r in results["rows"] for c, v in r["cells"].items()])
                work = sum(t["baselines_s"] + t["models_s"] for t in results["timings"]["cells"].values())
                print(f"  {round_} {kind:9s} {times[kind][-1]:6.1f} s, the cells' own work {work:6.1f} s "
                      f"(cache hits {cache.hits}, misses {cache.misses})", flush=True)
    ray.shutdown()
    assert all(r == rows[0] for r in rows[1:]), "the engines gave different numbers"
    print("same numbers per UD in every run")
    p, r = times["processes"][0], times["ray"][0]
    print(f"cold: processes {p:.1f} s, ray {r:.1f} s, ratio ray / processes {r / p:.3f}")
    p, r = min(times["processes"][1:]), min(times["ray"][1:])
    print(f"warm (best of {repeats}): processes {p:.1f} s, ray {r:.1f} s, ratio ray / processes {r / p:.3f}")
    p, r = statistics.median(times["processes"][1:]), statistics.median(times["ray"][1:])
    print(f"warm (median of {repeats}): processes {p:.1f} s, ray {r:.1f} s, ratio ray / processes {r / p:.3f}")


def split_cell(n_machines=(1, 4, 16)) -> None:
    import dataclasses

    from sb3_mun.evaluation.benchmarks.scale import scale_pool, scale_restarts
    from sb3_mun.evaluation.loading import load_model
    from sb3_mun.evaluation.rollout import rollout_many
    from sb3_mun.placements.cache import _baseline_specs

    model, cfg = load_model(ROOT / "models" / "general")
    cfg = dataclasses.replace(cfg, grid_cells=50, n_uavs=64)
    users = scale_pool("uniform", 50, 1, max_uavs=64)[0]
    specs = _baseline_specs(0, 5.0, scale_restarts(cfg), kmeans_start=True)
    parts = {}
    kmeans = None
    for name, (_, fn) in specs.items():
        t0 = time.perf_counter()
        entry = fn(users, cfg, kmeans) if name == "best known" else fn(users, cfg)
        parts[name] = time.perf_counter() - t0
        if name == "K-means":
            kmeans = entry["positions"]
    t0 = time.perf_counter()
    rollout_many(model, cfg, [users])
    parts["rollout (general)"] = time.perf_counter() - t0
    per_ud = sum(parts.values())
    print(f"one UD of uniform/51x51/64 ({len(users)} users):")
    for name, s in parts.items():
        print(f"  {name:18s} {s:7.1f} s")
    print(f"  {'one UD in all':18s} {per_ud:7.1f} s")
    n_uds = 25
    print(f"the cell ({n_uds} UDs) is one task of evaluate's runner: {n_uds * per_ud:.0f} s on one core, whatever "
          "the number of machines")
    for n in n_machines:
        print(f"  the benchmark's three 51 x 51 cells on {n} machine(s) of 2 cores: "
              f"{math.ceil(3 / (2 * n)) * n_uds * per_ud:.0f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--families", default="uniform,spiral")
    parser.add_argument("--n-uds-small", type=int, default=10, help="UDs per cell on 11 x 11")
    parser.add_argument("--n-uds-large", type=int, default=5, help="UDs per cell on 21 x 21")
    parser.add_argument("--repeats", type=int, default=3, help="warm runs of each engine, alternately")
    parser.add_argument("--split-cell", action="store_true", help="also time the parts of one 51 x 51 / 64 UD")
    args = parser.parse_args()
    overhead(args.families.split(","), args.n_uds_small, args.n_uds_large, args.repeats)
    if args.split_cell:
        split_cell()


if __name__ == "__main__":
    main()
