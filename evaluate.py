#!/usr/bin/env python
"""Evaluate MA-CDQL models against K-means, greedy, best-known and random placements.

    python evaluate.py                                   # the shipped models in models/
    python evaluate.py --model runs/setting1_hm_0/best_model.zip
    python evaluate.py --model A.zip --model B.zip --setting setting1 --pool test --n-uds 25
    python evaluate.py --model A.zip --ud ring --n-uavs 4 --kmeans-start

Prints the paper's Table II layout (rows K-means / models / "<model> + sym" (the model's
Q-values averaged over the area's 8 rotations/reflections; --no-symmetrize drops them) /
greedy / best known / random,
columns trS1 trS2 trS3 teS1 teS2 teS3; mean ± 95 % CI over UDs, % of best known, W/T/L
against K-means) and writes results.json, results.csv and the figures into --out.
See sb3_mun.evaluation for the protocol.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import List, Optional

ROOT = Path(__file__).resolve().parent


def _csv_list(text: str) -> List[str]:
    return [s.strip() for s in text.split(",") if s.strip()]


def build_parser() -> argparse.ArgumentParser:
    from sb3_mun.config import UD_FAMILIES

    p = argparse.ArgumentParser(description="Evaluate MA-CDQL models against placement baselines "
                                            "(the paper's Table II).",
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--model", action="append", default=None, metavar="PATH",
                   help="model .zip or run folder (repeatable); default: models/*/best_model.zip "
                        "(else final_model.zip)")
    p.add_argument("--setting", default="setting1,setting2,setting3",
                   help="presets, comma separated")
    p.add_argument("--pool", default="train,test",
                   help="pools, comma separated: train, test, val (the validation pool that "
                        "training uses to pick best_model.zip)")
    p.add_argument("--ud", default=None, choices=[f for f in UD_FAMILIES],
                   help="user-distribution family instead of the presets' hot spots")
    p.add_argument("--n-uavs", type=int, default=None,
                   help="UAV count instead of the presets' (the shared policy takes any count)")
    p.add_argument("--kmeans-start", action="store_true",
                   help="also start each model from the K-means placement (rows 'K-means + <model>')")
    p.add_argument("--no-symmetrize", action="store_true",
                   help="leave out the '<model> + sym' rows (greedy actions of the Q-values averaged "
                        "over the area's 8 rotations/reflections)")
    p.add_argument("--out", default=None,
                   help="output folder (default: <run folder of the first model>/evaluation)")
    p.add_argument("--n-uds", type=int, default=75, help="UDs per cell (first N of each 75-UD pool)")
    p.add_argument("--seed", type=int, default=0, help="seed of the models' random start positions")
    p.add_argument("--rb-model", default=None, choices=["full_load", "random"],
                   help="RB model of the evaluation (default: the first model's)")
    p.add_argument("--budget-s", type=float, default=5.0,
                   help="time cap of the best-known local search per UD (s)")
    p.add_argument("--no-cache", action="store_true",
                   help="recompute the baselines (default: cache in $SB3_MUN_CACHE or ~/.cache/sb3_mun)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--device", default="cpu", help="torch device of the models")
    p.add_argument("--threads", type=int, default=None,
                   help="torch CPU threads (default: torch's choice, all cores; the '+ sym' rows "
                        "batch 8 copies of every state and use them)")
    return p


def _fail(message: str) -> int:
    print(f"evaluate.py: error: {message}", file=sys.stderr)
    return 2


def main(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    for p in args.model or []:  # before the slow imports (torch, SB3)
        if not Path(p).exists():
            return _fail(f"model file {p} does not exist")
    from sb3_mun.evaluation import (BaselineCache, evaluate, format_table, load_models,
                                    make_cells, run_folder, shipped_models, write_results)

    paths = args.model
    if not paths:
        paths = [str(p) for p in shipped_models(ROOT / "models")]
        if not paths:
            return _fail(f"no --model given and no shipped models in {ROOT / 'models'} "
                         "(expected models/<name>/best_model.zip or final_model.zip); "
                         "train one with train.py and pass --model PATH")
    if args.n_uds < 1:
        return _fail(f"--n-uds={args.n_uds}: must be >= 1")
    if args.n_uavs is not None and args.n_uavs < 1:
        return _fail(f"--n-uavs={args.n_uavs}: must be >= 1")
    if args.budget_s <= 0:
        return _fail(f"--budget-s={args.budget_s}: must be > 0")
    if args.threads is not None and args.threads < 1:
        return _fail(f"--threads={args.threads}: must be >= 1")
    import torch

    if args.threads is not None:
        torch.set_num_threads(args.threads)
    try:
        models = load_models(paths, device=args.device)
    except (FileNotFoundError, ValueError) as exc:
        return _fail(str(exc))
    try:
        rb_model = args.rb_model or models[0].cfg.rb_model
        cells = make_cells(_csv_list(args.setting), _csv_list(args.pool), args.n_uds,
                           ud_family=args.ud, n_uavs=args.n_uavs, rb_model=rb_model)
    except ValueError as exc:
        return _fail(str(exc))
    out = Path(args.out) if args.out else run_folder(models[0].path) / "evaluation"
    cache = BaselineCache(enabled=not args.no_cache)
    t0 = time.perf_counter()
    print(f"evaluating {', '.join(m.name for m in models)} on "
          f"{', '.join(c.column for c in cells)} ({args.n_uds} UDs each)", flush=True)
    results, run = evaluate(models, cells, seed=args.seed, kmeans_start=args.kmeans_start,
                            symmetrize=not args.no_symmetrize, cache=cache, budget_s=args.budget_s, verbose=1)
    print()
    print(format_table(results))
    json_path, csv_path = write_results(results, out)
    written = [json_path, csv_path]
    if not args.no_figures:
        from sb3_mun.figures import evaluation_figures

        written += evaluation_figures(run, models, out)
    print(f"\nwrote {len(written)} files into {out} (results.json, results.csv"
          f"{', figures' if not args.no_figures else ''}); {time.perf_counter() - t0:.1f} s, "
          f"baseline cache {cache.folder if cache.enabled else 'off'} "
          f"({cache.hits} hits, {cache.misses} misses)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
