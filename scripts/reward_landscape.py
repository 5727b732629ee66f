"""How far does each reward lead UAVs that only climb it one move at a time?

A DQN policy that has learned little beyond the next step behaves like a myopic climber: each
UAV takes the one of its five moves (0 +y, 1 -y, 2 -x, 3 +x, 4 hover) that raises its reward
most, given the others' positions. Where that climb stops (no UAV wants to move) is a local
optimum of the reward landscape; how many users it serves tells how much the reward itself
guides the UAVs towards a good placement from the evaluation's random starts.

For each reward variant (reward weights ``alpha1..3``, overlap scale ``d_p``, heatmap
parameters ``coh_r_m``, ``broad_r``, ``heatmap_iters``) and each test UD this runs two
climbs from the evaluation's seeded random start (the start of the Table II protocol):

* ``own``: UAVs in turn take the move that maximises their *own* reward (independent
  learners' best response; the paper's reward is per UAV);
* ``team``: the move that maximises the *sum* of the UAVs' rewards;

and reports mean served users at the stopping points, next to K-means on the same UDs.
No training is involved: it is a cheap screen of reward and heatmap parameters, not a
substitute for training with them.

    python scripts/reward_landscape.py --setting setting1,setting3 --n-uds 25
    python scripts/reward_landscape.py --setting setting1,setting3 --n-uds 25 --out results/reward_landscape.csv

``--out`` writes the rows as CSV, the data of the ``reward_landscape`` table of
``docs/results.md`` (``python scripts/make_docs.py`` fills it).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import Dict, List, Sequence, Tuple

from sb3_mun.common.files import atomic_write_csv
from sb3_mun.config import MUNConfig
from sb3_mun.evaluation.benchmarks.reward_landscape import DEFAULT_VARIANTS, label, screen
from sb3_mun.placements.cache import BaselineCache, baseline_placements
from sb3_mun.uds import PAPER_POOL_SIZE, make_pool

ROOT = Path(__file__).resolve().parent.parent


def run(settings: Sequence[str], n_uds: int, variants: Sequence[Dict[str, float]],
        verbose: bool = True) -> Tuple[List[dict], List[str]]:
    """Screen every variant on every setting; rows for the CSV and the markdown table."""
    rows, lines = [], ["| setting | variant | own-reward climb | team-reward climb | K-means | best known |",
                       "|---|---|---|---|---|---|"]
    for s in settings:
        base_cfg = MUNConfig.preset(s)
        uds = make_pool(base_cfg, PAPER_POOL_SIZE, 0, "test")[:n_uds]
        base = baseline_placements(base_cfg, uds, BaselineCache(), names=("K-means", "best known"))
        km, bk = float(base["K-means"]["served"].mean()), float(base["best known"]["served"].mean())
        for v in variants:
            res = screen(dataclasses.replace(base_cfg, **v), uds)
            rows.append({"setting": s, "variant": label(v), "own": res["own"], "team": res["team"],
                         "kmeans": km, "best_known": bk, "n_uds": n_uds})
            lines.append(f"| {s} | {label(v)} | {res['own']:.2f} | {res['team']:.2f} | {km:.2f} | {bk:.2f} |")
            if verbose:
                print(lines[-1], flush=True)
    return rows, lines


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--setting", default="setting1,setting3")
    p.add_argument("--n-uds", type=int, default=25, help="test UDs per setting (first N of 75)")
    p.add_argument("--out", type=Path, default=None, help="write the rows to this CSV file")
    args = p.parse_args(argv)
    if not 1 <= args.n_uds <= PAPER_POOL_SIZE:
        p.error(f"--n-uds {args.n_uds}: must be in 1..{PAPER_POOL_SIZE}")
    settings = [s.strip() for s in args.setting.split(",")]
    for s in settings:
        try:
            MUNConfig.preset(s)
        except ValueError as exc:
            p.error(str(exc))
    t0 = time.time()
    rows, lines = run(settings, args.n_uds, DEFAULT_VARIANTS)
    footer = f"{args.n_uds} test UDs per setting, evaluation's random starts (seed 0), {time.time() - t0:.0f} s"
    print("\n".join(lines))
    print(footer)
    if args.out is not None:
        atomic_write_csv(args.out, rows)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
