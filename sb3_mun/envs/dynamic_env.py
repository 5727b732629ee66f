"""The multi-UAV network in a changing world, as a PettingZoo ``ParallelEnv``: users that move
(or follow a given trace), arrive and leave, and a fleet that loses and gains UAVs, over long
missions.

One move of the UAVs (one cell, ``cell_m / uav_speed_mps`` seconds: 10 s at the default
10 m/s over 100 m cells) is one step. In a step the live UAVs make their moves, the users
advance by one move's time (:mod:`sb3_mun.core.mobility`, or the next snapshot of a trace),
the heatmap of the new users is recomputed (Algorithm 1,
``MUNModel.maps(users, per_move=True)``), the users are associated and rewarded as in
``mun_v0``; then the fleet events of the next move apply (:mod:`sb3_mun.core.fleet`): a lost
UAV's agent is terminated and leaves ``agents``, an arriving UAV's agent joins with its first
observation. Episodes truncate after ``horizon`` moves.

Observations and actions are ``mun_v0``'s; with ``MUNConfig(observation="local")`` (the
general policy's) the observation space is the same for every fleet. SB3 trains on it through
:class:`PaddedFleet` (every possible UAV always present, absent ones with zero observations
and rewards and ignored moves), which SuperSuit's vectorisation then takes like ``mun_v0``
(:func:`make_dynamic_vec_env`); SuperSuit's own ``black_death_v3`` does not fit: it fixes the
agent set at reset (no arrivals) and ends an episode only when every agent is both
terminated and truncated.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Dict, List, Optional, Sequence, Union

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv
from pettingzoo.utils.wrappers import BaseParallelWrapper

from sb3_mun.common.memory import retain_freed_memory
from sb3_mun.config import MUNConfig
from sb3_mun.core.association import RANDOM
from sb3_mun.core.fleet import FleetEvent, apply_fleet_events, fleet_events, serving_numbers, total_uavs
from sb3_mun.core.geometry import apply_moves, check_grid_positions, random_start_positions
from sb3_mun.core.mobility import UAV_SPEED_MPS, UserMobility, make_mobility, trace_user_ids
from sb3_mun.core.model import MUNModel
from sb3_mun.envs.mun_env import action_array, observation_space, raise_bad_actions
from sb3_mun.uds import sample_ud, validate_users

#: default mission length (moves): 50 minutes at 10 s per move
DEFAULT_HORIZON = 300


class MUNDynamicParallelEnv(ParallelEnv):
    """Moving users and a changing fleet over missions of ``horizon`` moves (module docs).

    Agents ``uav_0 .. uav_{I0-1}`` (the initial fleet, ``cfg.n_uavs``), then ``uav_{I0}``, ...
    one per arrival event, in the events' order. ``step`` takes the actions of the live
    agents (``agents``) and returns entries for them and for the agents that arrived for the
    next move (reward 0 in their first step).

    :param cfg: the scenario (grid, physics, reward, observation; ``n_uavs`` the initial fleet)
    :param mobility: the users' mobility: a name of :data:`sb3_mun.core.mobility.MOBILITY_MODELS`
        (with ``mobility_params``) or a :class:`~sb3_mun.core.mobility.UserMobility`; ``None``:
        ``"static"``. Ignored while a trace is replayed (``reset(options={"users_per_move": ...})``)
    :param mobility_params: keyword arguments of :func:`~sb3_mun.core.mobility.make_mobility`
    :param fleet_events: ``(move, "lose", uav)`` / ``(move, "arrive", (x, y) or None)`` events
        (:mod:`sb3_mun.core.fleet`); ``reset`` may replace them
    :param horizon: moves per mission
    :param uav_speed_mps: UAV speed (m/s); one move lasts ``cfg.cell_m / uav_speed_mps`` s
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``
    :param ud_sampler: optional ``rng -> (U, 2)`` generator of the initial users (default: a
        UD of ``cfg.ud_family``)
    :param model: the numerical model (default ``MUNModel(cfg)``)
    """

    metadata = {"name": "mun_dynamic_v0", "render_modes": ["human", "rgb_array"], "is_parallelizable": True,
                "render_fps": 4}

    def __init__(self, cfg: Optional[MUNConfig] = None, mobility: Union[str, UserMobility, None] = None,
                 mobility_params: Optional[Dict[str, Any]] = None,
                 fleet_events: Optional[Sequence[Sequence]] = None, horizon: int = DEFAULT_HORIZON,
                 uav_speed_mps: float = UAV_SPEED_MPS, render_mode: Optional[str] = None,
                 ud_sampler=None, model: Optional[MUNModel] = None) -> None:
        self.cfg = cfg if cfg is not None else MUNConfig()
        if not isinstance(self.cfg, MUNConfig):
            raise ValueError(f"cfg must be a MUNConfig, got {type(self.cfg).__name__}")
        if not (isinstance(horizon, int) and not isinstance(horizon, bool) and horizon >= 1):
            raise ValueError(f"horizon={horizon!r}: must be an int >= 1 (moves per mission)")
        if not (isinstance(uav_speed_mps, (int, float)) and np.isfinite(uav_speed_mps) and uav_speed_mps > 0):
            raise ValueError(f"uav_speed_mps={uav_speed_mps!r}: must be a number > 0 (m/s)")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}: expected None or one of "
                             f"{self.metadata['render_modes']}")
        if model is not None and (not isinstance(model, MUNModel) or model.cfg != self.cfg):
            raise ValueError("model must be a MUNModel of this env's cfg")
        if ud_sampler is not None and not callable(ud_sampler):
            raise ValueError("ud_sampler must be a callable rng -> (U, 2) users")
        if isinstance(mobility, UserMobility):
            if mobility_params:
                raise ValueError("mobility_params go with a mobility name, not a UserMobility instance")
            self.mobility = mobility
        else:
            self.mobility = make_mobility(mobility or "static", **dict(mobility_params or {}))
        self.horizon = horizon
        self.uav_speed_mps = float(uav_speed_mps)
        #: seconds of one move
        self.move_s = self.cfg.cell_m / self.uav_speed_mps
        self.render_mode = render_mode
        self.ud_sampler = ud_sampler
        self.model = model if model is not None else MUNModel(self.cfg)
        self._draws_rb_seed = self.model.rb_mode == RANDOM
        self._action_space = gymnasium.spaces.Discrete(5)
        self.np_random, self.np_random_seed = seeding.np_random(None)
        self._fig = None
        self._set_fleet_events(fleet_events)
        self.agents: List[str] = []
        # every move allocates the (U, I) link arrays anew: keep freed blocks for reuse (about a
        # third of a 2,500-user, 64-UAV step otherwise goes to page faults; sb3_mun.common.memory)
        retain_freed_memory()

    # ---------------------------------------------------------------- fleet
    def _set_fleet_events(self, events) -> None:
        self.fleet_events: List[FleetEvent] = fleet_events(events, self.cfg.n_uavs, self.cfg.grid_m, self.horizon)
        n_total = total_uavs(self.fleet_events, self.cfg.n_uavs)
        self.possible_agents = [f"uav_{k}" for k in range(n_total)]
        self.agent_name_mapping = {a: k for k, a in enumerate(self.possible_agents)}
        # one space for every agent; "grid" states count up to every UAV that ever flies
        self._observation_space = observation_space(dataclasses.replace(self.cfg, n_uavs=n_total))

    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        return self._observation_space

    def action_space(self, agent: str) -> gymnasium.spaces.Discrete:
        return self._action_space

    # ---------------------------------------------------------------- accessors
    @property
    def users_xy(self) -> np.ndarray:
        """Users of the current move ``(U_t, 2)`` (m)."""
        return self._users

    @property
    def user_ids(self) -> np.ndarray:
        """A persistent id per current user ``(U_t,)``."""
        return self._user_ids

    @property
    def live_uavs(self) -> np.ndarray:
        """Numbers of the UAVs in the fleet now ``(I_t,)``, ascending (agent ``uav_<k>``)."""
        return np.array(self._live, dtype=np.int64)

    @property
    def uav_positions(self) -> np.ndarray:
        """Grid positions ``(I_t, 2)`` of the live UAVs, in :attr:`live_uavs` order."""
        return self._pos.copy()

    @property
    def serving(self) -> np.ndarray:
        """Serving UAV's number (agent ``uav_<k>``) of each current user ``(U_t,)``, -1 unserved."""
        return serving_numbers(self._serving, self._live)

    @property
    def served_total(self) -> int:
        """Users served by the current fleet (after the last move and the events since)."""
        return int(self._served_total)

    # the last move as it was scored, before the events of the next move
    @property
    def scored_positions(self) -> np.ndarray:
        """Positions ``(I_t, 2)`` of the fleet that made the last move (at the start: the
        initial fleet), in :attr:`scored_uavs` order."""
        return self._scored[0]

    @property
    def scored_uavs(self) -> np.ndarray:
        """Numbers of the UAVs that made the last move ``(I_t,)``."""
        return self._scored[1]

    @property
    def scored_serving(self) -> np.ndarray:
        """Serving UAV's number of each user after the last move ``(U_t,)`` (-1 unserved)."""
        return self._scored[2]

    @property
    def scored_served_total(self) -> int:
        """Users served after the last move (at the start: at the start intersections)."""
        return self._scored[3]

    @property
    def move(self) -> int:
        """Moves made so far."""
        return self._t

    # ---------------------------------------------------------------- API
    def reset(self, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None):
        """Start a mission.

        :param seed: reseeds the env's generator (initial users, start intersections, random
            arrival intersections, the mobility model)
        :param options: each optional: ``"users"`` the initial users ``(U, 2)`` (m);
            ``"uav_positions"`` the initial fleet's start intersections ``(I0, 2)``;
            ``"users_per_move"`` a trace to replay instead of the mobility model: users
            ``(U_t, 2)`` at the start (index 0) and after each move ``t`` (the mission then
            has ``len - 1`` moves, at most ``horizon``; counts may change); ``"user_ids_per_move"``
            the trace's persistent user ids ``(U_t,)`` (default ``arange(U_t)``);
            ``"fleet_events"`` the events of this mission. Unknown keys are ignored with a
            warning (PettingZoo's API test passes arbitrary options).
        """
        if seed is not None:
            self.np_random, self.np_random_seed = seeding.np_random(seed)
        options = dict(options or {})
        known = {"users", "uav_positions", "users_per_move", "user_ids_per_move", "fleet_events"}
        unknown = sorted(set(options) - known)
        if unknown:
            gymnasium.logger.warn(f"reset options: ignoring unknown key(s) {unknown}; known: {sorted(known)}")
        if "fleet_events" in options:
            self._set_fleet_events(options["fleet_events"])
        cfg = self.cfg
        trace = options.get("users_per_move")
        self._trace: Optional[List[np.ndarray]] = None
        self._trace_ids: Optional[List[np.ndarray]] = None
        if trace is not None:
            if options.get("users") is not None:
                raise ValueError("reset options: give users or users_per_move, not both")
            self._trace = [validate_users(u, cfg) for u in trace]
            if not 2 <= len(self._trace) <= self.horizon + 1:
                raise ValueError(f"users_per_move has {len(self._trace)} snapshots: expected 2..{self.horizon + 1} "
                                 "(the start and one per move)")
            self._trace_ids = trace_user_ids(self._trace, options.get("user_ids_per_move"))
            self._users, self._user_ids = self._trace[0], self._trace_ids[0]
        else:
            if options.get("users") is not None:
                users = validate_users(options["users"], cfg)
            elif self.ud_sampler is not None:
                users = validate_users(self.ud_sampler(self.np_random), cfg)
            else:
                users = sample_ud(cfg, self.np_random)
            self.mobility.reset(users, cfg.side_m, self.np_random)
            self._users, self._user_ids = self.mobility.positions, self.mobility.ids
        self._n_moves = self.horizon if self._trace is None else len(self._trace) - 1
        if options.get("uav_positions") is not None:
            self._pos = check_grid_positions(options["uav_positions"], cfg.n_uavs, cfg.grid_m)
        else:
            self._pos = random_start_positions(self.np_random, cfg.n_uavs, cfg.grid_m)
        self._live: List[int] = list(range(cfg.n_uavs))
        self._t = 0
        self.agents = [self.possible_agents[k] for k in self._live]
        self._maps = self.model.maps(self._users, per_move=True)
        self._apply_events(1)
        self._evaluate()
        self._keep_scored()
        if self.render_mode == "human":
            self.render()
        return self._observations(self.agents), self._infos(self.agents)

    def step(self, actions: Dict[str, int]):
        """Move the live UAVs, advance the users by one move, associate, reward; then apply
        the fleet events of the next move.

        :param actions: ``{agent: action}`` for every live agent
        """
        if not self.agents:
            raise RuntimeError("step() called on a finished mission: call reset() first")
        act = action_array(actions, self.agents)
        new = apply_moves(self._pos, act, self.cfg.grid_m)
        if new.shape[0] != self._pos.shape[0]:
            raise_bad_actions(actions, self.agents)
        self._pos = new
        self._t += 1
        if self._trace is not None:
            self._users, self._user_ids = self._trace[self._t], self._trace_ids[self._t]
        else:
            self.mobility.step(self.move_s)
            self._users, self._user_ids = self.mobility.positions, self.mobility.ids
        self._maps = self.model.maps(self._users, per_move=True)
        self._evaluate()
        self._keep_scored()
        acted = list(self.agents)
        rewards = {a: float(self._rewards[j]) for j, a in enumerate(acted)}
        infos = self._infos(acted)
        done = self._t >= self._n_moves
        lost: List[str] = []
        arrived: List[str] = []
        if not done:
            lost, arrived = self._apply_events(self._t + 1)
            if lost or arrived:
                self._evaluate()  # the observations of the fleet that makes the next move
        observations = self._observations(self.agents)
        for a in lost:  # their last observation: the one after their last move
            observations[a] = self._last_obs[a]
        for a in arrived:
            rewards[a] = 0.0
        infos.update(self._infos(arrived))
        everyone = acted + arrived
        terminations = {a: a in lost for a in everyone}
        truncations = {a: done for a in everyone}
        if done:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    # ---------------------------------------------------------------- internals
    def _apply_events(self, move: int):
        """Apply the fleet events of ``move``; the lost and the arrived agents."""
        # the lost agents' last observations (after their last move); none at the start
        self._last_obs = {a: self._obs[j] for j, a in enumerate(self.agents)} if move > 1 else {}
        self._live, self._pos, lost_uavs, arrived_uavs = apply_fleet_events(
            self.fleet_events, move, self.cfg.n_uavs, self._live, self._pos, self.np_random, self.cfg.grid_m)
        lost = [self.possible_agents[k] for k in lost_uavs]
        arrived = [self.possible_agents[k] for k in arrived_uavs]
        self.agents = [self.possible_agents[k] for k in self._live]
        return lost, arrived

    def _keep_scored(self) -> None:
        self._scored = (self._pos.copy(), self.live_uavs, self.serving, int(self._served_total))

    def _evaluate(self) -> None:
        obs_map, density = self._maps
        users = np.ascontiguousarray(self._users, dtype=np.float64)
        if len(self._pos) == 0:  # every UAV lost: nobody is served (the reward's 1/I is undefined)
            n_users = len(users)
            self._serving, self._rbs = np.full(n_users, -1, dtype=np.int64), np.zeros(n_users, dtype=np.int64)
            self._served, self._served_total, self._covered_density = np.zeros(0, dtype=np.int64), 0, 0.0
            self._penalty, self._rewards = np.zeros(0), np.zeros(0)
            self._obs = np.zeros((0, *self._observation_space.shape), dtype=np.float32)
            return
        rb_seed = self.model.rb_seed(self.np_random) if self._draws_rb_seed else 0
        (self._serving, self._rbs, self._served, self._served_total, self._covered_density,
         self._penalty, self._rewards, self._obs) = self.model.evaluate_prepared(
            users, self._pos, rb_seed, density, obs_map)

    def _observations(self, agents: Sequence[str]) -> Dict[str, np.ndarray]:
        index = {a: j for j, a in enumerate(self.agents)}
        return {a: self._obs[index[a]] for a in agents if a in index}

    def _infos(self, agents: Sequence[str]) -> Dict[str, dict]:
        index = {a: j for j, a in enumerate(self.agents)}
        total = int(self._served_total)
        common = {"served_total": total, "n_users": int(len(self._users)), "n_uavs": len(self._live),
                  "step": self._t}
        return {a: {**common, "served": int(self._served[index[a]]) if a in index else 0} for a in agents}

    # ---------------------------------------------------------------- rendering
    def render(self) -> Optional[np.ndarray]:
        """Draw users, heatmap, UAVs and coverage circles (``"rgb_array"`` returns the image)."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode; pass render_mode at construction")
            return None
        from matplotlib.figure import Figure

        from sb3_mun.envs.rendering import draw_deployment, figure_to_rgb

        fig = Figure(figsize=(5, 5), dpi=80)
        ax = fig.add_subplot()
        draw_deployment(ax, self.cfg, self._users, self._pos * self.cfg.cell_m, self._serving,
                        heatmap=self._maps[1],
                        title=f"move {self._t}  UAVs {len(self._live)}  served {self._served_total}/{len(self._users)}")
        image = figure_to_rgb(fig)
        if self.render_mode == "rgb_array":
            return image
        import matplotlib.pyplot as plt

        if self._fig is None:
            plt.ion()
            self._fig = plt.figure(figsize=(5, 5))
        self._fig.clf()
        self._fig.add_subplot().imshow(image)
        plt.pause(1.0 / self.metadata["render_fps"])
        return None

    def close(self) -> None:
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None


class PaddedFleet(BaseParallelWrapper):
    """Every possible UAV as a live agent for the whole mission, for SuperSuit's fixed-size
    vectorisation: a UAV not in the fleet (not yet arrived, or lost) gets a zero observation
    and reward 0 and its moves are ignored; the mission ends for all agents at once.

    :param env: a :class:`MUNDynamicParallelEnv`
    """

    def __init__(self, env: MUNDynamicParallelEnv) -> None:
        super().__init__(env)
        self._zero = np.zeros(env.observation_space(env.possible_agents[0]).shape, dtype=np.float32)

    def _padded(self, values: Dict[str, Any], fill: Any) -> Dict[str, Any]:
        return {a: values.get(a, fill) for a in self.possible_agents}

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        obs, infos = self.env.reset(seed=seed, options=options)
        self.agents = list(self.env.possible_agents)
        return self._padded(obs, self._zero), self._padded(infos, {})

    def step(self, actions: Dict[str, int]):
        obs, rewards, terms, truncs, infos = self.env.step({a: actions[a] for a in self.env.agents})
        done = not self.env.agents
        obs = self._padded({a: o for a, o in obs.items() if a in self.env.agents}, self._zero)
        dones = {a: done for a in self.possible_agents}
        out = (obs, self._padded(rewards, 0.0), {a: False for a in self.possible_agents}, dones,
               self._padded(infos, {}))
        if done:
            self.agents = []
        return out


def make_dynamic_vec_env(cfg: MUNConfig, n_envs: int = 1, seed: Optional[int] = None, **env_kwargs: Any):
    """A parameter-shared SB3 ``VecEnv`` over ``n_envs`` copies of the dynamic env, one sub-env
    per possible UAV (:class:`PaddedFleet`, then ``mun_v0``'s SuperSuit conversion).

    :param cfg: the scenario
    :param n_envs: env copies
    :param seed: base seed (copy ``c`` gets ``seed + c``); ``None`` draws one
    :param env_kwargs: further arguments of :class:`MUNDynamicParallelEnv` (``mobility``,
        ``fleet_events``, ``horizon``, ...)
    """
    import supersuit as ss
    from stable_baselines3.common.vec_env import VecMonitor

    from sb3_mun.envs.vec_env import SharedUAVVecEnv

    if seed is None:
        seed = int(np.random.SeedSequence().generate_state(1)[0])
    padded = PaddedFleet(MUNDynamicParallelEnv(cfg, **env_kwargs))
    markov = ss.pettingzoo_env_to_vec_env_v1(padded)
    concat = ss.concat_vec_envs_v1(markov, n_envs, num_cpus=0, base_class="gymnasium")
    return VecMonitor(SharedUAVVecEnv(concat, n_envs, len(padded.possible_agents), seed))
