"""SB3's DQN with an optional bfloat16 autocast of the gradient updates, a constructor with the
ResNet Q-network, and the SB3 warnings this package's DQN set-up triggers on purpose."""

from __future__ import annotations

import contextlib
import warnings
from typing import Any, Dict, Iterator, Optional

import torch
from stable_baselines3 import DQN

from sb3_mun.config import MUNConfig
from sb3_mun.envs.vec_env import make_vec_env
from sb3_mun.policies import ResNetExtractor

AMP_MODES = (None, "bf16")


@contextlib.contextmanager
def intended_dqn_warnings() -> Iterator[None]:
    """Silence the SB3 warnings that creating or loading this package's DQN gives by design:

    - ``target_update_interval=1`` with many sub-envs: "after every vec step" on purpose
      (``sb3_mun/hyperparams/dqn.yml``);
    - ``n_steps`` "is ignored" because of a custom ``replay_buffer_class``: the n-step
      buffers (``symmetry_augment``, ``replay_obs_dtype``) take ``n_steps`` themselves, and
      a loaded model's saved buffer kwargs carry it.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="The number of environments used is greater")
        warnings.filterwarnings("ignore", message=".*n_steps.*is ignored")
        yield


class MUNDQN(DQN):
    """:class:`stable_baselines3.DQN` plus ``amp``: ``None`` (fp32) or ``"bf16"``.

    With ``amp="bf16"`` each ``train()`` call (target and online forward passes, Huber
    loss, backward) runs under ``torch.autocast(dtype=torch.bfloat16)``; weights, optimizer
    state and action selection stay fp32. Everything else is SB3's DQN unchanged.
    """

    amp: Optional[str] = None

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        if self.amp not in AMP_MODES:
            raise ValueError(f"amp={self.amp!r}: expected one of {AMP_MODES}")
        if self.amp == "bf16":
            with torch.autocast(device_type=self.device.type, dtype=torch.bfloat16):
                return super().train(gradient_steps, batch_size)
        return super().train(gradient_steps, batch_size)


def build_dqn(cfg: MUNConfig, extractor_kwargs: Dict[str, Any], seed: int, device: str = "cpu",
              dqn_kwargs: Optional[Dict[str, Any]] = None, env: Any = None) -> MUNDQN:
    """A new :class:`MUNDQN` with the ResNet Q-network (``CnnPolicy``) for ``cfg``'s observations.

    :param cfg: the model's scenario (its ``n_uavs`` sets the space's bound of channel 2)
    :param extractor_kwargs: :class:`~sb3_mun.policies.ResNetExtractor` arguments
    :param seed: seed
    :param device: torch device
    :param dqn_kwargs: other DQN arguments
    :param env: the training env (default: a one-copy vec env of ``cfg``, for the spaces)
    """
    env = env if env is not None else make_vec_env(cfg, n_envs=1, seed=seed)
    kwargs = dict(buffer_size=1, learning_starts=0)
    kwargs.update(dqn_kwargs or {})
    policy_kwargs = dict(features_extractor_class=ResNetExtractor,
                         features_extractor_kwargs=dict(extractor_kwargs), normalize_images=False)
    with intended_dqn_warnings():
        return MUNDQN("CnnPolicy", env, seed=seed, device=device, policy_kwargs=policy_kwargs,
                      verbose=0, **kwargs)
