"""The shipped controller: a network, then its refinement phase (controller.yaml), through
rollout, rollout_many, the evaluation loop and mission flights; refine=False flies the network
alone."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pytest

from sb3_mun import MUNConfig
from sb3_mun.core.geometry import MOVES, apply_moves
from sb3_mun.evaluation.cells import model_cell_cfg
from sb3_mun.evaluation.controller import (
    CONTROLLER_FILE,
    NETWORK_OCCASIONS,
    Refinement,
    RefinementFlight,
    WithRefinement,
    load_refinement,
    refinement_of,
)
from sb3_mun.evaluation.loading import load_model
from sb3_mun.evaluation.missions import fly_missions, make_mission
from sb3_mun.evaluation.rollout import refine_episode, rollout, rollout_many, rollout_network_and_controller
from sb3_mun.placements.baselines import greedy_positions, placement_served
from sb3_mun.uds import benchmark_pool

ROOT = Path(__file__).resolve().parents[1]
GENERAL = ROOT / "models" / "general"


@pytest.fixture(scope="module")
def general():
    model, cfg = load_model(GENERAL)
    return model, cfg


def _cell(cfg: MUNConfig, n_uavs: int = 4, n: int = 2):
    cell_cfg = model_cell_cfg(cfg, MUNConfig(n_uavs=n_uavs))
    return cell_cfg, benchmark_pool("hotspots", n, split="val", cfg=cell_cfg)


def test_the_shipped_general_model_carries_its_refinement(general):
    model, _ = general
    ref = refinement_of(model)
    assert ref == load_refinement(GENERAL) and ref is not None
    assert ref.refinement == "best_response"


def test_refinement_fields_are_checked(tmp_path):
    for bad, field in [({"network_fraction": 1.5}, "network_fraction"), ({"network_fraction": "half"}, "network_fraction"),
                       ({"reach": 0}, "reach"), ({"refinement": "magic"}, "refinement"),
                       ({"shortlist": -1}, "shortlist"), ({"colour": "red"}, "colour"),
                       ({"rotate": -1, "reach": 3, "shortlist": 4}, "rotate=-1"),
                       ({"rotate": 8, "reach": 3}, "rotate=8: needs a shortlist"),
                       ({"rotate": 8, "reach": 1, "shortlist": 4}, "reach >= 2"),
                       ({"rotate": 1.5, "reach": 3, "shortlist": 4}, "rotate=1.5"),
                       ({"network_after": "start"}, "network_after"), ({"network_after": ["start", "landing"]},
                                                                        "network_after"),
                       ({"network_after": ["loss", "loss"]}, "network_after"), ({"network_after": [1]}, "network_after")]:
        with pytest.raises(ValueError, match=field):
            Refinement.from_dict(bad)
    with pytest.raises(ValueError, match="after='landing'"):
        Refinement().network_moves(MUNConfig(), after="landing")
    (tmp_path / CONTROLLER_FILE).write_text("refinement: [best\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        load_refinement(tmp_path)
    (tmp_path / CONTROLLER_FILE).write_text("reach: 3\nnetwork_fraction: 0.25\n")
    assert load_refinement(tmp_path) == Refinement(network_fraction=0.25, reach=3)
    assert load_refinement(tmp_path).network_after == NETWORK_OCCASIONS
    (tmp_path / CONTROLLER_FILE).write_text("network_after: [start, loss]\nnetwork_fraction: 0.5\n")
    ref = load_refinement(tmp_path)
    assert ref == Refinement(network_after=("start", "loss")) and ref.to_dict()["network_after"] == ["start", "loss"]
    cfg = MUNConfig(episode_steps=30)
    assert [ref.network_moves(cfg, o) for o in NETWORK_OCCASIONS] == [15, 0, 15, 0]
    assert Refinement.from_dict(Refinement(reach=2, shortlist=4).to_dict()) == Refinement(reach=2, shortlist=4)
    rotating = Refinement(reach=3, shortlist=4, rotate=8)
    assert Refinement.from_dict(rotating.to_dict()) == rotating
    assert Refinement.from_dict(Refinement(network_after=()).to_dict()) == Refinement(network_after=[])
    assert load_refinement(tmp_path / "nowhere") is None


def test_refine_false_flies_the_network_alone(general, tmp_path):
    """A copy of the model without controller.yaml flies exactly the rows of refine=False."""
    model, cfg = general
    bare = tmp_path / "bare"
    bare.mkdir()
    for name in ("best_model.zip", "config.yaml"):
        shutil.copy(GENERAL / name, bare / name)
    plain, _ = load_model(bare)
    assert refinement_of(plain) is None
    cell_cfg, uds = _cell(cfg)
    a = rollout_many(model, cell_cfg, uds, refine=False)
    b = rollout_many(plain, cell_cfg, uds)
    for x, y in zip(a, b):
        assert np.array_equal(x.positions, y.positions) and np.array_equal(x.served_total, y.served_total)


def test_the_controller_is_the_network_then_the_refinement(general):
    model, cfg = general
    cell_cfg, uds = _cell(cfg, n_uavs=5, n=3)
    ref = refinement_of(model)
    k = ref.network_moves(cell_cfg)
    assert 0 < k < cell_cfg.episode_steps
    network, controller = rollout_network_and_controller(model, cell_cfg, uds)
    direct = rollout_many(model, cell_cfg, uds)
    for net, ctrl, d, users in zip(network, controller, direct, uds):
        assert np.array_equal(ctrl.positions, d.positions) and np.array_equal(ctrl.served_total, d.served_total)
        assert np.array_equal(ctrl.positions[:k + 1], net.positions[:k + 1])
        # the refinement never ends below where the network handed over, and uses the env's moves
        assert ctrl.final_served >= ctrl.served_total[k]
        steps = np.abs(np.diff(ctrl.positions, axis=0)).sum(axis=2)
        assert steps.max() <= 1
        assert ctrl.positions.min() >= 0 and ctrl.positions.max() < cell_cfg.grid_m
        assert ctrl.final_served == placement_served(users, ctrl.positions[-1], cell_cfg)
        assert len(ctrl.served_total) == cell_cfg.episode_steps + 1
    assert np.mean([c.final_served for c in controller]) >= np.mean([n.final_served for n in network])
    one = rollout(model, cell_cfg, uds[0])
    assert np.array_equal(one.positions, controller[0].positions)
    alone = rollout(model, cell_cfg, uds[0], refine=False)
    assert np.array_equal(alone.positions, network[0].positions)


def test_refine_episode_checks_its_step(general):
    model, cfg = general
    cell_cfg, uds = _cell(cfg)
    ep = rollout_many(model, cell_cfg, uds[:1], refine=False)[0]
    with pytest.raises(ValueError, match="from_step"):
        refine_episode(ep, cell_cfg, cell_cfg.episode_steps + 1)
    same = refine_episode(ep, cell_cfg, cell_cfg.episode_steps)
    assert np.array_equal(same.positions, ep.positions)


class _Counting(WithRefinement):
    """The network's ``predict`` calls: one per move it flies in a flight of one mission."""

    def __init__(self, policy, refinement):
        super().__init__(policy, refinement)
        self.calls = 0

    def predict(self, observation, deterministic=True, **kwargs):
        self.calls += 1
        return super().predict(observation, deterministic=deterministic, **kwargs)


def test_network_after_decides_when_the_network_flies(general):
    """The network flies its k moves after each occasion of network_after, best response otherwise;
    an event inside a network phase extends it to k moves after the event."""
    model, cfg = general
    cell_cfg, uds = _cell(cfg, n_uavs=4, n=1)
    ref = refinement_of(model)
    k = ref.network_moves(cell_cfg)
    mission = make_mission(cell_cfg, uds[0], "random_waypoint", n_moves=3 * k + 4, seed=3,
                           events=[(k + 2, "lose", 1), (2 * k + 3, "arrive", None)])
    deployed = dataclasses.replace(mission, deployed=True)
    everything, start = NETWORK_OCCASIONS, ("start",)
    for after, flown, calls in [(everything, mission, 3 * k), (everything, deployed, 3 * k), (start, mission, k),
                                (start, deployed, 0), (("start", "loss", "arrival"), deployed, 2 * k),
                                (("deployed_start",), mission, 0), (("deployed_start",), deployed, k),
                                (("arrival",), deployed, k), ((), mission, 0)]:
        policy = _Counting(model, dataclasses.replace(ref, network_after=after))
        ep = fly_missions(policy, cell_cfg, [flown])[0]
        assert policy.calls == calls, (after, flown.deployed)
        assert len(ep.served_total) == mission.n_moves + 1
    early = make_mission(cell_cfg, uds[0], "random_waypoint", n_moves=2 * k, seed=3, events=[(3, "lose", 1)])
    policy = _Counting(model, dataclasses.replace(ref, network_after=("start", "loss")))
    fly_missions(policy, cell_cfg, [early])
    assert policy.calls == k + 2


def test_a_deployed_fleet_starts_with_best_response_and_a_launched_one_with_the_network(general):
    """The shipped controller: from a deployed start its first moves are best-response moves
    (the network is not called); from other start intersections the network's."""
    model, cfg = general
    cell_cfg, uds = _cell(cfg, n_uavs=4, n=1)
    ref = refinement_of(model)
    assert "deployed_start" not in ref.network_after and "start" in ref.network_after
    k = ref.network_moves(cell_cfg)
    mission = make_mission(cell_cfg, uds[0], "random_waypoint", n_moves=k + 3, seed=5)
    placed = dataclasses.replace(mission, start_positions=greedy_positions(uds[0], cell_cfg), deployed=True)
    ep = fly_missions(model, cell_cfg, [placed])[0]
    flight, positions = RefinementFlight(ref, cell_cfg), placed.start_positions
    for t in range(1, 4):
        positions = apply_moves(positions, flight.moves(placed.users_per_move[t - 1], positions), cell_cfg.grid_m)
        assert np.array_equal(ep.positions[t], positions)
    counting = _Counting(model, ref)
    fly_missions(counting, cell_cfg, [placed])
    assert counting.calls == 0
    launched = fly_missions(model, cell_cfg, [mission])[0]
    net = fly_missions(model, cell_cfg, [mission], refine=False)[0]
    for t in range(k + 1):
        assert np.array_equal(launched.positions[t], net.positions[t])
    # rollout flies the same flights, deployed or not
    for flown, ep_ in ((placed, ep), (mission, launched)):
        again = rollout(model, cell_cfg, flown.users_per_move, start_positions=flown.start_positions,
                        user_ids_per_move=flown.user_ids_per_move, deployed=flown.deployed)
        assert np.array_equal(again.served_total, ep_.served_total)
    with pytest.raises(ValueError, match="deployed"):
        rollout(model, cell_cfg, uds[0], deployed=True)


def test_mission_flights_move_one_cell_and_replay_through_rollout(general):
    model, cfg = general
    cell_cfg, uds = _cell(cfg, n_uavs=4, n=1)
    k = refinement_of(model).network_moves(cell_cfg)
    mission = make_mission(cell_cfg, uds[0], "random_waypoint", n_moves=2 * k + 6, seed=3,
                           events=[(k + 4, "lose", 1), (k + 5, "arrive", None)])
    ctrl = fly_missions(model, cell_cfg, [mission])[0]
    assert len(ctrl.served_total) == mission.n_moves + 1
    for before, after, nb, na in zip(ctrl.positions[:-1], ctrl.positions[1:], ctrl.uav_numbers[:-1],
                                     ctrl.uav_numbers[1:]):
        common = np.intersect1d(nb, na)
        moved = np.abs(after[np.searchsorted(na, common)] - before[np.searchsorted(nb, common)]).sum(axis=1)
        assert moved.max(initial=0) <= 1
    # rollout with users per move is the same flight
    again = rollout(model, cell_cfg, mission.users_per_move, start_positions=mission.start_positions,
                    fleet_events=[(e.move, e.kind, e.target) for e in mission.fleet_events],
                    user_ids_per_move=mission.user_ids_per_move)
    assert np.array_equal(again.served_total, ctrl.served_total)


def test_a_rotating_refinement_settles_only_after_a_whole_turn(general):
    """With ``rotate``, a sweep that moves nothing is not the end: the next sweeps score other
    candidates. The flight settles after 1 + ceil(candidates left / rotate) quiet sweeps
    (reach 3, shortlist 4: 49 - 5 - 4 = 40 left, rotate 8: 6 sweeps), without rotate after 1."""
    from sb3_mun.evaluation.controller import RefinementFlight
    from sb3_mun.placements.baselines import greedy_positions

    _, cfg = general
    cell_cfg, uds = _cell(cfg, n_uavs=3, n=1)
    users = uds[0]
    for ref, turn in [(Refinement(reach=3, shortlist=4, rotate=8), 6), (Refinement(reach=3, shortlist=4), 1),
                      (Refinement(reach=2, shortlist=0, rotate=30), 2)]:
        flight = RefinementFlight(ref, cell_cfg)
        assert flight.quiet_sweeps_to_settle == turn
        pos = greedy_positions(users, cell_cfg)
        quiet = 0
        for _ in range(60):  # fly until settled: `turn` sweeps in a row that move no target
            before = pos.copy() if flight.targets is None else flight.targets.copy()
            pos = pos + MOVES[flight.moves(users, pos)]
            quiet = quiet + 1 if np.array_equal(before, flight.targets) else 0
            assert flight.settled == (quiet >= turn)
            if flight.settled:
                break
        assert flight.settled
        flight.reset()
        assert not flight.settled
