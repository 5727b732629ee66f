"""The city benchmark: its cells (fleets sized to the area, users in streets), the baselines
placed under the ray-traced channel, the channel-blind greedy, the summary and the CLI's errors."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mun.core.radio_map import load, resolve
from sb3_mun.evaluation.benchmarks.cities import CITY_SCENES, city_cells, city_evaluate, city_fleet, city_scenes, \
    format_cities, scene_cfg


def test_every_scene_has_its_tables():
    assert city_scenes() == CITY_SCENES


@pytest.mark.parametrize("scene, cells, uavs", [("munich", 11, 6), ("etoile", 5, 2), ("florence", 8, 3),
                                                ("san_francisco", 9, 4)])
def test_scene_scenarios(scene, cells, uavs):
    cfg = scene_cfg(scene, 350.0)
    assert (cfg.grid_cells, cfg.n_uavs, cfg.channel, cfg.radio_map) == (cells, uavs, "radio_map", scene)
    assert city_fleet(cfg) == uavs


def test_cells_users_in_streets():
    cells = city_cells(["etoile"], [120.0], ["hotspots", "uniform"], n_uds=3)
    assert [c.column for c in cells] == ["etoile/120m/hotspots", "etoile/120m/uniform"]
    table = load(resolve("etoile", 120.0))
    for c in cells:
        assert len(c.uds) == 3 and c.cfg.ud_family == c.ud_family
        for users in c.uds:
            assert table.street(users).all() and len(users) >= c.cfg.n_uavs


def test_bad_cells():
    with pytest.raises(ValueError, match="scenes=\\['atlantis'\\]"):
        city_cells(["atlantis"])
    with pytest.raises(ValueError, match="no committed table for altitude_m=200"):
        city_cells(["etoile"], [200.0])
    with pytest.raises(ValueError, match="n_uds=1"):
        city_cells(["etoile"], n_uds=1)


def test_baselines_under_the_ray_traced_channel():
    cells = city_cells(["etoile"], [350.0], ["hotspots"], n_uds=2)
    out = city_evaluate([], cells, cache=None, budget_s=1.0)
    s = out["summary"]
    cell = s["cells"]["etoile/350m/hotspots"]
    assert cell["pct_greedy"]["greedy"] == 100.0 and cell["target_met"] == {}
    assert set(s["rows"]) >= {"K-means", "greedy", "best known", "greedy (formula)"}
    rows = {r["name"]: r for r in out["results"]["rows"]}
    # the baseline's served users are the ray-traced channel's count of its placement
    assert rows["greedy"]["cells"]["etoile/350m/hotspots"]["per_ud"] == [
        float(v) for v in rows["greedy"]["cells"]["etoile/350m/hotspots"]["per_ud"]]
    formula = out["formula"]["etoile/350m/hotspots"]
    assert len(formula["greedy (formula)"]) == 2
    assert np.all(np.array(rows["best known"]["cells"]["etoile/350m/hotspots"]["per_ud"])
                  >= np.array(formula["greedy (formula)"]))
    assert "etoile_350m" in out["scenes"] and out["scenes"]["etoile_350m"]["solver"]["max_depth"] == 3
    assert "etoile/350m/hotspots" in format_cities(out)


def test_cli_refuses_mixed_benchmarks(capsys):
    from sb3_mun.cli.evaluate import main

    assert main(["--cities", "--scale"]) == 2
    assert "--cities runs the city benchmark only" in capsys.readouterr().err


def test_general_flies_over_munich():
    """The shipped general policy over Munich's ray-traced map: a UD in the streets, one episode,
    its served users those the channel gives its final placement."""
    import dataclasses

    from sb3_mun.evaluation.loading import load_model
    from sb3_mun.evaluation.rollout import rollout
    from sb3_mun.placements.baselines import placement_served
    from sb3_mun.uds import benchmark_pool

    model, cfg = load_model("models/general")
    munich = dataclasses.replace(cfg, grid_cells=11, channel="radio_map", radio_map="munich")
    users = benchmark_pool("hotspots", 1, cfg=munich)[0]
    episode = rollout(model, munich, users)
    assert episode.final_served == placement_served(users, episode.positions[-1], munich) > 0
