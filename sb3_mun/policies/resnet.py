"""ResNet features extractor: the body of the paper's CNN-enhanced deep Q-network (CDQN).

Reusable in any SB3 algorithm over a channel-first image-like ``Box`` observation::

    DQN("CnnPolicy", env, policy_kwargs=dict(
        features_extractor_class=ResNetExtractor,
        features_extractor_kwargs=dict(channels=32, layers=1, blocks=2)))

or, with the ``"cpu"`` preset wired in, ``DQN(ResNetDQNPolicy, env)`` / ``PPO(ResNetActorCriticPolicy,
env)`` (:mod:`sb3_mun.policies.resnet_policies`).

BatchNorm and SB3's train/eval modes: SB3 calls ``policy.set_training_mode(True)`` only in
``train()`` (gradient updates: batch statistics, running statistics updated) and
``set_training_mode(False)`` for rollouts and ``predict`` (running statistics, so an action
does not depend on the rest of the batch). DQN builds ``q_net_target`` in eval mode and
never switches it; at every target update it copies BatchNorm running statistics with
``polyak_update(batch_norm_stats, batch_norm_stats_target, 1.0)`` beside the weights.
``tests/test_policies.py`` pins each of these.
"""

from __future__ import annotations

import warnings
from typing import Any, Dict, Optional, Tuple

import gymnasium as gym
import torch
from stable_baselines3.common.preprocessing import is_image_space_channels_first
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

#: named architectures (keyword arguments of :class:`ResNetExtractor`)
ARCH_PRESETS: Dict[str, Dict[str, Any]] = {
    # the paper's CDQN body: 64 channels, 3 layers x 6 blocks = 37 conv layers
    "paper": dict(channels=64, layers=3, blocks=6, features_dim=256, head_channels=None),
    # trains on 2 CPU cores: 16 channels, 1 layer x 2 blocks, 1x1 head to 8 maps (small
    # model: ~1 MB); 32 channels learned no better per step and ran ~2x slower here
    "cpu": dict(channels=16, layers=1, blocks=2, features_dim=256, head_channels=8),
    # the general policy (2-6 UAVs, any UD): 32 channels, 3 blocks, a 1x1 head to 16 maps and
    # two coordinate channels, so that a filter knows where on the area it looks (~2 MB)
    "general": dict(channels=32, layers=1, blocks=3, features_dim=256, head_channels=16,
                    coord_channels=True),
    # the size-agnostic general policy over the (6, 21, 21) window centred on its UAV
    # (MUNConfig(observation="local")): the general body without coordinate channels, since
    # the window is already centred on the UAV (~2 MB; about 1.5 ms per decision on one core)
    "local": dict(channels=32, layers=1, blocks=3, features_dim=256, head_channels=16),
}


def arch_kwargs(name: str) -> Dict[str, Any]:
    """Keyword arguments of a named architecture (``"paper"`` or ``"cpu"``).

    :param name: preset name
    """
    if name not in ARCH_PRESETS:
        raise ValueError(f"arch={name!r}: unknown architecture, expected one of {sorted(ARCH_PRESETS)}")
    return dict(ARCH_PRESETS[name])


def looks_channels_last(shape: Tuple[int, ...]) -> bool:
    """Whether a 3-D observation shape is clearly an image stored ``(H, W, C)``.

    SB3's heuristic (:func:`~stable_baselines3.common.preprocessing.is_image_space_channels_first`:
    the smallest dimension is the channels) says channel-last, the last dimension is smaller
    than both others and at most 4 (grey, RGB, RGBA, 4 stacked frames), and both others are
    at least 8. ``(3, 11, 11)`` (``mun_v0``), ``(4, 6, 8)`` or ``(5, 7, 4)`` are channel-first;
    ``(84, 84, 3)`` or ``(11, 11, 3)`` are channel-last.

    :param shape: the observation shape
    """
    if len(shape) != 3:
        return False
    with warnings.catch_warnings():  # SB3 warns when the middle dimension is the smallest
        warnings.simplefilter("ignore")
        sb3_first = is_image_space_channels_first(gym.spaces.Box(0.0, 1.0, tuple(shape)))
    h, w, c = shape
    return not sb3_first and c < min(h, w) and c <= 4 and min(h, w) >= 8


class BasicBlock(nn.Module):
    """Two 3x3 convs with BatchNorm and an identity skip (stride 1, padding 1).

    :param channels: feature maps in and out
    """

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(channels, channels, 3, padding=1, bias=False)
        self.bn1 = nn.BatchNorm2d(channels)
        self.conv2 = nn.Conv2d(channels, channels, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = torch.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return torch.relu(out + x)


class ResNetExtractor(BaseFeaturesExtractor):
    """ResNet body over a channel-first ``Box(C, H, W)``; any ``H, W >= 1`` (no strides).

    stem (conv3x3 + BN + ReLU to ``channels``) -> ``layers`` x ``blocks`` :class:`BasicBlock`
    -> optional 1x1 conv head (+ BN + ReLU) to ``head_channels`` -> flatten -> linear +
    ReLU to ``features_dim``. Defaults are the paper's (64 channels, 3 x 6 blocks).

    :param observation_space: channel-first float ``Box``
    :param features_dim: size of the output features
    :param channels: feature maps of every residual block
    :param layers: residual layers
    :param blocks: basic blocks per layer
    :param head_channels: maps of a 1x1 conv before flattening (``None``: flatten the
        ``channels`` maps directly); shrinks the linear layer, hence the saved model
    :param coord_channels: append two constant input channels, the row and column coordinate
        scaled to ``[-1, 1]`` (CoordConv), so that convolutions see absolute positions
    """

    def __init__(self, observation_space: gym.spaces.Box, features_dim: int = 256,
                 channels: int = 64, layers: int = 3, blocks: int = 6,
                 head_channels: Optional[int] = None, coord_channels: bool = False) -> None:
        if not isinstance(observation_space, gym.spaces.Box) or len(observation_space.shape) != 3:
            raise ValueError(
                f"ResNetExtractor needs a channel-first Box of shape (C, H, W), got {observation_space}; "
                "for image observations stored (H, W, C) wrap the env with VecTransposeImage")
        if looks_channels_last(observation_space.shape):
            h, w, c = observation_space.shape
            raise ValueError(
                f"ResNetExtractor needs channel-first observations (C, H, W); shape "
                f"{observation_space.shape} looks channel-last (H={h}, W={w}, C={c}) and would be read "
                f"as {h} channels of a {w}x{c} map: transpose it to {(c, h, w)}, e.g. wrap the vec env "
                "with stable_baselines3.common.vec_env.VecTransposeImage")
        for name, value in (("features_dim", features_dim), ("channels", channels)):
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"{name}={value!r}: must be an int >= 1")
        for name, value in (("layers", layers), ("blocks", blocks)):
            if not (isinstance(value, int) and value >= 0):
                raise ValueError(f"{name}={value!r}: must be an int >= 0")
        if head_channels is not None and not (isinstance(head_channels, int) and head_channels >= 1):
            raise ValueError(f"head_channels={head_channels!r}: must be None or an int >= 1")
        if not isinstance(coord_channels, bool):
            raise ValueError(f"coord_channels={coord_channels!r}: must be true or false")
        super().__init__(observation_space, features_dim)
        in_channels = observation_space.shape[0] + (2 if coord_channels else 0)
        self.coord_channels = coord_channels
        if coord_channels:
            h, w = observation_space.shape[1:]
            rows = torch.linspace(-1.0, 1.0, h).view(1, 1, h, 1).expand(1, 1, h, w)
            cols = torch.linspace(-1.0, 1.0, w).view(1, 1, 1, w).expand(1, 1, h, w)
            self.register_buffer("coords", torch.cat([rows, cols], dim=1).contiguous(), persistent=False)
        modules = [nn.Conv2d(in_channels, channels, 3, padding=1, bias=False),
                   nn.BatchNorm2d(channels), nn.ReLU()]
        modules += [BasicBlock(channels) for _ in range(layers * blocks)]
        if head_channels is not None:
            modules += [nn.Conv2d(channels, head_channels, 1, bias=False),
                        nn.BatchNorm2d(head_channels), nn.ReLU()]
        modules.append(nn.Flatten())
        self.cnn = nn.Sequential(*modules)
        with torch.no_grad():  # flattened size from one dummy pass, as SB3's NatureCNN
            n_flatten = self.cnn(self._inputs(torch.zeros((2, *observation_space.shape)))).shape[1]
        self.linear = nn.Sequential(nn.Linear(n_flatten, features_dim), nn.ReLU())

    def _inputs(self, observations: torch.Tensor) -> torch.Tensor:
        if not self.coord_channels:
            return observations
        coords = self.coords.to(dtype=observations.dtype).expand(observations.shape[0], -1, -1, -1)
        if observations.is_contiguous(memory_format=torch.channels_last):
            coords = coords.contiguous(memory_format=torch.channels_last)
        return torch.cat([observations, coords], dim=1)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return self.linear(self.cnn(self._inputs(observations)))
