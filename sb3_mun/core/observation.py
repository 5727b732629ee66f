"""Each UAV's state: the UD map (channel 0), its own position (1) and all UAV positions (2),
as ``(I, 3, M, M)`` float32, channel-first, index ``[x, y]``."""

from __future__ import annotations

from typing import Tuple

import numba as nb
import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.core.heatmap import density_map, user_counts


def observation_map(users_xy: np.ndarray, cfg: MUNConfig) -> Tuple[np.ndarray, np.ndarray]:
    """State channel 0 and the density used by the reward, for one UD.

    ``"heatmap"`` mode: the density ``H2`` (:func:`density_map`, sums to ``U``); channel 0 is
    ``H2 / max(H2)``. ``"non_hm"`` mode: users per intersection cell; channel 0 is the counts
    divided by their maximum. Both channels lie in ``[0, 1]``, so the ablation isolates the
    smoothing and the density reward, not the input scale.

    :param users_xy: user positions ``(U, 2)`` (m)
    :param cfg: the scenario
    :return: ``(channel0, density)``, each ``(M, M)``
    """
    dens = density_map(users_xy, cfg) if cfg.reward_mode == "heatmap" else user_counts(users_xy, cfg)
    peak = dens.max()
    return (dens / peak if peak > 0 else dens), dens


@nb.njit(cache=True)
def position_channels(obs_map: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """The ``(I, 3, M, M)`` float32 observations: map, own one-hot, UAV counts.

    :param obs_map: ``(M, M)`` channel 0
    :param positions: UAV grid indices ``(I, 2)``
    """
    n = positions.shape[0]
    m = obs_map.shape[0]
    obs = np.zeros((n, 3, m, m), dtype=np.float32)
    counts = np.zeros((m, m), dtype=np.float32)
    for i in range(n):
        counts[positions[i, 0], positions[i, 1]] += 1.0
    for i in range(n):
        obs[i, 0] = obs_map
        obs[i, 1, positions[i, 0], positions[i, 1]] = 1.0
        obs[i, 2] = counts
    return obs
