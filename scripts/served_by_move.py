"""Served users after every move of the shipped controller and of its network alone, one scale
benchmark cell per size, as % of greedy's served users (``docs/served_by_move.png``).

Run: ``python scripts/served_by_move.py`` (``--results results/scale_benchmark.json``,
``--family hotspots``, ``--out docs/served_by_move.png``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import List

import numpy as np

from sb3_mun.common.files import atomic_path

#: the rows drawn: (row name, label, line style)
LINES = (("general", "controller (network, then best response)", "-"),
         ("general (network)", "network alone", "--"))
#: the baselines drawn as levels: (row name, line style)
LEVELS = (("best response", ":"), ("K-means", "-."))


def main(argv: List[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", default="results/scale_benchmark.json")
    parser.add_argument("--family", default="hotspots")
    parser.add_argument("--out", default="docs/served_by_move.png")
    args = parser.parse_args(argv)
    results = json.loads(Path(args.results).read_text())
    rows = {r["name"]: r for r in results["rows"]}
    missing = [n for n, _, _ in LINES if n not in rows]
    if missing:
        parser.error(f"{args.results} has no row {missing[0]!r}: rerun the scale benchmark with the controller")
    columns = [c for c, v in results["columns"].items() if v["ud_family"] == args.family]
    by_size = {}
    for c in columns:  # the largest fleet of each grid
        v = results["columns"][c]
        if v["grid_m"] not in by_size or v["n_uavs"] > results["columns"][by_size[v["grid_m"]]]["n_uavs"]:
            by_size[v["grid_m"]] = c
    if not by_size:
        parser.error(f"--family {args.family!r}: no cell of that family in {args.results}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(by_size), figsize=(3.6 * len(by_size), 3.2), squeeze=False)
    for ax, (grid_m, c) in zip(axes[0], sorted(by_size.items())):
        greedy = rows["greedy"]["cells"][c]["mean"]
        for name, label, style in LINES:
            curve = 100.0 * np.asarray(rows[name]["cells"][c]["served_by_move"]) / greedy
            ax.plot(np.arange(len(curve)), curve, style, label=label)
        for name, style in LEVELS:
            if name in rows:
                ax.axhline(100.0 * rows[name]["cells"][c]["mean"] / greedy, linestyle=style, color="grey",
                           linewidth=1, label=f"{name} (final)")
        ax.axhline(100.0, color="black", linewidth=0.8, label="greedy")
        ax.set_title(c)
        ax.set_xlabel("move")
        ax.set_ylim(0, 110)
    axes[0][0].set_ylabel("served users, % of greedy")
    axes[0][-1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    with atomic_path(args.out) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
