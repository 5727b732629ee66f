"""Evaluation results that do not depend on how they are computed: greedy moves independent of
the torch thread count, the batch and the memory layout (near ties of the float32 Q-values
decided in float64), the committed baseline placements equal to a recomputation, and
committed results free of the paths of the machine that made them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from sb3_mun.evaluation.cells import model_cell_cfg
from sb3_mun.evaluation.loading import load_models
from sb3_mun.evaluation.rollout import rollout_many, start_positions_for
from sb3_mun.evaluation.benchmarks.ud import benchmark_cells, default_cells
from sb3_mun.placements.cache import BASELINES, BaselineCache, baseline_cache_names, baseline_placements
from sb3_mun.placements.committed import COMMITTED_DIR, CommittedPlacements, read_cell, write_cell
from sb3_mun.policies.greedy import float64_q_net, near_ties, stable_greedy
from sb3_mun.policies.symmetry import SymmetrizedPolicy

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ROOT / "models" / "setting123_hm" / "best_model.zip"
#: benchmark UDs where ``setting123_hm`` meets a float32 near tie (top-2 gap of one ulp):
#: (family, UAVs, UD index)
NEAR_TIE_UDS = (("ring", 6, 42), ("cluster_grid", 6, 57), ("oversize_hotspot", 6, 13), ("street_grid", 3, 54))


@pytest.fixture
def torch_threads():
    before = torch.get_num_threads()
    yield torch.set_num_threads
    torch.set_num_threads(before)


def test_stable_greedy_decides_only_near_ties_exactly():
    q = torch.tensor([[1.0, 2.0, 0.0], [5.0, 5.0 + 1e-6, 4.0], [-3.0, -1.0, -2.0]])
    assert near_ties(q).tolist() == [False, True, False]
    asked = []

    def exact(rows):
        asked.append(rows.tolist())
        return torch.tensor([[0.0, -1.0, 0.0]], dtype=torch.float64)  # says move 0 wins

    assert stable_greedy(q, exact).tolist() == [1, 0, 1]
    assert asked == [[1]]
    assert near_ties(torch.zeros((2, 1))).tolist() == [False, False]  # one move: no tie


def test_float64_copy_follows_the_weights():
    net = torch.nn.Sequential(torch.nn.Linear(3, 2))
    exact = float64_q_net(net)
    first = exact.network()
    assert exact.network() is first and first[0].weight.dtype == torch.float64
    with torch.no_grad():
        net[0].weight.add_(1.0)  # an in-place update (an optimizer step, load_state_dict)
    second = exact.network()
    assert second is not first and torch.equal(second[0].weight, net[0].weight.double())
    assert float64_q_net(net) is exact


@pytest.mark.skipif(not SHIPPED.exists(), reason="no shipped models")
@pytest.mark.parametrize("family,n_uavs,ud", NEAR_TIE_UDS)
def test_episodes_do_not_depend_on_threads_batch_or_layout(family, n_uavs, ud, torch_threads):
    """UD ``ud`` alone, and in a batch with eight others, at 1 and 2 torch threads, in both
    memory layouts: the same episode; and the committed benchmark's per-UD value."""
    model = load_models([SHIPPED])[0]
    cell = benchmark_cells([family], [n_uavs])[0]
    cfg = model_cell_cfg(model.cfg, cell.cfg)
    others = [i for i in range(8) if i != ud] + [ud]
    runs = []
    for threads in (1, 2):
        torch_threads(threads)
        for fast_layout in (True, False):
            alone = rollout_many(model.model, cfg, [cell.uds[ud]], [start_positions_for(cfg, 0, ud)],
                                 seed=ud, fast_layout=fast_layout)[0]
            batch = rollout_many(model.model, cfg, [cell.uds[i] for i in others],
                                 [start_positions_for(cfg, 0, i) for i in others],
                                 fast_layout=fast_layout)[-1]
            runs += [alone, batch]
    for episode in runs[1:]:
        assert np.array_equal(episode.positions, runs[0].positions)
    results = json.loads((ROOT / "results" / "ud_benchmark.json").read_text())
    row = next(r for r in results["rows"] if r["name"] == "setting123_hm")
    assert row["cells"][f"{family}/{n_uavs}"]["per_ud"][ud] == runs[0].final_served


@pytest.mark.skipif(not SHIPPED.exists(), reason="no shipped models")
def test_symmetrised_episodes_do_not_depend_on_threads_or_batch(torch_threads):
    model = load_models([SHIPPED])[0]
    cell = benchmark_cells(["ring"], [6])[0]
    cfg = model_cell_cfg(model.cfg, cell.cfg)
    policy = SymmetrizedPolicy(model.model)
    idx = [40, 41, 42]
    runs = []
    for threads in (1, 2):
        torch_threads(threads)
        together = rollout_many(policy, cfg, [cell.uds[i] for i in idx],
                                [start_positions_for(cfg, 0, i) for i in idx])
        alone = [rollout_many(policy, cfg, [cell.uds[i]], [start_positions_for(cfg, 0, i)])[0] for i in idx]
        runs.append([e.positions for e in together])
        runs.append([e.positions for e in alone])
    for other in runs[1:]:
        assert all(np.array_equal(a, b) for a, b in zip(other, runs[0]))


# ------------------------------------------------------------------ committed placements
def test_committed_placements_cover_the_default_evaluation_and_the_scale_benchmark():
    from sb3_mun.evaluation.benchmarks.scale import default_scale_cells, scale_restarts

    committed = CommittedPlacements()
    cells = [(stem, cell, 20) for stem, cell in default_cells()]
    cells += [(stem, cell, scale_restarts(cell.cfg)) for stem, cell in default_scale_cells()]
    assert {p.stem for p in COMMITTED_DIR.glob("*.npz")} == {stem for stem, _, _ in cells}
    for _, cell, restarts in cells:
        names = baseline_cache_names(max_restarts=restarts)
        for users in cell.uds:
            key = BaselineCache.key(users, cell.cfg)
            for row in BASELINES:
                entry = committed.get(key, names[row])
                assert entry is not None and np.asarray(entry["positions"]).shape == (cell.cfg.n_uavs, 2)


@pytest.mark.parametrize("stem,uds", [("table2_teS1", [0, 1]), ("table2_trS3", [0]),
                                      ("benchmark_spiral_2", [0, 1]), ("benchmark_ring_6", [42])])
def test_committed_placements_equal_a_recomputation(stem, uds):
    cell = dict(default_cells())[stem]
    names = baseline_cache_names()
    committed = CommittedPlacements()
    base = baseline_placements(cell.cfg, [cell.uds[i] for i in uds], None, budget_s=float("inf"))
    for j, i in enumerate(uds):
        key = BaselineCache.key(cell.uds[i], cell.cfg)
        for row in BASELINES:
            entry, new = committed.get(key, names[row]), base[row]["entries"][j]
            assert entry["served"] == new["served"] and entry["positions"] == new["positions"], (row, i)
            if row == "best known":
                assert (entry["method"], entry["optimal"], entry["restarts"]) == \
                    (new["method"], new["optimal"], new["restarts"])


def test_the_cache_reads_committed_placements_first(tmp_path):
    stem, cell = default_cells()[0]
    users = cell.uds[0]
    cache = BaselineCache(tmp_path / "cache")
    base = baseline_placements(cell.cfg, [users], cache)
    assert cache.misses == 0 and cache.committed_hits == cache.hits == len(BASELINES)
    assert not (tmp_path / "cache").exists()  # nothing copied into the disk cache
    own = BaselineCache(tmp_path / "cache", committed_dir=None)
    again = baseline_placements(cell.cfg, [users], own, budget_s=float("inf"))
    assert own.misses == len(BASELINES) and own.committed_hits == 0
    for row in BASELINES:
        assert base[row]["served"].tolist() == again[row]["served"].tolist()
    off = BaselineCache(tmp_path / "cache", enabled=False)
    assert off.get(users, cell.cfg, baseline_cache_names()["K-means"]) is None


def test_committed_cell_round_trip_and_refusals(tmp_path):
    entries = {"K-means": [{"positions": [[0, 1], [2, 3]], "served": 7}],
               "best known": [{"positions": [[4, 5], [6, 10]], "served": 9, "method": "local",
                               "optimal": False, "upper_bound": 12, "restarts": 20, "complete": True}]}
    key = "ab" * 32
    path = write_cell(tmp_path / "c.npz", [key], ["km", "bk"], ["K-means", "best known"], entries)
    back = read_cell(path)
    assert back[key]["km"] == entries["K-means"][0]
    assert back[key]["bk"] == entries["best known"][0]
    assert CommittedPlacements(tmp_path).get(key, "bk")["served"] == 9
    assert CommittedPlacements(tmp_path / "missing").get(key, "bk") is None
    entries["best known"][0]["complete"] = False
    with pytest.raises(ValueError, match="cut short"):
        write_cell(tmp_path / "d.npz", [key], ["km", "bk"], ["K-means", "best known"], entries)
    (tmp_path / "broken.npz").write_bytes(b"not a zip")
    assert CommittedPlacements(tmp_path).get(key, "km")["served"] == 7  # the broken file is skipped


# ------------------------------------------------------------------ committed paths
def _strings(value):
    if isinstance(value, dict):
        for v in value.values():
            yield from _strings(v)
    elif isinstance(value, list):
        for v in value:
            yield from _strings(v)
    elif isinstance(value, str):
        yield value


@pytest.mark.parametrize("name", ["table2.json", "ud_benchmark.json", "ud_benchmark_ablation.json"])
def test_committed_results_hold_relative_paths_only(name):
    """Repository-relative paths; the shipped models' exist, and the compared runs' folders
    (their configs and evaluations; their models are not in the repository)."""
    results = json.loads((ROOT / "results" / name).read_text())
    for row in results["rows"]:
        for field in ("path", "run_dir"):
            if row.get(field):
                assert not Path(row[field]).is_absolute(), (row["name"], field, row[field])
                if field == "run_dir" or row[field].startswith("models/"):
                    assert (ROOT / row[field]).exists(), (row["name"], field, row[field])
    absolute = [s for s in _strings(results) if s.startswith(("/", "~")) or s[1:3] in (":\\", ":/")]
    assert not absolute


def test_portable_path(tmp_path, monkeypatch):
    from sb3_mun.common.files import portable_path

    (tmp_path / "a" / "b").mkdir(parents=True)
    assert portable_path(tmp_path / "a" / "b", [tmp_path]) == "a/b"
    assert portable_path(tmp_path, [tmp_path]) == "."
    assert portable_path(tmp_path / "a", [tmp_path / "x", tmp_path / "a"]) == "."
    assert portable_path(tmp_path / "a", [tmp_path / "x"]) == (tmp_path / "a").resolve().as_posix()
    monkeypatch.chdir(tmp_path / "a")
    assert portable_path("b") == "b" and portable_path(tmp_path / "a" / "b") == "b"


@pytest.mark.skipif(not (ROOT / "models" / "setting1_hm").exists(), reason="no shipped models")
@pytest.mark.parametrize("where", ["repository", "elsewhere"])
def test_results_record_repository_relative_model_paths(where, tmp_path, monkeypatch):
    from sb3_mun.evaluation.cells import make_cells
    from sb3_mun.evaluation.loop import evaluate

    monkeypatch.chdir(ROOT if where == "repository" else tmp_path)
    models = load_models([ROOT / "models" / "setting1_hm"])
    results, _ = evaluate(models, make_cells(["setting1"], ["test"], 1), symmetrize=False,
                          cache=BaselineCache(tmp_path / "cache"))
    row = next(r for r in results["rows"] if r["name"] == "setting1_hm")
    assert (row["path"], row["run_dir"]) == ("models/setting1_hm/best_model.zip", "models/setting1_hm")


@pytest.mark.skipif(not (ROOT / "models" / "setting1_hm").exists(), reason="no shipped models")
def test_cells_shared_out_over_processes_give_the_same_results(tmp_path):
    """evaluate(n_jobs=2) loads the models in two workers and gives exactly the one-process
    results, episodes and cache counts."""
    from sb3_mun.evaluation.cells import make_cells
    from sb3_mun.evaluation.loop import evaluate

    models = load_models([ROOT / "models" / "setting1_hm"])
    cells = make_cells(["setting1", "setting2"], ["test"], 2) + make_cells(["setting1"], ["train"], 1)
    runs = {}
    for n_jobs in (1, 2):
        cache = BaselineCache(tmp_path / f"cache{n_jobs}")
        results, raw = evaluate(models, cells, symmetrize=True, kmeans_start=True, cache=cache, n_jobs=n_jobs)
        runs[n_jobs] = results, raw, (cache.hits, cache.misses)
    (one, raw1, counts1), (two, raw2, counts2) = runs[1], runs[2]
    assert one["rows"] == two["rows"] and one["columns"] == two["columns"]
    assert list(two["columns"]) == ["teS1", "teS2", "trS1"]
    assert counts1 == counts2 and counts2[0] > 0
    for col in raw1.episodes:
        for name, eps in raw1.episodes[col].items():
            assert all(np.array_equal(a.positions, b.positions) for a, b in zip(eps, raw2.episodes[col][name]))


@pytest.mark.parametrize("stem,uds", [("scale_uniform_11_8", [0]), ("scale_spiral_21_12", [3])])
def test_committed_scale_placements_equal_a_recomputation(stem, uds):
    from sb3_mun.evaluation.benchmarks.scale import default_scale_cells, scale_restarts

    cell = dict(default_scale_cells())[stem]
    restarts = scale_restarts(cell.cfg)
    names = baseline_cache_names(max_restarts=restarts)
    committed = CommittedPlacements()
    base = baseline_placements(cell.cfg, [cell.uds[i] for i in uds], None, budget_s=float("inf"),
                               max_restarts=restarts)
    for j, i in enumerate(uds):
        key = BaselineCache.key(cell.uds[i], cell.cfg)
        for row in BASELINES:
            entry, new = committed.get(key, names[row]), base[row]["entries"][j]
            assert entry["served"] == new["served"] and entry["positions"] == new["positions"], (row, i)
