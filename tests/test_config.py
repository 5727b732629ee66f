"""MUNConfig: Table I defaults, presets, YAML round trip and validation."""

from __future__ import annotations

import dataclasses
import math

import pytest

from sb3_mun.config import MUNConfig

# the paper's Table I (simulation parameters)
TABLE_I = dict(
    grid_cells=10, cell_m=100.0, n_uavs=3, altitude_m=350.0, aperture_deg=60.0,
    carrier_mhz=2000.0, eta_db=1.0, tx_psd_dbm_hz=-49.5, noise_psd_dbm_hz=-174.0,
    rb_bandwidth_hz=180e3, n_rb=20, r_min_bps=250e3, hotspot_sizes=(15, 35, 40),
    n_scattered=10, episode_steps=30, alpha1=1.0, alpha2=0.5, alpha3=1.0, d_p=3.0,
)


def test_defaults_are_table_one():
    cfg = MUNConfig()
    for name, value in TABLE_I.items():
        assert getattr(cfg, name) == value, name
    assert cfg.rb_model == "full_load"
    assert cfg.reward_mode == "heatmap"


def test_derived_quantities():
    cfg = MUNConfig()
    # r = H tan(theta / 2) = 350 tan(30 deg) = 350 / sqrt(3)
    assert cfg.coverage_radius_m == pytest.approx(350.0 / math.sqrt(3.0), rel=1e-12)
    assert cfg.coverage_radius_m == pytest.approx(202.0726, abs=1e-4)
    assert cfg.side_m == 1000.0
    assert cfg.grid_m == 11
    assert cfg.n_users == 100


def test_coverage_radius_follows_altitude_and_aperture():
    cfg = MUNConfig(altitude_m=100.0, aperture_deg=90.0)
    assert cfg.coverage_radius_m == pytest.approx(100.0, rel=1e-12)  # tan(45 deg) = 1


@pytest.mark.parametrize("name, n_uavs, sizes, scattered", [
    ("setting1", 3, (15, 35, 40), 10),
    ("setting2", 3, (20, 20, 25, 25), 10),
    ("setting3", 5, (25, 20, 30, 25), 0),
])
def test_presets(name, n_uavs, sizes, scattered):
    cfg = MUNConfig.preset(name)
    assert cfg.n_uavs == n_uavs
    assert cfg.hotspot_sizes == sizes
    assert cfg.n_scattered == scattered
    assert cfg.n_users == 100
    # the radio and area are Table I in every setting
    for field in ("altitude_m", "aperture_deg", "n_rb", "r_min_bps", "grid_cells", "cell_m"):
        assert getattr(cfg, field) == TABLE_I[field]


def test_setting1_is_the_default():
    assert MUNConfig.preset("setting1") == MUNConfig()


def test_setting2_hotspots_more_separated_than_setting1():
    assert (MUNConfig.preset("setting2").hotspot_min_sep_m
            > MUNConfig.preset("setting1").hotspot_min_sep_m)


def test_preset_overrides():
    cfg = MUNConfig.preset("setting3", n_rb=7, rb_model="random")
    assert cfg.n_uavs == 5 and cfg.n_rb == 7 and cfg.rb_model == "random"


def test_unknown_preset_raises():
    with pytest.raises(ValueError, match="nonexistent"):
        MUNConfig.preset("nonexistent")


@pytest.mark.parametrize("cfg", [MUNConfig(), MUNConfig.preset("setting2"),
                                 MUNConfig.preset("setting3", rb_model="random",
                                                  reward_mode="non_hm", heatmap_n=51)])
def test_yaml_round_trip_string(cfg):
    text = cfg.to_yaml()
    assert isinstance(text, str)
    back = MUNConfig.from_yaml(text)
    assert back == cfg
    assert isinstance(back.hotspot_sizes, tuple)


def test_yaml_round_trip_file(tmp_path):
    cfg = MUNConfig.preset("setting2", n_uavs=4, alpha2=0.25)
    path = tmp_path / "sub" / "cfg.yaml"
    text = cfg.to_yaml(path)
    assert path.is_file()
    assert path.read_text() == text
    assert MUNConfig.from_yaml(path) == cfg  # a Path
    assert MUNConfig.from_yaml(str(path)) == cfg  # a str path


def test_yaml_partial_uses_defaults():
    cfg = MUNConfig.from_yaml("n_uavs: 4\nhotspot_sizes: [50, 40]\n")
    assert cfg.n_uavs == 4
    assert cfg.hotspot_sizes == (50, 40)
    assert cfg.n_rb == 20


def test_yaml_unknown_key_raises():
    with pytest.raises(ValueError, match="bogus_key"):
        MUNConfig.from_yaml("n_uavs: 3\nbogus_key: 1\n")


def test_yaml_bad_value_raises():
    with pytest.raises(ValueError, match=r"n_uavs.*0"):
        MUNConfig.from_yaml("n_uavs: 0\n")


def _assert_names(excinfo, field, value):
    msg = str(excinfo.value)
    assert field in msg, msg
    assert value in msg, msg


@pytest.mark.parametrize("kwargs, field, value", [
    (dict(n_uavs=0), "n_uavs", "0"),
    (dict(n_uavs=-2), "n_uavs", "-2"),
    (dict(hotspot_sizes=(15, -5, 40)), "hotspot_sizes", "-5"),
    (dict(aperture_deg=0.0), "aperture_deg", "0"),
    (dict(aperture_deg=180.0), "aperture_deg", "180"),
    (dict(aperture_deg=-10.0), "aperture_deg", "-10"),
    (dict(heatmap_n=100), "heatmap_n", "100"),  # 99 is not a multiple of grid_cells=10
    (dict(rb_model="partial"), "rb_model", "partial"),
    (dict(reward_mode="fancy"), "reward_mode", "fancy"),
    (dict(n_rb=0), "n_rb", "0"),
    (dict(altitude_m=-1.0), "altitude_m", "-1"),
    (dict(episode_steps=0), "episode_steps", "0"),
    (dict(n_scattered=-1), "n_scattered", "-1"),
    (dict(ud_family="moon"), "ud_family", "moon"),
    (dict(n_uavs=2.5), "n_uavs", "2.5"),
])
def test_bad_values_raise_naming_field_and_value(kwargs, field, value):
    with pytest.raises(ValueError) as excinfo:
        MUNConfig(**kwargs)
    _assert_names(excinfo, field, value)


def test_heatmap_n_compatible_with_other_grid():
    # 100 - 1 = 99 = 9 * 11: fine for 11 cells, not for 10
    assert MUNConfig(grid_cells=11, heatmap_n=100).heatmap_n == 100
    with pytest.raises(ValueError, match="heatmap_n"):
        MUNConfig(grid_cells=11, heatmap_n=101)


def test_replace_validates():
    cfg = MUNConfig()
    with pytest.raises(ValueError) as excinfo:
        dataclasses.replace(cfg, n_uavs=0)
    _assert_names(excinfo, "n_uavs", "0")
    with pytest.raises(ValueError) as excinfo:
        dataclasses.replace(cfg, heatmap_n=100)
    _assert_names(excinfo, "heatmap_n", "100")
    assert dataclasses.replace(cfg, n_uavs=5).n_uavs == 5


def test_frozen():
    cfg = MUNConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.n_uavs = 4  # type: ignore[misc]
    assert cfg.n_uavs == 3


def test_hashable_and_equal():
    assert MUNConfig() == MUNConfig()
    assert hash(MUNConfig()) == hash(MUNConfig())
    assert MUNConfig() != MUNConfig(n_uavs=4)


def test_from_yaml_missing_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        MUNConfig.from_yaml(str(tmp_path / "missing.yaml"))
    with pytest.raises(FileNotFoundError, match="does not exist"):
        MUNConfig.from_yaml(tmp_path / "missing.yaml")
