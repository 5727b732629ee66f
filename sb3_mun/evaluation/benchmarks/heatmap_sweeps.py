"""The heatmap parameter sweeps of ``scripts/heatmap_sweep.py`` (no training: how well each
heatmap points to placements) and ``scripts/heatmap_sweep_trained.py`` (one small-budget
training run per parameter set): the density-greedy placement and the trained sweep's points
and command lines."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Dict, List, Sequence, Tuple

import numpy as np

from sb3_mun.core.reward import covered_density


def density_greedy(density: np.ndarray, stencil: np.ndarray, n_uavs: int) -> np.ndarray:
    """UAV grid positions ``(I, 2)`` placed one by one to maximise the covered density.

    :param density: ``(M, M)`` map
    :param stencil: coverage stencil of the scenario
    :param n_uavs: UAVs to place
    """
    m = density.shape[0]
    cells = np.array([(x, y) for x in range(m) for y in range(m)], dtype=np.int64)
    placed = np.zeros((0, 2), dtype=np.int64)
    for _ in range(n_uavs):
        scores = [covered_density(np.vstack([placed, c[None]]), density, stencil) for c in cells]
        placed = np.vstack([placed, cells[int(np.argmax(scores))][None]])
    return placed


#: the trained sweep's points: name -> training options beyond the setting, budget and folder
POINTS: Dict[str, Tuple[str, ...]] = {
    "default": ("--seed", "0"),
    "default_seed1": ("--seed", "1"),
    "coh_r_50m": ("--mun", "coh_r_m=50"),
    "coh_r_200m": ("--mun", "coh_r_m=200"),
    "broad_r_2": ("--mun", "broad_r=2"),
    "broad_r_10": ("--mun", "broad_r=10"),
    "iters_1": ("--mun", "heatmap_iters=1"),
    "non_hm": ("--reward-mode", "non_hm"),
    "episodes_per_ud_150": ("--params", "episodes_per_ud=150"),
}

#: the command that trains one point: ``python -u -m sb3_mun.cli.train`` (``sb3-mun-train``)
TRAIN_MODULE = ("-u", "-m", "sb3_mun.cli.train")


def train_commands(run_root: Path, timesteps: int, points: Sequence[str],
                   python: str = sys.executable) -> List[List[str]]:
    """Training command lines of the points that have no ``final_model.zip`` yet: setting 1,
    the point's options, ``timesteps``, one torch thread, the run in ``run_root/<point>``.

    :param run_root: folder of the sweep's runs
    :param timesteps: budget per point
    :param points: names from :data:`POINTS`
    :param python: the interpreter
    """
    cmds = []
    for name in points:
        if (Path(run_root) / name / "final_model.zip").exists():
            continue
        cmds.append([python, *TRAIN_MODULE, "--setting", "setting1", *POINTS[name],
                     "--total-timesteps", str(timesteps), "--threads", "1",
                     "--no-progress-bar", "--overwrite", "--run-dir", str(Path(run_root) / name)])
    return cmds
