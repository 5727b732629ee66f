"""The radio channel: air-to-ground path loss, channel gains, full-load SINR and the resource
blocks (RBs) a user needs.

Each quantity is one small function over ``(U, I)`` arrays (users x UAVs); :func:`link`
computes them all in one compiled pass (the hot path), with the constants of a
:class:`ChannelParams` record. A channel component (:class:`PathLossChannel`, or your own
with the same two members) is what :class:`sb3_mun.core.model.MUNModel` takes.

Units: positions and distances in meters, PSDs in mW/Hz (linear) unless a name says dB,
rates in bit/s.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.core.records import pack

#: RB count that stands for "cannot be served by this UAV" (not covered, zero SINR)
RB_INFEASIBLE = 2**30


class ChannelParams(NamedTuple):
    """Constants of the channel model (:func:`~sb3_mun.core.records.pack` makes the record the
    kernels take).

    :param coverage_radius_m: coverage radius ``r = H tan(theta / 2)`` (m)
    :param altitude_m: UAV altitude ``H`` (m)
    :param carrier_mhz: carrier frequency (MHz)
    :param eta_db: excess path loss (dB)
    :param tx_psd_mw_hz: transmit PSD ``P`` (mW/Hz)
    :param noise_psd_mw_hz: noise PSD ``n0`` (mW/Hz)
    :param r_min_bps: minimum user throughput (bit/s)
    :param rb_bandwidth_hz: bandwidth of one RB (Hz)
    """

    coverage_radius_m: float
    altitude_m: float
    carrier_mhz: float
    eta_db: float
    tx_psd_mw_hz: float
    noise_psd_mw_hz: float
    r_min_bps: float
    rb_bandwidth_hz: float

    @classmethod
    def from_config(cls, cfg: MUNConfig) -> "ChannelParams":
        """The record of a scenario (linear PSDs from its dBm/Hz values).

        :param cfg: the scenario
        """
        return cls(float(cfg.coverage_radius_m), float(cfg.altitude_m), float(cfg.carrier_mhz),
                   float(cfg.eta_db), dbm_to_mw(cfg.tx_psd_dbm_hz), dbm_to_mw(cfg.noise_psd_dbm_hz),
                   float(cfg.r_min_bps), float(cfg.rb_bandwidth_hz))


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
def link(users_xy: np.ndarray, uavs_xy: np.ndarray, cp: np.ndarray):
    """Coverage, gains, full-load SINR and RBs needed in one pass (the hot path).

    Same model as :func:`channel_gain`, :func:`sinr_full_load` and :func:`rbs_needed`, with
    the transcendentals hoisted: ``10^(-PL/10) = d^-2 10^(-(20 log10 f - 27.55 + eta)/10)``,
    and coverage tested on squared distances (UAV ``i`` covers user ``u`` iff their horizontal
    distance is at most the coverage radius).

    :param users_xy: user positions ``(U, 2)`` (m), float64
    :param uavs_xy: UAV horizontal positions ``(I, 2)`` (m), float64
    :param cp: the channel constants, a packed :class:`ChannelParams`
    :return: ``covers`` (bool), ``gain``, ``sinr`` (linear), ``n_need`` (int64 RBs,
        :data:`RB_INFEASIBLE` where not covered), each ``(U, I)``
    """
    p = cp[0]
    coverage_radius_m, altitude_m, carrier_mhz, eta_db = p.coverage_radius_m, p.altitude_m, p.carrier_mhz, p.eta_db
    tx_psd, noise_psd, r_min_bps, rb_bandwidth_hz = p.tx_psd_mw_hz, p.noise_psd_mw_hz, p.r_min_bps, p.rb_bandwidth_hz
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


class PathLossChannel:
    """The paper's channel (Table I): free-space-like air-to-ground path loss with an excess
    loss, full-load interference from every other covering UAV.

    A channel component has ``params(cfg) -> record`` (a packed record,
    :func:`~sb3_mun.core.records.pack`) and ``link``, a numba function
    ``(users_xy, uavs_xy, record) -> (covers, gain, sinr, n_need)`` as :func:`link`.
    """

    link = staticmethod(link)

    @staticmethod
    def params(cfg: MUNConfig) -> np.ndarray:
        """The packed :class:`ChannelParams` of a scenario."""
        return pack(ChannelParams.from_config(cfg))
