"""Sharing work out over worker processes."""

from __future__ import annotations

from typing import List, Sequence


def share_out(costs: Sequence[float], n_jobs: int) -> List[List[int]]:
    """Indices of jobs in bins for ``n_jobs`` workers: the costliest first, each to the bin with
    the least cost so far (longest processing time first); empty bins are left out.

    :param costs: each job's expected cost (any unit)
    :param n_jobs: workers
    :return: per non-empty bin, its jobs' indices in the order they were given out
    """
    if not (isinstance(n_jobs, int) and n_jobs >= 1):
        raise ValueError(f"n_jobs={n_jobs!r}: must be an int >= 1")
    bins: List[List[int]] = [[] for _ in range(n_jobs)]
    load = [0.0] * n_jobs
    for i in sorted(range(len(costs)), key=lambda i: -costs[i]):
        j = min(range(n_jobs), key=load.__getitem__)
        bins[j].append(i)
        load[j] += costs[i]
    return [b for b in bins if b]
