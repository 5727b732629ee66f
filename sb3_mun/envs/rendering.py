"""Matplotlib drawing of a deployment: heatmap, users coloured by serving UAV, UAVs and
their coverage circles. Shared by the env's ``render`` and the evaluation figures."""

from __future__ import annotations

from typing import Optional

import numpy as np

from sb3_mun.config import MUNConfig


def draw_deployment(ax, cfg: MUNConfig, users_xy: np.ndarray, uavs_xy: np.ndarray,
                    serving: Optional[np.ndarray] = None, heatmap: Optional[np.ndarray] = None,
                    title: Optional[str] = None, trajectories: Optional[np.ndarray] = None,
                    uav_colours: Optional[np.ndarray] = None) -> None:
    """Draw one deployment on a matplotlib axis.

    :param ax: the axis
    :param cfg: the scenario
    :param users_xy: user positions ``(U, 2)`` (m)
    :param uavs_xy: UAV positions ``(I, 2)`` (m)
    :param serving: serving UAV per user ``(U,)`` (-1 unserved), for colours
    :param heatmap: a ``[x, y]`` map drawn underneath (any resolution covering the area)
    :param title: axis title
    :param trajectories: UAV paths ``(T + 1, I, 2)`` (m), drawn as lines
    :param uav_colours: colour number of each UAV ``(I,)`` (default ``0 .. I - 1``), so a UAV
        keeps its colour while the fleet changes
    """
    import matplotlib.pyplot as plt

    side = cfg.side_m
    n_uavs = len(uavs_xy)
    numbers = np.arange(max(n_uavs, 1)) if uav_colours is None else np.asarray(uav_colours)
    colours = plt.get_cmap("tab10")(numbers % 10)
    if heatmap is not None:
        ax.imshow(np.asarray(heatmap).T, origin="lower", extent=(0, side, 0, side),
                  cmap="Greys", alpha=0.6, interpolation="bilinear")
    ticks = np.arange(cfg.grid_m) * cfg.cell_m
    ax.set_xticks(ticks, minor=True)
    ax.set_yticks(ticks, minor=True)
    ax.grid(which="minor", color="0.85", linewidth=0.5)
    if serving is None:
        serving = np.full(len(users_xy), -1)
    unserved = serving < 0
    ax.scatter(users_xy[unserved, 0], users_xy[unserved, 1], s=10, c="0.4", marker="x",
               linewidths=0.8, label="unserved")
    for i in range(n_uavs):
        mine = serving == i
        if mine.any():
            ax.scatter(users_xy[mine, 0], users_xy[mine, 1], s=12, color=colours[i])
    if trajectories is not None:
        for i in range(n_uavs):
            ax.plot(trajectories[:, i, 0], trajectories[:, i, 1], "-", color=colours[i], alpha=0.7)
            ax.plot(trajectories[0, i, 0], trajectories[0, i, 1], "o", mfc="none", color=colours[i])
    r = cfg.coverage_radius_m
    for i, (x, y) in enumerate(uavs_xy):
        ax.add_patch(plt.Circle((x, y), r, fill=False, color=colours[i], linewidth=1.5))
        ax.plot(x, y, marker="^", markersize=9, color=colours[i], markeredgecolor="k")
    ax.set_xlim(-0.02 * side, 1.02 * side)
    ax.set_ylim(-0.02 * side, 1.02 * side)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(title, fontsize=9)


def figure_to_rgb(fig) -> np.ndarray:
    """Rasterise a matplotlib figure to an ``(H, W, 3)`` uint8 array.

    :param fig: the figure (drawn with the Agg canvas)
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
