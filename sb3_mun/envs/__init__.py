"""The MUN as PettingZoo ``ParallelEnv`` s (``mun_v0``: one UD per episode; ``mun_dynamic_v0``:
moving users and a changing fleet over long missions) and their SuperSuit conversion into
parameter-shared SB3 vec envs."""

from sb3_mun.envs import mun_dynamic_v0, mun_v0
from sb3_mun.envs.concat_vec_env import ConcatVecEnv
from sb3_mun.envs.dynamic_env import MUNDynamicParallelEnv, PaddedFleet, make_dynamic_vec_env
from sb3_mun.envs.mun_env import MUNParallelEnv
from sb3_mun.envs.vec_env import make_mixed_vec_env, make_vec_env

__all__ = ["ConcatVecEnv", "MUNDynamicParallelEnv", "MUNParallelEnv", "PaddedFleet", "make_dynamic_vec_env",
           "make_mixed_vec_env", "make_vec_env", "mun_dynamic_v0", "mun_v0"]
