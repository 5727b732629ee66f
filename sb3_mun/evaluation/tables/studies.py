"""Tables of the result scripts' CSV files under ``results/``: generalisation to other UD
families and UAV counts, the heatmap parameter sweeps (without and with training), the
reward landscape's one-move climbs and the reward's alignment with the best placement."""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional

from sb3_mun.config import MUNConfig
from sb3_mun.evaluation.tables.markdown import md_table, mean_ci, read_csv
from sb3_mun.evaluation.tables.registry import register


@register("generalisation", "results/generalisation.csv")
def generalisation(path: Path) -> str:
    """Per scenario: K-means, the best plain and best ``+ sym`` model row, greedy, best known."""
    rows = read_csv(path)
    scenarios: Dict[str, List[Dict[str, str]]] = {}
    for r in rows:
        scenarios.setdefault(r["scenario"], []).append(r)
    baselines = {"K-means", "greedy", "best known", "random"}

    def fmt(r: Optional[Dict[str, str]], named: bool = False) -> str:
        if r is None:
            return "-"
        text = mean_ci(float(r["mean"]), float(r["ci95"]) if r["ci95"] else None)
        return f"{text} (`{r['row']}`)" if named else text

    body = []
    for name, rs in scenarios.items():
        by_row = {r["row"]: r for r in rs}
        models = [r for r in rs if r["row"] not in baselines]
        plain = max((r for r in models if not r["row"].endswith(" + sym")), key=lambda r: float(r["mean"]), default=None)
        sym = max((r for r in models if r["row"].endswith(" + sym")), key=lambda r: float(r["mean"]), default=None)
        body.append([f"{name} ({rs[0]['n_uds']} UDs)", fmt(by_row.get("K-means")), fmt(plain, True),
                     fmt(sym, True), fmt(by_row.get("greedy")), fmt(by_row.get("best known"))])
    note = ("Final served users, mean ± 95 % t-interval over the scenario's test UDs. The two model "
            "columns show the best row of each kind among all models: a per-scenario maximum, "
            "optimistic by selection. `docs/generalisation.md` has every model in every scenario.")
    return (f"{md_table(['scenario', 'K-means', 'best policy', 'best policy + sym', 'greedy', 'best known'], body)}"
            f"\n\n{note}")


@register("generalisation_full", "results/generalisation.csv")
def generalisation_full(path: Path) -> str:
    """Every row (K-means, each model plain and ``+ sym``, greedy, best known) in every
    scenario: mean ± 95 % t-interval (% of best known)."""
    rows = read_csv(path)
    scenarios: Dict[str, Dict[str, Dict[str, str]]] = {}
    for r in rows:
        scenarios.setdefault(r["scenario"], {})[r["row"]] = r
    names = list(dict.fromkeys(r["row"] for r in rows))

    def fmt(r: Optional[Dict[str, str]]) -> str:
        if r is None:
            return "-"
        return f"{float(r['mean']):.2f} ± {float(r['ci95']):.2f} ({float(r['pct_best_known']):.0f} %)"

    body = [[name] + [fmt(by_row.get(n)) for n in names] for name, by_row in scenarios.items()]
    return md_table(["scenario (test UDs)"] + names, body)


@register("heatmap_sweep", "results/heatmap_sweep.csv")
def heatmap_sweep(path: Path) -> str:
    """Density-greedy placements per setting: raw counts, the default heatmap and the best one."""
    rows = read_csv(path)
    default = MUNConfig()
    key = (float(default.coh_r_m), int(default.broad_r), int(default.heatmap_iters))
    body = []
    n_points = 0
    for setting in dict.fromkeys(r["setting"] for r in rows):
        rs = [r for r in rows if r["setting"] == setting]
        maps = [r for r in rs if r["map"] == "heatmap"]
        n_points = max(n_points, len(maps))
        counts = next((r for r in rs if r["map"] == "counts"), None)
        dflt = next((r for r in maps if (float(r["coh_r_m"]), int(r["broad_r"]), int(r["heatmap_iters"])) == key), None)
        best = max(maps, key=lambda r: float(r["served_mean"]))
        body.append([setting, f"{float(rs[0]['kmeans']):.2f}",
                     "-" if counts is None else f"{float(counts['served_mean']):.2f}",
                     "-" if dflt is None else f"{float(dflt['served_mean']):.2f}",
                     f"{float(best['served_mean']):.2f} ({float(best['coh_r_m']):g} m, {best['broad_r']}, "
                     f"{best['heatmap_iters']})", f"{float(rs[0]['best_known']):.2f}"])
    note = (f"Mean served users of the density-greedy placement over {rows[0]['n_uds']} test UDs per "
            f"setting; heatmap parameters as (coh_r_m, broad_r, heatmap_iters), the default being "
            f"({key[0]:g} m, {key[1]}, {key[2]}); {n_points} heatmap points per setting.")
    head = ["setting", "K-means", "raw user counts", "default heatmap", "best heatmap", "best known"]
    return f"{md_table(head, body)}\n\n{note}"


def _sweep_trained(path: Path) -> str:
    rows = read_csv(path)
    body = [[r["point"], "w/ HM" if r["reward_mode"] == "heatmap" else "non-HM", f"{float(r['coh_r_m']):g}",
             r["broad_r"], r["heatmap_iters"], r["seed"],
             mean_ci(float(r["plain_mean"]), float(r["plain_ci95"])),
             mean_ci(float(r["sym_mean"]), float(r["sym_ci95"]))] for r in rows]
    r0 = rows[0]
    steps = sorted({int(r["timesteps"]) for r in rows})
    note = (f"Final served users of each run's `final_model.zip` (no model selection), mean ± 95 % "
            f"t-interval over {r0['n_uds']} setting-1 test UDs; {', '.join(f'{s:,}' for s in steps)} "
            f"timesteps per run; K-means {float(r0['kmeans']):.2f}, best known "
            f"{float(r0['best_known']):.2f} on the same UDs.")
    head = ["point", "state", "coh_r_m", "broad_r", "iterations", "seed", "policy", "policy + sym"]
    return f"{md_table(head, body)}\n\n{note}"


register("heatmap_sweep_trained", "results/heatmap_sweep_trained.csv")(_sweep_trained)
register("heatmap_sweep_trained_300k", "results/heatmap_sweep_trained_300k.csv")(_sweep_trained)


@register("reward_landscape", "results/reward_landscape.csv")
def reward_landscape(path: Path) -> str:
    """Served users where one-move reward climbs stop, per reward variant and setting."""
    rows = read_csv(path)
    settings = list(dict.fromkeys(r["setting"] for r in rows))
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    at = {(r["setting"], r["variant"]): r for r in rows}
    body = []
    for v in variants:
        cells = []
        for s in settings:
            r = at.get((s, v))
            cells += ["-", "-"] if r is None else [f"{float(r['own']):.2f}", f"{float(r['team']):.2f}"]
        body.append([v] + cells)
    for label, key in (("K-means (same UDs)", "kmeans"), ("best known", "best_known")):
        cells = []
        for s in settings:
            r = next(r for r in rows if r["setting"] == s)
            cells += [f"{float(r[key]):.2f}", ""]
        body.append([label] + cells)
    head = ["variant"] + [f"{s}, {w}" for s in settings for w in ("own reward", "team reward")]
    n_uds = sorted({r["n_uds"] for r in rows})
    note = (f"Mean served users where the climb stops, {', '.join(n_uds)} test UDs per setting, from "
            "the evaluation's seeded random starts: each UAV in turn takes the move that most raises "
            "its own reward (or the sum of all UAVs' rewards) until no UAV wants to move.")
    return f"{md_table(head, body)}\n\n{note}"


@register("reward_alignment", "results/reward_alignment.csv")
def reward_alignment(path: Path) -> str:
    """Served users of the team reward's local maxima next to K-means and best known, per
    setting, reward mode and overlap scale ``d_p``."""
    rows = read_csv(path)
    body = [[r["setting"], "w/ HM" if r["reward_mode"] == "heatmap" else "non-HM", r["d_p"] or "-",
             f"{float(r['served']):.2f}", f"{100 * float(r['best_known_ranked_above_kmeans']):.0f} %",
             f"{float(r['kmeans']):.2f}", f"{float(r['best_known']):.2f}"] for r in rows]
    head = ["setting", "reward", "d_p", "reward-max placement served", "best known ranked >= K-means",
            "K-means", "best known"]
    n_uds = sorted({r["n_uds"] for r in rows})
    note = (f"First {', '.join(n_uds)} test UDs per setting. Served users of the better (by team reward) of the "
            "two local maxima climbed from the best-known and the K-means placements, and the share of "
            "UDs where the reward ranks the best-known placement at least as high as K-means'.")
    return f"{md_table(head, body)}\n\n{note}"
