"""The radio channels: Al-Hourani et al.'s four environments, TR 36.777's aerial models, their
sampled forms and log-normal shadowing.

The published formulas are checked at points computed by hand (a calculator; each step in a
comment), the properties with hypothesis, the whole step against the literal pure-Python
model of ``sb3_mun/testing/literal_model.py``, and the placement baselines against their
full-association reference under the new channels.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sb3_mun.config import AL_HOURANI_ENVS, CHANNELS, MUNConfig
from sb3_mun.core import MUNModel, PathLossChannel
from sb3_mun.core import channel as ch
from sb3_mun.core.channel import ChannelParams, link, link_loss_db
from sb3_mun.core.records import pack
from sb3_mun.testing import literal_model

ENVS = ("suburban", "urban", "dense_urban", "high_rise")
#: one scenario per channel, in its height range (the 3GPP models end at 300 m)
SCENARIOS = {
    "paper": dict(),
    "paper+shadowing": dict(shadowing_db=6.0, channel_seed=3),
    "suburban": dict(channel="al_hourani", channel_env="suburban"),
    "urban": dict(channel="al_hourani", channel_env="urban"),
    "dense_urban": dict(channel="al_hourani", channel_env="dense_urban"),
    "high_rise": dict(channel="al_hourani", channel_env="high_rise"),
    "high_rise sampled": dict(channel="al_hourani", channel_env="high_rise", channel_form="sampled", channel_seed=1),
    "dense_urban sampled+shadowing": dict(channel="al_hourani", channel_env="dense_urban", channel_form="sampled",
                                          shadowing_db=4.0),
    "uma_av": dict(channel="3gpp_uma_av", altitude_m=80.0),
    "umi_av sampled": dict(channel="3gpp_umi_av", altitude_m=120.0, channel_form="sampled"),
    "rma_av": dict(channel="3gpp_rma_av", altitude_m=30.0),
    "rma_av sampled": dict(channel="3gpp_rma_av", altitude_m=30.0, channel_form="sampled", channel_seed=9),
}


def cp_of(**kw) -> np.ndarray:
    return pack(ChannelParams.from_config(MUNConfig(**kw)))


def loss_at(horizontal_m, **kw) -> np.ndarray:
    """Loss (dB) of users at these horizontal distances (along x) from one UAV at the origin."""
    users = np.stack([np.asarray(horizontal_m, dtype=float), np.zeros(len(horizontal_m))], axis=1)
    return link_loss_db(users, np.zeros((1, 2)), cp_of(**kw))[:, 0]


# ----------------------------------------------------------------------------- configuration
def test_names_and_defaults():
    assert CHANNELS == ("paper", "al_hourani", "3gpp_uma_av", "3gpp_umi_av", "3gpp_rma_av")
    assert tuple(AL_HOURANI_ENVS) == ENVS
    # the published table (a, b, eta_LoS, eta_NLoS)
    assert AL_HOURANI_ENVS == {"suburban": (4.88, 0.43, 0.1, 21.0), "urban": (9.61, 0.16, 1.0, 20.0),
                               "dense_urban": (12.08, 0.11, 1.6, 23.0), "high_rise": (27.23, 0.08, 2.3, 34.0)}
    assert literal_model.AL_HOURANI == AL_HOURANI_ENVS
    cfg = MUNConfig()
    assert (cfg.channel, cfg.channel_env, cfg.channel_form, cfg.shadowing_db, cfg.channel_seed) == \
        ("paper", None, "expected", 0.0, 0)
    assert ChannelParams.from_config(cfg).channel_kind == ch.PAPER


@pytest.mark.parametrize("env", ENVS)
def test_al_hourani_config(env):
    cfg = MUNConfig(channel="al_hourani", channel_env=env)
    p = ChannelParams.from_config(cfg)
    assert p.channel_kind == ch.AL_HOURANI and not p.los_sampled
    assert (p.los_a, p.los_b, p.eta_los_db, p.eta_nlos_db) == AL_HOURANI_ENVS[env]


@pytest.mark.parametrize("kw, field, words", [
    (dict(channel="rayleigh"), "channel", "must be one of ('paper', 'al_hourani'"),
    (dict(channel="al_hourani"), "channel_env", "needs an environment, one of ('suburban', 'urban'"),
    (dict(channel="al_hourani", channel_env="downtown"), "channel_env", "one of ('suburban'"),
    (dict(channel="al_hourani", channel_env=["urban"]), "channel_env", "one of ('suburban'"),
    (dict(channel_env="urban"), "channel_env", "only channel='al_hourani' has environments"),
    (dict(channel="3gpp_uma_av", altitude_m=100.0, channel_env="urban"), "channel_env", "leave it None"),
    (dict(channel="al_hourani", channel_env="urban", channel_form="median"), "channel_form",
     "must be one of ('expected', 'sampled')"),
    (dict(channel_form="sampled"), "channel_form", "always line of sight"),
    (dict(shadowing_db=-1.0), "shadowing_db", "must be >= 0"),
    (dict(shadowing_db=float("nan")), "shadowing_db", "finite number"),
    (dict(shadowing_db="4"), "shadowing_db", "finite number"),
    (dict(channel_seed=-3), "channel_seed", "must be >= 0"),
    (dict(channel_seed=2**63), "channel_seed", "must be < 2**63"),
    (dict(channel_seed=1.0), "channel_seed", "must be an int"),
    # the paper's 350 m is above TR 36.777's 300 m
    (dict(channel="3gpp_uma_av"), "altitude_m", "covers UAV altitudes in (22.5, 300] m"),
    (dict(channel="3gpp_umi_av", altitude_m=20.0), "altitude_m", "(22.5, 300] m"),
    (dict(channel="3gpp_rma_av", altitude_m=10.0), "altitude_m", "(10, 300] m"),
    (dict(channel="3gpp_uma_av", altitude_m=300.0, aperture_deg=179.0), "aperture_deg", "4000 m horizontal range"),
    (dict(channel="3gpp_umi_av", altitude_m=100.0, channel_form="sampled", shadowing_db=2.0), "shadowing_db",
     "own shadow fading: leave it 0"),
])
def test_bad_channel_settings_raise_one_clear_error(kw, field, words):
    with pytest.raises(ValueError, match=f"^MUNConfig.{field}=") as err:
        MUNConfig(**kw)
    assert words in str(err.value)


def test_height_range_edges():
    for name, (low, high) in (("3gpp_uma_av", (22.5, 300.0)), ("3gpp_umi_av", (22.5, 300.0)),
                              ("3gpp_rma_av", (10.0, 300.0))):
        MUNConfig(channel=name, altitude_m=high)
        MUNConfig(channel=name, altitude_m=low + 0.01)
        for bad in (low, high + 0.01, 350.0):
            with pytest.raises(ValueError, match="MUNConfig.altitude_m="):
                MUNConfig(channel=name, altitude_m=bad)


def test_channel_fields_round_trip_and_old_configs_load(tmp_path):
    cfg = MUNConfig.preset("setting3", channel="al_hourani", channel_env="high_rise", channel_form="sampled",
                           shadowing_db=3.5, channel_seed=11)
    data = cfg.to_dict()
    assert {k: data[k] for k in ("channel", "channel_env", "channel_form", "shadowing_db", "channel_seed")} == \
        dict(channel="al_hourani", channel_env="high_rise", channel_form="sampled", shadowing_db=3.5, channel_seed=11)
    assert MUNConfig.from_yaml(cfg.to_yaml(tmp_path / "c.yaml")) == cfg
    # a config.yaml written before the channel fields existed: the paper's channel
    old = {k: v for k, v in MUNConfig().to_dict().items()
           if k not in ("channel", "channel_env", "channel_form", "shadowing_db", "channel_seed")}
    assert MUNConfig.from_dict(old) == MUNConfig()
    assert dataclasses.replace(cfg, channel="paper", channel_env=None, channel_form="expected").channel == "paper"


def test_chosen_with_mun_on_the_command_line():
    from sb3_mun.cli.train import parse_params
    from sb3_mun.experiment.manager import apply_mun_overrides

    over = parse_params(["channel=al_hourani", "channel_env=high_rise", "shadowing_db=2", "channel_form=sampled"],
                        "--mun")
    cfg = apply_mun_overrides(MUNConfig.preset("setting1"), over)
    assert (cfg.channel, cfg.channel_env, cfg.channel_form, cfg.shadowing_db) == ("al_hourani", "high_rise",
                                                                                 "sampled", 2)
    cfg = apply_mun_overrides(MUNConfig.preset("setting1"), parse_params(["channel=3gpp_umi_av", "altitude_m=300"],
                                                                         "--mun"))
    assert cfg.channel == "3gpp_umi_av"
    with pytest.raises(ValueError, match="MUNConfig.channel_env=None"):
        apply_mun_overrides(MUNConfig(), parse_params(["channel=al_hourani"], "--mun"))


def test_a_run_records_its_channel(tmp_path):
    from sb3_mun.experiment.run_files import check_resumed_scenario

    cfg = MUNConfig.preset("setting1", channel="al_hourani", channel_env="urban")
    import yaml

    (tmp_path / "config.yaml").write_text(yaml.safe_dump({"mun": cfg.to_dict()}))
    check_resumed_scenario(tmp_path, [cfg])
    with pytest.raises(ValueError, match="channel_env: run 'urban', now 'dense_urban'"):
        check_resumed_scenario(tmp_path, [dataclasses.replace(cfg, channel_env="dense_urban")])


def test_baseline_cache_keys():
    from sb3_mun.placements.cache import BaselineCache

    users = np.random.default_rng(0).uniform(0, 1000, (20, 2))
    paper = BaselineCache.key(users, MUNConfig())
    # the paper's key is made of the fields it always had: the committed placements still hit
    assert paper == BaselineCache.key(users, MUNConfig(channel_seed=0, shadowing_db=0.0))
    keys = {paper}
    for kw in SCENARIOS.values():
        if kw:
            keys.add(BaselineCache.key(users, MUNConfig(**kw)))
    assert len(keys) == len(SCENARIOS)


# ----------------------------------------------------------------------------- Al-Hourani
# P_LoS = 1 / (1 + a exp(-b (theta - a))), by hand:
#   urban 45 deg: 0.16 * (45 - 9.61) = 5.6624, exp(-5.6624) = 0.0034742, * 9.61 = 0.033387,
#     1 / 1.033387 = 0.967692
#   dense urban 60: 0.11 * 47.92 = 5.2712, exp = 0.0051374, * 12.08 = 0.062060 -> 0.941566
#   high-rise 90: 0.08 * 62.77 = 5.0216, exp = 0.0065940, * 27.23 = 0.179554 -> 0.847778
#   high-rise 60: 0.08 * 32.77 = 2.6216, exp = 0.0726865, * 27.23 = 1.979253 -> 0.335655
P_LOS_BY_HAND = [
    ("suburban", 30.0, 0.999901), ("suburban", 60.0, 1.000000), ("urban", 30.0, 0.730979),
    ("urban", 45.0, 0.967692), ("urban", 60.0, 0.996980), ("urban", 90.0, 0.999975),
    ("dense_urban", 30.0, 0.372770), ("dense_urban", 45.0, 0.755774), ("dense_urban", 60.0, 0.941566),
    ("dense_urban", 90.0, 0.997716), ("high_rise", 30.0, 0.043826), ("high_rise", 45.0, 0.132077),
    ("high_rise", 60.0, 0.335655), ("high_rise", 90.0, 0.847778),
]


@pytest.mark.parametrize("env, theta, expected", P_LOS_BY_HAND)
def test_al_hourani_p_los_hand_computed(env, theta, expected):
    a, b = AL_HOURANI_ENVS[env][:2]
    assert ch.al_hourani_p_los(theta, a, b) == pytest.approx(expected, abs=2e-6)


def test_elevation_angle():
    assert ch.elevation_deg(0.0, 350.0) == 90.0
    assert ch.elevation_deg(350.0, 350.0) == pytest.approx(45.0, abs=1e-12)
    # the coverage edge of Table I: r = 350 tan(30 deg) = 202.07 m, elevation 60 deg
    assert ch.elevation_deg(MUNConfig().coverage_radius_m, 350.0) == pytest.approx(60.0, abs=1e-12)


# mean loss = FSPL + eta_LoS P + eta_NLoS (1 - P) at 350 m, 2 GHz:
#   FSPL(350 m) = 20 log10 350 + 20 log10 2000 - 27.55 = 50.8814 + 66.0206 - 27.55 = 89.3520
#   FSPL(edge, d = 350 / cos 30 deg = 404.145 m) = 52.1308 + 66.0206 - 27.55 = 90.6013
#   excess at nadir (P at 90 deg) / edge (P at 60 deg):
#     suburban 0.1 / 0.1; urban 1.0 * 0.999975 + 20 * 0.000025 = 1.0005 / 1.0 * 0.996980 + 20 * 0.003020 = 1.0574
#     dense urban 1.6 * 0.997716 + 23 * 0.002284 = 1.6489 / 1.6 * 0.941566 + 23 * 0.058434 = 2.8505
#     high-rise 2.3 * 0.847778 + 34 * 0.152222 = 7.1254 / 2.3 * 0.335655 + 34 * 0.664345 = 23.3597
MEAN_LOSS_BY_HAND = {"suburban": (89.4520, 90.7013), "urban": (90.3524, 91.6587),
                     "dense_urban": (91.0008, 93.4518), "high_rise": (96.4774, 113.9611)}


@pytest.mark.parametrize("env", ENVS)
def test_al_hourani_mean_loss_hand_computed(env):
    cfg = MUNConfig(channel="al_hourani", channel_env=env)
    nadir, edge = loss_at([0.0, cfg.coverage_radius_m], channel="al_hourani", channel_env=env)
    assert nadir == pytest.approx(MEAN_LOSS_BY_HAND[env][0], abs=1e-3)
    assert edge == pytest.approx(MEAN_LOSS_BY_HAND[env][1], abs=1e-3)
    # the literal model, written apart, agrees to rounding
    assert literal_model.literal_path_loss_db(cfg, (cfg.coverage_radius_m, 0.0), (0.0, 0.0)) == \
        pytest.approx(edge, abs=1e-9)


def test_excess_over_the_paper_between_nadir_and_edge():
    """The excess loss over free space from nadir to the coverage edge: 0.1, 1.0-1.1, 1.6-2.9
    and 7.1-23.4 dB against the paper's constant 1 dB."""
    r = MUNConfig().coverage_radius_m
    fspl = loss_at([0.0, r], eta_db=0.0)
    assert loss_at([0.0, r]) - fspl == pytest.approx([1.0, 1.0], abs=1e-9)
    spans = {env: loss_at([0.0, r], channel="al_hourani", channel_env=env) - fspl for env in ENVS}
    assert spans["suburban"] == pytest.approx([0.1, 0.1], abs=1e-3)
    assert spans["urban"] == pytest.approx([1.0005, 1.0574], abs=1e-3)
    assert spans["dense_urban"] == pytest.approx([1.6489, 2.8505], abs=1e-3)
    assert spans["high_rise"] == pytest.approx([7.1254, 23.3597], abs=1e-3)


# ----------------------------------------------------------------------------- TR 36.777
# Table B-1 / B-2 by hand, f_c = 2 GHz: 20 log10 2 = 6.0206, 20 log10(40 pi 2 / 3) = 38.4624
# UMa-AV, h = 50 m, d_2D = 100 m: log10 50 = 1.69897
#   d1 = max(460 * 1.69897 - 700, 18) = 81.526, p1 = 4300 * 1.69897 - 3800 = 3505.57
#   P = 0.81526 + exp(-100 / 3505.57) * 0.18474 = 0.81526 + 0.971878 * 0.18474 = 0.994805
#   d_3D = sqrt(100^2 + 50^2) = 111.803, log10 = 2.048443
#   LoS = 28 + 22 * 2.048443 + 6.0206 = 79.0866
#   NLoS = -17.5 + (46 - 7 * 1.69897) * 2.048443 + 38.4624 = -17.5 + 34.10721 * 2.048443 + 38.4624 = 90.8295
#   sigma_LoS = 4.64 exp(-0.33) = 3.33581, sigma_NLoS = 6
# UMi-AV, h = 100 m, d_2D = 300 m:
#   d1 = max(294.05 * 2 - 432.94, 18) = 155.16, p1 = 233.98 * 2 - 0.95 = 467.01
#   P = 155.16 / 300 + exp(-300 / 467.01) * (1 - 0.5172) = 0.5172 + 0.526025 * 0.4828 = 0.771170
#   d_3D = sqrt(300^2 + 100^2) = 316.228, log10 = 2.5
#   LoS = max(20 * 2.5 + 38.4624, 30.9 + (22.25 - 0.5 * 2) * 2.5 + 6.0206) = max(88.4624, 90.0456) = 90.0456
#   NLoS = max(90.0456, 32.4 + (43.2 - 7.6 * 2) * 2.5 + 6.0206) = 108.4206
#   sigma_LoS = max(5 exp(-1), 2) = max(1.8394, 2) = 2, sigma_NLoS = 8
# RMa-AV, h = 30 m, d_2D = 500 m: log10 30 = 1.477121
#   d1 = max(1350.8 * 1.477121 - 1602, 18) = 393.295, p1 = max(15021 * 1.477121 - 16053, 1000) = 6134.84
#   P = 0.78659 + exp(-500 / 6134.84) * 0.21341 = 0.78659 + 0.921726 * 0.21341 = 0.983297
#   d_3D = sqrt(500^2 + 30^2) = 500.899, log10 = 2.699750
#   LoS = max(23.9 - 1.8 * 1.477121, 20) * 2.699750 + 38.4624 = 21.24118 * 2.69975 + 38.4624 = 95.8083
#   NLoS = max(95.8083, -12 + (35 - 5.3 * 1.477121) * 2.69975 + 38.4624) = max(95.8083, 99.8180) = 99.8180
#   sigma_LoS = 4.2 exp(-0.138) = 3.65861, sigma_NLoS = 6
TR36777_BY_HAND = [
    # channel, kind, h, d_2D, P_LoS, LoS dB, NLoS dB, sigma LoS, sigma NLoS
    ("3gpp_uma_av", ch.UMA_AV, 50.0, 100.0, 0.994805, 79.0866, 90.8295, 3.33581, 6.0),
    ("3gpp_umi_av", ch.UMI_AV, 100.0, 300.0, 0.771170, 90.0456, 108.4206, 2.0, 8.0),
    ("3gpp_rma_av", ch.RMA_AV, 30.0, 500.0, 0.983297, 95.8083, 99.8180, 3.65861, 6.0),
]


@pytest.mark.parametrize("name, kind, h, d, p, los, nlos, s_los, s_nlos", TR36777_BY_HAND)
def test_tr36777_hand_computed(name, kind, h, d, p, los, nlos, s_los, s_nlos):
    d3 = math.hypot(d, h)
    assert ch.tr36777_p_los(kind, d, h) == pytest.approx(p, abs=2e-6)
    assert ch.tr36777_loss_db(kind, True, d3, h, 2000.0) == pytest.approx(los, abs=2e-4)
    assert ch.tr36777_loss_db(kind, False, d3, h, 2000.0) == pytest.approx(nlos, abs=2e-4)
    assert ch.tr36777_shadow_std_db(kind, True, h) == pytest.approx(s_los, abs=1e-5)
    assert ch.tr36777_shadow_std_db(kind, False, h) == s_nlos
    # the expected form is the P-weighted mean in dB
    expected = p * los + (1 - p) * nlos
    assert loss_at([d], channel=name, altitude_m=h)[0] == pytest.approx(expected, abs=3e-4)


def test_tr36777_los_probability_regimes():
    # within d1 a link is LoS; UMa-AV above 100 m and RMa-AV above 40 m are always LoS
    assert ch.tr36777_p_los(ch.UMA_AV, 81.0, 50.0) == 1.0
    assert ch.tr36777_p_los(ch.UMA_AV, 5000.0, 100.01) == 1.0
    assert ch.tr36777_p_los(ch.RMA_AV, 9000.0, 40.01) == 1.0
    assert ch.tr36777_p_los(ch.UMI_AV, 18.0, 30.0) == 1.0   # d1 = max(294.05 log10 30 - 432.94, 18) = 18
    assert ch.tr36777_p_los(ch.UMI_AV, 1000.0, 300.0) < 1.0  # UMi-AV reaches 300 m with NLoS links
    # so UMa-AV's expected loss above 100 m is its LoS row exactly (its NLoS row ends at 100 m)
    d3 = math.hypot(150.0, 200.0)
    assert loss_at([150.0], channel="3gpp_uma_av", altitude_m=200.0)[0] == \
        pytest.approx(ch.tr36777_loss_db(ch.UMA_AV, True, d3, 200.0, 2000.0), abs=1e-12)
    # UMi-AV's LoS row is floored by free space: 20 log10(40 pi d f_c / 3)
    assert ch.tr36777_loss_db(ch.UMI_AV, True, 10.0, 300.0, 2000.0) == \
        pytest.approx(20 * math.log10(40 * math.pi * 10.0 * 2.0 / 3.0), abs=1e-9)


# ----------------------------------------------------------------------------- properties
EXPECTED_FORMS = [dict(), dict(channel="al_hourani", channel_env="suburban"),
                  dict(channel="al_hourani", channel_env="urban"), dict(channel="al_hourani", channel_env="dense_urban"),
                  dict(channel="al_hourani", channel_env="high_rise"), dict(channel="3gpp_uma_av"),
                  dict(channel="3gpp_umi_av"), dict(channel="3gpp_rma_av")]
ALTITUDE_RANGE = {None: (10.0, 500.0), "3gpp_uma_av": (22.6, 300.0), "3gpp_umi_av": (22.6, 300.0),
                  "3gpp_rma_av": (10.1, 300.0)}


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(range(len(EXPECTED_FORMS))), st.floats(0.0, 1.0), st.floats(0.0, 1500.0),
       st.floats(0.0, 1500.0))
def test_loss_grows_with_distance(which, altitude_frac, d_a, d_b):
    kw = dict(EXPECTED_FORMS[which])
    low, high = ALTITUDE_RANGE.get(kw.get("channel"), ALTITUDE_RANGE[None])
    kw["altitude_m"] = low + altitude_frac * (high - low)
    near, far = sorted((d_a, d_b))
    a, b = loss_at([near, far], **kw)
    assert a <= b + 1e-9


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(ENVS), st.floats(0.0, 90.0), st.floats(0.0, 90.0))
def test_al_hourani_p_los_grows_with_elevation(env, t_a, t_b):
    a, b = AL_HOURANI_ENVS[env][:2]
    low, high = sorted((t_a, t_b))
    assert 0.0 < ch.al_hourani_p_los(low, a, b) <= ch.al_hourani_p_los(high, a, b) <= 1.0


@settings(max_examples=60, deadline=None)
@given(st.sampled_from([ch.UMA_AV, ch.UMI_AV, ch.RMA_AV]), st.floats(22.6, 300.0), st.floats(0.0, 4000.0),
       st.floats(0.0, 4000.0))
def test_tr36777_p_los_grows_with_elevation(kind, h, d_a, d_b):
    # at a fixed altitude the elevation falls as the horizontal distance grows
    near, far = sorted((d_a, d_b))
    assert 0.0 < ch.tr36777_p_los(kind, far, h) <= ch.tr36777_p_los(kind, near, h) <= 1.0


def ring(n: int, radius: float, centre=(500.0, 500.0)) -> np.ndarray:
    """``n`` distinct users at one horizontal distance from ``centre`` (independent draws)."""
    angle = np.arange(n) * (2 * np.pi / n)
    return np.stack([centre[0] + radius * np.cos(angle), centre[1] + radius * np.sin(angle)], axis=1)


@pytest.mark.parametrize("kw", [
    dict(channel="al_hourani", channel_env="dense_urban"), dict(channel="al_hourani", channel_env="high_rise"),
    dict(channel="al_hourani", channel_env="urban", altitude_m=120.0),
    dict(channel="3gpp_uma_av", altitude_m=60.0), dict(channel="3gpp_umi_av", altitude_m=100.0),
    dict(channel="3gpp_rma_av", altitude_m=25.0),
], ids=lambda kw: f"{kw['channel']}-{kw.get('channel_env', kw.get('altitude_m'))}")
@pytest.mark.parametrize("radius", [0.0, 120.0, 200.0])
def test_expected_form_is_the_mean_of_the_sampled(kw, radius):
    """Over many links of one geometry the sampled loss (dB) averages to the expected loss."""
    n = 20_000
    # distinct users (a link's draws are those of its millimetre positions); at nadir within 1 m
    users = ring(n, radius) if radius > 0 else 500.0 + np.random.default_rng(0).uniform(-1.0, 1.0, (n, 2))
    uav = np.array([[500.0, 500.0]])
    expected = link_loss_db(users, uav, cp_of(**kw))[:, 0]
    sampled = link_loss_db(users, uav, cp_of(**kw, channel_form="sampled", channel_seed=5))[:, 0]
    diff = sampled - expected
    assert diff.mean() == pytest.approx(0.0, abs=5 * diff.std() / math.sqrt(n) + 1e-9)


@pytest.mark.parametrize("env", ["dense_urban", "high_rise"])
def test_sampled_links_are_los_with_their_probability(env):
    n, r = 20_000, 150.0
    cp = cp_of(channel="al_hourani", channel_env=env, channel_form="sampled")
    loss = link_loss_db(ring(n, r), np.array([[500.0, 500.0]]), cp)[:, 0]
    fspl = loss_at([r], eta_db=0.0)[0]
    eta_los, eta_nlos = AL_HOURANI_ENVS[env][2:]
    excess = loss - fspl
    is_los = np.isclose(excess, eta_los, atol=1e-9)
    assert np.all(is_los | np.isclose(excess, eta_nlos, atol=1e-9))
    p = ch.al_hourani_p_los(ch.elevation_deg(r, 350.0), *AL_HOURANI_ENVS[env][:2])
    assert is_los.mean() == pytest.approx(p, abs=5 * math.sqrt(p * (1 - p) / n))


@pytest.mark.parametrize("sigma", [2.0, 8.0])
@pytest.mark.parametrize("base", [dict(), dict(channel="al_hourani", channel_env="urban"),
                                  dict(channel="3gpp_uma_av", altitude_m=120.0)])
def test_shadowing_is_log_normal_with_its_sigma(sigma, base):
    n = 20_000
    users = ring(n, 180.0)
    uav = np.array([[500.0, 500.0]])
    plain = link_loss_db(users, uav, cp_of(**base))[:, 0]
    shadow = link_loss_db(users, uav, cp_of(**base, shadowing_db=sigma, channel_seed=7))[:, 0] - plain
    assert shadow.mean() == pytest.approx(0.0, abs=5 * sigma / math.sqrt(n))
    assert shadow.std() == pytest.approx(sigma, rel=0.03)
    # normal in dB: 68.3 % within one sigma, 95.4 % within two
    assert np.mean(np.abs(shadow) <= sigma) == pytest.approx(0.6827, abs=0.015)
    assert np.mean(np.abs(shadow) <= 2 * sigma) == pytest.approx(0.9545, abs=0.008)


def test_tr36777_sampled_form_draws_its_own_shadow_fading():
    n, h = 20_000, 60.0
    users, uav = ring(n, 100.0), np.array([[500.0, 500.0]])
    loss = link_loss_db(users, uav, cp_of(channel="3gpp_uma_av", altitude_m=h, channel_form="sampled"))[:, 0]
    d3 = math.hypot(100.0, h)
    los_row = ch.tr36777_loss_db(ch.UMA_AV, True, d3, h, 2000.0)
    nlos_row = ch.tr36777_loss_db(ch.UMA_AV, False, d3, h, 2000.0)
    p = ch.tr36777_p_los(ch.UMA_AV, 100.0, h)
    # the mixture of N(LoS, sigma_LoS) and N(NLoS, 6): its mean and variance
    s_los = ch.tr36777_shadow_std_db(ch.UMA_AV, True, h)
    mean = p * los_row + (1 - p) * nlos_row
    var = p * (s_los ** 2 + los_row ** 2) + (1 - p) * (36.0 + nlos_row ** 2) - mean ** 2
    assert loss.mean() == pytest.approx(mean, abs=5 * math.sqrt(var / n))
    assert loss.var() == pytest.approx(var, rel=0.05)


# ----------------------------------------------------------------------------- the random draws
def test_draws_are_a_function_of_the_seed_and_the_link():
    kw = dict(channel="al_hourani", channel_env="high_rise", channel_form="sampled", shadowing_db=5.0)
    rng = np.random.default_rng(1)
    users = rng.uniform(0, 1000, (200, 2))
    uavs = np.array([[300.0, 300.0], [600.0, 500.0], [200.0, 800.0], [300.0, 300.0]])
    loss = link_loss_db(users, uavs, cp_of(**kw, channel_seed=4))
    # the same seed: the same draws; another seed: others
    assert np.array_equal(loss, link_loss_db(users, uavs, cp_of(**kw, channel_seed=4)))
    assert not np.any(loss == link_loss_db(users, uavs, cp_of(**kw, channel_seed=5)))
    # two UAVs at one intersection see the same links; the UAVs' order and the users' subset
    # change nothing (what the baselines' component-local scoring relies on)
    assert np.array_equal(loss[:, 0], loss[:, 3])
    order = [2, 0, 1]
    assert np.array_equal(link_loss_db(users, uavs[order], cp_of(**kw, channel_seed=4)), loss[:, order])
    sub = [7, 3, 150, 42]
    assert np.array_equal(link_loss_db(users[sub], uavs, cp_of(**kw, channel_seed=4)), loss[sub])
    # a UAV that moves away and back gets its links' draws back
    moved = uavs.copy()
    moved[1] = [700.0, 500.0]
    away = link_loss_db(users, moved, cp_of(**kw, channel_seed=4))
    assert np.array_equal(away[:, [0, 2]], loss[:, [0, 2]]) and not np.any(away[:, 1] == loss[:, 1])
    # the hash of the literal model is the same function
    cfg = MUNConfig(**kw, channel_seed=4)
    for u in (0, 1, 199):
        for i in range(4):
            assert literal_model.literal_path_loss_db(cfg, tuple(users[u]), tuple(uavs[i])) == \
                pytest.approx(loss[u, i], abs=1e-9)


def test_link_gain_is_the_loss():
    rng = np.random.default_rng(2)
    uavs = np.array([[300.0, 300.0], [600.0, 500.0], [320.0, 330.0]])
    for name, kw in SCENARIOS.items():
        r = MUNConfig(**kw).coverage_radius_m
        users = uavs[rng.integers(0, 3, 300)] + rng.uniform(-2 * r, 2 * r, (300, 2))  # near the UAVs
        cp = cp_of(**kw)
        covers, gain, sinr, need = link(users, uavs, cp)
        # coverage is the cone's, whatever the channel
        d = np.hypot(users[:, None, 0] - uavs[None, :, 0], users[:, None, 1] - uavs[None, :, 1])
        assert np.array_equal(covers, d <= r) and covers.sum() >= 50, name
        # the gain of a covered pair is its loss; the paper's channel gives every pair's, the
        # others 0 outside the cone (such a pair neither serves nor interferes)
        loss_gain = 10 ** (-link_loss_db(users, uavs, cp) / 10)
        np.testing.assert_allclose(gain[covers], loss_gain[covers], rtol=1e-12, err_msg=name)
        if name == "paper":
            np.testing.assert_allclose(gain, loss_gain, rtol=1e-12)
        else:
            assert np.all(gain[~covers] == 0.0), name


def test_the_paper_channel_is_the_hoisted_arithmetic_bit_for_bit():
    """Under the paper's channel the gain is ``gain_at_1m / (d^2 + H^2)`` exactly as before the
    channels were added (every committed result was computed with it)."""
    cfg = MUNConfig()
    rng = np.random.default_rng(3)
    users = rng.uniform(0, 1000, (50, 2))
    uavs = np.array([[300.0, 300.0], [600.0, 500.0]])
    _, gain, _, _ = link(users, uavs, cp_of())
    gain_at_1m = 10.0 ** (-(20.0 * math.log10(cfg.carrier_mhz) - 27.55 + cfg.eta_db) / 10.0)
    for u in range(50):
        for i in range(2):
            dx, dy = users[u, 0] - uavs[i, 0], users[u, 1] - uavs[i, 1]
            assert gain[u, i] == gain_at_1m / ((dx * dx + dy * dy) + cfg.altitude_m * cfg.altitude_m)


# ----------------------------------------------------------------------------- the whole step
class _Unfused(PathLossChannel):
    """The same channel as a component of its own: the model calls the components one by one."""


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_the_fused_step_equals_the_components_and_the_literal_model(name):
    cfg = MUNConfig.preset("setting1", **SCENARIOS[name])
    fused, parts = MUNModel(cfg), MUNModel(cfg, channel=_Unfused())
    assert fused.fused and not parts.fused
    from sb3_mun.uds import make_pool

    users = make_pool(cfg, 1, seed=0, split="train")[0]
    rng = np.random.default_rng(4)
    maps = fused.maps(users)
    for _ in range(6):
        pos = rng.integers(0, cfg.grid_m, (cfg.n_uavs, 2))
        a, b = fused.evaluate(users, pos, maps=maps), parts.evaluate(users, pos, maps=maps)
        for field in a._fields:
            assert np.array_equal(np.asarray(getattr(a, field)), np.asarray(getattr(b, field))), (name, field)
        serving, rbs = literal_model.literal_associate(users.tolist(), (pos * cfg.cell_m).astype(float).tolist(), cfg)
        assert a.serving.tolist() == serving and a.rbs.tolist() == rbs, name


@pytest.mark.parametrize("name", ["high_rise", "dense_urban sampled+shadowing", "rma_av sampled"])
def test_the_env_follows_the_channel(name):
    """An episode of the env equals the literal env under the channel (random RB model too)."""
    from gymnasium.utils import seeding

    from sb3_mun.envs import MUNParallelEnv
    from sb3_mun.testing.literal_model import LiteralMUN
    from sb3_mun.uds import make_pool

    for rb_model in ("full_load", "random"):
        cfg = MUNConfig.preset("setting1", rb_model=rb_model, **SCENARIOS[name])
        users = make_pool(cfg, 1, seed=1, split="train")[0]
        start = np.array([[1, 1], [5, 5], [9, 2]])
        env = MUNParallelEnv(cfg)
        env.reset(seed=3, options={"users": users, "uav_positions": start})
        ref = LiteralMUN(cfg, rb_seed_rng=seeding.np_random(3)[0])
        ref.reset(users, start, env.density)
        acts = np.random.default_rng(5).integers(0, 5, (cfg.episode_steps, cfg.n_uavs))
        for row in acts:
            a = {agent: int(x) for agent, x in zip(env.possible_agents, row)}
            _, r1, _, _, i1 = env.step(a)
            _, r2, _, _, i2 = ref.step(a)
            assert np.array_equal(env._serving, np.array(ref.serving)), (name, rb_model)
            for agent in env.possible_agents:
                assert r1[agent] == pytest.approx(r2[agent], rel=1e-9)


def test_channels_change_who_is_served():
    """The same placements serve differently under the channels (interference from the other
    covering UAVs falls faster than the serving signal under the urban ones)."""
    from sb3_mun.core.association import served_count
    from sb3_mun.core.geometry import grid_to_xy
    from sb3_mun.uds import make_pool

    base = MUNConfig.preset("setting3")
    uds = make_pool(base, 20, seed=0, split="test")
    rng = np.random.default_rng(0)
    # the UAVs of each placement within one intersection of a centre: overlaps, interference
    placements = [np.clip(rng.integers(1, base.grid_m - 2, 2) + rng.integers(-1, 2, (base.n_uavs, 2)), 0,
                          base.grid_m - 1) for _ in uds]
    served = {}
    for env in (None, "dense_urban", "high_rise"):
        cfg = base if env is None else dataclasses.replace(base, channel="al_hourani", channel_env=env)
        served[env] = sum(served_count(u, grid_to_xy(p, cfg), cfg) for u, p in zip(uds, placements))
    assert served[None] < served["dense_urban"] < served["high_rise"]


# ----------------------------------------------------------------------------- baselines and teacher
def _users(cfg, seed, n):
    rng = np.random.default_rng(seed)
    hot = np.clip(rng.normal(rng.uniform(0, cfg.side_m, 2), 60.0, (n // 2, 2)), 0, cfg.side_m)
    return np.concatenate([hot, rng.uniform(0, cfg.side_m, (n - n // 2, 2))])


@pytest.mark.parametrize("name", ["high_rise", "dense_urban sampled+shadowing", "uma_av", "rma_av sampled"])
def test_baselines_equal_the_full_association_reference(name, monkeypatch):
    from sb3_mun.placements.baselines import search
    from sb3_mun.placements.baselines import (
        best_known_search,
        greedy_positions,
        kmeans_positions,
        placement_served,
    )
    from sb3_mun.placements.full_search import reference_best_known_search, reference_greedy_positions

    monkeypatch.setattr(search, "LOCAL_CLIMB_MIN_PAIRS", 0)  # component-local rounds everywhere
    for grid_cells, n_uavs, n_rb, seed in ((5, 3, 3, 0), (10, 4, 5, 1)):
        cfg = MUNConfig(grid_cells=grid_cells, n_uavs=n_uavs, n_rb=n_rb, **SCENARIOS[name])
        users = _users(cfg, seed, 70)
        greedy = greedy_positions(users, cfg)
        assert np.array_equal(greedy, reference_greedy_positions(users, cfg)), name
        new = best_known_search(users, cfg, budget_s=math.inf, method="local", max_restarts=3, seed=seed)
        ref = reference_best_known_search(users, cfg, budget_s=math.inf, method="local", max_restarts=3, seed=seed)
        assert np.array_equal(new.positions, ref["positions"]) and new.served == ref["served"], name
        # a placement scores what the env's step serves there
        model = MUNModel(cfg)
        for pos in (greedy, new.positions, kmeans_positions(users, cfg)):
            assert placement_served(users, pos, cfg) == model.evaluate(users, pos).served_total


def test_the_teacher_and_best_known_read_the_channel():
    from sb3_mun.placements.baselines import placement_served
    from sb3_mun.placements.teacher import teacher_search

    cfg = MUNConfig(grid_cells=5, n_uavs=3, n_rb=4)
    users = _users(cfg, 3, 60)
    paper = teacher_search(users, cfg, max_restarts=2)
    high_rise = dataclasses.replace(cfg, channel="al_hourani", channel_env="high_rise")
    other = teacher_search(users, high_rise, max_restarts=2)
    assert other.served == placement_served(users, other.positions, high_rise)
    assert paper.served == placement_served(users, paper.positions, cfg)
    # each is at least as good as the other's placement under its own channel (exhaustive here)
    assert other.served >= placement_served(users, paper.positions, high_rise)
    assert paper.served >= placement_served(users, other.positions, cfg)
