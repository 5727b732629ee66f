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

import numpy as np

from sb3_mun.common.files import atomic_write_csv
from sb3_mun.config import MUNConfig
from sb3_mun.core.geometry import apply_moves
from sb3_mun.envs.mun_env import MUNParallelEnv
from sb3_mun.evaluation.rollout import start_positions_for
from sb3_mun.placements.cache import BaselineCache, baseline_placements
from sb3_mun.uds.families import PAPER_POOL_SIZE, make_pool

ROOT = Path(__file__).resolve().parent.parent

#: the screened variants: MUNConfig field overrides (the first is the default reward)
DEFAULT_VARIANTS: List[Dict[str, float]] = (
    [{}]
    + [{"alpha3": a} for a in (2.0, 3.0, 5.0, 10.0)]
    + [{"d_p": 1.0}, {"alpha3": 5.0, "d_p": 1.0}]
    + [{"alpha3": 5.0, **hm} for hm in ({"broad_r": 2}, {"broad_r": 10}, {"heatmap_iters": 1},
                                        {"heatmap_iters": 10}, {"coh_r_m": 50.0}, {"coh_r_m": 200.0})]
    + [{"reward_mode": "non_hm"}]
)


def climb(env: MUNParallelEnv, start: np.ndarray, team: bool, max_rounds: int = 200) -> int:
    """Served users where one-move climbing of the own (or team) reward stops.

    :param env: an env reset on the UD
    :param start: ``(I, 2)`` start grid indices
    :param team: climb the sum of rewards (else each UAV its own)
    :param max_rounds: rounds of one turn per UAV
    """
    n, m = env.cfg.n_uavs, env.cfg.grid_m
    pos = np.array(start, dtype=np.int64)
    for _ in range(max_rounds):
        moved = False
        for i in range(n):
            best_value, best_pos = None, pos
            for a in range(5):
                acts = np.full(n, 4, dtype=np.int64)
                acts[i] = a
                cand = apply_moves(pos, acts, m)
                rewards, _ = env.score_placement(cand)
                value = rewards.sum() if team else rewards[i]
                if best_value is None or value > best_value + 1e-9:
                    best_value, best_pos = value, cand
            if not np.array_equal(best_pos, pos):
                pos, moved = best_pos, True
        if not moved:
            break
    return env.score_placement(pos)[1]


def screen(cfg: MUNConfig, uds: np.ndarray, seed: int = 0) -> Dict[str, float]:
    """Mean served users at the stopping points of the own and team climbs.

    :param cfg: the scenario with the reward variant
    :param uds: test UDs
    :param seed: seed of the random starts (the evaluation's, :func:`start_positions_for`)
    """
    env = MUNParallelEnv(cfg)
    own, team = [], []
    for k, users in enumerate(uds):
        start = start_positions_for(cfg, seed, k)
        env.reset(seed=seed + k, options={"users": users, "uav_positions": start})
        own.append(climb(env, start, team=False))
        team.append(climb(env, start, team=True))
    return {"own": float(np.mean(own)), "team": float(np.mean(team))}


def label(variant: Dict[str, float]) -> str:
    """``alpha3=5, d_p=1`` style label (``default`` for no override)."""
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in variant.items()) or "default"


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
