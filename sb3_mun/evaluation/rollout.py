"""Deterministic rollouts of a trained (parameter-shared) policy on given UDs.

Many UDs are played in lockstep so the policy sees one batch of ``n_uds * I`` observations
per step (BatchNorm runs in eval mode in ``predict``, so batching does not change actions).
For these batches the policy's convolutions run in channels-last layout: the same episodes
(checked by the tests and ``bench/bench_rollout.py``), 1.25-1.4x faster on a CPU for the
large batches of :class:`sb3_mun.policies.symmetry.SymmetrizedPolicy`, about even for plain ones; the
model is given back in its own layout. This package's DQN and the symmetrised policy take
their greedy moves from a channels-last inference copy of the Q-network with the near ties
decided in float64 (:mod:`sb3_mun.policies.greedy`), so an episode is the same whatever the
batch of UDs it is played in, the torch thread count or the layout.

A deterministic policy on a deterministic env (``rb_model="full_load"``) is a function of the
UAV positions alone: the observation is the UD's fixed map plus the positions. So once an
episode's positions repeat an earlier step's, the rest of the episode is that cycle over
again, and :func:`rollout_many` fills it in instead of stepping it (``stop_on_cycle``): the
same positions, served users and final association as the full episode (checked by the
tests), for the 4-19 steps of 30 (on average) a trained policy takes to repeat itself.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
import dataclasses
from typing import Any, Iterator, List, Optional, Sequence, Tuple

import numpy as np
import torch

from sb3_mun.config import MUNConfig
from sb3_mun.core.geometry import random_start_positions
from sb3_mun.envs.mun_env import MUNParallelEnv
from sb3_mun.evaluation.controller import Refinement, RefinementFlight, refinement_of
from sb3_mun.evaluation.missions import check_deployed, fly_missions, trace_mission
from sb3_mun.placements.best_response import STAY


@dataclass
class Episode:
    """One deterministic episode.

    :param positions: UAV grid indices ``(T + 1, I, 2)`` (index 0: start)
    :param served_total: users served after each step ``(T + 1,)`` (index 0: at the start)
    :param serving: serving UAV per user at the end ``(U,)`` (-1 unserved)
    :param users_xy: the UD ``(U, 2)`` (m)
    """

    positions: np.ndarray
    served_total: np.ndarray
    serving: np.ndarray
    users_xy: np.ndarray

    @property
    def final_served(self) -> int:
        """Users served at the last step."""
        return int(self.served_total[-1])

    @property
    def mean_served(self) -> float:
        """Users served, averaged over the ``T`` steps after the start."""
        return float(self.served_total[1:].mean())


def start_positions_for(cfg: MUNConfig, seed: int, index: int = 0) -> np.ndarray:
    """Seeded random start intersections ``(I, 2)`` of UD ``index`` of an evaluation: distinct
    intersections (:func:`sb3_mun.core.geometry.random_start_positions`).

    :param cfg: the scenario
    :param seed: evaluation seed
    :param index: UD index
    """
    rng = np.random.default_rng(np.random.SeedSequence(entropy=int(seed), spawn_key=(index,)))
    return random_start_positions(rng, cfg.n_uavs, cfg.grid_m)


@contextmanager
def channels_last(model) -> Iterator[None]:
    """Run ``model``'s torch policy in channels-last memory layout inside the block.

    Only the layout of the 4-D weights changes, not their values. A policy whose weights are
    not all in the default contiguous layout, or a model without a torch ``policy`` (also
    looked up as ``model.model.policy``, e.g. :class:`sb3_mun.policies.symmetry.SymmetrizedPolicy`),
    is left alone.

    :param model: an SB3 model or a wrapper of one
    """
    module = getattr(model, "policy", None)
    if not isinstance(module, torch.nn.Module):
        module = getattr(getattr(model, "model", None), "policy", None)
    weights = [p for p in module.parameters() if p.dim() == 4] if isinstance(module, torch.nn.Module) else []
    if not weights or not all(p.is_contiguous() for p in weights):
        yield
        return
    module.to(memory_format=torch.channels_last)
    try:
        yield
    finally:
        module.to(memory_format=torch.contiguous_format)


def check_model_and_scenario(model: Any, cfg: Any) -> None:
    """The ``model`` and ``cfg`` arguments of :func:`rollout` and :func:`rollout_many`: a model
    with an observation space (not :func:`~sb3_mun.evaluation.loading.load_model`'s pair) and a
    :class:`~sb3_mun.config.MUNConfig`.

    :param model: the model given
    :param cfg: the scenario given
    :raises ValueError: naming the argument, what it is, and how to pass it
    """
    if isinstance(model, tuple):
        raise ValueError(f"model: a tuple of {len(model)} item(s); load_model returns (model, cfg): "
                         "model, cfg = load_model(path), then rollout(model, cfg, users_xy)")
    if not hasattr(model, "observation_space") or not hasattr(model, "predict"):
        raise ValueError(f"model: a {type(model).__name__}, expected an SB3 model (load_model(path)[0])")
    if not isinstance(cfg, MUNConfig):
        raise ValueError(f"cfg={cfg!r}: expected a MUNConfig (load_model(path)[1], or MUNConfig.preset(name))")


def rollout_many(model, cfg: MUNConfig, uds: Sequence[np.ndarray],
                 start_positions: Optional[Sequence[np.ndarray]] = None,
                 seed: int = 0, fast_layout: bool = True, stop_on_cycle: bool = True,
                 refine: bool = True, deployed: bool = False) -> List[Episode]:
    """Deterministic greedy episodes of ``model``'s controller on each UD, batched across UDs:
    the network, then its refinement phase if the model has one
    (:mod:`sb3_mun.evaluation.controller`).

    :param model: an SB3 model (``predict`` on ``(n, 3, M, M)`` observations)
    :param cfg: the scenario (may differ from training in ``n_uavs`` and the UD, not the grid)
    :param uds: UDs, each ``(U, 2)`` (m)
    :param start_positions: per UD ``(I, 2)`` grid indices; default seeded random
        (:func:`start_positions_for`)
    :param seed: seed of the default start positions (and of ``rb_model="random"``)
    :param fast_layout: run the policy in channels-last layout (:func:`channels_last`) for
        the episodes; ``False`` keeps the model's own layout (same actions, slower). Models
        whose greedy moves run on a channels-last copy of their own
        (``greedy_in_channels_last``: :class:`sb3_mun.dqn.dqn.MUNDQN`,
        :class:`sb3_mun.policies.symmetry.SymmetrizedPolicy`) are left as they are
    :param stop_on_cycle: stop stepping an episode once its UAV positions repeat an earlier
        step's and fill the remaining steps in from the cycle (exact for a deterministic
        policy; ignored under ``rb_model="random"``, whose served users vary from step to
        step); ``False`` steps every episode to the end
    :param refine: fly the model's refinement phase (``model.refinement``) after the network's
        moves; ``False``: the network alone for the whole episode
    :param deployed: ``start_positions`` are planned placements of the UDs: the refinement's
        ``deployed_start`` occasion decides whether the network flies first
        (:data:`sb3_mun.evaluation.controller.NETWORK_OCCASIONS`; else its ``start``)
    """
    check_model_and_scenario(model, cfg)
    check_deployed(deployed, start_positions)
    refinement = refinement_of(model) if refine else None
    if refinement is None:
        return _network_episodes(model, cfg, uds, start_positions, seed, fast_layout, stop_on_cycle,
                                 cfg.episode_steps)
    k = refinement.network_moves(cfg, "deployed_start" if deployed else "start")
    network = _network_episodes(model, cfg, uds, start_positions, seed, fast_layout, stop_on_cycle, k)
    return [refine_episode(ep, cfg, k, seed=seed + j, refinement=refinement) for j, ep in enumerate(network)]


def rollout_network_and_controller(model, cfg: MUNConfig, uds: Sequence[np.ndarray],
                                   start_positions: Optional[Sequence[np.ndarray]] = None,
                                   seed: int = 0) -> Tuple[List[Episode], Optional[List[Episode]]]:
    """The network alone and the controller (network, then refinement) on each UD, from one
    batched network rollout: the controller's episode is the network's up to its switch move.

    :param model: an SB3 model (or a wrapper), with or without ``refinement``
    :param cfg: the scenario
    :param uds: UDs, each ``(U, 2)`` (m)
    :param start_positions: per UD ``(I, 2)`` grid indices; default seeded random
    :param seed: seed of the default start positions
    :return: the network's episodes, and the controller's (``None`` without a refinement)
    """
    network = rollout_many(model, cfg, uds, start_positions, seed=seed, refine=False)
    refinement = refinement_of(model)
    if refinement is None:
        return network, None
    k = refinement.network_moves(cfg)
    return network, [refine_episode(ep, cfg, k, seed=seed + j, refinement=refinement) for j, ep in enumerate(network)]


def refine_episode(episode: Episode, cfg: MUNConfig, from_step: int, seed: int = 0,
                   refinement: Optional[Refinement] = None) -> Episode:
    """The episode with its moves after ``from_step`` replaced by the refinement phase
    (:class:`sb3_mun.evaluation.controller.RefinementFlight`: best-response sweeps, one per
    move), flown on the env up to ``cfg.episode_steps`` moves.

    :param episode: an episode of at least ``from_step`` moves
    :param cfg: the scenario
    :param from_step: the last move kept (0: refine from the start positions)
    :param seed: seed of the env's reset (its RB draws under ``rb_model="random"``) and of the
        sweeps' scoring there
    :param refinement: the phase (default: :class:`~sb3_mun.evaluation.controller.Refinement`'s)
    """
    n_steps = cfg.episode_steps
    if not 0 <= from_step <= min(n_steps, len(episode.positions) - 1):
        raise ValueError(f"from_step={from_step}: must lie in [0, {min(n_steps, len(episode.positions) - 1)}]")
    flight = RefinementFlight(refinement if refinement is not None else Refinement(), cfg, seed=seed)
    positions = [np.asarray(p) for p in episode.positions[:from_step + 1]]
    served = [int(v) for v in episode.served_total[:from_step + 1]]
    serving = episode.serving
    if from_step < n_steps:
        users = np.asarray(episode.users_xy)
        env = MUNParallelEnv(cfg)
        _, infos = env.reset(seed=seed, options={"users": users, "uav_positions": positions[-1]})
        serving = env.serving
        for _ in range(from_step + 1, n_steps + 1):
            actions = flight.moves(users, env.uav_positions)
            if cfg.rb_model == "full_load" and flight.settled and np.all(actions == STAY):  # at rest for good
                positions.extend([positions[-1]] * (n_steps + 1 - len(positions)))
                served.extend([served[-1]] * (n_steps + 1 - len(served)))
                break
            _, _, _, _, infos = env.step({a: int(actions[i]) for i, a in enumerate(env.possible_agents)})
            positions.append(env.uav_positions)
            served.append(int(infos["uav_0"]["served_total"]))
            serving = env.serving
    return Episode(positions=np.stack(positions), served_total=np.asarray(served, dtype=np.int64),
                   serving=serving, users_xy=np.asarray(episode.users_xy))


def _network_episodes(model, cfg: MUNConfig, uds: Sequence[np.ndarray],
                      start_positions: Optional[Sequence[np.ndarray]], seed: int, fast_layout: bool,
                      stop_on_cycle: bool, n_steps: int) -> List[Episode]:
    """The network's episodes of :func:`rollout_many`, ``n_steps`` moves each."""
    if fast_layout and not getattr(model, "greedy_in_channels_last", False):
        with channels_last(model):
            return _network_episodes(model, cfg, uds, start_positions, seed, False, stop_on_cycle, n_steps)
    expected = model.observation_space.shape
    envs = [MUNParallelEnv(cfg) for _ in uds]
    if envs and envs[0].observation_space("uav_0").shape != expected:
        raise ValueError(f"cfg gives observations of shape {envs[0].observation_space('uav_0').shape} "
                         f"but the model was trained on {expected}: the grid must match")
    if start_positions is None:
        start_positions = [start_positions_for(cfg, seed, k) for k in range(len(uds))]
    if len(start_positions) != len(uds):
        raise ValueError(f"start_positions has {len(start_positions)} entries for {len(uds)} UDs")
    n_uavs = cfg.n_uavs
    skip_cycles = stop_on_cycle and cfg.rb_model == "full_load"
    obs_all, pos_hist, served_hist, serving_hist, seen = [], [], [], [], []
    for k, (env, users, start) in enumerate(zip(envs, uds, start_positions)):
        obs, infos = env.reset(seed=seed + k, options={"users": users, "uav_positions": np.asarray(start)})
        obs_all.append(np.stack([obs[a] for a in env.possible_agents]))
        pos_hist.append([env.uav_positions])
        served_hist.append([infos["uav_0"]["served_total"]])
        serving_hist.append([env.serving])
        seen.append({pos_hist[k][0].tobytes(): 0})
    active = list(range(len(envs)))
    for t in range(1, n_steps + 1):
        if not active:
            break
        batch = np.concatenate([obs_all[k] for k in active], axis=0)
        actions, _ = model.predict(batch, deterministic=True)
        still_active = []
        for j, k in enumerate(active):
            env = envs[k]
            act = actions[j * n_uavs:(j + 1) * n_uavs]
            obs, _, _, _, infos = env.step({a: int(act[i]) for i, a in enumerate(env.possible_agents)})
            obs_all[k] = np.stack([obs[a] for a in env.possible_agents])
            pos_hist[k].append(env.uav_positions)
            served_hist[k].append(infos["uav_0"]["served_total"])
            serving_hist[k].append(env.serving)
            key = pos_hist[k][t].tobytes()
            first = seen[k].get(key) if skip_cycles else None
            if first is None:
                seen[k][key] = t
                still_active.append(k)
            else:  # step t repeats step `first`: steps t+1.. repeat first+1.. with this period
                _fill_cycle(pos_hist[k], served_hist[k], serving_hist[k], first=first, repeat=t,
                            n_steps=n_steps)
        active = still_active
    return [Episode(positions=np.stack(p), served_total=np.asarray(s, dtype=np.int64),
                    serving=serving[-1], users_xy=np.asarray(env.users_xy))
            for p, s, serving, env in zip(pos_hist, served_hist, serving_hist, envs)]


def _fill_cycle(*histories: List, first: int, repeat: int, n_steps: int) -> None:
    """Extend per-step histories (index 0: the start) to ``n_steps + 1`` entries, given that
    step ``repeat`` is in the same state as the earlier step ``first``.

    :param histories: lists of ``repeat + 1`` per-step entries
    :param first: the earlier step
    :param repeat: the step that repeats it (the last one recorded)
    :param n_steps: steps per episode
    """
    period = repeat - first
    for hist in histories:
        hist.extend(hist[first + (i - first) % period] for i in range(repeat + 1, n_steps + 1))


def rollout(model, cfg: MUNConfig, users_xy, start_positions: Optional[np.ndarray] = None,
            seed: int = 0, fleet_events: Optional[Sequence[Sequence]] = None,
            user_ids_per_move: Optional[Sequence[np.ndarray]] = None, refine: bool = True,
            deployed: bool = False):
    """One deterministic greedy episode of ``model``'s controller: on one UD, or through given
    user positions per move and fleet events (a mission, :mod:`sb3_mun.evaluation.missions`).
    A model with a refinement phase (``model.refinement``, :mod:`sb3_mun.evaluation.controller`)
    flies it after the network's moves.

    :param model: an SB3 model
    :param cfg: the scenario (``n_uavs``: the initial fleet)
    :param users_xy: the UD ``(U, 2)`` (m); or users per move, a sequence of ``(U_t, 2)``
        arrays (index 0: at the start, then after each move; counts may change), which flies
        ``len - 1`` moves on the dynamic env (``mun_dynamic_v0``; the model needs the window
        state of ``MUNConfig(observation="local")`` when the fleet changes)
    :param start_positions: ``(I, 2)`` grid indices; default seeded random
    :param seed: seed of the default start positions (and of arrivals without an intersection)
    :param fleet_events: ``[(move, "lose", uav), (move, "arrive", (x, y) or None)]``: UAV ``uav``
        (numbered ``0 .. I - 1``, then arrivals in order) lost before move ``move``, a UAV
        arriving at intersection ``(x, y)`` before it (:mod:`sb3_mun.core.fleet`); with a UD
        it flies ``cfg.episode_steps`` moves over the unchanging users
    :param user_ids_per_move: persistent user ids per move (default ``arange(U_t)``), for
        handoff counts
    :param refine: fly the model's refinement phase; ``False``: the network alone
    :param deployed: ``start_positions`` are a planned placement for the first users (the
        refinement's ``deployed_start`` occasion, :data:`sb3_mun.evaluation.controller.NETWORK_OCCASIONS`)
    :return: an :class:`Episode` (one UD, no events), else a
        :class:`~sb3_mun.evaluation.missions.DynamicEpisode`: the positions, UAV numbers,
        served users and serving UAVs per move
    """
    check_model_and_scenario(model, cfg)
    users = users_xy if isinstance(users_xy, (list, tuple)) else np.asarray(users_xy)
    if isinstance(users, (list, tuple)) and (not users or np.ndim(users[0]) != 2):
        raise ValueError(f"users_xy: a {type(users).__name__} of {len(users)} item(s) is read as users per move, "
                         "each a (U_t, 2) array; pass one UD as an array, np.asarray(users_xy) of shape (U, 2)")
    check_deployed(deployed, start_positions)
    if isinstance(users, np.ndarray) and users.ndim == 2 and not fleet_events:
        starts = None if start_positions is None else [np.asarray(start_positions)]
        return rollout_many(model, cfg, [users], starts, seed=seed, refine=refine, deployed=deployed)[0]
    trace = [users] * (cfg.episode_steps + 1) if isinstance(users, np.ndarray) and users.ndim == 2 else list(users)
    if start_positions is None:
        start_positions = start_positions_for(cfg, seed)
    mission = trace_mission(cfg, trace, user_ids_per_move, fleet_events, start_positions, seed=seed,
                            deployed=bool(deployed))
    return fly_missions(model, cfg, [mission], refine=refine)[0]


def rollouts_by_uav_count(policy, cfg: MUNConfig, uds: Sequence[np.ndarray], counts: Sequence[int],
                          starts: Sequence[np.ndarray], **kwargs: Any
                          ) -> Iterator[Tuple[List[int], List[Any]]]:
    """Episodes of UDs flown by different UAV counts: one batched
    :func:`sb3_mun.evaluation.rollout.rollout_many` per count, in ascending count order.

    :param policy: an SB3 model (or a wrapper with ``predict``)
    :param cfg: the model's scenario; ``n_uavs`` is set per count
    :param uds: UDs ``(U_k, 2)`` (m)
    :param counts: UAV count of each UD
    :param starts: start positions of each UD
    :param kwargs: further arguments of ``rollout_many``
    :return: per count, ``(indices of its UDs, their episodes)``
    """
    for k in sorted(set(counts)):
        idx = [j for j, c in enumerate(counts) if c == k]
        yield idx, rollout_many(policy, dataclasses.replace(cfg, n_uavs=k), [uds[j] for j in idx],
                                start_positions=[starts[j] for j in idx], **kwargs)
