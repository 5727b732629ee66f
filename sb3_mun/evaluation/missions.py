"""Missions: users that move over many moves, a fleet that changes, and a policy flown
through them closed loop.

A :class:`Mission` is everything a flight needs and nothing of the policy: the users at the
start and after every move (with persistent ids, so handoffs can be counted), the fleet
events (:mod:`sb3_mun.core.fleet`) and the initial fleet's start intersections.
:func:`make_mission` draws one from a UD and a mobility model (:mod:`sb3_mun.core.mobility`);
a user's own traces make one directly. :func:`fly_missions` flies a policy through missions
in lockstep (one batch of every live UAV's state per move) on the dynamic env
(:mod:`sb3_mun.envs.mun_dynamic_v0`), and returns a :class:`DynamicEpisode` per mission; the
tracking baselines (:mod:`sb3_mun.evaluation.tracking`) fly the same missions.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.core.fleet import FleetEvent, fleet_events
from sb3_mun.core.geometry import check_grid_positions, random_start_positions
from sb3_mun.core.mobility import UAV_SPEED_MPS, UserMobility, make_mobility, trace_user_ids
from sb3_mun.envs.dynamic_env import MUNDynamicParallelEnv
from sb3_mun.evaluation.controller import EVENT_OCCASIONS, RefinementFlight, refinement_of
from sb3_mun.uds import validate_users


@dataclass
class Mission:
    """The world of one flight.

    :param users_per_move: users ``(U_t, 2)`` (m) at the start (index 0) and after each move
    :param user_ids_per_move: a persistent id per user of each snapshot ``(U_t,)``
    :param fleet_events: checked fleet events (arrivals at given intersections)
    :param start_positions: the initial fleet's start intersections ``(I0, 2)``
    :param move_s: seconds per move
    :param deployed: the fleet starts deployed at a planned placement for the first users (a
        controller then flies its ``deployed_start`` occasion,
        :data:`sb3_mun.evaluation.controller.NETWORK_OCCASIONS`); ``False``: start
        intersections that are not a placement (e.g. the launch sites)
    """

    users_per_move: List[np.ndarray]
    user_ids_per_move: List[np.ndarray]
    fleet_events: List[FleetEvent]
    start_positions: np.ndarray
    move_s: float = 10.0
    deployed: bool = False

    def __post_init__(self) -> None:
        check_deployed(self.deployed, self.start_positions)
        self.deployed = bool(self.deployed)

    @property
    def n_moves(self) -> int:
        """Moves of the mission."""
        return len(self.users_per_move) - 1


@dataclass
class DynamicEpisode:
    """One flight through a mission.

    :param positions: per move ``t = 0..T`` the fleet's positions ``(I_t, 2)`` after move
        ``t`` (index 0: at the start), before the events of move ``t + 1``
    :param uav_numbers: per move the fleet's UAV numbers ``(I_t,)`` in ``positions`` order
    :param served_total: users served after each move ``(T + 1,)`` (index 0: at the start)
    :param serving: per move the serving UAV's number of each user ``(U_t,)`` (-1 unserved)
    :param user_ids: per move the users' ids ``(U_t,)``
    """

    positions: List[np.ndarray]
    uav_numbers: List[np.ndarray]
    served_total: np.ndarray
    serving: List[np.ndarray] = field(default_factory=list)
    user_ids: List[np.ndarray] = field(default_factory=list)

    @property
    def mean_served(self) -> float:
        """Users served, averaged over the moves (the start excluded)."""
        return float(self.served_total[1:].mean())

    @property
    def final_served(self) -> int:
        """Users served after the last move."""
        return int(self.served_total[-1])


def check_deployed(deployed: Any, start_positions: Any) -> None:
    """A ``deployed`` flag (:attr:`Mission.deployed`): a bool, and ``True`` only with given
    start positions.

    :param deployed: the flag
    :param start_positions: the start positions given with it (``None``: none)
    """
    if not isinstance(deployed, (bool, np.bool_)):
        raise ValueError(f"deployed={deployed!r}: must be a bool")
    if deployed and start_positions is None:
        raise ValueError("deployed=True: a deployed fleet needs its start_positions (the planned placement)")


def _check_mobility(mobility: Union[str, UserMobility], params: Optional[Dict[str, Any]]) -> UserMobility:
    if isinstance(mobility, UserMobility):
        if params:
            raise ValueError("mobility_params go with a mobility name, not a UserMobility instance")
        return mobility
    return make_mobility(mobility, **dict(params or {}))


def _draw_arrivals(events: List[FleetEvent], rng: np.random.Generator, grid_m: int) -> List[FleetEvent]:
    """The events with an intersection drawn for every arrival that has none."""
    return [FleetEvent(e.move, e.kind, tuple(int(v) for v in rng.integers(0, grid_m, 2)))
            if e.kind == "arrive" and e.target is None else e for e in events]


def make_mission(cfg: MUNConfig, users_xy: np.ndarray, mobility: Union[str, UserMobility] = "static",
                 n_moves: int = 60, seed: int = 0, events: Optional[Sequence[Sequence]] = None,
                 mobility_params: Optional[Dict[str, Any]] = None,
                 uav_speed_mps: float = UAV_SPEED_MPS) -> Mission:
    """A mission from a UD: the users move by ``mobility`` for ``n_moves`` moves of
    ``cfg.cell_m / uav_speed_mps`` seconds; arrivals without an intersection get one drawn here,
    so every flight of the mission sees the same fleet.

    :param cfg: the scenario (``n_uavs``: the initial fleet)
    :param users_xy: the users at the start ``(U, 2)`` (m)
    :param mobility: a mobility name (:data:`sb3_mun.core.mobility.MOBILITY_MODELS`) or model
    :param n_moves: moves of the mission
    :param seed: seed of the mobility model, the start intersections and random arrivals
    :param events: fleet events ``(move, "lose", uav)`` / ``(move, "arrive", (x, y) or None)``
    :param mobility_params: keyword arguments of :func:`~sb3_mun.core.mobility.make_mobility`
    :param uav_speed_mps: UAV speed (m/s)
    """
    if not (isinstance(n_moves, int) and n_moves >= 1):
        raise ValueError(f"n_moves={n_moves!r}: must be an int >= 1")
    if not uav_speed_mps > 0:
        raise ValueError(f"uav_speed_mps={uav_speed_mps!r}: must be > 0 (m/s)")
    model = _check_mobility(mobility, mobility_params)
    rng = np.random.default_rng(np.random.SeedSequence(entropy=int(seed), spawn_key=(22,)))
    start = random_start_positions(rng, cfg.n_uavs, cfg.grid_m)
    checked = fleet_events(events, cfg.n_uavs, cfg.grid_m, n_moves)
    checked = _draw_arrivals(checked, rng, cfg.grid_m)
    move_s = cfg.cell_m / uav_speed_mps
    model.reset(validate_users(users_xy, cfg), cfg.side_m, rng)
    users, ids = [model.positions], [model.ids]
    for _ in range(n_moves):
        model.step(move_s)
        users.append(model.positions)
        ids.append(model.ids)
    return Mission(users, ids, checked, start, move_s)


def trace_mission(cfg: MUNConfig, users_per_move: Sequence[np.ndarray],
                  user_ids_per_move: Optional[Sequence[np.ndarray]] = None,
                  events: Optional[Sequence[Sequence]] = None, start_positions: Optional[np.ndarray] = None,
                  seed: int = 0, uav_speed_mps: float = UAV_SPEED_MPS, deployed: bool = False) -> Mission:
    """A mission from given user positions per move (a user's own mobility traces).

    :param cfg: the scenario
    :param users_per_move: users ``(U_t, 2)`` (m) at the start and after each move
    :param user_ids_per_move: their persistent ids (default ``arange(U_t)`` per snapshot)
    :param events: fleet events; arrivals without an intersection get one drawn from ``seed``
    :param start_positions: the initial fleet's intersections ``(I0, 2)`` (default: seeded random)
    :param seed: seed of the default start intersections and random arrivals
    :param uav_speed_mps: UAV speed (m/s)
    :param deployed: ``start_positions`` are a planned placement for the first users
        (:attr:`Mission.deployed`)
    """
    check_deployed(deployed, start_positions)
    users = [validate_users(u, cfg) for u in users_per_move]
    if len(users) < 2:
        raise ValueError(f"users_per_move has {len(users)} snapshot(s): expected the start and at least one move")
    ids = trace_user_ids(users, user_ids_per_move)
    rng = np.random.default_rng(np.random.SeedSequence(entropy=int(seed), spawn_key=(22,)))
    start = random_start_positions(rng, cfg.n_uavs, cfg.grid_m)
    if start_positions is not None:
        start = check_grid_positions(start_positions, cfg.n_uavs, cfg.grid_m, "start_positions")
    checked = fleet_events(events, cfg.n_uavs, cfg.grid_m, len(users) - 1)
    checked = _draw_arrivals(checked, rng, cfg.grid_m)
    return Mission(users, ids, checked, start, cfg.cell_m / uav_speed_mps, deployed=deployed)


def fly_missions(policy, cfg: MUNConfig, missions: Sequence[Mission], refine: bool = True,
                 seed: int = 0) -> List[DynamicEpisode]:
    """Fly a policy's controller closed loop through missions, in lockstep (one ``predict`` per
    move on the states of every live UAV the network moves).

    With a refinement phase (``policy.refinement``, :mod:`sb3_mun.evaluation.controller`) the
    network flies the first ``network_moves`` moves after each of the refinement's
    ``network_after`` occasions: the start (``deployed_start`` for a mission whose fleet starts
    deployed, :attr:`Mission.deployed`, else ``start``), a UAV lost (``loss``), a UAV arriving
    (``arrival``); the other moves are best-response sweeps on the users of that move
    (:class:`sb3_mun.placements.best_response.BestResponseRefiner`), whose targets restart
    from the fleet's positions after every fleet event.

    :param policy: an SB3 model or a wrapper with ``predict`` (e.g.
        :class:`sb3_mun.policies.symmetry.SymmetrizedPolicy`); its observation space must be
        the env's (``MUNConfig(observation="local")`` for any fleet)
    :param cfg: the scenario (``n_uavs``: the initial fleet of every mission)
    :param missions: the missions
    :param refine: fly the policy's refinement phase; ``False``: the network alone
    :param seed: RB seed of the sweeps' scoring under ``rb_model="random"``
    """
    refinement = refinement_of(policy) if refine else None
    network_until = [math.inf if refinement is None else
                     refinement.network_moves(cfg, "deployed_start" if m.deployed else "start") for m in missions]
    # per mission, the moves before which the fleet changes, and the network's moves after them
    event_moves: List[Dict[int, int]] = []
    for m in missions:
        moves: Dict[int, int] = {}
        for e in m.fleet_events:
            n = 0 if refinement is None else refinement.network_moves(cfg, EVENT_OCCASIONS[e.kind])
            moves[e.move] = max(moves.get(e.move, 0), n)
        event_moves.append(moves)
    flights = [RefinementFlight(refinement, cfg, seed=seed) if refinement is not None else None for _ in missions]
    envs, obs, episodes = [], [], []
    served: List[List[int]] = []  # per mission, the served users per move
    expected = policy.observation_space.shape
    for mission in missions:
        if mission.start_positions.shape[0] != cfg.n_uavs:
            raise ValueError(f"a mission starts {mission.start_positions.shape[0]} UAVs, cfg.n_uavs={cfg.n_uavs}")
        env = MUNDynamicParallelEnv(cfg, horizon=mission.n_moves, uav_speed_mps=cfg.cell_m / mission.move_s)
        o, _ = env.reset(options={"users_per_move": mission.users_per_move,
                                  "user_ids_per_move": mission.user_ids_per_move,
                                  "fleet_events": mission.fleet_events,
                                  "uav_positions": mission.start_positions})
        if env.observation_space(env.possible_agents[0]).shape != expected:
            raise ValueError(f"the env's observations are {env.observation_space(env.possible_agents[0]).shape}, "
                             f"the policy's {expected}: fly a policy of MUNConfig(observation='local'), or one "
                             "trained on this grid")
        envs.append(env)
        obs.append(o)
        episodes.append(DynamicEpisode([], [], np.zeros(0)))
        served.append([])
        _record(episodes[-1], served[-1], env)
    for t in range(1, max((m.n_moves for m in missions), default=0) + 1):
        live = [k for k, env in enumerate(envs) if env.agents]
        if not live:
            break
        for k in live:
            if refinement is not None and t in event_moves[k]:  # the fleet changed before move t
                network_until[k] = max(network_until[k], t - 1 + event_moves[k][t])
                flights[k].reset()
        by_network = [k for k in live if t <= network_until[k]]
        if by_network:
            batch = np.stack([obs[k][a] for k in by_network for a in envs[k].agents])
            actions, _ = policy.predict(batch, deterministic=True)
        j = 0
        for k in live:
            env = envs[k]
            if t <= network_until[k]:
                acts = {a: int(actions[j + n]) for n, a in enumerate(env.agents)}
                j += len(env.agents)
            else:
                fleet = env.uav_positions
                flight_cfg = dataclasses.replace(cfg, n_uavs=max(1, fleet.shape[0]))
                if flights[k].cfg != flight_cfg:
                    flights[k].cfg = flight_cfg
                acts = dict(zip(env.agents, flights[k].moves(env.users_xy, fleet).tolist()))
            obs[k], _, _, _, _ = env.step(acts)
            _record(episodes[k], served[k], env)
    for ep, values in zip(episodes, served):
        ep.served_total = np.asarray(values, dtype=np.int64)
    return episodes


def _record(ep: DynamicEpisode, served: List[int], env: MUNDynamicParallelEnv) -> None:
    """Append the env's last move (the positions it was scored at) to ``ep`` and ``served``."""
    ep.positions.append(env.scored_positions)
    ep.uav_numbers.append(env.scored_uavs)
    ep.serving.append(env.scored_serving)
    ep.user_ids.append(env.user_ids.copy())
    served.append(env.scored_served_total)
