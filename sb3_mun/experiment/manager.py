"""One training pipeline for every run (library entry point of ``train.py``).

A run is a preset and a method. The presets ``setting1``-``setting3`` train on the paper's
fixed UD pools; ``general`` trains on the broad UD stream (a fresh UD every episode, 2-6 UAVs).
The methods:

- ``dqn``: MA-CDQL, SB3's DQN on the four-part reward over a parameter-shared vec env
  (hyperparameters ``sb3_mun/hyperparams/dqn.yml``; the default of the paper's presets);
- ``teacher``: DAgger on the teacher's moves (:mod:`sb3_mun.imitation.dagger`;
  hyperparameters ``sb3_mun/hyperparams/teacher.yml``; the default of ``general``).

:class:`ExperimentManager` runs both in rl-baselines3-zoo's steps, writes one run folder
(:mod:`sb3_mun.common.run_folder`) with one ``config.yaml`` format
(:func:`~sb3_mun.experiment.run_files.write_run_config`), resumes both from their last
checkpoint and returns one :class:`TrainResult`.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback, CallbackList

from sb3_mun.common.files import atomic_write_with
from sb3_mun.common.hyperparams import load_hyperparams
from sb3_mun.common.run_folder import choose_run_dir, run_name
from sb3_mun.common.signals import interrupt_of
from sb3_mun.config import STREAM_PRESETS, MUNConfig, build_config, on_stream
from sb3_mun.dqn.dqn import MUNDQN, build_dqn, intended_dqn_warnings
from sb3_mun.dqn.hyperparams import SMOKE_FACTOR, dqn_arguments, smoke_learning_starts
from sb3_mun.envs.vec_env import make_mixed_vec_env
from sb3_mun.evaluation.loading import load_dqn
from sb3_mun.evaluation.validation import ValidationLog, ValidationSet
from sb3_mun.experiment.callbacks import (
    AtomicCheckpointCallback,
    ConnectivityCallback,
    EvalConnectivityCallback,
    KMeansScores,
    StopOnWallTime,
    WallClockValidation,
)
from sb3_mun.experiment.run_files import (
    check_resumed_scenario,
    dqn_resume_entry,
    read_run_config,
    recorded_smoke,
    resolve_eval_pool,
    run_logger,
    run_method,
    write_run_config,
)
from sb3_mun.imitation.config import ImitationConfig
from sb3_mun.imitation.dagger import DAgger, teacher_checkpoint
from sb3_mun.placements.cache import BaselineCache
from sb3_mun.policies import ResNetExtractor, arch_kwargs
from sb3_mun.uds import PAPER_POOL_SIZE, paper_pool, sample_stream_ud

#: the training methods
METHODS = ("dqn", "teacher")
#: the method of a preset when none is named (others: ``dqn``)
DEFAULT_METHODS = {"general": "teacher"}
#: MUNConfig fields a run cannot override: its own arguments, or what defines the presets' UD pools
FIXED_MUN_FIELDS = ("n_uavs", "reward_mode", "rb_model", "grid_cells", "cell_m", "hotspot_sizes",
                    "n_scattered", "hotspot_std_m", "hotspot_min_sep_m", "hotspot_margin_m",
                    "ud_family")
#: hyperparameters of a teacher-guided run that are not :class:`ImitationConfig` fields
TEACHER_RUN_KEYS = ("arch",)
#: hyperparameters of a teacher-guided run that a resumed run may change
RESUMABLE_TEACHER_KEYS = ("max_minutes", "n_jobs", "eval_every_s")
#: an evaluation's value each run is judged by: mean final served users on the paper's pools,
#: served users over the best known on the stream's validation UDs
SCORES = {"pools": "served_final", "stream": "frac_best_known"}


@dataclass
class TrainResult:
    """What a training run left behind.

    :param run_dir: the run folder
    :param final_model: path of ``final_model.zip``
    :param best_model: path of ``best_model.zip`` (``None`` if no evaluation ran)
    :param timesteps: timesteps trained in total (DQN), or minibatch updates (teacher)
    :param wall_s: wall time of this call (s)
    :param method: ``"dqn"`` or ``"teacher"``
    :param score_name: what :attr:`best_score` measures (:data:`SCORES`)
    :param best_score: the best evaluation's score
    :param best_served: best mean final served users on the evaluation UDs
    :param kmeans_served: K-means mean served users on the same UDs (the paper's pools)
    :param evaluations: one dict per evaluation
    :param eval_pool: the evaluation pool (``"val"``, ``"test"`` or ``"stream-val"``)
    :param smoke: a run too short to learn (:func:`~sb3_mun.dqn.hyperparams.smoke_learning_starts`)
    :param label_s: wall time spent collecting data (teacher: rollouts, teacher placements, labels)
    """

    run_dir: Path
    final_model: Path
    best_model: Optional[Path]
    timesteps: int
    wall_s: float
    method: str = "dqn"
    score_name: str = SCORES["pools"]
    best_score: Optional[float] = None
    best_served: Optional[float] = None
    kmeans_served: Optional[float] = None
    evaluations: List[Dict[str, float]] = field(default_factory=list)
    eval_pool: str = "val"
    smoke: bool = False
    label_s: float = 0.0


def resolve_device(device: str) -> str:
    """Check ``device`` (``auto``, ``cpu``, ``cuda``, ``cuda:N``) and resolve ``auto``.

    :param device: requested device
    """
    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if device == "cpu":
        return device
    if device.startswith("cuda"):
        if not torch.cuda.is_available():
            raise ValueError(f"device={device!r}: CUDA is not available on this machine (use cpu or auto)")
        return device
    raise ValueError(f"device={device!r}: expected auto, cpu or cuda")


def apply_mun_overrides(cfg: MUNConfig, overrides: Optional[Dict[str, Any]]) -> MUNConfig:
    """``cfg`` with some fields replaced (validated like any MUNConfig).

    :param cfg: a preset's scenario
    :param overrides: field -> value; unknown fields and those of :data:`FIXED_MUN_FIELDS`
        raise ``ValueError``
    """
    if not overrides:
        return cfg
    fixed = sorted(set(overrides) & set(FIXED_MUN_FIELDS))
    if fixed:
        raise ValueError(f"MUNConfig override(s) {fixed}: fixed by the preset (its UD pools and "
                         "UAV count) or by --reward-mode / --rb-model")
    return MUNConfig.from_dict({**cfg.to_dict(), **overrides})


def group_settings(settings: Sequence[str]) -> List[List[str]]:
    """Split presets into groups of one UAV count, in order of first appearance.

    A run over several UAV counts (``setting1,setting2,setting3``) trains one shared policy
    on one env part per group (:func:`~sb3_mun.envs.make_mixed_vec_env`).

    :param settings: preset names
    """
    if not settings:
        raise ValueError("settings is empty: name at least one of setting1, setting2, setting3, general")
    groups: Dict[int, List[str]] = {}
    for s in settings:
        groups.setdefault(MUNConfig.preset(s).n_uavs, []).append(s)
    return list(groups.values())


def resolve_method(settings: Sequence[str], method: Optional[str]) -> str:
    """The method of a run: the one named, or the presets' default (:data:`DEFAULT_METHODS`).

    :param settings: preset names
    :param method: ``"dqn"``, ``"teacher"`` or ``None``
    """
    if method is not None and method not in METHODS:
        raise ValueError(f"method={method!r}: expected one of {METHODS}")
    stream = on_stream(settings)
    if not stream and any(s in STREAM_PRESETS for s in settings):
        raise ValueError(f"settings={list(settings)}: {STREAM_PRESETS[0]} trains on the broad UD stream "
                         "and mixes with no other preset")
    method = method or DEFAULT_METHODS.get(settings[0] if settings else "", "dqn")
    if method == "teacher" and not stream:
        raise ValueError(f"method='teacher' with settings={list(settings)}: teacher-guided training draws "
                         f"fresh UDs from the broad stream; use --setting {STREAM_PRESETS[0]}")
    return method


def _stream_users(rng: np.random.Generator, cfg: MUNConfig, min_users: int) -> np.ndarray:
    return sample_stream_ud(rng, cfg, min_users=min_users)[0]


@dataclass
class TrainConfig:
    """Everything one run is made of: the options of ``sb3-mun-train``.

    :param settings: presets whose 75-UD training pools are mixed (``("setting1", "setting2")``
        is the paper's training set for 3 UAVs); presets of different UAV counts
        (``("setting1", "setting3")``) train one policy on several UAV counts at once;
        ``("general",)`` trains on the broad UD stream with the hyperparameters' UAV counts
    :param method: ``"dqn"`` or ``"teacher"`` (default: the presets', :data:`DEFAULT_METHODS`)
    :param reward_mode: ``heatmap`` (w/ HM) or ``non_hm`` (ablation)
    :param arch: a network preset (default: the hyperparameters' ``arch``)
    :param total_timesteps: total timesteps of a DQN run (default: the YAML's ``n_timesteps``);
        on resume, training continues up to this total
    :param seed: seed of SB3, torch, the envs and the stream
    :param n_envs: env copies of a DQN run (default: the YAML's ``n_envs``)
    :param device: ``auto``, ``cpu`` or ``cuda``
    :param tensorboard_log: base folder of runs
    :param run_dir: the run folder (default ``<tensorboard_log>/<run_name>``)
    :param save_freq: timesteps between checkpoints of a DQN run (a teacher-guided run saves
        one after every round)
    :param eval_freq: timesteps between evaluations of a DQN run on the paper's pools (a run
        on the stream validates every ``eval_every_s`` seconds of its hyperparameters)
    :param n_eval_uds: UDs per setting used by those evaluations (the first of the eval pool)
    :param eval_pool: the pool of the evaluations that pick ``best_model.zip`` on the paper's
        presets: ``"val"`` (a validation pool disjoint from the train and test pools, the
        default of new runs) or ``"test"``; a resumed run keeps the pool its ``config.yaml``
        records, and refuses another
    :param resume: a run folder (its last checkpoint) or a DQN checkpoint ``.zip``
    :param hyperparams: hyperparameter YAML (default: the method's, ``sb3_mun/hyperparams/``)
    :param overrides: hyperparameters replacing the YAML's
    :param rb_model: ``full_load`` or ``random``
    :param num_cpus: sampling processes of a DQN run on the paper's pools (0: this process)
    :param n_jobs: processes for the teacher's and the validation's best-known placements
    :param amp: ``None`` or ``"bf16"`` (autocast of the DQN's gradient updates)
    :param progress_bar: SB3's progress bar
    :param overwrite: allow a fresh run into an existing run folder
    :param max_minutes: wall-time budget (then evaluate and save as usual); a teacher-guided
        run's default is its hyperparameters' ``max_minutes``
    :param mun_overrides: MUNConfig fields replacing the presets' in every scenario of the run,
        e.g. ``{"d_p": 1.0}`` (reward, radio, heatmap and episode fields; not those of
        :data:`FIXED_MUN_FIELDS`); a resumed run must pass the same ones (checked against its
        ``config.yaml``)
    :param verbose: 0 silent, 1 summary and evaluations
    """

    settings: Sequence[str] = ("setting1",)
    method: Optional[str] = None
    reward_mode: str = "heatmap"
    arch: Optional[str] = None
    total_timesteps: Optional[int] = None
    seed: int = 0
    n_envs: Optional[int] = None
    device: str = "auto"
    tensorboard_log: str = "runs"
    run_dir: Optional[Path] = None
    save_freq: int = 100_000
    eval_freq: int = 50_000
    n_eval_uds: int = 25
    eval_pool: Optional[str] = None
    resume: Optional[Path] = None
    hyperparams: Optional[Path] = None
    overrides: Dict[str, Any] = field(default_factory=dict)
    rb_model: str = "full_load"
    num_cpus: int = 0
    n_jobs: int = 2
    amp: Optional[str] = None
    progress_bar: bool = True
    overwrite: bool = False
    max_minutes: Optional[float] = None
    mun_overrides: Dict[str, Any] = field(default_factory=dict)
    verbose: int = 1

    def __post_init__(self) -> None:
        if isinstance(self.settings, str):
            raise ValueError(f"settings={self.settings!r}: expected a sequence of preset names, e.g. ['setting1']")
        self.settings = tuple(self.settings)
        self.overrides = dict(self.overrides or {})
        self.mun_overrides = dict(self.mun_overrides or {})
        if not (isinstance(self.n_jobs, int) and not isinstance(self.n_jobs, bool) and self.n_jobs >= 1):
            raise ValueError(f"n_jobs={self.n_jobs!r}: must be an int >= 1")
        if self.max_minutes is not None and not self.max_minutes > 0:
            raise ValueError(f"max_minutes={self.max_minutes!r}: must be > 0")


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
        """Choose the method, read its hyperparameters, build the scenarios and choose (or
        resume) the run folder."""
        c = self.config
        self.settings = list(c.settings)
        self.method = resolve_method(self.settings, c.method)
        self.stream = on_stream(self.settings)
        self.score_name = SCORES["stream" if self.stream else "pools"]
        self.resume_entry = self._resume_entry()
        if self.method == "teacher" and self.resume_entry is not None:
            self.hp = hp = self._resumed_teacher_hyperparams()
        else:
            self.hp = hp = load_hyperparams(self.settings, c.hyperparams, c.overrides, self.method)
        self.arch = c.arch or hp["arch"]
        self.extractor_kwargs = arch_kwargs(self.arch)
        self.device = resolve_device(c.device)
        self.groups = [self.settings] if self.stream else group_settings(self.settings)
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
        run_dir = c.run_dir if c.run_dir is not None else (self.resume_entry or {}).get("run_dir")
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
        self.run_dir.mkdir(parents=True, exist_ok=True)
        if not self.stream:
            n_train_uds = hp.get("train_uds_per_setting", PAPER_POOL_SIZE)
            if not (isinstance(n_train_uds, int) and not isinstance(n_train_uds, bool) and n_train_uds >= 1):
                raise ValueError(f"train_uds_per_setting={n_train_uds!r}: must be an int >= 1")
            # the pool's first 75 UDs of each setting are the paper's training pool (trS columns)
            self.train_pools = [paper_pool(g, "train", n_train_uds, seed=0) for g in self.groups]
            self.eval_pools = [np.concatenate([paper_pool([s], self.eval_pool, PAPER_POOL_SIZE, seed=0)[:c.n_eval_uds]
                                               for s in g]) for g in self.groups]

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

    def _resumed_teacher_hyperparams(self) -> Dict[str, Any]:
        """A resumed teacher-guided run's settings: those its ``config.yaml`` records, with
        only :data:`RESUMABLE_TEACHER_KEYS` changed by ``--params`` (``--max-minutes``,
        ``--n-jobs`` as for a new run)."""
        c = self.config
        recorded = read_run_config(self.resume_entry["run_dir"]).get("hyperparams")
        if not isinstance(recorded, dict):
            raise ValueError(f"--resume {self.resume_entry['run_dir']}: its config.yaml records no hyperparams")
        if c.hyperparams is not None:
            raise ValueError("--hyperparams: a resumed teacher-guided run keeps the settings its config.yaml "
                             f"records (change {', '.join(RESUMABLE_TEACHER_KEYS)} with --params)")
        fixed = sorted(k for k, v in c.overrides.items()
                       if k not in RESUMABLE_TEACHER_KEYS and _plain(v) != _plain(recorded.get(k)))
        if fixed:
            raise ValueError(f"--params {fixed}: a resumed run keeps the settings its config.yaml records "
                             f"({', '.join(f'{k}={recorded.get(k)!r}' for k in fixed)}); only "
                             f"{', '.join(RESUMABLE_TEACHER_KEYS)} may change")
        return {**recorded, **c.overrides}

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
        self.max_minutes = self.icfg.max_minutes
        self.total = 0

    def _setup_dqn(self) -> None:
        c, hp = self.config, self.hp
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
        if self.method == "teacher":
            model = (load_dqn(self.resume_entry["model"], device=self.device) if resuming
                     else build_dqn(self.cfgs[0], self.extractor_kwargs, c.seed, self.device))
        else:
            model = self._create_dqn(venv)
        self.logger = run_logger(self.run_dir, resume=resuming)
        model.set_logger(self.logger)
        write_run_config(self.run_dir, method=self.method, settings=self.settings, cfgs=self.cfgs,
                         groups=self.groups, hp=hp, arch=self.arch, extractor_kwargs=self.extractor_kwargs,
                         seed=c.seed, eval_pool=self.eval_pool,
                         total_timesteps=self.total if self.method == "dqn" else None,
                         n_envs=self.n_envs if self.method == "dqn" else None,
                         max_minutes=self.max_minutes, n_uavs=self.n_uavs,
                         amp=c.amp if self.method == "dqn" else None, smoke_from=self.smoke_from)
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
            # the model's own, whatever the hyperparameter file says now
            hp["learning_starts"] = int(model.learning_starts)
            hp["replay_obs_dtype"] = str(model.replay_buffer.observations.dtype)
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
        return ValidationSet.make(self.cfgs[0], int(hp["n_val_uds"]), self.n_uavs, seed=0,
                                  cache=self.cache, n_jobs=self.config.n_jobs)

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
            callbacks.append(StopOnWallTime(c.max_minutes))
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
                      verbose=c.verbose)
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
            if grids != (self.cfgs[0].grid_cells,):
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


def _plain(value: Any) -> Any:
    """Lists for tuples, as YAML reads them back."""
    return [_plain(v) for v in value] if isinstance(value, (list, tuple)) else value


def train(config: TrainConfig,
          on_evaluation: Optional[Callable[[Dict[str, float]], Optional[bool]]] = None) -> TrainResult:
    """Train (or resume) one run: ``ExperimentManager(config, on_evaluation).run()``.

    :param config: the run
    :param on_evaluation: called with each evaluation's row; ``False`` from it ends the run
    """
    return ExperimentManager(config, on_evaluation).run()


def summary(result: TrainResult) -> str:
    """The end-of-run summary printed by ``train.py``."""
    steps = "minibatch updates" if result.method == "teacher" else "timesteps"
    lines = [
        "",
        f"run folder      {result.run_dir}",
        f"final model     {result.final_model}",
        f"best model      {result.best_model}",
        f"{steps:<15} {result.timesteps}  ({result.wall_s / 60:.1f} min this call)",
    ]
    if result.score_name == SCORES["stream"] and result.best_score is not None:
        lines.append(f"best {result.eval_pool} {100 * result.best_score:.1f} % of best known "
                     f"({result.best_served:.2f} served users)"
                     + (f"; {result.label_s / 60:.1f} min collecting data (rollouts, teacher placements, "
                        "labels)" if result.method == "teacher" else ""))
    elif result.best_served is not None and result.kmeans_served:
        ratio = result.best_served / result.kmeans_served
        if result.smoke:
            lines.append(f"smoke run: too short to learn; served {result.best_served:.2f} users on the "
                         f"{result.eval_pool} pool vs K-means {result.kmeans_served:.2f} ({100 * ratio:.1f} %)")
        else:
            lines.append(f"best {result.eval_pool}-pool served users {result.best_served:.2f} vs K-means "
                         f"{result.kmeans_served:.2f} ({100 * ratio:.1f} %)")
    lines.append(f"TensorBoard     tensorboard --logdir {result.run_dir.parent}")
    return "\n".join(lines)
