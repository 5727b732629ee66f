"""Placement baselines, one module each. Each returns UAV positions as ``(I, 2)`` grid
indices ``[x, y]``.

- :func:`kmeans_positions` (the paper's baseline) and :func:`kmeans_centroids` (not snapped),
  :mod:`.kmeans`;
- :func:`greedy_positions`: UAVs added one at a time, each where it adds the most served users
  (:mod:`.greedy`);
- :func:`random_positions`: distinct intersections drawn uniformly, a floor
  (:mod:`.random_placement`);
- :func:`best_known_positions`: the upper reference of every table ("% of best known"):
  exhaustive search over all placements when their count allows it, else a local search
  (:mod:`.best_known`).

The searches share one scoring (:mod:`.search`: :func:`placement_served`, :func:`rb_seed_for`
and the compiled kernels of the greedy and the hill climbing).
"""

from sb3_mun.placements.baselines.best_known import (
    BEST_KNOWN_METHODS,
    DESCENT_BUDGET_S,
    MAX_EXHAUSTIVE,
    BestKnown,
    best_known_positions,
    best_known_search,
    n_placements,
)
from sb3_mun.placements.baselines.greedy import greedy_positions
from sb3_mun.placements.baselines.kmeans import kmeans_centroids, kmeans_positions
from sb3_mun.placements.baselines.random_placement import random_positions
from sb3_mun.placements.baselines.search import LOCAL_CLIMB_MIN_PAIRS, placement_served, rb_seed_for

__all__ = [
    "BEST_KNOWN_METHODS",
    "DESCENT_BUDGET_S",
    "LOCAL_CLIMB_MIN_PAIRS",
    "MAX_EXHAUSTIVE",
    "BestKnown",
    "best_known_positions",
    "best_known_search",
    "greedy_positions",
    "kmeans_centroids",
    "kmeans_positions",
    "n_placements",
    "placement_served",
    "random_positions",
    "rb_seed_for",
]
