"""The square area's eight symmetries (the dihedral group D4) acting on states and moves.

The MUN is symmetric under every rotation and reflection of the square area: transform the
users, the UAV positions and each UAV's move by the same symmetry and the next state is the
transformed next state, with the same rewards (coverage, path loss, SINR, association and the
heatmap depend only on distances; the pixel and intersection grids are symmetric about the
centre). :class:`sb3_mun.dqn.buffers.SymmetricNStepReplayBuffer` uses this to augment DQN's replay: every sampled
transition is seen under a random one of the eight symmetries, so one stored transition
teaches the Q-network eight equivalent ones (``tests/test_symmetry.py`` checks the
equivariance on the env itself).

An element ``g`` is a triple ``(transpose, flip_x, flip_y)`` applied in that order to an
``[..., x, y]`` array (transpose swaps x and y; a flip reverses that axis). On a grid point
``(x, y)`` of an ``M x M`` grid it acts as: transpose ``(x, y) -> (y, x)``, then
``x -> M - 1 - x``, then ``y -> M - 1 - y``. Moves follow the same linear part: actions
0 +y, 1 -y, 2 -x, 3 +x, 4 hover.
"""

from __future__ import annotations

from itertools import product
from typing import List, Tuple

import numpy as np
import torch

from sb3_mun.core.geometry import MOVES
from sb3_mun.policies.greedy import fast_q_net, float64_q_net, stable_greedy

#: the eight elements ``(transpose, flip_x, flip_y)``; index 0 is the identity
ELEMENTS: List[Tuple[bool, bool, bool]] = [tuple(bool(b) for b in e) for e in product((0, 1), repeat=3)]
#: move direction ``(dx, dy)`` of each action (:data:`sb3_mun.core.geometry.MOVES`)
MOVE_DIRECTIONS = tuple(tuple(int(v) for v in move) for move in MOVES)


def transform_array(array: np.ndarray, element: Tuple[bool, bool, bool]) -> np.ndarray:
    """Apply a symmetry to the last two axes ``[..., x, y]`` of an array.

    :param array: ``(..., M, M)`` array
    :param element: ``(transpose, flip_x, flip_y)``
    """
    transpose, flip_x, flip_y = element
    out = np.swapaxes(array, -1, -2) if transpose else array
    if flip_x:
        out = out[..., ::-1, :]
    if flip_y:
        out = out[..., :, ::-1]
    return np.ascontiguousarray(out)


def transform_points(points_m: np.ndarray, side_m: float, element: Tuple[bool, bool, bool]) -> np.ndarray:
    """Apply a symmetry to positions in metres (users) in the square ``[0, side_m]^2``.

    :param points_m: ``(n, 2)`` positions (m), columns ``x, y``
    :param side_m: side of the area (m)
    :param element: ``(transpose, flip_x, flip_y)``
    """
    transpose, flip_x, flip_y = element
    out = np.array(points_m, dtype=np.float64)[:, ::-1] if transpose else np.array(points_m, dtype=np.float64)
    if flip_x:
        out[:, 0] = side_m - out[:, 0]
    if flip_y:
        out[:, 1] = side_m - out[:, 1]
    return out


def transform_grid_points(points: np.ndarray, grid_m: int, element: Tuple[bool, bool, bool]) -> np.ndarray:
    """Apply a symmetry to grid indices ``(n, 2)`` of an ``grid_m x grid_m`` grid.

    :param points: ``(n, 2)`` int grid indices ``x, y``
    :param grid_m: intersections per side
    :param element: ``(transpose, flip_x, flip_y)``
    """
    return transform_points(points, grid_m - 1, element).astype(np.int64)


def action_permutation(element: Tuple[bool, bool, bool]) -> np.ndarray:
    """``perm[a]``: the action that is action ``a`` seen under the symmetry.

    :param element: ``(transpose, flip_x, flip_y)``
    """
    transpose, flip_x, flip_y = element
    perm = np.empty(len(MOVE_DIRECTIONS), dtype=np.int64)
    for a, (dx, dy) in enumerate(MOVE_DIRECTIONS):
        if transpose:
            dx, dy = dy, dx
        if flip_x:
            dx = -dx
        if flip_y:
            dy = -dy
        perm[a] = MOVE_DIRECTIONS.index((dx, dy))
    return perm


def gather_indices(grid_m: int) -> np.ndarray:
    """``(8, M * M)`` flat indices: ``transform_array(a, g).ravel() == a.ravel()[idx[g]]``.

    :param grid_m: intersections per side ``M``
    """
    flat = np.arange(grid_m * grid_m).reshape(grid_m, grid_m)
    return np.stack([transform_array(flat, e).ravel() for e in ELEMENTS])


def symmetry_tables(grid_m: int, device) -> Tuple[torch.Tensor, torch.Tensor]:
    """``(gather (8, M * M), action_perm (8, 5))`` as tensors on ``device``.

    :param grid_m: intersections per side ``M``
    :param device: torch device
    """
    return (torch.as_tensor(gather_indices(grid_m), device=device),
            torch.as_tensor(np.stack([action_permutation(e) for e in ELEMENTS]), device=device))


def check_spaces(obs_shape: Tuple[int, ...], action_space, owner: str) -> None:
    """Raise ``ValueError`` unless observations are ``(C, M, M)`` grids and actions
    ``Discrete(5)`` (what the symmetries act on).

    :param obs_shape: observation shape
    :param action_space: the action space
    :param owner: class name for the message
    """
    if len(obs_shape) != 3 or obs_shape[1] != obs_shape[2]:
        raise ValueError(f"observation shape {obs_shape}: {owner} needs (C, M, M)")
    if getattr(action_space, "n", None) != len(MOVE_DIRECTIONS):
        raise ValueError(f"action_space={action_space}: {owner} needs Discrete({len(MOVE_DIRECTIONS)})")


def transform_observations(obs: torch.Tensor, gather: torch.Tensor, elements: torch.Tensor) -> torch.Tensor:
    """Observation ``k`` of a batch ``(n, C, M, M)`` under symmetry ``elements[k]``.

    :param obs: ``(n, C, M, M)`` observations
    :param gather: the ``(8, M * M)`` table of :func:`symmetry_tables`
    :param elements: ``(n,)`` element indices into :data:`ELEMENTS`
    """
    n, c, m, _ = obs.shape
    index = gather[elements][:, None, :].expand(n, c, m * m)
    return torch.gather(obs.reshape(n, c, m * m), 2, index).reshape(n, c, m, m)


class SymmetrizedPolicy:
    """Greedy actions of a DQN's Q-network averaged over the eight symmetries (execution mode).

    ``Q_sym(s, a) = 1/8 sum_g Q(g s, g a)``: each UAV evaluates its own state under the eight
    rotations/reflections of the area, maps each copy's Q-values back to its own moves and
    takes the argmax of the mean (near ties of the float32 mean decided in float64,
    :func:`sb3_mun.policies.greedy.stable_greedy`). The decision stays per UAV and uses only that UAV's state
    (eight forward passes instead of one); ``Q_sym`` is exactly equivariant, so the noise of
    a Q-network that is only approximately so averages out. Wraps a trained model for
    :func:`sb3_mun.evaluation.rollout.rollout_many` and the ``+ sym`` rows of ``evaluate.py``; it does
    not train.

    :param model: an SB3 DQN whose ``q_net`` maps ``(n, C, M, M)`` to ``(n, 5)`` Q-values over
        ``mun_v0``'s moves
    """

    #: greedy moves run on a channels-last copy of the Q-network (:func:`~sb3_mun.policies.greedy.fast_q_net`)
    greedy_in_channels_last = True

    def __init__(self, model) -> None:
        shape = model.observation_space.shape
        check_spaces(shape, model.action_space, type(self).__name__)
        self.model = model
        self.observation_space = model.observation_space
        self.action_space = model.action_space
        self._gather, self._action_perm = symmetry_tables(shape[1], model.device)

    def q_values(self, observations: np.ndarray, exact: bool = False) -> torch.Tensor:
        """``(n, 5)`` symmetry-averaged Q-values of ``(n, C, M, M)`` observations.

        :param observations: the states
        :param exact: in float64 (:func:`sb3_mun.policies.greedy.float64_q_net`) instead of
            float32 (:func:`sb3_mun.policies.greedy.fast_q_net`)
        """
        obs = torch.as_tensor(np.asarray(observations, dtype=np.float32), device=self.model.device)
        n, g = obs.shape[0], len(ELEMENTS)
        # all eight transformed copies in one batch, element-major: (8 n, C, M, M)
        elements = torch.arange(g, device=obs.device).repeat_interleave(n)
        batch = transform_observations(obs.repeat(g, 1, 1, 1), self._gather, elements)
        self.model.policy.set_training_mode(False)
        with torch.no_grad():
            net = (float64_q_net if exact else fast_q_net)(self.model.q_net)
            q = net(batch).reshape(len(ELEMENTS), n, -1)
        # copy k scores move perm_k[a] for this state's move a
        return torch.stack([q[k][:, self._action_perm[k]] for k in range(len(ELEMENTS))]).mean(0)

    def predict(self, observation: np.ndarray, state=None, episode_start=None,
                deterministic: bool = True) -> Tuple[np.ndarray, None]:
        """SB3's ``predict`` signature; greedy only.

        :param observation: ``(n, C, M, M)`` or ``(C, M, M)``
        :param deterministic: must be ``True`` (the mode has no exploration)
        """
        if not deterministic:
            raise ValueError("deterministic=False: SymmetrizedPolicy only takes greedy actions")
        obs = np.asarray(observation)
        single = obs.ndim == 3
        obs = obs[None] if single else obs
        # near ties of the float32 mean decided in float64: moves independent of the batch
        actions = stable_greedy(self.q_values(obs), lambda rows: self.q_values(obs[rows.cpu().numpy()], exact=True)
                                ).cpu().numpy()
        return (actions[0] if single else actions), None
