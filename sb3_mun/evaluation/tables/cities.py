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
                         "sb3_mun.evaluation.city_benchmark.city_evaluate)")
    return data


def _target(c: Dict[str, Any], model: str) -> str:
    from sb3_mun.evaluation.city_benchmark import TARGET_PCT_GREEDY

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
    data = _data(path)
    s = data["summary"]
    model = s["models"][0]
    names = s["rows"]
    head = ["scene", "UAV altitude", "users", "UAVs", *[f"`{n}`" if n in s["models"] else n for n in names],
            f"`{model}` % of greedy", f"`{model}` − K-means", "target"]
    body = []
    for c in s["cells"].values():
        vs = c["vs_kmeans"][model]
        body.append([c["scene"].replace("_", " "), f"{c['altitude_m']:g} m", c["family"], c["n_uavs"],
                     *[f"{c['served'][n]['mean']:.1f}" for n in names], f"{c['pct_greedy'][model]:.1f} %",
                     mean_ci(vs["mean"], vs["ci95"], signed=True), _target(c, model)])
    proto = data.get("protocol", {})
    note = (f"Mean served users over {proto.get('n_uds_per_cell', '?')} UDs per cell (the family's fixed test UDs "
            "over the scene's square, 50-200 users per km², every user in a street); fleets of "
            f"{proto.get('fleet', '?')}. Every baseline is placed under the ray-traced channel; greedy (formula) is "
            "greedy placed under the paper's formula channel: as the formula counts its served users, and as the ray "
            f"tracer does. `{model}` − K-means: paired difference with its 95 % interval. Target (at 350 m): at "
            "least 97 % of greedy and above K-means beyond the interval.")
    return f"{md_table(head, body)}\n\n{note}{created_note(data)}"


@register("radio_map_tables", SOURCE, optional=True)
def radio_map_tables(path: Path) -> str:
    """The committed radio maps: scene, square, altitude, solver settings, solve time, street share."""
    data = _data(path)
    head = ["table", "square", "UAV altitude", "users' height", "rays per UAV", "bounces", "seed", "solve (s)",
            "street cells", "Sionna RT / Mitsuba / Dr.Jit"]
    body = []
    for name, m in data["scenes"].items():
        sv, v = m["solver"], m["versions"]
        side = m["grid_cells"] * 100
        body.append([f"`{name}`", f"{side / 1000:g} km × {side / 1000:g} km", f"{m['altitude_m']:g} m",
                     f"{m['user_height_m']:g} m", f"{sv['samples_per_tx']:.0e}".replace("e+0", "e"), sv["max_depth"],
                     sv["seed"], f"{m['solve_s']:.0f}", f"{100 * m['street_share']:.1f} %",
                     f"{v['sionna-rt']} / {v['mitsuba']} / {v['drjit']}"])
    return md_table(head, body) + ("\n\nSolve: the two `RadioMapSolver` calls' first (the full solve) on the "
                                   "machine that made the tables, shared with other jobs.")
