"""The baselines of every evaluation (K-means, greedy, best known, random), placed once per
UD and kept on disk.

:class:`BaselineCache` holds one JSON file per UD and scenario under :func:`cache_dir`, so a
second evaluation only rolls out the models; :func:`baseline_placements` places every
baseline on a cell's UDs, from the cache where it can.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
from threadpoolctl import threadpool_limits

from sb3_mun.common.files import PathLike, atomic_write_text
from sb3_mun.config import TR38901_LOW_LOSS_O2I_DB, MUNConfig
from sb3_mun.placements.committed import COMMITTED_DIR, CommittedPlacements
from sb3_mun.placements.baselines import (
    best_known_search,
    greedy_positions,
    kmeans_positions,
    placement_served,
    random_positions,
)

#: baseline rows, in the table's order (K-means first, then the models, then these)
BASELINES = ("K-means", "greedy", "best known", "random")
#: bump when a baseline's algorithm changes: old cache entries (and committed placements,
#: whose keys include it) are then ignored
CACHE_VERSION = 1
SCHEMA = "sb3_mun.evaluation/1"
#: MUNConfig fields a placement baseline depends on (with the UD itself)
_BASELINE_FIELDS = ("grid_cells", "cell_m", "n_uavs", "altitude_m", "aperture_deg", "carrier_mhz",
                    "eta_db", "tx_psd_dbm_hz", "noise_psd_dbm_hz", "rb_bandwidth_hz", "n_rb",
                    "r_min_bps", "rb_model")
#: the channel's fields, keyed only where one differs from the paper's channel (so that the
#: paper's keys, and the committed placements under them, stay as they are)
_CHANNEL_FIELDS = {"channel": "paper", "channel_env": None, "channel_form": "expected", "shadowing_db": 0.0,
                   "channel_seed": 0, "radio_map": None}


def cache_dir() -> Path:
    """The baseline cache folder: ``$SB3_MUN_CACHE``, else ``~/.cache/sb3_mun``. Delete it
    at will; entries are recomputed."""
    env = os.environ.get("SB3_MUN_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "sb3_mun"


class BaselineCache:
    """Placements of the baselines on disk, one JSON file per (UD, scenario).

    The key is the SHA-256 of the UD's float64 bytes, the MUNConfig fields a placement depends
    on (grid, UAV count, radio, ``rb_model``, and the channel's fields when they are not the
    paper's channel) and :data:`CACHE_VERSION`. A file maps a
    baseline's name with its parameters (e.g.
    ``"best_known(seed=0,method=auto,restarts=20,starts=kmeans)"``)
    to ``{"positions": [[x, y], ...], "served": n}``. Files are written atomically; an
    unreadable file is ignored (and rewritten).

    The repository's committed placements (:class:`sb3_mun.placements.committed.CommittedPlacements`,
    ``results/baseline_placements/``) are consulted first: an entry found there is a hit
    (counted in ``hits`` and ``committed_hits``) and is not copied into the folder.

    :param folder: the cache folder (default :func:`cache_dir`)
    :param enabled: ``False``: never read or write (every baseline recomputed, the committed
        placements unused too)
    :param committed_dir: folder of the committed placements (default the repository's
        :data:`~sb3_mun.placements.committed.COMMITTED_DIR`; ``None``: none)
    """

    def __init__(self, folder: Optional[PathLike] = None, enabled: bool = True,
                 committed_dir: Optional[PathLike] = COMMITTED_DIR) -> None:
        self.folder = Path(folder) if folder is not None else cache_dir()
        self.enabled = enabled
        self.committed = CommittedPlacements(committed_dir) if committed_dir is not None else None
        self.hits = 0
        self.committed_hits = 0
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
        channel = {name: getattr(cfg, name) for name in _CHANNEL_FIELDS}
        if channel != _CHANNEL_FIELDS:
            fields.update(channel)
        if cfg.channel == "radio_map":  # the table's content, not only its name
            from sb3_mun.core.radio_map import digest_of

            fields["radio_map_sha256"] = digest_of(cfg)
            if cfg.indoor_loss_db != TR38901_LOW_LOSS_O2I_DB:
                fields["indoor_loss_db"] = cfg.indoor_loss_db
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
        key = self.key(users_xy, cfg)
        entry = self.committed.get(key, name) if self.committed is not None else None
        if entry is not None and np.asarray(entry["positions"]).shape == (cfg.n_uavs, 2):
            return _counted(self, entry, True, cfg.n_uavs)
        return _counted(self, self._read(key).get(name), False, cfg.n_uavs)

    def put_many(self, users_xy: np.ndarray, cfg: MUNConfig, entries: Dict[str, Dict[str, Any]]) -> None:
        """Store entries (baseline name -> ``{"positions", "served", ...}``) of one UD.

        :param users_xy: the UD
        :param cfg: the scenario
        :param entries: the new entries (merged into the file's)
        """
        self._put_key(self.key(users_xy, cfg), cfg.n_uavs, entries)

    def _put_key(self, key: str, n_uavs: int, entries: Dict[str, Dict[str, Any]]) -> None:
        if not self.enabled or not entries:
            return
        merged = self._read(key)
        merged.update(entries)
        data = {"version": CACHE_VERSION, "n_uavs": n_uavs, "entries": merged}
        try:
            atomic_write_text(self._file(key), json.dumps(data))
        except OSError:  # a read-only cache is a slow cache, not an error
            self.enabled = False

    def carry(self, uds: np.ndarray, cfg: MUNConfig, names: Sequence[str]) -> Optional["CarriedCache"]:
        """The entries of ``names`` on these UDs (committed or on disk), for a worker without
        this filesystem (:class:`CarriedCache`); ``None`` when the cache is disabled.

        :param uds: the UDs ``(n, U, 2)``
        :param cfg: the scenario
        :param names: the baselines with their parameters (:func:`baseline_cache_names`)
        """
        if not self.enabled:
            return None
        entries: Dict[str, Dict[str, Dict[str, Any]]] = {}
        committed = []
        for users in uds:
            key = self.key(users, cfg)
            on_disk = self._read(key)
            found = {}
            for name in names:
                entry = self.committed.get(key, name) if self.committed is not None else None
                if entry is not None and np.asarray(entry["positions"]).shape == (cfg.n_uavs, 2):
                    committed.append((key, name))
                else:
                    entry = on_disk.get(name)
                if entry is not None:
                    found[name] = entry
            entries[key] = found
        return CarriedCache(entries, committed)

    def store(self, carried: "CarriedCache", n_uavs: int) -> None:
        """Write a carried cache's new entries here and add its counts to this cache's.

        :param carried: what :meth:`carry` gave, back from the worker
        :param n_uavs: the scenario's UAV count (recorded in the files)
        """
        for key, entries in carried.new.items():
            self._put_key(key, n_uavs, entries)
        self.hits += carried.hits
        self.committed_hits += carried.committed_hits
        self.misses += carried.misses


class CarriedCache:
    """The baseline-cache entries of a few UDs, carried in memory to a worker (no shared
    filesystem): :meth:`get` reads them as :meth:`BaselineCache.get` reads its files,
    :meth:`put_many` keeps new entries in ``new`` for the driver's :meth:`BaselineCache.store`.

    :param entries: cache key -> baseline name -> entry
    :param committed: the ``(key, name)`` pairs that are committed placements
    """

    def __init__(self, entries: Dict[str, Dict[str, Dict[str, Any]]], committed: Sequence[Tuple[str, str]] = ()) -> None:
        self.entries = entries
        self.committed = set(map(tuple, committed))
        self.new: Dict[str, Dict[str, Dict[str, Any]]] = {}
        self.hits = 0
        self.committed_hits = 0
        self.misses = 0

    def get(self, users_xy: np.ndarray, cfg: MUNConfig, name: str) -> Optional[Dict[str, Any]]:
        """As :meth:`BaselineCache.get`."""
        key = BaselineCache.key(users_xy, cfg)
        entry = self.new.get(key, {}).get(name) or self.entries.get(key, {}).get(name)
        return _counted(self, entry, (key, name) in self.committed and entry is not None, cfg.n_uavs)

    def put_many(self, users_xy: np.ndarray, cfg: MUNConfig, entries: Dict[str, Dict[str, Any]]) -> None:
        """As :meth:`BaselineCache.put_many`, into ``new``."""
        if entries:
            self.new.setdefault(BaselineCache.key(users_xy, cfg), {}).update(entries)


def _counted(cache: Any, entry: Optional[Dict[str, Any]], committed: bool, n_uavs: int) -> Optional[Dict[str, Any]]:
    """``entry`` if it is a committed placement or a well-formed cached one (counted in
    ``cache``'s ``hits``, and ``committed_hits``), else ``None`` (counted in ``misses``)."""
    if committed:
        cache.hits += 1
        cache.committed_hits += 1
        return entry
    if (isinstance(entry, dict) and isinstance(entry.get("served"), int)
            and np.asarray(entry.get("positions")).shape == (n_uavs, 2)):
        cache.hits += 1
        return entry
    cache.misses += 1
    return None


def _baseline_specs(seed: int, budget_s: float, max_restarts: int, kmeans_start: bool
                    ) -> Dict[str, Tuple[str, Callable[..., Dict[str, Any]]]]:
    """Row name -> (cache name with parameters, function of (users, cfg[, kmeans]) -> entry);
    ``kmeans_start``: best known also starts from K-means' placement (passed as ``kmeans``)."""

    def placed(fn):
        def run(users, cfg):
            pos = fn(users, cfg)
            return {"positions": pos.tolist(), "served": placement_served(users, pos, cfg, seed)}
        return run

    def best(users, cfg, kmeans=None):
        # the first descent always runs to its end, so max_restarts alone decides a complete entry
        r = best_known_search(users, cfg, budget_s=budget_s, seed=seed, max_restarts=max_restarts,
                              starts=None if kmeans is None else [kmeans], descent_budget_s=math.inf)
        return {"positions": r.positions.tolist(), "served": r.served, "method": r.method,
                "optimal": bool(r.optimal), "upper_bound": r.upper_bound, "restarts": r.restarts,
                # cut short by budget_s: not reproducible, so not cached
                "complete": bool(r.optimal or r.restarts >= max_restarts)}

    return {
        "K-means": (f"kmeans(seed={seed},n_init=10)", placed(lambda u, c: kmeans_positions(u, c, seed=seed))),
        "greedy": (f"greedy(seed={seed})", placed(lambda u, c: greedy_positions(u, c, seed=seed))),
        "best known": (f"best_known(seed={seed},method=auto,restarts={max_restarts}"
                       + (",starts=kmeans)" if kmeans_start else ")"), best),
        "random": (f"random(seed={seed})", placed(lambda u, c: random_positions(u, c, seed=seed))),
    }


def baseline_cache_names(names: Sequence[str] = BASELINES, seed: int = 0,
                         max_restarts: int = 20) -> Dict[str, str]:
    """Row name -> the name (with parameters) its entries have in the cache and in the
    committed placements, as :func:`baseline_placements` places them.

    :param names: baseline rows (:data:`BASELINES`)
    :param seed: seed of the baselines
    :param max_restarts: descents of the best-known local search
    """
    specs = _baseline_specs(seed, 1.0, max_restarts, kmeans_start="K-means" in names)
    return {name: specs[name][0] for name in names}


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
    specs = _baseline_specs(seed, budget_s, max_restarts, kmeans_start="K-means" in names)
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
