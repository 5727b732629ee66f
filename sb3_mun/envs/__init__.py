"""The MUN as a PettingZoo ``ParallelEnv`` (``mun_v0``) and its SuperSuit conversion into
parameter-shared SB3 vec envs."""

from sb3_mun.envs import mun_v0
from sb3_mun.envs.concat_vec_env import ConcatVecEnv
from sb3_mun.envs.mun_env import MUNParallelEnv
from sb3_mun.envs.vec_env import make_mixed_vec_env, make_vec_env

__all__ = ["ConcatVecEnv", "MUNParallelEnv", "make_mixed_vec_env", "make_vec_env", "mun_v0"]
