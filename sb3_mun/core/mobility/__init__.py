"""User mobility: how the ground users move between two moves of the UAVs, and how they
arrive and leave.

A mobility model is a component with one interface, :class:`UserMobility`:
``reset(users_xy, side_m, rng)`` starts it from a UD, ``step(dt_s)`` advances the users by
``dt_s`` seconds, and ``positions``, ``ids`` and ``speeds_mps`` are its state. The models
(:data:`MOBILITY_MODELS`, built by name with :func:`make_mobility`):

- :class:`StaticMobility` (``"static"``, :mod:`.static`): nobody moves;
- :class:`RandomWaypoint` (``"random_waypoint"``, :mod:`.random_waypoint`): straight legs to
  uniform waypoints at uniform speeds, with optional pauses;
- :class:`GaussMarkov` (``"gauss_markov"``, :mod:`.gauss_markov`): a velocity with memory
  around a mean velocity;
- :class:`GroupMobility` (``"group"``, :mod:`.group`): reference point group mobility, whole
  hot spots drift;
- :class:`RoadMobility` (``"road"``, :mod:`.road`): users along a Manhattan grid of streets.

Any model takes a :class:`UserChurn` (``churn=``, :mod:`.churn`), Poisson arrivals and
exponential stays, so the number of users changes. The interface is :mod:`.base`; the units,
checks and the reflection at the borders they share are :mod:`.common`.

Units: metres, seconds, metres per second. One move of the UAVs takes
:func:`move_duration_s` seconds (a UAV crosses one 100 m cell at :data:`UAV_SPEED_MPS`,
10 s), the natural ``dt_s`` of a step. Users always stay inside ``[0, side_m]^2``: every
model *reflects* at the borders (a user that would cross a border continues as its mirror
image); nothing is clipped. All randomness comes from the ``rng`` given to ``reset``, so one
seed gives one trajectory.

State arrays are replaced at every step, never written in place: an array kept from one step
keeps that step's values.
"""

from __future__ import annotations

import inspect
from typing import Any, Dict

from sb3_mun.core.mobility.base import UserMobility
from sb3_mun.core.mobility.churn import UserChurn
from sb3_mun.core.mobility.common import (SPEED_CLASSES, UAV_SPEED_MPS, SpeedSpec, move_duration_s, reflect,
                                          trace_user_ids)
from sb3_mun.core.mobility.gauss_markov import GaussMarkov
from sb3_mun.core.mobility.group import GroupMobility
from sb3_mun.core.mobility.random_waypoint import RandomWaypoint
from sb3_mun.core.mobility.road import RoadMobility
from sb3_mun.core.mobility.static import StaticMobility

__all__ = [
    "MOBILITY_MODELS", "SPEED_CLASSES", "UAV_SPEED_MPS", "GaussMarkov", "GroupMobility", "RandomWaypoint",
    "RoadMobility", "SpeedSpec", "StaticMobility", "UserChurn", "UserMobility", "make_mobility", "move_duration_s",
    "reflect", "trace_user_ids",
]


#: the mobility models by name
MOBILITY_MODELS: Dict[str, type] = {cls.name: cls for cls in
                                    (StaticMobility, RandomWaypoint, GaussMarkov, GroupMobility, RoadMobility)}


def make_mobility(name: str, **params: Any) -> UserMobility:
    """A mobility model by its name in :data:`MOBILITY_MODELS`, with its parameters (each
    model's constructor; ``churn=`` a :class:`UserChurn` for any of them).

    :param name: ``"static"``, ``"random_waypoint"``, ``"gauss_markov"``, ``"group"`` or
        ``"road"``
    :param params: the model's parameters
    :raises ValueError: an unknown name or parameter, or a bad value (naming the field and value)
    """
    if name not in MOBILITY_MODELS:
        raise ValueError(f"name={name!r} is not a mobility model; one of {sorted(MOBILITY_MODELS)}")
    cls = MOBILITY_MODELS[name]
    known = [p for p in inspect.signature(cls).parameters if p != "self"]
    for key, value in params.items():
        if key not in known:
            raise ValueError(f"{key}={value!r} is not a parameter of {name!r}; its parameters: {known}")
    return cls(**params)
