"""Settings of teacher-guided training (DAgger); their defaults are the package's
``sb3_mun/hyperparams/teacher.yml``, which a test keeps equal to the dataclass's."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from sb3_mun.config import fleet_sizes


@dataclass
class ImitationConfig:
    """Settings of :class:`~sb3_mun.imitation.dagger.DAgger` (saved in the run's ``config.yaml``).

    :param n_uavs: UAV counts per km^2 of the training UDs (each UD: one, uniformly, times the
        area of its grid, rounded: :meth:`fleet_sizes`); on the paper's 1 km^2 grid, the counts themselves
    :param grid_cells: grid sizes (cells per side) of the training UDs (each UD: one, uniformly);
        a grid other than the model's needs ``observation="local"``
    :param max_minutes: wall-time budget of the whole run (labelling included)
    :param first_round_uds: UDs of the roll-in round
    :param uds_per_round: fresh UDs of each DAgger round
    :param gradient_steps: minibatch updates after each round
    :param batch_size: samples per minibatch
    :param learning_rate: Adam's initial step size, decayed linearly in wall time to
        ``final_lr_fraction`` of it at the end of the budget
    :param final_lr_fraction: the learning rate at the end, as a fraction of the initial one
    :param weight_decay: Adam's L2 weight decay
    :param epsilon_rollin: probability of a random move in the roll-in
    :param epsilon_rollout: probability of a random move in the DAgger rollouts
    :param max_samples: size of the aggregated data set (oldest samples dropped)
    :param symmetry_augment: each minibatch under a random symmetry of the square
    :param eval_every_s: wall seconds between validations
    :param n_val_uds: stream UDs of the validation set (UAV counts in turn)
    :param n_jobs: processes for the teacher's placements
    :param teacher_restarts: local-search descents of the teacher
    :param radio_maps: city scenes to train on instead of ``grid_cells`` (empty: the grids): each
        training and validation UD on one of them, uniformly, over its square under its
        ray-traced table at the model's altitude, users in streets
        (:mod:`sb3_mun.imitation.scenarios`); a scene not named is never drawn
    """

    n_uavs: Tuple[int, ...] = (2, 3, 4, 5, 6)
    grid_cells: Tuple[int, ...] = (10,)
    max_minutes: float = 60.0
    first_round_uds: int = 1500
    uds_per_round: int = 400
    gradient_steps: int = 600
    batch_size: int = 256
    learning_rate: float = 1e-3
    final_lr_fraction: float = 0.05
    weight_decay: float = 1e-5
    epsilon_rollin: float = 0.3
    epsilon_rollout: float = 0.1
    max_samples: int = 1_500_000
    symmetry_augment: bool = True
    eval_every_s: float = 300.0
    n_val_uds: int = 100
    n_jobs: int = 2
    teacher_restarts: int = 5
    radio_maps: Tuple[str, ...] = ()

    def __post_init__(self) -> None:
        self.n_uavs = tuple(int(k) for k in self.n_uavs)
        self.grid_cells = tuple(int(g) for g in self.grid_cells)
        self.radio_maps = tuple(self.radio_maps)
        if not self.n_uavs or min(self.n_uavs) < 1:
            raise ValueError(f"ImitationConfig.n_uavs={self.n_uavs}: UAV counts must be >= 1")
        if not self.grid_cells or min(self.grid_cells) < 1:
            raise ValueError(f"ImitationConfig.grid_cells={self.grid_cells}: grid sizes must be >= 1 cell")
        for name in ("first_round_uds", "uds_per_round", "gradient_steps", "batch_size", "max_samples",
                     "n_val_uds", "n_jobs", "teacher_restarts"):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= 1):
                raise ValueError(f"ImitationConfig.{name}={v!r}: must be an int >= 1")
        bad_maps = [m for m in self.radio_maps if not (isinstance(m, str) and m)]
        if bad_maps or len(set(self.radio_maps)) != len(self.radio_maps):
            raise ValueError(f"ImitationConfig.radio_maps={list(self.radio_maps)}: distinct scene names (or "
                             "table paths), e.g. [etoile, florence, san_francisco]")
        if not self.max_minutes > 0:
            raise ValueError(f"ImitationConfig.max_minutes={self.max_minutes!r}: must be > 0")
        for name in ("epsilon_rollin", "epsilon_rollout", "final_lr_fraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"ImitationConfig.{name}={getattr(self, name)!r}: must lie in [0, 1]")
        if not self.learning_rate > 0:
            raise ValueError(f"ImitationConfig.learning_rate={self.learning_rate!r}: must be > 0")

    def fleet_sizes(self, grid_cells: int, cell_m: float) -> Tuple[int, ...]:
        """The UAV counts of training UDs on a grid: :attr:`n_uavs` times its area (km^2), rounded.

        :param grid_cells: cells per side
        :param cell_m: side of one cell (m)
        """
        return fleet_sizes(self.n_uavs, grid_cells, cell_m)
