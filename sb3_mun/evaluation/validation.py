"""Validation of a policy on fixed stream UDs, scored as served users over the best known; the
validations of a run (``evaluations.jsonl``, ``best_model.zip``)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from sb3_mun.common.files import atomic_write_text, atomic_write_with, read_jsonl
from sb3_mun.config import MUNConfig, fleet_sizes
from sb3_mun.core.geometry import random_start_positions
from sb3_mun.evaluation.rollout import rollouts_by_uav_count
from sb3_mun.placements.teacher import BEST_KNOWN_RESTARTS, teacher_positions_many
from sb3_mun.uds import sample_stream_ud, stream_rng


def scenario_members(where: Sequence[int], n_scenarios: int) -> List[List[int]]:
    """The UD indices on each scenario, in order.

    :param where: each UD's scenario index
    :param n_scenarios: how many scenarios
    """
    return [[j for j, s in enumerate(where) if s == i] for i in range(n_scenarios)]


@dataclass
class ValidationSet:
    """Fixed stream UDs (``"val"`` split) with their UAV counts and best-known served users.

    :param uds: UDs ``(U_k, 2)`` (m)
    :param n_uavs: UAV count of each
    :param best_known: best-known served users of each
    :param starts: distinct start positions of each
    :param scenarios: the scenarios the UDs lie on (empty: every UD on the model's own)
    :param scenario: index into ``scenarios`` of each UD (empty with no scenarios)
    """

    uds: List[np.ndarray]
    n_uavs: List[int]
    best_known: List[int]
    starts: List[np.ndarray]
    scenarios: List[MUNConfig] = field(default_factory=list)
    scenario: List[int] = field(default_factory=list)

    @classmethod
    def make(cls, cfg: MUNConfig, n_uds: int, counts: Sequence[int], seed: int = 0, cache=None,
             n_jobs: int = 1, scenarios: Optional[Sequence[MUNConfig]] = None) -> "ValidationSet":
        """``n_uds`` stream UDs of the validation split, UAV counts in turn.

        :param cfg: the scenario (physics, grid)
        :param n_uds: UDs
        :param counts: UAV counts, assigned in turn; with ``scenarios``, UAVs per km^2 (each
            times the area of the UD's square, rounded: :func:`sb3_mun.config.fleet_sizes`)
        :param seed: stream seed
        :param cache: baseline cache for the best-known placements
        :param n_jobs: processes for them
        :param scenarios: scenarios of the UDs instead of ``cfg`` (city scenes under their radio
            maps): UD ``k`` on ``scenarios[k % S]``, its counts in turn over the UDs of that scenario
        """
        uds, ns, starts, where = [], [], [], []
        spread = list(scenarios) if scenarios else [cfg]
        for k in range(n_uds):
            s, turn = (k % len(spread), k // len(spread)) if scenarios else (0, k)
            c = spread[s]
            fleets = fleet_sizes(counts, c.grid_cells, c.cell_m) if scenarios else tuple(counts)
            rng = stream_rng(seed, "val", k)
            users, _ = sample_stream_ud(rng, c, min_users=max(fleets))
            uds.append(users)
            ns.append(int(fleets[turn % len(fleets)]))
            starts.append(random_start_positions(rng, ns[-1], c.grid_m))
            where.append(s)
        served = [0] * n_uds
        for c, idx in zip(spread, scenario_members(where, len(spread))):
            if not idx:
                continue
            part: List[int] = []
            teacher_positions_many([uds[j] for j in idx], [ns[j] for j in idx], c, n_jobs=n_jobs, cache=cache,
                                   max_restarts=BEST_KNOWN_RESTARTS, served=part)
            for j, v in zip(idx, part):
                served[j] = int(v)
        if not scenarios:
            return cls(uds, ns, served, starts)
        return cls(uds, ns, served, starts, list(spread), where)

    def score(self, policy, cfg: MUNConfig) -> Dict[str, float]:
        """The greedy policy's final served users over the best known, overall and per count
        (the fraction of a count: its UDs' served users over their best known, every scenario
        together; overall: the mean over counts).

        :param policy: an SB3 model (or a wrapper with ``predict``)
        :param cfg: the model's scenario (observation fields); ``n_uavs`` is set per UD, and
            the set's own scenarios, if any, replace it
        """
        out: Dict[str, float] = {}
        served_all, best_all = [], []
        per_count: Dict[int, List[int]] = {}
        groups = (list(zip(self.scenarios, scenario_members(self.scenario, len(self.scenarios))))
                  if self.scenarios else [(cfg, list(range(len(self.uds))))])
        for c, members in groups:
            if not members:
                continue
            for idx, eps in rollouts_by_uav_count(policy, c, [self.uds[j] for j in members],
                                                  [self.n_uavs[j] for j in members],
                                                  [self.starts[j] for j in members]):
                served = [e.final_served for e in eps]
                best = [self.best_known[members[j]] for j in idx]
                sums = per_count.setdefault(self.n_uavs[members[idx[0]]], [0, 0])
                sums[0] += int(np.sum(served))
                sums[1] += int(np.sum(best))
                served_all += served
                best_all += best
        fracs = []
        for k in sorted(per_count):
            frac = float(per_count[k][0] / max(per_count[k][1], 1))
            out[f"frac_best_known_{k}uav"] = frac
            fracs.append(frac)
        out["frac_best_known"] = float(np.mean(fracs))
        out["served_final"] = float(np.mean(served_all))
        out["best_known"] = float(np.mean(best_all))
        return out


class ValidationLog:
    """Validations of a run: ``evaluations.jsonl`` (rewritten atomically), ``best_model.zip``
    on each new best ``frac_best_known``, TensorBoard scalars under ``eval/``.

    :param run_dir: the run folder
    :param logger: an SB3 logger, or ``None``
    :param verbose: 1: a line per validation
    """

    def __init__(self, run_dir: Path, logger=None, verbose: int = 1) -> None:
        self.run_dir = Path(run_dir)
        self.logger = logger
        self.verbose = verbose
        self.evaluations: List[Dict[str, float]] = []
        self.best = -math.inf

    def restore(self, updates: Optional[int] = None) -> None:
        """Continue the validations of a stopped run: its ``evaluations.jsonl`` (rows after
        ``updates``, of a round stopped before its checkpoint, are dropped: that round runs
        again) and its best, over every row, as ``best_model.zip`` holds it.

        :param updates: the resumed checkpoint's update count (``None``: keep every row)
        """
        path = self.run_dir / "evaluations.jsonl"
        rows = read_jsonl(path) if path.is_file() else []
        self.best = max((r["frac_best_known"] for r in rows), default=-math.inf)
        self.evaluations = [r for r in rows if updates is None or r.get("updates", 0) <= updates]

    def record(self, model, row: Dict[str, float], step: int) -> Dict[str, float]:
        """Log one validation (``row`` with ``frac_best_known`` and ``wall_s``) of ``model``.

        :param model: the model validated (saved if it is the best so far)
        :param row: the validation's values
        :param step: x-axis of the TensorBoard scalars
        """
        if row["frac_best_known"] > self.best:
            self.best = row["frac_best_known"]
            atomic_write_with(self.run_dir / "best_model.zip", lambda p: model.save(p), suffix=".zip")
        row["best_frac_best_known"] = self.best
        self.evaluations.append(row)
        atomic_write_text(self.run_dir / "evaluations.jsonl",
                          "".join(json.dumps(r) + "\n" for r in self.evaluations))
        if self.logger is not None:
            for key, value in row.items():
                self.logger.record(f"eval/{key}", value)
            self.logger.dump(step)
        if self.verbose:
            print(f"[{row['wall_s'] / 60:5.1f} min] {100 * row['frac_best_known']:.1f} % of best known "
                  f"on the validation UDs (best {100 * self.best:.1f} %)", flush=True)
        return row
