"""What one training run is: its options (:class:`TrainConfig`), the methods and presets they
name, and what the run leaves behind (:class:`TrainResult`, :func:`summary`).

:class:`~sb3_mun.experiment.manager.ExperimentManager` runs a :class:`TrainConfig`; the
settings a field left at ``None`` takes are :data:`sb3_mun.experiment.resume.DEFAULTS` for a
new run and the recorded ones for a resumed run (:mod:`sb3_mun.experiment.resume`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import torch

from sb3_mun.config import STREAM_PRESETS, MUNConfig, on_stream
from sb3_mun.uds import PAPER_POOL_SIZE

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
#: an evaluation's value each run is judged by: mean final served users on the paper's pools,
#: served users over the best known on the stream's validation UDs
SCORES = {"pools": "served_final", "stream": "frac_best_known"}
#: numeric fields of :class:`TrainConfig` and their ranges (``None``: no upper bound; the
#: command line bounds env copies, processes and threads by the machine)
FIELD_RANGES = {"total_timesteps": (1, None), "seed": (0, 2**32 - 1), "n_envs": (1, None),
                "save_freq": (1, None), "eval_freq": (1, None), "n_eval_uds": (1, PAPER_POOL_SIZE),
                "num_cpus": (0, None), "n_jobs": (1, None), "verbose": (0, 2)}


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


@dataclass
class TrainConfig:
    """Everything one run is made of: the options of ``sb3-mun-train``.

    A field of the run's settings (:data:`sb3_mun.experiment.resume.RUN_SETTINGS`) left at
    ``None`` takes its default in a new run (:data:`sb3_mun.experiment.resume.DEFAULTS`, the
    hyperparameters') and the recorded value in a resumed run; one given to a resumed run
    must match, or is a recorded change (:data:`sb3_mun.experiment.resume.CHANGEABLE`).

    :param settings: presets whose 75-UD training pools are mixed (``("setting1", "setting2")``
        is the paper's training set for 3 UAVs); presets of different UAV counts
        (``("setting1", "setting3")``) train one policy on several UAV counts at once;
        ``("general",)`` trains on the broad UD stream with the hyperparameters' UAV counts
        (default ``("setting1",)``)
    :param method: ``"dqn"`` or ``"teacher"`` (default: the presets', :data:`DEFAULT_METHODS`)
    :param reward_mode: ``heatmap`` (w/ HM, the default) or ``non_hm`` (ablation)
    :param arch: a network preset (default: the hyperparameters' ``arch``)
    :param total_timesteps: total timesteps of a DQN run (default: the YAML's ``n_timesteps``);
        on resume, training continues up to this total (default: the recorded one)
    :param seed: seed of SB3, torch, the envs and the stream (default 0)
    :param n_envs: env copies of a DQN run (default: the YAML's ``n_envs``)
    :param device: ``auto``, ``cpu`` or ``cuda``
    :param tensorboard_log: base folder of runs
    :param run_dir: the run folder (default ``<tensorboard_log>/<run_name>``)
    :param save_freq: timesteps between checkpoints of a DQN run (default 100,000; a
        teacher-guided run saves one after every round)
    :param eval_freq: timesteps between evaluations of a DQN run on the paper's pools (default
        50,000; a run
        on the stream validates every ``eval_every_s`` seconds of its hyperparameters)
    :param n_eval_uds: UDs per setting used by those evaluations (the first of the eval pool;
        default 25)
    :param eval_pool: the pool of the evaluations that pick ``best_model.zip`` on the paper's
        presets: ``"val"`` (a validation pool disjoint from the train and test pools, the
        default of new runs) or ``"test"``; a resumed run keeps the pool its ``config.yaml``
        records, and refuses another
    :param resume: a run folder (its last checkpoint) or a DQN checkpoint ``.zip``
    :param hyperparams: hyperparameter YAML (default: the method's, ``sb3_mun/hyperparams/``)
    :param overrides: hyperparameters replacing the YAML's
    :param rb_model: ``full_load`` (the default) or ``random``
    :param num_cpus: sampling processes of a DQN run on the paper's pools (0: this process)
    :param n_jobs: processes for the teacher's and the validation's best-known placements
    :param amp: ``None`` or ``"bf16"`` (autocast of the DQN's gradient updates)
    :param progress_bar: SB3's progress bar
    :param overwrite: allow a fresh run into an existing run folder
    :param max_minutes: wall-time budget (then evaluate and save as usual); a teacher-guided
        run's default is its hyperparameters' ``max_minutes``
    :param mun_overrides: MUNConfig fields replacing the presets' in every scenario of the run,
        e.g. ``{"d_p": 1.0}`` (reward, radio, heatmap and episode fields; not those of
        :data:`FIXED_MUN_FIELDS`); a resumed run takes those its ``config.yaml`` records
        (any given must make the same scenario)
    :param init_model: a teacher-guided run starts from this model's weights (a ``.zip`` or a
        model folder, same network and observation shape; a fine-tuning) instead of random ones;
        recorded in ``config.yaml``; a resumed run continues from its own checkpoint
    :param verbose: 0 silent, 1 summary and evaluations
    """

    settings: Optional[Sequence[str]] = None
    method: Optional[str] = None
    reward_mode: Optional[str] = None
    arch: Optional[str] = None
    total_timesteps: Optional[int] = None
    seed: Optional[int] = None
    n_envs: Optional[int] = None
    device: str = "auto"
    tensorboard_log: str = "runs"
    run_dir: Optional[Path] = None
    save_freq: Optional[int] = None
    eval_freq: Optional[int] = None
    n_eval_uds: Optional[int] = None
    eval_pool: Optional[str] = None
    resume: Optional[Path] = None
    hyperparams: Optional[Path] = None
    overrides: Dict[str, Any] = field(default_factory=dict)
    rb_model: Optional[str] = None
    num_cpus: int = 0
    n_jobs: int = 2
    amp: Optional[str] = None
    progress_bar: bool = True
    overwrite: bool = False
    max_minutes: Optional[float] = None
    mun_overrides: Dict[str, Any] = field(default_factory=dict)
    init_model: Optional[Path] = None
    verbose: int = 1

    def __post_init__(self) -> None:
        if isinstance(self.settings, str):
            raise ValueError(f"settings={self.settings!r}: expected a sequence of preset names, e.g. ['setting1']")
        if self.settings is not None:
            self.settings = tuple(self.settings)
        self.overrides = dict(self.overrides or {})
        self.mun_overrides = dict(self.mun_overrides or {})
        check_run_fields(self)


def check_run_fields(config: TrainConfig) -> None:
    """The numeric fields of ``config`` in their ranges (:data:`FIELD_RANGES`), ``max_minutes``
    finite and > 0; a ``ValueError`` naming the field and the value otherwise.

    :param config: the run
    """
    for name, (low, high) in FIELD_RANGES.items():
        value = getattr(config, name)
        if value is None:
            continue
        if not (isinstance(value, int) and not isinstance(value, bool)):
            raise ValueError(f"{name}={value!r}: expected a whole number")
        if value < low or (high is not None and value > high):
            raise ValueError(f"{name}={value!r}: must be in {low}..{high if high is not None else ''}")
    if config.max_minutes is not None:
        if isinstance(config.max_minutes, bool) or not isinstance(config.max_minutes, (int, float)) \
                or not (math.isfinite(config.max_minutes) and config.max_minutes > 0):
            raise ValueError(f"max_minutes={config.max_minutes!r}: must be a finite number > 0")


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
