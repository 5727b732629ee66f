"""Replay buffers of the DQN runs: observations stored as float16 (half the memory and checkpoint
size), and samples seen under a random symmetry of the square area.

``mun_v0``'s observations are a map in ``[0, 1]`` and small integers (a one-hot, UAV counts),
so float16 keeps the integers exactly and the map to a relative error of at most ``2**-11``.
The rounding happens once, when a transition is stored; samples are cast back to float32, and
a saved buffer holds exactly what the buffer in memory held, so a resumed run samples the same
observations as the run that saved it. Acting (``predict``) sees the env's float32
observations unchanged.
"""

from __future__ import annotations

from typing import Any, Dict, List

import numpy as np
import torch
from stable_baselines3.common.buffers import NStepReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize

from sb3_mun.policies.symmetry import ELEMENTS, check_spaces, symmetry_tables, transform_observations

#: storage dtypes of :class:`CompactNStepReplayBuffer`
OBS_DTYPES = ("float16", "float32")
_FLOAT16_MAX = float(np.finfo(np.float16).max)


class CompactNStepReplayBuffer(NStepReplayBuffer):
    """SB3's :class:`~stable_baselines3.common.buffers.NStepReplayBuffer` with observations
    stored as ``obs_dtype``.

    With ``"float16"`` the ``observations`` and ``next_observations`` arrays are float16 (for
    50,000 transitions of ``(3, 11, 11)`` observations: 73 MB instead of 145 MB), and the
    observations of a sample are float32 tensors as with SB3's buffer. ``add`` refuses
    observations beyond float16's range (65504) rather than storing ``inf``. With ``"float32"``
    it is SB3's buffer. With ``n_steps=1`` it is a one-step replay buffer.

    :param args: as :class:`~stable_baselines3.common.buffers.NStepReplayBuffer`
    :param obs_dtype: ``"float16"`` or ``"float32"`` (:data:`OBS_DTYPES`)
    :param kwargs: as :class:`~stable_baselines3.common.buffers.NStepReplayBuffer`
        (``n_steps``, ``gamma``, ...)
    """

    def __init__(self, *args, obs_dtype: str = "float16", **kwargs) -> None:
        if obs_dtype not in OBS_DTYPES:
            raise ValueError(f"obs_dtype={obs_dtype!r}: expected one of {OBS_DTYPES}")
        super().__init__(*args, **kwargs)
        self.obs_dtype = obs_dtype
        if obs_dtype == "float16":
            if not np.issubdtype(self.observation_space.dtype, np.floating):
                raise ValueError(f"obs_dtype='float16': the observations are {self.observation_space.dtype}, "
                                 "not floats; use obs_dtype='float32'")
            # np.zeros does not touch the pages: the float32 arrays SB3 made cost no memory
            self.observations = np.zeros(self.observations.shape, dtype=np.float16)
            self.next_observations = np.zeros(self.next_observations.shape, dtype=np.float16)

    def add(self, obs: np.ndarray, next_obs: np.ndarray, action: np.ndarray, reward: np.ndarray,
            done: np.ndarray, infos: List[Dict[str, Any]]) -> None:
        if self.observations.dtype == np.float16:
            for name, value in (("obs", obs), ("next_obs", next_obs)):
                peak = float(np.max(np.abs(value))) if np.size(value) else 0.0
                if not peak <= _FLOAT16_MAX:
                    raise ValueError(f"{name}: |value| up to {peak} does not fit the float16 replay "
                                     f"storage (max {_FLOAT16_MAX:g}); use replay_obs_dtype: float32")
        super().add(obs, next_obs, action, reward, done, infos)

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> ReplayBufferSamples:
        samples = super()._get_samples(batch_inds, env)
        if samples.observations.dtype.is_floating_point and samples.observations.element_size() < 4:
            samples = samples._replace(observations=samples.observations.float(),
                                       next_observations=samples.next_observations.float())
        return samples


class SymmetricNStepReplayBuffer(CompactNStepReplayBuffer):
    """SB3's :class:`~stable_baselines3.common.buffers.NStepReplayBuffer` whose samples are
    each seen under a random symmetry of the square area.

    Transitions are stored once, as collected (observations as ``obs_dtype``, see
    :class:`~sb3_mun.dqn.buffers.CompactNStepReplayBuffer`); at sampling time every
    transition of the batch draws one of the eight elements of D4 (uniformly, from numpy's
    global generator like SB3's own sampling) and its observation, next observation and action
    are transformed by it. Rewards, dones and discounts are invariant. With ``n_steps=1`` it
    is a one-step replay buffer. Observations must be channel-first squares ``(C, M, M)``
    whose every channel is a map over the grid (as ``mun_v0``'s are) and actions
    ``Discrete(5)`` in ``mun_v0``'s order.

    :param args: as :class:`~stable_baselines3.common.buffers.NStepReplayBuffer`
    :param obs_dtype: storage of the observations, ``"float32"`` (SB3's) or ``"float16"``
        (half the memory; ``train.py`` runs use it, ``replay_obs_dtype`` in the hyperparameters)
    :param kwargs: as :class:`~stable_baselines3.common.buffers.NStepReplayBuffer`
        (``n_steps``, ``gamma``, ...)
    """

    def __init__(self, *args, obs_dtype: str = "float32", **kwargs) -> None:
        super().__init__(*args, obs_dtype=obs_dtype, **kwargs)
        check_spaces(self.obs_shape, self.action_space, type(self).__name__)
        self._gather, self._action_perm = symmetry_tables(self.obs_shape[1], self.device)

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> ReplayBufferSamples:
        samples = super()._get_samples(batch_inds, env)
        elements = torch.as_tensor(np.random.randint(0, len(ELEMENTS), size=len(batch_inds)),
                                   device=self.device)
        return samples._replace(
            observations=transform_observations(samples.observations, self._gather, elements),
            next_observations=transform_observations(samples.next_observations, self._gather, elements),
            actions=self._transform_actions(samples.actions, elements))

    def _transform_actions(self, actions: torch.Tensor, elements: torch.Tensor) -> torch.Tensor:
        flat = actions.reshape(-1).long()
        return self._action_perm[elements, flat].reshape(actions.shape).to(actions.dtype)
