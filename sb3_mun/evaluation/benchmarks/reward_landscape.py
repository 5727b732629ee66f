"""One-move climbs of a reward (``scripts/reward_landscape.py``): where UAVs that take, in
turn, the one move that most raises their own reward (or the sum of all UAVs' rewards) stop,
from the evaluation's seeded random starts. A policy that learned little beyond the next step
behaves like this myopic climber, so the served users at the stopping points say how much the
reward itself guides the UAVs towards a good placement."""

from __future__ import annotations

from typing import Dict, List

import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.core.geometry import apply_moves
from sb3_mun.envs.mun_env import MUNParallelEnv
from sb3_mun.evaluation.rollout import start_positions_for

#: the screened variants: MUNConfig field overrides (the first is the default reward)
DEFAULT_VARIANTS: List[Dict[str, float]] = (
    [{}]
    + [{"alpha3": a} for a in (2.0, 3.0, 5.0, 10.0)]
    + [{"d_p": 1.0}, {"alpha3": 5.0, "d_p": 1.0}]
    + [{"alpha3": 5.0, **hm} for hm in ({"broad_r": 2}, {"broad_r": 10}, {"heatmap_iters": 1},
                                        {"heatmap_iters": 10}, {"coh_r_m": 50.0}, {"coh_r_m": 200.0})]
    + [{"reward_mode": "non_hm"}]
)


def climb(env: MUNParallelEnv, start: np.ndarray, team: bool, max_rounds: int = 200) -> int:
    """Served users where one-move climbing of the own (or team) reward stops.

    :param env: an env reset on the UD
    :param start: ``(I, 2)`` start grid indices
    :param team: climb the sum of rewards (else each UAV its own)
    :param max_rounds: rounds of one turn per UAV
    """
    n, m = env.cfg.n_uavs, env.cfg.grid_m
    pos = np.array(start, dtype=np.int64)
    for _ in range(max_rounds):
        moved = False
        for i in range(n):
            best_value, best_pos = None, pos
            for a in range(5):
                acts = np.full(n, 4, dtype=np.int64)
                acts[i] = a
                cand = apply_moves(pos, acts, m)
                rewards, _ = env.score_placement(cand)
                value = rewards.sum() if team else rewards[i]
                if best_value is None or value > best_value + 1e-9:
                    best_value, best_pos = value, cand
            if not np.array_equal(best_pos, pos):
                pos, moved = best_pos, True
        if not moved:
            break
    return env.score_placement(pos)[1]


def screen(cfg: MUNConfig, uds: np.ndarray, seed: int = 0) -> Dict[str, float]:
    """Mean served users at the stopping points of the own and team climbs.

    :param cfg: the scenario with the reward variant
    :param uds: test UDs
    :param seed: seed of the random starts (the evaluation's, :func:`start_positions_for`)
    """
    env = MUNParallelEnv(cfg)
    own, team = [], []
    for k, users in enumerate(uds):
        start = start_positions_for(cfg, seed, k)
        env.reset(seed=seed + k, options={"users": users, "uav_positions": start})
        own.append(climb(env, start, team=False))
        team.append(climb(env, start, team=True))
    return {"own": float(np.mean(own)), "team": float(np.mean(team))}


def label(variant: Dict[str, float]) -> str:
    """``alpha3=5, d_p=1`` style label (``default`` for no override)."""
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in variant.items()) or "default"
