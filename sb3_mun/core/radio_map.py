"""Ray-traced radio maps: a table of path gains per (UAV intersection, ground cell), read from
a committed file, and the compiled lookup the channel's :func:`~sb3_mun.core.channel.link` uses
under ``MUNConfig(channel="radio_map")``.

A table is a compressed ``.npz`` (made by :mod:`sb3_mun.raytracing`, which needs Sionna RT; this
module needs numpy and numba only):

- ``excess_db``: int16 ``(I_grid, W, W)``, the excess loss over free space of every ground cell
  of a window of ``W = 2 * half`` cells centred on each intersection, in steps of
  ``meta["quant_db"]`` dB; :data:`NO_PATH` where no ray reached the cell (gain 0). Intersection
  ``k = ix * (grid_cells + 1) + iy``; window cell ``(a, b)`` is ground cell
  ``(ix * c - half + a, iy * c - half + b)``, ``c = cell_m / ground_cell_m``.
- ``los``: the same cells' line-of-sight flags (a line-of-sight-only solve), ``np.packbits``;
- ``ground``: ``(G, G)`` street mask, ``ground[gx, gy]`` true where the ground cell lies outside
  every building footprint, ``np.packbits``;
- ``meta``: JSON: scene, area, altitude, carrier, users' height, solver settings, library
  versions (:func:`table_meta`).

A link's gain is that of the ground cell the user stands in:
``G = 10^(-(FSPL(d) + excess)/10)``, ``d`` the 3-D distance from the UAV to the cell's centre at
the users' height. :func:`load` dequantises a table once into linear gains; the record the
kernels take holds the gains' address (kept alive by this module for the life of the process).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any, Dict, NamedTuple, Optional, Tuple

import numba as nb
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from sb3_mun.common.files import PathLike, atomic_path
from sb3_mun.common.radio_tables import FORMAT, TABLES_DIR, available_tables, check_meta, resolve

#: code of a cell no ray reached (gain 0)
NO_PATH = -32768
#: speed of light (m/s), as Sionna RT uses it
SPEED_OF_LIGHT_M_S = 299792458.0


def free_space_loss_db(distance_m: np.ndarray, carrier_mhz: float) -> np.ndarray:
    """Free-space path loss ``20 log10(4 pi d f / c)`` (dB) of an isotropic link.

    :param distance_m: 3-D distances (m)
    :param carrier_mhz: carrier frequency (MHz)
    """
    return 20.0 * np.log10(4.0 * math.pi * np.asarray(distance_m, dtype=np.float64) * carrier_mhz * 1e6
                           / SPEED_OF_LIGHT_M_S)


class RadioMapTable(NamedTuple):
    """One loaded table.

    :param path: its file
    :param meta: its metadata (:func:`table_meta`)
    :param excess_db: excess loss over free space ``(I_grid, W, W)`` (dB; NaN: no ray reached)
    :param los: line-of-sight flags ``(I_grid, W, W)``
    :param ground: street mask ``(G, G)``, ``[gx, gy]``
    :param gain: linear gains ``(I_grid, W, W)`` (0 where no ray reached or outside the area)
    """

    path: Path
    meta: Dict[str, Any]
    excess_db: np.ndarray
    los: np.ndarray
    ground: np.ndarray
    gain: np.ndarray

    @property
    def half(self) -> int:
        """Ground cells of the window on each side of an intersection."""
        return int(self.meta["half"])

    @property
    def side_m(self) -> float:
        """Side of the mapped square (m)."""
        return float(self.meta["grid_cells"] * self.meta["cell_m"])

    def cell_centres(self, k: int) -> Tuple[np.ndarray, np.ndarray]:
        """Area coordinates (m) of the centres of intersection ``k``'s window cells, each ``(W, W)``."""
        m, c, g = self.meta["grid_cells"] + 1, self.cells_per_cell, self.meta["ground_cell_m"]
        ix, iy = divmod(k, m)
        a = np.arange(2 * self.half)
        gx = ix * c - self.half + a
        gy = iy * c - self.half + a
        return np.meshgrid((gx + 0.5) * g, (gy + 0.5) * g, indexing="ij")

    @property
    def cells_per_cell(self) -> int:
        """Ground cells per grid cell's side."""
        return int(round(self.meta["cell_m"] / self.meta["ground_cell_m"]))

    def street(self, users_xy: np.ndarray) -> np.ndarray:
        """Whether each user ``(U, 2)`` (m) stands in a street cell (outside every footprint)."""
        g = float(self.meta["ground_cell_m"])
        n = self.ground.shape[0]
        idx = np.clip(np.floor(np.asarray(users_xy, dtype=np.float64) / g).astype(np.int64), 0, n - 1)
        return self.ground[idx[:, 0], idx[:, 1]]


def table_meta(scene: str, grid_cells: int, cell_m: float, ground_cell_m: float, altitude_m: float,
               carrier_mhz: float, aperture_deg: float, user_height_m: float, origin_m: Tuple[float, float],
               quant_db: float, solver: Dict[str, Any], versions: Dict[str, str], **extra: Any) -> Dict[str, Any]:
    """The metadata of a table (what a reader checks, and its provenance).

    :param scene: the scene (a Sionna RT scene name, or a description)
    :param grid_cells: grid cells per side of the mapped square
    :param cell_m: side of one grid cell (m)
    :param ground_cell_m: side of one ground cell (m)
    :param altitude_m: UAV altitude (m)
    :param carrier_mhz: carrier frequency (MHz)
    :param aperture_deg: the antenna aperture the windows cover (degrees): every user within
        ``altitude tan(aperture / 2)`` of an intersection lies in its window
    :param user_height_m: the users' height above the ground (m)
    :param origin_m: the square's corner ``(x, y)`` in the scene's coordinates (m)
    :param quant_db: step of the quantised excess loss (dB)
    :param solver: the solver's settings (rays, bounces, seeds, interactions)
    :param versions: library versions
    :param extra: more provenance (timings, shares)
    """
    radius = altitude_m * math.tan(math.radians(aperture_deg) / 2.0)
    return dict(format=FORMAT, scene=scene, grid_cells=int(grid_cells), cell_m=float(cell_m),
                ground_cell_m=float(ground_cell_m), altitude_m=float(altitude_m), carrier_mhz=float(carrier_mhz),
                aperture_deg=float(aperture_deg), half=int(math.floor(radius / ground_cell_m)) + 1,
                user_height_m=float(user_height_m), origin_m=[float(origin_m[0]), float(origin_m[1])],
                quant_db=float(quant_db), solver=dict(solver), versions=dict(versions), **extra)


def write_table(path: PathLike, meta: Dict[str, Any], excess_db: np.ndarray, los: np.ndarray,
                ground: np.ndarray) -> Path:
    """Quantise and write a table (atomically, compressed).

    :param path: the ``.npz`` to write
    :param meta: :func:`table_meta`
    :param excess_db: excess loss over free space ``(I_grid, W, W)`` (dB; NaN or +inf: no ray)
    :param los: line-of-sight flags ``(I_grid, W, W)``
    :param ground: street mask ``(G, G)``
    """
    excess_db = np.asarray(excess_db, dtype=np.float64)
    code = np.full(excess_db.shape, NO_PATH, dtype=np.int16)
    ok = np.isfinite(excess_db)
    q = np.round(excess_db[ok] / meta["quant_db"])
    if q.size and (q.min() <= NO_PATH or q.max() > 32767):
        raise ValueError(f"excess_db: values in [{excess_db[ok].min():.1f}, {excess_db[ok].max():.1f}] dB do not fit "
                         f"int16 steps of {meta['quant_db']} dB")
    code[ok] = q.astype(np.int16)
    path = Path(path)
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez_compressed(tmp, excess_db=code, los=np.packbits(np.asarray(los, dtype=bool), axis=None),
                            ground=np.packbits(np.asarray(ground, dtype=bool), axis=None),
                            meta=np.array(json.dumps(meta, sort_keys=True)))
    return path


@functools.lru_cache(maxsize=None)
def _load(path: Path, mtime_ns: int) -> RadioMapTable:
    with np.load(path) as data:
        meta = json.loads(str(data["meta"]))
        code = data["excess_db"]
        shape = code.shape
        los = np.unpackbits(data["los"], count=int(np.prod(shape))).astype(bool).reshape(shape)
        n_g = int(round(meta["grid_cells"] * meta["cell_m"] / meta["ground_cell_m"]))
        ground = np.unpackbits(data["ground"], count=n_g * n_g).astype(bool).reshape(n_g, n_g)
    if meta.get("format") != FORMAT:
        raise ValueError(f"{path}: radio-map format {meta.get('format')!r}, this reader reads {FORMAT}")
    excess = np.where(code == NO_PATH, np.nan, code.astype(np.float64) * meta["quant_db"])
    table = RadioMapTable(path, meta, excess, los, ground, np.zeros(shape))
    gain = table.gain
    for k in range(shape[0]):
        cx, cy = table.cell_centres(k)
        ix, iy = divmod(k, meta["grid_cells"] + 1)
        d = np.sqrt((cx - ix * meta["cell_m"]) ** 2 + (cy - iy * meta["cell_m"]) ** 2
                    + (meta["altitude_m"] - meta["user_height_m"]) ** 2)
        g = 10.0 ** (-(free_space_loss_db(d, meta["carrier_mhz"]) + excess[k]) / 10.0)
        inside = (cx > 0) & (cx < table.side_m) & (cy > 0) & (cy < table.side_m)
        gain[k] = np.where(inside & np.isfinite(g), g, 0.0)
    gain.setflags(write=False)
    return table


def load(path: PathLike) -> RadioMapTable:
    """A table, read once per process (and kept: the compiled lookup holds its gains' address).

    :param path: the ``.npz`` (:func:`resolve`)
    """
    path = Path(path).resolve()
    return _load(path, path.stat().st_mtime_ns)


@functools.lru_cache(maxsize=None)
def _digest(path: Path, mtime_ns: int) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def digest_of(cfg) -> str:
    """The first 16 hex digits of the SHA-256 of a scenario's table file (the baseline cache
    keys it, so that a remade table is placed again).

    :param cfg: a ``MUNConfig(channel="radio_map")``
    """
    path = resolve(cfg.radio_map, cfg.altitude_m).resolve()
    return _digest(path, path.stat().st_mtime_ns)


def table_of(cfg) -> RadioMapTable:
    """The table of a ``MUNConfig(channel="radio_map")``, checked against the scenario.

    :param cfg: the scenario
    :raises ValueError: a table that does not match its grid, altitude, carrier or coverage
    """
    table = load(resolve(cfg.radio_map, cfg.altitude_m))
    check(table, cfg)
    return table


def check(table: RadioMapTable, cfg) -> None:
    """Raise a ``ValueError`` naming the field where a table does not fit a scenario
    (:func:`sb3_mun.common.radio_tables.check_meta`).

    :param table: the table
    :param cfg: the scenario (a ``MUNConfig``)
    """
    check_meta(table.meta, table.path, cfg)


# --------------------------------------------------------------------------- compiled lookup
def footprint_cells(table: RadioMapTable) -> np.ndarray:
    """Whether each window cell ``(I_grid, W, W)`` touches a building footprint (not a street;
    cells outside the square: false)."""
    g, n = float(table.meta["ground_cell_m"]), table.ground.shape[0]
    out = np.zeros(table.gain.shape, dtype=bool)
    for k in range(out.shape[0]):
        cx, cy = table.cell_centres(k)
        gx, gy = np.floor(cx / g).astype(np.int64), np.floor(cy / g).astype(np.int64)
        inside = (gx >= 0) & (gx < n) & (gy >= 0) & (gy < n)
        out[k][inside] = ~table.ground[gx[inside], gy[inside]]
    return out


_INDOOR: Dict[Tuple[Path, float], np.ndarray] = {}


def indoor_gain(table: RadioMapTable, indoor_loss_db: float) -> np.ndarray:
    """The table's gains with ``indoor_loss_db`` added to the loss of every cell touching a
    footprint (made once per process and loss, and kept).

    :param table: the table
    :param indoor_loss_db: the penetration loss (dB)
    """
    key = (table.path, float(indoor_loss_db))
    if key not in _INDOOR:
        gain = np.where(footprint_cells(table), table.gain * 10.0 ** (-indoor_loss_db / 10.0), table.gain)
        gain.setflags(write=False)
        _INDOOR[key] = gain
    return _INDOOR[key]


def map_params(cfg) -> Tuple[int, int, int, int, float, float]:
    """The radio-map fields of the channel record (:class:`~sb3_mun.core.channel.ChannelParams`),
    zeros without a radio map: ``map_address`` (of the table's linear gains, float64, C order),
    ``map_pid`` (the process that loaded them: the address is valid there only), ``map_half``
    (ground cells of a window on each side of its intersection), ``map_cells_per_cell`` (ground
    cells per grid cell's side), ``map_ground_m`` (ground cell side, m), ``map_side_m`` (side of
    the mapped square, m).

    :param cfg: the scenario
    """
    if cfg.channel != "radio_map":
        return 0, 0, 0, 0, 0.0, 0.0
    table = table_of(cfg)
    gain = indoor_gain(table, float(cfg.indoor_loss_db))
    return (int(gain.ctypes.data), _getpid(), table.half, table.cells_per_cell, float(table.meta["ground_cell_m"]),
            table.side_m)


def _getpid() -> int:
    return os.getpid()


@intrinsic
def _c_getpid(typingctx):
    """The C library's ``getpid()`` (a symbol call, so that the kernels stay cacheable)."""
    sig = types.int64()

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(32), [])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "getpid")
        return builder.sext(builder.call(fn, []), ir.IntType(64))

    return sig, codegen


@intrinsic
def _as_f64_pointer(typingctx, address):
    """An int64 address as a ``float64*``."""
    sig = types.CPointer(types.float64)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return sig, codegen


@nb.njit(cache=True)
def map_view(p):
    """The gains of a record's table as a flat array (raises when the record was made in
    another process, where its address means nothing)."""
    if p.map_pid != _c_getpid():
        raise ValueError("channel='radio_map': this channel record was made in another process; "
                         "build it here (ChannelParams.from_config)")
    w = 2 * p.map_half
    m = int(round(p.map_side_m / (p.map_cells_per_cell * p.map_ground_m))) + 1
    return nb.carray(_as_f64_pointer(p.map_address), (m * m * w * w,))


@nb.njit(cache=True)
def map_gain(table, p, ux: float, uy: float, vx: float, vy: float) -> float:
    """The table's gain of the link from a UAV at ``(vx, vy)`` (an intersection) to a user at
    ``(ux, uy)`` (m), the user within the window's reach.

    :param table: :func:`map_view`
    :param p: the channel record's element
    """
    side, g, c, half = p.map_side_m, p.map_ground_m, p.map_cells_per_cell, p.map_half
    if not (0.0 <= ux <= side and 0.0 <= uy <= side):
        raise ValueError("channel='radio_map': a user stands outside the mapped area [0, grid_cells * cell_m]^2")
    cell = c * g
    m = int(round(side / cell)) + 1
    ix = int(round(vx / cell))
    iy = int(round(vy / cell))
    if abs(vx - ix * cell) > 1e-6 or abs(vy - iy * cell) > 1e-6 or not (0 <= ix < m and 0 <= iy < m):
        raise ValueError("channel='radio_map': a UAV off the grid's intersections (the table has one per intersection)")
    n_g = m * c - c
    gx = min(int(math.floor(ux / g)), n_g - 1)
    gy = min(int(math.floor(uy / g)), n_g - 1)
    a = gx - (ix * c - half)
    b = gy - (iy * c - half)
    w = 2 * half
    if not (0 <= a < w and 0 <= b < w):
        return 0.0
    return table[((ix * m + iy) * w + a) * w + b]


def street_users(cfg, users_xy: np.ndarray) -> np.ndarray:
    """Whether each user stands in a street cell of the scenario's radio map.

    :param cfg: a ``MUNConfig(channel="radio_map")``
    :param users_xy: user positions ``(U, 2)`` (m)
    """
    return table_of(cfg).street(users_xy)


def scenario_of(cfg, radio_map: str):
    """A scenario flown over a table: ``cfg`` with the table's grid (cells per side, cell side),
    ``channel="radio_map"`` and ``radio_map``, at ``cfg``'s altitude (every other field kept).

    :param cfg: a ``MUNConfig`` (its altitude picks a committed table)
    :param radio_map: a committed scene name or the path of an ``.npz``
    :raises ValueError: no table of that name at ``cfg.altitude_m``
    """
    meta = meta_of(radio_map, cfg.altitude_m)
    return dataclasses.replace(cfg, grid_cells=int(meta["grid_cells"]), cell_m=float(meta["cell_m"]),
                               channel="radio_map", radio_map=radio_map)


def meta_of(radio_map: str, altitude_m: Optional[float] = None) -> Dict[str, Any]:
    """A table's metadata (a committed name needs the altitude).

    :param radio_map: a committed scene name or a path
    :param altitude_m: the UAV altitude (m), for a name
    """
    return load(resolve(radio_map, altitude_m if altitude_m is not None else float("nan"))).meta


__all__ = ["FORMAT", "NO_PATH", "TABLES_DIR", "RadioMapTable", "available_tables", "check", "digest_of",
           "free_space_loss_db", "indoor_gain", "load", "map_gain", "map_params", "map_view", "meta_of",
           "resolve", "scenario_of", "street_users", "table_meta", "table_of", "write_table"]
