"""What a run writes into its folder beside the models, and reads back when it resumes: the one
``config.yaml`` writer of every method, SB3's logger continuing ``progress.csv``, and the
checks that a resumed run trains what it was started with."""

from __future__ import annotations

import csv
import json
import platform
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np
import torch
import yaml
from stable_baselines3.common.logger import CSVOutputFormat, Logger, make_output_format

from sb3_mun.common.files import atomic_write_text, read_yaml
from sb3_mun.common.run_folder import latest_checkpoint
from sb3_mun.config import MUNConfig, run_eval_pool

#: pools the training-time evaluations of a DQN run on the paper's settings may use (never the
#: training pool); runs on the broad stream validate on ``"stream-val"``
EVAL_POOLS = ("val", "test")


def read_run_config(run_dir: Path) -> Dict[str, Any]:
    """A run folder's ``config.yaml`` content (``{}`` when it has none).

    :param run_dir: the run folder
    :raises ValueError: a ``config.yaml`` that is no YAML mapping (its path and line)
    """
    path = Path(run_dir) / "config.yaml"
    if not path.is_file():
        return {}
    content = read_yaml(path) or {}
    if not isinstance(content, dict):
        raise ValueError(f"{path}: holds no KEY: VALUE mapping")
    return content


def resumed_run_dir(path: Path) -> Path:
    """The run folder of ``--resume PATH``: ``PATH`` itself, or a checkpoint zip's run folder.

    :param path: a run folder or a DQN checkpoint ``.zip``
    :raises FileNotFoundError: no such file or folder
    """
    path = Path(path)
    if path.is_dir():
        return path
    if not path.exists():
        raise FileNotFoundError(f"--resume {path}: no such file or folder")
    return path.parent.parent if path.parent.name == "checkpoints" else path.parent


def run_method(run_config: Dict[str, Any]) -> str:
    """The training method a run's ``config.yaml`` records (``"dqn"`` when it names none).

    :param run_config: the ``config.yaml`` content
    """
    return str(run_config.get("method") or "dqn")


def write_run_config(run_dir: Path, *, method: str, settings: Sequence[str], cfgs: Sequence[MUNConfig],
                     groups: Sequence[Sequence[str]], hp: Dict[str, Any], arch: str,
                     extractor_kwargs: Dict[str, Any], seed: int, eval_pool: str,
                     total_timesteps: Optional[int] = None, n_envs: Optional[int] = None,
                     max_minutes: Optional[float] = None, n_uavs: Optional[Sequence[int]] = None,
                     amp: Optional[str] = None, smoke_from: Optional[int] = None,
                     run: Optional[Dict[str, Any]] = None) -> None:
    """Write ``config.yaml``, the same format for every method (atomically).

    :param run_dir: the run folder
    :param method: ``"dqn"`` or ``"teacher"``
    :param settings: preset names of the run
    :param cfgs: the scenario of each UAV-count group (one for a run on the stream)
    :param groups: the presets of each group
    :param hp: the method's hyperparameters, as used
    :param arch: the network preset
    :param extractor_kwargs: the extractor's arguments
    :param seed: seed
    :param eval_pool: ``"val"``, ``"test"`` or ``"stream-val"``
    :param total_timesteps: timesteps of a DQN run
    :param n_envs: env copies of a DQN run
    :param max_minutes: wall-time budget (required for a teacher-guided run)
    :param n_uavs: UAV counts of a run on the stream
    :param amp: ``None`` or ``"bf16"``
    :param smoke_from: the ``learning_starts`` a smoke run replaced
    :param run: the run's other settings (reward mode, RB model, a DQN run's save and
        evaluation frequencies and evaluation UDs: :data:`sb3_mun.experiment.resume.RUN_SETTINGS`)
    """
    import stable_baselines3
    import supersuit

    content: Dict[str, Any] = {
        "settings": list(settings),
        "method": method,
        "seed": seed,
        "total_timesteps": total_timesteps,
        "max_minutes": max_minutes,
        "arch": arch,
        "extractor": extractor_kwargs,
        "amp": amp,
        **(run or {}),
        "eval_pool": eval_pool,
        "hyperparams": {**hp, **({"n_envs": n_envs} if n_envs is not None else {}), "arch": arch},
        # a run too short to learn starts learning early (smoke_learning_starts)
        **({"smoke_run": {"learning_starts_from": smoke_from, "learning_starts": hp["learning_starts"]}}
           if smoke_from is not None else {}),
        **({"n_uavs": [int(k) for k in n_uavs],
            "ud_stream": "sb3_mun.uds.stream.sample_stream_ud"} if n_uavs is not None else {}),
        # the first group's scenario; its observation fields (reward_mode, heatmap) are the
        # model's, whatever scenario it is evaluated on
        "mun": cfgs[0].to_dict(),
        "versions": {"python": platform.python_version(), "torch": torch.__version__,
                     "stable_baselines3": stable_baselines3.__version__,
                     "supersuit": getattr(supersuit, "__version__", "unknown"),
                     "numpy": np.__version__},
    }
    content = {k: v for k, v in content.items() if v is not None}
    if len(cfgs) > 1:  # several UAV counts: every part's scenario
        content["parts"] = [{"settings": list(g), "n_uavs": c.n_uavs, "n_envs": n_envs, "mun": c.to_dict()}
                            for g, c in zip(groups, cfgs)]
    atomic_write_text(Path(run_dir) / "config.yaml", yaml.safe_dump(json.loads(json.dumps(content)), sort_keys=False))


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


def recorded_smoke(run_dir: Path) -> Optional[int]:
    """The hyperparameters' ``learning_starts`` that a smoke run replaced (its ``config.yaml``)."""
    value = read_run_config(run_dir).get("smoke_run", {})
    return value.get("learning_starts_from") if isinstance(value, dict) else None


def check_resumed_scenario(run_dir: Path, cfgs: List[MUNConfig]) -> None:
    """A resumed run must train on the scenarios it was started with (same settings, reward
    mode, RB model and ``--mun`` overrides): compare with its ``config.yaml`` (the ``parts``
    entry of a run over several UAV counts, else ``mun``)."""
    content = read_run_config(run_dir)  # {} beside a bare checkpoint zip: nothing to compare with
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
        now = json.loads(json.dumps(cfg.to_dict(resolved=True)))
        try:  # the fields that follow the grid compare by value, given or not
            rec = MUNConfig.from_dict(rec).to_dict(resolved=True)
        except ValueError:
            pass
        differ = sorted(k for k in set(now) | set(rec) if now.get(k) != rec.get(k))
        if differ:
            detail = ", ".join(f"{k}: run {rec.get(k)!r}, now {now.get(k)!r}" for k in differ)
            raise ValueError(f"--resume {run_dir}: the scenario differs from the run's config.yaml "
                             f"({detail}); resume with the run's --setting, --reward-mode, "
                             "--rb-model and --mun")


def resolve_eval_pool(eval_pool: Optional[str], resumed_run: Optional[Path]) -> str:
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
    recorded = run_eval_pool(read_run_config(resumed_run))
    if eval_pool is not None and eval_pool != recorded:
        raise ValueError(f"eval_pool={eval_pool!r}: the resumed run {resumed_run} evaluates on "
                         f"the {recorded!r} pool; resume without --eval-pool")
    return recorded


def dqn_resume_entry(path: Path) -> Dict[str, Any]:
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
    run_dir = resumed_run_dir(path)
    buffer = path.with_name(path.stem.replace("model_", "replay_buffer_") + ".pkl")
    return {"model": path, "replay_buffer": buffer if buffer.exists() else None, "run_dir": run_dir}
