"""Multi-UAV network environment: physics, heatmap, user distributions, PettingZoo env."""

from sb3_mun.envs import mun_v0
from sb3_mun.envs.mun_env import MUNParallelEnv
from sb3_mun.envs.vec_env import make_vec_env

__all__ = ["MUNParallelEnv", "make_vec_env", "mun_v0"]
