"""The MUN system model: coverage, air-to-ground path loss, SINR, resource blocks and the
two-stage user association.

Each physical quantity is one small function over ``(U, I)`` arrays (users x UAVs),
so a researcher can swap one model without touching the others. The association itself is
a sequential greedy (a UAV admits requests one by one against its remaining resource
blocks), compiled with numba; everything around it is vectorised.

Units: positions and distances in meters, PSDs in mW/Hz (linear) unless a name says dB,
rates in bit/s.
"""

from __future__ import annotations

import math
from typing import Optional, Tuple

import numba as nb
import numpy as np

from sb3_mun.config import MUNConfig

#: RB count that stands for "cannot be served by this UAV" (not covered, zero SINR)
RB_INFEASIBLE = 2**30

_FULL_LOAD = 0
_RANDOM = 1


def dbm_to_mw(value_dbm: float) -> float:
    """Convert a dBm (or dBm/Hz) value to mW (or mW/Hz).

    :param value_dbm: power in dBm
    """
    return 10.0 ** (value_dbm / 10.0)


@nb.njit(cache=True)
def horizontal_distance_m(users_xy: np.ndarray, uavs_xy: np.ndarray) -> np.ndarray:
    """Horizontal distances ``(U, I)`` between users and UAVs (m).

    :param users_xy: user positions ``(U, 2)`` (m)
    :param uavs_xy: UAV horizontal positions ``(I, 2)`` (m)
    """
    n_users, n_uavs = users_xy.shape[0], uavs_xy.shape[0]
    out = np.empty((n_users, n_uavs))
    for u in range(n_users):
        for i in range(n_uavs):
            dx = users_xy[u, 0] - uavs_xy[i, 0]
            dy = users_xy[u, 1] - uavs_xy[i, 1]
            out[u, i] = math.sqrt(dx * dx + dy * dy)
    return out


@nb.njit(cache=True)
def _path_loss_db_scalar(distance_3d_m: float, carrier_mhz: float, eta_db: float) -> float:
    return 20.0 * math.log10(distance_3d_m) + 20.0 * math.log10(carrier_mhz) - 27.55 + eta_db


@nb.njit(cache=True)
def path_loss_db(distance_3d_m: np.ndarray, carrier_mhz: float, eta_db: float) -> np.ndarray:
    """Air-to-ground path loss ``PL = 20 log10(d) + 20 log10(f_MHz) - 27.55 + eta`` (dB).

    :param distance_3d_m: 3-D UAV-user distances (m), any shape
    :param carrier_mhz: carrier frequency (MHz)
    :param eta_db: excess path loss (dB)
    """
    flat = distance_3d_m.ravel()
    out = np.empty(flat.size)
    for k in range(flat.size):
        out[k] = _path_loss_db_scalar(flat[k], carrier_mhz, eta_db)
    return out.reshape(distance_3d_m.shape)


@nb.njit(cache=True)
def _gain_scalar(horizontal_m: float, altitude_m: float, carrier_mhz: float, eta_db: float) -> float:
    d_3d = math.sqrt(horizontal_m * horizontal_m + altitude_m * altitude_m)
    return 10.0 ** (-_path_loss_db_scalar(d_3d, carrier_mhz, eta_db) / 10.0)


@nb.njit(cache=True)
def channel_gain(horizontal_m: np.ndarray, altitude_m: float, carrier_mhz: float,
                 eta_db: float) -> np.ndarray:
    """Linear channel gains ``G = 10^(-PL/10)`` ``(U, I)``, PL at the 3-D distance.

    :param horizontal_m: horizontal user-UAV distances ``(U, I)`` (m)
    :param altitude_m: UAV altitude (m)
    :param carrier_mhz: carrier frequency (MHz)
    :param eta_db: excess path loss (dB)
    """
    n_users, n_uavs = horizontal_m.shape
    out = np.empty((n_users, n_uavs))
    for u in range(n_users):
        for i in range(n_uavs):
            out[u, i] = _gain_scalar(horizontal_m[u, i], altitude_m, carrier_mhz, eta_db)
    return out


@nb.njit(cache=True)
def sinr_full_load(gain: np.ndarray, covers: np.ndarray, tx_psd_mw_hz: float,
                   noise_psd_mw_hz: float) -> np.ndarray:
    """SINR ``(U, I)`` under full load: every other covering UAV interferes on every RB.

    ``SINR_iu = P G_iu / (n0 + sum_{j != i, j covers u} P G_ju)``; 0 where ``i`` does not
    cover ``u``.

    :param gain: linear channel gains ``(U, I)``
    :param covers: coverage mask ``(U, I)``
    :param tx_psd_mw_hz: transmit PSD ``P`` (mW/Hz)
    :param noise_psd_mw_hz: noise PSD ``n0`` (mW/Hz)
    """
    n_users, n_uavs = gain.shape
    out = np.zeros((n_users, n_uavs))
    for u in range(n_users):
        total = 0.0
        for j in range(n_uavs):
            if covers[u, j]:
                total += tx_psd_mw_hz * gain[u, j]
        for i in range(n_uavs):
            if covers[u, i]:
                signal = tx_psd_mw_hz * gain[u, i]
                out[u, i] = signal / (noise_psd_mw_hz + (total - signal))
    return out


@nb.njit(cache=True)
def rbs_needed(sinr: np.ndarray, r_min_bps: float, rb_bandwidth_hz: float) -> np.ndarray:
    """Resource blocks a user needs, ``ceil(r_min / (W_RB log2(1 + SINR)))`` (Eq. 1).

    Entries with ``SINR <= 0`` get :data:`RB_INFEASIBLE`.

    :param sinr: linear SINR ``(U, I)``
    :param r_min_bps: minimum user throughput (bit/s)
    :param rb_bandwidth_hz: bandwidth of one RB (Hz)
    """
    n_users, n_uavs = sinr.shape
    out = np.empty((n_users, n_uavs), dtype=np.int64)
    for u in range(n_users):
        for i in range(n_uavs):
            out[u, i] = _rbs_needed_scalar(sinr[u, i], r_min_bps, rb_bandwidth_hz)
    return out


@nb.njit(cache=True)
def _rbs_needed_scalar(sinr: float, r_min_bps: float, rb_bandwidth_hz: float) -> int:
    if sinr <= 0.0:
        return RB_INFEASIBLE
    need = math.ceil(r_min_bps / (rb_bandwidth_hz * math.log2(1.0 + sinr)))
    return min(need, RB_INFEASIBLE)


@nb.njit(cache=True)
def _link(users_xy: np.ndarray, uavs_xy: np.ndarray, coverage_radius_m: float, altitude_m: float,
          carrier_mhz: float, eta_db: float, tx_psd: float, noise_psd: float, r_min_bps: float,
          rb_bandwidth_hz: float):
    """Coverage, gains, full-load SINR and RBs needed in one pass (the hot path).

    Same model as :func:`channel_gain`, :func:`sinr_full_load` and :func:`rbs_needed`, with
    the transcendentals hoisted: ``10^(-PL/10) = d^-2 10^(-(20 log10 f - 27.55 + eta)/10)``,
    and coverage tested on squared distances.
    """
    n_users, n_uavs = users_xy.shape[0], uavs_xy.shape[0]
    gain_at_1m = 10.0 ** (-(20.0 * math.log10(carrier_mhz) - 27.55 + eta_db) / 10.0)
    r2 = coverage_radius_m * coverage_radius_m
    h2 = altitude_m * altitude_m
    covers = np.zeros((n_users, n_uavs), dtype=np.bool_)
    gain = np.empty((n_users, n_uavs))
    sinr = np.zeros((n_users, n_uavs))
    n_need = np.full((n_users, n_uavs), RB_INFEASIBLE, dtype=np.int64)
    received = np.empty(n_uavs)  # covering UAVs' received PSDs, ascending
    for u in range(n_users):
        n_cov = 0
        for i in range(n_uavs):
            dx = users_xy[u, 0] - uavs_xy[i, 0]
            dy = users_xy[u, 1] - uavs_xy[i, 1]
            d2 = dx * dx + dy * dy
            gain[u, i] = gain_at_1m / (d2 + h2)
            if d2 <= r2:
                covers[u, i] = True
                p_rx = tx_psd * gain[u, i]
                pos = n_cov
                while pos > 0 and received[pos - 1] > p_rx:
                    received[pos] = received[pos - 1]
                    pos -= 1
                received[pos] = p_rx
                n_cov += 1
        # summed in sorted order, so users with the same received powers (e.g. mirror images)
        # get bit-identical SINRs and their tie is broken by user index, not by rounding
        total = 0.0
        for c in range(n_cov):
            total += received[c]
        for i in range(n_uavs):
            if covers[u, i]:
                signal = tx_psd * gain[u, i]
                s = signal / (noise_psd + (total - signal))
                sinr[u, i] = s
                n_need[u, i] = _rbs_needed_scalar(s, r_min_bps, rb_bandwidth_hz)
    return covers, gain, sinr, n_need


@nb.njit(cache=True)
def _associate_positions(users_xy: np.ndarray, uavs_xy: np.ndarray, params: np.ndarray,
                         n_rb: int, mode: int, rb_seed: int) -> Tuple[np.ndarray, np.ndarray]:
    """Link model and association in one compiled call; ``params`` as in :class:`LinkModel`."""
    covers, gain, sinr, n_need = _link(users_xy, uavs_xy, params[0], params[1], params[2],
                                       params[3], params[4], params[5], params[6], params[7])
    return _associate_kernel(covers, gain, sinr, n_need, n_rb, mode, params[4], params[5],
                             params[6], params[7], rb_seed)


@nb.njit(cache=True)
def _rank_covering_uavs(sinr: np.ndarray, covers: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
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
def _associate_kernel(covers: np.ndarray, gain: np.ndarray, sinr: np.ndarray,
                      n_need: np.ndarray, n_rb: int, mode: int, tx_psd: float, noise_psd: float,
                      r_min_bps: float, rb_bandwidth_hz: float,
                      rb_seed: int) -> Tuple[np.ndarray, np.ndarray]:
    """The two-stage association (see :func:`associate`).

    ``rb_seed`` seeds numba's own generator for the random RB order (``rb_model="random"``).
    """
    n_users, n_uavs = sinr.shape
    if mode == _RANDOM:
        np.random.seed(rb_seed)
    rank, n_cov = _rank_covering_uavs(sinr, covers)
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
            if mode == _FULL_LOAD:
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


class LinkModel:
    """Channel constants of a config, precomputed once (linear PSDs, coverage radius).

    :param cfg: the scenario
    """

    def __init__(self, cfg: MUNConfig) -> None:
        self.cfg = cfg
        self.coverage_radius_m = cfg.coverage_radius_m
        self.tx_psd_mw_hz = dbm_to_mw(cfg.tx_psd_dbm_hz)
        self.noise_psd_mw_hz = dbm_to_mw(cfg.noise_psd_dbm_hz)
        self.mode = _FULL_LOAD if cfg.rb_model == "full_load" else _RANDOM
        #: packed constants of the compiled kernels: radius, altitude, carrier, eta, P, n0,
        #: r_min, W_RB
        self.params = np.array([self.coverage_radius_m, cfg.altitude_m, cfg.carrier_mhz,
                                 cfg.eta_db, self.tx_psd_mw_hz, self.noise_psd_mw_hz,
                                 cfg.r_min_bps, cfg.rb_bandwidth_hz])

    def link(self, users_xy: np.ndarray, uavs_xy: np.ndarray):
        """Coverage mask, linear gains, full-load SINR and RBs needed, each ``(U, I)``.

        :param users_xy: user positions ``(U, 2)`` (m), float64
        :param uavs_xy: UAV horizontal positions ``(I, 2)`` (m), float64
        """
        cfg = self.cfg
        return _link(users_xy, uavs_xy, self.coverage_radius_m, cfg.altitude_m, cfg.carrier_mhz,
                     cfg.eta_db, self.tx_psd_mw_hz, self.noise_psd_mw_hz, cfg.r_min_bps,
                     cfg.rb_bandwidth_hz)

    def associate(self, users_xy: np.ndarray, uavs_xy: np.ndarray,
                  rng: Optional[np.random.Generator] = None) -> Tuple[np.ndarray, np.ndarray]:
        """:func:`associate` on already validated float64 arrays (the env's hot path)."""
        if self.mode == _RANDOM:
            if rng is None:
                raise ValueError("rb_model='random' draws RBs at random: pass rng "
                                 "(a numpy Generator, e.g. the env's np_random)")
            rb_seed = int(rng.integers(0, 2**31 - 1))
        else:
            rb_seed = 0
        return _associate_positions(users_xy, uavs_xy, self.params, self.cfg.n_rb, self.mode,
                                    rb_seed)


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
    return LinkModel(cfg).associate(users, uavs, rng)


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
