"""Evaluation of trained MA-CDQL models against the placement baselines (``evaluate.py``).

Protocol (the paper's Table II, with statistics):

- cells: every (pool, setting), columns ``trS1 trS2 trS3 teS1 teS2 teS3``; a cell's UDs are the
  first ``n_uds`` of ``make_pool(cfg, 75, seed=0, split)`` of the preset (the same UDs as
  ``paper_pool([setting], split)``, the pools the models were trained on; ``--pool val`` gives
  the validation pool, columns ``vaS1 vaS2 vaS3``), or of the generalisation family
  ``--ud FAMILY`` (``MUNConfig(ud_family=...)``);
- models: one deterministic episode per UD (``episode_steps`` moves) from seeded random start
  intersections (:func:`sb3_mun.rollout.start_positions_for` with ``seed``), or, in the
  K-means-start mode, from the K-means placement (its own row ``"K-means + <model>"``); the
  score is the served users after the last step (``final``), the episode mean is reported too;
- baselines: K-means, greedy, best known, random (:mod:`sb3_mun.baselines`), placed once per UD;
- statistics per cell: mean over UDs with a 95 % confidence interval from the t-distribution
  (``t_{0.975, n-1} * s / sqrt(n)``, ``s`` the sample standard deviation; UDs are i.i.d.
  draws of the generator), "% of best known" = ``100 * mean(row) / mean(best known)`` (ratio
  of the means), and the per-UD win / tie / loss count against K-means on the same UD.

Baseline placements are cached on disk (:class:`BaselineCache`), one JSON file per UD and
scenario, so a second evaluation only rolls out the models.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import json
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import yaml
from threadpoolctl import threadpool_limits

from sb3_mun.baselines import (best_known_search, greedy_positions, kmeans_positions,
                               placement_served, random_positions)
from sb3_mun.callbacks import latest_checkpoint
from sb3_mun.config import UD_FAMILIES, MUNConfig
from sb3_mun.core.distributions import PAPER_POOL_SIZE, make_pool
from sb3_mun.statistics import summarize
from sb3_mun.io_utils import PathLike, atomic_write_text
from sb3_mun.model_io import check_model_file, load_dqn
from sb3_mun.rollout import Episode, rollout, rollout_many
from sb3_mun.symmetry import SymmetrizedPolicy


__all__ = [
    "Episode", "rollout", "rollout_many", "load_model", "LoadedModel", "BaselineCache",
    "cache_dir", "Cell", "make_cells", "baseline_placements", "evaluate", "summarize",
    "format_table", "write_results", "column_name", "BASELINES", "SETTINGS", "POOLS",
    "ALL_POOLS",
]

SETTINGS = ("setting1", "setting2", "setting3")
#: the pools of the paper's Table II (the default columns)
POOLS = ("train", "test")
#: every pool a cell can draw from: the table's, and the validation pool that training uses to
#: pick ``best_model.zip`` (column ``vaS1`` ...), disjoint from both
ALL_POOLS = ("train", "val", "test")
#: column prefix of each pool
_POOL_PREFIX = {"train": "tr", "val": "va", "test": "te"}
#: baseline rows, in the table's order (K-means first, then the models, then these)
BASELINES = ("K-means", "greedy", "best known", "random")
#: bump when a baseline's algorithm changes: old cache entries are then ignored
CACHE_VERSION = 1
SCHEMA = "sb3_mun.evaluation/1"

#: MUNConfig fields a placement baseline depends on (with the UD itself)
_BASELINE_FIELDS = ("grid_cells", "cell_m", "n_uavs", "altitude_m", "aperture_deg", "carrier_mhz",
                    "eta_db", "tx_psd_dbm_hz", "noise_psd_dbm_hz", "rb_bandwidth_hz", "n_rb",
                    "r_min_bps", "rb_model")
#: MUNConfig fields of a model's observation (taken from its training config)
_OBSERVATION_FIELDS = ("reward_mode", "heatmap_n", "coh_r_m", "broad_r", "heatmap_iters")
#: MUNConfig fields of a setting's UDs and UAVs (taken from the evaluated preset)
_SCENARIO_FIELDS = ("n_uavs", "hotspot_sizes", "n_scattered", "hotspot_std_m",
                    "hotspot_min_sep_m", "hotspot_margin_m", "ud_family")


# --------------------------------------------------------------------------- models
@dataclass
class LoadedModel:
    """A model with its training config and where it came from.

    :param name: display name (the run folder's name)
    :param path: the model file
    :param model: the SB3 model
    :param cfg: the MUNConfig it was trained with
    :param run_dir: the run folder (holds ``config.yaml`` and the TensorBoard events)
    :param run_config: the whole ``config.yaml`` (settings, hyperparameters, ...)
    """

    name: str
    path: Path
    model: Any
    cfg: MUNConfig
    run_dir: Path
    run_config: Dict[str, Any] = field(default_factory=dict)


def _resolve_model_file(path: Path) -> Path:
    """A run folder stands for its ``best_model.zip``, else ``final_model.zip``, else (with a
    warning) the latest checkpoint of ``checkpoints/latest.json``."""
    if path.is_dir():
        for name in ("best_model.zip", "final_model.zip"):
            if (path / name).is_file():
                return path / name
        entry = latest_checkpoint(path)
        if entry is not None and Path(entry["model"]).is_file():
            warnings.warn(f"{path} has no best_model.zip or final_model.zip: evaluating its latest "
                          f"checkpoint {entry['model']} ({entry.get('timesteps')} timesteps)", stacklevel=3)
            return Path(entry["model"])
        raise ValueError(f"{path} is a folder without best_model.zip, final_model.zip or a checkpoint "
                         "(checkpoints/latest.json)")
    return path


def run_folder(model_path: PathLike) -> Path:
    """The run folder of a model file: its folder, or the parent of ``checkpoints/``.

    :param model_path: a model ``.zip``
    """
    parent = Path(model_path).resolve().parent
    return parent.parent if parent.name == "checkpoints" else parent


def _read_run_config(model_path: Path) -> Tuple[MUNConfig, Dict[str, Any], Path]:
    run_dir = run_folder(model_path)
    candidates = [model_path.parent / "config.yaml", run_dir / "config.yaml"]
    cfg_path = next((p for p in candidates if p.is_file()), None)
    if cfg_path is None:
        raise ValueError(f"{model_path}: no config.yaml beside it or in its run folder {run_dir} "
                         "(the MUNConfig it was trained with)")
    try:
        content = yaml.safe_load(cfg_path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"{cfg_path} is not valid YAML: {exc}") from None
    if not isinstance(content, dict) or not isinstance(content.get("mun"), dict):
        raise ValueError(f"{cfg_path} has no 'mun' mapping (the MUNConfig of the run)")
    cfg = MUNConfig.from_dict(content["mun"])
    return cfg, content, run_dir


def load_model(path: PathLike, cfg: Optional[MUNConfig] = None,
               device: str = "cpu") -> Tuple[Any, MUNConfig]:
    """Load a saved model and the MUNConfig it was trained with.

    The config is the ``mun`` entry of the run's ``config.yaml``, beside the model or in the
    run folder above ``checkpoints/``. A run folder stands for its ``best_model.zip``
    (else ``final_model.zip``).

    :param path: the model ``.zip`` (``final_model.zip``, ``best_model.zip``,
        ``checkpoints/model_<t>.zip``) or its run folder
    :param cfg: the scenario it will be evaluated on (default: the presets' grid,
        ``MUNConfig()``); only its grid shape is checked
    :param device: torch device
    :return: ``(model, training MUNConfig)``
    :raises FileNotFoundError: ``path`` does not exist
    :raises ValueError: not a model of this package, no readable ``config.yaml``, or trained on
        another grid shape than ``cfg``'s (or than its own config says)
    """
    return _load(path, cfg, device)[:2]


def _load(path: PathLike, cfg: Optional[MUNConfig], device: str):
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"model file {path} does not exist")
    path = check_model_file(_resolve_model_file(path))
    train_cfg, content, run_dir = _read_run_config(path)
    target = cfg if cfg is not None else MUNConfig()
    if train_cfg.grid_m != target.grid_m:
        raise ValueError(f"{path} was trained on a {train_cfg.grid_m}x{train_cfg.grid_m} grid "
                         f"(grid_cells={train_cfg.grid_cells}), not the {target.grid_m}x{target.grid_m} "
                         f"grid evaluated here (grid_cells={target.grid_cells})")
    # the saved observation space must agree with the config (catches a wrong config.yaml)
    model = load_dqn(path, device=device, expected_shape=(3, train_cfg.grid_m, train_cfg.grid_m))
    return model, train_cfg, content, run_dir, path


def load_models(paths: Sequence[PathLike], cfg: Optional[MUNConfig] = None,
                device: str = "cpu") -> List[LoadedModel]:
    """Load several models, named by their run folders (made unique when two share one).

    :param paths: model files or run folders
    :param cfg: the scenario they will be evaluated on (grid check)
    :param device: torch device
    """
    out: List[LoadedModel] = []
    for p in paths:
        model, train_cfg, content, run_dir, file = _load(p, cfg, device)
        out.append(LoadedModel(run_dir.name, file, model, train_cfg, run_dir, content))
    names = [m.name for m in out]
    for m in out:
        if names.count(m.name) > 1:
            rel = m.path.relative_to(m.run_dir) if m.path.is_relative_to(m.run_dir) else m.path.name
            m.name = f"{m.name}/{Path(rel).with_suffix('')}"
    seen: Dict[str, int] = {}
    for m in out:  # still equal (the same file twice): number them
        seen[m.name] = seen.get(m.name, 0) + 1
        if seen[m.name] > 1:
            m.name = f"{m.name}#{seen[m.name]}"
    return out


# --------------------------------------------------------------------------- cache
def cache_dir() -> Path:
    """The baseline cache folder: ``$SB3_MUN_CACHE``, else ``~/.cache/sb3_mun``. Delete it
    at will; entries are recomputed."""
    env = os.environ.get("SB3_MUN_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "sb3_mun"


class BaselineCache:
    """Placements of the baselines on disk, one JSON file per (UD, scenario).

    The key is the SHA-256 of the UD's float64 bytes, the MUNConfig fields a placement depends
    on (grid, UAV count, radio, ``rb_model``) and :data:`CACHE_VERSION`. A file maps a
    baseline's name with its parameters (e.g.
    ``"best_known(seed=0,method=auto,restarts=20,starts=kmeans)"``)
    to ``{"positions": [[x, y], ...], "served": n}``. Files are written atomically; an
    unreadable file is ignored (and rewritten).

    :param folder: the cache folder (default :func:`cache_dir`)
    :param enabled: ``False``: never read or write (every baseline recomputed)
    """

    def __init__(self, folder: Optional[PathLike] = None, enabled: bool = True) -> None:
        self.folder = Path(folder) if folder is not None else cache_dir()
        self.enabled = enabled
        self.hits = 0
        self.misses = 0

    @staticmethod
    def key(users_xy: np.ndarray, cfg: MUNConfig) -> str:
        """The cache key of a UD under a scenario.

        :param users_xy: the UD ``(U, 2)`` (m)
        :param cfg: the scenario
        """
        h = hashlib.sha256()
        h.update(f"v{CACHE_VERSION}|".encode())
        users = np.ascontiguousarray(users_xy, dtype=np.float64)
        h.update(str(users.shape).encode())
        h.update(users.tobytes())
        fields = {name: getattr(cfg, name) for name in _BASELINE_FIELDS}
        h.update(json.dumps(fields, sort_keys=True).encode())
        return h.hexdigest()

    def _file(self, key: str) -> Path:
        return self.folder / "baselines" / key[:2] / f"{key}.json"

    def _read(self, key: str) -> Dict[str, Any]:
        try:
            data = json.loads(self._file(key).read_text())
        except (OSError, ValueError):
            return {}
        if not isinstance(data, dict) or data.get("version") != CACHE_VERSION:
            return {}
        entries = data.get("entries")
        return entries if isinstance(entries, dict) else {}

    def get(self, users_xy: np.ndarray, cfg: MUNConfig, name: str) -> Optional[Dict[str, Any]]:
        """The cached entry of baseline ``name`` on this UD, or ``None``.

        :param users_xy: the UD
        :param cfg: the scenario
        :param name: the baseline with its parameters
        """
        if not self.enabled:
            return None
        entry = self._read(self.key(users_xy, cfg)).get(name)
        ok = (isinstance(entry, dict) and isinstance(entry.get("served"), int)
              and np.asarray(entry.get("positions")).shape == (cfg.n_uavs, 2))
        if ok:
            self.hits += 1
            return entry
        self.misses += 1
        return None

    def put_many(self, users_xy: np.ndarray, cfg: MUNConfig, entries: Dict[str, Dict[str, Any]]) -> None:
        """Store entries (baseline name -> ``{"positions", "served", ...}``) of one UD.

        :param users_xy: the UD
        :param cfg: the scenario
        :param entries: the new entries (merged into the file's)
        """
        if not self.enabled or not entries:
            return
        key = self.key(users_xy, cfg)
        merged = self._read(key)
        merged.update(entries)
        data = {"version": CACHE_VERSION, "n_uavs": cfg.n_uavs, "entries": merged}
        try:
            atomic_write_text(self._file(key), json.dumps(data))
        except OSError:  # a read-only cache is a slow cache, not an error
            self.enabled = False


# --------------------------------------------------------------------------- cells / baselines
def column_name(setting: str, pool: str) -> str:
    """``("setting1", "train") -> "trS1"``, ``("setting2", "val") -> "vaS2"``,
    ``("setting3", "test") -> "teS3"``."""
    if pool not in _POOL_PREFIX:
        raise ValueError(f"pool={pool!r}: expected one of {ALL_POOLS}")
    return f"{_POOL_PREFIX[pool]}S{setting[-1]}"


@dataclass
class Cell:
    """One column of the table: a setting's pool under one scenario.

    :param column: e.g. ``"teS1"``
    :param setting: preset name
    :param pool: ``"train"``, ``"val"`` or ``"test"``
    :param cfg: the scenario (preset + ``ud_family`` / ``n_uavs`` / ``rb_model`` overrides)
    :param uds: the UDs ``(n, U, 2)`` (m), or a list of ``(U_k, 2)`` when user counts vary
    :param ud_family: the UD family's name when it is not ``cfg.ud_family`` (benchmark cells)
    :param held_out: for benchmark cells, whether the family is held out from training
    """

    column: str
    setting: str
    pool: str
    cfg: MUNConfig
    uds: Union[np.ndarray, List[np.ndarray]]
    ud_family: Optional[str] = None
    held_out: Optional[bool] = None


def make_cells(settings: Sequence[str] = SETTINGS, pools: Sequence[str] = POOLS, n_uds: int = PAPER_POOL_SIZE,
               ud_family: Optional[str] = None, n_uavs: Optional[int] = None,
               rb_model: str = "full_load", pool_seed: int = 0) -> List[Cell]:
    """The table's columns, pools outer (in the given order) and settings inner.

    :param settings: preset names
    :param pools: any of ``"train"``, ``"val"``, ``"test"`` (:data:`ALL_POOLS`)
    :param n_uds: UDs per cell (the first ``n_uds`` of the 75-UD pool; the pools are prefix-stable)
    :param ud_family: a generalisation family (``None``: the presets' hot spots)
    :param n_uavs: UAV count replacing the presets' (``None``: keep it)
    :param rb_model: ``"full_load"`` or ``"random"``
    :param pool_seed: seed of ``make_pool``
    """
    for s in settings:
        if s not in SETTINGS:
            raise ValueError(f"setting={s!r}: expected one of {SETTINGS}")
    for p in pools:
        if p not in ALL_POOLS:
            raise ValueError(f"pool={p!r}: expected one of {ALL_POOLS}")
    if not settings or not pools:
        raise ValueError("settings and pools must each name at least one entry")
    if not (isinstance(n_uds, (int, np.integer)) and n_uds >= 1):
        raise ValueError(f"n_uds={n_uds!r}: must be an int >= 1")
    if ud_family is not None and ud_family not in UD_FAMILIES:
        raise ValueError(f"ud_family={ud_family!r}: expected one of {UD_FAMILIES}")
    cells = []
    for pool in pools:
        for s in settings:
            overrides: Dict[str, Any] = {"rb_model": rb_model}
            if ud_family is not None:
                overrides["ud_family"] = ud_family
            if n_uavs is not None:
                overrides["n_uavs"] = n_uavs
            cfg = MUNConfig.preset(s, **overrides)
            _check_uav_count(cfg, s)
            uds = make_pool(cfg, int(n_uds), pool_seed, pool)
            cells.append(Cell(column_name(s, pool), s, pool, cfg, uds))
    return cells


def _check_uav_count(cfg: MUNConfig, setting: str) -> None:
    """Every row places ``cfg.n_uavs`` UAVs on distinct intersections (the models' start
    positions) and K-means makes one cluster of users per UAV."""
    if cfg.n_uavs > cfg.grid_m ** 2:
        raise ValueError(f"n_uavs={cfg.n_uavs}: more UAVs than the {cfg.grid_m ** 2} intersections of "
                         f"the {cfg.grid_m}x{cfg.grid_m} grid")
    if cfg.n_uavs > cfg.n_users:
        raise ValueError(f"n_uavs={cfg.n_uavs}: more UAVs than the {cfg.n_users} users of {setting} "
                         "(K-means needs a user per UAV)")


def _baseline_specs(seed: int, budget_s: float, max_restarts: int
                    ) -> Dict[str, Tuple[str, Callable[[np.ndarray, MUNConfig], Dict[str, Any]]]]:
    """Row name -> (cache name with parameters, function of (users, cfg) -> entry)."""

    def placed(fn):
        def run(users, cfg):
            pos = fn(users, cfg)
            return {"positions": pos.tolist(), "served": placement_served(users, pos, cfg, seed)}
        return run

    def best(users, cfg, kmeans=None):
        r = best_known_search(users, cfg, budget_s=budget_s, seed=seed, max_restarts=max_restarts,
                              starts=None if kmeans is None else [kmeans])
        return {"positions": r.positions.tolist(), "served": r.served, "method": r.method,
                "optimal": bool(r.optimal), "upper_bound": r.upper_bound, "restarts": r.restarts,
                # cut short by budget_s: not reproducible, so not cached
                "complete": bool(r.optimal or r.restarts >= max_restarts)}

    return {
        "K-means": (f"kmeans(seed={seed},n_init=10)", placed(lambda u, c: kmeans_positions(u, c, seed=seed))),
        "greedy": (f"greedy(seed={seed})", placed(lambda u, c: greedy_positions(u, c, seed=seed))),
        "best known": (f"best_known(seed={seed},method=auto,restarts={max_restarts},starts=kmeans)",
                       best),
        "random": (f"random(seed={seed})", placed(lambda u, c: random_positions(u, c, seed=seed))),
    }


def baseline_placements(cfg: MUNConfig, uds: np.ndarray, cache: Optional[BaselineCache] = None,
                        names: Sequence[str] = BASELINES, seed: int = 0, budget_s: float = 5.0,
                        max_restarts: int = 20) -> Dict[str, Dict[str, Any]]:
    """Every baseline on every UD (from the cache where possible).

    :param cfg: the scenario
    :param uds: the UDs ``(n, U, 2)``
    :param cache: the disk cache (``None``: no caching)
    :param names: baseline rows (:data:`BASELINES`)
    :param seed: seed of the baselines (K-means ``random_state``, local search, random
        placement, RB draws under ``rb_model="random"``)
    :param budget_s: wall-time cap of the best-known local search per UD (s)
    :param max_restarts: descents of the best-known local search
    :return: row name -> ``{"positions": (n, I, 2), "served": (n,), "entries": [...]}``
    """
    specs = _baseline_specs(seed, budget_s, max_restarts)
    unknown = [n for n in names if n not in specs]
    if unknown:
        raise ValueError(f"baselines {unknown}: expected names from {list(specs)}")
    per_name: Dict[str, List[Dict[str, Any]]] = {n: [] for n in names}
    # K-means on ~100 points gains nothing from OpenMP threads, and on a busy machine their
    # spinning costs 10x (0.26 s vs 0.017 s per UD measured on 2 cores); one chunk of < 256
    # points is reduced the same way whatever the thread count
    with threadpool_limits(limits=1):
        _place_all(uds, cfg, cache, names, specs, per_name)
    return {name: {"positions": np.asarray([e["positions"] for e in entries], dtype=np.int64),
                   "served": np.asarray([e["served"] for e in entries], dtype=np.int64),
                   "entries": entries}
            for name, entries in per_name.items()}


def _place_all(uds, cfg, cache, names, specs, per_name) -> None:
    for users in uds:
        new: Dict[str, Dict[str, Any]] = {}
        for name in names:
            key, fn = specs[name]
            with_kmeans = name == "best known" and "K-means" in names
            if name == "best known" and not with_kmeans:
                key = key.replace(",starts=kmeans", "")
            entry = cache.get(users, cfg, key) if cache is not None else None
            if entry is None:
                if with_kmeans:
                    # K-means' placement is one of its starts: best known >= K-means
                    entry = fn(users, cfg, per_name["K-means"][-1]["positions"])
                else:
                    entry = fn(users, cfg)
                if entry.get("complete", True):
                    new[key] = entry
            per_name[name].append(entry)
        if cache is not None:
            cache.put_many(users, cfg, new)


# --------------------------------------------------------------------------- evaluation
def model_cell_cfg(model_cfg: MUNConfig, cell_cfg: MUNConfig) -> MUNConfig:
    """The config a model plays a cell with: the cell's scenario and physics, the model's
    observation (``reward_mode``, heatmap parameters).

    :param model_cfg: the model's training config
    :param cell_cfg: the cell's scenario
    """
    if model_cfg.grid_m != cell_cfg.grid_m:
        raise ValueError(f"the model was trained on a {model_cfg.grid_m}x{model_cfg.grid_m} grid, the "
                         f"cell is {cell_cfg.grid_m}x{cell_cfg.grid_m}: the grid shape must match")
    return dataclasses.replace(cell_cfg, **{f: getattr(model_cfg, f) for f in _OBSERVATION_FIELDS})


@dataclass
class EvalRun:
    """Raw outcome of :func:`evaluate` (what the figures need), beside the results dict.

    :param cells: the evaluated cells
    :param baselines: per column, :func:`baseline_placements`' output
    :param episodes: per column, row name -> the model's episodes
    """

    cells: List[Cell]
    baselines: Dict[str, Dict[str, Dict[str, Any]]]
    episodes: Dict[str, Dict[str, List[Episode]]]


def evaluate(models: Sequence[LoadedModel], cells: Sequence[Cell], seed: int = 0,
             kmeans_start: Union[bool, Sequence[str]] = False,
             symmetrize: Union[bool, Sequence[str]] = False,
             cache: Optional[BaselineCache] = None,
             budget_s: float = 5.0, max_restarts: int = 20, baseline_seed: int = 0,
             verbose: int = 0) -> Tuple[Dict[str, Any], EvalRun]:
    """Roll out every model and place every baseline on every cell's UDs.

    :param models: the loaded models (:func:`load_models`)
    :param cells: the columns (:func:`make_cells`)
    :param seed: seed of the models' random start positions (and of the env's RB draws under
        ``rb_model="random"``)
    :param kmeans_start: also roll out each model from the K-means placement, as its own row
        ``"K-means + <model>"``; or the row names to do so for (``"<model>"``,
        ``"<model> + sym"``)
    :param symmetrize: (or the names of the models to do so for) also roll out each model
        with symmetry-averaged Q-values
        (:class:`sb3_mun.symmetry.SymmetrizedPolicy`), as its own row ``"<model> + sym"``
        (and ``"K-means + <model> + sym"`` with ``kmeans_start``)
    :param cache: baseline cache (``None``: compute everything)
    :param budget_s: wall-time cap of the best-known local search per UD (s)
    :param max_restarts: descents of the best-known local search
    :param baseline_seed: seed of the baselines
    :param verbose: 1: one line per cell
    :return: the results dict (the ``results.json`` schema, see :func:`write_results`) and
        the raw :class:`EvalRun`
    """
    t_start = time.perf_counter()
    row_names = ["K-means"]

    def wants(flag: Union[bool, Sequence[str]], m: LoadedModel) -> bool:
        return flag if isinstance(flag, bool) else m.name in flag

    def variants_of(m: LoadedModel) -> List[Tuple[str, bool]]:
        return [("", False)] + ([(" + sym", True)] if wants(symmetrize, m) else [])

    def from_kmeans(m: LoadedModel, suffix: str) -> bool:
        return kmeans_start if isinstance(kmeans_start, bool) else m.name + suffix in kmeans_start

    for m in models:
        for suffix, _ in variants_of(m):
            row_names.append(m.name + suffix)
            if from_kmeans(m, suffix):
                row_names.append(f"K-means + {m.name}{suffix}")
    row_names += ["greedy", "best known", "random"]
    if len(set(row_names)) != len(row_names):
        raise ValueError(f"row names collide: {row_names} (rename a run folder)")
    rows: Dict[str, Dict[str, Any]] = {
        name: {"name": name, "kind": "baseline" if name in BASELINES else "model", "cells": {}}
        for name in row_names}
    for m in models:
        info = {"path": str(m.path), "run_dir": str(m.run_dir),
                "trained_settings": m.run_config.get("settings"),
                "trained_n_uavs": m.cfg.n_uavs, "reward_mode": m.cfg.reward_mode}
        for suffix, sym in variants_of(m):
            rows[m.name + suffix].update(info, kind="model_symmetrized" if sym else "model")
            if from_kmeans(m, suffix):
                rows[f"K-means + {m.name}{suffix}"].update(
                    info, kind="model_kmeans_start_symmetrized" if sym else "model_kmeans_start")
    raw = EvalRun(list(cells), {}, {})
    columns: Dict[str, Dict[str, Any]] = {}
    timings: Dict[str, Dict[str, float]] = {}
    for cell in cells:
        t0 = time.perf_counter()
        hits0 = cache.hits if cache is not None else 0
        base = baseline_placements(cell.cfg, cell.uds, cache, BASELINES, baseline_seed, budget_s,
                                   max_restarts)
        t_base = time.perf_counter() - t0
        kmeans = base["K-means"]["served"]
        best = base["best known"]["served"]
        values: Dict[str, Dict[str, np.ndarray]] = {}
        for name in BASELINES:
            values[name] = {"final": base[name]["served"], "episode_mean": None}
        episodes: Dict[str, List[Episode]] = {}
        t1 = time.perf_counter()
        kmeans_starts = list(base["K-means"]["positions"])
        for m in models:
            mcfg = model_cell_cfg(m.cfg, cell.cfg)
            for suffix, sym in variants_of(m):
                policy = SymmetrizedPolicy(m.model) if sym else m.model
                episodes[m.name + suffix] = rollout_many(policy, mcfg, list(cell.uds), seed=seed)
                if from_kmeans(m, suffix):
                    episodes[f"K-means + {m.name}{suffix}"] = rollout_many(
                        policy, mcfg, list(cell.uds), start_positions=kmeans_starts, seed=seed)
        for name, eps in episodes.items():
            values[name] = {"final": np.array([e.final_served for e in eps], dtype=np.int64),
                            "episode_mean": np.array([e.mean_served for e in eps])}
        t_models = time.perf_counter() - t1
        for name in row_names:
            v = values[name]
            stats = summarize(v["final"], kmeans, best)
            stats["per_ud"] = v["final"].tolist()
            if v["episode_mean"] is not None:
                em = summarize(v["episode_mean"])
                stats["episode_mean"] = {"mean": em["mean"], "ci95": em["ci95"]}
                stats["per_ud_episode_mean"] = [round(float(x), 4) for x in v["episode_mean"]]
            rows[name]["cells"][cell.column] = stats
        n_optimal = sum(bool(e.get("optimal")) for e in base["best known"]["entries"])
        methods = sorted({e.get("method", "?") for e in base["best known"]["entries"]})
        user_counts = sorted({len(u) for u in cell.uds})
        columns[cell.column] = {"setting": cell.setting, "pool": cell.pool, "n_uds": int(len(cell.uds)),
                                "n_uavs": cell.cfg.n_uavs,
                                "n_users": user_counts[0] if len(user_counts) == 1 else
                                [user_counts[0], user_counts[-1]],
                                "ud_family": cell.ud_family or cell.cfg.ud_family,
                                "best_known_method": methods[0] if len(methods) == 1 else methods,
                                "best_known_optimal_uds": n_optimal}
        if cell.held_out is not None:
            columns[cell.column]["held_out"] = bool(cell.held_out)
        timings[cell.column] = {"baselines_s": round(t_base, 3), "models_s": round(t_models, 3),
                                "cache_hits": (cache.hits - hits0) if cache is not None else 0}
        raw.baselines[cell.column] = base
        raw.episodes[cell.column] = episodes
        if verbose:
            print(f"  {cell.column}: baselines {t_base:.1f} s, models {t_models:.1f} s", flush=True)
    first = cells[0].cfg if cells else MUNConfig()
    results = {
        "schema": SCHEMA,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "protocol": {
            "seed": seed, "baseline_seed": baseline_seed,
            "kmeans_start": kmeans_start if isinstance(kmeans_start, bool) else sorted(kmeans_start),
            "symmetrize": symmetrize if isinstance(symmetrize, bool) else sorted(symmetrize),
            "ud_family": first.ud_family, "n_uavs": sorted({c.cfg.n_uavs for c in cells}),
            "rb_model": first.rb_model, "episode_steps": first.episode_steps,
            "score": "served users after the last step (final); episode_mean: mean over the steps",
            "ci": "95% t-interval over UDs: t(0.975, n-1) * s / sqrt(n)",
            "pct_best_known": "100 * mean(row) / mean(best known)",
            "wtl": "per-UD wins / ties / losses against K-means on the same UD",
        },
        "columns": columns,
        "rows": [rows[name] for name in row_names],
        "timings": {"total_s": round(time.perf_counter() - t_start, 3), "cells": timings},
    }
    return results, raw


# --------------------------------------------------------------------------- output
def _fmt_mean_ci(stats: Optional[Dict[str, Any]]) -> str:
    if stats is None:
        return "-"
    ci = stats.get("ci95")
    return f"{stats['mean']:.2f} ± {ci:.2f}" if ci is not None else f"{stats['mean']:.2f}"


def format_table(results: Dict[str, Any]) -> str:
    """The paper's Table II layout: rows K-means / models / greedy / best known / random,
    columns ``trS1 ... teS3``; blocks: final served (mean ± 95 % CI), % of best known,
    W/T/L against K-means, episode-mean served of the models.

    :param results: :func:`evaluate`'s results
    """
    cols = list(results["columns"])
    rows = results["rows"]
    width = max([12] + [len(r["name"]) for r in rows]) + 2
    cw = 16

    def block(title: str, fmt: Callable[[Dict[str, Any]], str], which=None) -> List[str]:
        lines = [title, "".ljust(width) + "".join(c.rjust(cw) for c in cols)]
        for r in rows:
            if which is not None and not which(r):
                continue
            cells = [fmt(r["cells"].get(c)) if r["cells"].get(c) is not None else "-" for c in cols]
            lines.append(r["name"].ljust(width) + "".join(s.rjust(cw) for s in cells))
        return lines + [""]

    n_uds = sorted({v["n_uds"] for v in results["columns"].values()})
    proto = results["protocol"]
    head = (f"UDs per cell: {', '.join(map(str, n_uds))}; UD family: {proto['ud_family']}; "
            f"UAVs: {', '.join(map(str, proto['n_uavs']))}; rb_model: {proto['rb_model']}; "
            f"start positions seed {proto['seed']}"
            + ("; K-means-start rows: K-means + <model>" if proto["kmeans_start"] else "")
            + ("; <model> + sym: Q averaged over the area's 8 symmetries" if proto.get("symmetrize") else ""))
    out = [head, ""]
    out += block("Final served users (mean ± 95% CI over UDs, t-distribution)", _fmt_mean_ci)
    out += block("% of best known (ratio of means)",
                 lambda s: f"{s['pct_best_known']:.1f} %" if s.get("pct_best_known") is not None else "-")
    out += block("W/T/L vs K-means (per UD)",
                 lambda s: f"{s['wins']}/{s['ties']}/{s['losses']}",
                 which=lambda r: r["name"] != "K-means")
    out += block("Episode-mean served users (models, mean ± 95% CI)",
                 lambda s: _fmt_mean_ci(s.get("episode_mean")), which=lambda r: r["kind"] != "baseline")
    meth = {c: v["best_known_method"] for c, v in results["columns"].items()}
    opt = {c: f"{v['best_known_optimal_uds']}/{v['n_uds']}" for c, v in results["columns"].items()}
    out.append("best known: " + ", ".join(f"{c} {meth[c]} (proven optimal on {opt[c]} UDs)" for c in cols))
    return "\n".join(out)


#: columns of ``results.csv``
CSV_FIELDS = ("row", "kind", "column", "setting", "pool", "n_uds", "n_uavs", "ud_family", "mean",
              "ci95", "std", "pct_best_known", "wins", "ties", "losses", "episode_mean",
              "episode_mean_ci95")


def results_csv(results: Dict[str, Any]) -> str:
    """``results.csv``: one line per (row, column), fields :data:`CSV_FIELDS`.

    :param results: :func:`evaluate`'s results
    """
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=CSV_FIELDS, lineterminator="\n")
    writer.writeheader()
    for r in results["rows"]:
        for col, s in r["cells"].items():
            c = results["columns"][col]
            em = s.get("episode_mean") or {}
            writer.writerow({
                "row": r["name"], "kind": r["kind"], "column": col, "setting": c["setting"],
                "pool": c["pool"], "n_uds": s["n"], "n_uavs": c["n_uavs"], "ud_family": c["ud_family"],
                "mean": f"{s['mean']:.4f}", "ci95": "" if s["ci95"] is None else f"{s['ci95']:.4f}",
                "std": f"{s['std']:.4f}",
                "pct_best_known": "" if s["pct_best_known"] is None else f"{s['pct_best_known']:.2f}",
                "wins": "" if s["wins"] is None else s["wins"],
                "ties": "" if s["ties"] is None else s["ties"],
                "losses": "" if s["losses"] is None else s["losses"],
                "episode_mean": "" if not em else f"{em['mean']:.4f}",
                "episode_mean_ci95": "" if not em or em["ci95"] is None else f"{em['ci95']:.4f}",
            })
    return buf.getvalue()


def write_results(results: Dict[str, Any], out_dir: PathLike) -> Tuple[Path, Path]:
    """Write ``results.json`` and ``results.csv`` into ``out_dir`` (atomically).

    ``results.json``: ``schema``, ``created``, ``protocol``, ``columns`` (column ->
    setting, pool, n_uds, n_uavs, n_users, ud_family, best_known_method,
    best_known_optimal_uds), ``rows`` (list in table order of ``name``, ``kind``
    (``baseline`` / ``model`` / ``model_kmeans_start`` / ``model_symmetrized`` /
    ``model_kmeans_start_symmetrized``), models' ``path`` ...,
    ``cells``: column -> :func:`summarize`'s fields + ``per_ud`` (and the models'
    ``episode_mean``, ``per_ud_episode_mean``)), ``timings``.

    :param results: :func:`evaluate`'s results
    :param out_dir: the folder (created)
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    json_path, csv_path = out / "results.json", out / "results.csv"
    atomic_write_text(json_path, json.dumps(results, indent=1))
    atomic_write_text(csv_path, results_csv(results))
    return json_path, csv_path


def shipped_models(root: PathLike) -> List[Path]:
    """The shipped models: ``<root>/*/best_model.zip``, else ``final_model.zip``, by folder name.

    :param root: the ``models/`` folder
    """
    root = Path(root)
    if not root.is_dir():
        return []
    out = []
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        for name in ("best_model.zip", "final_model.zip"):
            if (d / name).is_file():
                out.append(d / name)
                break
    return out
