"""The scenarios of teacher-guided training: the grids of ``ImitationConfig.grid_cells`` under the
model's channel, or the city scenes of ``ImitationConfig.radio_maps``, each under its own
ray-traced table at the model's altitude with users in streets (:mod:`sb3_mun.uds.streets`).

Each training UD draws one scenario uniformly (:func:`draw_training_ud`), then a fleet of
:meth:`~sb3_mun.imitation.config.ImitationConfig.fleet_sizes` on its square; a scene missing
from ``radio_maps`` (a held-out one) is never drawn.
"""

from __future__ import annotations

import dataclasses
from typing import List, NamedTuple, Sequence

import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.core.geometry import random_start_positions
from sb3_mun.core.radio_map import scenario_of
from sb3_mun.imitation.config import ImitationConfig
from sb3_mun.uds import sample_stream_ud


def training_scenarios(cfg: MUNConfig, icfg: ImitationConfig) -> List[MUNConfig]:
    """The scenarios training UDs are drawn on, in the order of ``icfg.radio_maps`` (city scenes,
    each :func:`~sb3_mun.core.radio_map.scenario_of` ``cfg``) or of ``icfg.grid_cells``.

    :param cfg: the model's scenario (observation fields, physics, altitude)
    :param icfg: the loop's settings
    :raises ValueError: a scene without a table at ``cfg.altitude_m``; a grid other than the
        model's without ``observation="local"``
    """
    if icfg.radio_maps:
        scenarios = [scenario_of(cfg, name) for name in icfg.radio_maps]
        field = f"ImitationConfig.radio_maps={list(icfg.radio_maps)}"
    else:
        scenarios = [cfg if g == cfg.grid_cells else dataclasses.replace(cfg, grid_cells=g) for g in icfg.grid_cells]
        field = f"ImitationConfig.grid_cells={icfg.grid_cells}"
    if cfg.observation != "local" and any(s.grid_cells != cfg.grid_cells for s in scenarios):
        raise ValueError(f"{field}: training on grids other than the model's ({cfg.grid_cells} cells) needs "
                         "MUNConfig.observation='local' (a state of one shape on every grid)")
    return scenarios


class TrainingUD(NamedTuple):
    """One training UD: its scenario (an index into :func:`training_scenarios`), users, fleet, start.

    :param scenario: index of its scenario
    :param users: ``(U, 2)`` positions (m)
    :param n_uavs: its UAV count
    :param start: ``(n_uavs, 2)`` start positions (grid indices)
    """

    scenario: int
    users: np.ndarray
    n_uavs: int
    start: np.ndarray


def draw_training_ud(rng: np.random.Generator, scenarios: Sequence[MUNConfig], icfg: ImitationConfig) -> TrainingUD:
    """A training UD of the broad stream: a scenario uniformly (no draw when there is one), a
    stream UD on its square, a fleet of :meth:`ImitationConfig.fleet_sizes` uniformly, distinct
    random starts.

    :param rng: the UD's generator (:func:`sb3_mun.uds.stream_rng`)
    :param scenarios: :func:`training_scenarios`
    :param icfg: the loop's settings
    """
    s = int(rng.integers(len(scenarios))) if len(scenarios) > 1 else 0
    cfg = scenarios[s]
    fleets = icfg.fleet_sizes(cfg.grid_cells, cfg.cell_m)
    users, _ = sample_stream_ud(rng, cfg, min_users=max(fleets))
    n = int(fleets[int(rng.integers(len(fleets)))])
    return TrainingUD(s, users, n, random_start_positions(rng, n, cfg.grid_m))
