"""Learning curve of a training run: evaluation-pool mean final served users against wall time and
env timesteps, with the K-means and best-known placements on the same UDs as lines.

Reads ``evaluations.jsonl`` of one or more run folders (written by ``train.py`` at every
evaluation) and their ``config.yaml``; the best-known line is computed on the same UDs
(``sb3_mun.placements.baselines.best_known_positions``) of the run's ``eval_pool``: the validation pool,
or the test pool for runs whose config.yaml records no pool.

Run: ``python scripts/plot_learning_curve.py runs/setting1_hm_0 --out docs/learning_curve.png``
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import List

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402

from sb3_mun.common.files import atomic_write_with, read_jsonl  # noqa: E402
from sb3_mun.uds import PAPER_POOL_SIZE


def best_known_mean(run_dir: Path, n_eval_uds: int) -> float | None:
    """Mean served users of the best-known placement on the run's evaluation UDs."""
    from sb3_mun.config import build_config, run_eval_pool
    from sb3_mun.placements.baselines import best_known_positions, placement_served
    from sb3_mun.uds import paper_pool

    conf = yaml.safe_load((run_dir / "config.yaml").read_text())
    settings = conf["settings"]
    scores = []
    for s in settings:
        cfg = build_config([s], conf["mun"]["reward_mode"], conf["mun"]["rb_model"])
        for users in paper_pool([s], run_eval_pool(conf), PAPER_POOL_SIZE, seed=0)[:n_eval_uds]:
            pos = best_known_positions(users, cfg)
            scores.append(placement_served(users, pos, cfg))
    return float(np.mean(scores))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="run folders")
    parser.add_argument("--out", type=Path, default=Path("learning_curve.png"))
    parser.add_argument("--n-eval-uds", type=int, default=25, help="evaluation UDs per setting used in training")
    parser.add_argument("--no-best-known", action="store_true")
    args = parser.parse_args()
    fig, (ax_t, ax_s) = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    lines: List[str] = []
    for run in args.runs:
        rows = read_jsonl(run / "evaluations.jsonl")
        wall = np.array([r["wall_s"] for r in rows]) / 60.0
        steps = np.array([r["timesteps"] for r in rows])
        served = np.array([r["served_final"] for r in rows])
        for ax, x in ((ax_t, wall), (ax_s, steps)):
            ax.plot(x, served, "o-", ms=3, label=f"{run.name} (greedy policy)")
            ax.axhline(rows[-1]["kmeans"], color="C1", ls="--", label="K-means" if run == args.runs[0] else None)
        best = None if args.no_best_known else best_known_mean(run, args.n_eval_uds)
        if best is not None:
            for ax in (ax_t, ax_s):
                ax.axhline(best, color="C2", ls=":", label="best known" if run == args.runs[0] else None)
        lines.append(f"{run.name}: last {served[-1]:.2f}, max {served.max():.2f} at {steps[served.argmax()]} "
                     f"steps / {wall[served.argmax()]:.1f} min; K-means {rows[-1]['kmeans']:.2f}; "
                     f"best known {best if best is None else round(best, 2)}")
    ax_t.set_xlabel("wall time (min, 2 CPU cores)")
    ax_s.set_xlabel("env timesteps (transitions over all UAVs)")
    ax_t.set_ylabel("evaluation-pool mean final served users")
    for ax in (ax_t, ax_s):
        ax.grid(alpha=0.3)
    ax_s.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    atomic_write_with(args.out, lambda p: fig.savefig(p, dpi=110, format="png"), suffix=".png")
    print("\n".join(lines))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
