"""Versioned entry point, PettingZoo style: ``from sb3_mun.envs import mun_v0``."""

from __future__ import annotations

from typing import Any

from pettingzoo.utils.conversions import parallel_to_aec

from sb3_mun.envs.mun_env import MUNParallelEnv

raw_env = MUNParallelEnv


def parallel_env(**kwargs: Any) -> MUNParallelEnv:
    """The parallel env; keyword arguments as :class:`MUNParallelEnv` (``cfg``, ``render_mode``,
    ``ud_pool``, ``episodes_per_ud``)."""
    return MUNParallelEnv(**kwargs)


def env(**kwargs: Any):
    """The AEC (turn-based) view of :func:`parallel_env`."""
    return parallel_to_aec(parallel_env(**kwargs))
