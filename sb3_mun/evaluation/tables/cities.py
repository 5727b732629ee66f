"""The city benchmark (``results/city_benchmark.json``): per (scene, altitude, family) the rows'
mean served users under the ray-traced channel, each model's % of greedy and its paired
difference to K-means, against the targets; and the committed tables' provenance."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict

from sb3_mun.evaluation.tables.markdown import created_note, md_table, mean_ci, read_json
from sb3_mun.evaluation.tables.registry import register

SOURCE = "results/city_benchmark.json"


def _data(path: Path) -> Dict[str, Any]:
    data = read_json(path)
    if not isinstance(data.get("summary"), dict) or not isinstance(data["summary"].get("cells"), dict):
        raise ValueError(f"{path}: expected a 'summary' with 'cells' (written by "
                         "sb3_mun.evaluation.benchmarks.cities.city_evaluate)")
    return data


def _target(c: Dict[str, Any], model: str) -> str:
    from sb3_mun.evaluation.benchmarks.cities import TARGET_PCT_GREEDY

    if c["target_met"] is None:
        return "(350 m only)"
    if c["target_met"][model]:
        return "met"
    why = []
    if c["pct_greedy"][model] < TARGET_PCT_GREEDY:
        why.append(f"{c['pct_greedy'][model]:.1f} % of greedy")
    if c["vs_kmeans"][model]["beyond"] != 1:
        why.append("not above K-means beyond the interval")
    return f"missed ({'; '.join(why)})"


@register("city_summary", SOURCE, optional=True)
def city_summary_table(path: Path) -> str:
    """One line per city cell: the UAVs, every row's mean served users (the channel-blind greedy
    beside them), the first model's % of greedy, its paired difference to K-means and the target."""
    return _cells_table(path)


@register("city_anywhere", "results/city_benchmark_anywhere.json", optional=True)
def city_anywhere_table(path: Path) -> str:
    """:func:`city_summary_table` of the run with users anywhere (indoors too)."""
    return _cells_table(path)


def _cells_table(path: Path) -> str:
    data = _data(path)
    s = data["summary"]
    model = s["models"][0]
    names = s["rows"]
    head = ["scene", "UAV altitude", "family", "UAVs", *[f"`{n}`" if n in s["models"] else n for n in names],
            f"`{model}` % of greedy", f"`{model}` − K-means", "target"]
    body = []
    for c in s["cells"].values():
        vs = c["vs_kmeans"][model]
        body.append([c["scene"].replace("_", " "), f"{c['altitude_m']:g} m", c["family"], c["n_uavs"],
                     *[f"{c['served'][n]['mean']:.1f}" for n in names], f"{c['pct_greedy'][model]:.1f} %",
                     mean_ci(vs["mean"], vs["ci95"], signed=True), _target(c, model)])
    proto = data.get("protocol", {})
    where = ("every user in a street" if proto.get("users", "streets") == "streets" else
             "users where the family put them, indoors too, with the penetration loss")
    note = (f"Mean served users over {proto.get('n_uds_per_cell', '?')} UDs per cell (the family's fixed test UDs "
            f"over the scene's square, 50-200 users per km², {where}); fleets of "
            f"{proto.get('fleet', '?')}. Every baseline is placed under the ray-traced channel; greedy (formula) is "
            "greedy placed under the paper's formula channel: as the formula counts its served users, and as the ray "
            f"tracer does. `{model}` − K-means: paired difference with its 95 % interval. Target (at 350 m): at "
            "least 97 % of greedy and above K-means beyond the interval.")
    return f"{md_table(head, body)}\n\n{note}{created_note(data)}"


@register("radio_map_tables", "results/radio_map_validation.json", optional=True)
def radio_map_tables(path: Path) -> str:
    """The committed radio maps: scene, square, altitude, solver settings, solve time, street
    share, file size (``scripts/radio_map_validation.py`` copies each table's provenance)."""
    data = read_json(path)
    if not isinstance(data.get("tables"), dict):
        raise ValueError(f"{path}: expected 'tables' (written by scripts/radio_map_validation.py)")
    head = ["table", "square", "UAV altitude", "users' height", "rays per UAV", "bounces", "interactions",
            "seed", "solve (s)", "street cells", "file (kB)", "Sionna RT / Mitsuba / Dr.Jit"]
    body = []
    for name, t in data["tables"].items():
        m = t["meta"]
        sv, v = m["solver"], m["versions"]
        side = m["grid_cells"] * 100
        body.append([f"`{name}`", f"{side / 1000:g} km × {side / 1000:g} km", f"{m['altitude_m']:g} m",
                     f"{m['user_height_m']:g} m", f"{sv['samples_per_tx']:.0e}".replace("e+0", "e"), sv["max_depth"],
                     ", ".join(k.replace("_", " ") for k in ("los", "specular_reflection", "diffuse_reflection",
                                                              "refraction", "diffraction") if sv.get(k)),
                     sv["seed"], f"{m['solve_s']:.0f}", f"{100 * m['street_share']:.1f} %", f"{t['file_kb']:.0f}",
                     f"{v['sionna-rt']} / {v['mitsuba']} / {v['drjit']}"])
    total = sum(t["file_kb"] for t in data["tables"].values())
    return md_table(head, body) + (f"\n\n{total:.0f} kB in all. Solve: the full `RadioMapSolver` call (the "
                                   "line-of-sight one comes on top), on the 2-core machine that made the tables "
                                   "while other jobs ran on it.")


@register("radio_map_validation", "results/radio_map_validation.json", optional=True)
def radio_map_validation_table(path: Path) -> str:
    """Per committed table: line-of-sight share and median excess loss over free space (with its
    10th-90th percentiles) of the links to street cells and to cells touching a footprint, and
    Al-Hourani's curve fitted to the street links (``a``, ``b``, the nearest published environment)."""
    data = read_json(path)
    if not isinstance(data.get("tables"), dict):
        raise ValueError(f"{path}: expected 'tables' (written by scripts/radio_map_validation.py)")
    head = ["table", "street links: LoS", "excess (dB), median [p10, p90]", "no ray",
            "Al-Hourani fit a, b (nearest)", "cells touching a footprint: LoS", "excess (dB), median [p10, p90]",
            "no ray"]
    body = []
    for name, t in data["tables"].items():
        s, f = t["streets"], t["footprints"]
        fit = s["fit"]
        body.append([f"`{name}`", f"{100 * s['los_share']:.1f} %", _excess(s), f"{100 * s['no_ray_share']:.1f} %",
                     f"{fit['a']:.2f}, {fit['b']:.3f} ({fit['nearest_env']})", f"{100 * f['los_share']:.1f} %",
                     _excess(f), f"{100 * f['no_ray_share']:.1f} %"])
    return md_table(head, body)


def _excess(place: Dict[str, Any]) -> str:
    lo, hi = place["excess_p10_p90_db"]
    return f"{place['excess_median_db']:+.1f} [{lo:+.1f}, {hi:+.1f}]"


@register("city_brief", SOURCE, optional=True)
def city_brief_table(path: Path) -> str:
    """One line per scene: its square and fleet, and at each altitude K-means, the first model and
    the channel-blind greedy as % of greedy on the ray-traced map (mean over the families)."""
    data = _data(path)
    s = data["summary"]
    model = s["models"][0]
    shown = ["K-means", model, *[n for n in (f"{model} (network)",) if n in s["rows"]], "greedy (formula)"]
    alts = sorted({c["altitude_m"] for c in s["cells"].values()}, reverse=True)
    head = ["scene", "UAVs"] + [f"{a:g} m: {n}" if n not in s["models"] else f"{a:g} m: `{n}`" for a in alts
                                for n in shown]
    body = []
    for scene in dict.fromkeys(c["scene"] for c in s["cells"].values()):
        cells = [c for c in s["cells"].values() if c["scene"] == scene]
        row = [scene.replace("_", " "), cells[0]["n_uavs"]]
        for a in alts:
            at = [c for c in cells if c["altitude_m"] == a]
            row += [f"{sum(c['pct_greedy'][n] for c in at) / len(at):.1f} %" for n in shown]
        body.append(row)
    return md_table(head, body)


def _training_scenes(row: Dict[str, Any], root: Path) -> list:
    """The city scenes a model row was trained on (its run's ``hyperparams.radio_maps``; none:
    trained on formula channels), read from its run folder's ``config.yaml``.

    :param row: a model's row of the results
    :param root: the repository root (a relative run folder lies under it)
    """
    import yaml

    path = Path(row.get("run_dir") or "")
    path = (path if path.is_absolute() else root / path) / "config.yaml"
    if not path.is_file():
        return []
    return list((yaml.safe_load(path.read_text()).get("hyperparams") or {}).get("radio_maps") or [])


@register("city_heldout", "results/city_heldout_120m.json", optional=True)
def city_heldout_table(path: Path) -> str:
    """Training on some cities, tested on a held-out one: per city cell, each model's network
    alone and its controller as % of greedy, K-means beside them, and the paired difference of
    the last model's network to the first's (served users)."""
    from sb3_mun.common.statistics import paired_difference

    data = _data(path)
    s, rows = data["summary"], {r["name"]: r for r in data["results"]["rows"]}
    bases = [m for m in s["models"] if f"{m} (network)" in rows]
    first, last = f"{bases[0]} (network)", f"{bases[-1]} (network)"
    trained = _training_scenes(rows[bases[-1]], path.resolve().parent.parent)  # results/<file> of the root
    head = ["scene", f"in `{bases[-1]}`'s training", "UAV altitude", "family", "UAVs", "greedy", "K-means",
            *[f"`{n}`" for b in bases for n in (f"{b} (network)", b)], f"`{last}` − `{first}`"]
    body = []
    for column, c in s["cells"].items():
        per_ud = {n: rows[n]["cells"][column]["per_ud"] for n in (first, last)}
        d = paired_difference(per_ud[last], per_ud[first])
        body.append([c["scene"].replace("_", " "), "yes" if c["scene"] in trained else "**held out**",
                     f"{c['altitude_m']:g} m", c["family"], c["n_uavs"], f"{c['served']['greedy']['mean']:.1f}",
                     f"{c['pct_greedy']['K-means']:.1f} %",
                     *[f"{c['pct_greedy'][n]:.1f} %" for b in bases for n in (f"{b} (network)", b)],
                     mean_ci(d["mean"], d["ci95"], signed=True)])
    proto = data.get("protocol", {})
    note = (f"Served users as % of greedy's (greedy: mean served users) over {proto.get('n_uds_per_cell', '?')} "
            f"UDs per cell, the city benchmark's fixed test UDs and fleets, every user in a street, every "
            f"baseline placed under the ray-traced channel. `{bases[-1]}` was trained on "
            f"{', '.join(t.replace('_', ' ') for t in trained) or 'no city'}; `(network)`: the network's greedy "
            f"episode alone; without it, the controller (the network, then the best-response refinement of "
            f"`controller.yaml`). Last column: the paired difference of the two networks' served users, with "
            "its 95 % interval.")
    return f"{md_table(head, body)}\n\n{note}{created_note(data)}"
