"""Place the baselines on every cell of ``evaluate.py``'s default call and commit them.

Writes ``results/baseline_placements/<cell>.npz`` (:mod:`sb3_mun.placements.committed`) for
Table II's six cells and the UD benchmark's 50 (or, with ``--scale``, the scale benchmark's):
K-means, greedy, best known (complete searches: no time budget) and random on each UD, with
the parameters ``evaluate.py`` uses (seed 0, 20 restarts; on the scale benchmark's large fleets
one descent, :func:`sb3_mun.evaluation.benchmarks.scale.scale_restarts`). ``evaluate.py`` then
reads them instead of placing the baselines again.

    python scripts/baseline_placements.py                   # every cell (the disk cache helps)
    python scripts/baseline_placements.py --no-cache        # recompute everything (~25 min, 2 cores)
    python scripts/baseline_placements.py --cells ring_6,table2_teS3
    python scripts/baseline_placements.py --check 2         # recompute 2 UDs per cell, compare
    python scripts/baseline_placements.py --scale --cells _51_   # the scale benchmark's 51 x 51 cells
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import List, Optional

import numpy as np

from sb3_mun.evaluation.benchmarks.scale import default_scale_cells, scale_restarts
from sb3_mun.evaluation.benchmarks.ud import default_cells
from sb3_mun.placements.cache import BASELINES, BaselineCache, baseline_cache_names, baseline_placements
from sb3_mun.placements.committed import COMMITTED_DIR, CommittedPlacements, write_cell

#: the parameters of evaluate.py's baselines
SEED, MAX_RESTARTS = 0, 20


def main(argv: Optional[List[str]] = None) -> int:
    """Run the script; returns the exit code (1: ``--check`` found a difference).

    :param argv: the arguments (default: ``sys.argv[1:]``)
    """
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=COMMITTED_DIR, help="folder of the .npz files")
    p.add_argument("--cells", default=None,
                   help="only the cells whose file stem contains one of these, comma separated")
    p.add_argument("--no-cache", action="store_true",
                   help="place every baseline anew (default: reuse the disk cache, $SB3_MUN_CACHE)")
    p.add_argument("--check", type=int, default=0, metavar="N",
                   help="write nothing: recompute the first N UDs of each cell without any cache and "
                        "compare them with the committed files")
    p.add_argument("--scale", action="store_true", help="the scale benchmark's cells (evaluate.py --scale)")
    args = p.parse_args(argv)
    cells = default_scale_cells() if args.scale else default_cells()
    if args.cells:
        wanted = [w for w in args.cells.split(",") if w]
        cells = [(stem, c) for stem, c in cells if any(w in stem for w in wanted)]
    committed = CommittedPlacements(args.out)
    # never read the committed files being written; an empty cache when --no-cache
    cache = None if (args.no_cache or args.check) else BaselineCache(committed_dir=None)
    t0 = time.perf_counter()
    bad = 0
    for stem, cell in cells:
        t = time.perf_counter()
        uds = cell.uds[:args.check] if args.check else cell.uds
        restarts = scale_restarts(cell.cfg) if args.scale else MAX_RESTARTS
        names = baseline_cache_names(BASELINES, SEED, restarts)
        base = baseline_placements(cell.cfg, uds, cache, BASELINES, SEED, budget_s=float("inf"),
                                   max_restarts=restarts)
        keys = [BaselineCache.key(u, cell.cfg) for u in uds]
        if args.check:
            for i, key in enumerate(keys):
                for row in BASELINES:
                    entry = committed.get(key, names[row])
                    new = base[row]["entries"][i]
                    if entry is None or entry["served"] != new["served"] or \
                            not np.array_equal(entry["positions"], new["positions"]):
                        bad += 1
                        print(f"{stem} UD {i} {row}: committed {entry and entry['served']}, "
                              f"recomputed {new['served']}", flush=True)
        else:
            write_cell(args.out / f"{stem}.npz", keys, [names[r] for r in BASELINES], BASELINES,
                       {r: base[r]["entries"] for r in BASELINES})
        print(f"{stem}: {len(uds)} UDs, {time.perf_counter() - t:.1f} s", flush=True)
    verb = "checked" if args.check else f"wrote into {args.out}"
    print(f"{verb} {len(cells)} cells in {time.perf_counter() - t0:.1f} s"
          + (f"; {bad} differences" if args.check else ""))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
