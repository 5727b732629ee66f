"""Does the reward point at the best placement? Served users of reward-maximising placements.

A DQN policy can at best learn to reach the placement its reward ranks highest. For each test
UD, start from the best-known placement and from K-means' and climb the *team reward* (the
sum over UAVs of the paper's four-part reward, the quantity a shared policy maximises)
by single-UAV relocations to any intersection until no move improves it; report the served
users of the better of the two local maxima, next to K-means and best known, for several
overlap-penalty scales ``d_p`` and both reward modes.

If the reward-maximising placement serves fewer users than K-means, no amount of training
on that reward beats K-means from these starts.

    python scripts/reward_alignment.py --setting setting3 --n-uds 25
    python scripts/reward_alignment.py --setting setting1,setting3 --n-uds 25 --out results/reward_alignment.csv

``--out`` writes the rows as CSV, the data of ``docs/reward_alignment.md``'s generated table
(``python scripts/make_docs.py`` fills it).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import Dict, List, Tuple

import numpy as np

from sb3_mun.common.files import atomic_write_csv
from sb3_mun.config import MUNConfig
from sb3_mun.envs.mun_env import MUNParallelEnv
from sb3_mun.placements.cache import BaselineCache, baseline_placements
from sb3_mun.uds import PAPER_POOL_SIZE, make_pool

ROOT = Path(__file__).resolve().parent.parent


def team_reward(env: MUNParallelEnv, positions: np.ndarray) -> Tuple[float, int]:
    """Team reward and served users of ``positions`` on the env's current UD."""
    rewards, served = env.score_placement(np.asarray(positions, dtype=np.int64))
    return float(np.sum(rewards)), served


def climb(env: MUNParallelEnv, start: np.ndarray) -> Tuple[float, int, np.ndarray]:
    """Best-improvement single-UAV relocation ascent of the team reward from ``start``."""
    m = env.cfg.grid_m
    cells = [(x, y) for x in range(m) for y in range(m)]
    pos = np.array(start, dtype=np.int64)
    best, served = team_reward(env, pos)
    while True:
        move = None
        for i in range(len(pos)):
            for c in cells:
                cand = pos.copy()
                cand[i] = c
                r, s = team_reward(env, cand)
                if r > best + 1e-9:
                    best, served, move = r, s, cand
        if move is None:
            return best, served, pos
        pos = move


def alignment(cfg: MUNConfig, uds: np.ndarray, starts: Dict[str, np.ndarray]) -> Dict[str, float]:
    """Mean served users of the reward-maximising placements, and how often the reward ranks
    best known above K-means."""
    env = MUNParallelEnv(cfg)
    served, ranks = [], []
    for k, users in enumerate(uds):
        env.reset(seed=k, options={"users": users, "uav_positions": starts["best known"][k]})
        r_best, _ = team_reward(env, starts["best known"][k])
        r_km, _ = team_reward(env, starts["K-means"][k])
        ranks.append(r_best >= r_km)
        tops = [climb(env, starts[name][k]) for name in ("best known", "K-means")]
        served.append(max(tops, key=lambda t: t[0])[1])
    return {"served": float(np.mean(served)), "best_known_ranked_above_kmeans": float(np.mean(ranks))}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--setting", default="setting1,setting3")
    p.add_argument("--n-uds", type=int, default=25, help="test UDs per setting (first N of 75)")
    p.add_argument("--d-p", default="3,1,0.3,0", help="overlap penalty scales, comma separated")
    p.add_argument("--out", type=Path, default=None, help="write the rows to this CSV file")
    args = p.parse_args(argv)
    if not 1 <= args.n_uds <= PAPER_POOL_SIZE:
        p.error(f"--n-uds {args.n_uds}: must be in 1..{PAPER_POOL_SIZE}")
    t0 = time.time()
    csv_rows: List[Dict[str, object]] = []
    rows: List[str] = ["| setting | reward | d_p | reward-max placement served | best known ranked >= K-means "
                       "| K-means | best known |", "|---|---|---|---|---|---|---|"]
    for s in args.setting.split(","):
        base_cfg = MUNConfig.preset(s.strip())
        uds = make_pool(base_cfg, PAPER_POOL_SIZE, 0, "test")[:args.n_uds]
        base = baseline_placements(base_cfg, uds, BaselineCache(), names=("K-means", "best known"))
        starts = {n: base[n]["positions"] for n in ("K-means", "best known")}
        km, bk = base["K-means"]["served"].mean(), base["best known"]["served"].mean()
        variants = [("heatmap", float(d)) for d in args.d_p.split(",")] + [("non_hm", None)]
        for mode, d_p in variants:
            cfg = dataclasses.replace(base_cfg, reward_mode=mode,
                                      **({} if d_p is None else {"d_p": d_p}))
            a = alignment(cfg, uds, starts)
            csv_rows.append({"setting": s.strip(), "reward_mode": mode, "d_p": "" if d_p is None else d_p,
                             "served": round(a["served"], 3),
                             "best_known_ranked_above_kmeans": round(a["best_known_ranked_above_kmeans"], 4),
                             "kmeans": round(float(km), 3), "best_known": round(float(bk), 3), "n_uds": args.n_uds})
            rows.append(f"| {s} | {'w/ HM' if mode == 'heatmap' else 'non-HM'} | "
                        f"{'-' if d_p is None else d_p} | {a['served']:.2f} | "
                        f"{100 * a['best_known_ranked_above_kmeans']:.0f} % | {km:.2f} | {bk:.2f} |")
            print(rows[-1], flush=True)
    print("\n".join(rows))
    print(f"{args.n_uds} test UDs per setting, {time.time() - t0:.0f} s")
    if args.out is not None:
        atomic_write_csv(args.out, csv_rows)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
