"""Training cost of runs: wall time and env steps to reach the K-means level and the best level.

Reads each run's ``evaluations.jsonl`` (the evaluation callback's log: mean final served users
on the run's evaluation pool every ``eval_freq`` timesteps, with K-means on the same UDs; the
pool is ``config.yaml``'s ``eval_pool``) and prints a Markdown table. Wall times are those of the run (2 CPU cores,
two runs side by side, one torch thread each, unless the run says otherwise).

    python scripts/training_cost.py                      # the shipped models
    python scripts/training_cost.py runs/setting1_hm_0 runs/other_run
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Dict, List, Optional

import yaml

from sb3_mun.common.files import read_jsonl
from sb3_mun.config import run_eval_pool

ROOT = Path(__file__).resolve().parent.parent


def read_evaluations(run_dir: Path) -> List[Dict[str, float]]:
    """The rows of ``run_dir/evaluations.jsonl`` (a torn last line is skipped)."""
    path = run_dir / "evaluations.jsonl"
    if not path.is_file():
        raise ValueError(f"{run_dir}: no evaluations.jsonl (is it a training run folder?)")
    rows = read_jsonl(path)
    if not rows:
        raise ValueError(f"{path} holds no evaluation")
    return rows


def cost(run_dir: Path) -> Dict[str, object]:
    """Cost summary of one run (see the module docs)."""
    rows = read_evaluations(run_dir)
    reach: Optional[Dict[str, float]] = next((r for r in rows if r["served_final"] >= r["kmeans"]), None)
    best = max(rows, key=lambda r: r["served_final"])
    settings, pool = "?", "?"
    cfg = run_dir / "config.yaml"
    if cfg.is_file():
        content = yaml.safe_load(cfg.read_text()) or {}
        pool = run_eval_pool(content) if "eval_pool" in content else "?"
        settings = "+".join(s.replace("setting", "") for s in content.get("settings", [])) or "?"
        mode = "w/ HM" if (content.get("mun") or {}).get("reward_mode") == "heatmap" else "non-HM"
        settings = f"{mode}, setting {settings}, {content.get('arch', '?')} arch"
    return {"run": run_dir.name, "what": settings, "kmeans": rows[-1]["kmeans"], "pool": pool,
            "reach_min": None if reach is None else reach["wall_s"] / 60,
            "reach_steps": None if reach is None else reach["timesteps"],
            "best": best["served_final"], "best_min": best["wall_s"] / 60, "best_steps": best["timesteps"],
            "end_min": rows[-1]["wall_s"] / 60, "end_steps": rows[-1]["timesteps"]}


def table(costs: List[Dict[str, object]]) -> str:
    """Markdown table of :func:`cost` rows."""
    lines = ["| run | model | K-means (eval pool) | reaches K-means | best eval | at | run length |",
             "|---|---|---|---|---|---|---|"]
    for c in costs:
        reach = ("not reached" if c["reach_min"] is None
                 else f"{c['reach_min']:.0f} min, {c['reach_steps'] / 1e3:.0f}k steps")
        lines.append(f"| {c['run']} | {c['what']} | {c['kmeans']:.2f} ({c['pool']}) | {reach} | {c['best']:.2f} | "
                     f"{c['best_min']:.0f} min, {c['best_steps'] / 1e3:.0f}k steps | "
                     f"{c['end_min']:.0f} min, {c['end_steps'] / 1e3:.0f}k steps |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="*", type=Path, help="run folders (default: models/*)")
    args = p.parse_args(argv)
    runs = args.runs or sorted(d for d in (ROOT / "models").iterdir() if (d / "evaluations.jsonl").is_file())
    try:
        print(table([cost(Path(r)) for r in runs]))
    except ValueError as exc:
        print(f"training_cost.py: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
