"""Parameter-shared vectorised env for SB3: every UAV of every env copy is one sub-env.

``make_vec_env`` runs the PettingZoo env through SuperSuit
(``pettingzoo_env_to_vec_env_v1`` then ``concat_vec_envs_v1``) and wraps the result in
:class:`SharedUAVVecEnv`, SuperSuit's ``SB3VecEnvWrapper`` with the fixes SuperSuit 3.11 /
SB3 2.9 need (each pinned by a test in ``tests/test_vec_env.py``):

1. Truncation. SuperSuit folds ``truncations`` into ``dones`` and never sets
   ``TimeLimit.truncated``, so DQN's replay buffer would treat the 30-step time limit as a
   terminal state and not bootstrap. We set ``info["TimeLimit.truncated"]`` from the
   truncation flags (``terminal_observation`` is already there).
2. Seeding. ``DQN(seed=...)`` calls ``env.seed()``, which SuperSuit forwards to a gymnasium
   vector env that has none. We store the seed and apply it at the next reset, as SB3's own
   vec envs do.
3. Distinct copies. ``concat_vec_envs_v1`` cloudpickles one env, RNG included; with
   ``num_cpus > 1`` its per-process seeds ``seed + p`` overlap across processes. We always
   reset with a seed and give copy ``c`` the seed ``seed + c`` on every backend, so no two
   copies play the same UDs.
4. ``reset_infos``: SuperSuit's multiprocess backend returns them one per process; we
   return one per sub-env.

``VecMonitor`` is added on top so ``rollout/ep_rew_mean`` is logged (one episode per UAV).
"""

from __future__ import annotations

import os
import warnings
from typing import Any, List, Optional, Sequence, Tuple

import numpy as np
import supersuit as ss
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecMonitor
from supersuit.vector.multiproc_vec import ProcConcatVec, decompress_info
from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

from sb3_mun.config import MUNConfig
from sb3_mun.envs.concat_vec_env import ConcatVecEnv
from sb3_mun.envs.mun_env import MUNParallelEnv


class SharedUAVVecEnv(SB3VecEnvWrapper):
    """SuperSuit's SB3 wrapper, fixed for truncation, seeding and copy seeds (module docs).

    :param venv: SuperSuit's gymnasium-style concatenated vector env
    :param n_copies: env copies inside ``venv``
    :param n_agents: UAVs per copy
    :param seed: seed of the first reset (copy ``c`` gets ``seed + c``)
    """

    def __init__(self, venv: Any, n_copies: int, n_agents: int, seed: int) -> None:
        super().__init__(venv)
        self.n_copies = n_copies
        self.n_agents = n_agents
        self._pending_seed: Optional[int] = int(seed)

    def get_attr(self, attr_name: str, indices: Any = None) -> List[Any]:
        # SuperSuit's get_attr reaches a gymnasium vector env that has none; SB3's VecMonitor
        # asks for render_mode, which every sub-env shares
        if attr_name == "render_mode":
            return [self.render_mode] * len(list(self._get_indices(indices)))
        return super().get_attr(attr_name, indices)

    def seed(self, seed: Optional[int] = None) -> List[Optional[int]]:
        """Store ``seed`` for the next reset (SB3 semantics); copy ``c`` gets ``seed + c``.

        :param seed: base seed; ``None`` draws one
        """
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        self._pending_seed = int(seed)
        return [self._pending_seed + c for c in range(self.n_copies) for _ in range(self.n_agents)]

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None) -> np.ndarray:
        if seed is not None:
            self._pending_seed = int(seed)
        seed, self._pending_seed = self._pending_seed, None
        if isinstance(self.venv, ProcConcatVec):
            observations, infos = self._reset_processes(seed, options)
        else:  # ConcatVecEnv seeds its copies seed + c already
            observations, infos = self.venv.reset(seed=seed, options=options)
        self.reset_infos = [dict(info) for info in infos]
        return observations

    def _reset_processes(self, seed: Optional[int], options: Optional[dict]):
        venv = self.venv
        first_copy = 0
        for p, pipe in enumerate(venv.pipes):
            copies_here = (venv.idx_starts[p + 1] - venv.idx_starts[p]) // self.n_agents
            pipe.send(("reset", (None if seed is None else seed + first_copy, options)))
            first_copy += copies_here
        compressed = venv._receive_info()
        infos = decompress_info(venv.num_envs, venv.idx_starts, compressed)
        return np.copy(venv.observations_buffers), infos

    def step_wait(self):
        observations, rewards, terminations, truncations, infos = self.venv.step_wait()
        terminations = np.asarray(terminations, dtype=bool)
        truncations = np.asarray(truncations, dtype=bool)
        dones = terminations | truncations
        infos = list(infos)
        for i in np.flatnonzero(dones):
            infos[i] = dict(infos[i])
            infos[i]["TimeLimit.truncated"] = bool(truncations[i] and not terminations[i])
        return observations, rewards, dones, infos


class ScaleReward(VecEnvWrapper):
    """Multiply rewards by a constant (keeps DQN's Q values in Huber's quadratic zone).

    Put it outside ``VecMonitor`` so logged episode returns stay in the paper's units.

    :param venv: the vec env
    :param scale: reward multiplier (> 0)
    """

    def __init__(self, venv: VecEnv, scale: float) -> None:
        if not (isinstance(scale, (int, float)) and scale > 0 and np.isfinite(scale)):
            raise ValueError(f"reward_scale={scale!r}: must be a finite number > 0")
        super().__init__(venv)
        self.scale = float(scale)

    def reset(self) -> np.ndarray:
        return self.venv.reset()

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        return obs, rewards * self.scale, dones, infos


def make_vec_env(cfg: Optional[MUNConfig] = None, n_envs: int = 1, seed: Optional[int] = None,
                 num_cpus: int = 0, ud_pool: Optional[Sequence[np.ndarray] | np.ndarray] = None,
                 episodes_per_ud: int = 1, reward_scale: float = 1.0,
                 monitor: bool = True) -> VecEnv:
    """A parameter-shared SB3 ``VecEnv`` with ``n_envs * cfg.n_uavs`` sub-envs (one per UAV).

    Sub-env ``c * I + i`` is UAV ``i`` of copy ``c``.

    :param cfg: the scenario (default setting 1)
    :param n_envs: independent env copies
    :param seed: base seed (copy ``c`` is seeded ``seed + c``); ``None`` draws one
    :param num_cpus: processes for sampling (0 or 1: in this process; SuperSuit semantics)
    :param ud_pool: optional ``(n, U, 2)`` UDs to draw from at reset
    :param episodes_per_ud: consecutive episodes per drawn UD
    :param reward_scale: reward multiplier applied outside the monitor
    :param monitor: add ``VecMonitor`` (episode returns and lengths in ``infos``)
    """
    cfg = cfg if cfg is not None else MUNConfig()
    return make_mixed_vec_env([(cfg, n_envs, ud_pool)], seed=seed, num_cpus=num_cpus,
                              episodes_per_ud=episodes_per_ud, reward_scale=reward_scale,
                              monitor=monitor)


def make_mixed_vec_env(parts: Sequence[Tuple[MUNConfig, int, Optional[np.ndarray]]],
                       seed: Optional[int] = None, num_cpus: int = 0, episodes_per_ud: int = 1,
                       reward_scale: float = 1.0, monitor: bool = True) -> VecEnv:
    """One parameter-shared ``VecEnv`` over several scenarios, e.g. 3-UAV and 5-UAV ones.

    Part ``k`` is ``n_envs_k`` copies of scenario ``cfg_k`` (``n_envs_k * I_k`` sub-envs);
    the parts are concatenated in order (:class:`~sb3_mun.envs.concat_vec_env.ConcatVecEnv`)
    and copies are numbered across parts for seeding (copy ``c`` gets ``seed + c``). All
    scenarios must share the grid (the observation shape).

    :param parts: ``(cfg, n_envs, ud_pool)`` per part (``ud_pool`` may be ``None``, or a
        callable ``rng -> (U, 2)`` users that draws a fresh UD at each reset)
    :param seed: base seed; ``None`` draws one
    :param num_cpus: sampling processes of each part (0 or 1: in this process)
    :param episodes_per_ud: consecutive episodes per drawn UD
    :param reward_scale: reward multiplier applied outside the monitor
    :param monitor: add ``VecMonitor``
    """
    parts = list(parts)
    if not parts:
        raise ValueError("parts is empty: name at least one (cfg, n_envs, ud_pool)")
    if not (isinstance(num_cpus, int) and num_cpus >= 0):
        raise ValueError(f"num_cpus={num_cpus!r}: must be an int >= 0 (0: sample in this process)")
    available = os.cpu_count() or 1
    if num_cpus > available:
        warnings.warn(f"num_cpus={num_cpus} exceeds the {available} CPU(s) of this machine")
    if seed is None:
        seed = int(np.random.SeedSequence().generate_state(1)[0])
    venvs: List[VecEnv] = []
    first_copy = 0
    for cfg, n_envs, ud_pool in parts:
        if not (isinstance(n_envs, int) and not isinstance(n_envs, bool) and n_envs >= 1):
            raise ValueError(f"n_envs={n_envs!r}: must be an int >= 1")
        if callable(ud_pool):  # a UD generator rng -> users (e.g. the broad stream)
            par_env = MUNParallelEnv(cfg, ud_sampler=ud_pool, episodes_per_ud=episodes_per_ud)
        else:
            par_env = MUNParallelEnv(cfg, ud_pool=ud_pool, episodes_per_ud=episodes_per_ud)
        markov = ss.pettingzoo_env_to_vec_env_v1(par_env)
        concat = ss.concat_vec_envs_v1(markov, n_envs, num_cpus=num_cpus, base_class="gymnasium")
        venvs.append(SharedUAVVecEnv(concat, n_envs, cfg.n_uavs, seed + first_copy))
        first_copy += n_envs
    venv: VecEnv = venvs[0] if len(venvs) == 1 else ConcatVecEnv(venvs)
    if monitor:
        venv = VecMonitor(venv)
    if reward_scale != 1.0:
        venv = ScaleReward(venv, reward_scale)
    return venv
