"""Model loading, rollouts, the evaluation table / JSON / CSV, the baseline cache, figures and
the evaluate.py CLI (sb3_mun.evaluation.loop, sb3_mun.evaluation.reports.figures, sb3_mun.cli.evaluate)."""

from __future__ import annotations

import csv
import io
import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

import sb3_mun.evaluation.cells as ce
import sb3_mun.evaluation.loading as mio
import sb3_mun.evaluation.loop as ev
import sb3_mun.evaluation.reports.results as reports
import sb3_mun.evaluation.rollout as ro
import sb3_mun.placements.cache as bc
from sb3_mun.cli import evaluate as evaluate_cli
from sb3_mun.config import MUNConfig
from sb3_mun.evaluation.reports.figures import (
    convergence_figure,
    deployment_figure,
    epoch_means,
    read_scalars,
    trajectory_figure,
)
from sb3_mun.placements.baselines import kmeans_positions, placement_served
from sb3_mun.uds import make_pool, paper_pool

ROOT = Path(__file__).resolve().parent.parent
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module", autouse=True)
def one_torch_thread():
    """Small CPU batches: one torch thread is several times faster than two on a busy
    2-core machine (OpenMP spinning), and the test suite is what keeps it busy."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, one_torch_thread) -> Path:
    """A tiny trained run (config.yaml, final/best model, checkpoint, TensorBoard events)."""
    from sb3_mun.experiment.manager import TrainConfig, train

    path = tmp_path_factory.mktemp("runs") / "tiny_hm"
    train(TrainConfig(["setting1"], run_dir=path, total_timesteps=400, n_envs=1, eval_freq=10**6,
          save_freq=10**6, n_eval_uds=2, progress_bar=False, verbose=0,
          overrides=dict(learning_starts=100, buffer_size=1000, batch_size=16)))
    return path


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    """Every test gets its own baseline cache folder."""
    monkeypatch.setenv("SB3_MUN_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


@pytest.fixture(scope="module")
def loaded(run_dir):
    return mio.load_models([run_dir / "final_model.zip"])


# --------------------------------------------------------------------------- load_model
def test_load_model_reads_the_training_config(run_dir):
    model, cfg = mio.load_model(run_dir / "final_model.zip")
    train_cfg = MUNConfig.from_dict(yaml.safe_load((run_dir / "config.yaml").read_text())["mun"])
    assert cfg == train_cfg
    assert tuple(model.observation_space.shape) == (3, cfg.grid_m, cfg.grid_m)


def test_load_model_from_a_checkpoint_and_a_run_folder(run_dir):
    ckpts = sorted((run_dir / "checkpoints").glob("model_*.zip"))
    assert ckpts, "the training fixture should leave a checkpoint"
    _, cfg = mio.load_model(ckpts[0])  # config.yaml is in the parent folder
    assert cfg.n_uavs == 3
    _, cfg2 = mio.load_model(run_dir)  # a run folder stands for its best/final model
    assert cfg2 == cfg
    assert mio.run_folder(ckpts[0]) == run_dir.resolve()


def test_load_model_errors(run_dir, tmp_path):
    with pytest.raises(FileNotFoundError):
        mio.load_model(tmp_path / "missing.zip")
    junk = tmp_path / "junk.zip"
    junk.write_text("not a model")
    with pytest.raises(ValueError, match="not a model"):
        mio.load_model(junk)
    other_zip = tmp_path / "other.zip"
    with zipfile.ZipFile(other_zip, "w") as zf:
        zf.writestr("hello.txt", "hi")
    with pytest.raises(ValueError, match="not a DQN model"):
        mio.load_model(other_zip)
    # a real model without its config.yaml
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(run_dir / "final_model.zip", alone / "final_model.zip")
    with pytest.raises(ValueError, match="config.yaml"):
        mio.load_model(alone / "final_model.zip")
    # a model whose run was on another grid (9 x 9)
    other = tmp_path / "other_grid"
    other.mkdir()
    shutil.copy(run_dir / "final_model.zip", other / "final_model.zip")
    content = yaml.safe_load((run_dir / "config.yaml").read_text())
    content["mun"].update(grid_cells=8, heatmap_n=81)
    (other / "config.yaml").write_text(yaml.safe_dump(content))
    with pytest.raises(ValueError, match="grid"):
        mio.load_model(other / "final_model.zip")
    # evaluating the genuine model on another grid
    small = MUNConfig(grid_cells=8, heatmap_n=81)
    with pytest.raises(ValueError, match="grid"):
        mio.load_model(run_dir / "final_model.zip", cfg=small)


# --------------------------------------------------------------------------- rollout
class _OscillatingPolicy:
    """A hand-made deterministic policy: each UAV moves +y from an even row and -y from an
    odd one, so an episode settles into a 2-cycle after at most one step."""

    def __init__(self, cfg: MUNConfig) -> None:
        import gymnasium

        m = cfg.grid_m
        self.observation_space = gymnasium.spaces.Box(0.0, 1.0, (3, m, m))
        self.batch_sizes: list = []

    def predict(self, obs, deterministic=True):
        self.batch_sizes.append(len(obs))
        flat = obs[:, 1].reshape(len(obs), -1).argmax(axis=1)  # own position, x-major
        y = flat % obs.shape[-1]
        return np.where(y % 2 == 0, 0, 1), None


def test_stop_on_cycle_fills_in_a_hand_computed_two_cycle():
    from sb3_mun.evaluation.rollout import rollout_many

    cfg = MUNConfig()  # grid_m = 11, T = 30
    top = cfg.grid_m - 1
    starts = [np.array([[0, 2], [5, 7], [3, 3]]), np.array([[1, top], [2, 4], [9, 1]])]
    uds = list(paper_pool(["setting1"], "test", 2))
    for stop in (True, False):
        policy = _OscillatingPolicy(cfg)
        eps = rollout_many(policy, cfg, uds, start_positions=starts, stop_on_cycle=stop)
        # by hand: y=2 -> 3 -> 2 ...; 7 -> 6 -> 7 ...; 3 -> 2 -> 3 ...; y=top (even) cannot
        # move +y and stays; 4 -> 5 -> 4 ...; 1 -> 0 -> 1 ... (x never changes)
        for ep, start in zip(eps, starts):
            assert ep.positions.shape == (cfg.episode_steps + 1, 3, 2)
            assert np.array_equal(ep.positions[:, :, 0], np.repeat(start[None, :, 0], 31, axis=0))
            assert np.array_equal(ep.positions[0::2], np.repeat(start[None], 16, axis=0))
        assert list(eps[0].positions[1, :, 1]) == [3, 6, 2]
        assert list(eps[1].positions[1, :, 1]) == [top, 5, 0]
        for ep in eps:
            assert ep.served_total[0] == placement_served(ep.users_xy, ep.positions[0], cfg)
            assert ep.served_total[1] == placement_served(ep.users_xy, ep.positions[1], cfg)
            assert np.array_equal(ep.served_total[2:], ep.served_total[:-2])  # period 2
            assert ep.final_served == ep.served_total[0]  # T = 30 is even
            assert (ep.serving >= 0).sum() == ep.final_served
        # stopped: steps 1 and 2 were simulated (step 2 repeats the start); else all 30
        assert policy.batch_sizes == ([6, 6] if stop else [6] * cfg.episode_steps)


def test_stop_on_cycle_is_ignored_under_random_resource_blocks():
    from sb3_mun.evaluation.rollout import rollout_many

    cfg = MUNConfig(rb_model="random")
    policy = _OscillatingPolicy(cfg)
    rollout_many(policy, cfg, list(paper_pool(["setting1"], "test", 2)), stop_on_cycle=True)
    assert policy.batch_sizes == [6] * cfg.episode_steps


def test_rollout_is_reexported_and_deterministic(loaded):
    m = loaded[0]
    assert ro.rollout is not None and ro.Episode is not None
    users = paper_pool(["setting1"], "test", 1)[0]
    ep = ro.rollout(m.model, m.cfg, users, seed=0)
    assert isinstance(ep, ro.Episode)
    T, I = m.cfg.episode_steps, m.cfg.n_uavs
    assert ep.positions.shape == (T + 1, I, 2)
    assert ep.served_total.shape == (T + 1,)
    assert ep.final_served == ep.served_total[-1]
    again = ro.rollout(m.model, m.cfg, users, seed=0)
    assert np.array_equal(ep.positions, again.positions)
    start = kmeans_positions(users, m.cfg)
    ep_k = ro.rollout(m.model, m.cfg, users, start_positions=start)
    assert np.array_equal(ep_k.positions[0], start)
    assert ep_k.served_total[0] == placement_served(users, start, m.cfg)


def test_a_three_uav_model_plays_five_uavs(loaded):
    m = loaded[0]
    cfg5 = ce.model_cell_cfg(m.cfg, MUNConfig.preset("setting3"))
    users = make_pool(cfg5, 1, 0, "test")[0]
    ep = ro.rollout(m.model, cfg5, users)
    assert ep.positions.shape == (cfg5.episode_steps + 1, 5, 2)



def _conv_weights(model):
    return [p for p in model.policy.parameters() if p.dim() == 4]


def test_channels_last_rollouts_play_the_same_episodes_and_restore_the_layout(loaded):
    import torch

    from sb3_mun.evaluation.rollout import channels_last, rollout_many
    from sb3_mun.policies.symmetry import SymmetrizedPolicy

    m = loaded[0]
    uds = list(paper_pool(["setting1"], "test", 4))
    for policy in (m.model, SymmetrizedPolicy(m.model)):
        with channels_last(policy):  # found through SymmetrizedPolicy.model too
            weights = _conv_weights(m.model)
            assert all(p.is_contiguous(memory_format=torch.channels_last) for p in weights)
            assert not all(p.is_contiguous() for p in weights)  # 1x1 kernels are both
        assert all(p.is_contiguous() for p in _conv_weights(m.model))
        fast = rollout_many(policy, m.cfg, uds, fast_layout=True)
        slow = rollout_many(policy, m.cfg, uds, fast_layout=False)
        for a, b in zip(fast, slow):
            assert np.array_equal(a.positions, b.positions)
            assert np.array_equal(a.served_total, b.served_total)
        assert all(p.is_contiguous() for p in _conv_weights(m.model))
    # a model already in another layout is left as it is, and objects without a policy pass
    m.model.policy.to(memory_format=torch.channels_last)
    try:
        with channels_last(m.model):
            pass
        assert all(p.is_contiguous(memory_format=torch.channels_last) for p in _conv_weights(m.model))
    finally:
        m.model.policy.to(memory_format=torch.contiguous_format)
    with channels_last(object()):
        pass

# --------------------------------------------------------------------------- evaluation
@pytest.fixture(scope="module")
def small_eval(loaded, tmp_path_factory):
    cache = bc.BaselineCache(tmp_path_factory.mktemp("cache"))
    cells = ce.make_cells(["setting1", "setting3"], ["train", "test"], n_uds=3)
    results, run = ev.evaluate(loaded, cells, seed=0, kmeans_start=True, symmetrize=True,
                               cache=cache, max_restarts=5)
    return results, run, cache, cells


def test_results_schema_and_row_order(small_eval, loaded):
    results, run, _, _ = small_eval
    name = loaded[0].name
    assert name == "tiny_hm"
    assert results["schema"] == ev.SCHEMA
    assert list(results["columns"]) == ["trS1", "trS3", "teS1", "teS3"]
    assert [r["name"] for r in results["rows"]] == [
        "K-means", name, f"K-means + {name}", f"{name} + sym", f"K-means + {name} + sym",
        "greedy", "best known", "random"]
    kinds = {r["name"]: r["kind"] for r in results["rows"]}
    assert kinds[name] == "model" and kinds[f"K-means + {name}"] == "model_kmeans_start"
    assert kinds[f"{name} + sym"] == "model_symmetrized"
    assert kinds[f"K-means + {name} + sym"] == "model_kmeans_start_symmetrized"
    assert results["protocol"]["symmetrize"] is True
    assert results["columns"]["teS3"]["n_uavs"] == 5
    assert results["columns"]["teS1"]["best_known_method"] == "exhaustive"
    assert results["columns"]["teS3"]["best_known_method"] == "local"
    for r in results["rows"]:
        for col in results["columns"]:
            c = r["cells"][col]
            for key in ("mean", "ci95", "std", "n", "pct_best_known", "wins", "ties", "losses", "per_ud"):
                assert key in c
            assert c["n"] == 3 and len(c["per_ud"]) == 3
            assert c["mean"] == pytest.approx(np.mean(c["per_ud"]))
    rows = {r["name"]: r for r in results["rows"]}
    for col in results["columns"]:
        best = np.array(rows["best known"]["cells"][col]["per_ud"])
        for other in ("K-means", "greedy", "random", name, f"{name} + sym"):
            assert np.all(best >= np.array(rows[other]["cells"][col]["per_ud"]))
        assert rows["best known"]["cells"][col]["pct_best_known"] == pytest.approx(100.0)
        assert rows["K-means"]["cells"][col]["ties"] == 3
        assert "episode_mean" in rows[name]["cells"][col]
    json.dumps(results)  # serialisable


def test_same_uds_as_the_training_pools(small_eval):
    _, _, _, cells = small_eval
    cell = next(c for c in cells if c.column == "teS1")
    assert np.array_equal(cell.uds, paper_pool(["setting1"], "test", 75)[:3])


def test_table_layout(small_eval, loaded):
    results, *_ = small_eval
    table = reports.format_table(results)
    for token in ("K-means", loaded[0].name, "greedy", "best known", "trS1", "teS3", "±",
                  "% of best known", "W/T/L vs K-means"):
        assert token in table
    lines = table.splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("Final served"))
    assert lines[first + 2].startswith("K-means")


def test_json_and_csv_writers(small_eval, tmp_path):
    results, *_ = small_eval
    json_path, csv_path = reports.write_results(results, tmp_path / "out")
    assert json.loads(json_path.read_text()) == json.loads(json.dumps(results))
    rows = list(csv.DictReader(io.StringIO(csv_path.read_text())))
    assert tuple(rows[0]) == reports.CSV_FIELDS
    assert len(rows) == len(results["rows"]) * len(results["columns"])
    km = next(r for r in rows if r["row"] == "K-means" and r["column"] == "teS1")
    ref = results["rows"][0]["cells"]["teS1"]
    assert float(km["mean"]) == pytest.approx(ref["mean"], abs=1e-4)


def test_baseline_cache_round_trip(small_eval, loaded):
    results, run, cache, cells = small_eval
    files = list((cache.folder / "baselines").rglob("*.json"))
    assert len(files) == sum(len(c.uds) for c in cells)
    again = bc.BaselineCache(cache.folder)
    results2, _ = ev.evaluate(loaded, cells[:1], cache=again, max_restarts=5)
    assert again.misses == 0 and again.hits == len(bc.BASELINES) * len(cells[0].uds)
    col = cells[0].column
    first = {r["name"]: r["cells"][col]["per_ud"] for r in results["rows"]}
    second = {r["name"]: r["cells"][col]["per_ud"] for r in results2["rows"]}
    assert set(second) < set(first)  # no K-means-start row this time
    for name, values in second.items():
        assert first[name] == values
    # a corrupt entry is recomputed, not trusted (the committed placements left out: these
    # UDs are among the default evaluation's)
    key = bc.BaselineCache.key(cells[0].uds[0], cells[0].cfg)
    (cache.folder / "baselines" / key[:2] / f"{key}.json").write_text("{broken")
    fresh = bc.BaselineCache(cache.folder, committed_dir=None)
    base = bc.baseline_placements(cells[0].cfg, cells[0].uds[:1], fresh, max_restarts=5)
    assert fresh.misses == len(bc.BASELINES)
    assert base["best known"]["served"][0] == run.baselines[cells[0].column]["best known"]["served"][0]


def test_cache_folder_from_environment(private_cache):
    assert bc.cache_dir() == private_cache
    assert bc.BaselineCache().folder == private_cache


def test_cache_key_depends_on_ud_and_config():
    cfg = MUNConfig.preset("setting1")
    users = make_pool(cfg, 2, 0, "test")
    k = bc.BaselineCache.key(users[0], cfg)
    assert k == bc.BaselineCache.key(users[0].copy(), cfg)
    assert k != bc.BaselineCache.key(users[1], cfg)
    assert k != bc.BaselineCache.key(users[0], MUNConfig.preset("setting1", n_uavs=4))
    assert k != bc.BaselineCache.key(users[0], MUNConfig.preset("setting1", rb_model="random"))
    # fields that do not change a placement do not change the key
    assert k == bc.BaselineCache.key(users[0], MUNConfig.preset("setting1", reward_mode="non_hm"))


def test_make_cells_options_and_errors():
    cells = ce.make_cells(["setting2"], ["test"], n_uds=2, ud_family="ring", n_uavs=4)
    assert [c.column for c in cells] == ["teS2"]
    assert cells[0].cfg.ud_family == "ring" and cells[0].cfg.n_uavs == 4
    assert cells[0].uds.shape == (2, 100, 2)
    val = ce.make_cells(["setting1", "setting3"], ["val"], n_uds=2)
    assert [c.column for c in val] == ["vaS1", "vaS3"]
    assert np.array_equal(val[0].uds, make_pool(MUNConfig.preset("setting1"), 2, 0, "val"))
    assert ce.column_name("setting2", "train") == "trS2"
    with pytest.raises(ValueError, match="pool='dev'"):
        ce.column_name("setting1", "dev")
    for kwargs, field in [(dict(settings=["setting9"]), "setting"), (dict(pools=["dev"]), "pool"),
                          (dict(n_uds=0), "n_uds"), (dict(ud_family="moon"), "ud_family")]:
        with pytest.raises(ValueError, match=field):
            ce.make_cells(**kwargs)


# --------------------------------------------------------------------------- figures
def test_figures_are_written(small_eval, loaded, tmp_path):
    from sb3_mun.evaluation.reports.figures import evaluation_figures

    _, run, _, _ = small_eval
    one = ev.EvalRun([c for c in run.cells if c.column == "trS3"], run.baselines, run.episodes)
    written = evaluation_figures(one, loaded, tmp_path)
    names = {p.name for p in written}
    assert names == {"deployment_trS3.png", "trajectory_trS3_tiny_hm.png",
                     "trajectory_trS3_tiny_hm_kmeans-start.png", "convergence_tiny_hm.png"}
    for p in written:
        assert p.read_bytes()[:8] == PNG
    assert not list(tmp_path.glob(".*tmp*")), "no temporary files left behind"


def test_figures_drawn_in_processes_are_the_same_files(small_eval, loaded, tmp_path):
    from sb3_mun.evaluation.reports.figures import evaluation_figures

    _, run, _, _ = small_eval
    two = ev.EvalRun(run.cells[:2], run.baselines, run.episodes)
    here = evaluation_figures(two, loaded, tmp_path / "here")
    there = evaluation_figures(two, loaded, tmp_path / "there", n_jobs=2)
    assert [p.name for p in here] == [p.name for p in there] and len(here) >= 5
    for a, b in zip(here, there):
        assert a.stat().st_size > 0 and b.stat().st_size > 0


def test_single_figures(run_dir, loaded, tmp_path):
    m = loaded[0]
    users = paper_pool(["setting1"], "test", 1)[0]
    ep = ro.rollout(m.model, m.cfg, users)
    p1 = deployment_figure(m.cfg, users, [("K-means", kmeans_positions(users, m.cfg)),
                                          ("model", ep.positions[-1])], tmp_path / "dep.png")
    p2 = trajectory_figure(m.cfg, ep, tmp_path / "traj.png")
    p3 = convergence_figure(run_dir, tmp_path / "conv.png")
    for p in (p1, p2, p3):
        assert p is not None and p.read_bytes()[:8] == PNG
    scalars = read_scalars(run_dir, ["connectivity/served_final", "no/such_tag"])
    assert "connectivity/served_final" in scalars and "no/such_tag" not in scalars
    assert convergence_figure(tmp_path, tmp_path / "none.png") is None  # no events here
    mean, std = epoch_means(np.arange(5.0), 2)
    assert np.allclose(mean, [0.5, 2.5, 4.0]) and np.allclose(std, [0.5, 0.5, 0.0])


# --------------------------------------------------------------------------- CLI
def test_cli_end_to_end(run_dir, tmp_path, capsys):
    cli = evaluate_cli
    out = tmp_path / "out"
    rc = cli.main(["--model", str(run_dir / "final_model.zip"), "--setting", "setting1",
                   "--pool", "test", "--n-uds", "2", "--out", str(out), "--kmeans-start",
                   "--ud", "line", "--n-uavs", "4"])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "teS1" in printed and "K-means + tiny_hm" in printed and "best known" in printed
    assert "tiny_hm + sym" in printed and "K-means + tiny_hm + sym" in printed
    results = json.loads((out / "results.json").read_text())
    assert results["protocol"]["ud_family"] == "line" and results["protocol"]["n_uavs"] == [4]
    assert (out / "results.csv").is_file()
    assert (out / "deployment_teS1.png").read_bytes()[:8] == PNG


def test_cli_default_out_is_a_new_folder_per_call(run_dir, tmp_path, monkeypatch, capsys):
    """evaluations/<first model's run folder>/, then <...>_1: an evaluation never overwrites
    another; --out on earlier results needs --overwrite."""
    cli = evaluate_cli
    monkeypatch.chdir(tmp_path)
    args = ["--model", str(run_dir / "final_model.zip"), "--setting", "setting2", "--pool", "train",
            "--n-uds", "1", "--no-figures"]
    assert cli.main(args) == 0 and cli.main(args) == 0
    first, second = tmp_path / "evaluations" / "tiny_hm", tmp_path / "evaluations" / "tiny_hm_1"
    assert (first / "results.json").is_file() and (second / "results.json").is_file()
    assert not (run_dir / "evaluation").exists()
    before = (first / "results.json").stat().st_ino
    capsys.readouterr()
    assert cli.main(args + ["--out", str(first)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "already holds results.json: pass --overwrite" in err
    assert (first / "results.json").stat().st_ino == before
    assert cli.main(args + ["--out", str(first), "--overwrite"]) == 0
    assert (first / "results.json").stat().st_ino != before  # replaced (atomically: a new file)
    before = (first / "results.json").stat().st_ino
    assert cli.main(args + ["--overwrite"]) == 0  # without --out: evaluations/tiny_hm/ itself
    assert (first / "results.json").stat().st_ino != before
    assert not (tmp_path / "evaluations" / "tiny_hm_2").exists()


def test_help_states_each_default_once_and_abbreviations_are_refused(capsys):
    cli = evaluate_cli
    parser = cli.build_parser()
    formatter = parser._get_formatter()
    texts = {a.option_strings[-1]: formatter._expand_help(a) for a in parser._actions
             if a.option_strings and a.help}
    for name, text in texts.items():
        assert text.count("default:") <= 1 and "(default: None)" not in text, (name, text)
    assert texts["--seed"].endswith("(default: 0)")
    assert "prefix-stable" in texts["--n-uds"] and "75-UD pool)" not in texts["--n-uds"]
    with pytest.raises(SystemExit) as exc:
        cli.build_parser().parse_args(["--n-ud", "2"])
    assert exc.value.code == 2 and "unrecognized arguments" in capsys.readouterr().err


def test_default_out_names_and_gitignore(loaded):
    from sb3_mun.cli.evaluate import default_out_name

    assert default_out_name(loaded, shipped=False) == "tiny_hm"
    assert default_out_name(loaded, shipped=True) == "shipped"
    assert "evaluations/" in (ROOT / ".gitignore").read_text().splitlines()


@pytest.mark.parametrize("n_uavs,message", [(200, "--n-uavs=200: more UAVs than the 121 intersections"),
                                            (101, "--n-uavs=101: more UAVs than the 100 users of setting1")])
def test_cli_too_many_uavs_exit_2_with_one_line(n_uavs, message, run_dir, tmp_path, capsys):
    rc = evaluate_cli.main(["--model", str(run_dir / "final_model.zip"), "--setting", "setting1", "--pool",
                          "test", "--n-uds", "1", "--n-uavs", str(n_uavs), "--out", str(tmp_path / "o")])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err and "Traceback" not in err


def test_deployment_panels_are_laid_out_in_rows_of_four(loaded, tmp_path):
    from PIL import Image

    m = loaded[0]
    users = paper_pool(["setting1"], "test", 1)[0]
    ep = ro.rollout(m.model, m.cfg, users)
    panels = [("K-means", kmeans_positions(users, m.cfg))] + [(f"model {k}", ep.positions[-1], ep.positions)
                                                               for k in range(14)]
    panels.append(("best known", kmeans_positions(users, m.cfg)))
    with Image.open(deployment_figure(m.cfg, users, panels, tmp_path / "grid.png")) as img:
        width, height = img.size
    assert 0.7 < width / height < 1.4  # 4 x 4 panels, not a 16-panel strip
    with Image.open(deployment_figure(m.cfg, users, panels[:3], tmp_path / "row.png")) as img:
        width, height = img.size
    assert width / height > 2  # fewer panels than a row: one row
    with pytest.raises(ValueError, match="columns=0"):
        deployment_figure(m.cfg, users, panels, tmp_path / "bad.png", columns=0)


def test_cli_gif_of_one_episode(run_dir, tmp_path, capsys):
    from PIL import Image

    out = tmp_path / "out"
    rc = evaluate_cli.main(["--model", str(run_dir / "final_model.zip"), "--setting", "setting1", "--pool",
                          "test", "--n-uds", "1", "--no-figures", "--gif", "--out", str(out)])
    assert rc == 0
    gif = out / "episode_teS1_tiny_hm.gif"
    with Image.open(gif) as img:
        assert img.format == "GIF" and img.n_frames == MUNConfig.preset("setting1").episode_steps + 1
    assert not list(out.glob(".*tmp*"))


@pytest.mark.parametrize("make_path", ["missing", "junk", "other_grid"])
def test_cli_load_errors_exit_2_with_one_line(make_path, run_dir, tmp_path, capsys):
    if make_path == "missing":
        path = tmp_path / "nope.zip"
    elif make_path == "junk":
        path = tmp_path / "junk.zip"
        path.write_bytes(b"\x00garbage")
    else:
        folder = tmp_path / "grid8"
        folder.mkdir()
        path = folder / "final_model.zip"
        shutil.copy(run_dir / "final_model.zip", path)
        content = yaml.safe_load((run_dir / "config.yaml").read_text())
        content["mun"].update(grid_cells=8, heatmap_n=81)
        (folder / "config.yaml").write_text(yaml.safe_dump(content))
    rc = evaluate_cli.main(["--model", str(path), "--n-uds", "1"])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and str(path.name) in err


def test_cli_without_shipped_models_exits_2(tmp_path, capsys):
    assert evaluate_cli.main([], models_root=tmp_path / "models") == 2  # no models/ folder here
    assert "no shipped models" in capsys.readouterr().err


def test_cli_process_reports_a_missing_model_without_traceback(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "evaluate.py"), "--model",
                           str(tmp_path / "missing.zip")], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().startswith("evaluate.py: error:")


@pytest.mark.parametrize("extra, sym", [([], False), (["--benchmark-symmetrize"], True)])
def test_cli_benchmark_symmetrized_rows_only_on_request(extra, sym, tmp_path, capsys):
    root = Path(__file__).resolve().parents[1]
    rc = evaluate_cli.main(["--benchmark-only", "--benchmark-families", "ring", "--benchmark-n-uavs", "2",
                            "--benchmark-n-uds", "2", "--n-jobs", "1", "--out", str(tmp_path / "out"), *extra],
                           models_root=root / "models")
    assert rc == 0
    rows = [r["name"] for r in json.loads((tmp_path / "out" / "benchmark" / "results.json").read_text())["rows"]]
    assert ("general + sym" in rows) == sym and "general" in rows and "K-means + general" in rows


def test_cli_benchmark_symmetrize_contradicts_no_symmetrize(capsys):
    assert evaluate_cli.main(["--benchmark-symmetrize", "--no-symmetrize"]) == 2
    assert "contradict" in capsys.readouterr().err


def test_retain_freed_memory_is_set_once():
    from sb3_mun.common import memory

    first = memory.retain_freed_memory()
    assert memory.retain_freed_memory() == first
    assert first == sys.platform.startswith("linux")  # glibc here; a no-op elsewhere


def test_share_out_gives_the_costliest_jobs_first_to_the_least_loaded_worker():
    from sb3_mun.common.scheduling import share_out

    # 5 -> a (5), 3 -> b (3), 3 -> b (6), 2 -> a (7), 1 -> b (7)
    assert share_out([1.0, 5.0, 3.0, 3.0, 2.0], 2) == [[1, 4], [2, 3, 0]]
    assert share_out([4.0], 3) == [[0]]  # no empty bins
    assert share_out([], 2) == []
    with pytest.raises(ValueError, match="n_jobs"):
        share_out([1.0], 0)


def test_a_progress_bar_over_the_cells_unless_asked_not_to(loaded, capsys, monkeypatch):
    cells = ce.make_cells(["setting1"], ["test"], n_uds=2)
    ev.evaluate(loaded, cells, max_restarts=2, progress=True)
    assert "cells" in capsys.readouterr().err
    ev.evaluate(loaded, cells, max_restarts=2, progress=False)
    assert "cells" not in capsys.readouterr().err
    monkeypatch.setattr(ev, "PROGRESS", False)  # what --no-progress-bar sets
    ev.evaluate(loaded, cells, max_restarts=2, verbose=1)
    assert "cells:" not in capsys.readouterr().err
    parser = evaluate_cli.build_parser()
    assert parser.parse_args(["--no-progress-bar"]).no_progress_bar
