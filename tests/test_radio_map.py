"""The ray-traced radio-map channel: the table reader against free space and against the file's
own numbers, its errors, users in streets, and (with Sionna RT installed) the table maker
against the reader.

``tests/data/flat_los_*m.npz`` are tables of an empty scene, line of sight only, made by
Sionna RT (``make_table("flat", ...)``), over a 200 m square.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from sb3_mun.config import MUNConfig
from sb3_mun.core import MUNModel
from sb3_mun.core.channel import ChannelParams, link, link_loss_db, map_gains
from sb3_mun.core.radio_map import available_tables, free_space_loss_db, load, resolve
from sb3_mun.core.records import pack
from sb3_mun.uds import benchmark_pool, make_pool
from sb3_mun.uds.registry import BENCHMARK_FAMILIES
from sb3_mun.uds.streets import to_streets

DATA = Path(__file__).resolve().parent / "data"
FLAT = {alt: DATA / f"flat_los_{alt}m.npz" for alt in (120, 350)}
HAS_SIONNA = importlib.util.find_spec("sionna") is not None


def flat_cfg(alt: int = 120, **kw) -> MUNConfig:
    base = dict(grid_cells=2, altitude_m=float(alt), channel="radio_map", radio_map=str(FLAT[alt]),
                hotspot_sizes=(5,), n_scattered=0, hotspot_margin_m=50.0)
    return MUNConfig(**{**base, **kw})


def city_cfg(name: str, **kw) -> MUNConfig:
    scene, alt = name.rsplit("_", 1)
    meta = load(resolve(scene, float(alt[:-1]))).meta
    return MUNConfig(grid_cells=meta["grid_cells"], altitude_m=meta["altitude_m"], channel="radio_map",
                     radio_map=scene, **kw)


# ----------------------------------------------------------------------------- free space
@pytest.mark.parametrize("alt", [120, 350])
def test_flat_los_table_is_free_space_within_0_2_db(alt):
    """An empty scene, line of sight only: every cell of every window within 0.2 dB of
    ``20 log10(4 pi d f / c)`` at the 3-D distance from the UAV to the cell's centre."""
    table = load(FLAT[alt])
    m = table.meta
    assert m["solver"]["los_only"] and m["scene"] == "flat"
    checked = 0
    for k in range(table.gain.shape[0]):
        cx, cy = table.cell_centres(k)
        ix, iy = divmod(k, m["grid_cells"] + 1)
        inside = (cx > 0) & (cx < table.side_m) & (cy > 0) & (cy < table.side_m)
        d = np.sqrt((cx - ix * 100.0) ** 2 + (cy - iy * 100.0) ** 2 + (alt - 1.5) ** 2)
        fspl = free_space_loss_db(d, 2000.0)
        loss = -10.0 * np.log10(table.gain[k][inside])
        assert np.all(np.abs(loss - fspl[inside]) <= 0.2)
        assert table.los[k][inside].all()
        checked += int(inside.sum())
    assert checked > 700


def test_free_space_by_hand():
    # 2 GHz, 100 m: 20 log10(4 pi 100 2e9 / 299792458) = 20 log10(8383.3) = 78.468 dB
    assert float(free_space_loss_db(100.0, 2000.0)) == pytest.approx(78.4684, abs=1e-3)


def test_link_reads_the_cell_the_user_stands_in():
    """A user's gain is its ground cell's: two users in one cell get one gain, the compiled
    link agrees with the table, and uncovered pairs neither serve nor interfere."""
    cfg = flat_cfg()
    table = load(FLAT[120])
    cp = pack(ChannelParams.from_config(cfg))
    users = np.array([[101.0, 102.0], [109.0, 109.9], [131.0, 95.0], [5.0, 5.0]])
    uavs = np.array([[100.0, 100.0], [0.0, 0.0]])
    covers, gain, sinr, need = link(users, uavs, cp)
    assert covers.tolist() == [[True, False], [True, False], [True, False], [False, True]]
    assert gain[0, 0] == gain[1, 0] > 0
    # user 2 stands in ground cell (13, 9): window cell (13 - 10 + 7, 9 - 10 + 7) of intersection (1, 1)
    assert gain[2, 0] == table.gain[1 * 3 + 1, 10, 6]
    assert gain[0, 1] == gain[3, 0] == 0.0
    assert np.array_equal(gain, map_gains(cfg, users, uavs) * covers)
    loss = link_loss_db(users, uavs, cp)
    assert loss[2, 0] == pytest.approx(-10 * math.log10(gain[2, 0]))
    # one UAV, no interference: SINR = P G / n0
    p_mw, n0 = 10 ** (-49.5 / 10), 10 ** (-174 / 10)
    assert sinr[2, 0] == pytest.approx(p_mw * gain[2, 0] / n0)
    assert need[3, 0] > cfg.n_rb


def test_model_steps_under_a_radio_map():
    cfg = flat_cfg(n_uavs=2)
    users = make_pool(cfg, 1)[0]
    step = MUNModel(cfg).evaluate(users, np.array([[1, 1], [0, 2]]))
    assert step.served_total >= 1
    assert np.all(np.bincount(step.serving[step.serving >= 0], minlength=2) <= cfg.n_rb * 10)


# ----------------------------------------------------------------------------- errors
@pytest.mark.parametrize("change, field, words", [
    (dict(grid_cells=3, heatmap_n=None), "grid_cells", "was made for grid_cells=2"),
    (dict(carrier_mhz=3500.0), "carrier_mhz", "was made for carrier_mhz=2000.0"),
    (dict(aperture_deg=90.0), "aperture_deg", "reaches past"),
    (dict(channel_form="sampled"), "channel_form", "only 'expected'"),
    (dict(shadowing_db=3.0), "shadowing_db", "leave it 0"),
    (dict(radio_map=None), "radio_map", "needs a table"),
    (dict(radio_map="atlantis"), "radio_map", "no committed table for altitude_m=120"),
    (dict(radio_map="/nowhere/x.npz"), "radio_map", "no such file"),
    (dict(radio_map_users="roofs"), "radio_map_users", "must be one of"),
])
def test_clear_errors(change, field, words):
    with pytest.raises(ValueError, match=rf"MUNConfig\.{field}=.*{words}"):
        flat_cfg(**change)


def test_the_table_is_checked_against_the_altitude():
    with pytest.raises(ValueError, match=r"MUNConfig\.altitude_m=150.*was made for altitude_m=120"):
        MUNConfig(grid_cells=2, altitude_m=150.0, channel="radio_map", radio_map=str(FLAT[120]),
                  hotspot_sizes=(5,), n_scattered=0, hotspot_margin_m=50.0)


def test_a_table_only_with_its_channel():
    with pytest.raises(ValueError, match=r"MUNConfig\.radio_map='munich': only channel='radio_map'"):
        MUNConfig(radio_map="munich")


def test_a_user_outside_the_map_and_a_uav_off_the_grid():
    cp = pack(ChannelParams.from_config(flat_cfg()))
    with pytest.raises(ValueError, match="outside the mapped area"):
        link(np.array([[-5.0, 10.0]]), np.array([[0.0, 0.0]]), cp)
    with pytest.raises(ValueError, match="off the grid's intersections"):
        link(np.array([[10.0, 10.0]]), np.array([[3.0, 0.0]]), cp)


def test_a_record_from_another_process_is_refused():
    cp = pack(ChannelParams.from_config(flat_cfg()))
    cp["map_pid"] = cp["map_pid"] + 1
    with pytest.raises(ValueError, match="made in another process"):
        link(np.array([[10.0, 10.0]]), np.array([[0.0, 0.0]]), cp)


def test_the_paper_channel_record_holds_no_map():
    p = ChannelParams.from_config(MUNConfig())
    assert (p.map_address, p.map_pid, p.map_half) == (0, 0, 0)


# ----------------------------------------------------------------------------- committed tables
CITY_TABLES = [name for name in available_tables()]


def test_the_committed_tables():
    assert {"munich_350m", "munich_120m"} <= set(CITY_TABLES)


@pytest.mark.parametrize("name", CITY_TABLES)
def test_committed_table_provenance(name):
    meta = load(resolve(*[(s, float(a[:-1])) for s, a in [name.rsplit("_", 1)]][0])).meta
    assert meta["solver"]["samples_per_tx"] >= 10**6 and meta["solver"]["max_depth"] >= 1
    assert {"sionna-rt", "mitsuba", "drjit"} <= set(meta["versions"])
    assert meta["user_height_m"] == 1.5 and meta["ground_cell_m"] == 10.0 and meta["carrier_mhz"] == 2000.0
    assert 0.1 < meta["street_share"] < 0.9


@pytest.mark.parametrize("name", CITY_TABLES)
@pytest.mark.parametrize("fam", ["hotspots", "uniform", *BENCHMARK_FAMILIES[:4]])
def test_users_never_inside_a_building(name, fam):
    """Every user of a family's UDs over the scene stands in a street cell of its ground mask."""
    cfg = city_cfg(name, ud_family=fam)
    table = load(resolve(cfg.radio_map, cfg.altitude_m))
    uds = benchmark_pool(fam, 3, cfg=cfg, min_users=2)
    for users in uds:
        assert table.street(users).all()
        assert np.all((users >= 0) & (users <= cfg.side_m))
    anywhere = benchmark_pool(fam, 3, cfg=dataclasses.replace(cfg, radio_map_users="anywhere"), min_users=2)
    assert not table.street(np.concatenate(anywhere)).all()
    assert len(make_pool(dataclasses.replace(cfg, n_uavs=2), 1)[0]) == cfg.n_users


def test_to_streets_moves_only_indoor_users():
    cfg = city_cfg("munich_350m")
    table = load(resolve("munich", 350.0))
    rng = np.random.default_rng(0)
    users = rng.uniform(0, cfg.side_m, size=(400, 2))
    moved = to_streets(cfg, users)
    street = table.street(users)
    assert np.array_equal(moved[street], users[street])
    assert table.street(moved).all()
    # the nearest street cell: never farther than the largest building block allows
    assert np.max(np.hypot(*(moved - users).T)) < 200.0


# ----------------------------------------------------------------------------- the ray tracer
@pytest.mark.skipif(not HAS_SIONNA, reason="Sionna RT (pip install -e .[raytracing]) is not installed")
def test_sionna_solve_matches_the_reader(tmp_path):
    """A small radio map of a test scene (Sionna RT's street canyon, the 4 intersections of one
    100 m cell at 120 m) solved here, read back by the committed-table reader: every covered
    pair's gain is the ray tracer's path gain of the user's cell, to the quantisation step."""
    from sb3_mun.raytracing.tables import SOLVER, load_scene, make_table, square_of

    solver = dict(SOLVER, samples_per_tx=2 * 10**5, max_depth=2)
    path = make_table("simple_street_canyon", 120.0, tmp_path / "canyon.npz", solver=solver)
    table = load(path)
    assert table.meta["grid_cells"] == 1 and table.gain.shape[0] == 4
    # the same solve straight from Sionna RT
    import mitsuba as mi
    import sionna.rt as rt

    scene = load_scene("simple_street_canyon", 2000.0)
    (x0, y0), n = square_of(scene, 100.0)
    for k, (ix, iy) in enumerate([(0, 0), (0, 1), (1, 0), (1, 1)]):
        scene.add(rt.Transmitter(name=f"t{k}", position=[x0 + 100.0 * ix, y0 + 100.0 * iy, 120.0]))
    rm = rt.RadioMapSolver()(scene, center=mi.Point3f(x0 + 50, y0 + 50, 1.5), orientation=mi.Point3f(0, 0, 0),
                             size=mi.Point2f(100, 100), cell_size=mi.Point2f(10, 10), **solver)
    pg = rm.path_gain.numpy()  # (tx, y, x)
    cfg = MUNConfig(grid_cells=1, altitude_m=120.0, channel="radio_map", radio_map=str(path), indoor_loss_db=0.0,
                    hotspot_sizes=(3,),
                    n_scattered=0, hotspot_margin_m=10.0)
    xs = (np.arange(10) + 0.5) * 10.0
    users = np.array([(x, y) for x in xs for y in xs])
    uavs = np.array([[0.0, 0.0], [0.0, 100.0], [100.0, 0.0], [100.0, 100.0]])
    got = map_gains(cfg, users, uavs)
    want = np.array([[pg[k, int(u[1] // 10), int(u[0] // 10)] for k in range(4)] for u in users])
    near = np.hypot(users[:, None, 0] - uavs[None, :, 0], users[:, None, 1] - uavs[None, :, 1]) < cfg.coverage_radius_m
    both = near & (want > 0)
    assert both.sum() > 50
    assert np.all(np.abs(10 * np.log10(got[both] / want[both])) <= 0.026)
    assert np.all(got[near & (want == 0)] == 0)


def test_indoor_users_get_the_penetration_loss():
    """With users anywhere, a user in a cell touching a footprint gets the ray-traced gain less
    ``indoor_loss_db`` (default TR 38.901's low-loss building entry at 2 GHz, 11.8 dB); a street
    user gets the ray-traced gain."""
    from sb3_mun.config import TR38901_LOW_LOSS_O2I_DB

    # 5 - 10 log10(0.3 10^(-2.4/10) + 0.7 10^(-13/10)) = 5 - 10 log10(0.1726 + 0.0351) = 11.83 dB
    assert TR38901_LOW_LOSS_O2I_DB == pytest.approx(5 - 10 * math.log10(0.3 * 10 ** -0.24 + 0.7 * 10 ** -1.3), abs=0.05)
    base = city_cfg("munich_350m", radio_map_users="anywhere")
    table = load(resolve("munich", 350.0))
    g = table.meta["ground_cell_m"]
    street = np.argwhere(table.ground)[100] * g + 5.0
    indoor = np.argwhere(~table.ground)[100] * g + 5.0
    users = np.array([street, indoor])
    uav = np.round(users[:1] / 100.0) * 100.0
    uavs = np.array([uav[0], np.round(indoor / 100.0) * 100.0])
    plain = map_gains(dataclasses.replace(base, indoor_loss_db=0.0), users, uavs)
    lossy = map_gains(base, users, uavs)
    assert lossy[0, 0] == plain[0, 0] > 0
    assert lossy[1, 1] == pytest.approx(plain[1, 1] * 10 ** (-TR38901_LOW_LOSS_O2I_DB / 10))
    with pytest.raises(ValueError, match=r"MUNConfig\.indoor_loss_db=-1.0: must be >= 0"):
        dataclasses.replace(base, indoor_loss_db=-1.0)
