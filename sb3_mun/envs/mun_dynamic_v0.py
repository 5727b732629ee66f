"""Versioned entry point of the dynamic env, PettingZoo style: ``from sb3_mun.envs import mun_dynamic_v0``."""

from __future__ import annotations

from typing import Any

from pettingzoo.utils.conversions import parallel_to_aec

from sb3_mun.envs.dynamic_env import MUNDynamicParallelEnv

raw_env = MUNDynamicParallelEnv


def parallel_env(**kwargs: Any) -> MUNDynamicParallelEnv:
    """The parallel env; keyword arguments as :class:`MUNDynamicParallelEnv` (``cfg``,
    ``mobility``, ``mobility_params``, ``fleet_events``, ``horizon``, ``uav_speed_mps``,
    ``render_mode``, ``ud_sampler``)."""
    return MUNDynamicParallelEnv(**kwargs)


def env(**kwargs: Any):
    """The AEC (turn-based) view of :func:`parallel_env`."""
    return parallel_to_aec(parallel_env(**kwargs))
