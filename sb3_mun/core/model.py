"""One MUN step as one call: ``MUNModel(cfg).evaluate(users_xy, positions) -> StepResult``.

The model is made of components, each with ``params(cfg)`` (a typed record built from the
:class:`~sb3_mun.config.MUNConfig`) and a numba function:

- the channel (:class:`~sb3_mun.core.channel.PathLossChannel`): coverage, gains, SINR and
  RBs needed of every user-UAV pair;
- the association (:class:`TwoStageAssociation`): who serves whom with how many RBs;
- the reward (:class:`~sb3_mun.core.reward.PaperReward`): served users and each UAV's reward.

With the default components :meth:`MUNModel.evaluate` runs one fused compiled kernel,
:func:`evaluate_positions` (one dispatch per step: numba's per-call checks cost more than the
arithmetic at these sizes); with a component of your own it calls the components one by one,
so a new channel or reward is one class, with nothing else touched::

    class NoInterference:                       # a channel without interference
        @staticmethod
        def params(cfg):
            return pack(ChannelParams.from_config(cfg))

        @staticmethod
        @numba.njit
        def link(users_xy, uavs_xy, cp):        # -> covers, gain, sinr, n_need
            p = cp[0]; ...

    MUNModel(cfg, channel=NoInterference()).evaluate(users_xy, positions)
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple, Optional

import numba as nb
import numpy as np

from sb3_mun.common.numba_cache import flush_if_dependencies_changed
from sb3_mun.config import MUNConfig
from sb3_mun.core import association as _association
from sb3_mun.core import channel as _channel
from sb3_mun.core import geometry as _geometry
from sb3_mun.core import observation as _observation
from sb3_mun.core import reward as _reward
from sb3_mun.core.association import AssociationParams, associate_kernel, rb_seed_from
from sb3_mun.core.channel import PathLossChannel, link
from sb3_mun.core.geometry import check_grid_positions, check_users, coverage_stencil
from sb3_mun.core.observation import observation_map, observation_radius, uav_observations
from sb3_mun.core.records import merge, pack
from sb3_mun.core.reward import PaperReward, reward_parts


class StepResult(NamedTuple):
    """Everything a step computes at one placement.

    :param serving: serving UAV of each user ``(U,)`` (-1: unserved)
    :param rbs: RBs given to each user ``(U,)`` (0: unserved)
    :param served: served users per UAV ``(I,)``
    :param served_total: served users in all
    :param covered_density: density covered by any UAV (0 in ``"non_hm"`` mode)
    :param penalty: overlap penalty per UAV ``(I,)``
    :param reward: reward per UAV ``(I,)`` (paper units)
    :param obs: the UAVs' states ``(I, 3, M, M)`` (or ``(I, 6, W, W)`` windows) float32
    """

    serving: np.ndarray
    rbs: np.ndarray
    served: np.ndarray
    served_total: int
    covered_density: float
    penalty: np.ndarray
    reward: np.ndarray
    obs: np.ndarray


class TwoStageAssociation:
    """The paper's two-stage association (:mod:`sb3_mun.core.association`).

    An association component has ``params(cfg) -> record`` (a packed record) and
    ``associate``, a numba function
    ``(covers, gain, sinr, n_need, record, channel_record, rb_seed) -> (serving, rbs)`` as
    :func:`~sb3_mun.core.association.associate_kernel`.
    """

    associate = staticmethod(associate_kernel)

    @staticmethod
    def params(cfg: MUNConfig) -> np.ndarray:
        """The packed :class:`~sb3_mun.core.association.AssociationParams` of a scenario."""
        return pack(AssociationParams.from_config(cfg))


@nb.njit(cache=True)
def evaluate_positions(params: np.ndarray, stencil: np.ndarray, obs_radius: int, obs_coarse: int, users_xy: np.ndarray,
                       positions: np.ndarray, rb_seed: int, density: np.ndarray, obs_map: np.ndarray):
    """The default components' step in one compiled call: association, reward parts and
    observations at ``positions``.

    :param params: the channel, association and reward constants in one record
        (:func:`~sb3_mun.core.records.merge` of the packed
        :class:`~sb3_mun.core.channel.ChannelParams`,
        :class:`~sb3_mun.core.association.AssociationParams` and
        :class:`~sb3_mun.core.reward.RewardParams`)
    :param stencil: ``(M, M, M, M)`` coverage stencil
    :param obs_radius: the states' window radius, -1 for the whole-area state
        (:func:`~sb3_mun.core.observation.observation_radius`)
    :param obs_coarse: block side of the windows' coarse channels (``cfg.coarse_cells``)
    :param users_xy: users ``(U, 2)`` (m), float64
    :param positions: UAV grid indices ``(I, 2)``
    :param rb_seed: seed of the random RB order
    :param density: ``(M, M)`` reward density
    :param obs_map: ``(M, M)`` float32 state channel 0
    :return: the fields of :class:`StepResult`, in order
    """
    uavs_xy = positions.astype(np.float64) * params[0].cell_m
    covers, gain, sinr, n_need = link(users_xy, uavs_xy, params)
    serving, rbs = associate_kernel(covers, gain, sinr, n_need, params, params, rb_seed)
    served, total, dens, penalty, reward = reward_parts(serving, positions, density, stencil, params)
    obs = uav_observations(obs_map, positions, obs_radius, obs_coarse)
    return serving, rbs, served, total, dens, penalty, reward, obs


class MUNModel:
    """The numerical model of one scenario: channel, association and reward components with
    their records, the coverage stencil, and :meth:`evaluate`.

    :param cfg: the scenario
    :param channel: channel component (default :class:`~sb3_mun.core.channel.PathLossChannel`)
    :param association: association component (default :class:`TwoStageAssociation`)
    :param reward: reward component (default :class:`~sb3_mun.core.reward.PaperReward`)
    """

    def __init__(self, cfg: MUNConfig, channel: Any = None, association: Any = None, reward: Any = None) -> None:
        if not isinstance(cfg, MUNConfig):
            raise ValueError(f"cfg must be a MUNConfig, got {type(cfg).__name__}")
        self.cfg = cfg
        self.channel = channel if channel is not None else PathLossChannel()
        self.association = association if association is not None else TwoStageAssociation()
        self.reward = reward if reward is not None else PaperReward()
        for name, component, members in (("channel", self.channel, ("params", "link")),
                                         ("association", self.association, ("params", "associate")),
                                         ("reward", self.reward, ("params", "reward"))):
            missing = [m for m in members if not callable(getattr(component, m, None))]
            if missing:
                raise ValueError(f"{name}={component!r}: a {name} component needs {missing}")
        self.channel_params = self.channel.params(cfg)
        self.association_params = self.association.params(cfg)
        self.reward_params = self.reward.params(cfg)
        self.stencil = coverage_stencil(cfg)
        #: rb_model of the scenario (:data:`~sb3_mun.core.association.RANDOM` draws an RB seed per step)
        self.rb_mode = AssociationParams.from_config(cfg).rb_mode
        #: all three components are the defaults: :meth:`evaluate` runs the fused kernel
        self.fused = (type(self.channel) is PathLossChannel and type(self.association) is TwoStageAssociation
                      and type(self.reward) is PaperReward)
        if self.fused:  # one bound call: the env's hot path pays no Python-level dispatch
            self.evaluate_prepared = functools.partial(
                evaluate_positions, merge(self.channel_params, self.association_params, self.reward_params),
                self.stencil, observation_radius(cfg), cfg.coarse_cells)

    def rb_seed(self, rng: Optional[np.random.Generator]) -> int:
        """The seed of one step's random RB order (0 under ``rb_model="full_load"``)."""
        return rb_seed_from(rng, self.rb_mode)

    def maps(self, users_xy: np.ndarray, per_move: bool = False):
        """State channel 0 (float32) and reward density of a UD
        (:func:`~sb3_mun.core.observation.observation_map`; ``per_move``: by the per-move kernels)."""
        obs_map, density = observation_map(users_xy, self.cfg, per_move)
        return obs_map.astype(np.float32), density

    def evaluate(self, users_xy: np.ndarray, positions: np.ndarray, rng: Optional[np.random.Generator] = None,
                 maps=None) -> StepResult:
        """Association, rewards and observations with the UAVs at ``positions``.

        :param users_xy: users ``(U, 2)`` (m), finite, inside the area
        :param positions: UAV grid indices ``(I, 2)``, ints on the grid (checked; the unchecked
            hot path is :meth:`evaluate_prepared`)
        :param rng: generator of the random RB order (required under ``rb_model="random"``)
        :param maps: ``(obs_map float32, density)`` of this UD, from :meth:`maps` (computed when
            not given)
        """
        users = check_users(users_xy, self.cfg.side_m, "users_xy")
        pos = np.asarray(positions)
        pos = check_grid_positions(pos, pos.shape[0] if pos.ndim == 2 else 0, self.cfg.grid_m, "positions")
        obs_map, density = maps if maps is not None else self.maps(users)
        return StepResult(*self.evaluate_prepared(users, pos, self.rb_seed(rng), density, obs_map))

    def evaluate_prepared(self, users_xy: np.ndarray, positions: np.ndarray, rb_seed: int, density: np.ndarray,
                          obs_map: np.ndarray) -> tuple:
        """:meth:`evaluate` on contiguous float64 users, int64 positions, a drawn RB seed and
        the UD's maps, returning the fields of :class:`StepResult` as a plain tuple (the env's
        hot path: no conversions, no checks). The components one by one; with the default
        components an instance's ``evaluate_prepared`` is the fused :func:`evaluate_positions`
        with the model's constants bound."""
        uavs_xy = positions.astype(np.float64) * self.cfg.cell_m
        covers, gain, sinr, n_need = self.channel.link(users_xy, uavs_xy, self.channel_params)
        serving, rbs = self.association.associate(covers, gain, sinr, n_need, self.association_params,
                                                  self.channel_params, rb_seed)
        served, total, dens, penalty, reward = self.reward.reward(serving, positions, density, self.stencil,
                                                                  self.reward_params)
        return (serving, rbs, served, total, dens, penalty, reward,
                uav_observations(obs_map, positions, observation_radius(self.cfg), self.cfg.coarse_cells))


# evaluate_positions inlines the kernels of these modules: recompile it when one changes
flush_if_dependencies_changed((evaluate_positions,), (_channel, _association, _reward, _observation, _geometry),
                              "model")
