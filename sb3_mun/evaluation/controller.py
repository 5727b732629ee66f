"""The shipped controller: a trained network, then a refinement phase that finishes its work.

A model folder may hold ``controller.yaml`` beside its ``config.yaml``::

    refinement: best_response   # the finishing phase (sb3_mun.placements.best_response)
    network_fraction: 0.5       # the network flies this share of the episode's moves first
    network_after: [start]      # ... after these occasions (NETWORK_OCCASIONS)
    reach: 3                    # a UAV's best-response targets lie within 3 cells along each axis
    shortlist: 4                # of which it scores its 4 neighbours and 4 farther ones
    rotate: 8                   # and 8 more farther ones, the next 8 at every move

With it, :func:`sb3_mun.evaluation.rollout.rollout` (and ``rollout_many``, the mission flights)
fly the network for the first ``round(network_fraction * episode_steps)`` moves after each
occasion of ``network_after``, and one best-response sweep per move otherwise: every UAV in
turn takes its move that serves the most users given the moves the UAVs before it announced
(one intersection per move, as the network's moves). The occasions
(:data:`NETWORK_OCCASIONS`): ``start``, a flight from start intersections that are not a
planned placement; ``deployed_start``, a flight whose fleet starts deployed at a planned
placement (:attr:`sb3_mun.evaluation.missions.Mission.deployed`); ``loss`` and ``arrival``, a
UAV of a mission lost or arriving (which every UAV is told). ``refine=False`` flies the network
alone.

:func:`load_refinement` reads the file; :func:`sb3_mun.evaluation.loading.load_model` attaches
it to the model it loads (``model.refinement``), so the controller travels with the model.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Dict, Optional, Tuple

import numpy as np
import yaml

from sb3_mun.common.files import PathLike
from sb3_mun.config import MUNConfig
from sb3_mun.placements.best_response import BestResponseRefiner, hearing_range, moves_toward, rotation_sweeps

#: the controller file of a model folder
CONTROLLER_FILE = "controller.yaml"
#: the refinement phases a controller can have
REFINEMENTS = ("best_response",)
#: the occasions after which the network can fly its moves: a start that is not a planned
#: placement, a start deployed at one, a UAV lost, a UAV arriving
NETWORK_OCCASIONS = ("start", "deployed_start", "loss", "arrival")
#: the occasion of each fleet event's kind (:mod:`sb3_mun.core.fleet`)
EVENT_OCCASIONS = {"lose": "loss", "arrive": "arrival"}
#: the fields of ``controller.yaml``
FIELDS = ("refinement", "network_fraction", "network_after", "reach", "shortlist", "rotate")


@dataclass(frozen=True)
class Refinement:
    """The refinement phase of a controller.

    :param refinement: the phase's rule (:data:`REFINEMENTS`)
    :param network_fraction: share of ``cfg.episode_steps`` the network flies first, in ``[0, 1]``
    :param network_after: the occasions (:data:`NETWORK_OCCASIONS`) after which the network
        flies those moves; after any other, best response flies (a list in ``controller.yaml``,
        a tuple here; default: every occasion)
    :param reach: cells along each axis within which a UAV picks its best-response target
        (:class:`sb3_mun.placements.best_response.BestResponseRefiner`; 1: the four
        neighbouring intersections)
    :param shortlist: with ``reach > 1``, the farther candidates a UAV scores besides its four
        neighbouring intersections: those covering the most users no other UAV covers
        (``None``: every candidate)
    :param rotate: with a shortlist, the farther candidates a UAV scores besides it at each
        move, the next ones in the shortlist's order at every move (so that a UAV at rest goes
        on looking farther, a bounded number of candidates per decision)
    """

    refinement: str = "best_response"
    network_fraction: float = 0.5
    network_after: Tuple[str, ...] = NETWORK_OCCASIONS
    reach: int = 1
    shortlist: Optional[int] = None
    rotate: int = 0

    def __post_init__(self) -> None:
        if self.refinement not in REFINEMENTS:
            raise ValueError(f"refinement={self.refinement!r}: expected one of {REFINEMENTS}")
        f = self.network_fraction
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not math.isfinite(f) or not 0 <= f <= 1:
            raise ValueError(f"network_fraction={f!r}: must be a number in [0, 1]")
        after = self.network_after
        if (not isinstance(after, (list, tuple)) or any(not isinstance(o, str) or o not in NETWORK_OCCASIONS
                                                        for o in after) or len(set(after)) != len(after)):
            raise ValueError(f"network_after={after!r}: must be a list of distinct occasions of {NETWORK_OCCASIONS}")
        object.__setattr__(self, "network_after", tuple(after))
        if isinstance(self.reach, bool) or not isinstance(self.reach, int) or self.reach < 1:
            raise ValueError(f"reach={self.reach!r}: must be an int >= 1 (cells)")
        k = self.shortlist
        if k is not None and (isinstance(k, bool) or not isinstance(k, int) or k < 0):
            raise ValueError(f"shortlist={k!r}: must be null or an int >= 0")
        r = self.rotate
        if isinstance(r, bool) or not isinstance(r, int) or r < 0:
            raise ValueError(f"rotate={r!r}: must be an int >= 0")
        if r > 0 and (k is None or self.reach < 2):
            raise ValueError(f"rotate={r!r}: needs a shortlist and reach >= 2 (shortlist={k!r}, reach={self.reach!r})")

    def refiner(self, users_xy: np.ndarray, cfg: MUNConfig, seed: int = 0) -> BestResponseRefiner:
        """The best-response sweeps of this phase on ``users_xy``: each UAV scores its
        candidates by what it hears of (the UAVs within
        :func:`~sb3_mun.placements.best_response.hearing_range` and their users).

        :param users_xy: the users ``(U, 2)`` (m)
        :param cfg: the scenario
        :param seed: RB seed of the scoring under ``rb_model="random"``
        """
        return BestResponseRefiner(users_xy, cfg, seed=seed, reach=self.reach,
                                   range_cells=hearing_range(cfg, self.reach), shortlist=self.shortlist,
                                   rotate=self.rotate)

    def network_moves(self, cfg: MUNConfig, after: str = "start") -> int:
        """Moves the network flies after the occasion ``after`` before the refinement:
        ``round(network_fraction * episode_steps)`` if ``after`` is one of ``network_after``,
        else 0.

        :param cfg: the scenario
        :param after: an occasion of :data:`NETWORK_OCCASIONS`
        """
        if after not in NETWORK_OCCASIONS:
            raise ValueError(f"after={after!r}: expected one of {NETWORK_OCCASIONS}")
        if after not in self.network_after:
            return 0
        return int(round(self.network_fraction * cfg.episode_steps))

    def to_dict(self) -> Dict[str, Any]:
        """The fields, as ``controller.yaml`` holds them."""
        return {**asdict(self), "network_after": list(self.network_after)}

    @classmethod
    def from_dict(cls, data: Dict[str, Any], source: str = "controller") -> "Refinement":
        """A refinement from ``controller.yaml``'s mapping.

        :param data: the mapping
        :param source: what to name in errors (the file)
        """
        if not isinstance(data, dict):
            raise ValueError(f"{source}: expected a mapping with fields of {FIELDS}")
        unknown = sorted(set(data) - set(FIELDS))
        if unknown:
            raise ValueError(f"{source}: unknown field(s) {unknown}; expected fields of {FIELDS}")
        try:
            return cls(**data)
        except ValueError as exc:
            raise ValueError(f"{source}: {exc}") from None


def load_refinement(folder: PathLike) -> Optional[Refinement]:
    """The refinement of the model folder ``folder`` (its ``controller.yaml``), or ``None``.

    :param folder: a model's folder
    :raises ValueError: a file that is not valid YAML or names an unknown field or value
    """
    path = Path(folder) / CONTROLLER_FILE
    if not path.is_file():
        return None
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"{path} is not valid YAML: {exc}") from None
    return Refinement.from_dict(data, source=str(path))


def refinement_of(model: Any) -> Optional[Refinement]:
    """The refinement a model carries (``model.refinement``, also through a wrapper's
    ``model.model``, e.g. :class:`sb3_mun.policies.symmetry.SymmetrizedPolicy`), or ``None``.

    :param model: an SB3 model or a wrapper of one
    """
    for m in (model, getattr(model, "model", None)):
        ref = getattr(m, "refinement", None)
        if isinstance(ref, Refinement):
            return ref
    return None


class RefinementFlight:
    """The refinement phase of one flight: a best-response target per UAV, improved by one
    sweep per move, and each UAV's move one intersection toward its target
    (:func:`sb3_mun.placements.best_response.moves_toward`). With ``reach=1`` a target is
    always one move away, so each move is the sweep's own.

    :param refinement: the phase
    :param cfg: the scenario (its channel and RBs score the sweeps)
    :param seed: RB seed of the sweeps' scoring under ``rb_model="random"``
    """

    def __init__(self, refinement: Refinement, cfg: MUNConfig, seed: int = 0) -> None:
        self.refinement = refinement
        self.cfg = cfg
        self.seed = seed
        self.targets: Optional[np.ndarray] = None
        self._users: Optional[np.ndarray] = None
        self._refiner: Optional[BestResponseRefiner] = None
        self.n_sweeps = 0
        self._quiet = 0

    def reset(self) -> None:
        """Forget the targets (the fleet changed, or the network flies again)."""
        self.targets = None
        self.n_sweeps = 0
        self._quiet = 0

    @property
    def quiet_sweeps_to_settle(self) -> int:
        """Sweeps in a row that move no target after which no later sweep on the same users
        moves one: 1, or with ``rotate`` enough sweeps for every UAV to have scored each of its
        candidates beyond the shortlist once."""
        ref = self.refinement
        return 1 + rotation_sweeps(ref.reach, ref.shortlist, ref.rotate)

    @property
    def settled(self) -> bool:
        """The last :attr:`quiet_sweeps_to_settle` sweeps moved no target: on the same users
        the targets stay where they are for good."""
        return self._quiet >= self.quiet_sweeps_to_settle

    def moves(self, users_xy: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """The fleet's actions ``(I,)`` for one move.

        :param users_xy: the users the UAVs see now ``(U, 2)`` (m)
        :param positions: the fleet's grid positions ``(I, 2)``, in UAV order
        """
        positions = np.asarray(positions, dtype=np.int64)
        if users_xy is not self._users or self._refiner is None:
            self._users = users_xy
            self._quiet = 0
            self._refiner = None if len(users_xy) == 0 else self.refinement.refiner(users_xy, self.cfg, self.seed)
        if self.targets is None or self.targets.shape != positions.shape:
            self.targets = positions.copy()
        if self._refiner is not None:
            self.targets, _, n_moved = self._refiner.sweep(self.targets, offset=self.n_sweeps, score=False)
            self.n_sweeps += 1
            self._quiet = self._quiet + 1 if n_moved == 0 else 0
        return moves_toward(positions, self.targets)


class WithRefinement:
    """A policy flown with a given refinement phase in place of its own (``None``: the network
    alone), for code that takes a policy (e.g. controller variants compared on the same
    network).

    :param policy: an SB3 model or a wrapper with ``predict``
    :param refinement: the phase its flights use, or ``None``
    """

    def __init__(self, policy: Any, refinement: Optional[Refinement]) -> None:
        self._policy = policy
        self.refinement = refinement

    @property
    def observation_space(self):
        """The policy's observation space."""
        return self._policy.observation_space

    def predict(self, observation: np.ndarray, deterministic: bool = True, **kwargs: Any):
        """The policy's actions (``predict`` of SB3)."""
        return self._policy.predict(observation, deterministic=deterministic, **kwargs)


class NetworkAlone(WithRefinement):
    """A policy without its refinement phase: the network's greedy moves for every move
    (``refine=False`` as a policy object, for code that takes a policy).

    :param policy: an SB3 model or a wrapper with ``predict``
    """

    def __init__(self, policy: Any) -> None:
        super().__init__(policy, None)
