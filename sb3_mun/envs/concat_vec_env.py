"""Concatenate SB3 vec envs whose observations share a shape: one policy across UAV counts.

The shared-UAV vec env of a 3-UAV scenario and that of a 5-UAV scenario both hand out
``(3, M, M)`` observations and 5 moves, so one parameter-shared Q-network can drive both.
:class:`ConcatVecEnv` puts them side by side: sub-env ``j`` of part ``k`` is sub-env
``offset_k + j`` of the whole. SB3 has no such wrapper (``DummyVecEnv`` concatenates
single envs, not vec envs), hence this one.

Observation space: the element-wise union of the parts' boxes (the all-positions channel of
an ``I``-UAV env is bounded by ``I``, so the bounds differ across UAV counts); shapes and
dtypes must agree, and so must the action spaces.
"""

from __future__ import annotations

from typing import Any, Iterable, List, Optional, Sequence

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices


class ConcatVecEnv(VecEnv):
    """Several vec envs as one: their sub-envs concatenated in order.

    :param venvs: the parts; same observation shape and dtype, same action space
    :param copies: env copies of each part, for seeding: part ``k`` is seeded
        ``seed + sum(copies[:k])`` so its copies never share a seed with another part's
        (default: each part's ``n_copies`` attribute, else its ``num_envs``)
    """

    def __init__(self, venvs: Sequence[VecEnv], copies: Optional[Sequence[int]] = None) -> None:
        venvs = list(venvs)
        if not venvs:
            raise ValueError("venvs is empty: ConcatVecEnv needs at least one vec env")
        first = venvs[0]
        for k, v in enumerate(venvs[1:], start=1):
            if v.observation_space.shape != first.observation_space.shape:
                raise ValueError(f"venvs[{k}].observation_space.shape={v.observation_space.shape}: "
                                 f"must equal venvs[0]'s {first.observation_space.shape}")
            if v.observation_space.dtype != first.observation_space.dtype:
                raise ValueError(f"venvs[{k}].observation_space.dtype={v.observation_space.dtype}: "
                                 f"must equal venvs[0]'s {first.observation_space.dtype}")
            if v.action_space != first.action_space:
                raise ValueError(f"venvs[{k}].action_space={v.action_space}: must equal venvs[0]'s "
                                 f"{first.action_space}")
        if copies is None:
            copies = [int(getattr(v, "n_copies", v.num_envs)) for v in venvs]
        if len(copies) != len(venvs):
            raise ValueError(f"copies={list(copies)}: needs one entry per vec env ({len(venvs)})")
        self.venvs = venvs
        self.copies = [int(c) for c in copies]
        self.offsets = np.cumsum([0] + [v.num_envs for v in venvs]).tolist()
        low = np.min([v.observation_space.low for v in venvs], axis=0)
        high = np.max([v.observation_space.high for v in venvs], axis=0)
        space = gymnasium.spaces.Box(low, high, dtype=first.observation_space.dtype)
        self._actions: Optional[np.ndarray] = None
        super().__init__(int(self.offsets[-1]), space, first.action_space)

    # ----------------------------------------------------------------- helpers
    def _locate(self, indices: VecEnvIndices) -> List[tuple]:
        """``(part, local index)`` of each global index."""
        out = []
        for i in self._get_indices(indices):
            if not 0 <= i < self.num_envs:
                raise IndexError(f"sub-env index {i} out of range 0..{self.num_envs - 1}")
            k = int(np.searchsorted(self.offsets, i, side="right") - 1)
            out.append((k, i - self.offsets[k]))
        return out

    def _per_part(self, indices: VecEnvIndices, fn) -> List[Any]:
        located = self._locate(indices)
        results: List[Any] = [None] * len(located)
        for k in range(len(self.venvs)):
            mine = [(n, j) for n, (part, j) in enumerate(located) if part == k]
            if mine:
                values = fn(self.venvs[k], [j for _, j in mine])
                for (n, _), value in zip(mine, values):
                    results[n] = value
        return results

    # ----------------------------------------------------------------- VecEnv API
    def seed(self, seed: Optional[int] = None) -> List[Optional[int]]:
        """Seed part ``k`` with ``seed + sum(copies[:k])`` (applied at the next reset).

        :param seed: base seed; ``None`` draws one
        """
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        seeds: List[Optional[int]] = []
        first_copy = 0
        for venv, n in zip(self.venvs, self.copies):
            seeds.extend(venv.seed(seed + first_copy))
            first_copy += n
        return seeds

    def reset(self) -> np.ndarray:
        observations = [v.reset() for v in self.venvs]
        self.reset_infos = [dict(info) for v in self.venvs for info in v.reset_infos]
        return np.concatenate(observations, axis=0)

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        for k, venv in enumerate(self.venvs):
            venv.step_async(actions[self.offsets[k]:self.offsets[k + 1]])

    def step_wait(self):
        parts = [v.step_wait() for v in self.venvs]
        observations = np.concatenate([p[0] for p in parts], axis=0)
        rewards = np.concatenate([np.asarray(p[1], dtype=np.float32) for p in parts])
        dones = np.concatenate([np.asarray(p[2], dtype=bool) for p in parts])
        infos = [info for p in parts for info in p[3]]
        return observations, rewards, dones, infos

    def close(self) -> None:
        for v in self.venvs:
            v.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> List[Any]:
        return self._per_part(indices, lambda v, js: v.get_attr(attr_name, js))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._per_part(indices, lambda v, js: [v.set_attr(attr_name, value, js)] * len(js))

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None,
                   **method_kwargs) -> List[Any]:
        return self._per_part(indices, lambda v, js: v.env_method(method_name, *method_args,
                                                                   indices=js, **method_kwargs))

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> List[bool]:
        return self._per_part(indices, lambda v, js: v.env_is_wrapped(wrapper_class, js))

    def get_images(self) -> Sequence[Optional[np.ndarray]]:
        return [img for v in self.venvs for img in v.get_images()]

    def _get_indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, (int, np.integer)):
            return [int(indices)]
        return [int(i) for i in indices]
