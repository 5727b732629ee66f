"""The cross-channel benchmark (``results/channel_benchmark.json``): per channel its excess
loss, K-means / the models / greedy as % of best known, each model's % of greedy and the
weak-K-means families it beats K-means on, against the targets."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List

from sb3_mun.evaluation.tables.markdown import created_note, md_table, mean_ci, read_json
from sb3_mun.evaluation.tables.registry import register

SOURCE = "results/channel_benchmark.json"


def _data(path: Path) -> Dict[str, Any]:
    data = read_json(path)
    summary = data.get("summary")
    if not isinstance(data.get("channels"), dict) or not isinstance(summary, dict) \
            or not isinstance(summary.get("rows"), dict):
        raise ValueError(f"{path}: expected 'channels' and a 'summary' with 'rows' (written by "
                         "sb3_mun.evaluation.benchmarks.channels.channel_evaluate)")
    return data


def _fields(physics: Dict[str, Any]) -> str:
    if not physics:
        return "Table I"
    parts = [f"`{physics.get('channel', 'paper')}`"]
    if physics.get("channel_env"):
        parts.append(f"`{physics['channel_env']}`")
    if physics.get("channel_form", "expected") != "expected":
        parts.append(physics["channel_form"])
    if physics.get("shadowing_db"):
        parts.append(f"σ = {physics['shadowing_db']:g} dB")
    if physics.get("altitude_m"):
        parts.append(f"{physics['altitude_m']:g} m")
    return ", ".join(parts)


def _excess(s: Dict[str, Any]) -> str:
    ex = s.get("excess_loss_db") or {}
    if "nadir" not in ex or "edge" not in ex:
        return "-"
    low, high = ex["nadir"], ex["edge"]
    return f"{low:.2f}" if abs(high - low) < 0.005 else f"{low:.2f} - {high:.2f}"


def _target(s: Dict[str, Any], per_family: Dict[str, Any], model: str) -> str:
    """``met``, or ``missed (...)`` with the numbers that miss."""
    from sb3_mun.evaluation.benchmarks.channels import TARGET_PCT_GREEDY

    if s["target_met"][model]:
        return "met"
    why = [f"{s['pct_greedy'][model]:.1f} % of greedy"] if s["pct_greedy"][model] < TARGET_PCT_GREEDY else []
    for f in s["weak_kmeans_families"]:
        if f not in s["families_beating_kmeans"][model]:
            d = per_family[f]
            why.append(f"{f} vs K-means {mean_ci(d['mean'], d['ci95'], signed=True)} users")
    return f"missed ({'; '.join(why)})"


@register("channel_summary", SOURCE, optional=True)
def channel_summary_table(path: Path) -> str:
    """One line per channel: fields, excess loss over free space (nadir to the coverage edge),
    K-means / the models / greedy as % of best known, each model's % of greedy, the
    weak-K-means families it beats K-means on, and the target met or missed."""
    from sb3_mun.evaluation.benchmarks.channels import TARGET_PCT_GREEDY

    data = _data(path)
    summary = data["summary"]
    models: List[str] = list(summary["models"])
    shown = ["K-means", *models, "greedy"]
    head = (["channel", "fields", "excess loss (dB)"] + [n if n not in models else f"`{n}`" for n in shown]
            + [f"`{m}` % of greedy" for m in models] + [f"`{m}` above K-means" for m in models] + ["target"])
    body = []
    for name, s in summary["rows"].items():
        weak = s["weak_kmeans_families"]
        pct = [f"{s['pct_best_known'][n]:.1f} %" for n in shown]
        greedy = [f"{s['pct_greedy'][m]:.1f} %" for m in models]
        above = [f"{len(s['families_beating_kmeans'][m])} of {len(weak)}" for m in models]
        per_family = {m: data["channels"][name]["results"]["summary"]["rows"][m]["paired_diff_kmeans_per_family"]
                      for m in models}
        physics = s.get("physics") or {}
        if not physics:
            target = "(trained on it)"
        else:
            target = "; ".join(_target(s, per_family[m], m) + ("" if len(models) == 1 else f" (`{m}`)")
                               for m in models)
            if physics.get("channel", "paper") == "paper" and not physics.get("shadowing_db"):
                target = f"control, the paper's channel: {target}"
        body.append([s["label"], _fields(s.get("physics", {})), _excess(s), *pct, *greedy,
                     *above, target])
    proto = data.get("protocol", {})
    n_fam = len(proto.get("families", []))
    note = (f"% of best known: mean over the {n_fam} families of each cell's ratio of means; % of greedy: mean over "
            f"the cells of the model's served users over greedy's; {proto.get('n_uds_per_family', '?')} UDs per "
            f"family, UAV counts {', '.join(map(str, proto.get('n_uavs', [])))}, every baseline placed under the "
            "row's channel and altitude (Table I's 350 m unless its fields give another). Excess loss: a link's mean "
            "loss above free space, from nadir to the coverage edge (shadowing adds zero-mean noise in dB). Above K-means: of the families "
            "where K-means is more than one user below best known, those where the model serves more than K-means "
            f"beyond the paired 95 % interval. Target: at least {TARGET_PCT_GREEDY:g} % of greedy and above "
            "K-means on every such family.")
    return f"{md_table(head, body)}\n\n{note}{created_note(data)}"
