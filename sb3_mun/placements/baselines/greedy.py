"""The greedy placement: UAVs added one at a time, each where it adds the most served users."""

from __future__ import annotations

import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.placements.baselines.search import _check_room, _check_seed, _Problem


def greedy_positions(users_xy: np.ndarray, cfg: MUNConfig, seed: int = 0) -> np.ndarray:
    """Greedy placement: UAVs added one at a time, each at the intersection where the
    placement so far serves the most users (the association with every UAV already placed,
    interference included; ties: lowest flat index ``x * M + y``). Distinct intersections.

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :param seed: RB seed of the scoring under ``rb_model="random"`` (see the module docstring)
    :return: ``(I, 2)`` int64 grid indices, in the order the UAVs were added
    """
    seed = _check_seed(seed)
    _check_room(cfg)
    prob = _Problem(users_xy, cfg, seed)
    return prob.grid[prob.greedy()].copy()
