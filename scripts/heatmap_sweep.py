"""Heatmap parameter sweep without training: how well does each heatmap point to placements?

For every Algorithm 1 parameter set (cohesion radius ``coh_r_m``, broadening radius
``broad_r``, iterations ``heatmap_iters``) and every test UD of a setting, place the UAVs
greedily, one after the other, on the intersection that most increases the heatmap density
covered by their union (the reward's ``alpha3`` term, and what a policy that follows the
heatmap channel would chase), then score that placement with the real association. The mean
served users, against K-means and best known on the same UDs, says how informative the map
is. The row ``counts`` uses the non-HM ablation's raw user counts instead of a heatmap.

This measures the state/reward signal, not a trained policy; ``heatmap_sweep_trained.py``
trains one small-budget policy per point.

    python scripts/heatmap_sweep.py                # results/heatmap_sweep.csv, docs/heatmap_sweep.png
    python scripts/heatmap_sweep.py --n-uds 20 --out /tmp/sweep --figures /tmp/sweep
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import sys
import time
from pathlib import Path
from typing import Dict, List

import numpy as np

from sb3_mun.common.files import atomic_write_csv, atomic_write_with
from sb3_mun.config import MUNConfig
from sb3_mun.core.geometry import coverage_stencil
from sb3_mun.core.heatmap import density_map, user_counts
from sb3_mun.evaluation.benchmarks.heatmap_sweeps import density_greedy
from sb3_mun.placements.baselines import placement_served
from sb3_mun.placements.cache import BaselineCache, baseline_placements
from sb3_mun.uds import PAPER_POOL_SIZE, make_pool

ROOT = Path(__file__).resolve().parent.parent

COH_R_M = (50.0, 100.0, 200.0)
BROAD_R = (0, 2, 5, 10)
ITERS = (1, 3, 6)


def sweep(setting: str, n_uds: int) -> List[Dict[str, object]]:
    """Rows of the sweep for one setting's test pool (first ``n_uds`` UDs)."""
    cfg = MUNConfig.preset(setting)
    uds = make_pool(cfg, PAPER_POOL_SIZE, 0, "test")[:n_uds]
    base = baseline_placements(cfg, uds, BaselineCache(), names=("K-means", "best known"))
    kmeans, best = base["K-means"]["served"].mean(), base["best known"]["served"].mean()
    stencil = coverage_stencil(cfg)
    rows: List[Dict[str, object]] = []

    def row(name: str, hcfg: MUNConfig, maps) -> None:
        served = [placement_served(u, density_greedy(d, stencil, cfg.n_uavs), hcfg) for u, d in zip(uds, maps)]
        rows.append({"setting": setting, "map": name, "coh_r_m": hcfg.coh_r_m, "broad_r": hcfg.broad_r,
                     "heatmap_iters": hcfg.heatmap_iters, "n_uds": n_uds,
                     "served_mean": float(np.mean(served)), "kmeans": float(kmeans),
                     "best_known": float(best), "pct_best_known": float(100 * np.mean(served) / best)})

    row("counts", cfg, [user_counts(u, cfg).astype(float) for u in uds])
    for coh, br, it in itertools.product(COH_R_M, BROAD_R, ITERS):
        if br == 0 and it != ITERS[0]:
            continue  # no broadening: iterations do nothing
        hcfg = dataclasses.replace(cfg, coh_r_m=coh, broad_r=br, heatmap_iters=it)
        row("heatmap", hcfg, [density_map(u, hcfg) for u in uds])
    return rows


def plot(rows: List[Dict[str, object]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    settings = sorted({r["setting"] for r in rows})
    fig, axes = plt.subplots(1, len(settings), figsize=(4.6 * len(settings), 3.8), squeeze=False)
    for ax, s in zip(axes[0], settings):
        mine = [r for r in rows if r["setting"] == s]
        ref = mine[0]
        for coh, marker in zip(COH_R_M, "os^"):
            for it, color in zip(ITERS, ("tab:blue", "tab:orange", "tab:green")):
                pts = [(r["broad_r"], r["served_mean"]) for r in mine if r["map"] == "heatmap"
                       and r["coh_r_m"] == coh and (r["heatmap_iters"] == it or r["broad_r"] == 0)]
                pts.sort()
                ax.plot(*zip(*pts), marker=marker, color=color, alpha=0.8,
                        label=f"coh_r {coh:.0f} m, {it} it" if s == settings[0] else None)
        counts = next(r for r in mine if r["map"] == "counts")
        ax.axhline(counts["served_mean"], color="gray", ls=":", label="raw counts" if s == settings[0] else None)
        ax.axhline(ref["kmeans"], color="k", ls="--", label="K-means" if s == settings[0] else None)
        ax.axhline(ref["best_known"], color="k", ls="-", label="best known" if s == settings[0] else None)
        ax.set_title(f"{s} test UDs (n={ref['n_uds']})")
        ax.set_xlabel("broadening radius broad_r (pixels)")
        ax.set_ylabel("served users, density-greedy placement")
        ax.grid(alpha=0.3)
    fig.legend(loc="lower center", ncol=6, fontsize=7)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    atomic_write_with(path, lambda p: fig.savefig(p, dpi=110, format="png"), suffix=".png")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--setting", default="setting1,setting2,setting3")
    p.add_argument("--n-uds", type=int, default=PAPER_POOL_SIZE, help="test UDs per setting")
    p.add_argument("--out", type=Path, default=ROOT / "results", help="folder of the CSV")
    p.add_argument("--figures", type=Path, default=ROOT / "docs", help="folder of the figure")
    args = p.parse_args(argv)
    if not 1 <= args.n_uds <= PAPER_POOL_SIZE:
        p.error(f"--n-uds {args.n_uds}: must be in 1..{PAPER_POOL_SIZE}")
    t0 = time.time()
    rows: List[Dict[str, object]] = []
    for s in args.setting.split(","):
        rows += sweep(s.strip(), args.n_uds)
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_csv(args.out / "heatmap_sweep.csv",
                     [{k: (round(v, 3) if isinstance(v, float) else v) for k, v in r.items()} for r in rows])
    args.figures.mkdir(parents=True, exist_ok=True)
    plot(rows, args.figures / "heatmap_sweep.png")
    for s in sorted({r["setting"] for r in rows}):
        mine = sorted((r for r in rows if r["setting"] == s), key=lambda r: -r["served_mean"])
        paper = next(r for r in mine if r["map"] == "heatmap" and r["coh_r_m"] == 100 and r["broad_r"] == 5
                     and r["heatmap_iters"] == 3)
        counts = next(r for r in mine if r["map"] == "counts")
        top = mine[0]
        print(f"{s}: K-means {top['kmeans']:.2f}, best known {top['best_known']:.2f}; density-greedy on "
              f"raw counts {counts['served_mean']:.2f}, on the default heatmap (100 m, 5, 3) "
              f"{paper['served_mean']:.2f}, best: {top['map']} ({top['coh_r_m']:.0f} m, {top['broad_r']}, "
              f"{top['heatmap_iters']}) {top['served_mean']:.2f}")
    print(f"wrote {args.out / 'heatmap_sweep.csv'} and {args.figures / 'heatmap_sweep.png'} in {time.time() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
