"""Policies and features extractors: the ResNet extractor, SB3 policies with it, and the square
area's symmetries acting on states and moves."""

from sb3_mun.policies.resnet import ARCH_PRESETS, BasicBlock, ResNetExtractor, arch_kwargs, looks_channels_last
from sb3_mun.policies.resnet_policies import ResNetActorCriticPolicy, ResNetDQNPolicy

__all__ = ["ARCH_PRESETS", "BasicBlock", "ResNetActorCriticPolicy", "ResNetDQNPolicy", "ResNetExtractor",
           "arch_kwargs", "looks_channels_last"]
