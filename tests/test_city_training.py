"""Teacher-guided training on city scenes (``ImitationConfig.radio_maps``) and from a model's
weights (``--init-model``): the stream never draws a scene not named, its users stand in streets,
the validation UDs lie on the training scenes, a tiny run fine-tunes the shipped model."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from sb3_mun.common.hp_schema import check_hyperparams
from sb3_mun.config import MUNConfig, fleet_sizes
from sb3_mun.core.radio_map import scenario_of, street_users
from sb3_mun.imitation.config import ImitationConfig
from sb3_mun.imitation.scenarios import draw_training_ud, training_scenarios
from sb3_mun.uds import stream_rng

GENERAL = Path(__file__).resolve().parents[1] / "models" / "general"
TRAINING_SCENES = ("etoile", "florence")


def _general_cfg(altitude_m: float = 120.0) -> MUNConfig:
    return MUNConfig(observation="local", altitude_m=altitude_m)


def test_scenario_of_takes_the_tables_grid_and_channel():
    cfg = scenario_of(_general_cfg(), "florence")
    assert (cfg.grid_cells, cfg.cell_m, cfg.channel, cfg.radio_map, cfg.altitude_m) == (8, 100.0, "radio_map",
                                                                                        "florence", 120.0)
    with pytest.raises(ValueError):
        scenario_of(_general_cfg(200.0), "florence")  # no table at 200 m


def test_a_city_stream_never_draws_a_held_out_scene_and_its_users_stand_in_streets():
    cfg = _general_cfg()
    icfg = ImitationConfig(radio_maps=TRAINING_SCENES)
    scenarios = training_scenarios(cfg, icfg)
    assert [s.radio_map for s in scenarios] == list(TRAINING_SCENES)
    drawn = set()
    for k in range(24):
        ud = draw_training_ud(stream_rng(0, "train", k), scenarios, icfg)
        scene = scenarios[ud.scenario]
        drawn.add(scene.radio_map)
        assert street_users(scene, ud.users).all()  # never inside a building
        assert ud.n_uavs in icfg.fleet_sizes(scene.grid_cells, scene.cell_m)
        assert ud.start.shape == (ud.n_uavs, 2) and ud.start.max() <= scene.grid_cells
        assert len({tuple(p) for p in ud.start}) == ud.n_uavs
    assert drawn == set(TRAINING_SCENES)  # both drawn, munich and san_francisco never


def test_grids_stay_the_training_scenarios_without_radio_maps():
    cfg = _general_cfg(350.0)
    scenarios = training_scenarios(cfg, ImitationConfig(grid_cells=(10, 15)))
    assert [s.grid_cells for s in scenarios] == [10, 15] and scenarios[0] is cfg
    with pytest.raises(ValueError, match="observation='local'"):
        training_scenarios(MUNConfig(), ImitationConfig(grid_cells=(15,)))
    with pytest.raises(ValueError, match="observation='local'"):
        training_scenarios(MUNConfig(altitude_m=120.0), ImitationConfig(radio_maps=("florence",)))


@pytest.mark.parametrize("maps", [("florence", "florence"), ("",)])
def test_radio_maps_must_be_distinct_names(maps):
    with pytest.raises(ValueError, match="ImitationConfig.radio_maps"):
        ImitationConfig(radio_maps=maps)
    with pytest.raises(ValueError, match="radio_maps"):
        check_hyperparams({"radio_maps": list(maps)}, "teacher")
    check_hyperparams({"radio_maps": ["florence"]}, "teacher")


def test_the_validation_set_spreads_its_uds_over_the_training_scenes():
    from sb3_mun.evaluation.validation import ValidationSet

    cfg = _general_cfg()
    scenarios = training_scenarios(cfg, ImitationConfig(radio_maps=TRAINING_SCENES))
    val = ValidationSet.make(cfg, 4, (2, 6), scenarios=scenarios)
    assert val.scenario == [0, 1, 0, 1]
    for j, users in enumerate(val.uds):
        scene = scenarios[val.scenario[j]]
        assert street_users(scene, users).all()
        assert val.n_uavs[j] == fleet_sizes((2, 6), scene.grid_cells, scene.cell_m)[j // 2]
        assert 0 < val.best_known[j] <= len(users)


def test_copy_q_network_starts_from_the_models_weights_and_refuses_another_network():
    from sb3_mun.dqn.dqn import build_dqn
    from sb3_mun.evaluation.loading import copy_q_network, load_dqn
    from sb3_mun.policies import arch_kwargs

    cfg = MUNConfig.from_dict(yaml.safe_load((GENERAL / "config.yaml").read_text())["mun"])
    model = build_dqn(cfg, arch_kwargs("local"), seed=0)
    assert copy_q_network(model, GENERAL).name == "best_model.zip"
    shipped = load_dqn(GENERAL / "best_model.zip").q_net.state_dict()
    for key, value in model.q_net.state_dict().items():
        assert torch.equal(value, shipped[key])
        assert torch.equal(model.q_net_target.state_dict()[key], shipped[key])
    other = build_dqn(cfg, dict(arch_kwargs("local"), channels=8), seed=0)
    with pytest.raises(ValueError, match="network differs"):
        copy_q_network(other, GENERAL)


def test_a_tiny_city_fine_tuning_runs_and_records_its_start(train_in_process, tmp_path):
    run_dir = tmp_path / "run"
    code, out, err = train_in_process(
        "--setting", "general", "--method", "teacher", "--n-jobs", "1", "--max-minutes", "0.05",
        "--mun", "altitude_m=120", "--init-model", str(GENERAL), "--run-dir", str(run_dir),
        "--params", "radio_maps=[etoile,florence]", "first_round_uds=2", "uds_per_round=2", "gradient_steps=1",
        "batch_size=8", "n_val_uds=2", "n_uavs=[5]", "eval_every_s=1")
    assert code == 0, err
    assert "over etoile, florence (radio maps at 120 m)" in out
    recorded = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert recorded["init_model"].endswith("models/general/best_model.zip")
    assert recorded["hyperparams"]["radio_maps"] == ["etoile", "florence"]
    assert recorded["mun"]["altitude_m"] == 120.0
    assert (run_dir / "best_model.zip").is_file() and (run_dir / "evaluations.jsonl").is_file()


def test_init_model_is_a_teacher_guided_runs_option(train_in_process, tmp_path):
    code, _, err = train_in_process("--setting", "setting1", "--init-model", str(GENERAL),
                                    "--total-timesteps", "10", "--tensorboard-log", str(tmp_path))
    assert code == 2 and "--init-model=" in err and "--method teacher" in err


def test_scenarios_keep_the_models_observation_fields():
    cfg = dataclasses.replace(_general_cfg(), local_radius=6)
    for scene in training_scenarios(cfg, ImitationConfig(radio_maps=TRAINING_SCENES)):
        assert scene.local_radius == 6 and scene.observation == "local"
        assert np.isclose(scene.altitude_m, 120.0)


@pytest.mark.parametrize("value, match", [("x", "--city-altitudes='x'"), ("200", "200")])
def test_city_altitudes_refuse_a_bad_value_or_one_without_tables(value, match, capsys):
    from sb3_mun.cli.evaluate import main

    assert main(["--cities", "--city-scenes", "etoile", "--city-altitudes", value, "--city-n-uds", "2"]) == 2
    assert match in capsys.readouterr().err
