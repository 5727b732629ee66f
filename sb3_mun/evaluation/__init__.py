"""Evaluation, in three rooms.

- the machinery every benchmark shares, here: the cells of an evaluation (:mod:`.cells`), the
  loop of ``evaluate.py`` (:mod:`.loop`), loading models (:mod:`.loading`), rollouts
  (:mod:`.rollout`), missions and their tracking baselines (:mod:`.missions`,
  :mod:`.tracking`), validation (:mod:`.validation`), paired differences (:mod:`.paired`),
  statistics over seeds (:mod:`.seed_stats`) and the shipped models' expected episodes
  (:mod:`.shipped`);
- the benchmarks, one module each: :mod:`sb3_mun.evaluation.benchmarks`;
- the reporting: results files and the Table II text (:mod:`sb3_mun.evaluation.reports.results`),
  figures (:mod:`sb3_mun.evaluation.reports.figures`) and the docs' generated tables
  (:mod:`sb3_mun.evaluation.tables`).
"""
