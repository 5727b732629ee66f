"""The UD benchmark (``results/ud_benchmark.json``): families x rows per UAV count, the
summary in the general policy's targets' terms, the targets themselves and the training
ablation (``results/ud_benchmark_ablation.json``)."""

from __future__ import annotations

from pathlib import Path
from typing import List

from sb3_mun.evaluation.tables.markdown import (check_results, created_note, md_table, mean_ci, read_json,
                                                results_cell, row_label)
from sb3_mun.evaluation.tables.registry import register
from sb3_mun.evaluation.tables.table2 import best_older_row

@register("benchmark", "results/ud_benchmark.json", optional=True)
def benchmark(path: Path) -> str:
    """The UD benchmark: families x rows per UAV count, and a summary over families.

    Schema: a results dict as ``results.json`` (``columns``: column -> ``ud_family``,
    ``n_uavs``, ``held_out``, ...; ``rows``: ``name``, ``kind``, ``cells``: column ->
    ``mean``, ``ci95``, ``pct_best_known``, optional ``paired_diff_kmeans`` ``{mean, ci95}``).
    """
    results = read_json(path)
    check_results(results, path)
    cols = results["columns"]
    for c, v in cols.items():
        for key in ("ud_family", "n_uavs"):
            if key not in v:
                raise ValueError(f"{path}: column {c!r} has no {key!r} (each benchmark column names "
                                 "its ud_family, n_uavs and held_out)")
    rows = results["rows"]
    counts = sorted({int(v["n_uavs"]) for v in cols.values()})
    families = list(dict.fromkeys(v["ud_family"] for v in cols.values()))
    held_out = {v["ud_family"] for v in cols.values() if v.get("held_out")}
    where = {(v["ud_family"], int(v["n_uavs"])): c for c, v in cols.items()}

    def family_label(f: str) -> str:
        return f"{f} (held out)" if f in held_out else f

    out: List[str] = []
    # summary: mean % of best known over the families of each group
    groups = [("in-stream", [f for f in families if f not in held_out]), ("held out", [f for f in families if f in held_out])]
    groups = [(g, fs) for g, fs in groups if fs]
    head = ["row"] + [f"{k} UAVs, {g}" for k in counts for g, _ in groups]
    summary = []
    for r in rows:
        cells = []
        for k in counts:
            for _, fs in groups:
                pcts = [r["cells"].get(where.get((f, k)), {}).get("pct_best_known") for f in fs
                        if where.get((f, k)) in r["cells"]]
                pcts = [p for p in pcts if p is not None]
                cells.append(f"{sum(pcts) / len(pcts):.1f} %" if pcts else "-")
        summary.append([row_label(r)] + cells)
    out += ["Mean over families of % of best known (each family's ratio of means):", "",
            md_table(head, summary), ""]
    has_paired = any((cell or {}).get("paired_diff_kmeans") for r in rows for cell in r["cells"].values())
    for k in counts:
        fam = [f for f in families if (f, k) in where]
        body = []
        for f in fam:
            c = where[(f, k)]
            cells = []
            for r in rows:
                text = results_cell(r["cells"].get(c))
                d = (r["cells"].get(c) or {}).get("paired_diff_kmeans")
                if has_paired and d:
                    text += f"; vs K-means {mean_ci(d['mean'], d.get('ci95'), signed=True)}"
                cells.append(text)
            body.append([family_label(f)] + cells)
        n_uds = sorted({cols[where[(f, k)]].get("n_uds") for f in fam} - {None})
        out += [f"**{k} UAVs**" + (f" ({', '.join(map(str, n_uds))} UDs per family)" if n_uds else "") + ":", "",
                md_table(["family"] + [row_label(r) for r in rows], body), ""]
    note = ("Final served users, mean ± 95 % t-interval over the family's UDs (% of best known)"
            + ("; vs K-means: per-UD paired difference ± 95 % t-interval" if has_paired else "")
            + ". Held-out families are never drawn by the training stream.")
    return "\n".join(out) + f"\n{note}{created_note(results)}"


@register("benchmark_targets", "results/ud_benchmark.json", "results/table2.json", optional=True)
def benchmark_targets(bench_path: Path, table2_path: Path) -> str:
    """The general policy's targets, measured: plain greedy from random starts (the target's
    protocol) and ``+ sym`` beside it."""
    results = read_json(bench_path)
    table2 = read_json(table2_path)
    summary = results["summary"]["rows"]
    names = [n for n in ("general", "general + sym") if n in summary]
    if not names:
        raise ValueError(f"{bench_path}: no 'general' row")
    weak = results["summary"]["weak_kmeans_families"]
    greedy = summary["greedy"]["mean_served"]
    t2 = {r["name"]: r for r in table2["rows"]}
    test_cols = [c for c, v in table2["columns"].items() if v.get("pool") == "test"]

    def yes(ok: bool) -> str:
        return "met" if ok else "missed"

    rows = []
    texts, oks = [], []
    for n in names:
        beats = summary[n]["families_beating_kmeans"]
        missing = [f for f in weak if f not in beats]
        texts.append(f"{len(beats)} of {len(weak)}" + (f" (not {', '.join(missing)})" if missing else ""))
        oks.append(not missing)
    rows.append(["beats K-means beyond the paired 95 % interval on every family where K-means is "
                 "more than one user below best known (each family's UDs of all UAV counts pooled)"]
                + texts + [yes(oks[0])])
    rows.append(["at least 95 % of best known, mean over the families"]
                + [f"{summary[n]['pct_best_known']:.1f} %" for n in names]
                + [yes(summary[names[0]]["pct_best_known"] >= 95.0)])
    rows.append(["no family below 90 % of best known (held-out ones included)"]
                + [f"worst {summary[n]['worst_family']} {summary[n]['worst_family_pct']:.1f} %" for n in names]
                + [yes(summary[names[0]]["worst_family_pct"] >= 90.0)])
    rows.append([f"stretch: at least greedy's served users on average ({greedy:.2f})"]
                + [f"{summary[n]['mean_served']:.2f}" for n in names]
                + [yes(summary[names[0]]["mean_served"] >= greedy)])
    t2_texts, t2_ok = [], []
    for n in names:
        kind = "model_symmetrized" if n.endswith(" + sym") else "model"
        if n not in t2:
            t2_texts.append("-")
            t2_ok.append(False)
            continue
        parts, ok = [], True
        for c in test_cols:
            top = best_older_row(table2, c, kind == "model_symmetrized")
            mine = t2[n]["cells"][c]["mean"]
            ok &= mine >= top["cells"][c]["mean"]
            parts.append(f"{c} {mine:.2f} vs {top['cells'][c]['mean']:.2f}")
        t2_texts.append("; ".join(parts))
        t2_ok.append(ok)
    rows.append(["Table II test columns: at least every older shipped model (against the best "
                 "plain, or + sym, older row of each column)"] + t2_texts + [yes(t2_ok[0])])
    head = ["target"] + [f"`{n}`" for n in names] + ["plain policy"]
    note = "The targets' protocol is the plain greedy policy from seeded random starts"
    note += ("; the `+ sym` column is the symmetrised execution beside it." if len(names) > 1 else ".")
    return f"{md_table(head, rows)}\n\n{note}{created_note(results)}"


@register("benchmark_ablation", "results/ud_benchmark_ablation.json", optional=True)
def benchmark_ablation_table(path: Path) -> str:
    """The general policy's training ablation on the UD benchmark (same layout as
    ``benchmark_summary``)."""
    return benchmark_summary_table(path)


@register("benchmark_summary", "results/ud_benchmark.json", optional=True)
def benchmark_summary_table(path: Path) -> str:
    """One line per row of the UD benchmark, in the targets' terms (``summary`` of the file,
    written by :func:`sb3_mun.evaluation.benchmarks.ud.benchmark_summary`)."""
    results = read_json(path)
    check_results(results, path)
    summary = results.get("summary")
    if not isinstance(summary, dict) or not isinstance(summary.get("rows"), dict):
        raise ValueError(f"{path}: no 'summary' with 'rows' (written by sb3_mun.evaluation.benchmarks.ud.benchmark_summary)")
    n_weak = len(summary.get("weak_kmeans_cells", []))
    counts = sorted({int(v["n_uavs"]) for v in results["columns"].values()})
    body = []
    for r in results["rows"]:
        s = summary["rows"][r["name"]]
        beats = s.get("beats_kmeans_beyond_ci")
        per_count = s.get("pct_best_known_per_n_uavs", {})
        body.append([row_label(r), f"{s['mean_served']:.2f}", f"{s['pct_best_known']:.1f} %",
                     "-" if s.get("held_out_pct") is None else f"{s['held_out_pct']:.1f} %",
                     f"{s['worst_family']} ({s['worst_family_pct']:.1f} %)"]
                    + [f"{per_count[str(k)]:.1f} %" for k in counts]
                    + ["-" if beats is None else f"{beats} / {n_weak}"])
    head = (["row", "served users", "% of best known", "held-out families", "worst family"]
            + [f"{k} UAVs" for k in counts] + ["beats K-means beyond the 95 % interval"])
    n_uds = sorted({v.get("n_uds") for v in results["columns"].values()} - {None})
    note = (f"Mean over the {len({v['ud_family'] for v in results['columns'].values()})} families x "
            f"{len(counts)} UAV counts ({', '.join(map(str, n_uds))} UDs per family) of each cell's "
            "% of best known (ratio of means); held-out families: the mean over the families the "
            "training stream never draws; worst family: lowest mean over UAV counts; last column: "
            f"cells where the row beats K-means beyond the paired 95 % interval, of the {n_weak} cells "
            "where K-means is more than one user below best known.")
    return f"{md_table(head, body)}\n\n{note}{created_note(results)}"
