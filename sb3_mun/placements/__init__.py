"""UAV placements, with numpy and numba only: K-means, greedy, best known and random
(:mod:`~sb3_mun.placements.baselines`), their on-disk cache (:mod:`~sb3_mun.placements.cache`)
and the teacher of teacher-guided training (:mod:`~sb3_mun.placements.teacher`)."""
