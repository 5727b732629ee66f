"""The aggregated data set of DAgger: labelled states, stored compactly and saved with the
run's checkpoints."""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.core.observation import local_window_batch, observation_shape

#: the arrays of a sample, in order: UD index, padded positions, UAV count, which UAV, correct moves
_FIELDS = ("ud", "positions", "n_uavs", "agent", "labels")


class LabelledStates:
    """The aggregated data set: per sample a UD, the UAV positions, which UAV, correct moves.

    Observations are rebuilt per minibatch from the UD's map (:meth:`observations`), so a
    sample costs a few bytes per UAV instead of a float32 state. Under
    ``cfg.observation="grid"`` every UD lies on ``cfg``'s grid; under ``"local"`` the UDs may
    lie on grids of any size (the windows have one shape).

    :param cfg: the states' observation (``observation``, ``local_radius``, ``coarse_cells``;
        under ``"grid"`` also the grid)
    :param max_samples: samples kept (oldest dropped first)
    :param max_uavs: the largest fleet of a sample (positions are padded to it)
    """

    def __init__(self, cfg: MUNConfig, max_samples: int, max_uavs: int) -> None:
        if not (isinstance(max_uavs, int) and max_uavs >= 1):
            raise ValueError(f"max_uavs={max_uavs!r}: must be an int >= 1")
        self.cfg = cfg
        self.local = cfg.observation == "local"
        self.shape = observation_shape(cfg)
        self.max_samples = max_samples
        self.max_uavs = max_uavs
        self.maps: List[np.ndarray] = []
        self._chunks: List[Tuple[np.ndarray, ...]] = []
        self._cat: Optional[Tuple[np.ndarray, ...]] = None
        self._packed: Optional[Tuple[np.ndarray, ...]] = None  # self.maps packed, rebuilt after add_map

    def add_map(self, obs_map: np.ndarray) -> int:
        """Register a UD's state channel 0 (``(M, M)``); returns its index."""
        obs_map = np.asarray(obs_map, dtype=np.float32)
        if obs_map.ndim != 2 or obs_map.shape[0] != obs_map.shape[1]:
            raise ValueError(f"obs_map has shape {obs_map.shape}, expected (M, M)")
        if not self.local and obs_map.shape[0] != self.cfg.grid_m:
            raise ValueError(f"obs_map is {obs_map.shape[0]}x{obs_map.shape[0]}; the whole-area states of this "
                             f"data set are {self.cfg.grid_m}x{self.cfg.grid_m}")
        self.maps.append(obs_map)
        self._packed = None
        return len(self.maps) - 1

    def add_episode(self, ud: int, positions: np.ndarray, labels: np.ndarray) -> None:
        """Add every UAV of every step of one episode.

        :param ud: index of the UD's map
        :param positions: ``(T, I, 2)`` positions of the labelled steps
        :param labels: ``(T, I, 5)`` correct moves
        """
        t_steps, n_uavs, _ = positions.shape
        if n_uavs > self.max_uavs:
            raise ValueError(f"an episode of {n_uavs} UAVs; this data set holds fleets of at most {self.max_uavs}")
        padded = np.full((t_steps, self.max_uavs, 2), -1, dtype=np.int16)
        padded[:, :n_uavs] = positions
        pos = np.repeat(padded, n_uavs, axis=0)  # (T * I, MAX, 2)
        agent = np.tile(np.arange(n_uavs, dtype=np.int16), t_steps)
        self._chunks.append((np.full(t_steps * n_uavs, ud, dtype=np.int32), pos,
                             np.full(t_steps * n_uavs, n_uavs, dtype=np.int16), agent,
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
        """A random minibatch: ``(observations (B, *shape) float32, labels (B, 5) bool)``."""
        ud, pos, n, agent, labels = self._arrays()
        idx = rng.integers(len(ud), size=batch_size)
        return self.observations(ud[idx], pos[idx], n[idx], agent[idx]), labels[idx]

    def _maps_packed(self) -> Tuple[np.ndarray, ...]:
        if self._packed is None:
            sides = np.array([mp.shape[0] for mp in self.maps], dtype=np.int64)
            offsets = np.concatenate([[0], np.cumsum(sides * sides)[:-1]]).astype(np.int64)
            flat = np.concatenate([mp.ravel() for mp in self.maps]) if self.maps else np.zeros(0, np.float32)
            stacked = np.stack(self.maps) if self.maps and not self.local else None
            self._packed = (flat, offsets, sides, stacked)
        return self._packed

    def observations(self, ud: np.ndarray, pos: np.ndarray, n: np.ndarray, agent: np.ndarray) -> np.ndarray:
        """The states of samples (as the env's: :func:`sb3_mun.core.observation.position_channels`
        or :func:`sb3_mun.core.observation.local_windows`)."""
        flat, offsets, sides, stacked = self._maps_packed()
        if self.local:
            return local_window_batch(flat, offsets, sides, ud.astype(np.int64), pos.astype(np.int64),
                                      n.astype(np.int64), agent.astype(np.int64), self.cfg.local_radius,
                                      self.cfg.coarse_cells)
        m = self.cfg.grid_m
        b = len(ud)
        obs = np.zeros((b, 3, m, m), dtype=np.float32)
        obs[:, 0] = stacked[ud]
        rows = np.arange(b)
        own = pos[rows, agent].astype(np.int64)
        obs[rows, 1, own[:, 0], own[:, 1]] = 1.0
        for s in range(self.max_uavs):
            valid = s < n
            if not valid.any():
                break
            p = pos[valid, s].astype(np.int64)
            np.add.at(obs, (rows[valid], 2, p[:, 0], p[:, 1]), 1.0)
        return obs

    def state_dict(self) -> Dict[str, np.ndarray]:
        """The data set as arrays (what :meth:`load_state_dict` takes back)."""
        flat, _, sides, _ = self._maps_packed()
        out: Dict[str, np.ndarray] = {"maps_flat": flat, "map_sides": sides}
        if self._chunks:
            out.update(zip(_FIELDS, self._arrays()))
        return out

    def load_state_dict(self, state: Dict[str, np.ndarray]) -> None:
        """Replace the data set by a saved one (:meth:`state_dict`).

        :param state: the arrays
        """
        flat = np.asarray(state["maps_flat"], dtype=np.float32)
        sides = np.asarray(state["map_sides"], dtype=np.int64)
        if int((sides * sides).sum()) != flat.size:
            raise ValueError(f"saved maps hold {flat.size} values, their sides {sides.tolist()[:5]}... "
                             f"{int((sides * sides).sum())}")
        self.maps = []
        start = 0
        for m in sides:
            self.add_map(flat[start:start + m * m].reshape(m, m))
            start += m * m
        self._chunks = [tuple(np.asarray(state[k]) for k in _FIELDS)] if "ud" in state else []
        if self._chunks and self._chunks[0][1].shape[1] != self.max_uavs:
            raise ValueError(f"saved positions are padded to {self._chunks[0][1].shape[1]} UAVs, this data set "
                             f"to {self.max_uavs}")
        self._cat = None

    def save(self, path: Path) -> None:
        """Write :meth:`state_dict` to an ``.npz`` file (not atomic: the caller writes to a
        temporary path and renames).

        :param path: the file
        """
        with open(path, "wb") as f:
            np.savez(f, **self.state_dict())

    @classmethod
    def load(cls, path: Path, cfg: MUNConfig, max_samples: int, max_uavs: int) -> "LabelledStates":
        """A data set saved by :meth:`save`.

        :param path: the ``.npz`` file
        :param cfg: the states' observation
        :param max_samples: samples kept
        :param max_uavs: the largest fleet of a sample
        """
        data = cls(cfg, max_samples, max_uavs)
        with np.load(path) as z:
            data.load_state_dict({k: z[k] for k in z.files})
        return data
