"""One training pipeline for every run (library entry point of ``train.py``).

A run is a preset and a method (:class:`~sb3_mun.experiment.train_config.TrainConfig`). The
presets ``setting1``-``setting3`` train on the paper's fixed UD pools; ``general`` trains on
the broad UD stream (a fresh UD every episode, 2-6 UAVs). The methods:

- ``dqn``: MA-CDQL, SB3's DQN on the four-part reward over a parameter-shared vec env
  (hyperparameters ``sb3_mun/hyperparams/dqn.yml``; the default of the paper's presets);
- ``teacher``: DAgger on the teacher's moves (:mod:`sb3_mun.imitation.dagger`;
  hyperparameters ``sb3_mun/hyperparams/teacher.yml``; the default of ``general``).

:class:`ExperimentManager` runs both in rl-baselines3-zoo's steps, writes one run folder
(:mod:`sb3_mun.common.run_folder`) with one ``config.yaml`` format
(:func:`~sb3_mun.experiment.run_files.write_run_config`), resumes both from their last
checkpoint with the settings they were started with (:mod:`sb3_mun.experiment.resume`) and
returns one :class:`~sb3_mun.experiment.train_config.TrainResult`.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback, CallbackList

from sb3_mun.common.files import atomic_write_with, ensure_writable_dir, remove_stale_temp_files
from sb3_mun.common.hyperparams import load_hyperparams
from sb3_mun.common.run_folder import choose_run_dir, run_name
from sb3_mun.common.signals import interrupt_of
from sb3_mun.config import MUNConfig, build_config, on_stream
from sb3_mun.dqn.dqn import MUNDQN, build_dqn, intended_dqn_warnings
from sb3_mun.dqn.hyperparams import SMOKE_FACTOR, dqn_arguments, smoke_learning_starts
from sb3_mun.envs.vec_env import make_mixed_vec_env
from sb3_mun.evaluation.loading import copy_q_network, load_dqn
from sb3_mun.evaluation.validation import ValidationLog, ValidationSet
from sb3_mun.experiment.callbacks import (
    AtomicCheckpointCallback,
    ConnectivityCallback,
    EvalConnectivityCallback,
    KMeansScores,
    StopOnWallTime,
    WallClockValidation,
)
from sb3_mun.experiment.resume import (
    RUN_SETTINGS,
    append_history,
    change_lines,
    resolve_settings,
    resumed_hyperparams,
    resumed_mun_overrides,
)
from sb3_mun.experiment.run_files import (
    check_resumed_scenario,
    dqn_resume_entry,
    read_run_config,
    recorded_smoke,
    resolve_eval_pool,
    resumed_run_dir,
    run_logger,
    run_method,
    write_run_config,
)
from sb3_mun.experiment.train_config import (  # noqa: F401 - the run's API, imported from here too
    DEFAULT_METHODS,
    FIXED_MUN_FIELDS,
    METHODS,
    SCORES,
    TEACHER_RUN_KEYS,
    TrainConfig,
    TrainResult,
    apply_mun_overrides,
    group_settings,
    resolve_device,
    resolve_method,
    summary,
)
from sb3_mun.imitation.config import ImitationConfig
from sb3_mun.imitation.dagger import DAgger, teacher_checkpoint
from sb3_mun.imitation.scenarios import training_scenarios
from sb3_mun.placements.cache import BaselineCache
from sb3_mun.policies import ResNetExtractor, arch_kwargs
from sb3_mun.uds import PAPER_POOL_SIZE, paper_pool, sample_stream_ud


def _stream_users(rng: np.random.Generator, cfg: MUNConfig, min_users: int) -> np.ndarray:
    return sample_stream_ud(rng, cfg, min_users=min_users)[0]


class _AfterEvaluation(BaseCallback):
    """:class:`~sb3_mun.experiment.callbacks.EvalConnectivityCallback`'s
    ``callback_after_eval`` that hands each evaluation's row to a plain function."""

    def __init__(self, on_evaluation: Callable[[Dict[str, float]], Optional[bool]]) -> None:
        super().__init__(verbose=0)
        self.on_evaluation = on_evaluation

    def _on_step(self) -> bool:
        return self.on_evaluation(self.parent.evaluations[-1]) is not False


class ExperimentManager:
    """One training run in rl-baselines3-zoo's steps: :meth:`setup` (method, hyperparameters,
    scenarios, run folder), :meth:`create_envs`, :meth:`create_model`,
    :meth:`create_callbacks`, :meth:`learn`; :meth:`run` does them in order.

    :param config: the run
    :param on_evaluation: called with each evaluation's row (its score under
        :attr:`TrainResult.score_name`); ``False`` from it ends the run (which then saves as usual)
    """

    def __init__(self, config: TrainConfig,
                 on_evaluation: Optional[Callable[[Dict[str, float]], Optional[bool]]] = None) -> None:
        if not isinstance(config, TrainConfig):
            raise ValueError(f"config must be a TrainConfig, got {type(config).__name__}")
        self.config = config
        self.on_evaluation = on_evaluation
        self._t0 = time.time()

    # ------------------------------------------------------------------ setup
    def setup(self) -> None:
        """Resolve the run's settings (a resumed run's own, :mod:`sb3_mun.experiment.resume`),
        choose the method, read its hyperparameters, build the scenarios and choose (or resume)
        the run folder."""
        c = self.config
        resumed_dir = resumed_run_dir(Path(c.resume)) if c.resume is not None else None
        recorded = (read_run_config(resumed_dir) or None) if resumed_dir is not None else None
        settings, self.changes = resolve_settings({k: getattr(c, k) for k in RUN_SETTINGS}, recorded, resumed_dir)
        c = self.config = dataclasses.replace(c, **settings)
        self.settings = list(c.settings)
        self.method = resolve_method(self.settings, c.method)
        self.stream = on_stream(self.settings)
        self.score_name = SCORES["stream" if self.stream else "pools"]
        self.resume_entry = self._resume_entry()
        if recorded is not None:
            self.hp, hp_changes = resumed_hyperparams(resumed_dir, recorded, self.method, c.hyperparams, c.overrides)
            self.changes.update(hp_changes)
        else:
            self.hp = load_hyperparams(self.settings, c.hyperparams, c.overrides, self.method)
        hp = self.hp
        self.arch = c.arch or hp["arch"]
        self.extractor_kwargs = arch_kwargs(self.arch)
        self.device = resolve_device(c.device)
        self.groups = [self.settings] if self.stream else group_settings(self.settings)
        if recorded is not None and not c.mun_overrides:  # the run's own --mun
            preset = build_config(self.groups[0], c.reward_mode, c.rb_model)
            c.mun_overrides = resumed_mun_overrides(recorded, preset, FIXED_MUN_FIELDS)
        self.cfgs = [apply_mun_overrides(build_config(g, c.reward_mode, c.rb_model), c.mun_overrides)
                     for g in self.groups]
        self.n_uavs = self._stream_uav_counts() if self.stream else None
        # the best-known placements of the validation UDs and the teacher's, read and kept once
        self.cache = BaselineCache() if self.stream else None
        self.smoke_from: Optional[int] = None
        if self.method == "teacher":
            self._setup_teacher()
        else:
            self._setup_dqn()
        run_dir = c.run_dir if c.run_dir is not None else resumed_dir
        name = run_name(self.settings, c.reward_mode, c.seed, self.method if self.stream else None)
        self.run_dir = choose_run_dir(run_dir, Path(c.tensorboard_log) / name,
                                      resuming=self.resume_entry is not None, overwrite=c.overwrite)
        if self.resume_entry is not None:
            self._check_resumed_run()
        self.eval_pool = ("stream-val" if self.stream else
                          resolve_eval_pool(c.eval_pool, self.run_dir if self.resume_entry is not None else None))
        if self.stream and c.eval_pool is not None:
            raise ValueError(f"eval_pool={c.eval_pool!r}: a run on the stream validates on its own "
                             "validation UDs (stream-val)")
        if not self.stream:
            n_train_uds = hp.get("train_uds_per_setting", PAPER_POOL_SIZE)
            # the pool's first 75 UDs of each setting are the paper's training pool (trS columns)
            self.train_pools = [paper_pool(g, "train", n_train_uds, seed=0) for g in self.groups]
            self.eval_pools = [np.concatenate([paper_pool([s], self.eval_pool, PAPER_POOL_SIZE, seed=0)[:c.n_eval_uds]
                                               for s in g]) for g in self.groups]
        ensure_writable_dir(self.run_dir, "run folder")
        remove_stale_temp_files(self.run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        if self.changes and c.verbose:
            print(f"resume {self.run_dir}: {'; '.join(change_lines(self.changes))} (recorded in config.yaml's "
                  "history)", flush=True)

    def _resume_entry(self) -> Optional[Dict[str, Any]]:
        c = self.config
        if c.resume is None:
            return None
        path = Path(c.resume)
        if self.method == "teacher":
            if not path.is_dir():
                raise FileNotFoundError(f"--resume {path}: a teacher-guided run resumes from its run folder")
            entry = teacher_checkpoint(path)
            if entry is None:
                raise FileNotFoundError(f"--resume {path}: no teacher-guided checkpoint (checkpoints/latest.json) "
                                        "in this folder")
            return {**entry, "run_dir": path}
        return dqn_resume_entry(path)

    def _stream_uav_counts(self) -> tuple:
        counts = self.hp.get("n_uavs")
        if not (isinstance(counts, (list, tuple)) and counts
                and all(isinstance(k, int) and not isinstance(k, bool) for k in counts)):
            raise ValueError(f"n_uavs={counts!r}: a run on the stream needs a list of UAV counts")
        bound = self.cfgs[0].n_uavs
        if min(counts) < 1 or max(counts) > bound:
            raise ValueError(f"n_uavs={list(counts)}: UAV counts must lie in 1..{bound} (the preset's bound)")
        return tuple(int(k) for k in counts)

    def _setup_teacher(self) -> None:
        c, hp = self.config, self.hp
        fields = {f.name for f in dataclasses.fields(ImitationConfig)}
        unknown = sorted(set(hp) - fields - set(TEACHER_RUN_KEYS))
        if unknown:
            raise ValueError(f"hyperparameters {unknown}: not settings of teacher-guided training; known "
                             f"keys are {sorted(fields | set(TEACHER_RUN_KEYS))}")
        if c.total_timesteps is not None:
            raise ValueError("total_timesteps: a teacher-guided run is bounded by max_minutes")
        if c.max_minutes is not None:
            hp["max_minutes"] = float(c.max_minutes)
        hp["n_jobs"] = c.n_jobs
        self.icfg = ImitationConfig(**{k: v for k, v in hp.items() if k in fields})
        try:  # the scenes' tables at the run's altitude, before the run folder
            self.scenarios = training_scenarios(self.cfgs[0], self.icfg)
        except ValueError as exc:
            if not self.icfg.radio_maps or str(exc).startswith("ImitationConfig."):
                raise
            raise ValueError(f"hyperparameter radio_maps={list(self.icfg.radio_maps)}: {exc}") from None
        self.max_minutes = self.icfg.max_minutes
        self.total = 0
        self.initial: Optional[tuple] = None  # (the new model, the file its weights came from)
        if c.init_model is not None and self.resume_entry is None:  # a model that does not fit: before any file
            model = build_dqn(self.cfgs[0], self.extractor_kwargs, c.seed, self.device)
            self.initial = (model, copy_q_network(model, c.init_model, self.device))

    def _setup_dqn(self) -> None:
        c, hp = self.config, self.hp
        if c.init_model is not None:
            raise ValueError(f"--init-model={str(c.init_model)!r}: a teacher-guided run's option (--method teacher)")
        self.dqn_kwargs = dqn_arguments(hp)  # checks learning_rate and symmetry_augment first
        self.n_envs = int(c.n_envs if c.n_envs is not None else hp["n_envs"])
        self.total = int(c.total_timesteps if c.total_timesteps is not None else hp["n_timesteps"])
        self.max_minutes = c.max_minutes
        if self.total < 1:
            raise ValueError(f"total_timesteps={self.total}: must be >= 1")
        if self.resume_entry is None and "learning_starts" in hp:
            adjusted = smoke_learning_starts(self.total, int(hp["learning_starts"]))
            if adjusted is not None and "learning_starts" not in c.overrides:
                self.smoke_from, hp["learning_starts"] = int(hp["learning_starts"]), adjusted
                self.dqn_kwargs["learning_starts"] = adjusted
                if c.verbose:
                    print(f"smoke run: {self.total} timesteps <= {SMOKE_FACTOR} x learning_starts={self.smoke_from}: "
                          f"learning starts after {adjusted} timesteps instead (config.yaml records it)")

    def _check_resumed_run(self) -> None:
        """A resumed run trains what it was started with: the same method and scenario."""
        recorded = read_run_config(self.run_dir)
        if recorded and run_method(recorded) != self.method:
            raise ValueError(f"--resume {self.run_dir}: the run was trained with --method {run_method(recorded)}, "
                             f"not {self.method}; resume with the run's --setting "
                             f"{','.join(recorded.get('settings') or [])} (and --method)")
        check_resumed_scenario(self.run_dir, self.cfgs)

    # ------------------------------------------------------------------ envs and model
    def create_envs(self):
        """The parameter-shared vec env of a DQN run (``None`` for a teacher-guided run)."""
        c, hp = self.config, self.hp
        if self.method == "teacher":
            return None
        if self.stream:
            cfg = self.cfgs[0]
            sampler = functools.partial(_stream_users, cfg=cfg, min_users=max(self.n_uavs))
            parts = [(dataclasses.replace(cfg, n_uavs=k), self.n_envs, sampler) for k in sorted(self.n_uavs, reverse=True)]
            return make_mixed_vec_env(parts, seed=c.seed, reward_scale=float(hp["reward_scale"]))
        return make_mixed_vec_env([(cfg, self.n_envs, pool) for cfg, pool in zip(self.cfgs, self.train_pools)],
                                  seed=c.seed, num_cpus=c.num_cpus,
                                  episodes_per_ud=int(hp["episodes_per_ud"]),
                                  reward_scale=float(hp["reward_scale"]))

    def create_model(self, venv) -> MUNDQN:
        """A new model (DQN with the ResNet extractor), or the resumed run's (with its replay
        buffer); then the logger and ``config.yaml``."""
        c, hp = self.config, self.hp
        resuming = self.resume_entry is not None
        init = None
        if self.method == "teacher":
            if resuming:
                model = load_dqn(self.resume_entry["model"], device=self.device)
            elif self.initial is not None:  # built and started from --init-model in setup
                model, init = self.initial
            else:
                model = build_dqn(self.cfgs[0], self.extractor_kwargs, c.seed, self.device)
        else:
            model = self._create_dqn(venv)
        self.logger = run_logger(self.run_dir, resume=resuming)
        model.set_logger(self.logger)
        if resuming and (self.run_dir / "config.yaml").is_file():
            at = ({"round": int(self.resume_entry["round"])} if self.method == "teacher"
                  else {"timesteps": int(model.num_timesteps)})
            append_history(self.run_dir, {"resumed": at, "changes": self.changes})
            return model
        run = {"reward_mode": c.reward_mode, "rb_model": c.rb_model}
        if init is not None:
            run["init_model"] = str(init)
        if self.method == "dqn":
            run.update(save_freq=c.save_freq, eval_freq=c.eval_freq, n_eval_uds=c.n_eval_uds)
        write_run_config(self.run_dir, method=self.method, settings=self.settings, cfgs=self.cfgs,
                         groups=self.groups, hp=hp, arch=self.arch, extractor_kwargs=self.extractor_kwargs,
                         seed=c.seed, eval_pool=self.eval_pool,
                         total_timesteps=self.total if self.method == "dqn" else None,
                         n_envs=self.n_envs if self.method == "dqn" else None,
                         max_minutes=self.max_minutes, n_uavs=self.n_uavs,
                         amp=c.amp if self.method == "dqn" else None, smoke_from=self.smoke_from, run=run)
        return model

    def _create_dqn(self, venv) -> MUNDQN:
        c, hp = self.config, self.hp
        policy_kwargs = dict(hp.get("policy_kwargs") or {})
        # the named architecture, refined by any features_extractor_kwargs of the hyperparameters
        self.extractor_kwargs.update(policy_kwargs.pop("features_extractor_kwargs", None) or {})
        policy_kwargs.update(features_extractor_class=ResNetExtractor,
                             features_extractor_kwargs=self.extractor_kwargs, normalize_images=False)
        if self.resume_entry is not None:
            model = load_dqn(self.resume_entry["model"], env=venv, device=self.device)
            if self.resume_entry.get("replay_buffer"):
                model.load_replay_buffer(self.resume_entry["replay_buffer"])
            model.set_random_seed(c.seed + model.num_timesteps)
            self.smoke_from = recorded_smoke(self.run_dir)
        else:
            with intended_dqn_warnings():
                model = MUNDQN(hp["policy"], venv, seed=c.seed, device=self.device, policy_kwargs=policy_kwargs,
                               verbose=0, **self.dqn_kwargs)
        model.amp = c.amp
        return model

    # ------------------------------------------------------------------ evaluations
    def validation_set(self) -> ValidationSet:
        """The fixed validation UDs of a run on the stream, with their best-known placements."""
        hp = self.hp
        cities = self.method == "teacher" and self.icfg.radio_maps
        return ValidationSet.make(self.cfgs[0], int(hp["n_val_uds"]), self.n_uavs, seed=0,
                                  cache=self.cache, n_jobs=self.config.n_jobs,
                                  scenarios=self.scenarios if cities else None)

    def create_callbacks(self) -> List[BaseCallback]:
        """A DQN run's callbacks: connectivity logging (the paper's pools), the evaluations
        (``best_model.zip``), atomic checkpoints and the wall-time budget; none for a
        teacher-guided run (its loop validates and saves)."""
        c = self.config
        if self.method == "teacher":
            return []
        self.checkpoints = AtomicCheckpointCallback(c.save_freq, self.run_dir)
        if self.stream:
            log = ValidationLog(self.run_dir, self.logger, c.verbose)
            if self.resume_entry is not None:
                log.restore()
            self.evaluator = WallClockValidation(self.validation_set(), self.cfgs[0], log,
                                                 float(self.hp["eval_every_s"]), on_eval=self.on_evaluation)
            callbacks: List[BaseCallback] = [self.evaluator, self.checkpoints]
        else:
            kmeans = [KMeansScores(cfg, pool) for cfg, pool in zip(self.cfgs, self.train_pools)]
            # one entry per env copy, in sub-env order (part by part)
            connectivity = ConnectivityCallback([cfg.n_uavs for cfg in self.cfgs for _ in range(self.n_envs)],
                                                [k for k in kmeans for _ in range(self.n_envs)])
            after = _AfterEvaluation(self.on_evaluation) if self.on_evaluation is not None else None
            self.evaluator = EvalConnectivityCallback(self.cfgs, self.eval_pools, c.eval_freq, self.run_dir,
                                                      seed=c.seed, callback_after_eval=after, verbose=c.verbose)
            callbacks = [connectivity, self.evaluator, self.checkpoints]
        if c.max_minutes is not None:
            callbacks.append(StopOnWallTime(c.max_minutes, started_at=self._t0))  # the setup counts
        return callbacks

    # ------------------------------------------------------------------ learning
    def learn(self, model: MUNDQN, venv, callbacks: List[BaseCallback]) -> TrainResult:
        """Train: a DQN up to the total timesteps (or the budget), then evaluate once more and
        save; a teacher-guided run for its wall-time budget. Ctrl-C (and SIGTERM, turned into
        an interrupt by the command line) saves ``final_model.zip`` and a checkpoint first."""
        c = self.config
        if c.verbose:
            print(self.banner(model), flush=True)
        if self.method == "teacher":
            return self._learn_teacher(model)
        run_dir, evaluator = self.run_dir, self.evaluator
        final_path = run_dir / "final_model.zip"
        remaining = self.total - model.num_timesteps
        try:
            if remaining > 0:
                model.learn(remaining, callback=CallbackList(callbacks),
                            reset_num_timesteps=self.resume_entry is None, progress_bar=c.progress_bar,
                            # all sub-envs end their episodes together: dump SB3's rollout/
                            # and time/ tags once per episode end
                            log_interval=venv.num_envs)
        except (KeyboardInterrupt, SystemError) as exc:
            interrupt = interrupt_of(exc)
            if interrupt is None:
                raise
            checkpoint = self.checkpoints.save()
            atomic_write_with(final_path, lambda p: model.save(p), suffix=".zip")
            model.logger.close()
            if c.verbose:
                saved = f"{final_path}" + (" and a checkpoint" if checkpoint is not None else "")
                print(f"\ninterrupted at {model.num_timesteps} timesteps: {saved} saved; continue with "
                      f"--resume {run_dir}")
            raise interrupt from None
        finally:
            venv.close()
        # saved before the final evaluation, so that an interrupt there loses nothing
        self.checkpoints.save()
        atomic_write_with(final_path, lambda p: model.save(p), suffix=".zip")
        if self.stream:
            rows = evaluator.log.evaluations
            if not rows or rows[-1]["timesteps"] != model.num_timesteps:
                evaluator.validate()  # final validation (may also update best_model.zip)
            rows = evaluator.log.evaluations
        else:
            if not evaluator.evaluations or evaluator.evaluations[-1]["timesteps"] != model.num_timesteps:
                evaluator.evaluate()  # final evaluation (may also update best_model.zip)
            rows = evaluator.evaluations
        model.logger.close()
        return self._result(final_path, int(model.num_timesteps), rows)

    def _learn_teacher(self, model: MUNDQN) -> TrainResult:
        c = self.config
        loop = DAgger(model, self.cfgs[0], self.icfg, self.run_dir, seed=c.seed, cache=self.cache,
                      logger=self.logger, val=self.validation_set(), on_eval=self.on_evaluation,
                      verbose=c.verbose, progress_bar=c.progress_bar, started_at=self._t0)
        if self.resume_entry is not None:
            loop.restore(self.resume_entry)
        try:
            res = loop.train()
        except KeyboardInterrupt:  # DAgger.train turns an interrupt inside an extension into one
            model.logger.close()
            if c.verbose:
                print(f"\ninterrupted in round {loop.round_no}: {self.run_dir / 'final_model.zip'} saved; continue "
                      f"from the last round's checkpoint with --resume {self.run_dir}")
            raise
        model.logger.close()
        return self._result(res.final_model, loop.n_updates, res.evaluations, label_s=res.label_s)

    def _result(self, final_path: Path, timesteps: int, rows: List[Dict[str, float]],
                label_s: float = 0.0) -> TrainResult:
        best_path = self.run_dir / "best_model.zip"
        best = max(rows, key=lambda r: r[self.score_name]) if rows else None
        result = TrainResult(run_dir=self.run_dir, final_model=final_path,
                             best_model=best_path if best_path.exists() else None, timesteps=timesteps,
                             wall_s=time.time() - self._t0, method=self.method, score_name=self.score_name,
                             best_score=float(best[self.score_name]) if best else None,
                             best_served=float(best["served_final"]) if best else None,
                             kmeans_served=rows[-1].get("kmeans") if rows else None,
                             evaluations=rows, eval_pool=self.eval_pool, smoke=self.smoke_from is not None,
                             label_s=label_s)
        if not self.stream and rows:  # the callback's own best (ties keep the earliest model)
            result.best_served = result.best_score = float(self.evaluator.best_served)
        if self.config.verbose:
            print(summary(result))
        return result

    def banner(self, model: MUNDQN) -> str:
        """The line printed when a run starts: where it goes and what it trains."""
        c = self.config
        uavs = "/".join(str(k) for k in (self.n_uavs or [cfg.n_uavs for cfg in self.cfgs])) + " UAVs"
        if self.method == "teacher":
            grids = self.icfg.grid_cells
            if self.icfg.radio_maps:
                uavs = f"{uavs} per km^2 over {', '.join(self.icfg.radio_maps)} (radio maps at " \
                       f"{self.cfgs[0].altitude_m:g} m)"
            elif grids != (self.cfgs[0].grid_cells,):
                sides = ", ".join(f"{g + 1}x{g + 1}" for g in grids)
                uavs = f"{uavs} per km^2 on {sides}"
            budget = f"{self.max_minutes:g} min" + (f" (resumed at round {self.resume_entry['round']})"
                                                     if self.resume_entry is not None else "")
        else:
            done = model.num_timesteps
            budget = f"{self.total} timesteps" + (f" (resumed at {done})" if done else "")
        return (f"run {self.run_dir}: {','.join(self.settings)} ({uavs}, {c.reward_mode}), method "
                f"{self.method}, device {self.device}, {torch.get_num_threads()} torch thread(s), {budget}; "
                f"TensorBoard logs in {self.run_dir} (tensorboard --logdir {self.run_dir.parent})")

    def run(self) -> TrainResult:
        """:meth:`setup`, :meth:`create_envs`, :meth:`create_model`, :meth:`create_callbacks`,
        :meth:`learn`."""
        self.setup()
        venv = self.create_envs()
        try:
            model = self.create_model(venv)
            callbacks = self.create_callbacks()
        except BaseException:
            if venv is not None:
                venv.close()
            raise
        return self.learn(model, venv, callbacks)


def train(config: TrainConfig,
          on_evaluation: Optional[Callable[[Dict[str, float]], Optional[bool]]] = None) -> TrainResult:
    """Train (or resume) one run: ``ExperimentManager(config, on_evaluation).run()``.

    :param config: the run
    :param on_evaluation: called with each evaluation's row; ``False`` from it ends the run
    """
    return ExperimentManager(config, on_evaluation).run()
