"""Policies and features extractors."""

from sb3_mun.policies.resnet import ARCH_PRESETS, BasicBlock, ResNetExtractor, arch_kwargs

__all__ = ["ARCH_PRESETS", "BasicBlock", "ResNetExtractor", "arch_kwargs"]
