"""Tracking baselines flown through missions, and the metrics of a flight.

Every flown baseline obeys the policy's rules: it starts from the mission's start
intersections, each UAV moves at most one cell per move, the fleet changes by the mission's
events, and a plan for move ``t`` reads the users of snapshot ``t - 1`` (what the policy
observes when it decides move ``t``), scored on the users after the move:

- ``greedy re-planner``: a centralised controller that places the current fleet greedily
  (:func:`sb3_mun.placements.baselines.greedy_positions`) on every snapshot, matches UAVs to
  the targets by minimum total distance and moves each one cell toward its target
  (:func:`sb3_mun.placements.teacher.move_labels`, the first correct move in action order);
- ``K-means every k``: K-means targets (:func:`~sb3_mun.placements.baselines.kmeans_positions`)
  recomputed every ``k`` moves and whenever the fleet changes, flown toward the same way;
- ``held``: the best-known placement of the start, teleported there and held (no tracking;
  a lost UAV is gone, an arriving one hovers where it arrives);
- ``best response``: one best-response sweep per move on the users seen
  (:class:`sb3_mun.placements.best_response.BestResponseRefiner`, the four neighbouring
  intersections, the whole network's served users), the distributed refinement alone.

The ``upper bound`` is the best placement found for each snapshot (the local search of
:func:`sb3_mun.placements.baselines.best_known_search`, exhaustive where it can be) with the
fleet of that move, teleported there: no flyable policy reaches it. Metrics
(:func:`flight_metrics`): served users averaged over the mission and as % of the upper bound,
handoffs per user per minute, and the moves until service is back above 90 % of the upper
bound after each fleet event.
"""

from __future__ import annotations

import dataclasses
import hashlib
from typing import Dict, List, Optional, Tuple

import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.core.association import AssociationParams, associate_positions
from sb3_mun.core.channel import ChannelParams
from sb3_mun.core.fleet import apply_fleet_events, serving_numbers
from sb3_mun.core.geometry import apply_moves, grid_to_xy
from sb3_mun.core.records import pack
from sb3_mun.evaluation.missions import DynamicEpisode, Mission
from sb3_mun.placements.baselines import best_known_search, greedy_positions, kmeans_positions
from sb3_mun.placements.best_response import BestResponseRefiner
from sb3_mun.placements.teacher import move_labels

#: fraction of the upper bound that counts as service restored after a fleet event
RECOVERY_FRACTION = 0.9
#: local-search descents of the per-snapshot upper bound (one descent from the greedy
#: placement; exhaustive where the placements are few, e.g. up to 3 UAVs on 11 x 11)
BOUND_RESTARTS = 1


class Scorer:
    """Served users and the serving UAV of each user for placements of one scenario (full
    association, :func:`sb3_mun.core.association.associate_positions`).

    :param cfg: the scenario
    """

    def __init__(self, cfg: MUNConfig) -> None:
        self.cfg = cfg
        self._cp = pack(ChannelParams.from_config(cfg))
        self._ap = pack(AssociationParams.from_config(cfg))

    def __call__(self, users_xy: np.ndarray, positions: np.ndarray) -> Tuple[int, np.ndarray]:
        """``(served_total, serving)`` with ``serving[u]`` the index into ``positions`` (-1)."""
        if len(positions) == 0:
            return 0, np.full(len(users_xy), -1, dtype=np.int64)
        serving, _ = associate_positions(np.ascontiguousarray(users_xy, dtype=np.float64),
                                         grid_to_xy(np.asarray(positions, dtype=np.int64), self.cfg),
                                         self._cp, self._ap, 0)
        return int((serving >= 0).sum()), serving


class SnapshotBounds:
    """The upper bound of a snapshot and fleet size, computed once (snapshots repeat: static
    users, the same missions flown with other fleet events).

    :param cfg: the scenario (``n_uavs`` replaced per fleet size)
    :param restarts: local-search descents
    """

    def __init__(self, cfg: MUNConfig, restarts: int = BOUND_RESTARTS) -> None:
        self.cfg = cfg
        self.restarts = restarts
        self._cache: Dict[Tuple[bytes, int], Tuple[int, np.ndarray]] = {}

    def __call__(self, users_xy: np.ndarray, n_uavs: int) -> Tuple[int, np.ndarray]:
        """``(served, positions)`` of the best placement found for ``n_uavs`` UAVs."""
        key = (hashlib.blake2b(np.ascontiguousarray(users_xy, dtype=np.float64).tobytes(), digest_size=16).digest(),
               int(n_uavs))
        if key not in self._cache:
            if n_uavs == 0:
                self._cache[key] = (0, np.zeros((0, 2), dtype=np.int64))
            else:
                r = best_known_search(users_xy, dataclasses.replace(self.cfg, n_uavs=int(n_uavs)), budget_s=1e6,
                                      max_restarts=self.restarts)
                self._cache[key] = (int(r.served), r.positions)
        return self._cache[key]


def _toward(positions: np.ndarray, targets: np.ndarray, grid_m: int) -> np.ndarray:
    """Each UAV one cell toward its matched target (the first correct move in action order)."""
    if len(positions) == 0:
        return positions
    labels = move_labels(positions, targets, grid_m)
    return apply_moves(positions, labels.argmax(axis=1).astype(np.int64), grid_m)


def fly_baseline(kind: str, mission: Mission, cfg: MUNConfig, scorer: Scorer, bounds: SnapshotBounds,
                 period: int = 1, seed: int = 0) -> DynamicEpisode:
    """One flight of a tracking baseline through a mission.

    :param kind: ``"greedy"`` (re-planned every move), ``"kmeans"`` (every ``period`` moves),
        ``"held"`` (the start's best-known placement held), ``"best_response"`` (one sweep per
        move) or ``"bound"`` (the per-snapshot upper bound, teleported)
    :param mission: the mission
    :param cfg: the scenario (``n_uavs``: the initial fleet)
    :param scorer: the scenario's :class:`Scorer`
    :param bounds: the scenario's :class:`SnapshotBounds`
    :param period: K-means re-placement period (moves)
    :param seed: K-means seed
    """
    if kind not in ("greedy", "kmeans", "held", "bound", "best_response"):
        raise ValueError(f"kind={kind!r}: expected 'greedy', 'kmeans', 'held', 'bound' or 'best_response'")
    if not (isinstance(period, int) and period >= 1):
        raise ValueError(f"period={period!r}: must be an int >= 1 (moves)")
    grid_m = cfg.grid_m
    numbers, positions, _, _ = apply_fleet_events(mission.fleet_events, 1, cfg.n_uavs, range(cfg.n_uavs),
                                                  mission.start_positions)
    users0 = mission.users_per_move[0]
    if kind in ("held", "bound"):
        positions = bounds(users0, len(numbers))[1].copy()
    ep = DynamicEpisode([], [], np.zeros(0))
    served_total = []

    def record(t: int, pos: np.ndarray, fleet: List[int]) -> None:
        users = mission.users_per_move[t]
        served, serving = scorer(users, pos)
        ep.positions.append(pos.copy())
        ep.uav_numbers.append(np.asarray(fleet, dtype=np.int64))
        ep.serving.append(serving_numbers(serving, fleet))
        ep.user_ids.append(mission.user_ids_per_move[t])
        served_total.append(served)

    record(0, positions, numbers)
    targets: Optional[np.ndarray] = None
    planned_fleet: Optional[Tuple[int, ...]] = None
    for t in range(1, mission.n_moves + 1):
        if t > 1:
            numbers, positions, _, _ = apply_fleet_events(mission.fleet_events, t, cfg.n_uavs, numbers, positions)
        seen = mission.users_per_move[t - 1]
        k = len(numbers)
        if kind == "bound":
            positions = bounds(mission.users_per_move[t], k)[1].copy()
        elif kind == "greedy" and k:
            positions = _toward(positions, greedy_positions(seen, dataclasses.replace(cfg, n_uavs=k)), grid_m)
        elif kind == "best_response" and k and len(seen):
            sweep = BestResponseRefiner(seen, dataclasses.replace(cfg, n_uavs=k), seed=seed).sweep(positions)[0]
            positions = _toward(positions, sweep, grid_m)
        elif kind == "kmeans" and k:
            if targets is None or (t - 1) % period == 0 or planned_fleet != tuple(numbers):
                targets = kmeans_positions(seen, dataclasses.replace(cfg, n_uavs=k), seed=seed) \
                    if len(seen) >= k else positions.copy()
                planned_fleet = tuple(numbers)
            positions = _toward(positions, targets, grid_m)
        record(t, positions, numbers)
    ep.served_total = np.asarray(served_total, dtype=np.int64)
    return ep


def bound_served(mission: Mission, episode: DynamicEpisode, bounds: SnapshotBounds) -> np.ndarray:
    """The upper bound of every move of a flight ``(T + 1,)``: the best placement found for
    that move's users with that move's fleet size.

    :param mission: the mission flown
    :param episode: the flight (its fleet sizes per move)
    :param bounds: the scenario's :class:`SnapshotBounds`
    """
    return np.array([bounds(users, len(fleet))[0]
                     for users, fleet in zip(mission.users_per_move, episode.uav_numbers)], dtype=np.int64)


def handoffs(episode: DynamicEpisode) -> int:
    """User handoffs of a flight: a user served after two consecutive moves by two different
    UAVs (a user dropped or picked up is no handoff).

    :param episode: the flight
    """
    total = 0
    for t in range(1, len(episode.serving)):
        prev_ids, prev_uav = episode.user_ids[t - 1], episode.serving[t - 1]
        ids, uav = episode.user_ids[t], episode.serving[t]
        common, i_prev, i_now = np.intersect1d(prev_ids, ids, assume_unique=True, return_indices=True)
        a, b = prev_uav[i_prev], uav[i_now]
        total += int(np.count_nonzero((a >= 0) & (b >= 0) & (a != b)))
    return total


def recovery_moves(mission: Mission, served: np.ndarray, bound: np.ndarray,
                   fraction: float = RECOVERY_FRACTION) -> List[Tuple[int, Optional[int]]]:
    """After each fleet event, the moves until the served users are back above ``fraction``
    of the upper bound of the new fleet.

    :param mission: the mission (its event moves)
    :param served: served users per move ``(T + 1,)``
    :param bound: upper bound per move ``(T + 1,)``
    :param fraction: the level that counts as restored
    :return: per event move ``m`` (events of one move counted once), ``(m, d)``: move ``m + d`` is
        the first from ``m`` on at the level (``d = 0``: never below it), ``None`` if the
        mission ends first
    """
    out = []
    for m in sorted({e.move for e in mission.fleet_events if e.move > 1}):
        d = next((t - m for t in range(m, len(served)) if served[t] >= fraction * bound[t]), None)
        out.append((m, d))
    return out


def flight_metrics(mission: Mission, episode: DynamicEpisode, bound: np.ndarray) -> Dict[str, object]:
    """The metrics of one flight.

    :param mission: the mission
    :param episode: the flight
    :param bound: the upper bound per move (:func:`bound_served`)
    :return: ``mean_served`` (moves 1..T), ``mean_bound``, ``pct_bound`` (100 * ratio of the
        two), ``handoffs_per_user_min`` (handoffs over the users' minutes in the mission),
        ``recovery`` (:func:`recovery_moves`)
    """
    served = np.asarray(episode.served_total, dtype=np.float64)
    user_minutes = sum(len(u) for u in mission.users_per_move[1:]) * mission.move_s / 60.0
    mean_bound = float(bound[1:].mean())
    return {"mean_served": float(served[1:].mean()), "mean_bound": mean_bound,
            "pct_bound": 100.0 * float(served[1:].mean()) / mean_bound if mean_bound > 0 else 100.0,
            "handoffs_per_user_min": handoffs(episode) / user_minutes if user_minutes > 0 else 0.0,
            "recovery": recovery_moves(mission, served, bound)}

