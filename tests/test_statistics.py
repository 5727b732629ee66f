"""Intervals over UDs and seeds (sb3_mun.common.statistics, sb3_mun.evaluation.seed_stats) against hand-computed cases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from sb3_mun.common.statistics import paired_difference, summarize, t_interval
from sb3_mun.evaluation.seed_stats import benchmark_seed_stats, format_seed_groups, group_rows, seed_group_stats


def test_t_interval_hand_case():
    # mean 2, s = 1, n = 3: t(0.975, 2) = 4.302653 -> 4.302653 / sqrt(3) = 2.484138
    mean, ci = t_interval([1.0, 2.0, 3.0])
    assert mean == 2.0
    assert ci == pytest.approx(2.484138, abs=1e-6)
    assert t_interval([5.0]) == (5.0, None)
    with pytest.raises(ValueError, match="empty"):
        t_interval([])


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3), min_size=2, max_size=30), st.floats(-100, 100))
def test_t_interval_shift_invariant_and_covers_the_mean(values, shift):
    mean, ci = t_interval(values)
    mean2, ci2 = t_interval([v + shift for v in values])
    assert mean2 == pytest.approx(mean + shift, abs=1e-6)
    assert ci2 == pytest.approx(ci, rel=1e-6, abs=1e-6)
    assert ci >= 0


def test_summarize_mean_ci_pct_and_wtl():
    x = np.array([50, 52, 49, 55, 51])
    k = np.array([49, 52, 50, 50, 51])
    b = np.array([55, 56, 55, 57, 56])
    s = summarize(x, kmeans=k, best_known=b)
    assert s["mean"] == pytest.approx(51.4)
    half = stats.t.ppf(0.975, 4) * x.std(ddof=1) / np.sqrt(5)
    assert s["ci95"] == pytest.approx(half)
    assert s["pct_best_known"] == pytest.approx(100 * 51.4 / 55.8)
    assert (s["wins"], s["ties"], s["losses"]) == (2, 2, 1)
    # differences 1, 0, -1, 5, 0: mean 1, s = sqrt(5.5)
    d = s["paired_diff_kmeans"]
    assert d["mean"] == pytest.approx(1.0)
    assert d["ci95"] == pytest.approx(stats.t.ppf(0.975, 4) * np.sqrt(5.5) / np.sqrt(5))
    assert d["beyond"] == 0
    one = summarize([3])
    assert one["ci95"] is None and one["n"] == 1
    with pytest.raises(ValueError):
        summarize([])


def test_paired_difference_beyond_sign():
    assert paired_difference([3, 4, 5], [1, 2, 3])["beyond"] == 1  # constant difference: zero width
    assert paired_difference([3, 4, 3], [1, 2, 3])["beyond"] == 0  # differences 2, 2, 0
    assert paired_difference([1, 2, 3], [3, 4, 6])["beyond"] == -1
    assert paired_difference([1], [2]) == {"mean": -1.0, "ci95": None, "beyond": 0}


def _results(per_ud):
    """A minimal results dict: rows -> per-UD values of one column ``c``."""
    rows = []
    for name, values in per_ud.items():
        cell = summarize(values, per_ud["K-means"], per_ud["best known"])
        cell["per_ud"] = list(values)
        rows.append({"name": name, "cells": {"c": cell}})
    return {"columns": {"c": {}}, "rows": rows}


def test_seed_group_stats_hand_case():
    results = _results({"K-means": [10, 10, 10, 10], "best known": [12, 12, 12, 12],
                        "a/seed_0": [10, 11, 12, 11], "a/seed_1": [11, 11, 11, 11], "a/seed_2": [9, 10, 11, 10],
                        "a/seed_0 + sym": [12, 12, 12, 12], "a/seed_1 + sym": [12, 12, 12, 12],
                        "a/seed_2 + sym": [11, 11, 11, 11]})
    groups = {"a": ["a/seed_0", "a/seed_1", "a/seed_2"]}
    assert list(group_rows([r["name"] for r in results["rows"]], groups)) == ["a", "a + sym"]
    out = seed_group_stats(results, groups)
    cell = out["a"]["cells"]["c"]
    # seed means 11, 11, 10: mean 32/3, s = sqrt(1/3)
    assert cell["per_seed"] == [11.0, 11.0, 10.0]
    assert cell["mean"] == pytest.approx(32 / 3)
    assert cell["ci95_seeds"] == pytest.approx(stats.t.ppf(0.975, 2) * np.sqrt(1 / 3) / np.sqrt(3))
    # per-UD means over seeds: 10, 32/3, 34/3, 32/3
    ud = np.array([10, 32 / 3, 34 / 3, 32 / 3])
    assert cell["ci95_uds"] == pytest.approx(stats.t.ppf(0.975, 3) * ud.std(ddof=1) / 2)
    assert cell["pct_best_known"] == pytest.approx(100 * (32 / 3) / 12)
    assert (cell["wins"], cell["ties"], cell["losses"]) == (3, 1, 0)
    assert out["a"]["n_seeds"] == 3
    sym = out["a + sym"]["cells"]["c"]
    assert sym["ci95_seeds"] == pytest.approx(stats.t.ppf(0.975, 2) * np.sqrt(1 / 3) / np.sqrt(3))
    text = format_seed_groups(out, ["c"])
    assert "a (3 seeds)" in text and "10.67 ±" in text


def test_benchmark_seed_stats_per_seed_values():
    def row(pct, worst, fam):
        return {"pct_best_known": pct, "worst_family_pct": worst, "held_out_pct": None, "mean_served": pct / 2,
                "pct_best_known_per_family": fam, "families_beating_kmeans": ["x"] if pct > 90 else []}

    summary = {"rows": {"g/seed_0": row(92.0, 90.0, {"x": 92.0, "y": 90.0}),
                        "g/seed_1": row(94.0, 91.0, {"x": 97.0, "y": 91.0}),
                        "K-means": row(80.0, 70.0, {"x": 90.0, "y": 70.0})}}
    out = benchmark_seed_stats(summary, {"g": ["g/seed_0", "g/seed_1"]})
    g = out["g"]
    assert g["pct_best_known"]["mean"] == 93.0
    assert g["pct_best_known"]["ci95_seeds"] == pytest.approx(stats.t.ppf(0.975, 1) * np.sqrt(2) / np.sqrt(2))
    assert g["pct_best_known_per_family"] == {"x": 94.5, "y": 90.5}
    assert g["worst_family"] == "y"
    assert "held_out_pct" not in g
    assert g["families_beating_kmeans_per_seed"] == [1, 1]
