"""Learning curves of general-policy runs: validation served users as a fraction of best known
against wall time, one line per run, in one figure (the ablation of teacher-guided training
against plain MA-CDQL, and of the heatmap state against raw user counts).

Reads each run folder's ``evaluations.jsonl`` (``wall_s``, ``frac_best_known``) and
``config.yaml`` (method, state) and writes the figure (``docs/general_curves.png``) and a CSV
of the points (``results/general_curves.csv``, the data of the docs' table).

Run: ``python scripts/general_curves.py models/general results/grid_general
results/general_runs/general_dqn_hm_0 results/general_runs/general_teacher_non_hm_0``
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Dict, List

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import yaml  # noqa: E402

from sb3_mun.common.files import atomic_write_csv, atomic_write_with, read_jsonl  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def run_label(run_dir: Path) -> str:
    """``teacher-guided, heatmap state`` etc. from a run's ``config.yaml``."""
    conf = yaml.safe_load((run_dir / "config.yaml").read_text())
    method = {"teacher": "teacher-guided (DAgger)", "dqn": "plain MA-CDQL (DQN)"}[conf["method"]]
    state = "heatmap state" if conf["mun"]["reward_mode"] == "heatmap" else "raw user counts"
    if conf["mun"].get("observation") == "local":
        grids = (conf.get("hyperparams") or {}).get("grid_cells", [10])
        state = f"window state, {', '.join(f'{g + 1}x{g + 1}' for g in grids)}"
    return f"{method}, {state}"


def read_curve(run_dir: Path) -> List[Dict[str, float]]:
    """The validations of a run, in order."""
    return read_jsonl(run_dir / "evaluations.jsonl")


def main(argv: List[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders (evaluations.jsonl, config.yaml)")
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "general_curves.csv", help="the CSV")
    parser.add_argument("--figure", type=Path, default=ROOT / "docs" / "general_curves.png", help="the figure")
    args = parser.parse_args(argv)
    rows = []
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for run in args.runs:
        label = run_label(run)
        curve = read_curve(run)
        ax.plot([r["wall_s"] / 60 for r in curve], [100 * r["frac_best_known"] for r in curve],
                marker="o", ms=3, label=label)
        rows += [{"run": run.name, "label": label, "wall_min": f"{r['wall_s'] / 60:.2f}",
                  "pct_best_known": f"{100 * r['frac_best_known']:.2f}",
                  "label_min": f"{r.get('label_s', 0.0) / 60:.2f}"} for r in curve]
    ax.set_xlabel("wall time (min)")
    ax.set_ylabel("served users, % of best known")
    ax.set_title("General policy: validation UDs of the broad stream, 2-6 UAVs")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    atomic_write_with(args.figure, lambda p: fig.savefig(p, dpi=110), suffix=".png")
    atomic_write_csv(args.out, rows)
    print(f"wrote {args.figure} and {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
