"""Training of the general policy: one shared Q-network for 2-6 UAVs and any UD.

``python train.py --setting general`` (library: :func:`train_general`). Both methods train on
the broad UD stream (:func:`sb3_mun.uds.stream.sample_stream_ud`, a fresh UD every
episode) and are judged on the same fixed validation UDs of the stream, as served users over
the best known, against wall time:

- ``method="teacher"`` (default): DAgger on the teacher's moves (:mod:`sb3_mun.imitation.dagger`);
- ``method="dqn"``: plain MA-CDQL, SB3's DQN on the four-part reward over a mixed vec env of
  every UAV count (hyperparameters of ``hyperparams/dqn.yml``).

Run layout (``runs/general_<method>_<mode>_<seed>/``): ``config.yaml`` (the ``mun`` scenario,
the method and its settings), ``best_model.zip`` (best validation score), ``final_model.zip``,
``evaluations.jsonl`` (one line per validation, with ``wall_s``), TensorBoard events.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import platform
import time
from pathlib import Path
from typing import Any, Dict, Optional, Tuple

import numpy as np
import torch
import yaml
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import configure

from sb3_mun.common.files import atomic_write_text, atomic_write_with
from sb3_mun.config import MUNConfig
from sb3_mun.imitation.dagger import ImitationConfig, ValidationLog, ValidationSet, make_general_model, train_imitation
from sb3_mun.policies import arch_kwargs
from sb3_mun.uds import sample_stream_ud

METHODS = ("teacher", "dqn")
GENERAL_ARCH = "general"


def general_config(reward_mode: str = "heatmap", rb_model: str = "full_load") -> MUNConfig:
    """The scenario of the general policy: the paper's physics and grid (Table I), 6 UAVs (the
    bound of the UAV-count channel; a run flies 2-6).

    :param reward_mode: ``"heatmap"`` (w/ HM state) or ``"non_hm"`` (raw user counts)
    :param rb_model: ``"full_load"`` or ``"random"``
    """
    return MUNConfig(n_uavs=6, reward_mode=reward_mode, rb_model=rb_model)


def _stream_users(rng: np.random.Generator, cfg: MUNConfig, min_users: int) -> np.ndarray:
    return sample_stream_ud(rng, cfg, min_users=min_users)[0]


class WallClockValidation(BaseCallback):
    """Validate an SB3 model every ``every_s`` wall seconds (as the teacher-guided loop does).

    :param val: the validation UDs
    :param cfg: the model's scenario
    :param log: where validations go (``best_model.zip``, ``evaluations.jsonl``)
    :param every_s: wall seconds between validations
    """

    def __init__(self, val: ValidationSet, cfg: MUNConfig, log: ValidationLog, every_s: float) -> None:
        super().__init__(0)
        self.val, self.cfg, self.log, self.every_s = val, cfg, log, every_s
        self._t0 = time.time()
        self._last = time.time()

    def _on_training_start(self) -> None:
        self._t0 = self._last = time.time()

    def _on_step(self) -> bool:
        if time.time() - self._last >= self.every_s:
            self.validate()
        return True

    def validate(self) -> Dict[str, float]:
        """Validate now."""
        self._last = time.time()
        row = {"timesteps": int(self.num_timesteps), "wall_s": round(time.time() - self._t0, 2),
               **self.val.score(self.model, self.cfg)}
        return self.log.record(self.model, row, int(self.num_timesteps))


def train_general(method: str = "teacher", reward_mode: str = "heatmap", arch: str = GENERAL_ARCH,
                  max_minutes: float = 60.0, seed: int = 0, run_dir: Optional[Path] = None,
                  tensorboard_log: str = "runs", n_jobs: int = 2, overwrite: bool = False,
                  imitation: Optional[Dict[str, Any]] = None, dqn_overrides: Optional[Dict[str, Any]] = None,
                  n_uavs: Tuple[int, ...] = (2, 3, 4, 5, 6), device: str = "cpu",
                  progress_bar: bool = False, verbose: int = 1) -> Dict[str, Any]:
    """Train the general policy (see the module docstring).

    :param method: ``"teacher"`` or ``"dqn"``
    :param reward_mode: ``"heatmap"`` or ``"non_hm"`` (the state's map channel, and the reward
        of ``method="dqn"``)
    :param arch: a :data:`~sb3_mun.policies.ARCH_PRESETS` name
    :param max_minutes: wall-time budget
    :param seed: seed
    :param run_dir: the run folder (default ``<tensorboard_log>/general_<method>_<mode>_<seed>``)
    :param tensorboard_log: base folder of runs
    :param n_jobs: processes for the teacher's placements
    :param overwrite: allow a run folder that already holds a run
    :param imitation: :class:`~sb3_mun.imitation.dagger.ImitationConfig` fields replacing the defaults
    :param dqn_overrides: DQN hyperparameters replacing ``hyperparams/dqn.yml``'s
    :param n_uavs: UAV counts trained on
    :param device: ``auto``, ``cpu``, ``cuda`` or ``cuda:N`` (checked and resolved as
        :func:`sb3_mun.experiment.manager.resolve_device` does for every run)
    :param progress_bar: SB3's progress bar (``method="dqn"``)
    :param verbose: 1: a line per validation and a summary
    :return: ``{"run_dir", "best_model", "final_model", "evaluations", "wall_s", ...}``
    """
    if method not in METHODS:
        raise ValueError(f"method={method!r}: expected one of {METHODS}")
    if not max_minutes > 0:
        raise ValueError(f"max_minutes={max_minutes!r}: must be > 0")
    from sb3_mun.common.run_folder import choose_run_dir, run_name
    from sb3_mun.experiment.manager import resolve_device

    device = resolve_device(device)
    t0 = time.time()
    cfg = general_config(reward_mode)
    icfg = ImitationConfig(**{"n_uavs": tuple(n_uavs), "max_minutes": float(max_minutes),
                              "n_jobs": n_jobs, **(imitation or {})})
    mode = "hm" if reward_mode == "heatmap" else "non_hm"
    run_dir = choose_run_dir(run_dir, Path(tensorboard_log) / run_name([f"general_{method}"], reward_mode, seed),
                             overwrite=overwrite, resumable=False)
    run_dir.mkdir(parents=True, exist_ok=True)
    extractor = arch_kwargs(arch)
    from sb3_mun.placements.cache import BaselineCache

    cache = BaselineCache()
    logger = configure(str(run_dir), ["tensorboard", "csv"])
    val = ValidationSet.make(cfg, icfg.n_val_uds, icfg.n_uavs, seed=0, cache=cache, n_jobs=n_jobs)
    content: Dict[str, Any] = {"settings": ["general"], "method": method, "seed": seed, "arch": arch,
                               "extractor": extractor, "n_uavs": list(icfg.n_uavs),
                               "max_minutes": float(max_minutes), "eval_pool": "stream-val",
                               "ud_stream": "sb3_mun.uds.stream.sample_stream_ud",
                               "mun": cfg.to_dict()}
    if method == "teacher":
        model = make_general_model(cfg, extractor, seed, device)
        content["imitation"] = dataclasses.asdict(icfg)
    else:
        from sb3_mun.envs.vec_env import make_mixed_vec_env
        from sb3_mun.experiment.callbacks import StopOnWallTime
        from sb3_mun.experiment.manager import dqn_arguments, load_hyperparams

        hp = load_hyperparams(["setting1"], overrides=dqn_overrides)
        sampler = functools.partial(_stream_users, cfg=cfg, min_users=max(icfg.n_uavs))
        parts = [(dataclasses.replace(cfg, n_uavs=k), 1, sampler) for k in sorted(icfg.n_uavs, reverse=True)]
        venv = make_mixed_vec_env(parts, seed=seed, reward_scale=float(hp["reward_scale"]))
        model = make_general_model(cfg, extractor, seed, device, dqn_arguments(hp), env=venv)
        content["hyperparams"] = hp
    content["versions"] = {"python": platform.python_version(), "torch": torch.__version__,
                           "numpy": np.__version__}
    atomic_write_text(run_dir / "config.yaml", yaml.safe_dump(json.loads(json.dumps(content)), sort_keys=False))
    if verbose:
        print(f"run folder {run_dir}: general policy, method {method}, {mode} state, UAVs "
              f"{list(icfg.n_uavs)}, {max_minutes:g} min, {torch.get_num_threads()} torch thread(s); "
              f"TensorBoard: tensorboard --logdir {run_dir.parent}", flush=True)
    if method == "teacher":
        res = train_imitation(model, cfg, icfg, run_dir, seed=seed, cache=cache, logger=logger, val=val,
                              verbose=verbose)
        evaluations, label_s = res.evaluations, res.label_s
    else:
        log = ValidationLog(run_dir, logger, verbose)
        validator = WallClockValidation(val, cfg, log, icfg.eval_every_s)
        model.set_logger(logger)
        model.learn(int(hp["n_timesteps"]), callback=CallbackList([validator, StopOnWallTime(max_minutes)]),
                    progress_bar=progress_bar, log_interval=venv.num_envs)
        validator.validate()
        atomic_write_with(run_dir / "final_model.zip", lambda p: model.save(p), suffix=".zip")
        venv.close()
        evaluations, label_s = log.evaluations, 0.0
    logger.close()
    wall = time.time() - t0
    best = max((e["frac_best_known"] for e in evaluations), default=float("nan"))
    if verbose:
        print(f"\nrun folder {run_dir}\nbest model {run_dir / 'best_model.zip'}: {100 * best:.1f} % of "
              f"best known on the {len(val.uds)} validation UDs\nwall time {wall / 60:.1f} min "
              f"({label_s / 60:.1f} min collecting data: rollouts, teacher placements and labels)")
    return {"run_dir": run_dir, "best_model": run_dir / "best_model.zip",
            "final_model": run_dir / "final_model.zip", "evaluations": evaluations,
            "wall_s": wall, "label_s": label_s, "best_frac_best_known": best}
