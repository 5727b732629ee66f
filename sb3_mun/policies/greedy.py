"""Greedy actions of a Q-network that do not depend on how its Q-values were computed.

A float32 forward pass of the same network on the same state gives Q-values that differ in
their last bits with the batch it is part of, the torch thread count and the memory layout
(CPU convolution and matrix kernels block and reduce differently; on the shipped models up to
about 2e-5 at Q-values of about 40, a few float32 ulps). Where a state's two best moves are
closer than that, the greedy move flips with the batch: a deterministic episode then depends
on which other UDs are rolled out beside it.

:func:`stable_greedy` takes the argmax of the float32 Q-values wherever the best move leads
the second by more than ``rtol * max(1, max |Q|)`` (:data:`NEAR_TIE_RTOL`, far above the float32
noise) and recomputes the near ties in float64 (:func:`float64_q_net`), whose noise (about
1e-14) is far below any gap a trained network gives. The move is then the float64 network's
argmax on every state, whatever the batch, thread count or layout, at the cost of a float64
pass over the near ties only (about 1 % of the states of a shipped model). The float32 pass
itself may then take any faster route to the same Q-values: :func:`fast_q_net` folds the
BatchNorms into the convolutions and runs in channels-last layout.
"""

from __future__ import annotations

import copy
import weakref
from typing import Callable, Dict, Optional, Tuple

import numpy as np
import torch
from stable_baselines3.common.preprocessing import preprocess_obs
from torch.nn.utils.fusion import fuse_conv_bn_eval

from sb3_mun.policies.resnet import BasicBlock, ResNetExtractor

#: relative top-2 gap below which the float64 Q-values decide the greedy move
NEAR_TIE_RTOL = 1e-4


def near_ties(q_values: torch.Tensor, rtol: float = NEAR_TIE_RTOL) -> torch.Tensor:
    """Rows whose best move leads the second by at most ``rtol * max(1, max |Q|)``.

    :param q_values: ``(n, A)`` Q-values
    :param rtol: relative gap
    :return: ``(n,)`` booleans
    """
    if q_values.shape[1] < 2:
        return torch.zeros(q_values.shape[0], dtype=torch.bool, device=q_values.device)
    top2 = q_values.topk(2, dim=1).values
    scale = q_values.abs().amax(dim=1).clamp_min(1.0)
    return (top2[:, 0] - top2[:, 1]) <= rtol * scale


def stable_greedy(q_values: torch.Tensor, exact_q: Callable[[torch.Tensor], torch.Tensor],
                  rtol: float = NEAR_TIE_RTOL) -> torch.Tensor:
    """The argmax of ``q_values``, with the near ties decided by ``exact_q``.

    :param q_values: ``(n, A)`` float32 Q-values
    :param exact_q: row indices ``(k,)`` -> ``(k, A)`` float64 Q-values of those rows
    :param rtol: relative gap of a near tie (:func:`near_ties`)
    :return: ``(n,)`` actions
    """
    actions = q_values.argmax(dim=1)
    rows = near_ties(q_values, rtol).nonzero().flatten()
    if len(rows):
        actions[rows] = exact_q(rows).argmax(dim=1).to(actions.device)
    return actions


class _CopyOf:
    """A derived copy of an SB3 ``QNetwork`` (``features_extractor`` then ``q_net``), made
    again whenever the original's parameters or buffers change (training, loading, a new
    memory layout), so it always scores the original's current weights.

    :param q_net: the network (left unchanged)
    :param make: network -> its copy
    :param dtype: dtype of the copy's inputs
    """

    def __init__(self, q_net: torch.nn.Module, make: Callable[[torch.nn.Module], torch.nn.Module],
                 dtype: torch.dtype) -> None:
        self._source = weakref.ref(q_net)
        self._make = make
        self._dtype = dtype
        self._stamp: Optional[Tuple[Tuple[int, int], ...]] = None
        self._copy: Optional[torch.nn.Module] = None

    @staticmethod
    def _stamp_of(module: torch.nn.Module) -> Tuple[Tuple[int, int], ...]:
        # in-place updates bump a tensor's version counter, replacements change its storage
        return tuple((t.data_ptr(), t._version) for t in list(module.parameters()) + list(module.buffers()))

    def network(self) -> torch.nn.Module:
        """The copy of the network's current weights (eval mode)."""
        source = self._source()
        if source is None:
            raise RuntimeError("the Q-network is gone")
        stamp = self._stamp_of(source)
        if self._copy is None or stamp != self._stamp:
            self._copy = self._make(source).eval()
            self._stamp = stamp
        return self._copy

    def __call__(self, observations: torch.Tensor) -> torch.Tensor:
        """``(n, A)`` Q-values of ``(n, C, M, M)`` observations (SB3's preprocessing, then the
        copy's dtype)."""
        net = self.network()
        obs = preprocess_obs(observations, net.observation_space, net.normalize_images).to(self._dtype)
        if obs.dim() == 4 and getattr(net, "channels_last", False):
            obs = obs.contiguous(memory_format=torch.channels_last)
        with torch.no_grad():
            return net.q_net(net.features_extractor(obs))


def _float64_copy(q_net: torch.nn.Module) -> torch.nn.Module:
    return copy.deepcopy(q_net).double()


class _FusedBlock(torch.nn.Module):
    """A :class:`~sb3_mun.policies.resnet.BasicBlock` in eval mode with its BatchNorms folded
    into its convolutions and its ReLUs in place (inference only)."""

    def __init__(self, block: BasicBlock) -> None:
        super().__init__()
        self.conv1 = fuse_conv_bn_eval(block.conv1, block.bn1)
        self.conv2 = fuse_conv_bn_eval(block.conv2, block.bn2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = self.conv2(torch.relu_(self.conv1(x)))
        out += x
        return torch.relu_(out)


def _fold(sequence: torch.nn.Sequential) -> torch.nn.Sequential:
    """``sequence`` with every Conv2d + BatchNorm2d pair folded into one Conv2d."""
    mods, out, i = list(sequence), [], 0
    while i < len(mods):
        m = mods[i]
        if isinstance(m, torch.nn.Conv2d) and i + 1 < len(mods) and isinstance(mods[i + 1], torch.nn.BatchNorm2d):
            out.append(fuse_conv_bn_eval(m, mods[i + 1]))
            i += 2
            continue
        out.append(_FusedBlock(m) if isinstance(m, BasicBlock) else
                   torch.nn.ReLU(inplace=True) if isinstance(m, torch.nn.ReLU) else m)
        i += 1
    return torch.nn.Sequential(*out)


def inference_copy(q_net: torch.nn.Module) -> torch.nn.Module:
    """A float32 copy of an SB3 ``QNetwork`` for greedy moves: in eval mode, the BatchNorms of a
    :class:`~sb3_mun.policies.resnet.ResNetExtractor` folded into the convolutions before them,
    its ReLUs in place, 4-D weights in channels-last layout. Its Q-values differ from the
    original's in the last float32 bits only, which :func:`stable_greedy`'s margin absorbs.

    :param q_net: the network (left unchanged)
    """
    net = copy.deepcopy(q_net).eval()
    extractor = net.features_extractor
    if isinstance(extractor, ResNetExtractor) and isinstance(getattr(extractor, "cnn", None), torch.nn.Sequential):
        with torch.no_grad():
            extractor.cnn = _fold(extractor.cnn)
    if any(p.dim() == 4 for p in net.parameters()):
        net.to(memory_format=torch.channels_last)
        net.channels_last = True
    return net


_COPIES: "weakref.WeakKeyDictionary[torch.nn.Module, Dict[str, _CopyOf]]" = weakref.WeakKeyDictionary()


def _copy_of(q_net: torch.nn.Module, kind: str) -> _CopyOf:
    per_net = _COPIES.get(q_net)
    if per_net is None:
        per_net = _COPIES[q_net] = {}
    if kind not in per_net:
        make, dtype = {"float64": (_float64_copy, torch.float64),
                       "inference": (inference_copy, torch.float32)}[kind]
        per_net[kind] = _CopyOf(q_net, make, dtype)
    return per_net[kind]


def float64_q_net(q_net: torch.nn.Module) -> _CopyOf:
    """The float64 copy of an SB3 ``QNetwork`` (one per network, kept while it lives, made
    again when its weights change): callable on observations.

    :param q_net: the network
    """
    return _copy_of(q_net, "float64")


def fast_q_net(q_net: torch.nn.Module) -> _CopyOf:
    """The :func:`inference_copy` of an SB3 ``QNetwork`` (one per network, kept while it
    lives, made again when its weights change): callable on observations.

    :param q_net: the network
    """
    return _copy_of(q_net, "inference")


def stable_predict(policy, observation: np.ndarray, rtol: float = NEAR_TIE_RTOL) -> np.ndarray:
    """Greedy actions of an SB3 ``DQNPolicy`` on ``observation`` (one state or a batch): the
    argmax of :func:`fast_q_net`'s Q-values, near ties decided in float64 (:func:`stable_greedy`),
    shaped as SB3's ``policy.predict`` returns them.

    :param policy: the DQN policy (``policy.q_net`` a ``QNetwork``)
    :param observation: ``(C, M, M)`` or ``(n, C, M, M)``
    :param rtol: relative gap of a near tie
    """
    policy.set_training_mode(False)
    obs, vectorized = policy.obs_to_tensor(observation)
    with torch.no_grad():
        q = fast_q_net(policy.q_net)(obs)
        exact = float64_q_net(policy.q_net)
        actions = stable_greedy(q, lambda rows: exact(obs[rows]), rtol).cpu().numpy().reshape(-1)
    return actions if vectorized else actions.squeeze(axis=0)

