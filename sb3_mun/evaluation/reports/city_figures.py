"""Figures of the city benchmark: a scene's buildings, a UD's users in its streets, the UAVs a
policy placed and the users each one serves, at every altitude of the committed tables."""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from sb3_mun.common.files import PathLike
from sb3_mun.evaluation.cells import model_cell_cfg
from sb3_mun.evaluation.reports.figures import _new_figure, save_png
from sb3_mun.uds import benchmark_pool


def city_figure(model, cfgs: Sequence, path: PathLike, ud_index: int = 0, name: Optional[str] = None) -> Path:
    """One panel per scenario (a scene at each altitude,
    :func:`sb3_mun.evaluation.benchmarks.cities.scene_cfg`): the ground mask (buildings dark), a
    UD's users coloured by their serving UAV (unserved: black crosses), the policy's final UAVs
    with their coverage discs, and in the title its served users against greedy's under the
    ray-traced channel.

    :param model: a :class:`~sb3_mun.evaluation.loading.LoadedModel`
    :param cfgs: ``MUNConfig(channel="radio_map")`` scenarios; the UD is of each one's ``ud_family``
    :param path: the ``.png``
    :param ud_index: the UD of the family's test pool over the scene
    :param name: the policy's name in the titles (default the model's)
    """
    from sb3_mun.core.radio_map import table_of
    from sb3_mun.evaluation.rollout import rollout
    from sb3_mun.placements.baselines import greedy_positions, placement_served

    name = name or model.name
    fig = _new_figure(5.2 * len(cfgs), 5.4)
    for k, cfg in enumerate(cfgs):
        scene, alt = cfg.radio_map, cfg.altitude_m
        users = benchmark_pool(cfg.ud_family, ud_index + 1, cfg=cfg, min_users=cfg.n_uavs)[ud_index]
        play = model_cell_cfg(model.cfg, cfg)
        episode = rollout(model.model, play, users)
        greedy = placement_served(users, greedy_positions(users, cfg), cfg)
        table = table_of(cfg)
        ax = fig.add_subplot(1, len(cfgs), k + 1)
        side = cfg.side_m
        ax.imshow(np.where(table.ground.T, 1.0, 0.35), origin="lower", extent=(0, side, 0, side), cmap="gray",
                  vmin=0.0, vmax=1.0, interpolation="nearest")
        served = episode.serving >= 0
        ax.scatter(*users[~served].T, marker="x", s=10, c="black", linewidths=0.8, label="unserved")
        colours = [f"C{i % 10}" for i in range(cfg.n_uavs)]
        ax.scatter(*users[served].T, s=9, c=[colours[i] for i in episode.serving[served]], label="served")
        uavs = episode.positions[-1] * cfg.cell_m
        for i, (x, y) in enumerate(uavs):
            ax.add_patch(_circle((x, y), cfg.coverage_radius_m, colours[i]))
        ax.scatter(*uavs.T, marker="^", s=60, c=colours[:len(uavs)], edgecolors="black", zorder=3, label="UAV")
        ax.set_xlim(0, side)
        ax.set_ylim(0, side)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"{scene}, {alt:g} m, {cfg.n_uavs} UAVs: {name} serves {episode.final_served} of {len(users)}\n"
                     f"(greedy on the ray-traced map: {greedy})", fontsize=9)
        if k == 0:
            ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    return save_png(fig, path)


def _circle(centre, radius: float, colour: str):
    from matplotlib.patches import Circle

    return Circle(centre, radius, fill=False, edgecolor=colour, linewidth=1.2)
