"""``"static"``: nobody moves."""

from __future__ import annotations

from typing import Dict

import numpy as np

from sb3_mun.core.mobility.base import UserMobility


class StaticMobility(UserMobility):
    """Nobody moves: positions are the same at every step (churn still adds and removes
    users).

    :param churn: arrivals and departures
    """

    name = "static"

    def _new_users(self, xy: np.ndarray) -> Dict[str, np.ndarray]:
        return {"positions": xy.copy(), "speeds_mps": np.zeros(len(xy))}

    def _move(self, dt_s: float) -> Dict[str, np.ndarray]:
        return {}
