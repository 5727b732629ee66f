"""Make the radio-map tables of :mod:`sb3_mun.core.radio_map` with Sionna RT.

For a scene, the area is the largest square of whole grid cells that fits inside the scene's
buildings' bounding box, centred on it. A transmitter (an isotropic, vertically polarised
antenna) hovers at every intersection at the UAV altitude; Sionna RT's ``RadioMapSolver``
computes each one's path gain over the ground cells at the users' height (a plane over flat
ground; over terrain, San Francisco's, a mesh of two triangles per cell following it, and each
UAV at its altitude above the terrain under its intersection) (line of sight,
specular reflections and refraction through the ITU materials, ``max_depth`` bounces,
``samples_per_tx`` rays per transmitter, a fixed seed), and a second, line-of-sight-only solve
gives each cell's line-of-sight flag. The ground mask comes from rays cast straight down onto a
3 x 3 lattice in each ground cell: a cell is a street where every one of them reaches the
ground (an object named ``ground``, ``Plane`` or ``Terrain``) below ``ground_z_m``.

Sionna RT runs on the CPU through LLVM (``DRJIT_LIBLLVM_PATH``, LLVM 19: docs/model.md).
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path
from typing import Any, Dict, Optional, Tuple

import numpy as np

from sb3_mun.common.files import PathLike
from sb3_mun.core.radio_map import TABLES_DIR, free_space_loss_db, table_meta, write_table

#: the city scenes Sionna RT ships (``sionna.rt.scene.<name>``)
SCENES = ("munich", "etoile", "florence", "san_francisco")
#: the committed tables' UAV altitudes (m): the paper's, and the usual legal ceiling for drones
ALTITUDES_M = (350.0, 120.0)
#: the solver settings of the committed tables
SOLVER = dict(samples_per_tx=10**6, max_depth=3, los=True, specular_reflection=True, diffuse_reflection=False,
              refraction=True, diffraction=False, seed=1)
#: users' height above the ground (m; Sionna RT's default measurement plane)
USER_HEIGHT_M = 1.5
#: ground cells' side (m)
GROUND_CELL_M = 10.0
#: step of the quantised excess loss (dB)
QUANT_DB = 0.05
#: names of the objects that are the ground
GROUND_OBJECTS = ("ground", "plane", "terrain")
#: the default libLLVM Dr.Jit loads (Debian's libllvm19)
LLVM_PATH = "/usr/lib/x86_64-linux-gnu/libLLVM-19.so"


def _rt():
    """Import Sionna RT (with LLVM 19 when ``DRJIT_LIBLLVM_PATH`` is unset and it is installed)."""
    if "DRJIT_LIBLLVM_PATH" not in os.environ and Path(LLVM_PATH).is_file():
        os.environ["DRJIT_LIBLLVM_PATH"] = LLVM_PATH
    try:
        import mitsuba as mi
        import sionna.rt as rt
    except ImportError as exc:  # pragma: no cover - the extra is missing
        raise ImportError("making radio maps needs Sionna RT: pip install -e .[raytracing] "
                          "(and LLVM 19, docs/model.md)") from exc
    return rt, mi


def versions() -> Dict[str, str]:
    """The versions of Sionna RT, Mitsuba and Dr.Jit."""
    from importlib.metadata import version

    return {name: version(name) for name in ("sionna-rt", "mitsuba", "drjit")}


def load_scene(name: str, carrier_mhz: float):
    """A Sionna RT scene (a city name of :data:`SCENES`, ``"flat"`` for an empty one), its
    antennas isotropic and vertically polarised, at the carrier.

    :param name: the scene
    :param carrier_mhz: carrier frequency (MHz)
    """
    rt, _ = _rt()
    scene = rt.load_scene() if name == "flat" else rt.load_scene(getattr(rt.scene, name))
    scene.frequency = carrier_mhz * 1e6
    scene.tx_array = rt.PlanarArray(num_rows=1, num_cols=1, pattern="iso", polarization="V")
    scene.rx_array = rt.PlanarArray(num_rows=1, num_cols=1, pattern="iso", polarization="V")
    return scene


def square_of(scene, cell_m: float) -> Tuple[Tuple[float, float], int]:
    """The largest square of whole grid cells inside the bounding box of the scene's buildings
    (every object but the ground), centred on it.

    :param scene: a Sionna RT scene
    :param cell_m: side of a grid cell (m)
    :return: the square's corner ``(x, y)`` in scene coordinates (m) and its cells per side
    """
    lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
    for name, obj in scene.objects.items():
        if name.lower() in GROUND_OBJECTS:
            continue
        box = obj.mi_mesh.bbox()
        lo = np.minimum(lo, [box.min.x, box.min.y])
        hi = np.maximum(hi, [box.max.x, box.max.y])
    n = int(math.floor(min(hi - lo) / cell_m))
    centre = (lo + hi) / 2.0
    return (float(centre[0] - n * cell_m / 2), float(centre[1] - n * cell_m / 2)), n


def ground_mask(scene, origin: Tuple[float, float], n_ground: int, ground_cell_m: float,
                ground_z_m: float = 0.5) -> np.ndarray:
    """Street cells ``(G, G)`` (``[gx, gy]``): every ray of a 3 x 3 lattice in the cell, cast
    straight down, reaches the ground first (below ``ground_z_m``, or a ground object).

    :param scene: a Sionna RT scene
    :param origin: the square's corner in scene coordinates (m)
    :param n_ground: ground cells per side
    :param ground_cell_m: ground cell side (m)
    :param ground_z_m: height below which a hit is the ground (m)
    """
    _, mi = _rt()
    offsets = (np.arange(3) + 0.5) / 3.0 * ground_cell_m
    gx, gy, ox, oy = np.meshgrid(np.arange(n_ground), np.arange(n_ground), offsets, offsets, indexing="ij")
    x = origin[0] + gx * ground_cell_m + ox
    y = origin[1] + gy * ground_cell_m + oy
    top = 10_000.0
    ray = mi.Ray3f(mi.Point3f(mi.Float(x.ravel()), mi.Float(y.ravel()), mi.Float(np.full(x.size, top))),
                   mi.Vector3f(0.0, 0.0, -1.0))
    hit = scene.mi_scene.ray_intersect(ray)
    z = hit.p.z.numpy()
    ground_ids = {id(obj.mi_mesh) for name, obj in scene.objects.items() if name.lower() in GROUND_OBJECTS}
    on_ground = z < ground_z_m
    if ground_ids:  # terrain: a hit on a ground object at any height
        shapes = hit.shape
        ptrs = [s for s in (obj.mi_mesh for name, obj in scene.objects.items() if name.lower() in GROUND_OBJECTS)]
        for mesh in ptrs:
            on_ground |= (shapes == mi.ShapePtr(mesh)).numpy()
    on_ground &= hit.is_valid().numpy()
    return on_ground.reshape(x.shape).all(axis=(2, 3))


def terrain_heights(scene, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Heights (m) of the ground objects under points ``(x, y)`` (scene coordinates): a ray cast
    straight down, continued through every other object; 0 where there is no ground object.

    :param scene: a Sionna RT scene
    :param x: x coordinates (m)
    :param y: y coordinates (m), the same shape
    """
    _, mi = _rt()
    grounds = [obj.mi_mesh for name, obj in scene.objects.items() if name.lower() in GROUND_OBJECTS]
    x, y = np.asarray(x, dtype=np.float64).ravel(), np.asarray(y, dtype=np.float64).ravel()
    out = np.zeros(x.size)
    if not grounds:
        return out.reshape(np.shape(x))
    z = np.full(x.size, 10_000.0)
    todo = np.arange(x.size)
    for _ in range(64):
        ray = mi.Ray3f(mi.Point3f(mi.Float(x[todo]), mi.Float(y[todo]), mi.Float(z[todo])), mi.Vector3f(0.0, 0.0, -1.0))
        hit = scene.mi_scene.ray_intersect(ray)
        hz, valid = hit.p.z.numpy(), hit.is_valid().numpy()
        on = np.zeros(todo.size, dtype=bool)
        for mesh in grounds:
            on |= (hit.shape == mi.ShapePtr(mesh)).numpy()
        done = on & valid
        out[todo[done]] = hz[done]
        z[todo] = hz - 1e-3
        todo = todo[valid & ~done]
        if not todo.size:
            break
    return out


def _surface(mi, origin, n_g: int, ground_cell_m: float, heights: np.ndarray, user_height_m: float):
    """A measurement mesh ``user_height_m`` above the terrain: two triangles per ground cell,
    cell ``(gx, gy)``'s faces ``2 (gx n_g + gy)`` and the next."""
    i, j = np.meshgrid(np.arange(n_g + 1), np.arange(n_g + 1), indexing="ij")
    verts = np.stack([origin[0] + i * ground_cell_m, origin[1] + j * ground_cell_m, heights + user_height_m], axis=-1)
    gx, gy = np.meshgrid(np.arange(n_g), np.arange(n_g), indexing="ij")
    a, b = gx * (n_g + 1) + gy, (gx + 1) * (n_g + 1) + gy
    faces = np.stack([np.stack([a, b, b + 1], -1), np.stack([a, b + 1, a + 1], -1)], axis=2).reshape(-1, 3)
    mesh = mi.Mesh("measurement_surface", vertex_count=verts.size // 3, face_count=len(faces),
                   has_vertex_normals=False, has_vertex_texcoords=False)
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float(verts.reshape(-1).astype(np.float32))
    params["faces"] = mi.UInt32(faces.reshape(-1).astype(np.uint32))
    params.update()
    return mesh


def solve_windows(scene, origin: Tuple[float, float], grid_cells: int, cell_m: float, altitude_m: float,
                  carrier_mhz: float, half: int, user_height_m: float = USER_HEIGHT_M,
                  ground_cell_m: float = GROUND_CELL_M, solver: Optional[Dict[str, Any]] = None,
                  los_only: bool = False) -> Tuple[np.ndarray, np.ndarray, float]:
    """Ray-trace every intersection's window: excess loss over free space and line-of-sight flags.

    :param scene: a Sionna RT scene (its transmitters are replaced)
    :param origin: the square's corner in scene coordinates (m)
    :param grid_cells: grid cells per side
    :param cell_m: grid cell side (m)
    :param altitude_m: UAV altitude above the ground under its intersection (m)
    :param carrier_mhz: carrier (MHz)
    :param half: window cells on each side of an intersection
    :param user_height_m: the users' height above the ground (m): a plane where the ground is
        flat, else a mesh following the terrain
    :param ground_cell_m: ground cell side (m)
    :param solver: ``RadioMapSolver`` settings (default :data:`SOLVER`)
    :param los_only: the main solve is line of sight only too (a validation)
    :return: ``excess_db (I_grid, W, W)`` (NaN: no ray), ``los (I_grid, W, W)``, solve seconds
    """
    rt, mi = _rt()
    solver = dict(SOLVER if solver is None else solver)
    for name in list(scene.transmitters):
        scene.remove(name)
    m = grid_cells + 1
    side = grid_cells * cell_m
    n_g = int(round(side / ground_cell_m))
    lattice = np.arange(n_g + 1) * ground_cell_m
    vx, vy = np.meshgrid(origin[0] + lattice, origin[1] + lattice, indexing="ij")
    heights = terrain_heights(scene, vx, vy).reshape(vx.shape)
    c = int(round(cell_m / ground_cell_m))
    for ix in range(m):
        for iy in range(m):
            scene.add(rt.Transmitter(name=f"uav_{ix}_{iy}", position=[float(origin[0] + ix * cell_m), float(origin[1] + iy * cell_m),
                                                                      float(altitude_m + heights[ix * c, iy * c])]))
    terrain = float(np.ptp(heights)) > 0.5
    if terrain:
        plane = dict(measurement_surface=_surface(mi, origin, n_g, ground_cell_m, heights, user_height_m))
    else:
        plane = dict(center=mi.Point3f(origin[0] + side / 2, origin[1] + side / 2, user_height_m),
                     orientation=mi.Point3f(0.0, 0.0, 0.0), size=mi.Point2f(side, side),
                     cell_size=mi.Point2f(ground_cell_m, ground_cell_m))

    def grid_of(radio_map) -> np.ndarray:  # (tx, y, x), as the planar map
        pg = np.asarray(radio_map.path_gain.numpy(), dtype=np.float64)
        return pg.reshape(m * m, n_g, n_g, 2).mean(axis=-1).transpose(0, 2, 1) if terrain else pg

    los_settings = dict(solver, max_depth=0, specular_reflection=False, refraction=False, diffuse_reflection=False)
    start = time.perf_counter()
    gain = grid_of(rt.RadioMapSolver()(scene, **plane, **(los_settings if los_only else solver)))
    seconds = time.perf_counter() - start
    sight = grid_of(rt.RadioMapSolver()(scene, **plane, **los_settings)) > 0
    if gain.shape != (m * m, n_g, n_g):
        raise RuntimeError(f"radio map of shape {gain.shape}, expected {(m * m, n_g, n_g)}")
    w = 2 * half
    excess = np.full((m * m, w, w), np.nan)
    los = np.zeros((m * m, w, w), dtype=bool)
    a = np.arange(w)
    for ix in range(m):
        for iy in range(m):
            k = ix * m + iy
            gx, gy = ix * c - half + a, iy * c - half + a
            okx, oky = (gx >= 0) & (gx < n_g), (gy >= 0) & (gy < n_g)
            sub = np.ix_(okx, oky)
            g = gain[k][np.ix_(gy[oky], gx[okx])].T  # [gx, gy]
            cx, cy = np.meshgrid((gx[okx] + 0.5) * ground_cell_m, (gy[oky] + 0.5) * ground_cell_m, indexing="ij")
            # the reader's free-space reference (flat ground): the excess holds the terrain's share
            d = np.sqrt((cx - ix * cell_m) ** 2 + (cy - iy * cell_m) ** 2 + (altitude_m - user_height_m) ** 2)
            with np.errstate(divide="ignore"):
                ex = -10.0 * np.log10(g) - free_space_loss_db(d, carrier_mhz)
            excess[k][sub] = np.where(g > 0, ex, np.nan)
            los[k][sub] = sight[k][np.ix_(gy[oky], gx[okx])].T
    return excess, los, seconds


def make_table(scene_name: str, altitude_m: float, path: Optional[PathLike] = None, carrier_mhz: float = 2000.0,
               cell_m: float = 100.0, aperture_deg: float = 60.0, solver: Optional[Dict[str, Any]] = None,
               grid_cells: Optional[int] = None, los_only: bool = False) -> Path:
    """Ray-trace one scene at one altitude and write its table.

    :param scene_name: a name of :data:`SCENES`, or ``"flat"`` (no buildings; give ``grid_cells``)
    :param altitude_m: UAV altitude (m)
    :param path: the ``.npz`` (default: the committed ``<scene>_<altitude>m.npz``)
    :param carrier_mhz: carrier (MHz)
    :param cell_m: grid cell side (m)
    :param aperture_deg: the antenna aperture the windows cover (degrees)
    :param solver: ``RadioMapSolver`` settings (default :data:`SOLVER`)
    :param grid_cells: cells per side (default: the largest square of the scene)
    :param los_only: line of sight only (the free-space validation)
    """
    solver = dict(SOLVER if solver is None else solver)
    start = time.perf_counter()
    scene = load_scene(scene_name, carrier_mhz)
    if scene_name == "flat":
        if grid_cells is None:
            raise ValueError("make_table('flat', ...): give grid_cells (an empty scene has no square)")
        origin = (0.0, 0.0)
    else:
        origin, n = square_of(scene, cell_m)
        grid_cells = n if grid_cells is None else grid_cells
    n_g = int(round(grid_cells * cell_m / GROUND_CELL_M))
    ground = (np.ones((n_g, n_g), dtype=bool) if scene_name == "flat"
              else ground_mask(scene, origin, n_g, GROUND_CELL_M))
    meta = table_meta(scene_name, grid_cells, cell_m, GROUND_CELL_M, altitude_m, carrier_mhz, aperture_deg,
                      USER_HEIGHT_M, origin, QUANT_DB, dict(solver, los_only=los_only), versions())
    excess, los, solve_s = solve_windows(scene, origin, grid_cells, cell_m, altitude_m, carrier_mhz, meta["half"],
                                         solver=solver, los_only=los_only)
    meta.update(solve_s=round(solve_s, 1), total_s=round(time.perf_counter() - start, 1),
                street_share=round(float(ground.mean()), 4),
                antennas="isotropic, vertical polarisation, one element at each end",
                area="the largest square of whole grid cells inside the buildings' bounding box, centred")
    if path is None:
        path = TABLES_DIR / f"{scene_name}_{altitude_m:g}m.npz"
    return write_table(path, meta, excess, los, ground)
