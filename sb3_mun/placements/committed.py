"""Baseline placements committed with the repository: ``results/baseline_placements/``.

The default ``evaluate.py`` call (Table II's six cells and the UD benchmark's 50) places the
four baselines on 4,200 (UD, UAV count) pairs; the best-known searches alone take about 20
minutes on two cores. Their results are deterministic (only complete searches are kept, see
:class:`sb3_mun.placements.cache.BaselineCache`), so they are committed as one ``.npz`` per
cell, written by ``scripts/baseline_placements.py``, and :class:`CommittedPlacements` serves
them to the cache before its disk folder is read.

A file holds, for the ``n`` UDs of one cell:

- ``keys``: ``(n, 32)`` uint8, the SHA-256 digest of :meth:`BaselineCache.key` (UD, scenario
  fields, cache version), so an entry is only used for the very UD and scenario it was
  computed on;
- ``names``: the baselines' cache names with their parameters (e.g.
  ``"kmeans(seed=0,n_init=10)"``), ``rows``: their row names;
- ``positions``: ``(len(names), n, I, 2)`` int8 grid indices, ``served``: ``(len(names), n)``
  int16 served users;
- the best-known search's ``method`` (``(n,)`` str), ``optimal`` (bool), ``upper_bound``
  (int32) and ``restarts`` (int32), for the row named ``"best known"``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from sb3_mun.common.files import PathLike, atomic_path

#: the committed placements of the repository this package was loaded from
COMMITTED_DIR = Path(__file__).resolve().parents[2] / "results" / "baseline_placements"
#: row holding the best-known search's extra fields
_BEST_KNOWN = "best known"


def write_cell(path: PathLike, keys: Sequence[str], names: Sequence[str], rows: Sequence[str],
               entries: Dict[str, List[Dict[str, Any]]]) -> Path:
    """Write one cell's placements (atomically).

    :param path: the ``.npz`` file
    :param keys: per UD, the hex cache key (:meth:`sb3_mun.placements.cache.BaselineCache.key`)
    :param names: per baseline, its cache name with parameters
    :param rows: per baseline, its row name (``entries``' keys)
    :param entries: row name -> per UD the entry (``{"positions", "served", ...}``)
    :return: the path written
    """
    if len(names) != len(rows):
        raise ValueError(f"{len(names)} names for {len(rows)} rows")
    for row in rows:
        if len(entries[row]) != len(keys):
            raise ValueError(f"row {row!r} has {len(entries[row])} entries for {len(keys)} UDs")
        incomplete = [i for i, e in enumerate(entries[row]) if not e.get("complete", True)]
        if incomplete:
            raise ValueError(f"row {row!r}: UDs {incomplete} hold searches cut short by the time "
                             "budget (not reproducible): place them without a budget")
    arrays: Dict[str, np.ndarray] = {
        "keys": np.array([np.frombuffer(bytes.fromhex(k), dtype=np.uint8) for k in keys], dtype=np.uint8),
        "names": np.array(list(names), dtype=str),
        "rows": np.array(list(rows), dtype=str),
        "positions": np.array([[e["positions"] for e in entries[r]] for r in rows], dtype=np.int8),
        "served": np.array([[e["served"] for e in entries[r]] for r in rows], dtype=np.int16),
    }
    if _BEST_KNOWN in rows:
        best = entries[_BEST_KNOWN]
        arrays.update(method=np.array([e["method"] for e in best], dtype=str),
                      optimal=np.array([bool(e["optimal"]) for e in best]),
                      upper_bound=np.array([e["upper_bound"] for e in best], dtype=np.int32),
                      restarts=np.array([e["restarts"] for e in best], dtype=np.int32))
    path = Path(path)
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez_compressed(tmp, **arrays)
    return path


def read_cell(path: PathLike) -> Dict[str, Dict[str, Dict[str, Any]]]:
    """One committed cell as hex cache key -> cache name -> entry (the cache's entry format).

    :param path: the ``.npz`` file
    """
    with np.load(path, allow_pickle=False) as data:
        keys = [bytes(k).hex() for k in data["keys"]]
        names, rows = [str(n) for n in data["names"]], [str(r) for r in data["rows"]]
        positions, served = data["positions"].astype(np.int64), data["served"].astype(np.int64)
        extra = {f: data[f] for f in ("method", "optimal", "upper_bound", "restarts") if f in data.files}
    out: Dict[str, Dict[str, Dict[str, Any]]] = {}
    for i, key in enumerate(keys):
        per_name = out.setdefault(key, {})
        for j, (name, row) in enumerate(zip(names, rows)):
            entry: Dict[str, Any] = {"positions": positions[j, i].tolist(), "served": int(served[j, i])}
            if row == _BEST_KNOWN and extra:
                entry.update(method=str(extra["method"][i]), optimal=bool(extra["optimal"][i]),
                             upper_bound=int(extra["upper_bound"][i]), restarts=int(extra["restarts"][i]),
                             complete=True)
            per_name[name] = entry
    return out


class CommittedPlacements:
    """Read-only placements of the committed ``.npz`` files of a folder, read on first use.

    :param folder: the folder (default :data:`COMMITTED_DIR`; a missing folder holds nothing)
    """

    def __init__(self, folder: Optional[PathLike] = None) -> None:
        self.folder = Path(folder) if folder is not None else COMMITTED_DIR
        self._index: Optional[Dict[str, Dict[str, Dict[str, Any]]]] = None

    def _load(self) -> Dict[str, Dict[str, Dict[str, Any]]]:
        if self._index is None:
            index: Dict[str, Dict[str, Dict[str, Any]]] = {}
            for path in sorted(self.folder.glob("*.npz")) if self.folder.is_dir() else []:
                try:
                    cell = read_cell(path)
                except (OSError, ValueError, KeyError):  # an unreadable file: those UDs are placed anew
                    continue
                for key, per_name in cell.items():
                    index.setdefault(key, {}).update(per_name)
            self._index = index
        return self._index

    def __len__(self) -> int:
        """The (UD, scenario) pairs held."""
        return len(self._load())

    def get(self, key: str, name: str) -> Optional[Dict[str, Any]]:
        """The committed entry of baseline ``name`` (cache name) for cache key ``key``, or ``None``.

        :param key: :meth:`sb3_mun.placements.cache.BaselineCache.key`
        :param name: the baseline's cache name with its parameters
        """
        entry = self._load().get(key, {}).get(name)
        return None if entry is None else dict(entry, positions=[list(p) for p in entry["positions"]])
