"""The radio-map tables' files: where the committed ones are, which file a
``MUNConfig.radio_map`` names, and whether a table's metadata fits a scenario.

numpy and json only, so that :class:`~sb3_mun.config.MUNConfig` checks its table when it is
built; :mod:`sb3_mun.core.radio_map` reads the tables' contents (its docstring has the format).
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path
from typing import Any, Dict, Tuple

import numpy as np

#: folder of the committed tables, ``<scene>_<altitude>m.npz`` (package data)
TABLES_DIR = Path(__file__).resolve().parent.parent / "core" / "radio_maps"
#: the file format's version (``meta["format"]``)
FORMAT = 1


def available_tables() -> Tuple[str, ...]:
    """The committed tables' names, ``<scene>_<altitude>m``."""
    return tuple(sorted(p.stem for p in TABLES_DIR.glob("*.npz")))


def resolve(radio_map: str, altitude_m: float) -> Path:
    """The file of a table: a committed scene name (the table at ``altitude_m``) or a path.

    :param radio_map: ``MUNConfig.radio_map``
    :param altitude_m: the UAV altitude (m)
    :raises ValueError: no such table
    """
    path = Path(radio_map)
    if path.suffix == ".npz":
        if not path.is_file():
            raise ValueError(f"MUNConfig.radio_map={radio_map!r}: no such file")
        return path
    committed = TABLES_DIR / f"{radio_map}_{altitude_m:g}m.npz"
    if not committed.is_file():
        raise ValueError(f"MUNConfig.radio_map={radio_map!r}: no committed table for altitude_m={altitude_m:g} "
                         f"(committed: {', '.join(available_tables()) or 'none'}; or give a path to an .npz)")
    return committed


@functools.lru_cache(maxsize=None)
def _meta(path: Path, mtime_ns: int) -> Dict[str, Any]:
    with np.load(path) as data:
        meta = json.loads(str(data["meta"]))
    if meta.get("format") != FORMAT:
        raise ValueError(f"{path}: radio-map format {meta.get('format')!r}, this reader reads {FORMAT}")
    return meta


def read_meta(path: Path) -> Dict[str, Any]:
    """A table's metadata (read once per file version).

    :param path: the ``.npz``
    """
    path = Path(path).resolve()
    return _meta(path, path.stat().st_mtime_ns)


def check_meta(meta: Dict[str, Any], path: Path, cfg) -> None:
    """Raise a ``ValueError`` naming the field where a table does not fit a scenario: its grid,
    cell size, altitude or carrier, or an aperture whose coverage radius reaches past its windows.

    :param meta: the table's metadata
    :param path: its file (named in the message)
    :param cfg: the scenario (a ``MUNConfig``)
    """
    where = f"the radio map {Path(path).name} ({meta['scene']})"
    for name in ("grid_cells", "cell_m", "altitude_m", "carrier_mhz"):
        mine = getattr(cfg, name)
        if not math.isclose(float(mine), float(meta[name]), rel_tol=0.0, abs_tol=1e-9):
            raise ValueError(f"MUNConfig.{name}={mine!r}: {where} was made for {name}={meta[name]!r}")
    reach = meta["half"] * meta["ground_cell_m"]
    if cfg.coverage_radius_m >= reach:
        raise ValueError(f"MUNConfig.aperture_deg={cfg.aperture_deg!r}: the coverage radius "
                         f"{cfg.coverage_radius_m:.1f} m reaches past {where}'s windows ({reach:g} m, made for "
                         f"aperture_deg={meta['aperture_deg']:g})")


def check(cfg) -> Tuple[Path, Dict[str, Any]]:
    """The file and metadata of a ``MUNConfig(channel="radio_map")``'s table, checked against it.

    :param cfg: the scenario
    :raises ValueError: no such table, or one that does not fit (:func:`check_meta`)
    """
    path = resolve(cfg.radio_map, cfg.altitude_m)
    meta = read_meta(path)
    check_meta(meta, path, cfg)
    return path, meta
