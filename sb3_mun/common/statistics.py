"""Statistics of the evaluations: t-intervals over UDs (or seeds) and paired differences.

Every interval in the tables is a two-sided 95 % Student-t interval of a mean,
``t(0.975, n - 1) * s / sqrt(n)`` with ``s`` the sample standard deviation (``ddof=1``); a
paired difference is the interval of the mean per-UD difference of two rows on the same UDs.
"""

from __future__ import annotations

import math
from typing import Any, Dict, Optional, Sequence, Tuple

import numpy as np


def t_interval(values: Sequence[float]) -> Tuple[float, Optional[float]]:
    """Mean and the half-width of its 95 % t-interval (``None`` for one value).

    :param values: the sample (per-UD values, or one value per training seed)
    :raises ValueError: an empty sample
    """
    from scipy import stats

    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        raise ValueError("values is empty: an interval needs at least one value")
    mean = float(x.mean())
    if x.size < 2:
        return mean, None
    return mean, float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))


def summarize(values: Sequence[float], kmeans: Optional[Sequence[float]] = None,
              best_known: Optional[Sequence[float]] = None) -> Dict[str, Any]:
    """Mean with a 95 % t-interval over UDs, "% of best known" and W/T/L against K-means.

    :param values: the row's served users per UD
    :param kmeans: K-means' served users on the same UDs (for wins / ties / losses)
    :param best_known: best known served users on the same UDs (for ``pct_best_known``)
    :return: ``mean``, ``ci95`` (half-width; ``None`` for one UD), ``std``, ``n``,
        ``pct_best_known``, ``wins``, ``ties``, ``losses``, and with ``kmeans``
        ``paired_diff_kmeans``: the mean per-UD difference to K-means with its 95 % t-interval
    """
    x = np.asarray(values, dtype=np.float64)
    n = int(x.size)
    if n == 0:
        raise ValueError("values is empty: a cell needs at least one UD")
    mean, ci = t_interval(x)
    std = float(x.std(ddof=1)) if n > 1 else 0.0
    out: Dict[str, Any] = {"mean": mean, "ci95": ci, "std": std, "n": n,
                           "pct_best_known": None, "wins": None, "ties": None, "losses": None}
    if best_known is not None:
        b = float(np.mean(best_known))
        out["pct_best_known"] = 100.0 * mean / b if b > 0 else None
    if kmeans is not None:
        k = np.asarray(kmeans, dtype=np.float64)
        if k.shape != x.shape:
            raise ValueError(f"kmeans has {k.size} values for {n} UDs")
        out["wins"] = int((x > k).sum())
        out["ties"] = int((x == k).sum())
        out["losses"] = int((x < k).sum())
        out["paired_diff_kmeans"] = paired_difference(x, k)
    return out


def paired_difference(values: Sequence[float], reference: Sequence[float]) -> Dict[str, Any]:
    """Mean of the per-UD differences ``values - reference`` with a 95 % t-interval.

    :param values: a row's per-UD values
    :param reference: the reference row's values on the same UDs
    :return: ``mean``, ``ci95`` (half-width; ``None`` for one UD), ``beyond`` (the interval
        excludes 0: ``1`` above, ``-1`` below, ``0`` inside)
    """
    d = np.asarray(values, dtype=np.float64) - np.asarray(reference, dtype=np.float64)
    mean, ci = t_interval(d)
    if ci is None:
        return {"mean": mean, "ci95": None, "beyond": 0}
    return {"mean": mean, "ci95": ci, "beyond": int(mean - ci > 0) - int(mean + ci < 0)}


def paired_comparison(a: Sequence[float], b: Sequence[float]) -> Dict[str, Any]:
    """Paired comparison of two rows' per-UD values on the same UDs: the mean difference with
    its 95 % t-interval, wins / ties / losses and the two-sided paired t-test.

    :param a: row ``a``'s values, one per UD
    :param b: row ``b``'s values on the same UDs
    :return: ``mean`` (of ``a - b``), ``ci95`` (half-width), ``n``, ``wins`` / ``ties`` /
        ``losses`` of ``a`` against ``b``, ``p`` (``None`` for one UD or zero spread)
    :raises ValueError: ``a`` and ``b`` of different lengths (they must share the UDs)
    """
    from scipy import stats

    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"a has shape {x.shape} and b {y.shape}: one value per UD, the same UDs")
    d = paired_difference(x, y)
    out: Dict[str, Any] = {"mean": d["mean"], "ci95": d["ci95"], "n": int(x.size), "wins": int((x > y).sum()),
                           "ties": int((x == y).sum()), "losses": int((x < y).sum()), "p": None}
    if x.size > 1 and float(np.std(x - y)) > 0:
        out["p"] = float(stats.ttest_rel(x, y).pvalue)
    return out

