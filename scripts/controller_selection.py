"""Variants of the controller's refinement phase on the scale benchmark's *validation* UDs:
the network flies its episode once per UD, then each variant refines from its positions after
the variant's share of the moves (``network_fraction``); served users after the last move as %
of greedy's, and the refinement's seconds per UD (the cost per decision is
``bench/bench_best_response.py``'s). This is where
``models/general/controller.yaml`` was chosen; the test pools are never used.

Run: ``python scripts/controller_selection.py`` (``--cells 20/12 50/64``, ``--n-uds 3``,
``--variants 0.5:1:- 0.5:3:4 0.5:3:-``, each ``network_fraction:reach:shortlist`` with ``-`` for
no shortlist; ``--out results/controller_selection.csv``).
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path
from typing import List

import numpy as np

from sb3_mun.common.files import atomic_write_with
from sb3_mun.config import MUNConfig
from sb3_mun.evaluation.benchmarks.scale import scale_pool
from sb3_mun.evaluation.cells import model_cell_cfg
from sb3_mun.evaluation.controller import Refinement
from sb3_mun.evaluation.loading import load_model
from sb3_mun.evaluation.rollout import refine_episode, rollout_many
from sb3_mun.placements.baselines import greedy_positions, placement_served

FAMILIES = ("hotspots", "uniform", "campus_blocks")


def parse_variant(text: str) -> Refinement:
    """``"0.5:3:4"`` -> ``Refinement(network_fraction=0.5, reach=3, shortlist=4)``;
    ``"0.5:6:4:8"`` adds ``rotate=8``."""
    try:
        f, r, k, *rot = text.split(":")
        if len(rot) > 1:
            raise ValueError("at most four fields")
        return Refinement(network_fraction=float(f), reach=int(r), shortlist=None if k == "-" else int(k),
                          rotate=int(rot[0]) if rot else 0)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r}: expected FRACTION:REACH:SHORTLIST[:ROTATE] ({exc})") from None


def main(argv: List[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", default="models/general")
    parser.add_argument("--cells", nargs="+", default=["10/6", "20/12", "30/24", "50/64"], help="CELLS/UAVS")
    parser.add_argument("--n-uds", type=int, default=3)
    parser.add_argument("--variants", nargs="+", type=parse_variant,
                        default=[parse_variant(v) for v in ("0.33:3:4", "0.5:1:-", "0.5:3:4", "0.5:3:-", "0.67:3:4")])
    parser.add_argument("--out", type=Path, default=None, help="a CSV of the rows")
    args = parser.parse_args(argv)
    if args.n_uds < 1:
        parser.error(f"--n-uds={args.n_uds}: must be >= 1")
    model, train_cfg = load_model(args.model)
    rows = []
    for item in args.cells:
        try:
            g, k = (int(v) for v in item.split("/"))
        except ValueError:
            parser.error(f"--cells {item!r}: expected CELLS/UAVS, e.g. 50/64")
        for family in FAMILIES:
            cfg = model_cell_cfg(train_cfg, MUNConfig(grid_cells=g, n_uavs=k))
            uds = scale_pool(family, g, args.n_uds, split="val", max_uavs=k)
            network = rollout_many(model, cfg, uds, refine=False)
            greedy = float(np.mean([placement_served(u, greedy_positions(u, cfg), cfg) for u in uds]))
            row = {"cell": f"{family}/{cfg.grid_m}x{cfg.grid_m}/{k}", "network_pct_greedy":
                   round(100 * float(np.mean([e.final_served for e in network])) / greedy, 2)}
            for ref in args.variants:
                t = time.perf_counter()
                eps = [refine_episode(e, cfg, ref.network_moves(cfg), refinement=ref) for e in network]
                name = (f"{ref.network_fraction:g}:{ref.reach}:{'-' if ref.shortlist is None else ref.shortlist}"
                        + (f":{ref.rotate}" if ref.rotate else ""))
                row[f"{name} pct_greedy"] = round(100 * float(np.mean([e.final_served for e in eps])) / greedy, 2)
                row[f"{name} s_per_ud"] = round((time.perf_counter() - t) / len(eps), 3)
            rows.append(row)
            print(", ".join(f"{key} {v}" for key, v in row.items()), flush=True)
    if args.out is not None:
        def write(path: Path) -> None:
            with open(path, "w", newline="") as fh:
                w = csv.DictWriter(fh, fieldnames=list(rows[0]))
                w.writeheader()
                w.writerows(rows)
        atomic_write_with(args.out, write)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
