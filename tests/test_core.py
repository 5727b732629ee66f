"""The numerical core (sb3_mun.core): no RL library behind it, swappable components, and the
committed results reproduced UD by UD."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numba as nb
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sb3_mun.config import MUNConfig
from sb3_mun.core import MOVES, Action, ChannelParams, MUNModel, StepResult, apply_moves
from sb3_mun.core.channel import RB_INFEASIBLE
from sb3_mun.core.geometry import random_start_positions
from sb3_mun.core.records import pack, record_dtype
from sb3_mun.core.reward import RewardParams
from sb3_mun.uds import paper_pool

ROOT = Path(__file__).resolve().parent.parent
CFG = MUNConfig()
HEAVY = ("pettingzoo", "supersuit", "stable_baselines3", "torch", "gymnasium")


def test_core_heatmap_distributions_and_baselines_import_no_rl_library():
    code = ("import sys\n"
            "import sb3_mun.core, sb3_mun.core.heatmap, sb3_mun.uds, sb3_mun.placements.baselines\n"
            "import sb3_mun.placements.teacher, sb3_mun.common.statistics, sb3_mun.placements.cache, sb3_mun.evaluation.cells\n"
            f"print([m for m in {HEAVY!r} if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_records_pack_into_named_structured_arrays():
    rec = pack(RewardParams.from_config(MUNConfig(alpha1=0.5)))
    assert rec.shape == (1,) and rec.dtype == record_dtype(RewardParams)
    assert rec[0]["alpha1"] == 0.5 and bool(rec[0]["heatmap_mode"]) is True
    assert rec.dtype["heatmap_mode"] == np.bool_ and rec.dtype["cell_m"] == np.float64


def test_actions_and_moves_table():
    assert [a.name for a in Action] == ["UP", "DOWN", "LEFT", "RIGHT", "HOVER"]
    assert MOVES.tolist() == [[0, 1], [0, -1], [-1, 0], [1, 0], [0, 0]]
    pos = np.array([[0, 0], [5, 5], [10, 10]], dtype=np.int64)
    # off the area the move is void: the UAVs stay inside
    assert apply_moves(pos, np.array([Action.DOWN, Action.UP, Action.RIGHT]), 11).tolist() == [[0, 0], [5, 6], [10, 10]]
    assert apply_moves(pos, np.array([Action.LEFT, Action.LEFT, Action.HOVER]), 11).tolist() == [[0, 0], [4, 5], [10, 10]]
    assert apply_moves(pos, np.array([0, 5, 0]), 11).shape == (0, 2)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 6), st.sampled_from(["heatmap", "non_hm"]))
def test_fused_step_equals_the_components_one_by_one(seed, n_uavs, mode):
    """The fused kernel of the default components and their separate calls agree exactly."""
    cfg = MUNConfig(n_uavs=n_uavs, reward_mode=mode)
    rng = np.random.default_rng(seed)
    users = paper_pool(["setting1"], "test", 3, seed=0)[seed % 3]
    pos = random_start_positions(rng, n_uavs, cfg.grid_m)
    fused = MUNModel(cfg)
    split = MUNModel(cfg)
    split.fused = False
    a, b = fused.evaluate(users, pos), split.evaluate(users, pos)
    for x, y in zip(a, b):
        assert np.array_equal(np.asarray(x), np.asarray(y))
    assert isinstance(a, StepResult) and a.obs.shape == (n_uavs, 3, cfg.grid_m, cfg.grid_m)
    # the paper's constraints: a user on at most one UAV, RB budgets, served counts consistent
    assert a.served.sum() == a.served_total == int((a.serving >= 0).sum())
    for i in range(n_uavs):
        assert a.rbs[a.serving == i].sum() <= cfg.n_rb
    assert np.all(a.rbs[a.serving < 0] == 0)


@nb.njit
def _ideal_link(users_xy, uavs_xy, p):
    """A channel where every covered user needs exactly one RB (no path loss, no interference)."""
    n_users, n_uavs = users_xy.shape[0], uavs_xy.shape[0]
    covers = np.zeros((n_users, n_uavs), dtype=np.bool_)
    gain = np.ones((n_users, n_uavs))
    sinr = np.zeros((n_users, n_uavs))
    need = np.full((n_users, n_uavs), RB_INFEASIBLE, dtype=np.int64)
    r = p[0].coverage_radius_m
    for u in range(n_users):
        for i in range(n_uavs):
            dx = users_xy[u, 0] - uavs_xy[i, 0]
            dy = users_xy[u, 1] - uavs_xy[i, 1]
            if dx * dx + dy * dy <= r * r:
                covers[u, i] = True
                sinr[u, i] = 1e9 - i  # ties broken toward the lower UAV index
                need[u, i] = 1
    return covers, gain, sinr, need


class IdealChannel:
    link = staticmethod(_ideal_link)

    @staticmethod
    def params(cfg):
        return pack(ChannelParams.from_config(cfg))


@nb.njit
def _served_only(serving, positions, density, stencil, p):
    n = positions.shape[0]
    served = np.zeros(n, dtype=np.int64)
    for u in range(serving.shape[0]):
        if serving[u] >= 0:
            served[serving[u]] += 1
    return served, served.sum(), 0.0, np.zeros(n), served.astype(np.float64)


class ServedOnlyReward:
    reward = staticmethod(_served_only)

    @staticmethod
    def params(cfg):
        return pack(RewardParams.from_config(cfg))


def test_swapping_the_channel_and_the_reward():
    """Another channel and another reward, passed as components, and nothing else changed:
    hand-computed served users and rewards."""
    cfg = MUNConfig(n_uavs=2, n_rb=3)
    r = cfg.coverage_radius_m
    # UAV 0 at (0, 0) covers 4 users, UAV 1 at (1000, 1000) covers 2; one user out of reach
    users = np.array([[0, 0], [10, 0], [0, 10], [r - 1, 0], [1000, 1000], [990, 1000], [500, 500]], dtype=float)
    pos = np.array([[0, 0], [10, 10]], dtype=np.int64)
    model = MUNModel(cfg, channel=IdealChannel(), reward=ServedOnlyReward())
    assert not model.fused
    step = model.evaluate(users, pos)
    # 1 RB each: UAV 0 admits its 3 best-ranked requests (RB budget 3), UAV 1 both of its users
    assert step.served.tolist() == [3, 2] and step.served_total == 5
    assert step.serving.tolist() == [0, 0, 0, -1, 1, 1, -1]
    assert step.reward.tolist() == [3.0, 2.0]
    # the paper's channel and reward on the same placement differ, through the same call
    paper = MUNModel(cfg).evaluate(users, pos)
    assert paper.reward.tolist() != step.reward.tolist()
    # the env flies the swapped model
    from sb3_mun.envs.mun_env import MUNParallelEnv

    env = MUNParallelEnv(cfg, model=model)
    env.reset(seed=0, options={"users": users, "uav_positions": pos})
    _, rewards, *_ = env.step({"uav_0": int(Action.HOVER), "uav_1": int(Action.HOVER)})
    assert rewards == {"uav_0": 3.0, "uav_1": 2.0}


def test_model_refuses_bad_components():
    with pytest.raises(ValueError, match="a channel component needs"):
        MUNModel(CFG, channel=object())
    with pytest.raises(ValueError, match="cfg must be a MUNConfig"):
        MUNModel({"n_uavs": 3})
    from sb3_mun.envs.mun_env import MUNParallelEnv

    with pytest.raises(ValueError, match="model must be a MUNModel of this env's cfg"):
        MUNParallelEnv(MUNConfig(n_uavs=3), model=MUNModel(MUNConfig(n_uavs=4)))


_TABLE2_ROWS = [r["name"] for r in json.loads((ROOT / "results" / "table2.json").read_text())["rows"]
                if r["kind"] in ("model", "model_symmetrized")]


@pytest.mark.parametrize("row,column", [(r, c) for r in _TABLE2_ROWS for c in ("teS1", "teS3")])
def test_table2_rows_reproduce_per_ud(row, column):
    """The committed Table II (results/table2.json), UD by UD, on the first 15 UDs of a
    3-UAV and a 5-UAV test column, for every model row (plain and symmetrised)."""
    from sb3_mun.evaluation.cells import make_cells, model_cell_cfg
    from sb3_mun.evaluation.loading import load_models
    from sb3_mun.evaluation.rollout import rollout_many
    from sb3_mun.policies.symmetry import SymmetrizedPolicy

    results = json.loads((ROOT / "results" / "table2.json").read_text())
    expected = next(r for r in results["rows"] if r["name"] == row)["cells"][column]["per_ud"][:15]
    network_alone = row.endswith(" (network)")  # a controller's network, refine=False
    name = row.removesuffix(" (network)").removesuffix(" + sym")
    model = load_models([ROOT / "models" / name])[0]
    setting = {"teS1": "setting1", "teS2": "setting2", "teS3": "setting3"}[column]
    cell = make_cells([setting], ["test"], 15)[0]
    policy = SymmetrizedPolicy(model.model) if " + sym" in row else model.model
    episodes = rollout_many(policy, model_cell_cfg(model.cfg, cell.cfg), list(cell.uds),
                            seed=results["protocol"]["seed"], refine=not network_alone)
    assert [e.final_served for e in episodes] == expected


#: benchmark cells of the per-UD check: in-stream and held-out families, few and many UAVs
_BENCHMARK_CELLS = (("hotspots", 2), ("ring", 4), ("spiral", 6), ("street_grid", 3))
_BENCHMARK_ROWS = ("general", "general (network)", "setting123_hm")


@pytest.mark.parametrize("row,cell", [(r, c) for r in _BENCHMARK_ROWS for c in _BENCHMARK_CELLS])
def test_ud_benchmark_rows_reproduce_per_ud(row, cell):
    """The committed UD benchmark (results/ud_benchmark.json), UD by UD, on the first 8 UDs of
    four cells, for the shipped models' rows (the general controller and its network alone; the
    committed file has no symmetrized rows, Table II's test checks those)."""
    from sb3_mun.evaluation.cells import model_cell_cfg
    from sb3_mun.evaluation.loading import load_models
    from sb3_mun.evaluation.rollout import rollout_many
    from sb3_mun.evaluation.benchmarks.ud import benchmark_cells
    from sb3_mun.policies.symmetry import SymmetrizedPolicy

    results = json.loads((ROOT / "results" / "ud_benchmark.json").read_text())
    family, n_uavs = cell
    column = f"{family}/{n_uavs}"
    expected = next(r for r in results["rows"] if r["name"] == row)["cells"][column]["per_ud"][:8]
    network_alone = row.endswith(" (network)")
    model = load_models([ROOT / "models" / row.removesuffix(" (network)").removesuffix(" + sym")])[0]
    bench = benchmark_cells([family], [n_uavs], n_uds=8)[0]
    policy = SymmetrizedPolicy(model.model) if " + sym" in row else model.model
    episodes = rollout_many(policy, model_cell_cfg(model.cfg, bench.cfg), list(bench.uds),
                            seed=results["protocol"]["seed"], refine=not network_alone)
    assert [e.final_served for e in episodes] == expected
