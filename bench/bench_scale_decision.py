"""Per-decision cost of the window policy at every size of the scale benchmark.

A decision of one UAV is its state (:func:`sb3_mun.core.observation.window_into`: its window
from the UD's map and the UAV counts) and the network's greedy action on it
(``model.predict`` on one state), on one core (one torch thread). For each (grid, fleet) of
:data:`sb3_mun.evaluation.benchmarks.scale.SCALE_GRIDS` the script draws a scale-benchmark UD,
places the fleet at random, and prints the best of ``--repeats`` milliseconds per decision
(state, network, both) and its ratio to the paper's grid with 2 UAVs, timed in the same
process. It also times one step of the whole fleet deciding together (one batched forward
pass), per UAV.

Run: ``python bench/bench_scale_decision.py`` (``--model PATH`` for a trained window model;
default ``models/general`` when it is one, else an untrained network of the ``local``
architecture: the cost does not depend on the weights).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path
from typing import List, Optional

import numpy as np
import torch

from sb3_mun.config import MUNConfig
from sb3_mun.core.geometry import random_start_positions
from sb3_mun.core.observation import local_windows, observation_map, uav_counts, window_into
from sb3_mun.evaluation.benchmarks.scale import SCALE_GRIDS, scale_pool


def _model(path: Optional[str]):
    from sb3_mun.evaluation.loading import load_model

    candidate = path or "models/general"
    if Path(candidate).exists():
        model, cfg = load_model(candidate)
        if cfg.observation == "local":
            return model, cfg, candidate
        if path:
            raise SystemExit(f"{path}: not a window model (observation={cfg.observation!r})")
    from sb3_mun.dqn.dqn import build_dqn
    from sb3_mun.policies.resnet import arch_kwargs

    cfg = MUNConfig.preset("general")
    return build_dqn(cfg, arch_kwargs("local"), seed=0), cfg, "untrained 'local' network"


def best_of(fn, repeats: int, inner: int) -> float:
    """Best-of-``repeats`` seconds per call of ``fn``."""
    fn()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        best = min(best, (time.perf_counter() - t0) / inner)
    return best


def main(argv: List[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", default=None, help="a window model (default models/general)")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    model, base, name = _model(args.model)
    print(f"network: {name}; state {base.observation}, {tuple(model.observation_space.shape)}; one torch thread")
    scenarios = [(g, k) for g, fleets in SCALE_GRIDS for k in (fleets[0], fleets[-1])]
    scenarios = list(dict.fromkeys(scenarios))
    rows = []
    for g, k in scenarios:
        cfg = dataclasses.replace(base, grid_cells=g, n_uavs=k)
        users = scale_pool("hotspots", g, 1, max_uavs=k)[0]
        obs_map = observation_map(users, cfg)[0].astype(np.float32)
        pos = random_start_positions(np.random.default_rng(0), k, cfg.grid_m)
        counts = uav_counts(pos, cfg.grid_m)
        shape = tuple(model.observation_space.shape)
        out = np.zeros(shape, dtype=np.float32)

        def state() -> None:
            out[:] = 0.0
            window_into(out, obs_map, counts, pos[0, 0], pos[0, 1], cfg.local_radius, cfg.coarse_cells)

        state()
        one = out.copy()
        t_state = best_of(state, args.repeats, 200)
        t_net = best_of(lambda: model.predict(one, deterministic=True), args.repeats, 100)
        fleet = local_windows(obs_map, pos, cfg.local_radius, cfg.coarse_cells)
        t_fleet = best_of(lambda: model.predict(local_windows(obs_map, pos, cfg.local_radius, cfg.coarse_cells),
                                                deterministic=True), args.repeats, 5) / k
        assert fleet.shape == (k, *shape)
        rows.append((f"{cfg.grid_m}x{cfg.grid_m}/{k}", len(users), t_state, t_net, t_fleet))
    ref = rows[0]
    print(f"{'grid/UAVs':14s}{'users':>7s}{'state (ms)':>12s}{'network (ms)':>14s}{'decision (ms)':>15s}"
          f"{'ratio':>8s}{'fleet step (ms/UAV)':>21s}{'ratio':>8s}")
    for label, n_users, t_state, t_net, t_fleet in rows:
        dec = t_state + t_net
        print(f"{label:14s}{n_users:7d}{1e3 * t_state:12.4f}{1e3 * t_net:14.3f}{1e3 * dec:15.3f}"
              f"{dec / (ref[2] + ref[3]):8.2f}{1e3 * t_fleet:21.3f}{t_fleet / ref[4]:8.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
