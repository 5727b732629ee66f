"""User mobility (sb3_mun.core.mobility): every model keeps its users inside the area, is
reproducible from its seed, moves them at their stated speeds, and churn adds and removes
users at the stated rates with ids that are never reused."""

from __future__ import annotations

import math
from typing import Any, Dict

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sb3_mun.core import mobility as mob
from sb3_mun.core.mobility import (MOBILITY_MODELS, SPEED_CLASSES, UAV_SPEED_MPS, GaussMarkov, GroupMobility,
                                   RandomWaypoint, RoadMobility, StaticMobility, UserChurn, UserMobility,
                                   make_mobility, move_duration_s)

SIDE = 1000.0
DT = move_duration_s()
NAMES = sorted(MOBILITY_MODELS)


def users(n: int, side: float = SIDE, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0.0, side, (n, 2))


def hotspots(seed: int = 0, side: float = SIDE) -> np.ndarray:
    """Three tight hot spots of 40 users each."""
    rng = np.random.default_rng(seed)
    centres = np.array([[200.0, 250.0], [750.0, 300.0], [450.0, 800.0]]) * side / SIDE
    return np.concatenate([c + rng.normal(0.0, 20.0, (40, 2)) for c in centres])


def run(model: UserMobility, xy: np.ndarray, n_steps: int, seed: int = 1, side: float = SIDE,
        dt: float = DT) -> list:
    model.reset(xy, side, np.random.default_rng(seed))
    out = [(model.ids, model.positions)]
    for _ in range(n_steps):
        model.step(dt)
        out.append((model.ids, model.positions))
    return out


def inside(xy: np.ndarray, side: float) -> bool:
    return bool(xy.size == 0 or (xy.min() >= 0.0 and xy.max() <= side))


# --- the registry and the time per move ------------------------------------------------------


def test_time_per_move_is_one_cell_at_the_uav_speed():
    assert UAV_SPEED_MPS == 10.0
    assert move_duration_s() == 10.0
    assert move_duration_s(cell_m=50.0, uav_speed_mps=5.0) == 10.0
    assert move_duration_s(cell_m=100.0, uav_speed_mps=20.0) == 5.0


def test_registry_and_speed_classes():
    assert set(MOBILITY_MODELS) == {"static", "random_waypoint", "gauss_markov", "group", "road"}
    for name, cls in MOBILITY_MODELS.items():
        model = make_mobility(name)
        assert isinstance(model, cls) and isinstance(model, UserMobility) and model.name == name
    assert SPEED_CLASSES["pedestrian"] == (0.5, 1.5)
    assert SPEED_CLASSES["vehicle"] == (5.0, 15.0)
    assert all(0.0 < lo <= hi for lo, hi in SPEED_CLASSES.values())


# --- bounds, for every model -----------------------------------------------------------------


def params_for(name: str, data: Any) -> Dict[str, Any]:
    speed = data.draw(st.sampled_from(["pedestrian", "cyclist", "vehicle", (0.5, 15.0), 30.0]))
    if name == "random_waypoint":
        return {"speed_mps": speed, "pause_s": data.draw(st.sampled_from([0.0, 3.0, (0.0, 20.0)]))}
    if name == "gauss_markov":
        return {"mean_speed_mps": speed, "alpha": data.draw(st.floats(0.0, 1.0)),
                "sigma_mps": data.draw(st.floats(0.0, 5.0))}
    if name == "group":
        return {"n_groups": data.draw(st.integers(1, 8)), "group_speed_mps": speed,
                "member_speed_mps": data.draw(st.floats(0.0, 3.0)), "wander_m": data.draw(st.floats(1.0, 80.0))}
    if name == "road":
        return {"speed_mps": speed, "spacing_m": data.draw(st.sampled_from([30.0, 100.0, 200.0, 333.0, 2000.0])),
                "turn_prob": data.draw(st.floats(0.0, 1.0)), "layout": data.draw(st.sampled_from(["grid", "random"]))}
    return {}


@pytest.mark.parametrize("name", NAMES)
@settings(max_examples=15, deadline=None)
@given(data=st.data(), seed=st.integers(0, 2**32 - 1), side=st.sampled_from([300.0, 1000.0, 5000.0]),
       dt=st.sampled_from([1.0, DT, 60.0]), with_churn=st.booleans())
def test_users_stay_inside_the_area(name, data, seed, side, dt, with_churn):
    params = params_for(name, data)
    if with_churn:
        params["churn"] = UserChurn(arrival_rate_per_s=0.5, mean_stay_s=120.0,
                                    placement=data.draw(st.sampled_from(UserChurn.PLACEMENTS)))
    model = make_mobility(name, **params)
    xy = users(data.draw(st.integers(0, 150)), side, seed)
    for ids, pos in run(model, xy, 150, seed=seed, side=side, dt=dt):
        assert pos.dtype == np.float64 and pos.shape == (len(ids), 2) and ids.dtype == np.int64
        assert inside(pos, side)
        assert np.all(np.isfinite(pos))
    assert model.speeds_mps.shape == model.ids.shape


def test_users_in_the_corners_stay_inside():
    corners = np.array([[0.0, 0.0], [SIDE, SIDE], [0.0, SIDE], [SIDE, 0.0], [SIDE / 2, 0.0]])
    for name in NAMES:
        model = make_mobility(name, **({"mean_speed_mps": "vehicle"} if name == "gauss_markov" else {}))
        for _, pos in run(model, np.repeat(corners, 20, axis=0), 100):
            assert inside(pos, SIDE), name


# --- seeding ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_the_same_seed_gives_the_same_trajectories(name):
    def trajectory(seed):
        churn = UserChurn(arrival_rate_per_s=0.2, mean_stay_s=300.0)
        return run(make_mobility(name, churn=churn), hotspots(), 40, seed=seed)

    a, b, c = trajectory(7), trajectory(7), trajectory(8)
    assert all(np.array_equal(i, j) and np.array_equal(p, q) for (i, p), (j, q) in zip(a, b))
    assert any(len(i) != len(j) or not np.array_equal(p, q) for (i, p), (j, q) in zip(a, c))


@pytest.mark.parametrize("name", [n for n in NAMES if n != "static"])
def test_different_seeds_move_differently(name):
    a = run(make_mobility(name), hotspots(), 5, seed=1)[-1][1]
    b = run(make_mobility(name), hotspots(), 5, seed=2)[-1][1]
    assert not np.allclose(a, b)


def test_state_arrays_are_replaced_not_written():
    model = make_mobility("random_waypoint")
    model.reset(users(50), SIDE, np.random.default_rng(0))
    kept = model.positions
    copy = kept.copy()
    model.step(DT)
    assert np.array_equal(kept, copy) and not np.array_equal(model.positions, copy)


# --- the models ------------------------------------------------------------------------------


def test_static_users_do_not_move():
    xy = users(80)
    model = StaticMobility()
    for ids, pos in run(model, xy, 30):
        assert np.array_equal(pos, xy) and np.array_equal(ids, np.arange(80))
    assert np.all(model.speeds_mps == 0.0)


@pytest.mark.parametrize("speed", ["pedestrian", "vehicle", (2.0, 4.0)])
def test_random_waypoint_speeds(speed):
    lo, hi = SPEED_CLASSES.get(speed, speed)
    model = RandomWaypoint(speed_mps=speed)
    model.reset(users(400), SIDE, np.random.default_rng(3))
    n_equal = 0
    for _ in range(100):
        before, dest, pause = model.positions, model.waypoints, model.pause_left_s
        model.step(DT)
        moved = np.hypot(*(model.positions - before).T) / DT
        assert np.all((model.speeds_mps >= lo) & (model.speeds_mps <= hi))
        assert np.all(moved <= hi * (1 + 1e-12))
        # on one leg the whole step: displacement / dt is the leg's speed
        same_leg = np.all(model.waypoints == dest, axis=1) & (pause == 0.0)
        np.testing.assert_allclose(moved[same_leg], model.speeds_mps[same_leg], rtol=1e-9)
        n_equal += same_leg.sum()
    assert n_equal > 0.5 * 100 * 400


def test_random_waypoint_pauses_and_reaches_its_waypoints():
    model = RandomWaypoint(speed_mps=15.0, pause_s=25.0)
    model.reset(users(100), SIDE, np.random.default_rng(0))
    paused = 0
    for _ in range(300):
        before, dest = model.positions, model.waypoints
        model.step(DT)
        moved = np.hypot(*(model.positions - before).T)
        assert np.all(moved <= 15.0 * DT * (1 + 1e-12))
        waiting = model.pause_left_s > 0.0
        assert np.all(model.speeds_mps[waiting] == 0.0)
        # a user that pauses all step stays where it is
        still = waiting & np.all(model.waypoints == dest, axis=1)
        assert np.array_equal(model.positions[still], before[still])
        paused += waiting.sum()
    # each waypoint costs the 25 s pause: about a third of the time paused for ~500 m legs at 15 m/s
    assert 0.1 < paused / (300 * 100) < 0.6


def test_gauss_markov_speeds_are_the_steps_displacement():
    model = GaussMarkov(mean_speed_mps=(2.0, 8.0), alpha=0.8, sigma_mps=1.0)
    model.reset(users(500), SIDE, np.random.default_rng(2))
    for _ in range(100):
        before = model.positions
        model.step(DT)
        moved = np.hypot(*(model.positions - before).T) / DT
        assert np.all(moved <= model.speeds_mps * (1 + 1e-9) + 1e-9)
        # away from the borders (no reflection), the displacement is the velocity
        free = np.all((before > 30.0 * DT) & (before < SIDE - 30.0 * DT), axis=1)
        np.testing.assert_allclose(moved[free], model.speeds_mps[free], rtol=1e-9)


def test_gauss_markov_without_noise_walks_straight_at_the_mean_speed():
    model = GaussMarkov(mean_speed_mps=3.0, alpha=1.0, sigma_mps=0.0)
    model.reset(users(200), SIDE, np.random.default_rng(0))
    v0 = model.velocities_mps
    for _ in range(200):
        model.step(DT)
        np.testing.assert_allclose(model.speeds_mps, 3.0)
    # reflections only change the signs of the components
    np.testing.assert_allclose(np.abs(model.velocities_mps), np.abs(v0))


@pytest.mark.parametrize("dt", [DT, 3.0])
def test_gauss_markov_keeps_its_stationary_spread(dt):
    """Velocity components around a zero mean keep the standard deviation sigma at any step."""
    model = GaussMarkov(mean_speed_mps=0.0, alpha=0.6, sigma_mps=2.0)
    model.reset(users(4000), SIDE, np.random.default_rng(4))
    for _ in range(20):
        model.step(dt)
    v = model.velocities_mps
    assert abs(v.mean()) < 0.1
    assert abs(v.std() - 2.0) < 0.1


def test_gauss_markov_memory_follows_alpha():
    """The velocity's one-move autocorrelation is alpha (zero mean velocity)."""
    model = GaussMarkov(mean_speed_mps=0.0, alpha=0.7, sigma_mps=1.0)
    model.reset(np.full((4000, 2), SIDE / 2), SIDE, np.random.default_rng(5))
    v0 = model.velocities_mps
    model.step(DT)  # no user reaches a border in one step from the centre
    corr = np.corrcoef(v0.ravel(), model.velocities_mps.ravel())[0, 1]
    assert abs(corr - 0.7) < 0.03


def test_group_assignment_follows_the_hot_spots():
    xy = hotspots()
    model = GroupMobility(n_groups=3)
    model.reset(xy, SIDE, np.random.default_rng(0))
    # each hot spot is one group, its reference point its centroid
    assert sorted(len(set(model.groups[i * 40:(i + 1) * 40])) for i in range(3)) == [1, 1, 1]
    assert len(set(model.groups)) == 3
    for g in range(3):
        np.testing.assert_allclose(model.references[g], xy[model.groups == g].mean(axis=0))
    np.testing.assert_allclose(model.references[model.groups] + model.anchors, xy)
    assert np.array_equal(model.positions, xy)


def test_group_members_stay_near_their_reference_and_groups_drift():
    xy = hotspots()
    model = GroupMobility(n_groups=3, group_speed_mps="cyclist", member_speed_mps=1.0, wander_m=30.0)
    model.reset(xy, SIDE, np.random.default_rng(1))
    start = np.array([xy[model.groups == g].mean(axis=0) for g in range(3)])
    bound = np.hypot(*model.anchors.T) + 30.0
    farthest = np.zeros(3)
    for _ in range(200):
        before = model.positions
        model.step(DT)
        ref = model.references[model.groups]
        assert np.all(np.hypot(*model.jitters.T) <= 30.0 + 1e-9)
        assert np.all(np.hypot(*(model.positions - ref).T) <= bound + 1e-9)
        # where nothing is reflected, a member is its reference point plus its offset, exactly
        raw = ref + model.anchors + model.jitters
        free = np.all((raw >= 0.0) & (raw <= SIDE), axis=1)
        np.testing.assert_allclose(model.positions[free], raw[free], atol=1e-9)
        moved = np.hypot(*(model.positions - before).T) / DT
        assert np.all(moved <= model.speeds_mps + 1e-9)
        centroids = np.array([model.positions[model.groups == g].mean(axis=0) for g in range(3)])
        farthest = np.maximum(farthest, np.hypot(*(centroids - start).T))
    assert np.all(farthest > 200.0)
    # the hot spots stay hot spots: members remain close to each other
    for g in range(3):
        members = model.positions[model.groups == g]
        assert np.hypot(*(members - members.mean(axis=0)).T).max() < 150.0


def test_group_with_more_groups_than_users():
    model = GroupMobility(n_groups=5)
    model.reset(users(2), SIDE, np.random.default_rng(0))
    assert model.references.shape == (5, 2) and inside(model.references, SIDE)
    for _ in range(10):
        model.step(DT)
    model.reset(np.empty((0, 2)), SIDE, np.random.default_rng(0))
    assert model.references.shape == (5, 2)
    model.step(DT)
    assert model.n_users == 0


def test_road_grid_layout():
    model = RoadMobility(spacing_m=200.0)
    model.reset(users(10), SIDE, np.random.default_rng(0))
    np.testing.assert_allclose(model.streets_x, [100.0, 300.0, 500.0, 700.0, 900.0])
    np.testing.assert_allclose(model.streets_y, model.streets_x)
    model = RoadMobility(spacing_m=100.0)
    model.reset(users(10), SIDE, np.random.default_rng(0))
    np.testing.assert_allclose(model.streets_x, 50.0 + 100.0 * np.arange(10))


@pytest.mark.parametrize("layout", ["grid", "random"])
def test_road_users_are_snapped_to_and_stay_on_the_streets(layout):
    xy = users(300)
    model = RoadMobility(speed_mps="vehicle", spacing_m=150.0, turn_prob=0.5, layout=layout)
    model.reset(xy, SIDE, np.random.default_rng(2))
    # snapped to the nearest street point
    np.testing.assert_allclose(np.hypot(*(model.positions - xy).T), model.street_distance_m(xy), atol=1e-9)
    turned = 0
    for _ in range(200):
        before, axis = model.positions, model.along_x
        model.step(DT)
        assert np.all(model.street_distance_m(model.positions) <= 1e-9)
        moved = np.hypot(*(model.positions - before).T) / DT
        assert np.all(moved <= model.speeds_mps * (1 + 1e-12))
        turned += np.sum(model.along_x != axis)
    assert turned > 0
    assert np.all((model.speeds_mps >= 5.0) & (model.speeds_mps <= 15.0))


def test_road_speed_is_the_displacement_when_going_straight():
    model = RoadMobility(speed_mps=(1.0, 12.0), spacing_m=100.0, turn_prob=0.0)
    model.reset(users(300), SIDE, np.random.default_rng(3))
    for _ in range(100):
        before, axis, sense = model.positions, model.along_x, model.directions
        model.step(DT)
        moved = np.hypot(*(model.positions - before).T) / DT
        straight = (model.along_x == axis) & (model.directions == sense)  # no U-turn at a border
        np.testing.assert_allclose(moved[straight], model.speeds_mps[straight], rtol=1e-9)
        assert np.array_equal(model.along_x, axis)


def test_road_users_always_turn_with_turn_probability_one():
    model = RoadMobility(speed_mps=10.0, spacing_m=200.0, turn_prob=1.0)
    model.reset(np.array([[100.0, 150.0]]), SIDE, np.random.default_rng(0))  # on x = 100, walking along y
    assert not model.along_x[0]
    # 100 m per step; intersections (or a border and back) every 200 m from 50 m on: a turn in
    # every odd step
    flips = []
    for _ in range(20):
        axis = model.along_x[0]
        model.step(DT)
        flips.append(bool(model.along_x[0] != axis))
        assert model.street_distance_m(model.positions)[0] <= 1e-9
    assert flips == [True, False] * 10


@pytest.mark.parametrize("turn_prob", [0.0, 0.3, 1.0])
def test_road_decides_at_every_intersection(turn_prob):
    """On a grid whose spacing divides the side, every stretch between two intersections is one
    spacing long (a street's end lies half a spacing beyond the last intersection, and back),
    so a user passes path / spacing intersections, however many fall in one step."""
    spacing, speed = 20.0, 15.0
    model = RoadMobility(speed_mps=speed, spacing_m=spacing, turn_prob=turn_prob)
    model.reset(users(300), SIDE, np.random.default_rng(0))
    crossed, turned = np.zeros(300), np.zeros(300)
    n_steps = 40
    for _ in range(n_steps):
        model.step(DT)
        crossed += model.crossings
        turned += model.turns
    assert model.crossings.max() >= 7  # several rounds of draws within a step
    assert np.all(np.abs(crossed - speed * DT * n_steps / spacing) <= 1.0)
    if turn_prob in (0.0, 1.0):
        assert np.array_equal(turned, turn_prob * crossed)
    else:
        assert abs(turned.sum() / crossed.sum() - turn_prob) < 0.01


def test_road_many_intersections_in_one_step():
    """A fast user on a dense grid crosses many intersections per step, each one decided."""
    model = RoadMobility(speed_mps=15.0, spacing_m=20.0, turn_prob=0.5)
    model.reset(users(200), SIDE, np.random.default_rng(0))
    for _ in range(30):
        before = model.positions
        model.step(DT)
        assert np.all(model.street_distance_m(model.positions) <= 1e-9)
        # Manhattan distance never exceeds the path walked
        assert np.all(np.abs(model.positions - before).sum(axis=1) <= 15.0 * DT + 1e-9)


# --- churn -----------------------------------------------------------------------------------


def test_churn_ids_are_unique_and_never_reused():
    churn = UserChurn(arrival_rate_per_s=2.0, mean_stay_s=50.0)
    model = make_mobility("random_waypoint", churn=churn)
    model.reset(users(100), SIDE, np.random.default_rng(0))
    assert np.array_equal(model.ids, np.arange(100))
    gone, seen = set(), set(range(100))
    for _ in range(300):
        before = set(model.ids.tolist())
        top = max(seen)
        model.step(DT)
        now = model.ids.tolist()
        assert len(now) == len(set(now))
        assert not gone & set(now)
        arrived, departed = set(model.arrived_ids.tolist()), set(model.departed_ids.tolist())
        assert departed <= before and not departed & set(now)
        assert set(now) == (before - departed) | arrived
        assert all(i > top for i in arrived)
        assert model.positions.shape == (len(now), 2)
        gone |= departed
        seen |= arrived
    assert len(gone) > 500


@pytest.mark.parametrize("dt, mean_stay", [(DT, 100.0), (30.0, 20.0)])
def test_churn_count_stays_near_the_stationary_count(dt, mean_stay):
    """With arrival rate U0 / mean_stay the count stays at U0 (an M/M/inf queue: Poisson(U0)),
    also with steps longer than the mean stay."""
    u0 = 100
    churn = UserChurn(arrival_rate_per_s=u0 / mean_stay, mean_stay_s=mean_stay)
    assert churn.stationary_users == pytest.approx(u0)
    model = make_mobility("static", churn=churn)
    model.reset(users(u0), SIDE, np.random.default_rng(1))
    counts = []
    for _ in range(4000):
        model.step(dt)
        counts.append(model.n_users)
    counts = np.array(counts)
    # about 4000 * dt / (2 * mean_stay) independent samples of std 10: the mean is within ~0.5
    assert abs(counts.mean() - u0) < 2.5
    assert 70.0 < counts.var() < 130.0


def test_departures_only_decay_exponentially():
    u0, mean_stay = 5000, 200.0
    model = make_mobility("gauss_markov", churn=UserChurn(mean_stay_s=mean_stay))
    model.reset(users(u0), SIDE, np.random.default_rng(2))
    for step in range(1, 61):
        model.step(DT)
        p = math.exp(-step * DT / mean_stay)
        assert abs(model.n_users - u0 * p) <= 4.0 * math.sqrt(u0 * p * (1 - p)) + 1
        assert model.arrived_ids.size == 0


def test_arrivals_only_are_poisson_per_step():
    rate = 0.7
    model = make_mobility("static", churn=UserChurn(arrival_rate_per_s=rate))
    model.reset(np.empty((0, 2)), SIDE, np.random.default_rng(3))
    per_step = []
    for _ in range(2000):
        model.step(DT)
        per_step.append(model.arrived_ids.size)
        assert model.departed_ids.size == 0
    assert abs(np.mean(per_step) - rate * DT) < 0.25
    assert abs(np.var(per_step) - rate * DT) < 1.0
    assert model.n_users == sum(per_step)
    assert np.array_equal(model.ids, np.arange(model.n_users))


def test_road_arrivals_are_placed_on_the_roads():
    model = make_mobility("road", churn=UserChurn(arrival_rate_per_s=2.0, mean_stay_s=100.0, placement="uniform"))
    model.reset(users(50), SIDE, np.random.default_rng(3))
    for _ in range(50):
        model.step(DT)
        assert model.arrived_ids.size == 0 or np.all(model.street_distance_m(model.positions) <= 1e-9)


def test_arrivals_appear_near_present_users():
    xy = hotspots()
    churn = UserChurn(arrival_rate_per_s=5.0, placement="near_users", near_std_m=10.0)
    model = make_mobility("static", churn=churn)
    model.reset(xy, SIDE, np.random.default_rng(4))
    model.step(DT)
    new = model.positions[np.isin(model.ids, model.arrived_ids)]
    assert len(new) > 20
    nearest = np.hypot(*(new[:, None, :] - xy[None, :, :]).transpose(2, 0, 1)).min(axis=1)
    assert np.all(nearest < 60.0)


def test_group_arrivals_join_the_nearest_group():
    model = GroupMobility(n_groups=3, churn=UserChurn(arrival_rate_per_s=3.0, mean_stay_s=200.0))
    model.reset(hotspots(), SIDE, np.random.default_rng(5))
    for _ in range(30):
        model.step(DT)
        new = np.isin(model.ids, model.arrived_ids)
        d2 = ((model.positions[new, None, :] - model.references[None]) ** 2).sum(axis=2)
        assert np.array_equal(model.groups[new], d2.argmin(axis=1))
        assert np.all(model.jitters[new] == 0.0)


@pytest.mark.parametrize("name", NAMES)
def test_every_model_starts_empty_and_fills_with_arrivals(name):
    model = make_mobility(name, churn=UserChurn(arrival_rate_per_s=1.0, mean_stay_s=100.0))
    model.reset(np.empty((0, 2)), SIDE, np.random.default_rng(0))
    assert model.n_users == 0 and model.positions.shape == (0, 2)
    for _ in range(50):
        model.step(DT)
        assert inside(model.positions, SIDE)
    assert model.n_users > 10


# --- bad inputs ------------------------------------------------------------------------------


@pytest.mark.parametrize("make, field, value", [
    (lambda: make_mobility("brownian"), "name", "'brownian'"),
    (lambda: make_mobility("static", speed_mps=1.0), "speed_mps", "1.0"),
    (lambda: make_mobility("random_waypoint", speed_mps=(2.0, 1.0)), "speed_mps", "(2.0, 1.0)"),
    (lambda: make_mobility("random_waypoint", speed_mps=0.0), "speed_mps", "0.0"),
    (lambda: make_mobility("random_waypoint", speed_mps=-1.0), "speed_mps", "-1.0"),
    (lambda: make_mobility("random_waypoint", speed_mps="rocket"), "speed_mps", "'rocket'"),
    (lambda: make_mobility("random_waypoint", speed_mps=(1.0, math.inf)), "speed_mps", "inf"),
    (lambda: make_mobility("random_waypoint", pause_s="pedestrian"), "pause_s", "'pedestrian'"),
    (lambda: make_mobility("random_waypoint", pause_s=-2.0), "pause_s", "-2.0"),
    (lambda: make_mobility("gauss_markov", alpha=1.5), "alpha", "1.5"),
    (lambda: make_mobility("gauss_markov", sigma_mps=-0.1), "sigma_mps", "-0.1"),
    (lambda: make_mobility("gauss_markov", mean_speed_mps=math.nan), "mean_speed_mps", "nan"),
    (lambda: make_mobility("gauss_markov", alpha_dt_s=0.0), "alpha_dt_s", "0.0"),
    (lambda: make_mobility("group", n_groups=0), "n_groups", "0"),
    (lambda: make_mobility("group", n_groups=2.5), "n_groups", "2.5"),
    (lambda: make_mobility("group", wander_m=0.0), "wander_m", "0.0"),
    (lambda: make_mobility("group", member_speed_mps=-1.0), "member_speed_mps", "-1.0"),
    (lambda: make_mobility("road", turn_prob=1.2), "turn_prob", "1.2"),
    (lambda: make_mobility("road", spacing_m=0.0), "spacing_m", "0.0"),
    (lambda: make_mobility("road", layout="hexagonal"), "layout", "'hexagonal'"),
    (lambda: make_mobility("road", churn="yes"), "churn", "'yes'"),
    (lambda: UserChurn(arrival_rate_per_s=-1.0), "arrival_rate_per_s", "-1.0"),
    (lambda: UserChurn(arrival_rate_per_s="many"), "arrival_rate_per_s", "'many'"),
    (lambda: UserChurn(mean_stay_s=0.0), "mean_stay_s", "0.0"),
    (lambda: UserChurn(placement="edges"), "placement", "'edges'"),
    (lambda: UserChurn(near_std_m=-5.0), "near_std_m", "-5.0"),
    (lambda: move_duration_s(cell_m=0.0), "cell_m", "0.0"),
    (lambda: move_duration_s(uav_speed_mps=-10.0), "uav_speed_mps", "-10.0"),
])
def test_bad_parameters_name_field_and_value(make, field, value):
    with pytest.raises(ValueError) as err:
        make()
    assert field in str(err.value) and value in str(err.value)


def test_bad_reset_and_step_inputs():
    model = RandomWaypoint()
    with pytest.raises(RuntimeError, match="before reset"):
        model.step(DT)
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="side_m=0"):
        model.reset(users(5), 0.0, rng)
    with pytest.raises(ValueError, match=r"users_xy.*\(5, 3\)"):
        model.reset(np.zeros((5, 3)), SIDE, rng)
    with pytest.raises(ValueError, match="inside"):
        model.reset(np.array([[10.0, 1001.0]]), SIDE, rng)
    with pytest.raises(ValueError, match="finite"):
        model.reset(np.array([[10.0, np.nan]]), SIDE, rng)
    with pytest.raises(ValueError, match="rng=42"):
        model.reset(users(5), SIDE, 42)
    model.reset(users(5), SIDE, rng)
    for dt in (0.0, -1.0, math.inf):
        with pytest.raises(ValueError, match=f"dt_s={dt!r}"):
            model.step(dt)


def test_the_reflection_rule():
    x = np.array([-30.0, 0.0, 50.0, 100.0, 130.0, 230.0, 250.0, -250.0])
    folded, flipped = mob.reflect(x, 100.0)
    np.testing.assert_allclose(folded, [30.0, 0.0, 50.0, 100.0, 70.0, 30.0, 50.0, 50.0])
    np.testing.assert_array_equal(flipped, [True, False, False, False, True, False, False, True])
