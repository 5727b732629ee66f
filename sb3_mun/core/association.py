"""The paper's two-stage user association: each user asks its covering UAVs in descending
SINR order; a UAV admits a request while it has resource blocks (RBs) for it.

:func:`associate_positions` is the compiled link model plus association (the hot path), fed
by a :class:`~sb3_mun.core.channel.ChannelParams` and an :class:`AssociationParams` record;
:func:`associate` and :func:`served_count` are the checked entry points for one placement.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Optional, Tuple

import numba as nb
import numpy as np

from sb3_mun.common.numba_cache import flush_if_dependencies_changed
from sb3_mun.config import MUNConfig
from sb3_mun.core import channel as _channel
from sb3_mun.core.channel import ChannelParams, link
from sb3_mun.core.records import pack

#: ``AssociationParams.rb_mode`` of ``rb_model="full_load"`` (equal SINR on every RB, Eq. 1)
FULL_LOAD = 0
#: ``AssociationParams.rb_mode`` of ``rb_model="random"`` (RBs handed out in random order)
RANDOM = 1


class AssociationParams(NamedTuple):
    """Constants of the association (:func:`~sb3_mun.core.records.pack` makes the record the
    kernels take).

    :param n_rb: RBs per UAV
    :param rb_mode: :data:`FULL_LOAD` or :data:`RANDOM`
    """

    n_rb: int
    rb_mode: int

    @classmethod
    def from_config(cls, cfg: MUNConfig) -> "AssociationParams":
        """The record of a scenario (``n_rb``, ``rb_model``).

        :param cfg: the scenario
        """
        return cls(int(cfg.n_rb), FULL_LOAD if cfg.rb_model == "full_load" else RANDOM)


def rb_seed_from(rng: Optional[np.random.Generator], rb_mode: int) -> int:
    """The seed of one association's random RB order: drawn from ``rng`` under
    :data:`RANDOM`, 0 (unused) under :data:`FULL_LOAD`.

    :param rng: the caller's generator (required under :data:`RANDOM`)
    :param rb_mode: :data:`FULL_LOAD` or :data:`RANDOM`
    :raises ValueError: :data:`RANDOM` without ``rng``
    """
    if rb_mode != RANDOM:
        return 0
    if rng is None:
        raise ValueError("rb_model='random' draws RBs at random: pass rng "
                         "(a numpy Generator, e.g. the env's np_random)")
    return int(rng.integers(0, 2**31 - 1))


@nb.njit(cache=True)
def associate_positions(users_xy: np.ndarray, uavs_xy: np.ndarray, cp: np.ndarray,
                        ap: np.ndarray, rb_seed: int) -> Tuple[np.ndarray, np.ndarray]:
    """Link model and association in one compiled call.

    :param users_xy: user positions ``(U, 2)`` (m), float64
    :param uavs_xy: UAV horizontal positions ``(I, 2)`` (m), float64
    :param cp: the channel constants (packed :class:`~sb3_mun.core.channel.ChannelParams`)
    :param ap: the association constants (packed :class:`AssociationParams`)
    :param rb_seed: seed of the random RB order (:func:`rb_seed_from`)
    :return: ``serving`` ``(U,)`` (serving UAV or -1) and ``rbs`` ``(U,)`` (RBs given)
    """
    covers, gain, sinr, n_need = link(users_xy, uavs_xy, cp)
    return associate_kernel(covers, gain, sinr, n_need, ap, cp, rb_seed)


@nb.njit(cache=True)
def rank_covering_uavs(sinr: np.ndarray, covers: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Per user, the covering UAVs by descending SINR (ties: lower UAV index)."""
    n_users, n_uavs = sinr.shape
    rank = np.full((n_users, n_uavs), -1, dtype=np.int64)
    n_cov = np.zeros(n_users, dtype=np.int64)
    for u in range(n_users):
        cnt = 0
        for i in range(n_uavs):
            if covers[u, i]:
                pos = cnt
                while pos > 0 and sinr[u, rank[u, pos - 1]] < sinr[u, i]:
                    rank[u, pos] = rank[u, pos - 1]
                    pos -= 1
                rank[u, pos] = i
                cnt += 1
        n_cov[u] = cnt
    return rank, n_cov


@nb.njit(cache=True)
def associate_kernel(covers: np.ndarray, gain: np.ndarray, sinr: np.ndarray, n_need: np.ndarray,
                     ap: np.ndarray, cp: np.ndarray,
                     rb_seed: int) -> Tuple[np.ndarray, np.ndarray]:
    """The two-stage association (see :func:`associate`) of a link's ``(U, I)`` arrays.

    ``rb_seed`` seeds numba's own generator for the random RB order (``rb_model="random"``),
    which also reads ``cp``'s PSDs, ``r_min_bps`` and ``rb_bandwidth_hz``.
    """
    a, p = ap[0], cp[0]
    n_rb, mode = a.n_rb, a.rb_mode
    tx_psd, noise_psd, r_min_bps, rb_bandwidth_hz = p.tx_psd_mw_hz, p.noise_psd_mw_hz, p.r_min_bps, p.rb_bandwidth_hz
    n_users, n_uavs = sinr.shape
    if mode == RANDOM:
        np.random.seed(rb_seed)
    rank, n_cov = rank_covering_uavs(sinr, covers)
    serving = np.full(n_users, -1, dtype=np.int64)
    rbs = np.zeros(n_users, dtype=np.int64)
    remaining = np.full(n_uavs, n_rb, dtype=np.int64)
    used = np.zeros((n_uavs, n_rb), dtype=np.bool_)
    taken = np.empty(n_rb, dtype=np.int64)
    free = np.empty(n_rb, dtype=np.int64)
    keys = np.empty(n_rb)
    for k in range(n_uavs):
        req = np.empty(n_users, dtype=np.int64)
        req_sinr = np.empty(n_users)
        n_req = 0
        for u in range(n_users):  # ascending user index: the stable sort keeps it for ties
            if serving[u] < 0 and n_cov[u] > k:
                req[n_req] = u
                req_sinr[n_req] = -sinr[u, rank[u, k]]
                n_req += 1
        if n_req == 0:
            break
        order = np.argsort(req_sinr[:n_req], kind="mergesort")
        for idx in order:
            u = req[idx]
            i = rank[u, k]
            if mode == FULL_LOAD:
                need = n_need[u, i]
                if need <= remaining[i]:
                    serving[u] = i
                    rbs[u] = need
                    remaining[i] -= need
            else:
                # free RBs of UAV i in a random order (fresh keys for every request),
                # sorted in place: no allocation per request in the hot loop
                for b in range(n_rb):
                    keys[b] = np.random.random()
                n_free = 0
                for b in range(n_rb):
                    if not used[i, b]:
                        pos = n_free
                        while pos > 0 and keys[free[pos - 1]] > keys[b]:
                            free[pos] = free[pos - 1]
                            pos -= 1
                        free[pos] = b
                        n_free += 1
                order_free = free[:n_free]
                signal = tx_psd * gain[u, i]
                rate = 0.0
                n_taken = 0
                for b in order_free:
                    interference = 0.0
                    for j in range(n_uavs):
                        if j != i and covers[u, j] and used[j, b]:
                            interference += tx_psd * gain[u, j]
                    rate += rb_bandwidth_hz * math.log2(1.0 + signal / (noise_psd + interference))
                    taken[n_taken] = b
                    n_taken += 1
                    if rate >= r_min_bps:
                        break
                if rate >= r_min_bps:
                    for t in range(n_taken):
                        used[i, taken[t]] = True
                    serving[u] = i
                    rbs[u] = n_taken
                    remaining[i] -= n_taken
    return serving, rbs


def _as_xy(name: str, value: np.ndarray) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name} must have shape (n, 2) of horizontal positions in meters, "
                         f"got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains non-finite values")
    return np.ascontiguousarray(arr)


def associate(users_xy: np.ndarray, uavs_xy: np.ndarray, cfg: MUNConfig,
              rng: Optional[np.random.Generator] = None) -> Tuple[np.ndarray, np.ndarray]:
    """Two-stage user association of the paper.

    1. UAV ``i`` covers user ``u`` iff their horizontal distance is <= ``cfg.coverage_radius_m``.
    2. Each user ranks its covering UAVs by full-load SINR, descending (ties: lower UAV index).
    3. Round ``k = 1, 2, ...``: every unserved user requests its ``k``-th ranked UAV; requests
       are processed in descending SINR (ties: lower user index). With
       ``cfg.rb_model == "full_load"`` a UAV admits a user iff it needs no more RBs
       (Eq. 1, equal SINR on every RB) than the UAV has left. With ``"random"`` the UAV hands
       out its free RBs in random order, each RB's SINR counting only the other covering UAVs
       already using that RB, until the user's rate reaches ``r_min_bps`` (admit) or the free
       RBs run out (reject, nothing used).

    :param users_xy: user positions ``(U, 2)`` (m)
    :param uavs_xy: UAV horizontal positions ``(I, 2)`` (m)
    :param cfg: the scenario (radio constants, ``n_rb``, ``rb_model``)
    :param rng: random generator, required by ``rb_model="random"``
    :return: ``serving`` ``(U,)`` index of the serving UAV or -1, and ``rbs`` ``(U,)`` RBs
        given to each user (0 if unserved)
    """
    users = _as_xy("users_xy", users_xy)
    uavs = _as_xy("uavs_xy", uavs_xy)
    if uavs.shape[0] < 1:
        raise ValueError("uavs_xy must hold at least one UAV, got shape (0, 2)")
    ap = AssociationParams.from_config(cfg)
    return associate_positions(users, uavs, pack(ChannelParams.from_config(cfg)), pack(ap),
                               rb_seed_from(rng, ap.rb_mode))


def served_count(users_xy: np.ndarray, uavs_xy: np.ndarray, cfg: MUNConfig,
                 rng: Optional[np.random.Generator] = None) -> int:
    """Number of users served by a placement (see :func:`associate`).

    :param users_xy: user positions ``(U, 2)`` (m)
    :param uavs_xy: UAV horizontal positions ``(I, 2)`` (m)
    :param cfg: the scenario
    :param rng: random generator, required by ``rb_model="random"``
    """
    serving, _ = associate(users_xy, uavs_xy, cfg, rng)
    return int((serving >= 0).sum())


# associate_positions inlines sb3_mun.core.channel.link: recompile it when that module changes
flush_if_dependencies_changed((associate_positions,), (_channel,), "association")
