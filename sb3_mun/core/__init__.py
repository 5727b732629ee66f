"""The numerical MUN model, with numpy and numba only (no RL library).

- :mod:`~sb3_mun.core.geometry`: the grid, :class:`~sb3_mun.core.geometry.Action` and its
  moves, the coverage stencil, grid indices to meters;
- :mod:`~sb3_mun.core.channel`: path loss, gains, SINR, RBs needed;
- :mod:`~sb3_mun.core.association`: the two-stage user association;
- :mod:`~sb3_mun.core.heatmap`: the UD heatmap of the paper's Algorithm 1;
- :mod:`~sb3_mun.core.reward`: the four-part reward;
- :mod:`~sb3_mun.core.observation`: the UAVs' 3-channel states;
- :mod:`~sb3_mun.core.model`: :class:`~sb3_mun.core.model.MUNModel`, one step as one call;
- :mod:`~sb3_mun.core.mobility`: how users move, arrive and leave between two moves of the UAVs.

``import sb3_mun.core`` loads none of PettingZoo, SuperSuit, Stable-Baselines3 or torch.
"""

from sb3_mun.core.association import AssociationParams, associate, served_count
from sb3_mun.core.channel import ChannelParams, PathLossChannel
from sb3_mun.core.geometry import MOVES, Action, apply_moves, coverage_stencil, grid_to_xy
from sb3_mun.core.mobility import (MOBILITY_MODELS, SPEED_CLASSES, UAV_SPEED_MPS, GaussMarkov, GroupMobility,
                                   RandomWaypoint, RoadMobility, StaticMobility, UserChurn, UserMobility,
                                   make_mobility, move_duration_s)
from sb3_mun.core.model import MUNModel, StepResult, TwoStageAssociation
from sb3_mun.core.reward import PaperReward, RewardParams

__all__ = ["MOBILITY_MODELS", "MOVES", "SPEED_CLASSES", "UAV_SPEED_MPS", "Action", "AssociationParams",
           "ChannelParams", "GaussMarkov", "GroupMobility", "MUNModel", "PaperReward", "PathLossChannel",
           "RandomWaypoint", "RewardParams", "RoadMobility", "StaticMobility", "StepResult", "TwoStageAssociation",
           "UserChurn", "UserMobility", "apply_moves", "associate", "coverage_stencil", "grid_to_xy", "make_mobility",
           "move_duration_s", "served_count"]
