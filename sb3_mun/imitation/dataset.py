"""The aggregated data set of DAgger: labelled states, stored compactly and saved with the
run's checkpoints."""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from sb3_mun.imitation.config import MAX_UAVS

#: the arrays of a sample, in order: UD index, padded positions, UAV count, which UAV, correct moves
_FIELDS = ("ud", "positions", "n_uavs", "agent", "labels")


class LabelledStates:
    """The aggregated data set: per sample a UD, the UAV positions, which UAV, correct moves.

    Observations are rebuilt per minibatch from the UD's map (:meth:`observations`), so a
    sample costs 25 bytes instead of a float32 ``(3, M, M)`` state.

    :param grid_m: intersections per side ``M``
    :param max_samples: samples kept (oldest dropped first)
    """

    def __init__(self, grid_m: int, max_samples: int) -> None:
        self.grid_m = grid_m
        self.max_samples = max_samples
        self.maps: List[np.ndarray] = []
        self._chunks: List[Tuple[np.ndarray, ...]] = []
        self._cat: Optional[Tuple[np.ndarray, ...]] = None
        self._maps_arr: Optional[np.ndarray] = None  # self.maps stacked, rebuilt after add_map

    def add_map(self, obs_map: np.ndarray) -> int:
        """Register a UD's state channel 0; returns its index."""
        self.maps.append(np.asarray(obs_map, dtype=np.float32))
        self._maps_arr = None
        return len(self.maps) - 1

    def add_episode(self, ud: int, positions: np.ndarray, labels: np.ndarray) -> None:
        """Add every UAV of every step of one episode.

        :param ud: index of the UD's map
        :param positions: ``(T, I, 2)`` positions of the labelled steps
        :param labels: ``(T, I, 5)`` correct moves
        """
        t_steps, n_uavs, _ = positions.shape
        padded = np.full((t_steps, MAX_UAVS, 2), -1, dtype=np.int8)
        padded[:, :n_uavs] = positions
        pos = np.repeat(padded, n_uavs, axis=0)  # (T * I, MAX, 2)
        agent = np.tile(np.arange(n_uavs, dtype=np.int8), t_steps)
        self._chunks.append((np.full(t_steps * n_uavs, ud, dtype=np.int32), pos,
                             np.full(t_steps * n_uavs, n_uavs, dtype=np.int8), agent,
                             labels.reshape(-1, labels.shape[-1]).astype(bool)))
        self._cat = None

    def __len__(self) -> int:
        return sum(len(c[0]) for c in self._chunks)

    def _arrays(self) -> Tuple[np.ndarray, ...]:
        if self._cat is None:
            cat = tuple(np.concatenate([c[k] for c in self._chunks]) for k in range(5))
            if len(cat[0]) > self.max_samples:
                cat = tuple(a[-self.max_samples:] for a in cat)
            self._chunks = [cat]
            self._cat = cat
        return self._cat

    def sample(self, batch_size: int, rng: np.random.Generator) -> Tuple[np.ndarray, np.ndarray]:
        """A random minibatch: ``(observations (B, 3, M, M) float32, labels (B, 5) bool)``."""
        ud, pos, n, agent, labels = self._arrays()
        idx = rng.integers(len(ud), size=batch_size)
        return self.observations(ud[idx], pos[idx], n[idx], agent[idx]), labels[idx]

    def observations(self, ud: np.ndarray, pos: np.ndarray, n: np.ndarray, agent: np.ndarray) -> np.ndarray:
        """The 3-channel states of samples (as :func:`sb3_mun.core.observation.position_channels`)."""
        m = self.grid_m
        b = len(ud)
        if self._maps_arr is None:
            self._maps_arr = np.stack(self.maps)
        obs = np.zeros((b, 3, m, m), dtype=np.float32)
        obs[:, 0] = self._maps_arr[ud]
        rows = np.arange(b)
        own = pos[rows, agent].astype(np.int64)
        obs[rows, 1, own[:, 0], own[:, 1]] = 1.0
        for s in range(MAX_UAVS):
            valid = s < n
            if not valid.any():
                break
            p = pos[valid, s].astype(np.int64)
            np.add.at(obs, (rows[valid], 2, p[:, 0], p[:, 1]), 1.0)
        return obs

    def state_dict(self) -> Dict[str, np.ndarray]:
        """The data set as arrays (what :meth:`load_state_dict` takes back)."""
        out: Dict[str, np.ndarray] = {"maps": np.stack(self.maps) if self.maps else
                                      np.zeros((0, self.grid_m, self.grid_m), dtype=np.float32)}
        if self._chunks:
            out.update(zip(_FIELDS, self._arrays()))
        return out

    def load_state_dict(self, state: Dict[str, np.ndarray]) -> None:
        """Replace the data set by a saved one (:meth:`state_dict`).

        :param state: the arrays
        """
        maps = np.asarray(state["maps"], dtype=np.float32)
        if maps.ndim != 3 or maps.shape[1:] != (self.grid_m, self.grid_m):
            raise ValueError(f"saved maps have shape {maps.shape}, not (n, {self.grid_m}, {self.grid_m})")
        self.maps = list(maps)
        self._maps_arr = None
        self._chunks = [tuple(np.asarray(state[k]) for k in _FIELDS)] if "ud" in state else []
        self._cat = None

    def save(self, path: Path) -> None:
        """Write :meth:`state_dict` to an ``.npz`` file (not atomic: the caller writes to a
        temporary path and renames).

        :param path: the file
        """
        with open(path, "wb") as f:
            np.savez(f, **self.state_dict())

    @classmethod
    def load(cls, path: Path, grid_m: int, max_samples: int) -> "LabelledStates":
        """A data set saved by :meth:`save`.

        :param path: the ``.npz`` file
        :param grid_m: intersections per side
        :param max_samples: samples kept
        """
        data = cls(grid_m, max_samples)
        with np.load(path) as z:
            data.load_state_dict({k: z[k] for k in z.files})
        return data
