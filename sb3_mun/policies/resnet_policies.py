"""SB3 policies with :class:`~sb3_mun.policies.ResNetExtractor` wired in, for any SB3 project.

``DQN(ResNetDQNPolicy, env)`` or ``PPO(ResNetActorCriticPolicy, env)`` is SB3's ``CnnPolicy``
with ``features_extractor_class=ResNetExtractor``, the ``"cpu"`` preset's extractor arguments
(:data:`~sb3_mun.policies.ARCH_PRESETS`) and ``normalize_images=False`` (observations are
floats already in ``[0, 1]``, not bytes); any of them can still be passed in ``policy_kwargs``,
and ``features_extractor_kwargs`` given there refine the preset's. In rl-baselines3-zoo, which
imports a policy named by a dotted path::

    python -m rl_zoo3.train --algo dqn --env MyGrid-v0 \\
        -params policy:"'sb3_mun.policies.ResNetDQNPolicy'"
"""

from __future__ import annotations

from typing import Any, Dict

from stable_baselines3.common.policies import ActorCriticCnnPolicy
from stable_baselines3.dqn.policies import CnnPolicy as DQNCnnPolicy

from sb3_mun.policies.resnet import ResNetExtractor, arch_kwargs

#: the architecture preset of the pre-wired policies
DEFAULT_ARCH = "cpu"


def _resnet_defaults(kwargs: Dict[str, Any]) -> Dict[str, Any]:
    """``kwargs`` with the ResNet extractor, the preset's arguments and ``normalize_images=False``
    where they are not given."""
    out = dict(kwargs)
    out.setdefault("features_extractor_class", ResNetExtractor)
    if out["features_extractor_class"] is ResNetExtractor:
        out["features_extractor_kwargs"] = {**arch_kwargs(DEFAULT_ARCH), **(out.get("features_extractor_kwargs") or {})}
    out.setdefault("normalize_images", False)
    return out


class ResNetDQNPolicy(DQNCnnPolicy):
    """SB3's DQN ``CnnPolicy`` over a :class:`~sb3_mun.policies.ResNetExtractor` (``"cpu"``
    preset), ``normalize_images=False``.

    :param observation_space: channel-first ``Box(C, H, W)``
    :param action_space: ``Discrete``
    :param lr_schedule: learning-rate schedule (SB3 passes it)
    :param kwargs: as SB3's DQN ``CnnPolicy``
    """

    def __init__(self, observation_space, action_space, lr_schedule, **kwargs) -> None:
        super().__init__(observation_space, action_space, lr_schedule, **_resnet_defaults(kwargs))


class ResNetActorCriticPolicy(ActorCriticCnnPolicy):
    """SB3's actor-critic ``CnnPolicy`` (PPO, A2C) over a
    :class:`~sb3_mun.policies.ResNetExtractor` (``"cpu"`` preset), ``normalize_images=False``.

    :param observation_space: channel-first ``Box(C, H, W)``
    :param action_space: any action space of SB3's actor-critic policies
    :param lr_schedule: learning-rate schedule (SB3 passes it)
    :param kwargs: as SB3's ``ActorCriticCnnPolicy``
    """

    def __init__(self, observation_space, action_space, lr_schedule, **kwargs) -> None:
        super().__init__(observation_space, action_space, lr_schedule, **_resnet_defaults(kwargs))
