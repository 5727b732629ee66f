"""Users in streets: under a radio map (``MUNConfig(channel="radio_map")``, ``radio_map_users=
"streets"``, the default) a UD's users stand outside every building footprint.

A family draws its users as everywhere else; each user it puts in a ground cell inside a
footprint moves to the nearest street cell of the table's ground mask (the nearest by the
cells' centres, :func:`scipy.ndimage.distance_transform_edt`), at the same offset within the
cell. The draws of the generator are those of the family, so a pool's UD ``k`` is the same UD
with and without the streets, its indoor users moved; the heatmap is computed from the moved
users as from any UD.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from scipy.ndimage import distance_transform_edt

if TYPE_CHECKING:  # pragma: no cover
    from sb3_mun.config import MUNConfig


def on_streets(cfg: "MUNConfig") -> bool:
    """Whether a scenario's users stand in streets (a radio map with ``radio_map_users="streets"``)."""
    return cfg.channel == "radio_map" and cfg.radio_map_users == "streets"


@functools.lru_cache(maxsize=None)
def _nearest_street(path: Path, mtime_ns: int):
    from sb3_mun.core.radio_map import load

    ground = load(path).ground
    if not ground.any():
        raise ValueError(f"{path}: the ground mask has no street cell")
    _, (ix, iy) = distance_transform_edt(~ground, return_indices=True)
    return ix, iy


def to_streets(cfg: "MUNConfig", users_xy: np.ndarray) -> np.ndarray:
    """A UD with its indoor users moved to the nearest street cell (unchanged when the scenario
    has no streets, :func:`on_streets`).

    :param cfg: the scenario
    :param users_xy: ``(U, 2)`` positions (m) inside the area
    :return: ``(U, 2)`` positions (m), every one in a street cell
    """
    if not on_streets(cfg):
        return users_xy
    from sb3_mun.core.radio_map import table_of

    table = table_of(cfg)
    ix, iy = _nearest_street(table.path, table.path.stat().st_mtime_ns)
    g = float(table.meta["ground_cell_m"])
    n = table.ground.shape[0]
    users = np.asarray(users_xy, dtype=np.float64)
    cell = np.clip(np.floor(users / g).astype(np.int64), 0, n - 1)
    offset = users - cell * g
    target = np.stack([ix[cell[:, 0], cell[:, 1]], iy[cell[:, 0], cell[:, 1]]], axis=1)
    return target * g + offset
