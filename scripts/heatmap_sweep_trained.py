"""Trained heatmap-parameter sweep: one small-budget MA-CDQL run per Algorithm 1 parameter set.

Each point changes one heatmap parameter of the setting-1 preset (cohesion radius
``coh_r_m``, broadening radius ``broad_r``, iterations ``heatmap_iters``; the map is both the
state's first channel and the reward's density term), trains ``--timesteps`` with the CPU
preset of ``sb3_mun/hyperparams/dqn.yml`` (its learning rate decays over the run's own timesteps),
and is scored by its ``final_model.zip`` (no model selection) on the first ``--n-uds`` test
UDs of setting 1, plain and ``+ sym``, beside K-means and best known. The default is trained
with two seeds, so the table shows how much a second seed alone moves a point; ``non_hm``
(raw user counts, no heatmap) is the ablation at the same budget, and
``episodes_per_ud_150`` the paper's UD schedule (150 consecutive episodes per UD instead
of a new UD every episode) at the same budget.

    python scripts/heatmap_sweep_trained.py --train     # trains the missing points (2 at a time)
    python scripts/heatmap_sweep_trained.py             # results/heatmap_sweep_trained.csv, docs/heatmap_sweep_trained.png

Runs live in ``runs/heatmap_sweep/<point>``; ``--train`` skips a point whose
``final_model.zip`` exists and restarts an unfinished one from scratch.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict, List

from sb3_mun.common.files import atomic_write_csv, atomic_write_with
from sb3_mun.evaluation.cells import make_cells
from sb3_mun.evaluation.benchmarks.heatmap_sweeps import POINTS, TRAIN_MODULE, train_commands
from sb3_mun.evaluation.loading import load_models
from sb3_mun.evaluation.loop import evaluate
from sb3_mun.placements.cache import BaselineCache
from sb3_mun.uds import PAPER_POOL_SIZE

ROOT = Path(__file__).resolve().parent.parent

def run_parallel(cmds: List[List[str]], jobs: int, log_dir: Path) -> int:
    """Run the commands, ``jobs`` at a time; returns the number that failed."""
    log_dir.mkdir(parents=True, exist_ok=True)
    pending, running, failed = list(cmds), [], 0
    while pending or running:
        while pending and len(running) < jobs:
            cmd = pending.pop(0)
            log = open(log_dir / f"{Path(cmd[-1]).name}.log", "w")
            print("started:", " ".join(cmd[1 + len(TRAIN_MODULE):]), flush=True)
            running.append((subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT), log))
        time.sleep(5)
        for proc, log in list(running):
            if proc.poll() is not None:
                log.close()
                running.remove((proc, log))
                failed += proc.returncode != 0
                print(f"finished ({proc.returncode}): {Path(proc.args[-1]).name}", flush=True)
    return failed


def plot(rows: List[Dict[str, object]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    xs = range(len(rows))
    for offset, key, label in ((-0.18, "plain", "policy"), (0.18, "sym", "policy + sym")):
        ax.errorbar([x + offset for x in xs], [r[f"{key}_mean"] for r in rows],
                    yerr=[r[f"{key}_ci95"] for r in rows], fmt="o", capsize=3, label=label)
    ax.axhline(rows[0]["kmeans"], color="k", ls="--", label="K-means")
    ax.axhline(rows[0]["best_known"], color="k", ls="-", label="best known")
    ax.set_xticks(list(xs), [r["point"] for r in rows], rotation=25, ha="right", fontsize=8)
    ax.set_ylabel("final served users (mean, 95 % CI)")
    ax.set_title(f"setting 1, {rows[0]['timesteps']:,} timesteps per point, "
                 f"{rows[0]['n_uds']} test UDs")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower left", ncol=2)
    fig.tight_layout()
    atomic_write_with(path, lambda p: fig.savefig(p, dpi=110, format="png"), suffix=".png")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--train", action="store_true", help="train the missing points first")
    p.add_argument("--timesteps", type=int, default=100_000, help="training budget per point")
    p.add_argument("--jobs", type=int, default=2, help="training runs side by side")
    p.add_argument("--points", default=",".join(POINTS), help=f"comma separated, from {list(POINTS)}")
    p.add_argument("--run-root", type=Path, default=ROOT / "runs" / "heatmap_sweep")
    p.add_argument("--n-uds", type=int, default=PAPER_POOL_SIZE, help="setting-1 test UDs scored")
    p.add_argument("--out", type=Path, default=ROOT / "results", help="folder of the CSV")
    p.add_argument("--figures", type=Path, default=ROOT / "docs", help="folder of the figure")
    args = p.parse_args(argv)
    points = [s.strip() for s in args.points.split(",") if s.strip()]
    unknown = [s for s in points if s not in POINTS]
    if unknown:
        p.error(f"--points {unknown}: expected names from {list(POINTS)}")
    if not 1 <= args.n_uds <= PAPER_POOL_SIZE:
        p.error(f"--n-uds {args.n_uds}: must be in 1..{PAPER_POOL_SIZE}")
    if args.timesteps < 1 or args.jobs < 1:
        p.error(f"--timesteps {args.timesteps} / --jobs {args.jobs}: must be >= 1")
    if args.train and run_parallel(train_commands(args.run_root, args.timesteps, points), args.jobs,
                                   args.run_root / "logs"):
        print("some training runs failed (see their logs)", file=sys.stderr)
        return 1
    missing = [s for s in points if not (args.run_root / s / "final_model.zip").exists()]
    if missing:
        print(f"no final_model.zip for {missing} under {args.run_root}: run with --train", file=sys.stderr)
        return 2
    import torch

    torch.set_num_threads(1)
    models = load_models([args.run_root / s / "final_model.zip" for s in points])
    cells = make_cells(["setting1"], ["test"], args.n_uds)
    results, _ = evaluate(models, cells, symmetrize=True, cache=BaselineCache())
    by_name = {r["name"]: r["cells"][cells[0].column] for r in results["rows"]}
    rows: List[Dict[str, object]] = []
    for name, m in zip(points, models):
        plain, sym = by_name[m.name], by_name[m.name + " + sym"]
        mun = m.cfg
        rows.append({"point": name, "reward_mode": mun.reward_mode, "coh_r_m": mun.coh_r_m,
                     "broad_r": mun.broad_r, "heatmap_iters": mun.heatmap_iters,
                     "seed": m.run_config.get("seed"), "timesteps": m.run_config.get("total_timesteps"),
                     "n_uds": args.n_uds,
                     "plain_mean": round(plain["mean"], 3), "plain_ci95": round(plain["ci95"], 3),
                     "sym_mean": round(sym["mean"], 3), "sym_ci95": round(sym["ci95"], 3),
                     "kmeans": round(by_name["K-means"]["mean"], 3),
                     "best_known": round(by_name["best known"]["mean"], 3)})
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_csv(args.out / "heatmap_sweep_trained.csv", rows)
    lines = ["| point | reward | coh_r_m | broad_r | iterations | seed | policy | policy + sym |",
             "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['point']} | {r['reward_mode']} | {r['coh_r_m']:g} | {r['broad_r']} | {r['heatmap_iters']} "
              f"| {r['seed']} | {r['plain_mean']:.2f} ± {r['plain_ci95']:.2f} "
              f"| {r['sym_mean']:.2f} ± {r['sym_ci95']:.2f} |" for r in rows]
    lines.append(f"\nK-means {rows[0]['kmeans']:.2f}, best known {rows[0]['best_known']:.2f} "
                 f"(same {args.n_uds} setting-1 test UDs); {rows[0]['timesteps']:,} timesteps per point.")
    md = "\n".join(lines) + "\n"
    args.figures.mkdir(parents=True, exist_ok=True)
    plot(rows, args.figures / "heatmap_sweep_trained.png")
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
