"""Multi-UAV network environment: physics, heatmap, user distributions, PettingZoo env."""

from sb3_mun.envs import mun_v0
from sb3_mun.envs.mun_env import MUNParallelEnv

__all__ = ["MUNParallelEnv", "mun_v0"]
