"""Expected episodes of shipped models: what ``tests/test_shipped_models.py`` reproduces.

The expected episodes hold a model's final served users (plain and ``+ sym``) and K-means' on fixed UDs,
from the seeded distinct random starts of :func:`sb3_mun.evaluation.rollout.start_positions_for`; the
episodes are deterministic, so a test compares them exactly.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Dict, Iterator, List, Tuple

import numpy as np
import yaml

from sb3_mun.config import MUNConfig, build_config, trained_on_stream
from sb3_mun.evaluation.loading import load_model
from sb3_mun.evaluation.rollout import rollout_many
from sb3_mun.placements.baselines import kmeans_positions, placement_served
from sb3_mun.policies.symmetry import SymmetrizedPolicy
from sb3_mun.uds import PAPER_POOL_SIZE, benchmark_pool, paper_pool

#: benchmark families of a general model's expected episodes (one of them held out from training)
GENERAL_CHECK_FAMILIES = ("hotspots", "uniform", "spiral")
#: (cells per side, UAVs) of a window model's scale check (2 UDs of the scale benchmark's spiral)
SCALE_CHECK = (20, 12)


def expected_scenarios(conf: Dict[str, Any], cfg: MUNConfig, n_uds: int
                     ) -> Iterator[Tuple[str, MUNConfig, List[np.ndarray]]]:
    """``(name, scenario, UDs)`` of a model's expected episodes: the first ``n_uds`` test UDs of
    each setting it was trained on; for the general policy (``settings: [general]``), the first
    ``n_uds`` benchmark UDs of :data:`GENERAL_CHECK_FAMILIES` with each of its UAV counts, and for
    a window model (``observation="local"``) two UDs of the scale benchmark on :data:`SCALE_CHECK`.

    :param conf: the model's ``config.yaml`` content
    :param cfg: its training scenario
    :param n_uds: UDs per entry
    """
    if trained_on_stream(conf):
        for family in GENERAL_CHECK_FAMILIES:
            uds = benchmark_pool(family, n_uds)
            for k in conf["n_uavs"]:
                yield f"{family}/{k}", dataclasses.replace(cfg, n_uavs=int(k)), uds
        if cfg.observation == "local":  # a window model flies other grids: one scale cell too
            from sb3_mun.evaluation.benchmarks.scale import scale_pool

            g, k = SCALE_CHECK
            yield (f"scale/spiral/{g + 1}x{g + 1}/{k}", dataclasses.replace(cfg, grid_cells=g, n_uavs=k),
                   scale_pool("spiral", g, min(n_uds, 2), max_uavs=k))
        return
    for s in conf["settings"]:
        yield s, build_config([s], cfg.reward_mode, cfg.rb_model), list(paper_pool([s], "test", PAPER_POOL_SIZE, seed=0)[:n_uds])


def expected_episodes(model_path: Path, n_uds: int) -> Dict[str, Any]:
    """Final served users of the model and of K-means on fixed test UDs, per setting (per
    benchmark cell for the general policy).

    :param model_path: the shipped ``best_model.zip`` (its ``config.yaml`` beside it)
    :param n_uds: UDs per entry
    """
    model, cfg = load_model(model_path)
    conf = yaml.safe_load((model_path.parent / "config.yaml").read_text())
    out = {"n_uds": n_uds, "seed": 0, "settings": {}}
    for s, scfg, uds in expected_scenarios(conf, cfg, n_uds):
        episodes = rollout_many(model, scfg, list(uds), seed=0)
        sym_episodes = rollout_many(SymmetrizedPolicy(model), scfg, list(uds), seed=0)
        km = [placement_served(u, kmeans_positions(u, scfg), scfg)
              for u in uds]
        model_served = [e.final_served for e in episodes]
        sym_served = [e.final_served for e in sym_episodes]
        out["settings"][s] = {"model_final_served": model_served, "kmeans_served": [int(k) for k in km],
                              "beats_kmeans": bool(np.mean(model_served) > np.mean(km)),
                              "sym_final_served": sym_served,
                              "sym_beats_kmeans": bool(np.mean(sym_served) > np.mean(km))}
    return out
