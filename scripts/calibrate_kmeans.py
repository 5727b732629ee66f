"""Calibration of the hot-spot shape against the paper's K-means row.

For each preset (setting1/2/3) and each ``rb_model`` (``full_load``, ``random``): the mean
served users (with a 95 % confidence interval over the UDs, Student t) of the K-means
baseline -- ``sb3_mun.placements.baselines.kmeans_positions(users, cfg, seed=0, n_init=10)``, i.e.
k = n_uavs centroids snapped to the nearest intersection, scored with
``sb3_mun.core.association.served_count`` -- over the train pool
``make_pool(cfg, 75, seed=0, split="train")``, printed beside the paper's K-means numbers
(setting1 48.53, setting2 48.80, setting3 86.49; the target is to land within +-3).

In ``random`` mode the RB order is drawn from ``np.random.default_rng(0)``, one generator
per (setting, hot-spot shape) run, shared by the UDs in pool order; ``--rb-draws K``
averages K draws per UD from that generator.

``--std`` / ``--sep`` override ``hotspot_std_m`` / ``hotspot_min_sep_m`` (each accepts several
values: the grid of all combinations is run, for a sweep). The pools' random streams do not
depend on these two fields, so a sweep compares shapes on common random numbers.

Run: ``python scripts/calibrate_kmeans.py`` (about 30 s); e.g.
``python scripts/calibrate_kmeans.py --settings setting3 --std 30 40 60 --json out.json``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import itertools  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from sb3_mun.config import MUNConfig  # noqa: E402
from sb3_mun.core.association import served_count  # noqa: E402
from sb3_mun.core.geometry import grid_to_xy  # noqa: E402
from sb3_mun.placements.baselines import kmeans_positions  # noqa: E402
from sb3_mun.uds import make_pool  # noqa: E402

PAPER_KMEANS = {"setting1": 48.53, "setting2": 48.80, "setting3": 86.49}
TOLERANCE = 3.0


def t_quantile_975(dof: int) -> float:
    try:
        from scipy.stats import t

        return float(t.ppf(0.975, dof))
    except ImportError:  # pragma: no cover - scipy ships with scikit-learn
        return 1.96


def mean_ci(values):
    v = np.asarray(values, dtype=np.float64)
    mean = float(v.mean())
    if v.size < 2:
        return mean, float("nan")
    half = t_quantile_975(v.size - 1) * float(v.std(ddof=1)) / math.sqrt(v.size)
    return mean, half


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--settings", nargs="+", default=["setting1", "setting2", "setting3"],
                    choices=sorted(PAPER_KMEANS))
    ap.add_argument("--rb-models", nargs="+", default=["full_load", "random"],
                    choices=["full_load", "random"])
    ap.add_argument("--n-uds", type=int, default=75, help="UDs in the train pool")
    ap.add_argument("--pool-seed", type=int, default=0)
    ap.add_argument("--std", type=float, nargs="+", default=None,
                    help="hotspot_std_m value(s) (m); default: the preset's")
    ap.add_argument("--sep", type=float, nargs="+", default=None,
                    help="hotspot_min_sep_m value(s) (m); default: the preset's")
    ap.add_argument("--n-init", type=int, default=10, help="KMeans restarts")
    ap.add_argument("--kmeans-seed", type=int, default=0)
    ap.add_argument("--rb-draws", type=int, default=1, help="random-mode draws per UD")
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = ap.parse_args(argv)

    rows = []
    t_start = time.perf_counter()
    for name in args.settings:
        base = MUNConfig.preset(name)
        stds = args.std if args.std else [base.hotspot_std_m]
        seps = args.sep if args.sep else [base.hotspot_min_sep_m]
        for std, sep in itertools.product(stds, seps):
            try:
                cfg = MUNConfig.preset(name, hotspot_std_m=float(std), hotspot_min_sep_m=float(sep))
                pool = make_pool(cfg, args.n_uds, seed=args.pool_seed, split="train")
            except ValueError as exc:
                print(f"{name} std={std} sep={sep}: skipped ({exc})")
                continue
            placements = [grid_to_xy(kmeans_positions(u, cfg, seed=args.kmeans_seed, n_init=args.n_init), cfg)
                          for u in pool]
            for mode in args.rb_models:
                mcfg = MUNConfig.preset(name, hotspot_std_m=float(std), hotspot_min_sep_m=float(sep),
                                        rb_model=mode)
                if mode == "random":
                    rng = np.random.default_rng(0)
                    served = [np.mean([served_count(u, p, mcfg, rng) for _ in range(args.rb_draws)])
                              for u, p in zip(pool, placements)]
                else:
                    served = [served_count(u, p, mcfg) for u, p in zip(pool, placements)]
                mean, half = mean_ci(served)
                paper = PAPER_KMEANS[name]
                rows.append(dict(setting=name, rb_model=mode, hotspot_std_m=float(std),
                                 hotspot_min_sep_m=float(sep), n_uds=len(pool), n_users=cfg.n_users,
                                 mean=mean, ci95=half, min=float(np.min(served)), max=float(np.max(served)),
                                 paper=paper, diff=mean - paper, within=abs(mean - paper) <= TOLERANCE))

    print(f"K-means baseline (n_init={args.n_init}, seed={args.kmeans_seed}), served users over "
          f"{args.n_uds} train UDs (pool seed {args.pool_seed}); 95% CI Student t; "
          f"[{time.perf_counter() - t_start:.1f} s]")
    hdr = (f"{'setting':9} {'rb_model':9} {'std_m':>6} {'sep_m':>6} {'mean':>7} {'95% CI':>8} "
           f"{'min':>4} {'max':>4} {'paper':>6} {'diff':>6}  within +-{TOLERANCE:g}")
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        print(f"{r['setting']:9} {r['rb_model']:9} {r['hotspot_std_m']:6.0f} {r['hotspot_min_sep_m']:6.0f} "
              f"{r['mean']:7.2f} {'+-' + format(r['ci95'], '.2f'):>8} {r['min']:4.0f} {r['max']:4.0f} "
              f"{r['paper']:6.2f} {r['diff']:+6.2f}  {'yes' if r['within'] else 'NO'}")
    if args.json is not None:
        args.json.write_text(json.dumps({"args": {k: (str(v) if isinstance(v, Path) else v)
                                                  for k, v in vars(args).items()}, "results": rows},
                                        indent=2))
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
