"""What the ray tracer shows that the formulas do not: per committed radio map, the share of
line-of-sight links by elevation angle against Al-Hourani et al.'s curve (fitted, and the
published environment nearest to it), and the excess loss over free space by elevation, for
links to street cells and to cells touching a building footprint.

A link is a (UAV intersection, ground cell) pair of the table's windows, the cell inside the
mapped square; its elevation is ``atan2(H - h_user, d)`` from the cell's centre. The windows
reach the coverage radius of the tables' 60-degree aperture, so the elevations span
``[atan(1 / tan 30°) ≈ 56°, 90°]`` (links beyond the cone neither serve nor interfere).
"""

from __future__ import annotations

import math
from typing import Any, Dict, Sequence

import numpy as np

from sb3_mun.common.files import PathLike
from sb3_mun.config import AL_HOURANI_ENVS
from sb3_mun.core.radio_map import RadioMapTable, available_tables, load, resolve

#: elevation bins (degrees)
ELEVATION_BINS = tuple(range(54, 92, 4))


def links_of(table: RadioMapTable) -> Dict[str, np.ndarray]:
    """Every link of a table inside the square: ``elevation_deg``, ``los``, ``excess_db`` (NaN: no
    ray) and ``street`` (the cell outside every footprint), each flat."""
    m = table.meta
    g = m["ground_cell_m"]
    el, los, ex, street = [], [], [], []
    for k in range(table.gain.shape[0]):
        cx, cy = table.cell_centres(k)
        ix, iy = divmod(k, m["grid_cells"] + 1)
        inside = (cx > 0) & (cx < table.side_m) & (cy > 0) & (cy < table.side_m)
        d = np.hypot(cx - ix * m["cell_m"], cy - iy * m["cell_m"])[inside]
        el.append(np.degrees(np.arctan2(m["altitude_m"] - m["user_height_m"], d)))
        los.append(table.los[k][inside])
        ex.append(table.excess_db[k][inside])
        gx = np.floor(cx[inside] / g).astype(int)
        gy = np.floor(cy[inside] / g).astype(int)
        street.append(table.ground[gx, gy])
    return {"elevation_deg": np.concatenate(el), "los": np.concatenate(los), "excess_db": np.concatenate(ex),
            "street": np.concatenate(street)}


def al_hourani(elevation_deg: np.ndarray, a: float, b: float) -> np.ndarray:
    """Al-Hourani's line-of-sight probability ``1 / (1 + a exp(-b (theta - a)))``."""
    return 1.0 / (1.0 + a * np.exp(-b * (np.asarray(elevation_deg, dtype=np.float64) - a)))


def fit_al_hourani(elevation_deg: np.ndarray, los: np.ndarray) -> Dict[str, float]:
    """``(a, b)`` of Al-Hourani's curve fitted to line-of-sight flags (least squares on the flags),
    its RMSE over the bins, and the published environment whose curve is nearest (RMSE).

    :param elevation_deg: links' elevations (degrees)
    :param los: their line-of-sight flags
    """
    from scipy.optimize import curve_fit

    x, y = np.asarray(elevation_deg, dtype=np.float64), np.asarray(los, dtype=np.float64)
    if y.min() == y.max():  # every link one way: no curve to fit
        fitted = (float("nan"), float("nan"))
    else:
        fitted, _ = curve_fit(al_hourani, x, y, p0=(9.61, 0.16), bounds=((0.1, 0.001), (60.0, 2.0)), maxfev=20000)
    share = binned(x, y)
    centres = np.array([c for c, v in share.items() if v is not None])
    values = np.array([v for v in share.values() if v is not None])

    def rmse(a, b):
        return float(np.sqrt(np.mean((al_hourani(centres, a, b) - values) ** 2)))

    envs = {name: rmse(a, b) for name, (a, b, _, _) in AL_HOURANI_ENVS.items()}
    nearest = min(envs, key=envs.get)
    out = {"a": float(fitted[0]), "b": float(fitted[1]), "nearest_env": nearest, "env_rmse": envs}
    out["rmse"] = rmse(*fitted) if math.isfinite(fitted[0]) else float("nan")
    return out


def binned(elevation_deg: np.ndarray, values: np.ndarray, bins: Sequence[float] = ELEVATION_BINS,
           stat: str = "mean") -> Dict[float, Any]:
    """A statistic of ``values`` per elevation bin (bin centre -> value; ``None``: empty bin).

    :param elevation_deg: elevations (degrees)
    :param values: the values
    :param bins: bin edges (degrees)
    :param stat: ``"mean"`` or ``"median"``
    """
    out: Dict[float, Any] = {}
    for lo, hi in zip(bins[:-1], bins[1:]):
        sel = (elevation_deg >= lo) & (elevation_deg < hi) & np.isfinite(values)
        v = values[sel]
        out[(lo + hi) / 2] = None if v.size == 0 else float(np.mean(v) if stat == "mean" else np.median(v))
    return out


def table_validation(table: RadioMapTable) -> Dict[str, Any]:
    """One table's numbers: per place (``streets``, ``footprints``: cells touching a building footprint) the line-of-sight share by
    elevation, Al-Hourani's fit, and the median excess loss by elevation of its line-of-sight
    and other links; the shares of links that no ray reached."""
    links = links_of(table)
    m = table.meta
    out: Dict[str, Any] = {"altitude_m": m["altitude_m"], "scene": m["scene"],
                           "meta": {k: m[k] for k in ("scene", "grid_cells", "cell_m", "ground_cell_m", "altitude_m",
                                                      "user_height_m", "origin_m", "quant_db", "solver", "versions",
                                                      "solve_s", "total_s", "street_share")},
                           "file_kb": round(table.path.stat().st_size / 1000.0, 1)}
    for place, sel in (("streets", links["street"]), ("footprints", ~links["street"])):
        el, los, ex = links["elevation_deg"][sel], links["los"][sel], links["excess_db"][sel]
        out[place] = {
            "links": int(sel.sum()), "los_share": float(los.mean()),
            "no_ray_share": float(np.mean(~np.isfinite(ex))),
            "los_by_elevation": binned(el, los.astype(float)),
            "fit": fit_al_hourani(el, los),
            "excess_median_db": float(np.nanmedian(ex)),
            "excess_p10_p90_db": [float(np.nanpercentile(ex, 10)), float(np.nanpercentile(ex, 90))],
            "excess_los_by_elevation": binned(el[los], ex[los], stat="median"),
            "excess_nlos_by_elevation": binned(el[~los], ex[~los], stat="median"),
        }
    return out


def validation(names: Sequence[str] = ()) -> Dict[str, Any]:
    """:func:`table_validation` of the committed tables (default all).

    :param names: table names (``munich_350m``)
    """
    out = {}
    for name in names or available_tables():
        scene, alt = name.rsplit("_", 1)
        out[name] = table_validation(load(resolve(scene, float(alt[:-1]))))
    return {"schema": "sb3_mun.evaluation.benchmarks.radio_maps/1", "tables": out,
            "al_hourani_envs": {k: list(v) for k, v in AL_HOURANI_ENVS.items()}}


def validation_figure(data: Dict[str, Any], path: PathLike):
    """Two panels: line-of-sight share by elevation per table (circles: street links; squares,
    thin: links to cells touching a footprint; solid 350 m, dashed 120 m) and the published
    Al-Hourani environments (grey, dotted); median excess loss of street links without line of
    sight by elevation."""
    from sb3_mun.evaluation.reports.figures import _new_figure, save_png

    fig = _new_figure(11.0, 4.4)
    ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    grid = np.linspace(54, 90, 100)
    for name, (a, b, _, _) in data["al_hourani_envs"].items():
        ax1.plot(grid, al_hourani(grid, a, b), color="0.6", lw=0.8, ls=":")
        ax1.annotate(name, (grid[5], float(al_hourani(grid[5:6], a, b)[0])), fontsize=6, color="0.4")
    for k, (name, t) in enumerate(data["tables"].items()):
        colour = f"C{k // 2}"
        style = "-" if t["altitude_m"] > 200 else "--"
        s = t["streets"]
        xs = [float(x) for x, v in s["los_by_elevation"].items() if v is not None]
        ys = [v for v in s["los_by_elevation"].values() if v is not None]
        ax1.plot(xs, ys, marker="o", ms=3, color=colour, ls=style, label=name)
        ind = t["footprints"]["los_by_elevation"]
        ax1.plot([float(x) for x, v in ind.items() if v is not None], [v for v in ind.values() if v is not None],
                 marker="s", ms=2, color=colour, ls=style, lw=0.8, alpha=0.6)
        ex = s["excess_nlos_by_elevation"]
        xe = [float(x) for x, v in ex.items() if v is not None]
        ax2.plot(xe, [v for v in ex.values() if v is not None], marker="o", ms=3, color=colour, ls=style,
                 label=f"{name} NLoS")
    ax1.set_xlabel("elevation (degrees)")
    ax1.set_ylabel("line-of-sight share (o streets, □ touching a footprint)")
    ax1.set_ylim(0, 1.02)
    ax1.legend(fontsize=6, ncol=2)
    ax2.set_xlabel("elevation (degrees)")
    ax2.set_ylabel("median excess loss over free space (dB)")
    ax2.set_title("street links without line of sight", fontsize=9)
    ax2.legend(fontsize=6, ncol=2)
    return save_png(fig, path)
