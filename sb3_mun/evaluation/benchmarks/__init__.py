"""The benchmarks of ``evaluate.py`` and the scripts, one module each.

- :mod:`.ud`: every benchmark family x 2-6 UAVs on the paper's grid (``evaluate.py``);
- :mod:`.scale`: families x (grid, fleet) cells up to 5 km and 64 UAVs (``--scale``);
- :mod:`.channels`: the UD benchmark under each radio channel (``--channels``);
- :mod:`.dynamic`: missions of moving users and a changing fleet (``--dynamic``);
- :mod:`.heatmap_sweeps`: the heatmap parameter sweeps (``scripts/heatmap_sweep*.py``);
- :mod:`.reward_landscape`: one-move climbs of a reward (``scripts/reward_landscape.py``).

They build cells and run them through the shared machinery of :mod:`sb3_mun.evaluation`
(cells, loop, rollouts, statistics); their outputs are written by
:mod:`sb3_mun.evaluation.reports`.
"""
