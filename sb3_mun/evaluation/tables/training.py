"""Training tables: the shipped models and what they were trained on, the training cost of
their runs (wall time and steps to K-means' level and to the best evaluation, from each run's
``evaluations.jsonl``), the general-policy runs' learning curves and the measured study."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import yaml

from sb3_mun.common.files import read_jsonl
from sb3_mun.config import run_eval_pool, trained_on_stream
from sb3_mun.evaluation.tables.markdown import md_table, read_csv, read_json
from sb3_mun.evaluation.tables.registry import register


def _model_dirs(models: Path) -> List[Path]:
    return sorted(d for d in models.iterdir() if (d / "config.yaml").is_file())


def _evaluations(run: Path) -> List[Dict[str, Any]]:
    return read_jsonl(run / "evaluations.jsonl")


def _settings_label(settings: Sequence[str]) -> str:
    return "+".join(s.replace("setting", "") for s in settings)


@register("shipped_models", "models")
def shipped_models(models: Path) -> str:
    """What each ``models/<name>/`` was trained on, from its ``config.yaml`` and records."""
    body = []
    for d in _model_dirs(models):
        cfg = yaml.safe_load((d / "config.yaml").read_text()) or {}
        mun = cfg.get("mun") or {}
        parts = cfg.get("parts") or [{"n_uavs": mun.get("n_uavs")}]
        uavs = " and ".join(str(p.get("n_uavs")) for p in parts)
        ref = d / "expected_episodes.json"
        source = (json.loads(ref.read_text()).get("source") if ref.is_file() else None) or "best_model.zip"
        shipped = Path(source).name
        evals = _evaluations(d)
        mode = "w/ HM" if mun.get("reward_mode") == "heatmap" else "non-HM"
        if trained_on_stream(cfg):  # the general policy: a wall-time budget, no timesteps
            best = max(evals, key=lambda r: r["frac_best_known"]) if evals else None
            steps = (f"{best['wall_s'] / 60:.0f} min of {evals[-1]['wall_s'] / 60:.0f} min ({cfg.get('method')})"
                     if best else "-")
            scenes = (cfg.get("hyperparams") or {}).get("radio_maps") or []
            stream = (f"stream on {', '.join(x.replace('_', ' ') for x in scenes)} (ray-traced, "
                      f"{mun.get('altitude_m', '-'):g} m)" if scenes else "broad UD stream")
            if cfg.get("init_model"):
                stream += f", from `{Path(cfg['init_model']).parent.name}`"
            body.append([f"`{d.name}`", mode, stream, ", ".join(map(str, cfg.get("n_uavs", []))),
                         f"{mun.get('d_p', '-'):g}", cfg.get("arch", "-"), shipped, steps,
                         "stream validation UDs"])
            continue
        if evals:
            row = evals[-1] if shipped == "final_model.zip" else max(evals, key=lambda r: r["served_final"])
            steps = f"{row['timesteps'] / 1e3:,.0f}k of {evals[-1]['timesteps'] / 1e3:,.0f}k"
        else:
            steps = "-"
        body.append([f"`{d.name}`", mode, _settings_label(cfg.get("settings") or []), uavs,
                     f"{mun.get('d_p', '-'):g}", cfg.get("arch", "-"), shipped, steps, run_eval_pool(cfg)])
    head = ["folder", "state and reward", "trained on settings", "UAVs", "d_p", "arch",
            "shipped file of the run", "timesteps or wall time (shipped / run)", "run's evaluation pool"]
    note = ("Each folder holds the model as `best_model.zip` (a copy of the run's file named here), the "
            "`config.yaml` it was trained with, the run's `evaluations.jsonl` and the `expected_episodes.json` "
            "record that `tests/test_shipped_models.py` reproduces. The evaluation pool is where the run's "
            "periodic evaluations (first 25 UDs per setting) picked its `best_model.zip`.")
    return f"{md_table(head, body)}\n\n{note}"



def read_evaluations(run_dir: Path) -> List[Dict[str, float]]:
    """The rows of ``run_dir/evaluations.jsonl`` (a torn last line is skipped)."""
    path = Path(run_dir) / "evaluations.jsonl"
    if not path.is_file():
        raise ValueError(f"{run_dir}: no evaluations.jsonl (is it a training run folder?)")
    rows = read_jsonl(path)
    if not rows:
        raise ValueError(f"{path} holds no evaluation")
    return rows


def cost(run_dir: Path) -> Dict[str, object]:
    """Training cost of one run: K-means' level on the run's evaluation pool, the first
    evaluation that reaches it (wall minutes and timesteps), the best evaluation and the run's
    length. Wall times are those of the run, across resumes.

    :param run_dir: a run folder with ``evaluations.jsonl`` (and ``config.yaml`` for the
        description and the evaluation pool; ``"?"`` without it)
    """
    run_dir = Path(run_dir)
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


def cost_table(costs: List[Dict[str, object]]) -> str:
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


def trained_runs(models: Path) -> List[Path]:
    """The run folders under ``models`` whose training cost :func:`cost_table` shows: those with
    an ``evaluations.jsonl``, the general policy (a wall-time budget) left out."""
    return [d for d in _model_dirs(models) if (d / "evaluations.jsonl").is_file()
            and not trained_on_stream(yaml.safe_load((d / "config.yaml").read_text()) or {})]


@register("training_cost", "models")
def training_cost(models: Path) -> str:
    """:func:`cost_table` of the shipped runs (``scripts/training_cost.py`` prints it too)."""
    note = ("From each run's `evaluations.jsonl`: mean final served users on the first 25 UDs per "
            "setting of the run's evaluation pool, every 50k timesteps, against K-means on the same UDs; "
            "wall time of the run (across resumes), on a 2-core CPU machine shared with other runs, one "
            "torch thread per run. `python scripts/training_cost.py` prints the same table.")
    return f"{cost_table([cost(r) for r in trained_runs(models)])}\n\n{note}"



@register("study_throughput", "results/study/report.json", optional=True)
def study_throughput(path: Path) -> str:
    """The measured study: trials, their states, throughput and the best trial (the study's
    ``report.json``, written by :func:`sb3_mun.experiment.optimize.write_report`)."""
    data = read_json(path)
    tp = data.get("throughput")
    if not tp:
        raise ValueError(f"{path}: no throughput (written by sb3_mun.experiment.optimize.write_report)")
    best = data.get("best") or {}
    states = ", ".join(f"{n} {s.lower()}" for s, n in sorted(data["n_trials"].items()))
    body = [[f"`{data['study']}`", f"`{data['search']}`", states, f"{tp['mean_trial_min']:.1f} min",
             f"{tp['span_h'] * 60:.0f} min", f"{tp['trials_per_hour']:.1f}",
             "-" if not best else f"{best['value']:.2f} (trial {best['number']}; K-means {best.get('kmeans_served', 0):.2f})"]]
    head = ["study", "search", "trials", "per trial", "wall time", "finished trials per hour", "best value"]
    return md_table(head, body)


@register("general_curves", "results/general_curves.csv")
def general_curves(path: Path) -> str:
    """Per general-policy run: its best validation score within 10, 20 and 30 minutes of wall
    time and over the whole run (from ``scripts/general_curves.py``'s CSV)."""
    rows = read_csv(path)
    runs: Dict[str, List[Dict[str, str]]] = {}
    for r in rows:
        runs.setdefault(r["label"], []).append(r)
    marks = (10.0, 20.0, 30.0)
    body = []
    for label, pts in runs.items():
        def best_by(t: float) -> str:
            vals = [float(p["pct_best_known"]) for p in pts if float(p["wall_min"]) <= t + 0.5]
            return f"{max(vals):.1f} %" if vals else "-"
        total = max(float(p["wall_min"]) for p in pts)
        label_min = max(float(p.get("label_min") or 0.0) for p in pts)
        body.append([label] + [best_by(t) for t in marks]
                    + [f"{max(float(p['pct_best_known']) for p in pts):.1f} % ({total:.0f} min)",
                       f"{label_min:.0f} min" if label_min else "-"])
    note = ("Served users over the best known on the 100 validation UDs of the stream (20 per UAV "
            "count), best validation so far at each wall time (the cores of each run: see the text); runs shorter "
            "than a mark show their best up to their end. Last column: the part of the wall time "
            "spent collecting data (the rounds' rollouts, the teacher's placements and labels; "
            "one process).")
    return (md_table(["run"] + [f"by {t:.0f} min" for t in marks] + ["whole run", "data collection"], body)
            + f"\n\n{note}")

