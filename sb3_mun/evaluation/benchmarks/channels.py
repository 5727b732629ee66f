"""The cross-channel benchmark: the UD benchmark flown under each radio channel of
:data:`CROSS_CHANNELS`, every baseline placed under that same channel.

A channel is a set of :data:`~sb3_mun.evaluation.cells.PHYSICS_FIELDS` overriding the paper's
(:class:`CrossChannel`); its cells are :func:`sb3_mun.evaluation.benchmarks.ud.benchmark_cells`
with those fields (the same UDs and UAV counts as the UD benchmark), so K-means,
greedy and best known are placed under the channel (the baseline cache keys its fields) and
the models fly under it (:func:`sb3_mun.evaluation.cells.model_cell_cfg` keeps the cell's
physics). A model trained on the paper's channel sees the same observation (the users'
heatmap and the UAVs' positions) under every channel; only the served users it is scored by
change. :func:`channel_evaluate` runs :func:`sb3_mun.evaluation.loop.evaluate` once per
channel (plain rows: greedy actions from seeded random starts) and :func:`channel_summary`
condenses each channel in the targets' terms: the rows' % of best known, each model's % of
greedy, and the families where K-means is more than one user below best known that the model
beats K-means on beyond the paired 95 % interval (:func:`~sb3_mun.evaluation.benchmarks.ud.benchmark_summary`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.evaluation.cells import Cell
from sb3_mun.evaluation.benchmarks.ud import benchmark_cells, benchmark_summary
from sb3_mun.uds import BENCHMARK_FAMILIES, BENCHMARK_N_UAVS

#: ``results/channel_benchmark.json``'s schema
SCHEMA = "sb3_mun.evaluation.channel_benchmark/1"
#: UDs per family of the cross-channel benchmark: the first 25 of each family's 75 fixed test UDs
CHANNEL_N_UDS = 25
#: the target: a model's served users under every channel, as % of greedy's (ratio of means,
#: averaged over the cells)
TARGET_PCT_GREEDY = 95.0


@dataclass(frozen=True)
class CrossChannel:
    """One channel of the cross-channel benchmark.

    :param name: its key (``evaluate.py --channels NAME ...``)
    :param label: how the tables name it
    :param physics: the :data:`~sb3_mun.evaluation.cells.PHYSICS_FIELDS` it sets (``{}``: the paper's)
    """

    name: str
    label: str
    physics: Dict[str, Any] = field(default_factory=dict)


#: the channels, the paper's first: Al-Hourani et al.'s four environments in the expected form
#: and the urban one with 4 dB log-normal shadowing, at the paper's 350 m; TR 36.777's UMa-AV
#: at 300 m, the top of its aerial rows' range (every baseline at 300 m too, so the coverage
#: radius is 173 m instead of 202 m), and the paper's channel at 300 m beside it, which tells
#: the altitude's share of that row from the channel's
CROSS_CHANNELS = (
    CrossChannel("paper", "paper (FSPL + 1 dB)"),
    CrossChannel("suburban", "Al-Hourani suburban", {"channel": "al_hourani", "channel_env": "suburban"}),
    CrossChannel("urban", "Al-Hourani urban", {"channel": "al_hourani", "channel_env": "urban"}),
    CrossChannel("dense_urban", "Al-Hourani dense urban", {"channel": "al_hourani", "channel_env": "dense_urban"}),
    CrossChannel("high_rise", "Al-Hourani high-rise", {"channel": "al_hourani", "channel_env": "high_rise"}),
    CrossChannel("urban_shadowing", "Al-Hourani urban + 4 dB shadowing",
                 {"channel": "al_hourani", "channel_env": "urban", "shadowing_db": 4.0}),
    CrossChannel("3gpp_uma_300m", "3GPP UMa-AV at 300 m", {"channel": "3gpp_uma_av", "altitude_m": 300.0}),
    CrossChannel("paper_300m", "paper at 300 m", {"altitude_m": 300.0}),
)
CHANNEL_NAMES = tuple(c.name for c in CROSS_CHANNELS)


def cross_channels(names: Optional[Sequence[str]] = None) -> List[CrossChannel]:
    """The channels of :data:`CROSS_CHANNELS` named ``names`` (default all), in that order.

    :raises ValueError: an unknown name
    """
    if not names:
        return list(CROSS_CHANNELS)
    unknown = [n for n in names if n not in CHANNEL_NAMES]
    if unknown:
        raise ValueError(f"--channels={unknown}: expected names from {CHANNEL_NAMES}")
    return [c for c in CROSS_CHANNELS if c.name in names]


def excess_loss_db(physics: Dict[str, Any], horizontal_m: float) -> float:
    """A link's mean loss above free space (dB) at ``horizontal_m`` from the UAV under a
    channel's fields (over the paper's Table I): :func:`sb3_mun.core.channel.link_loss_db` in
    the expected form without shadowing (which adds zero-mean noise in dB), minus the free-space
    loss ``20 log10(d) + 20 log10(f_MHz) - 27.55``.

    :param physics: the channel's fields (``{}``: the paper's)
    :param horizontal_m: horizontal user-UAV distance (m)
    """
    from sb3_mun.core.channel import ChannelParams, link_loss_db
    from sb3_mun.core.records import pack

    cfg = dataclasses.replace(MUNConfig(**physics), channel_form="expected", shadowing_db=0.0)
    loss = link_loss_db(np.array([[float(horizontal_m), 0.0]]), np.zeros((1, 2)), pack(ChannelParams.from_config(cfg)))
    d = math.hypot(horizontal_m, cfg.altitude_m)
    return float(loss[0, 0] - (20 * math.log10(d) + 20 * math.log10(cfg.carrier_mhz) - 27.55))


def excess_loss_range_db(physics: Dict[str, Any]) -> Dict[str, float]:
    """:func:`excess_loss_db` at nadir and at the coverage edge: ``{"nadir": .., "edge": ..}``."""
    edge = MUNConfig(**physics).coverage_radius_m
    return {"nadir": round(excess_loss_db(physics, 0.0), 4), "edge": round(excess_loss_db(physics, edge), 4)}


def channel_cells(channel: CrossChannel, families: Sequence[str] = BENCHMARK_FAMILIES,
                  n_uavs: Sequence[int] = BENCHMARK_N_UAVS, n_uds: int = CHANNEL_N_UDS,
                  rb_model: str = "full_load") -> List[Cell]:
    """The UD benchmark's cells under ``channel`` (:func:`~sb3_mun.evaluation.benchmarks.ud.benchmark_cells`).

    :param channel: the channel
    :param families: benchmark families
    :param n_uavs: UAV counts
    :param n_uds: UDs per family (the first of its fixed test pool)
    :param rb_model: ``"full_load"`` or ``"random"``
    """
    return benchmark_cells(families, n_uavs, n_uds, rb_model=rb_model, physics=channel.physics)


def channel_evaluate(models, channels: Sequence[CrossChannel] = CROSS_CHANNELS,
                     families: Sequence[str] = BENCHMARK_FAMILIES, n_uavs: Sequence[int] = BENCHMARK_N_UAVS,
                     n_uds: int = CHANNEL_N_UDS, rb_model: str = "full_load", seed: int = 0, cache=None,
                     budget_s: float = 5.0, n_jobs: int = 1, ray_address: Optional[str] = None,
                     verbose: int = 0) -> Dict[str, Any]:
    """Every model on the UD benchmark under every channel, against the baselines placed under it.

    :param models: loaded models (:func:`sb3_mun.evaluation.loading.load_models`), plain rows
    :param channels: the channels
    :param families: benchmark families
    :param n_uavs: UAV counts
    :param n_uds: UDs per family
    :param rb_model: ``"full_load"`` or ``"random"``
    :param seed: seed of the models' random start positions
    :param cache: baseline cache (:class:`sb3_mun.placements.cache.BaselineCache`; ``None``: none)
    :param budget_s: wall-time cap of the best-known local search per UD (s; 20 descents)
    :param n_jobs: processes sharing each channel's cells out
    :param ray_address: a Ray cluster sharing them out instead (:func:`sb3_mun.evaluation.loop.evaluate`)
    :param verbose: 1: a line per channel and per cell
    :return: ``schema``, ``created``, ``protocol``, ``channels`` (name -> ``label``,
        ``physics`` and ``results``: :func:`~sb3_mun.evaluation.loop.evaluate`'s results with
        their ``summary``, :func:`~sb3_mun.evaluation.benchmarks.ud.benchmark_summary`) and
        ``summary`` (:func:`channel_summary`)
    """
    from sb3_mun.evaluation.loop import evaluate

    t0 = time.perf_counter()
    out: Dict[str, Any] = {"schema": SCHEMA, "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "channels": {}}
    for ch in channels:
        cells = channel_cells(ch, families, n_uavs, n_uds, rb_model)
        if verbose:
            print(f"\nchannel {ch.name} ({ch.label}): {len(cells)} cells", flush=True)
        t1 = time.perf_counter()
        results, _ = evaluate(models, cells, seed=seed, kmeans_start=False, symmetrize=False, cache=cache,
                              budget_s=budget_s, n_jobs=n_jobs, ray_address=ray_address, verbose=verbose,
                              best_response=True)
        results["summary"] = benchmark_summary(results)
        out["channels"][ch.name] = {"label": ch.label, "physics": dict(ch.physics),
                                    "excess_loss_db": excess_loss_range_db(ch.physics),
                                    "wall_s": round(time.perf_counter() - t1, 1), "results": results}
    out["protocol"] = {
        "channels": {ch.name: dict(ch.physics) for ch in channels},
        "families": list(families), "n_uavs": [int(k) for k in n_uavs], "n_uds_per_family": int(n_uds),
        "split": "test", "rb_model": rb_model, "seed": seed,
        "altitude_m": {ch.name: MUNConfig(**ch.physics).altitude_m for ch in channels},
        "models": "plain rows: one greedy episode per UD from seeded random starts",
        "best_known": f"local search, 20 descents, at most {budget_s:g} s per UD, under the channel",
        "pct_best_known": "per row: mean over families of each cell's 100 * mean(row) / mean(best known)",
        "pct_greedy": "per model: mean over cells of 100 * mean(model) / mean(greedy)",
        "families_beating_kmeans": "families where K-means is > 1 user below best known (each family's UDs of "
                                   "all UAV counts pooled) that the model beats K-means on beyond the paired "
                                   "95 % interval",
        "target": f"at least {TARGET_PCT_GREEDY:g} % of greedy and above K-means on every such family",
    }
    out["summary"] = channel_summary(out)
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    return out


def channel_summary(data: Dict[str, Any]) -> Dict[str, Any]:
    """Each channel in the targets' terms.

    :param data: :func:`channel_evaluate`'s output (its ``channels``)
    :return: ``channels`` (names in order), ``models``, ``rows``: channel -> ``pct_best_known``
        and ``mean_served`` (row -> value), ``pct_greedy``, ``families_beating_kmeans`` and
        ``target_met`` (model -> value), ``weak_kmeans_families``
    """
    out: Dict[str, Any] = {"channels": list(data["channels"]), "models": [], "rows": {}}
    for name, ch in data["channels"].items():
        results = ch["results"]
        summary = results.get("summary") or benchmark_summary(results)
        models = [r["name"] for r in results["rows"] if r.get("kind") != "baseline"]
        out["models"] = out["models"] or models
        greedy = {r["name"]: r for r in results["rows"]}["greedy"]["cells"]
        cells_of = {r["name"]: r["cells"] for r in results["rows"]}
        pct_greedy = {m: float(np.mean([100.0 * cells_of[m][c]["mean"] / greedy[c]["mean"]
                                        for c in results["columns"]])) for m in models}
        weak = list(summary["weak_kmeans_families"])
        beating = {m: list(summary["rows"][m]["families_beating_kmeans"]) for m in models}
        out["rows"][name] = {
            "label": ch.get("label", name), "physics": ch.get("physics", {}),
            "excess_loss_db": ch.get("excess_loss_db"),
            "pct_best_known": {r: summary["rows"][r]["pct_best_known"] for r in summary["rows"]},
            "mean_served": {r: summary["rows"][r]["mean_served"] for r in summary["rows"]},
            "pct_greedy": pct_greedy,
            "weak_kmeans_families": weak,
            "families_beating_kmeans": beating,
            "target_met": {m: bool(pct_greedy[m] >= TARGET_PCT_GREEDY and len(beating[m]) == len(weak))
                           for m in models},
        }
    return out


def format_channels(data: Dict[str, Any]) -> str:
    """A plain-text table: one line per channel, K-means / models / greedy as % of best known,
    each model's % of greedy and the weak-K-means families it beats K-means on."""
    summary = data.get("summary") or channel_summary(data)
    models = summary["models"]
    shown = ["K-means", *models, "greedy"]
    width = max([20] + [len(s["label"]) + 2 for s in summary["rows"].values()])
    cw = max(12, *(len(n) + 2 for n in shown))
    lines = ["% of best known (mean over families); model: % of greedy, weak-K-means families beaten",
             "channel".ljust(width) + "".join(n.rjust(cw) for n in shown)
             + "".join(f"{m} % greedy".rjust(cw + 10) + "families".rjust(10) for m in models)]
    for s in summary["rows"].values():
        lines.append(s["label"].ljust(width)
                     + "".join(f"{s['pct_best_known'][n]:.1f}".rjust(cw) for n in shown)
                     + "".join(f"{s['pct_greedy'][m]:.1f}".rjust(cw + 10)
                               + f"{len(s['families_beating_kmeans'][m])}/{len(s['weak_kmeans_families'])}".rjust(10)
                               for m in models))
    return "\n".join(lines)
