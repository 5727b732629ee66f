"""Generalisation table: shipped policies on UD families and UAV counts they never saw.

Rows are scenarios: setting 1's test UDs (100 users) with each generalisation family of
:data:`sb3_mun.uds.registry.FAMILIES` (3 UAVs), then setting 1's hot spots with 2, 4 and 6 UAVs
(and setting 3's with 3 and 4, the 5-UAV scenario with fewer UAVs). Columns are K-means,
every shipped model (same random-start protocol as Table II), greedy and best known: final
served users, mean ± 95 % t-interval over the UDs, and % of best known. Nothing is selected:
every scenario and model evaluated is printed.

    python scripts/generalisation.py                 # writes results/generalisation.csv
    python scripts/generalisation.py --n-uds 10 --out /tmp/gen

The CSV is the data of ``docs/generalisation.md`` (every row) and of the ``generalisation``
table of ``docs/results.md`` (the best rows); ``python scripts/make_docs.py`` fills both.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import List, Optional, Tuple

from sb3_mun.common.files import atomic_write_csv
from sb3_mun.evaluation.cells import make_cells
from sb3_mun.evaluation.loading import load_models, shipped_models
from sb3_mun.evaluation.loop import evaluate
from sb3_mun.placements.cache import BaselineCache
from sb3_mun.uds import PAPER_POOL_SIZE

ROOT = Path(__file__).resolve().parent.parent

FAMILIES = ("uniform", "centred_ring", "line", "many_hotspots", "oversize_hotspot")
# (setting, ud_family, n_uavs): None keeps the preset's
SCENARIOS: List[Tuple[str, Optional[str], Optional[int]]] = (
    [("setting1", None, None)] + [("setting1", f, None) for f in FAMILIES]
    + [("setting1", None, n) for n in (2, 4, 6)] + [("setting3", None, n) for n in (3, 4)])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", action="append", default=None, help="model (repeatable); default: models/*")
    p.add_argument("--n-uds", type=int, default=25, help="test UDs per scenario")
    p.add_argument("--out", type=Path, default=ROOT / "results", help="folder of the CSV")
    p.add_argument("--no-symmetrize", action="store_true", help="leave out the '<model> + sym' rows")
    args = p.parse_args(argv)
    if not 1 <= args.n_uds <= PAPER_POOL_SIZE:
        p.error(f"--n-uds {args.n_uds}: must be in 1..{PAPER_POOL_SIZE}")
    import torch

    torch.set_num_threads(1)
    models = load_models(args.model or shipped_models(ROOT / "models"))
    cache = BaselineCache()
    t0 = time.time()
    table_rows, csv_rows = [], []
    names: List[str] = []
    for setting, family, n_uavs in SCENARIOS:
        cells = make_cells([setting], ["test"], args.n_uds, ud_family=family, n_uavs=n_uavs)
        results, _ = evaluate(models, cells, symmetrize=not args.no_symmetrize, cache=cache)
        column = cells[0].column
        cfg = cells[0].cfg
        label = f"{setting} {family or 'hot spots'}, {cfg.n_uavs} UAVs"
        rows = [r for r in results["rows"] if r["name"] != "random"]
        names = [r["name"] for r in rows]
        cells_txt = []
        for r in rows:
            s = r["cells"][column]
            cells_txt.append(f"{s['mean']:.2f} ± {s['ci95']:.2f} ({s['pct_best_known']:.0f} %)")
            csv_rows.append({"scenario": label, "setting": setting, "ud_family": cfg.ud_family,
                             "n_uavs": cfg.n_uavs, "n_uds": args.n_uds, "row": r["name"],
                             "mean": round(s["mean"], 3), "ci95": round(s["ci95"], 3),
                             "pct_best_known": round(s["pct_best_known"], 2)})
        table_rows.append(f"| {label} | " + " | ".join(cells_txt) + " |")
        print(table_rows[-1], flush=True)
    header = ["| scenario (test UDs) | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    md = "\n".join(header + table_rows) + "\n"
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_csv(args.out / "generalisation.csv", csv_rows)
    print(md)
    print(f"{args.n_uds} UDs per scenario; {time.time() - t0:.0f} s; wrote {args.out / 'generalisation.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
