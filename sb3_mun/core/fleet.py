"""A fleet that changes within an episode: UAV losses and arrivals at given moves.

An event is ``(move, "lose", uav)`` (UAV ``uav`` is lost before move ``move``: it does not make
that move or any later one) or ``(move, "arrive", (x, y))`` (a new UAV stands at grid
intersection ``(x, y)`` before move ``move`` and makes it), with ``(x, y) = None`` for an
intersection drawn uniformly by the environment's generator. Moves are numbered from 1 (the
first move of the episode): events of move 1 apply at the start. UAVs are numbered in the
order they join: ``0 .. I0 - 1`` the initial fleet, then one number per arrival in the order
of the events (the agent ``uav_<k>`` of :mod:`sb3_mun.envs.mun_dynamic_v0`).
"""

from __future__ import annotations

from typing import Iterable, List, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np

#: the kinds of event
FLEET_EVENT_KINDS = ("lose", "arrive")


class FleetEvent(NamedTuple):
    """One change of the fleet.

    :param move: the move before which it happens (1: at the start)
    :param kind: ``"lose"`` or ``"arrive"``
    :param target: the lost UAV's number (``"lose"``), or the arrival intersection ``(x, y)``
        (``None``: drawn at random) (``"arrive"``)
    """

    move: int
    kind: str
    target: Union[int, Tuple[int, int], None]


def fleet_events(events: Optional[Iterable[Sequence]], n_uavs: int, grid_m: int,
                 horizon: Optional[int] = None) -> List[FleetEvent]:
    """Checked events, sorted by move (stable: events of one move keep their order).

    :param events: ``(move, kind, target)`` triples (or :class:`FleetEvent`); ``None``: none
    :param n_uavs: UAVs of the initial fleet
    :param grid_m: intersections per side
    :param horizon: moves of the episode (events must fall in ``1..horizon``); ``None``: any
    :raise ValueError: naming the event and what is wrong with it
    """
    out: List[FleetEvent] = []
    for k, event in enumerate(events or ()):
        try:
            move, kind, target = event
        except (TypeError, ValueError):
            raise ValueError(f"fleet_events[{k}]={event!r}: expected (move, 'lose' | 'arrive', target)") from None
        if not (isinstance(move, int) and not isinstance(move, bool) and move >= 1
                and (horizon is None or move <= horizon)):
            raise ValueError(f"fleet_events[{k}]={event!r}: move must be an int in 1..{horizon or 'horizon'}")
        if kind not in FLEET_EVENT_KINDS:
            raise ValueError(f"fleet_events[{k}]={event!r}: kind must be one of {FLEET_EVENT_KINDS}")
        if kind == "arrive" and target is not None:
            try:
                x, y = (int(v) for v in target)
                ok = all(float(v) == int(v) for v in target)
            except (TypeError, ValueError):
                ok = False
            if not ok or not (0 <= x < grid_m and 0 <= y < grid_m):
                raise ValueError(f"fleet_events[{k}]={event!r}: an arrival's target is None or a grid "
                                 f"intersection (x, y) with 0 <= x, y < {grid_m}")
            target = (x, y)
        if kind == "lose" and not (isinstance(target, int) and not isinstance(target, bool) and target >= 0):
            raise ValueError(f"fleet_events[{k}]={event!r}: a loss's target is a UAV number >= 0")
        out.append(FleetEvent(int(move), kind, target))
    out.sort(key=lambda e: e.move)
    # every lost UAV must exist (initial or arrived before) and be lost once
    joined, lost = n_uavs, set()
    for event in out:
        if event.kind == "arrive":
            joined += 1
        elif event.target >= joined or event.target in lost:
            raise ValueError(f"fleet event {tuple(event)}: UAV {event.target} is not in the fleet before "
                             f"move {event.move} ({'lost already' if event.target in lost else 'never joined'})")
        else:
            lost.add(event.target)
    return out


def fleet_size_after(events: Sequence[FleetEvent], n_uavs: int, move: int) -> int:
    """UAVs in the fleet during ``move`` (the events of moves ``<= move`` applied).

    :param events: checked events (:func:`fleet_events`)
    :param n_uavs: UAVs of the initial fleet
    :param move: a move (1-based)
    """
    return n_uavs + sum(1 if e.kind == "arrive" else -1 for e in events if e.move <= move)


def total_uavs(events: Sequence[FleetEvent], n_uavs: int) -> int:
    """UAVs that are ever in the fleet (the initial ones and every arrival).

    :param events: checked events
    :param n_uavs: UAVs of the initial fleet
    """
    return n_uavs + sum(e.kind == "arrive" for e in events)


def apply_fleet_events(events: Sequence[FleetEvent], move: int, n_uavs: int, numbers: Sequence[int],
                       positions: np.ndarray, rng: Optional[np.random.Generator] = None, grid_m: int = 0):
    """The fleet after the events of ``move``.

    :param events: checked events (:func:`fleet_events`)
    :param move: the move whose events apply (1: at the start)
    :param n_uavs: UAVs of the initial fleet (arrivals are numbered on from it, in order)
    :param numbers: the fleet's UAV numbers before the events
    :param positions: their grid positions ``(I, 2)``, in ``numbers`` order
    :param rng: draws the intersection of an arrival without one (uniform over the grid)
    :param grid_m: intersections per side (with ``rng``)
    :return: ``(numbers, positions, lost, arrived)``: the new fleet (arrivals appended) and the
        numbers of the UAVs lost and arrived
    """
    numbers = list(numbers)
    positions = np.asarray(positions, dtype=np.int64).reshape(-1, 2)
    next_number = n_uavs + sum(e.kind == "arrive" for e in events if e.move < move)
    lost: List[int] = []
    arrived: List[int] = []
    for event in events:
        if event.move != move:
            continue
        if event.kind == "lose":
            j = numbers.index(event.target)
            del numbers[j]
            positions = np.delete(positions, j, axis=0)
            lost.append(event.target)
            continue
        xy = event.target
        if xy is None:
            if rng is None:
                raise ValueError(f"fleet event {tuple(event)}: an arrival without an intersection needs an rng")
            xy = tuple(int(v) for v in rng.integers(0, grid_m, 2))
        numbers.append(next_number)
        positions = np.concatenate([positions, np.array([xy], dtype=np.int64)])
        arrived.append(next_number)
        next_number += 1
    return numbers, positions, lost, arrived


def serving_numbers(serving: np.ndarray, numbers: Sequence[int]) -> np.ndarray:
    """Each user's serving UAV as its number: ``serving`` indexes the fleet's positions
    (``-1``: unserved), ``numbers`` is the fleet in that order.

    :param serving: ``(U,)`` indices into the fleet (-1 unserved)
    :param numbers: the fleet's UAV numbers ``(I,)``
    :return: ``(U,)`` UAV numbers (-1 unserved)
    """
    serving = np.asarray(serving, dtype=np.int64)
    numbers = np.asarray(numbers, dtype=np.int64)
    if len(numbers) == 0:
        return np.full(serving.shape, -1, dtype=np.int64)
    return np.where(serving >= 0, numbers[np.maximum(serving, 0)], -1)
