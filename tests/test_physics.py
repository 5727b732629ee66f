"""The system model: path loss, SINR, RBs and the two-stage association.

Expectations are computed here by hand (``math``) or by the independent, literal pure-Python
implementation of ``sb3_mun/testing/literal_model.py``, never with the package's own helpers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sb3_mun.config import MUNConfig
from sb3_mun.core import channel as physics
from sb3_mun.core.association import associate, served_count
from sb3_mun.core.channel import ChannelParams
from sb3_mun.core.channel import link as _link
from sb3_mun.core.records import pack
from sb3_mun.testing import literal_model

CP = pack(ChannelParams.from_config(MUNConfig()))


def link(users, uavs):
    """The compiled link pass with the Table I constants."""
    return _link(np.ascontiguousarray(users, dtype=np.float64), np.ascontiguousarray(uavs, dtype=np.float64), CP)

CFG = MUNConfig()


# ----------------------------------------------------------------------------- hand model
def pl_db(d3, cfg=CFG):
    return 20 * math.log10(d3) + 20 * math.log10(cfg.carrier_mhz) - 27.55 + cfg.eta_db


def gain(horizontal, cfg=CFG):
    return 10 ** (-pl_db(math.sqrt(horizontal**2 + cfg.altitude_m**2), cfg) / 10)


def p_lin(cfg=CFG):
    return 10 ** (cfg.tx_psd_dbm_hz / 10)


def n0_lin(cfg=CFG):
    return 10 ** (cfg.noise_psd_dbm_hz / 10)


def hand_sinr(user, uavs, i, cfg=CFG):
    """Full-load SINR of ``user`` from UAV ``i`` (0 if ``i`` does not cover it)."""
    r = cfg.coverage_radius_m
    d = [math.hypot(user[0] - v[0], user[1] - v[1]) for v in uavs]
    if d[i] > r:
        return 0.0
    interference = math.fsum(p_lin(cfg) * gain(d[j], cfg) for j in range(len(uavs))
                             if j != i and d[j] <= r)
    return p_lin(cfg) * gain(d[i], cfg) / (n0_lin(cfg) + interference)


def hand_need(sinr, cfg=CFG):
    return math.ceil(cfg.r_min_bps / (cfg.rb_bandwidth_hz * math.log2(1 + sinr)))


REFERENCE = literal_model


def reference_associate(users, uavs, cfg=CFG):
    """The literal per-user two-stage association of ``sb3_mun/testing/literal_model.py``, as arrays."""
    serving, rbs = REFERENCE.literal_associate(np.asarray(users, dtype=float).tolist(),
                                           np.asarray(uavs, dtype=float).tolist(), cfg)
    return np.array(serving), np.array(rbs)


# ----------------------------------------------------------------------------- channel
def test_path_loss_hand_computed():
    expected = 20 * math.log10(350) + 20 * math.log10(2000) - 27.55 + 1
    assert expected == pytest.approx(90.3512, abs=1e-3)
    got = physics.path_loss_db(np.array([350.0]), 2000.0, 1.0)
    assert got.shape == (1,)
    assert got[0] == pytest.approx(expected, rel=1e-12)
    got2 = physics.path_loss_db(np.array([[1.0, 10.0]]), 1000.0, 0.0)
    assert got2 == pytest.approx(np.array([[60 - 27.55, 20 + 60 - 27.55]]), rel=1e-12)


def test_channel_gain_hand_computed():
    pl_below = 20 * math.log10(350) + 20 * math.log10(2000) - 27.55 + 1
    d3 = math.sqrt(200.0**2 + 350.0**2)
    pl_far = 20 * math.log10(d3) + 20 * math.log10(2000) - 27.55 + 1
    g = physics.channel_gain(np.array([[0.0, 200.0]]), 350.0, 2000.0, 1.0)
    assert g.shape == (1, 2)
    assert g[0, 0] == pytest.approx(10 ** (-pl_below / 10), rel=1e-12)
    assert g[0, 1] == pytest.approx(10 ** (-pl_far / 10), rel=1e-12)


def test_link_gain_matches_formula():
    users = np.array([[0.0, 0.0], [120.0, 50.0], [900.0, 900.0]])
    uavs = np.array([[0.0, 0.0], [300.0, 0.0]])
    _, g, _, _ = link(users, uavs)
    for u in range(3):
        for i in range(2):
            h = math.hypot(*(users[u] - uavs[i]))
            assert g[u, i] == pytest.approx(gain(h), rel=1e-12)


def test_sinr_no_interferer():
    users = np.array([[0.0, 0.0]])
    uavs = np.array([[0.0, 0.0], [500.0, 0.0]])  # UAV 1 does not cover the user: no interference
    covers, _, sinr, need = link(users, uavs)
    p = 10 ** (-49.5 / 10)
    n0 = 10 ** (-174 / 10)
    g = 10 ** (-(20 * math.log10(350) + 20 * math.log10(2000) - 27.55 + 1) / 10)
    snr = p * g / n0
    assert snr == pytest.approx(2600.4, rel=1e-3)  # ~34.15 dB
    assert covers.tolist() == [[True, False]]
    assert sinr[0, 0] == pytest.approx(snr, rel=1e-10)
    assert sinr[0, 1] == 0.0
    assert need[0, 1] == physics.RB_INFEASIBLE


def test_sinr_one_and_two_interferers():
    p = 10 ** (-49.5 / 10)
    n0 = 10 ** (-174 / 10)

    def g(h):
        d3 = math.sqrt(h * h + 350.0**2)
        return 10 ** (-(20 * math.log10(d3) + 20 * math.log10(2000) - 27.55 + 1) / 10)

    users = np.array([[0.0, 0.0]])
    # one interferer: UAV 1 at 100 m
    uavs = np.array([[0.0, 0.0], [100.0, 0.0]])
    _, _, sinr, _ = link(users, uavs)
    assert sinr[0, 0] == pytest.approx(p * g(0) / (n0 + p * g(100)), rel=1e-10)
    assert sinr[0, 1] == pytest.approx(p * g(100) / (n0 + p * g(0)), rel=1e-10)
    # two interferers: UAV 2 at 150 m; a far UAV 3 (400 m) is not an interferer
    uavs = np.array([[0.0, 0.0], [100.0, 0.0], [0.0, 150.0], [400.0, 0.0]])
    covers, _, sinr, _ = link(users, uavs)
    assert covers.tolist() == [[True, True, True, False]]
    assert sinr[0, 0] == pytest.approx(p * g(0) / (n0 + p * g(100) + p * g(150)), rel=1e-10)
    assert sinr[0, 1] == pytest.approx(p * g(100) / (n0 + p * g(0) + p * g(150)), rel=1e-10)
    assert sinr[0, 2] == pytest.approx(p * g(150) / (n0 + p * g(0) + p * g(100)), rel=1e-10)
    assert sinr[0, 3] == 0.0
    # the standalone helpers agree
    gains = physics.channel_gain(physics.horizontal_distance_m(users, uavs), 350.0, 2000.0, 1.0)
    s2 = physics.sinr_full_load(gains, covers, p, n0)
    assert s2 == pytest.approx(sinr, rel=1e-10)


def test_rbs_needed_formula():
    sinr = np.array([[1.0, 3.0, 0.0, 0.5, 2600.0]])
    need = physics.rbs_needed(sinr, 250e3, 180e3)
    # 250k / (180k log2(2)) = 1.39 -> 2; log2(4) = 2 -> 0.69 -> 1; log2(1.5) = 0.585 -> 2.37 -> 3
    assert need.tolist() == [[2, 1, physics.RB_INFEASIBLE, 3, 1]]


def test_rbs_no_interference_user_needs_one():
    serving, rbs = associate(np.array([[0.0, 0.0], [200.0, 0.0]]), np.array([[0.0, 0.0]]), CFG)
    # even at the edge of the footprint: SNR ~ 2600 (34 dB) -> 2 Mbit/s per RB >> 250 kbit/s
    edge_rate = 180e3 * math.log2(1 + hand_sinr((200.0, 0.0), [(0.0, 0.0)], 0))
    assert edge_rate > 250e3
    assert serving.tolist() == [0, 0]
    assert rbs.tolist() == [1, 1]


def test_rbs_midway_user_needs_two():
    users = np.array([[150.0, 0.0]])
    uavs = np.array([[0.0, 0.0], [300.0, 0.0]])
    s = hand_sinr((150.0, 0.0), [(0.0, 0.0), (300.0, 0.0)], 0)
    assert 0.99 < s < 1.0  # equal gains: SINR = S / (n0 + S) just below 1
    rate = 180e3 * math.log2(1 + s)
    assert 125e3 < rate < 250e3  # so two RBs
    serving, rbs = associate(users, uavs, CFG)
    assert serving.tolist() == [0]  # SINR tie: the lower UAV index
    assert rbs.tolist() == [2]


# ----------------------------------------------------------------------------- coverage
def test_coverage_inclusive_at_radius():
    r = CFG.coverage_radius_m
    uavs = np.array([[0.0, 0.0]])
    users = np.array([[r, 0.0], [0.0, r], [np.nextafter(r, np.inf), 0.0]])
    covers, _, _, _ = link(users, uavs)
    assert covers[:, 0].tolist() == [True, True, False]
    serving, rbs = associate(users, uavs, CFG)
    assert serving.tolist() == [0, 0, -1]
    assert rbs.tolist() == [1, 1, 0]


def test_coverage_at_radius_follows_the_literal_test():
    # H = 300, theta = 90 deg -> r = 300 tan(45 deg), which rounds to one ulp below 300; a
    # 3-4-5 triangle puts a user at horizontal distance exactly 300 (180, 240): just outside.
    # With H = 400, r = 399.99999999999994 too; a UAV at (0, 0) and a user at exactly r is in.
    cfg = MUNConfig(altitude_m=300.0, aperture_deg=90.0)
    r = cfg.coverage_radius_m
    assert r < 300.0 and math.hypot(180.0, 240.0) == 300.0
    users = np.array([[180.0, 240.0], [r, 0.0], [0.0, -r]])
    uavs = np.array([[0.0, 0.0]])
    assert associate(users, uavs, cfg)[0].tolist() == [-1, 0, 0]


def test_not_covered_not_served():
    serving, rbs = associate(np.array([[500.0, 500.0]]), np.array([[0.0, 0.0], [1000, 1000]]), CFG)
    assert serving.tolist() == [-1] and rbs.tolist() == [0]


# ----------------------------------------------------------------------------- association
def test_ranking_by_sinr():
    # the user is closer to UAV 1, so it ranks UAV 1 first
    users = np.array([[200.0, 0.0]])
    uavs = np.array([[0.0, 0.0], [300.0, 0.0]])
    assert hand_sinr((200.0, 0.0), [(0.0, 0.0), (300.0, 0.0)], 1) > \
        hand_sinr((200.0, 0.0), [(0.0, 0.0), (300.0, 0.0)], 0)
    serving, rbs = associate(users, uavs, CFG)
    assert serving.tolist() == [1]
    # 100 m vs 200 m: SINR ~1.26 -> 180k log2(2.26) = 212 kbit/s per RB -> 2 RBs
    s = hand_sinr((200.0, 0.0), [(0.0, 0.0), (300.0, 0.0)], 1)
    assert 1.2 < s < 1.3 and hand_need(s) == 2
    assert rbs.tolist() == [2]


def test_ranking_tie_lower_uav_index():
    # equidistant from three UAVs: exact SINR tie -> UAV 0, then 1, then 2
    cfg = MUNConfig(n_rb=3)
    uavs = np.array([[650.0, 500.0], [500.0, 650.0], [350.0, 500.0]])
    user = np.array([[500.0, 500.0]])
    serving, rbs = associate(user, uavs, cfg)
    s = hand_sinr((500.0, 500.0), uavs.tolist(), 0, cfg)
    assert s == pytest.approx(0.5, rel=1e-3)  # S / (n0 + 2 S)
    assert hand_need(s, cfg) == 3  # 180k log2(1.5) = 105 kbit/s per RB
    assert serving.tolist() == [0] and rbs.tolist() == [3]
    # the same geometry with the UAVs listed in another order: still the lowest index
    serving, _ = associate(user, uavs[[2, 0, 1]], cfg)
    assert serving.tolist() == [0]


def test_higher_sinr_admitted_first():
    cfg = MUNConfig(n_rb=1)
    uavs = np.array([[500.0, 500.0]])
    users = np.array([[500.0, 650.0], [510.0, 500.0]])  # user 1 is nearer
    serving, rbs = associate(users, uavs, cfg)
    assert serving.tolist() == [-1, 0]
    assert rbs.tolist() == [0, 1]


def test_user_tie_lower_user_index():
    cfg = MUNConfig(n_rb=1)
    uavs = np.array([[500.0, 500.0]])
    users = np.array([[550.0, 500.0], [450.0, 500.0], [500.0, 550.0]])  # identical distances
    assert associate(users, uavs, cfg)[0].tolist() == [0, -1, -1]
    assert associate(users[::-1], uavs, cfg)[0].tolist() == [0, -1, -1]
    cfg2 = MUNConfig(n_rb=2)
    assert associate(users, uavs, cfg2)[0].tolist() == [0, 0, -1]


def _multi_round_case():
    """Users and UAVs of the hand-built multi-round case (see the test)."""
    uavs = np.array([[650.0, 500.0], [500.0, 650.0], [350.0, 500.0]])
    users = np.array([
        [800.0, 500.0],   # 0: only UAV 0 covers it (150 m), needs 1 RB
        [500.0, 500.0],   # 1 "A": 150 m from all three UAVs, SINR ~0.5, needs 3 RBs
        [570.0, 580.0],   # 2 "B": covered by UAV 1 (99 m) and UAV 0 (113 m), not UAV 2
        [500.0, 800.0],   # 3-5: only UAV 1 covers them (150 m), 1 RB each
        [500.0, 800.0],
        [500.0, 800.0],
    ])
    return users, uavs


def test_multi_round_hand_case():
    cfg = MUNConfig(n_rb=3)
    users, uavs = _multi_round_case()
    U = users.tolist()
    V = uavs.tolist()
    r = cfg.coverage_radius_m

    def cov(u):
        return [i for i in range(3) if math.hypot(U[u][0] - V[i][0], U[u][1] - V[i][1]) <= r]

    # preconditions of the construction, by hand
    assert cov(0) == [0] and cov(1) == [0, 1, 2] and cov(2) == [0, 1]
    assert cov(3) == cov(4) == cov(5) == [1]
    need = {(u, i): hand_need(hand_sinr(U[u], V, i, cfg), cfg) for u in range(6) for i in cov(u)}
    assert need[(0, 0)] == 1
    assert need[(1, 0)] == need[(1, 1)] == need[(1, 2)] == 3
    assert hand_sinr(U[2], V, 1, cfg) > hand_sinr(U[2], V, 0, cfg)  # B ranks UAV 1 first
    assert need[(2, 0)] == 2
    assert need[(3, 1)] == 1
    # round 1: UAV 0 gets user 0 (1 RB, 2 left) and skips A (needs 3); UAV 1 gets 3-5 (full),
    #          rejecting B (lower SINR than 3-5)
    # round 2: B requests UAV 0 and fits (2 <= 2): a user skipped earlier does not block it;
    #          A requests UAV 1 (full): rejected
    # round 3: A requests UAV 2 (3 free): admitted with 3 RBs
    serving, rbs = associate(users, uavs, cfg)
    assert serving.tolist() == [0, 2, 0, 1, 1, 1]
    assert rbs.tolist() == [1, 3, 2, 1, 1, 1]
    ref_s, ref_r = reference_associate(users, uavs, cfg)
    assert ref_s.tolist() == serving.tolist() and ref_r.tolist() == rbs.tolist()


def test_rejected_user_goes_to_second_ranked_uav():
    # UAV 0 (n_rb=1) is taken by a user only it covers; the midway user is rejected there in
    # round 1 and served by its second-ranked UAV 1 in round 2 with 2 RBs
    cfg = MUNConfig(n_rb=2)
    uavs = np.array([[300.0, 300.0], [600.0, 300.0]])
    users = np.array([
        [300.0, 300.0], [300.0, 300.0],   # only UAV 0, 1 RB each: UAV 0 is full
        [440.0, 300.0],                   # nearer UAV 0 (140 m) than UAV 1 (160 m)
    ])
    assert hand_sinr(users[2], uavs.tolist(), 0, cfg) > hand_sinr(users[2], uavs.tolist(), 1, cfg)
    assert hand_need(hand_sinr(users[2], uavs.tolist(), 1, cfg), cfg) == 2
    serving, rbs = associate(users, uavs, cfg)
    assert serving.tolist() == [0, 0, 1]
    assert rbs.tolist() == [1, 1, 2]


def test_need_above_remaining_is_rejected_without_using_rbs():
    # with r_min = 4.05 Mbit/s needs vary with the SINR: 2 RBs right below UAV 0, 3 RBs 100 m
    # off. UAV 0 has 4 RBs: the nearer user takes 2, the other needs 3 > 2 and is rejected;
    # the 2 RBs left stay unused. A user covered by both UAVs needs far more than 4 from either.
    cfg = MUNConfig(n_rb=4, r_min_bps=4.05e6)
    uavs = np.array([[500.0, 500.0], [800.0, 500.0]])
    users = np.array([
        [400.0, 500.0],   # only UAV 0, needs 3 (100 m)
        [500.0, 500.0],   # only UAV 0, needs 2 (0 m)
        [660.0, 500.0],   # UAV 0 (160 m) and UAV 1 (140 m)
    ])
    V = uavs.tolist()
    assert hand_need(hand_sinr(users[1], V, 0, cfg), cfg) == 2
    assert hand_need(hand_sinr(users[0], V, 0, cfg), cfg) == 3
    assert hand_need(hand_sinr(users[2], V, 1, cfg), cfg) > 4
    assert hand_need(hand_sinr(users[2], V, 0, cfg), cfg) > 4
    serving, rbs = associate(users, uavs, cfg)
    assert serving.tolist() == [-1, 0, -1]
    assert rbs.tolist() == [0, 2, 0]
    # with one more RB the 100 m user fits too
    serving, rbs = associate(users, uavs, MUNConfig(n_rb=5, r_min_bps=4.05e6))
    assert serving.tolist() == [0, 0, -1] and rbs.tolist() == [3, 2, 0]


def test_lone_uav_serves_exactly_n_rb_nearest():
    g = np.random.default_rng(3)
    for n_users in (20, 21, 35, 80):
        ang = g.uniform(0, 2 * np.pi, n_users)
        rad = 200.0 * np.sqrt(g.uniform(0, 1, n_users))
        users = np.stack([500 + rad * np.cos(ang), 500 + rad * np.sin(ang)], axis=1)
        serving, rbs = associate(users, np.array([[500.0, 500.0]]), CFG)
        assert (serving == 0).sum() == CFG.n_rb
        assert set(rbs[serving == 0].tolist()) == {1}
        # the served ones are the nearest (highest SINR)
        if n_users > CFG.n_rb:
            assert rad[serving == 0].max() < rad[serving < 0].min()


def test_lone_uav_fewer_users_than_rbs():
    users = np.array([[500.0, 500.0 + 10 * k] for k in range(7)])
    serving, rbs = associate(users, np.array([[500.0, 500.0]]), CFG)
    assert serving.tolist() == [0] * 7 and rbs.tolist() == [1] * 7


def test_colocated_full_load():
    # two UAVs on one spot: SINR ~1 on both, 2 RBs per user -> 10 users per UAV
    users = np.tile([[500.0, 500.0]], (30, 1))
    serving, rbs = associate(users, np.array([[500.0, 500.0], [500.0, 500.0]]), CFG)
    assert (serving == 0).sum() == 10 and (serving == 1).sum() == 10
    assert serving[:10].tolist() == [0] * 10  # lower user index first, UAV 0 first
    assert serving[10:20].tolist() == [1] * 10
    assert set(rbs[serving >= 0].tolist()) == {2}


def test_served_count():
    users = np.array([[500.0, 500.0]] * 25)
    assert served_count(users, np.array([[500.0, 500.0]]), CFG) == 20


def test_empty_users():
    serving, rbs = associate(np.zeros((0, 2)), np.array([[0.0, 0.0]]), CFG)
    assert serving.shape == (0,) and rbs.shape == (0,)


@pytest.mark.parametrize("users, uavs", [
    (np.zeros((3, 3)), np.zeros((1, 2))),
    (np.zeros(4), np.zeros((1, 2))),
    (np.zeros((3, 2)), np.zeros((2,))),
    (np.zeros((3, 2)), np.zeros((0, 2))),
    (np.zeros((3, 2)), np.zeros((1, 3))),
    (np.array([[np.nan, 1.0]]), np.zeros((1, 2))),
    (np.zeros((1, 2)), np.array([[np.inf, 0.0]])),
])
def test_bad_shapes_raise(users, uavs):
    with pytest.raises(ValueError):
        associate(users, uavs, CFG)


# ----------------------------------------------------------------------------- random RB model
RCFG = MUNConfig(rb_model="random")


def _disc_users(n=60, seed=7, centre=(500.0, 500.0), radius=150.0):
    g = np.random.default_rng(seed)
    ang = g.uniform(0, 2 * np.pi, n)
    rad = radius * np.sqrt(g.uniform(0, 1, n))
    return np.stack([centre[0] + rad * np.cos(ang), centre[1] + rad * np.sin(ang)], axis=1)


def test_random_needs_rng():
    with pytest.raises(ValueError, match="rng"):
        associate(np.array([[0.0, 0.0]]), np.array([[0.0, 0.0]]), RCFG)


def test_random_reproducible():
    users = _disc_users()
    uavs = np.array([[450.0, 500.0], [550.0, 500.0]])
    a = associate(users, uavs, RCFG, np.random.default_rng(5))
    b = associate(users, uavs, RCFG, np.random.default_rng(5))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    outcomes = {tuple(associate(users, uavs, RCFG, np.random.default_rng(s))[0]) for s in range(20)}
    assert len(outcomes) > 1  # the RB order really is random


def test_random_one_uav_equals_full_load():
    users = _disc_users(n=45, seed=11, radius=200.0)
    uavs = np.array([[500.0, 500.0]])
    fl = associate(users, uavs, CFG)
    for seed in range(10):
        rd = associate(users, uavs, RCFG, np.random.default_rng(seed))
        assert np.array_equal(rd[0], fl[0]) and np.array_equal(rd[1], fl[1])


def test_random_colocated_hand_case():
    # round 1: every user ranks UAV 0 first (tie); UAV 1 uses no RB yet, so each of UAV 0's
    # RBs is interference free: 20 users with 1 RB. Round 2: every RB of UAV 1 is interfered
    # by UAV 0 (SINR ~1): 2 RBs each, 10 users. 30 served, whatever the RB order.
    users = _disc_users(n=60, seed=7)
    uavs = np.array([[500.0, 500.0], [500.0, 500.0]])
    for seed in range(5):
        serving, rbs = associate(users, uavs, RCFG, np.random.default_rng(seed))
        assert (serving == 0).sum() == 20 and (serving == 1).sum() == 10
        assert set(rbs[serving == 0].tolist()) == {1}
        assert set(rbs[serving == 1].tolist()) == {2}
    assert (associate(users, uavs, CFG)[0] >= 0).sum() == 20  # full load: 10 + 10


@pytest.mark.parametrize("uavs, full_load, mean, tol", [
    # measured over seeds 0..199 (std of one draw ~0.8-1.1): mean +- 0.5
    ([[450.0, 500.0], [550.0, 500.0]], 20, 27.34, 0.5),
    ([[400.0, 500.0], [600.0, 500.0]], 29, 30.425, 0.5),
    ([[400.0, 400.0], [600.0, 400.0], [500.0, 600.0]], 35, 40.63, 0.5),
])
def test_random_statistics_pinned(uavs, full_load, mean, tol):
    users = _disc_users(n=60, seed=7)
    uavs = np.array(uavs)
    fl = int((associate(users, uavs, CFG)[0] >= 0).sum())
    assert fl == full_load
    served = [int((associate(users, uavs, RCFG, np.random.default_rng(s))[0] >= 0).sum())
              for s in range(200)]
    assert np.mean(served) >= fl
    assert abs(np.mean(served) - mean) <= tol


# ----------------------------------------------------------------------------- properties
int_users = st.lists(st.tuples(st.integers(0, 1000), st.integers(0, 1000)), min_size=1, max_size=60)
float_users = st.lists(st.tuples(st.floats(0, 1000, allow_nan=False), st.floats(0, 1000, allow_nan=False)),
                       min_size=1, max_size=60)
grid_uavs = st.lists(st.tuples(st.integers(0, 10), st.integers(0, 10)), min_size=1, max_size=5)
float_uavs = st.lists(st.tuples(st.floats(0, 1000, allow_nan=False), st.floats(0, 1000, allow_nan=False)),
                      min_size=1, max_size=5)


@st.composite
def scenarios(draw):
    users = np.array(draw(st.one_of(int_users, float_users)), dtype=float)
    if draw(st.booleans()):
        uavs = np.array(draw(grid_uavs), dtype=float) * 100.0
    else:
        uavs = np.array(draw(float_uavs), dtype=float)
    n_rb = draw(st.integers(1, 25))
    r_min = draw(st.sampled_from([50e3, 250e3, 600e3, 2e6]))
    rb_model = draw(st.sampled_from(["full_load", "random"]))
    cfg = MUNConfig(n_rb=n_rb, r_min_bps=r_min, rb_model=rb_model)
    return users, uavs, cfg, draw(st.integers(0, 2**31 - 1))


def _covers(users, uavs, cfg):
    d = np.hypot(users[:, None, 0] - uavs[None, :, 0], users[:, None, 1] - uavs[None, :, 1])
    return d <= cfg.coverage_radius_m


@given(scenarios())
def test_association_invariants(scenario):
    users, uavs, cfg, seed = scenario
    serving, rbs = associate(users, uavs, cfg, np.random.default_rng(seed))
    n_u, n_i = len(users), len(uavs)
    assert serving.shape == (n_u,) and rbs.shape == (n_u,)
    assert np.issubdtype(serving.dtype, np.integer) and np.issubdtype(rbs.dtype, np.integer)
    assert np.all((serving >= -1) & (serving < n_i))  # C2: one UAV at most (a single index)
    cov = _covers(users, uavs, cfg)
    served = serving >= 0
    assert np.all(cov[np.flatnonzero(served), serving[served]])  # only covering UAVs serve
    assert np.all((rbs > 0) == served) and np.all((rbs == 0) == ~served)
    for i in range(n_i):  # C3
        assert rbs[serving == i].sum() <= cfg.n_rb
    # a user not covered by anyone is never served
    assert not np.any(served & ~cov.any(axis=1))


@given(scenarios())
def test_full_load_matches_reference(scenario):
    users, uavs, cfg, _ = scenario
    cfg = MUNConfig(n_rb=cfg.n_rb, r_min_bps=cfg.r_min_bps)  # full load
    serving, rbs = associate(users, uavs, cfg)
    ref_s, ref_r = reference_associate(users, uavs, cfg)
    assert serving.tolist() == ref_s.tolist()
    assert rbs.tolist() == ref_r.tolist()
    # full load: a served user gets exactly what Eq. 1 asks of its UAV
    for u in np.flatnonzero(serving >= 0):
        assert rbs[u] == hand_need(hand_sinr(users[u], uavs.tolist(), serving[u], cfg), cfg)


@given(st.integers(20, 60), st.integers(1, 20), st.integers(0, 10_000),
       st.sampled_from(["full_load", "random"]))
def test_lone_uav_serves_n_rb(n_users, n_rb, seed, rb_model):
    cfg = MUNConfig(n_rb=n_rb, rb_model=rb_model)
    g = np.random.default_rng(seed)
    ang = g.uniform(0, 2 * np.pi, n_users)
    rad = 202.0 * np.sqrt(g.uniform(0, 1, n_users))
    users = np.clip(np.stack([500 + rad * np.cos(ang), 500 + rad * np.sin(ang)], axis=1), 0, 1000)
    serving, rbs = associate(users, np.array([[500.0, 500.0]]), cfg, np.random.default_rng(seed))
    assert (serving == 0).sum() == n_rb
    assert np.all(rbs[serving == 0] == 1)


@given(scenarios())
def test_random_model_reproducible_property(scenario):
    users, uavs, cfg, seed = scenario
    cfg = MUNConfig(n_rb=cfg.n_rb, r_min_bps=cfg.r_min_bps, rb_model="random")
    a = associate(users, uavs, cfg, np.random.default_rng(seed))
    b = associate(users, uavs, cfg, np.random.default_rng(seed))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_mirror_image_users_tie_broken_by_user_index():
    # UAVs symmetric about the diagonal through UAV 0; the two users are mirror images, so they
    # receive the same powers (in another UAV order) and have exactly the same SINR from UAV 0.
    # Both rank UAV 0 first; it has room for one (3 RBs each): the tie goes to user 0, user 1
    # moves on to its second-ranked UAV 1.
    cfg = MUNConfig(n_rb=3)
    uavs = np.array([[500.0, 500.0], [600.0, 500.0], [500.0, 600.0]])
    users = np.array([[400.0, 479.0], [479.0, 400.0]])
    V = uavs.tolist()
    assert hand_sinr(users[0], V, 0, cfg) == hand_sinr(users[1], V, 0, cfg)
    assert hand_need(hand_sinr(users[0], V, 0, cfg), cfg) == 3
    serving, rbs = associate(users, uavs, cfg)
    assert serving.tolist() == [0, 1]
    assert rbs.tolist() == [3, 3]
    # listed the other way round: user 0 is now (479, 400) and wins UAV 0; (400, 479) goes to
    # its own second choice, UAV 2 (157 m; UAV 1 is 201 m away)
    serving, _ = associate(users[::-1], uavs, cfg)
    assert serving.tolist() == [0, 2]


@st.composite
def mirrored_scenarios(draw):
    """A UAV set and a UD both symmetric under (x, y) -> (y, x): many exact SINR ties."""
    # UAVs close together (users covered by three or more) make sums order-sensitive
    uavs = {(5, 5), (6, 5)} | {tuple(p) for p in draw(
        st.lists(st.tuples(st.integers(4, 6), st.integers(4, 6)), max_size=2))}
    uavs = sorted(uavs | {(y, x) for x, y in uavs})
    base = draw(st.lists(st.tuples(st.integers(300, 700), st.integers(300, 700)),
                         min_size=1, max_size=20))
    users = []
    for x, y in base:
        users += [(x, y), (y, x)]
    order = draw(st.permutations(range(len(users))))
    users = np.array([users[k] for k in order], dtype=float)
    n_rb = draw(st.integers(1, 8))
    return users, np.array(uavs, dtype=float) * 100.0, MUNConfig(n_rb=n_rb)


@given(mirrored_scenarios())
def test_full_load_matches_reference_on_ties(scenario):
    users, uavs, cfg = scenario
    serving, rbs = associate(users, uavs, cfg)
    ref_s, ref_r = reference_associate(users, uavs, cfg)
    assert serving.tolist() == ref_s.tolist()
    assert rbs.tolist() == ref_r.tolist()


@st.composite
def permuted_uavs(draw):
    uavs = draw(st.lists(st.tuples(st.integers(3, 7), st.integers(3, 7)), min_size=3, max_size=6))
    return uavs, draw(st.permutations(range(len(uavs))))


@given(st.lists(st.tuples(st.integers(0, 1000), st.integers(0, 1000)), min_size=5, max_size=40),
       permuted_uavs())
def test_sinr_bit_identical_under_uav_permutation(users, uavs_perm):
    # the SINR is a function of the set of covering UAVs: reordering the UAVs must permute the
    # SINR columns exactly (otherwise exact ties turn into rounding noise)
    uavs, perm = uavs_perm
    users = np.array(users, dtype=float)
    uavs = np.array(uavs, dtype=float) * 100.0
    perm = list(perm)
    _, _, sinr, need = link(users, uavs)
    _, _, sinr_p, need_p = link(users, np.ascontiguousarray(uavs[perm]))
    assert np.array_equal(sinr[:, perm], sinr_p)
    assert np.array_equal(need[:, perm], need_p)
