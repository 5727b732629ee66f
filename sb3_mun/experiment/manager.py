"""Train MA-CDQL: one parameter-shared DQN over every UAV (library entry point of ``train.py``).

Run layout (``runs/<settings>_<mode>_<seed>/``)::

    config.yaml            MUNConfig + hyperparameters + architecture used
    final_model.zip        model at the end of training (or where it was interrupted)
    best_model.zip         best mean final served users on the evaluation pool (validation)
    evaluations.jsonl      one line per evaluation
    progress.csv           SB3's logged values (continued by a resumed run)
    checkpoints/           model_<t>.zip + replay_buffer_<t>.pkl + latest.json (atomic)
    events.out.tfevents.*  TensorBoard (``tensorboard --logdir runs/``)

A new run whose default folder already holds a run goes to the first free ``<name>_1``,
``<name>_2``, ... (SB3's numbering); a folder named with ``run_dir`` is refused instead.
"""

from __future__ import annotations

import csv
import json
import platform
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Union

import numpy as np
import torch
import yaml
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import CSVOutputFormat, Logger, make_output_format
from stable_baselines3.common.utils import LinearSchedule

from sb3_mun.common.files import atomic_write_text, atomic_write_with
from sb3_mun.common.run_folder import choose_run_dir, latest_checkpoint, run_name
from sb3_mun.config import MUNConfig, build_config, run_eval_pool
from sb3_mun.dqn.buffers import OBS_DTYPES, CompactNStepReplayBuffer, SymmetricNStepReplayBuffer
from sb3_mun.dqn.dqn import MUNDQN, intended_dqn_warnings
from sb3_mun.envs.vec_env import make_mixed_vec_env
from sb3_mun.evaluation.loading import load_dqn
from sb3_mun.experiment.callbacks import (
    AtomicCheckpointCallback,
    ConnectivityCallback,
    EvalConnectivityCallback,
    KMeansScores,
    StopOnWallTime,
)
from sb3_mun.policies import ResNetExtractor, arch_kwargs
from sb3_mun.uds import PAPER_POOL_SIZE, paper_pool

#: the default hyperparameters, package data (``sb3_mun/hyperparams/dqn.yml``)
DEFAULT_HYPERPARAMS = resources.files("sb3_mun") / "hyperparams" / "dqn.yml"

#: keys of the YAML that are not DQN constructor arguments
NON_DQN_KEYS = ("n_timesteps", "arch", "n_envs", "reward_scale", "episodes_per_ud", "policy",
                "train_uds_per_setting", "symmetry_augment", "replay_obs_dtype")

#: a run of at most this many times ``learning_starts`` is a smoke run (see :func:`smoke_learning_starts`)
SMOKE_FACTOR = 2
#: MUNConfig fields a run cannot override: its own arguments, or what defines the presets' UD pools
FIXED_MUN_FIELDS = ("n_uavs", "reward_mode", "rb_model", "grid_cells", "cell_m", "hotspot_sizes",
                    "n_scattered", "hotspot_std_m", "hotspot_min_sep_m", "hotspot_margin_m",
                    "ud_family")
#: pools the training-time evaluations may use (never the training pool)
EVAL_POOLS = ("val", "test")


@dataclass
class TrainResult:
    """What a training run left behind.

    :param run_dir: the run folder
    :param final_model: path of ``final_model.zip``
    :param best_model: path of ``best_model.zip`` (``None`` if no evaluation ran)
    :param timesteps: timesteps trained in total
    :param wall_s: wall time of this call (s)
    :param best_served: best mean final served users on the evaluation pool
    :param kmeans_served: K-means mean served users on the same pool
    :param eval_pool: the evaluation pool (``"val"`` or ``"test"``)
    :param smoke: a run too short to learn (:func:`smoke_learning_starts`)
    """

    run_dir: Path
    final_model: Path
    best_model: Optional[Path]
    timesteps: int
    wall_s: float
    best_served: Optional[float] = None
    kmeans_served: Optional[float] = None
    evaluations: List[Dict[str, float]] = field(default_factory=list)
    eval_pool: str = "val"
    smoke: bool = False


def load_hyperparams(settings: Sequence[str], path: Optional[Path] = None,
                     overrides: Optional[Dict[str, Any]] = None) -> Dict[str, Any]:
    """Hyperparameters for a run: ``default``, then each setting's entry, then ``overrides``.

    :param settings: preset names of the run
    :param path: the YAML file (default :data:`DEFAULT_HYPERPARAMS`, ``sb3_mun/hyperparams/dqn.yml``)
    :param overrides: key -> value replacing the file's values
    """
    path = Path(path) if path is not None else DEFAULT_HYPERPARAMS
    if not path.is_file():
        raise FileNotFoundError(f"hyperparameter file {path} does not exist")
    data = yaml.safe_load(path.read_text()) or {}
    if "default" not in data:
        raise ValueError(f"{path}: needs a 'default' entry")
    hp = dict(data["default"])
    for s in settings:
        hp.update(data.get(s) or {})
    known = set(hp)
    for key, value in (overrides or {}).items():
        if key not in known:
            raise ValueError(f"hyperparameter {key!r}={value!r}: unknown key; known keys are {sorted(known)}")
        hp[key] = value
    return hp


def learning_rate_schedule(value: Any) -> Union[float, Callable[[float], float]]:
    """A learning rate of the YAML: a number, or rl-baselines3-zoo's ``"lin_<initial>"`` (linear
    decay from ``initial`` to 0 over the run, SB3's ``progress_remaining`` going 1 -> 0).

    :param value: ``3.5e-4`` or ``"lin_3.5e-4"``
    """
    if isinstance(value, str) and value.startswith("lin_"):
        try:
            initial = float(value[len("lin_"):])
        except ValueError:
            initial = float("nan")
        if not initial > 0:
            raise ValueError(f"learning_rate={value!r}: expected lin_<positive number>, e.g. lin_3.5e-4")
        return LinearSchedule(initial, 0.0, 1.0)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise ValueError(f"learning_rate={value!r}: expected a positive number or lin_<number>")
    return float(value)


def dqn_arguments(hp: Dict[str, Any]) -> Dict[str, Any]:
    """The DQN constructor arguments of a run's hyperparameters (``policy_kwargs`` aside).

    Turns ``learning_rate`` into a number or schedule (:func:`learning_rate_schedule`),
    ``symmetry_augment: true`` into :class:`~sb3_mun.dqn.buffers.SymmetricNStepReplayBuffer`
    and ``replay_obs_dtype: float16`` (without augmentation) into
    :class:`~sb3_mun.dqn.buffers.CompactNStepReplayBuffer`, each with the run's ``n_steps``,
    ``gamma`` and ``replay_obs_dtype`` (absent: ``float32``, SB3's storage).

    :param hp: hyperparameters (:func:`load_hyperparams`)
    """
    kwargs = {k: v for k, v in hp.items() if k not in NON_DQN_KEYS and k != "policy_kwargs"}
    if "learning_rate" in kwargs:
        kwargs["learning_rate"] = learning_rate_schedule(kwargs["learning_rate"])
    augment = hp.get("symmetry_augment", False)
    if not isinstance(augment, bool):
        raise ValueError(f"symmetry_augment={augment!r}: expected true or false")
    obs_dtype = hp.get("replay_obs_dtype", "float32")
    if obs_dtype not in OBS_DTYPES:
        raise ValueError(f"replay_obs_dtype={obs_dtype!r}: expected one of {OBS_DTYPES}")
    if augment or obs_dtype != "float32":
        kwargs["replay_buffer_class"] = SymmetricNStepReplayBuffer if augment else CompactNStepReplayBuffer
        kwargs["replay_buffer_kwargs"] = {"n_steps": int(kwargs.get("n_steps", 1)),
                                          "gamma": float(kwargs.get("gamma", 0.99)),
                                          "obs_dtype": obs_dtype}
    return kwargs


def smoke_learning_starts(total_timesteps: int, learning_starts: int) -> Optional[int]:
    """The ``learning_starts`` of a run too short to learn, or ``None`` for a normal run.

    A run of at most :data:`SMOKE_FACTOR` ``* learning_starts`` timesteps would make a handful
    of gradient steps, or none: it starts learning after ``max(100, total // 10)`` timesteps
    instead, so that a smoke test exercises the updates.

    :param total_timesteps: timesteps of the run
    :param learning_starts: the hyperparameters' ``learning_starts``
    """
    if total_timesteps > SMOKE_FACTOR * learning_starts:
        return None
    return min(int(learning_starts), max(100, total_timesteps // 10))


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
        raise ValueError("settings is empty: name at least one of setting1, setting2, setting3")
    groups: Dict[int, List[str]] = {}
    for s in settings:
        groups.setdefault(MUNConfig.preset(s).n_uavs, []).append(s)
    return list(groups.values())


@dataclass
class TrainConfig:
    """Everything one MA-CDQL run is made of: the options of ``sb3-mun-train``.

    :param settings: presets whose 75-UD training pools are mixed (``("setting1", "setting2")``
        is the paper's training set for 3 UAVs); presets of different UAV counts
        (``("setting1", "setting3")``) train one policy on several UAV counts at once
    :param reward_mode: ``heatmap`` (w/ HM) or ``non_hm`` (ablation)
    :param arch: ``cpu`` or ``paper`` (default: the YAML's ``arch``)
    :param total_timesteps: total timesteps of the run (default: the YAML's ``n_timesteps``);
        on resume, training continues up to this total
    :param seed: seed of SB3, torch and the envs
    :param n_envs: env copies (default: the YAML's ``n_envs``)
    :param device: ``auto``, ``cpu`` or ``cuda``
    :param tensorboard_log: base folder of runs
    :param run_dir: the run folder (default ``<tensorboard_log>/<run_name>``)
    :param save_freq: timesteps between checkpoints
    :param eval_freq: timesteps between evaluations on the evaluation pool
    :param n_eval_uds: UDs per setting used by the evaluations (the first of the eval pool)
    :param eval_pool: the pool of the evaluations that pick ``best_model.zip``: ``"val"`` (a
        validation pool disjoint from the train and test pools, the default of new runs) or
        ``"test"`` (the first test UDs; a resumed run keeps the pool its ``config.yaml``
        records, and refuses another)
    :param resume: a run folder (its last checkpoint) or a checkpoint ``.zip``
    :param hyperparams: hyperparameter YAML (default :data:`DEFAULT_HYPERPARAMS`)
    :param overrides: hyperparameters replacing the YAML's
    :param rb_model: ``full_load`` or ``random``
    :param num_cpus: sampling processes (0: this process)
    :param amp: ``None`` or ``"bf16"`` (autocast of the gradient updates)
    :param progress_bar: SB3's progress bar
    :param overwrite: allow a fresh run into an existing run folder
    :param max_minutes: stop after this much wall time (then evaluate and save as usual)
    :param mun_overrides: MUNConfig fields replacing the presets' in every scenario of the run,
        e.g. ``{"d_p": 1.0}`` (reward, radio, heatmap and episode fields; not those of
        :data:`FIXED_MUN_FIELDS`); a resumed run must pass the same ones (checked against its
        ``config.yaml``)
    :param verbose: 0 silent, 1 summary and evaluations
    """

    settings: Sequence[str] = ("setting1",)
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


class ExperimentManager:
    """One training run in rl-baselines3-zoo's steps: :meth:`setup` (hyperparameters,
    scenarios, run folder), :meth:`create_envs`, :meth:`create_model`,
    :meth:`create_callbacks`, :meth:`learn`; :meth:`run` does them in order.

    :param config: the run
    :param callback_after_eval: run after each evaluation
        (:class:`~sb3_mun.experiment.callbacks.EvalConnectivityCallback`'s); ``False`` from it stops the run
        (then the run evaluates and saves as usual)
    """

    def __init__(self, config: TrainConfig, callback_after_eval: Optional[BaseCallback] = None) -> None:
        self.config = config
        self.callback_after_eval = callback_after_eval
        self._t0 = time.time()

    def setup(self) -> None:
        """Read the hyperparameters, build the scenarios and choose (or resume) the run folder."""
        c = self.config
        self.settings = list(c.settings)
        self.groups = group_settings(self.settings)
        self.cfgs = [apply_mun_overrides(build_config(g, c.reward_mode, c.rb_model), c.mun_overrides)
                     for g in self.groups]
        self.hp = hp = load_hyperparams(self.settings, c.hyperparams, c.overrides)
        self.dqn_kwargs = dqn_arguments(hp)  # checks learning_rate and symmetry_augment first
        self.arch = c.arch or hp["arch"]
        self.extractor_kwargs = arch_kwargs(self.arch)
        self.n_envs = int(c.n_envs if c.n_envs is not None else hp["n_envs"])
        self.total = int(c.total_timesteps if c.total_timesteps is not None else hp["n_timesteps"])
        if self.total < 1:
            raise ValueError(f"total_timesteps={self.total}: must be >= 1")
        self.device = resolve_device(c.device)
        self.resume_entry = _resume_entry(Path(c.resume)) if c.resume is not None else None
        run_dir = c.run_dir
        if self.resume_entry is not None and run_dir is None:
            run_dir = self.resume_entry["run_dir"]
        self.run_dir = choose_run_dir(run_dir, Path(c.tensorboard_log) / run_name(self.settings, c.reward_mode, c.seed),
                                      resuming=self.resume_entry is not None, overwrite=c.overwrite)
        self.smoke_from = None
        if self.resume_entry is None and "learning_starts" in hp:
            adjusted = smoke_learning_starts(self.total, int(hp["learning_starts"]))
            if adjusted is not None and "learning_starts" not in c.overrides:
                self.smoke_from, hp["learning_starts"] = int(hp["learning_starts"]), adjusted
                self.dqn_kwargs["learning_starts"] = adjusted
                if c.verbose:
                    print(f"smoke run: {self.total} timesteps <= {SMOKE_FACTOR} x learning_starts={self.smoke_from}: "
                          f"learning starts after {adjusted} timesteps instead (config.yaml records it)")
        self.eval_pool = _resolve_eval_pool(c.eval_pool, self.run_dir if self.resume_entry is not None else None)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        if self.resume_entry is not None:
            _check_resumed_scenario(self.run_dir, self.cfgs)
        n_train_uds = hp.get("train_uds_per_setting", PAPER_POOL_SIZE)
        if not (isinstance(n_train_uds, int) and not isinstance(n_train_uds, bool) and n_train_uds >= 1):
            raise ValueError(f"train_uds_per_setting={n_train_uds!r}: must be an int >= 1")
        # the pool's first 75 UDs of each setting are the paper's training pool (trS columns)
        self.train_pools = [paper_pool(g, "train", n_train_uds, seed=0) for g in self.groups]
        self.eval_pools = [np.concatenate([paper_pool([s], self.eval_pool, PAPER_POOL_SIZE, seed=0)[:c.n_eval_uds]
                                           for s in g]) for g in self.groups]

    def create_envs(self):
        """The parameter-shared vec env over every scenario's training pool."""
        return make_mixed_vec_env([(cfg, self.n_envs, pool) for cfg, pool in zip(self.cfgs, self.train_pools)],
                                  seed=self.config.seed, num_cpus=self.config.num_cpus,
                                  episodes_per_ud=int(self.hp["episodes_per_ud"]),
                                  reward_scale=float(self.hp["reward_scale"]))

    def create_model(self, venv) -> MUNDQN:
        """A new DQN with the ResNet extractor, or the resumed run's model and replay buffer."""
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
            self.smoke_from = _recorded_smoke(self.run_dir)
        else:
            with intended_dqn_warnings():
                model = MUNDQN(hp["policy"], venv, seed=c.seed, device=self.device, policy_kwargs=policy_kwargs,
                               verbose=0, **self.dqn_kwargs)
        model.amp = c.amp
        model.set_logger(run_logger(self.run_dir, resume=self.resume_entry is not None))
        _write_run_config(self.run_dir, self.cfgs, self.groups, self.settings, hp, self.arch, self.extractor_kwargs,
                          self.n_envs, c.seed, self.total, c.amp, self.eval_pool, self.smoke_from)
        return model

    def create_callbacks(self) -> List[BaseCallback]:
        """Connectivity logging, the evaluations (``best_model.zip``), atomic checkpoints and
        the wall-time budget."""
        c = self.config
        kmeans = [KMeansScores(cfg, pool) for cfg, pool in zip(self.cfgs, self.train_pools)]
        # one entry per env copy, in sub-env order (part by part)
        connectivity = ConnectivityCallback([cfg.n_uavs for cfg in self.cfgs for _ in range(self.n_envs)],
                                            [k for k in kmeans for _ in range(self.n_envs)])
        self.evaluator = EvalConnectivityCallback(self.cfgs, self.eval_pools, c.eval_freq, self.run_dir, seed=c.seed,
                                                  callback_after_eval=self.callback_after_eval, verbose=c.verbose)
        self.checkpoints = AtomicCheckpointCallback(c.save_freq, self.run_dir)
        callbacks: List[BaseCallback] = [connectivity, self.evaluator, self.checkpoints]
        if c.max_minutes is not None:
            callbacks.append(StopOnWallTime(c.max_minutes))
        return callbacks

    def learn(self, model: MUNDQN, venv, callbacks: List[BaseCallback]) -> TrainResult:
        """Train up to the total timesteps, then evaluate once more and save; Ctrl-C saves
        ``final_model.zip`` and a checkpoint first."""
        c, run_dir, evaluator = self.config, self.run_dir, self.evaluator
        remaining = self.total - model.num_timesteps
        if c.verbose:
            print(banner(run_dir, self.settings, self.cfgs, c.reward_mode, self.device, self.total, model.num_timesteps),
                  flush=True)
        final_path = run_dir / "final_model.zip"
        try:
            if remaining > 0:
                model.learn(remaining, callback=CallbackList(callbacks),
                            reset_num_timesteps=self.resume_entry is None, progress_bar=c.progress_bar,
                            # all sub-envs end their episodes together: dump SB3's rollout/
                            # and time/ tags once per episode end
                            log_interval=venv.num_envs)
        except KeyboardInterrupt:
            self.checkpoints.save()
            atomic_write_with(final_path, lambda p: model.save(p), suffix=".zip")
            model.logger.close()
            if c.verbose:
                print(f"\ninterrupted at {model.num_timesteps} timesteps: {final_path} and a checkpoint "
                      f"saved; continue with --resume {run_dir}")
            raise
        finally:
            venv.close()
        if not evaluator.evaluations or evaluator.evaluations[-1]["timesteps"] != model.num_timesteps:
            evaluator.evaluate()  # final evaluation (may also update best_model.zip)
        self.checkpoints.save()
        atomic_write_with(final_path, lambda p: model.save(p), suffix=".zip")
        model.logger.close()
        best = run_dir / "best_model.zip"
        result = TrainResult(run_dir=run_dir, final_model=final_path,
                             best_model=best if best.exists() else None,
                             timesteps=int(model.num_timesteps), wall_s=time.time() - self._t0,
                             best_served=float(evaluator.best_served),
                             kmeans_served=evaluator.evaluations[-1]["kmeans"],
                             evaluations=evaluator.evaluations, eval_pool=self.eval_pool,
                             smoke=self.smoke_from is not None)
        if c.verbose:
            print(summary(result))
        return result

    def run(self) -> TrainResult:
        """:meth:`setup`, :meth:`create_envs`, :meth:`create_model`, :meth:`create_callbacks`,
        :meth:`learn`."""
        self.setup()
        venv = self.create_envs()
        try:
            model = self.create_model(venv)
            callbacks = self.create_callbacks()
        except BaseException:
            venv.close()
            raise
        return self.learn(model, venv, callbacks)


def train(config: TrainConfig, callback_after_eval: Optional[BaseCallback] = None) -> TrainResult:
    """Train (or resume) one MA-CDQL policy: ``ExperimentManager(config).run()``.

    :param config: the run
    :param callback_after_eval: run after each evaluation; ``False`` from it stops the run
    """
    if not isinstance(config, TrainConfig):
        raise ValueError(f"config must be a TrainConfig, got {type(config).__name__}")
    return ExperimentManager(config, callback_after_eval).run()


def banner(run_dir: Path, settings: Sequence[str], cfgs: Sequence[MUNConfig], reward_mode: str,
           device: str, total: int, done: int) -> str:
    """The line printed when a run starts: where it goes and what it trains.

    :param run_dir: the run folder
    :param settings: preset names
    :param cfgs: the scenario of each UAV-count group
    :param reward_mode: ``heatmap`` or ``non_hm``
    :param device: the resolved torch device
    :param total: timesteps of the whole run
    :param done: timesteps already trained (a resumed run)
    """
    uavs = "/".join(str(c.n_uavs) for c in cfgs)
    budget = f"{total} timesteps" + (f" (resumed at {done})" if done else "")
    return (f"run {run_dir}: {','.join(settings)} ({uavs} UAVs, {reward_mode}), device {device}, "
            f"{torch.get_num_threads()} torch thread(s), {budget}; TensorBoard logs in {run_dir} "
            f"(tensorboard --logdir {run_dir.parent})")


def summary(result: TrainResult) -> str:
    """The end-of-run summary printed by ``train.py``."""
    lines = [
        "",
        f"run folder      {result.run_dir}",
        f"final model     {result.final_model}",
        f"best model      {result.best_model}",
        f"timesteps       {result.timesteps}  ({result.wall_s / 60:.1f} min this call)",
    ]
    if result.best_served is not None and result.kmeans_served:
        ratio = result.best_served / result.kmeans_served
        if result.smoke:
            lines.append(f"smoke run: too short to learn; served {result.best_served:.2f} users on the "
                         f"{result.eval_pool} pool vs K-means {result.kmeans_served:.2f} ({100 * ratio:.1f} %)")
        else:
            lines.append(f"best {result.eval_pool}-pool served users {result.best_served:.2f} vs K-means "
                         f"{result.kmeans_served:.2f} ({100 * ratio:.1f} %)")
    lines.append(f"TensorBoard     tensorboard --logdir {result.run_dir.parent}")
    return "\n".join(lines)


class AppendingCSVOutputFormat(CSVOutputFormat):
    """SB3's ``progress.csv`` writer continuing an existing file (a resumed run).

    SB3's :class:`~stable_baselines3.common.logger.CSVOutputFormat` opens with ``"w+"`` and
    starts the file afresh; this one opens it ``"r+"`` at its end and takes its header as the
    known keys, so a new key rewrites the header (and pads the old rows) as SB3 does within a
    run. A last row cut short (a killed run) is dropped.

    :param filename: the CSV file (created when missing)
    """

    def __init__(self, filename: Union[str, Path]) -> None:
        path = Path(filename)
        if not path.is_file() or path.stat().st_size == 0:
            super().__init__(str(path))
            return
        text = path.read_text()
        if not text.endswith("\n"):
            text = text[:text.rfind("\n") + 1]
            atomic_write_text(path, text)
        first = text.split("\n", 1)[0]
        self.keys = next(csv.reader([first])) if first else []
        self.separator = ","
        self.quotechar = '"'
        self.file = open(path, "r+")
        self.file.seek(0, 2)


def run_logger(run_dir: Path, resume: bool = False) -> Logger:
    """The SB3 logger of a run: TensorBoard events and ``progress.csv`` in ``run_dir``.

    :param run_dir: the run folder
    :param resume: continue ``progress.csv`` (:class:`AppendingCSVOutputFormat`) instead of
        starting it afresh
    """
    run_dir.mkdir(parents=True, exist_ok=True)
    csv_path = run_dir / "progress.csv"
    csv_out = AppendingCSVOutputFormat(csv_path) if resume else CSVOutputFormat(str(csv_path))
    return Logger(folder=str(run_dir), output_formats=[make_output_format("tensorboard", str(run_dir)), csv_out])


def _recorded_smoke(run_dir: Path) -> Optional[int]:
    """The hyperparameters' ``learning_starts`` that a smoke run replaced (its ``config.yaml``)."""
    path = run_dir / "config.yaml"
    if not path.is_file():
        return None
    value = (yaml.safe_load(path.read_text()) or {}).get("smoke_run", {})
    return value.get("learning_starts_from") if isinstance(value, dict) else None


def _check_resumed_scenario(run_dir: Path, cfgs: List[MUNConfig]) -> None:
    """A resumed run must train on the scenarios it was started with (same settings, reward
    mode, RB model and ``--mun`` overrides): compare with its ``config.yaml`` (the ``parts``
    entry of a run over several UAV counts, else ``mun``)."""
    path = run_dir / "config.yaml"
    if not path.is_file():
        return  # a bare checkpoint zip: nothing recorded to compare with
    content = yaml.safe_load(path.read_text()) or {}
    if isinstance(content.get("parts"), list):
        recorded = [part.get("mun") for part in content["parts"]]
    else:
        recorded = [content.get("mun")]
    if not all(isinstance(r, dict) for r in recorded):
        return
    if len(recorded) != len(cfgs):
        raise ValueError(f"--resume {run_dir}: the run trained {len(recorded)} UAV-count group(s), "
                         f"these settings make {len(cfgs)}; resume with the run's --setting")
    for rec, cfg in zip(recorded, cfgs):
        now = json.loads(json.dumps(cfg.to_dict()))
        differ = sorted(k for k in set(now) | set(rec) if now.get(k) != rec.get(k))
        if differ:
            detail = ", ".join(f"{k}: run {rec.get(k)!r}, now {now.get(k)!r}" for k in differ)
            raise ValueError(f"--resume {run_dir}: the scenario differs from the run's config.yaml "
                             f"({detail}); resume with the run's --setting, --reward-mode, "
                             "--rb-model and --mun")


def _resolve_eval_pool(eval_pool: Optional[str], resumed_run: Optional[Path]) -> str:
    """The evaluation pool of a run: the asked one (default ``"val"``), or for a resumed run
    the one its ``config.yaml`` records; a resumed run asked for another pool is refused,
    since ``best_model.zip`` and ``evaluations.jsonl`` would then mix two pools."""
    if eval_pool is not None and eval_pool not in EVAL_POOLS:
        raise ValueError(f"eval_pool={eval_pool!r}: expected one of {EVAL_POOLS}")
    if resumed_run is None:
        return eval_pool or "val"
    path = resumed_run / "config.yaml"
    if not path.is_file():  # a bare checkpoint zip: nothing recorded
        return eval_pool or "val"
    recorded = run_eval_pool(yaml.safe_load(path.read_text()) or {})
    if eval_pool is not None and eval_pool != recorded:
        raise ValueError(f"eval_pool={eval_pool!r}: the resumed run {resumed_run} evaluates on "
                         f"the {recorded!r} pool; resume without --eval-pool")
    return recorded


def _resume_entry(path: Path) -> Dict[str, Any]:
    """Model (and replay buffer) to resume from: a run folder's last checkpoint or a zip."""
    if path.is_dir():
        entry = latest_checkpoint(path)
        if entry is None:
            final = path / "final_model.zip"
            if not final.exists():
                raise FileNotFoundError(f"--resume {path}: no checkpoint (checkpoints/latest.json) "
                                        "or final_model.zip in this folder")
            entry = {"model": final, "replay_buffer": None}
        entry["run_dir"] = path
        return entry
    if not path.exists():
        raise FileNotFoundError(f"--resume {path}: no such file or folder")
    run_dir = path.parent.parent if path.parent.name == "checkpoints" else path.parent
    buffer = path.with_name(path.stem.replace("model_", "replay_buffer_") + ".pkl")
    return {"model": path, "replay_buffer": buffer if buffer.exists() else None, "run_dir": run_dir}


def _write_run_config(run_dir: Path, cfgs: List[MUNConfig], groups: List[List[str]],
                      settings: List[str], hp: Dict[str, Any], arch: str,
                      extractor_kwargs: Dict[str, Any], n_envs: int, seed: int, total: int,
                      amp: Optional[str], eval_pool: str, smoke_from: Optional[int] = None) -> None:
    import stable_baselines3
    import supersuit

    content = {
        "settings": settings,
        "seed": seed,
        "total_timesteps": total,
        "arch": arch,
        "extractor": extractor_kwargs,
        "amp": amp,
        "eval_pool": eval_pool,
        "hyperparams": {**hp, "n_envs": n_envs, "arch": arch},
        # a run too short to learn starts learning early (smoke_learning_starts)
        **({"smoke_run": {"learning_starts_from": smoke_from, "learning_starts": hp["learning_starts"]}}
           if smoke_from is not None else {}),
        # the first group's scenario; its observation fields (reward_mode, heatmap) are the
        # model's, whatever scenario it is evaluated on
        "mun": cfgs[0].to_dict(),
        "versions": {"python": platform.python_version(), "torch": torch.__version__,
                     "stable_baselines3": stable_baselines3.__version__,
                     "supersuit": getattr(supersuit, "__version__", "unknown"),
                     "numpy": np.__version__},
    }
    if len(cfgs) > 1:  # several UAV counts: every part's scenario
        content["parts"] = [{"settings": g, "n_uavs": c.n_uavs, "n_envs": n_envs, "mun": c.to_dict()}
                            for g, c in zip(groups, cfgs)]
    atomic_write_text(run_dir / "config.yaml", yaml.safe_dump(json.loads(json.dumps(content)), sort_keys=False))
