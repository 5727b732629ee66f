"""An evaluation's outputs: the Table II layout as text, ``results.csv`` and ``results.json``."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Tuple

from sb3_mun.common.files import PathLike, atomic_write_text
from sb3_mun.evaluation.cells import channel_text


def _fmt_mean_ci(stats: Optional[Dict[str, Any]]) -> str:
    if stats is None:
        return "-"
    ci = stats.get("ci95")
    return f"{stats['mean']:.2f} ± {ci:.2f}" if ci is not None else f"{stats['mean']:.2f}"


def format_table(results: Dict[str, Any]) -> str:
    """The paper's Table II layout: rows K-means / models / greedy / best known / random,
    columns ``trS1 ... teS3``; blocks: final served (mean ± 95 % CI), % of best known,
    W/T/L against K-means, episode-mean served of the models.

    :param results: :func:`evaluate`'s results
    """
    cols = list(results["columns"])
    rows = results["rows"]
    width = max([12] + [len(r["name"]) for r in rows]) + 2
    cw = 16

    def block(title: str, fmt: Callable[[Dict[str, Any]], str], which=None) -> List[str]:
        lines = [title, "".ljust(width) + "".join(c.rjust(cw) for c in cols)]
        for r in rows:
            if which is not None and not which(r):
                continue
            cells = [fmt(r["cells"].get(c)) if r["cells"].get(c) is not None else "-" for c in cols]
            lines.append(r["name"].ljust(width) + "".join(s.rjust(cw) for s in cells))
        return lines + [""]

    n_uds = sorted({v["n_uds"] for v in results["columns"].values()})
    proto = results["protocol"]
    channels = proto.get("channel") or []
    head = (f"UDs per cell: {', '.join(map(str, n_uds))}; UD family: {proto['ud_family']}; "
            f"UAVs: {', '.join(map(str, proto['n_uavs']))}; rb_model: {proto['rb_model']}; "
            + "".join(f"channel: {channel_text(ch)}; " for ch in ([channels] if isinstance(channels, dict) else channels))
            + f"start positions seed {proto['seed']}"
            + ("; K-means-start rows: K-means + <model>" if proto["kmeans_start"] else "")
            + ("; <model> + sym: Q averaged over the area's 8 symmetries" if proto.get("symmetrize") else ""))
    out = [head, ""]
    out += block("Final served users (mean ± 95% CI over UDs, t-distribution)", _fmt_mean_ci)
    out += block("% of best known (ratio of means)",
                 lambda s: f"{s['pct_best_known']:.1f} %" if s.get("pct_best_known") is not None else "-")
    out += block("W/T/L vs K-means (per UD)",
                 lambda s: f"{s['wins']}/{s['ties']}/{s['losses']}",
                 which=lambda r: r["name"] != "K-means")
    out += block("Episode-mean served users (models, mean ± 95% CI)",
                 lambda s: _fmt_mean_ci(s.get("episode_mean")), which=lambda r: r["kind"] != "baseline")
    meth = {c: v["best_known_method"] for c, v in results["columns"].items()}
    opt = {c: f"{v['best_known_optimal_uds']}/{v['n_uds']}" for c, v in results["columns"].items()}
    out.append("best known: " + ", ".join(f"{c} {meth[c]} (proven optimal on {opt[c]} UDs)" for c in cols))
    return "\n".join(out)


#: columns of ``results.csv``
CSV_FIELDS = ("row", "kind", "column", "setting", "pool", "n_uds", "n_uavs", "ud_family", "mean",
              "ci95", "std", "pct_best_known", "wins", "ties", "losses", "episode_mean",
              "episode_mean_ci95")


def results_csv(results: Dict[str, Any]) -> str:
    """``results.csv``: one line per (row, column), fields :data:`CSV_FIELDS`.

    :param results: :func:`evaluate`'s results
    """
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=CSV_FIELDS, lineterminator="\n")
    writer.writeheader()
    for r in results["rows"]:
        for col, s in r["cells"].items():
            c = results["columns"][col]
            em = s.get("episode_mean") or {}
            writer.writerow({
                "row": r["name"], "kind": r["kind"], "column": col, "setting": c["setting"],
                "pool": c["pool"], "n_uds": s["n"], "n_uavs": c["n_uavs"], "ud_family": c["ud_family"],
                "mean": f"{s['mean']:.4f}", "ci95": "" if s["ci95"] is None else f"{s['ci95']:.4f}",
                "std": f"{s['std']:.4f}",
                "pct_best_known": "" if s["pct_best_known"] is None else f"{s['pct_best_known']:.2f}",
                "wins": "" if s["wins"] is None else s["wins"],
                "ties": "" if s["ties"] is None else s["ties"],
                "losses": "" if s["losses"] is None else s["losses"],
                "episode_mean": "" if not em else f"{em['mean']:.4f}",
                "episode_mean_ci95": "" if not em or em["ci95"] is None else f"{em['ci95']:.4f}",
            })
    return buf.getvalue()


def write_results(results: Dict[str, Any], out_dir: PathLike) -> Tuple[Path, Path]:
    """Write ``results.json`` and ``results.csv`` into ``out_dir`` (atomically).

    ``results.json``: ``schema``, ``created``, ``protocol``, ``columns`` (column ->
    setting, pool, n_uds, n_uavs, n_users, ud_family, best_known_method,
    best_known_optimal_uds), ``rows`` (list in table order of ``name``, ``kind``
    (``baseline`` / ``model`` / ``model_kmeans_start`` / ``model_symmetrized`` /
    ``model_kmeans_start_symmetrized``), models' ``path`` ...,
    ``cells``: column -> :func:`summarize`'s fields + ``per_ud`` (and the models'
    ``episode_mean``, ``per_ud_episode_mean``)), ``timings``.

    :param results: :func:`evaluate`'s results
    :param out_dir: the folder (created)
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    json_path, csv_path = out / "results.json", out / "results.csv"
    atomic_write_text(json_path, json.dumps(results, indent=1))
    atomic_write_text(csv_path, results_csv(results))
    return json_path, csv_path
