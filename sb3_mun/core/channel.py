"""The radio channel: air-to-ground path loss, channel gains, full-load SINR and the resource
blocks (RBs) a user needs.

Each quantity is one small function over ``(U, I)`` arrays (users x UAVs); :func:`link`
computes them all in one compiled pass (the hot path), with the constants of a
:class:`ChannelParams` record. A channel component (:class:`PathLossChannel`, or your own
with the same two members) is what :class:`sb3_mun.core.model.MUNModel` takes.

The path loss is the scenario's ``channel`` (:data:`~sb3_mun.config.CHANNELS`), read by
:func:`link` from its record: the paper's (free space plus ``eta_db``), Al-Hourani et al.'s
four environments and 3GPP TR 36.777's aerial models, each in an expected-loss and a sampled
form, with optional log-normal shadowing. The formulas are the scalar kernels
:func:`al_hourani_p_los`, :func:`tr36777_p_los`, :func:`tr36777_loss_db` and
:func:`tr36777_shadow_std_db`; :func:`link_loss_db` gives every link's loss in dB.

Random draws (a sampled LoS state, shadowing) are not stored: a link's draws are a hash
(splitmix64) of ``channel_seed`` and of the user's and the UAV's positions rounded to the
millimetre, so a link keeps its draw for as long as both ends stay where they are, gets it
back when a UAV returns to an intersection, and is the same whichever UAV index, subset of
users or caller (env, association, baselines) computes it.

Units: positions and distances in meters, PSDs in mW/Hz (linear) unless a name says dB,
rates in bit/s.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from sb3_mun.config import AL_HOURANI_ENVS, MUNConfig
from sb3_mun.core.radio_map import map_gain, map_params, map_view
from sb3_mun.core.records import pack

#: RB count that stands for "cannot be served by this UAV" (not covered, zero SINR)
RB_INFEASIBLE = 2**30

#: ``ChannelParams.channel_kind`` of each ``MUNConfig.channel``
PAPER, AL_HOURANI, UMA_AV, UMI_AV, RMA_AV, RADIO_MAP = 0, 1, 2, 3, 4, 5
CHANNEL_KINDS = {"paper": PAPER, "al_hourani": AL_HOURANI, "3gpp_uma_av": UMA_AV, "3gpp_umi_av": UMI_AV,
                 "3gpp_rma_av": RMA_AV, "radio_map": RADIO_MAP}


class ChannelParams(NamedTuple):
    """Constants of the channel model (:func:`~sb3_mun.core.records.pack` makes the record the
    kernels take).

    :param coverage_radius_m: coverage radius ``r = H tan(theta / 2)`` (m)
    :param altitude_m: UAV altitude ``H`` (m)
    :param carrier_mhz: carrier frequency (MHz)
    :param eta_db: excess path loss of the paper's channel (dB)
    :param tx_psd_mw_hz: transmit PSD ``P`` (mW/Hz)
    :param noise_psd_mw_hz: noise PSD ``n0`` (mW/Hz)
    :param r_min_bps: minimum user throughput (bit/s)
    :param rb_bandwidth_hz: bandwidth of one RB (Hz)
    :param channel_kind: :data:`PAPER`, :data:`AL_HOURANI`, :data:`UMA_AV`, :data:`UMI_AV`,
        :data:`RMA_AV` or :data:`RADIO_MAP`
    :param los_sampled: each link LoS or NLoS drawn with its LoS probability (else the mean loss)
    :param los_a: Al-Hourani's ``a``
    :param los_b: Al-Hourani's ``b``
    :param eta_los_db: Al-Hourani's excess loss of a LoS link (dB)
    :param eta_nlos_db: Al-Hourani's excess loss of an NLoS link (dB)
    :param shadowing_db: standard deviation of the log-normal shadowing (dB; 0: none)
    :param channel_seed: seed of the links' random draws
    :param map_address: the radio map's fields, ``map_address`` to ``map_side_m``
        (:func:`~sb3_mun.core.radio_map.map_params`; zeros under the formula channels)
    """

    coverage_radius_m: float
    altitude_m: float
    carrier_mhz: float
    eta_db: float
    tx_psd_mw_hz: float
    noise_psd_mw_hz: float
    r_min_bps: float
    rb_bandwidth_hz: float
    channel_kind: int = PAPER
    los_sampled: bool = False
    los_a: float = 0.0
    los_b: float = 0.0
    eta_los_db: float = 0.0
    eta_nlos_db: float = 0.0
    shadowing_db: float = 0.0
    channel_seed: int = 0
    map_address: int = 0
    map_pid: int = 0
    map_half: int = 0
    map_cells_per_cell: int = 0
    map_ground_m: float = 0.0
    map_side_m: float = 0.0

    @classmethod
    def from_config(cls, cfg: MUNConfig) -> "ChannelParams":
        """The record of a scenario (linear PSDs from its dBm/Hz values, the channel's
        constants from its name).

        :param cfg: the scenario
        """
        a, b, eta_los, eta_nlos = AL_HOURANI_ENVS[cfg.channel_env] if cfg.channel == "al_hourani" else (0.0,) * 4
        return cls(float(cfg.coverage_radius_m), float(cfg.altitude_m), float(cfg.carrier_mhz),
                   float(cfg.eta_db), dbm_to_mw(cfg.tx_psd_dbm_hz), dbm_to_mw(cfg.noise_psd_dbm_hz),
                   float(cfg.r_min_bps), float(cfg.rb_bandwidth_hz), CHANNEL_KINDS[cfg.channel],
                   cfg.channel_form == "sampled", float(a), float(b), float(eta_los), float(eta_nlos),
                   float(cfg.shadowing_db), int(cfg.channel_seed), *map_params(cfg))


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
    """The paper's air-to-ground path loss ``PL = 20 log10(d) + 20 log10(f_MHz) - 27.55 + eta``
    (dB); every channel's is :func:`link_loss_db`.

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
    """Linear channel gains ``G = 10^(-PL/10)`` ``(U, I)`` under the paper's channel, PL at the
    3-D distance.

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


# --------------------------------------------------------------------------- channel models
@nb.njit(cache=True)
def elevation_deg(horizontal_m: float, altitude_m: float) -> float:
    """Elevation angle of the UAV seen from the user, ``degrees(atan2(H, d_h))`` (90 at nadir).

    :param horizontal_m: horizontal user-UAV distance (m)
    :param altitude_m: UAV altitude (m)
    """
    return math.degrees(math.atan2(altitude_m, horizontal_m))


@nb.njit(cache=True)
def al_hourani_p_los(elevation: float, a: float, b: float) -> float:
    """Al-Hourani et al.'s LoS probability ``1 / (1 + a exp(-b (theta - a)))``.

    :param elevation: elevation angle ``theta`` (degrees)
    :param a: the environment's ``a``
    :param b: the environment's ``b``
    """
    return 1.0 / (1.0 + a * math.exp(-b * (elevation - a)))


@nb.njit(cache=True)
def _tr36777_los_constants(kind: int, altitude_m: float):
    """``(d1, p1, always)`` of TR 36.777 Table B-1's aerial row (``always``: P_LoS = 1)."""
    lg = math.log10(altitude_m)
    if kind == UMA_AV:
        return max(460.0 * lg - 700.0, 18.0), 4300.0 * lg - 3800.0, altitude_m > 100.0
    if kind == UMI_AV:
        return max(294.05 * lg - 432.94, 18.0), 233.98 * lg - 0.95, False
    return max(1350.8 * lg - 1602.0, 18.0), max(15021.0 * lg - 16053.0, 1000.0), altitude_m > 40.0


@nb.njit(cache=True)
def _tr36777_p(d1: float, p1: float, always: bool, horizontal_m: float) -> float:
    if always or horizontal_m <= d1:
        return 1.0
    return d1 / horizontal_m + math.exp(-horizontal_m / p1) * (1.0 - d1 / horizontal_m)


@nb.njit(cache=True)
def tr36777_p_los(kind: int, horizontal_m: float, altitude_m: float) -> float:
    """LoS probability of TR 36.777 Table B-1's aerial rows, ``h_UT`` the UAV altitude: 1 within
    ``d1``, else ``d1 / d + exp(-d / p1) (1 - d1 / d)`` (``d`` the horizontal distance); 1 above
    100 m (UMa-AV) and 40 m (RMa-AV).

    :param kind: :data:`UMA_AV`, :data:`UMI_AV` or :data:`RMA_AV`
    :param horizontal_m: horizontal user-UAV distance (m)
    :param altitude_m: UAV altitude (m), in the model's range (not checked here)
    """
    d1, p1, always = _tr36777_los_constants(kind, altitude_m)
    return _tr36777_p(d1, p1, always, horizontal_m)


@nb.njit(cache=True)
def _tr36777_loss_constants(kind: int, altitude_m: float, carrier_mhz: float):
    """TR 36.777 Table B-2's aerial rows as ``(a_los, b_los, a_fs, a_nlos, b_nlos, floor)``:
    ``PL_LoS = max(a_los + b_los x, a_fs + 20 x)``, ``PL_NLoS = a_nlos + b_nlos x`` (at least
    ``PL_LoS`` if ``floor``), ``x = log10 d``."""
    lg_h = math.log10(altitude_m)
    fc = carrier_mhz / 1000.0
    lg_f = 20.0 * math.log10(fc)
    f40 = 20.0 * math.log10(40.0 * math.pi * fc / 3.0)
    if kind == UMA_AV:
        return 28.0 + lg_f, 22.0, -math.inf, -17.5 + f40, 46.0 - 7.0 * lg_h, False
    if kind == UMI_AV:
        return 30.9 + lg_f, 22.25 - 0.5 * lg_h, f40, 32.4 + lg_f, 43.2 - 7.6 * lg_h, True
    return f40, max(23.9 - 1.8 * lg_h, 20.0), -math.inf, -12.0 + f40, 35.0 - 5.3 * lg_h, True


@nb.njit(cache=True)
def _tr36777_row(los: bool, lg_d: float, a_los: float, b_los: float, a_fs: float, a_nlos: float, b_nlos: float,
                 floor: bool) -> float:
    pl_los = max(a_los + b_los * lg_d, a_fs + 20.0 * lg_d)
    if los:
        return pl_los
    pl_nlos = a_nlos + b_nlos * lg_d
    return max(pl_los, pl_nlos) if floor else pl_nlos


@nb.njit(cache=True)
def tr36777_loss_db(kind: int, los: bool, distance_3d_m: float, altitude_m: float, carrier_mhz: float) -> float:
    """Path loss of TR 36.777 Table B-2's aerial rows (dB), ``h_UT`` the UAV altitude, ``f_c`` in
    GHz, ``d`` the 3-D distance (m):

    - UMa-AV: LoS ``28 + 22 log10 d + 20 log10 f_c``; NLoS
      ``-17.5 + (46 - 7 log10 h) log10 d + 20 log10(40 pi f_c / 3)`` (its row covers
      ``h <= 100`` m, where the LoS probability is below 1);
    - UMi-AV: LoS ``max(FSPL, 30.9 + (22.25 - 0.5 log10 h) log10 d + 20 log10 f_c)``, FSPL
      ``= 20 log10(40 pi d f_c / 3)``; NLoS ``max(LoS, 32.4 + (43.2 - 7.6 log10 h) log10 d +
      20 log10 f_c)``;
    - RMa-AV: LoS ``max(23.9 - 1.8 log10 h, 20) log10 d + 20 log10(40 pi f_c / 3)``; NLoS
      ``max(LoS, -12 + (35 - 5.3 log10 h) log10 d + 20 log10(40 pi f_c / 3))``.

    :param kind: :data:`UMA_AV`, :data:`UMI_AV` or :data:`RMA_AV`
    :param los: the LoS row (else NLoS)
    :param distance_3d_m: 3-D user-UAV distance (m)
    :param altitude_m: UAV altitude (m)
    :param carrier_mhz: carrier frequency (MHz)
    """
    a_los, b_los, a_fs, a_nlos, b_nlos, floor = _tr36777_loss_constants(kind, altitude_m, carrier_mhz)
    return _tr36777_row(los, math.log10(distance_3d_m), a_los, b_los, a_fs, a_nlos, b_nlos, floor)


@nb.njit(cache=True)
def tr36777_shadow_std_db(kind: int, los: bool, altitude_m: float) -> float:
    """Shadow-fading standard deviation of TR 36.777 Table B-2's aerial rows (dB): UMa-AV LoS
    ``4.64 exp(-0.0066 h)``, NLoS 6; UMi-AV LoS ``max(5 exp(-0.01 h), 2)``, NLoS 8; RMa-AV LoS
    ``4.2 exp(-0.0046 h)``, NLoS 6.

    :param kind: :data:`UMA_AV`, :data:`UMI_AV` or :data:`RMA_AV`
    :param los: the LoS row (else NLoS)
    :param altitude_m: UAV altitude (m)
    """
    if kind == UMA_AV:
        return 4.64 * math.exp(-0.0066 * altitude_m) if los else 6.0
    if kind == UMI_AV:
        return max(5.0 * math.exp(-0.01 * altitude_m), 2.0) if los else 8.0
    return 4.2 * math.exp(-0.0046 * altitude_m) if los else 6.0


_DEG_PER_RAD = 180.0 / math.pi
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


@nb.njit(cache=True)
def _mix64(z):
    """splitmix64's finaliser (a bijection of uint64 with full avalanche)."""
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@nb.njit(cache=True)
def _mm(x: float):
    """A coordinate rounded to the millimetre, as the uint64 of its int64 (two's complement)."""
    return np.uint64(math.floor(x * 1000.0 + 0.5))


@nb.njit(cache=True)
def link_key(seed: int, ux: float, uy: float, vx: float, vy: float):
    """The hash of one link: ``seed`` and the user's ``(ux, uy)`` and UAV's ``(vx, vy)``
    positions (m) rounded to the millimetre, chained through splitmix64."""
    h = _mix64(np.uint64(seed) + _GOLDEN)
    h = _mix64((h ^ _mm(ux)) + _GOLDEN)
    h = _mix64((h ^ _mm(uy)) + _GOLDEN)
    h = _mix64((h ^ _mm(vx)) + _GOLDEN)
    return _mix64((h ^ _mm(vy)) + _GOLDEN)


@nb.njit(cache=True)
def link_uniform(key, stream: int) -> float:
    """Uniform draw in ``[0, 1)`` number ``stream`` of a link (53 bits of its hash)."""
    return float(_mix64(key + np.uint64(stream) * _GOLDEN) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@nb.njit(cache=True)
def link_normal(key) -> float:
    """Standard normal draw of a link (Box-Muller on its uniforms 1 and 2)."""
    u1 = 1.0 - link_uniform(key, 1)  # in (0, 1]
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * link_uniform(key, 2))


@nb.njit(cache=True)
def _channel_constants(p):
    """The per-call constants of a record's channel, for :func:`_link_loss_db`."""
    kind, h = p.channel_kind, p.altitude_m
    free_space_1m = 20.0 * math.log10(p.carrier_mhz) - 27.55  # FSPL = 10 log10(d^2) + this
    tr = kind == UMA_AV or kind == UMI_AV or kind == RMA_AV
    d1, p1, always = _tr36777_los_constants(kind, h) if tr else (0.0, 1.0, True)
    a_los, b_los, a_fs, a_nlos, b_nlos, floor = (_tr36777_loss_constants(kind, h, p.carrier_mhz) if tr
                                                 else (0.0, 0.0, 0.0, 0.0, 0.0, False))
    s_los = tr36777_shadow_std_db(kind, True, h) if tr else 0.0
    s_nlos = tr36777_shadow_std_db(kind, False, h) if tr else 0.0
    draws = p.los_sampled or p.shadowing_db > 0.0
    return (kind, p.los_sampled, draws, h, h * h, free_space_1m, p.eta_db, p.los_a, p.los_b, p.eta_los_db,
            p.eta_nlos_db, p.shadowing_db, p.channel_seed, d1, p1, always, a_los, b_los, a_fs, a_nlos, b_nlos, floor,
            s_los, s_nlos)


@nb.njit(cache=True)
def _link_loss_db(c, d2: float, ux: float, uy: float, vx: float, vy: float) -> float:
    """Path loss of one link (dB) under the constants ``c`` of :func:`_channel_constants`,
    ``d2`` the squared horizontal distance, ``(ux, uy)`` the user and ``(vx, vy)`` the UAV (m)."""
    (kind, sampled, draws, h, h2, free_space_1m, eta_db, los_a, los_b, eta_los_db, eta_nlos_db, sigma, seed,
     d1, p1, always, a_los, b_los, a_fs, a_nlos, b_nlos, floor, s_los, s_nlos) = c
    key = link_key(seed, ux, uy, vx, vy) if draws else np.uint64(0)
    if kind == PAPER:
        loss = 10.0 * math.log10(d2 + h2) + free_space_1m + eta_db
    elif kind == AL_HOURANI:
        p_los = al_hourani_p_los(_DEG_PER_RAD * math.atan2(h, math.sqrt(d2)), los_a, los_b)
        if sampled:
            excess = eta_los_db if link_uniform(key, 0) < p_los else eta_nlos_db
        else:
            excess = eta_los_db * p_los + eta_nlos_db * (1.0 - p_los)
        loss = 10.0 * math.log10(d2 + h2) + free_space_1m + excess
    else:
        p_los = _tr36777_p(d1, p1, always, math.sqrt(d2))
        lg_d = 0.5 * math.log10(d2 + h2)
        if sampled:
            los = link_uniform(key, 0) < p_los
            loss = _tr36777_row(los, lg_d, a_los, b_los, a_fs, a_nlos, b_nlos, floor)
            sigma = s_los if los else s_nlos
        elif p_los == 1.0:
            loss = _tr36777_row(True, lg_d, a_los, b_los, a_fs, a_nlos, b_nlos, floor)
        else:
            loss = (p_los * _tr36777_row(True, lg_d, a_los, b_los, a_fs, a_nlos, b_nlos, floor)
                    + (1.0 - p_los) * _tr36777_row(False, lg_d, a_los, b_los, a_fs, a_nlos, b_nlos, floor))
    if sigma > 0.0:
        loss += sigma * link_normal(key)
    return loss


@nb.njit(cache=True)
def link_loss_db(users_xy: np.ndarray, uavs_xy: np.ndarray, cp: np.ndarray) -> np.ndarray:
    """Path loss ``(U, I)`` (dB) of every user-UAV link under the record's channel (with its
    draws): :func:`link`'s gain of a covered link is its ``10^(-PL/10)``.

    :param users_xy: user positions ``(U, 2)`` (m), float64
    :param uavs_xy: UAV horizontal positions ``(I, 2)`` (m), float64
    :param cp: the channel constants, a packed :class:`ChannelParams`
    """
    p = cp[0]
    c = _channel_constants(p)
    radio = p.channel_kind == RADIO_MAP
    table = map_view(p) if radio else np.empty(0)
    out = np.empty((users_xy.shape[0], uavs_xy.shape[0]))
    for u in range(users_xy.shape[0]):
        for i in range(uavs_xy.shape[0]):
            if radio:
                g = map_gain(table, p, users_xy[u, 0], users_xy[u, 1], uavs_xy[i, 0], uavs_xy[i, 1])
                out[u, i] = -10.0 * math.log10(g) if g > 0.0 else math.inf
                continue
            dx = users_xy[u, 0] - uavs_xy[i, 0]
            dy = users_xy[u, 1] - uavs_xy[i, 1]
            out[u, i] = _link_loss_db(c, dx * dx + dy * dy, users_xy[u, 0], users_xy[u, 1], uavs_xy[i, 0],
                                      uavs_xy[i, 1])
    return out


@nb.njit(cache=True)
def link(users_xy: np.ndarray, uavs_xy: np.ndarray, cp: np.ndarray):
    """Coverage, gains, full-load SINR and RBs needed in one pass (the hot path).

    Coverage is tested on squared distances (UAV ``i`` covers user ``u`` iff their horizontal
    distance is at most the coverage radius), whatever the channel. Under the paper's channel
    (without shadowing) the same model as :func:`channel_gain`, :func:`sinr_full_load` and
    :func:`rbs_needed`, with the transcendentals hoisted:
    ``10^(-PL/10) = d^-2 10^(-(20 log10 f - 27.55 + eta)/10)``, the gain of every pair. Under
    the other channels the gain of a covered pair is ``10^(-PL/10)`` of its
    :func:`link_loss_db` loss, and 0 elsewhere (a pair outside the cone neither serves nor
    interferes, so only the covered pairs' losses are computed).

    :param users_xy: user positions ``(U, 2)`` (m), float64
    :param uavs_xy: UAV horizontal positions ``(I, 2)`` (m), float64
    :param cp: the channel constants, a packed :class:`ChannelParams`
    :return: ``covers`` (bool), ``gain``, ``sinr`` (linear), ``n_need`` (int64 RBs,
        :data:`RB_INFEASIBLE` where not covered), each ``(U, I)``
    """
    p = cp[0]
    coverage_radius_m, altitude_m, carrier_mhz, eta_db = p.coverage_radius_m, p.altitude_m, p.carrier_mhz, p.eta_db
    tx_psd, noise_psd, r_min_bps, rb_bandwidth_hz = p.tx_psd_mw_hz, p.noise_psd_mw_hz, p.r_min_bps, p.rb_bandwidth_hz
    # the paper's channel without shadowing: the hoisted gain (every committed result uses it)
    hoisted = p.channel_kind == PAPER and p.shadowing_db == 0.0
    radio = p.channel_kind == RADIO_MAP
    table = map_view(p) if radio else np.empty(0)
    consts = _channel_constants(p)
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
            if hoisted:
                gain[u, i] = gain_at_1m / (d2 + h2)
            elif radio:
                gain[u, i] = (map_gain(table, p, users_xy[u, 0], users_xy[u, 1], uavs_xy[i, 0], uavs_xy[i, 1])
                              if d2 <= r2 else 0.0)
            elif d2 <= r2:
                gain[u, i] = 10.0 ** (-0.1 * _link_loss_db(consts, d2, users_xy[u, 0], users_xy[u, 1], uavs_xy[i, 0],
                                                           uavs_xy[i, 1]))
            else:
                gain[u, i] = 0.0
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


def map_gains(cfg: MUNConfig, users_xy: np.ndarray, uavs_xy: np.ndarray) -> np.ndarray:
    """A radio map's gains ``(U, I)`` for users and UAVs at intersections (m), every pair within
    the table's windows (0 beyond; :func:`sb3_mun.core.radio_map.map_gain`): a reference for tests.

    :param cfg: a ``MUNConfig(channel="radio_map")``
    :param users_xy: user positions ``(U, 2)`` (m)
    :param uavs_xy: UAV positions ``(I, 2)`` (m)
    """
    return _map_gains(np.ascontiguousarray(users_xy, dtype=np.float64), np.ascontiguousarray(uavs_xy, dtype=np.float64),
                      pack(ChannelParams.from_config(cfg)))


@nb.njit(cache=True)
def _map_gains(users_xy, uavs_xy, cp):
    p = cp[0]
    table = map_view(p)
    out = np.zeros((users_xy.shape[0], uavs_xy.shape[0]))
    for u in range(users_xy.shape[0]):
        for i in range(uavs_xy.shape[0]):
            out[u, i] = map_gain(table, p, users_xy[u, 0], users_xy[u, 1], uavs_xy[i, 0], uavs_xy[i, 1])
    return out


class PathLossChannel:
    """The channel of a scenario: the path loss of its ``channel`` (the paper's, Table I, by
    default: free-space-like air-to-ground loss with an excess loss; Al-Hourani's or TR
    36.777's), optional shadowing, full-load interference from every other covering UAV.

    A channel component has ``params(cfg) -> record`` (a packed record,
    :func:`~sb3_mun.core.records.pack`) and ``link``, a numba function
    ``(users_xy, uavs_xy, record) -> (covers, gain, sinr, n_need)`` as :func:`link`.
    """

    link = staticmethod(link)

    @staticmethod
    def params(cfg: MUNConfig) -> np.ndarray:
        """The packed :class:`ChannelParams` of a scenario."""
        return pack(ChannelParams.from_config(cfg))
