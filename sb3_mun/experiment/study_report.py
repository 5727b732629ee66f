"""What a study leaves in its folder (:mod:`sb3_mun.experiment.optimize`): the best trial's
parameters as ``best_hyperparams.yml`` and ``best_mun.yml``, ``report.md`` (and
``report.json``) with the study's throughput, and the plots."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Tuple

import yaml

from sb3_mun.common.files import PathLike, atomic_write_text
from sb3_mun.experiment.search_spaces import VALUE_TEXT, split_params


def best_hyperparams_yaml(params: Dict[str, Any], base: Optional[PathLike] = None, method: str = "dqn") -> str:
    """A hyperparameter file (``--hyperparams``) with the best trial's parameters of the method:
    the base file with them in ``default`` and in every setting entry that sets them itself.

    :param params: the best trial's parameters (:func:`split_params` picks the method's)
    :param base: the file the study started from (default: the package's file of the method)
    :param method: the training method
    """
    from sb3_mun.common.hyperparams import HYPERPARAMS

    hp, _ = split_params(params, method)
    data = yaml.safe_load(Path(str(base or HYPERPARAMS[method])).read_text()) or {}
    for name, entry in data.items():
        if isinstance(entry, dict):
            for key, value in hp.items():
                if name == "default" or key in entry:
                    entry[key] = value
    head = f"# the best trial's {method} hyperparameters (sb3-mun-train --optimize); use with --hyperparams\n"
    return head + yaml.safe_dump(data, sort_keys=False)


def throughput(trials: List[Any]) -> Optional[Dict[str, float]]:
    """Finished trials (complete or pruned) per hour of the study's wall time, from the first
    trial's start to the last one's end, and the mean wall time of a trial.

    :param trials: the study's ``FrozenTrial`` list
    """
    done = [t for t in trials if t.state.name in ("COMPLETE", "PRUNED")
            and t.datetime_start is not None and t.datetime_complete is not None]
    if not done:
        return None
    start = min(t.datetime_start for t in done)
    end = max(t.datetime_complete for t in done)
    span_h = max((end - start).total_seconds() / 3600.0, 1e-9)
    mean_min = sum((t.datetime_complete - t.datetime_start).total_seconds() for t in done) / len(done) / 60.0
    return {"finished": len(done), "span_h": round(span_h, 4), "trials_per_hour": round(len(done) / span_h, 2),
            "mean_trial_min": round(mean_min, 2)}


def write_report(spec: Any) -> Dict[str, Any]:
    """``best_hyperparams.yml``, ``best_mun.yml``, ``report.md`` (+ ``report.json``) and
    ``plots/*.png`` in the study folder, from the study's trials so far.

    :param spec: the study (:class:`~sb3_mun.experiment.optimize.StudySpec`)
    :return: ``{"n_trials": {state: count}, "best": {...} or None, "files": [...]}``
    """
    import optuna

    study = spec.open_study()
    trials = study.get_trials(deepcopy=False)
    states: Dict[str, int] = {}
    for t in trials:
        states[t.state.name] = states.get(t.state.name, 0) + 1
    complete = [t for t in trials if t.state.name == "COMPLETE"]
    out_dir = spec.study_dir
    summary: Dict[str, Any] = {"study": spec.study_name, "storage": spec.storage, "search": spec.search,
                               "n_trials": states, "throughput": throughput(trials), "best": None, "files": []}
    if not complete:
        atomic_write_text(out_dir / "report.json", json.dumps(summary, indent=2) + "\n")
        return summary
    best = max(complete, key=lambda t: t.value)
    hp, mun = split_params(best.params, spec.method)
    summary["best"] = {"number": best.number, "value": best.value, "params": best.params,
                       "run_dir": best.user_attrs.get("run_dir"),
                       "kmeans_served": best.user_attrs.get("kmeans_served")}
    files = [out_dir / "best_hyperparams.yml", out_dir / "best_mun.yml", out_dir / "report.md",
             out_dir / "report.json"]
    atomic_write_text(files[0], best_hyperparams_yaml(best.params, spec.train_kwargs.get("hyperparams"),
                                                      spec.method))
    atomic_write_text(files[1], "# the best trial's MUNConfig fields; use with --mun " + str(files[1]) + "\n"
                      + yaml.safe_dump({**spec.mun_overrides, **mun}, sort_keys=False))
    importances: Dict[str, float] = {}
    if len(complete) >= 2 and best.params:
        try:
            importances = {k: float(v) for k, v in optuna.importance.get_param_importances(study).items()}
        except (RuntimeError, ValueError):  # too few distinct trials for the evaluator
            importances = {}
    summary["importances"] = importances
    top = sorted(complete, key=lambda t: t.value, reverse=True)[:5]
    lines = [f"# Study `{spec.study_name}`", "",
             f"Storage `{spec.storage}`; method `{spec.method}`; search `{spec.search}`; value: "
             + VALUE_TEXT[spec.score_name] + ".", "",
             "Trials: " + ", ".join(f"{n} {s.lower()}" for s, n in sorted(states.items()))
             + (f"; {summary['throughput']['trials_per_hour']:.1f} finished trials per hour over "
                f"{summary['throughput']['span_h'] * 60:.0f} min, {summary['throughput']['mean_trial_min']:.1f} min "
                "per trial" if summary["throughput"] else ""), "",
             f"Best: trial {best.number}, {best.value:.4g}"
             + (f" (K-means {best.user_attrs['kmeans_served']:.2f})" if "kmeans_served" in best.user_attrs else "")
             + f", run `{best.user_attrs.get('run_dir')}`", "",
             "| param | value | importance |", "|---|---|---|"]
    for k, v in best.params.items():
        imp = f"{importances[k]:.3f}" if k in importances else "-"
        lines.append(f"| `{k}` | {v:.4g} | {imp} |" if isinstance(v, float) else f"| `{k}` | {v} | {imp} |")
    lines += ["", "Top trials:", "", "| trial | value | wall (min) | params |", "|---|---|---|---|"]
    for t in top:
        params = ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in t.params.items())
        lines.append(f"| {t.number} | {t.value:.2f} | {t.user_attrs.get('wall_s', 0) / 60:.1f} | {params} |")
    lines += ["", "Use the best parameters: `sb3-mun-train ... --hyperparams best_hyperparams.yml "
              "--mun best_mun.yml`", ""]
    atomic_write_text(files[2], "\n".join(lines))
    files += _plots(study, out_dir / "plots", len(complete) >= 2 and bool(best.params))
    summary["files"] = [str(f) for f in files]
    atomic_write_text(files[3], json.dumps(summary, indent=2) + "\n")
    return summary


def _plots(study: Any, folder: Path, with_importances: bool) -> List[Path]:
    """Optuna's matplotlib plots as PNG (optimization history, intermediate values, importances)."""
    import warnings

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from optuna import visualization

    from sb3_mun.common.files import atomic_write_with

    plots: List[Tuple[str, Callable[..., Any]]] = [
        ("optimization_history", visualization.matplotlib.plot_optimization_history),
        ("intermediate_values", visualization.matplotlib.plot_intermediate_values)]
    if with_importances:
        plots.append(("param_importances", visualization.matplotlib.plot_param_importances))
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for name, plot in plots:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # optuna marks its matplotlib plots experimental
            try:
                ax = plot(study)
            except (RuntimeError, ValueError):
                continue
        fig = ax.figure if hasattr(ax, "figure") else ax.flat[0].figure
        path = folder / f"{name}.png"
        atomic_write_with(path, lambda p: fig.savefig(p, dpi=100, bbox_inches="tight", format="png"), suffix=".png")
        plt.close(fig)
        out.append(path)
    return out
