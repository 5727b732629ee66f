"""What a resumed run continues with: its own settings, as its ``config.yaml`` records them.

A run's settings (:data:`RUN_SETTINGS`) are those it was started with. ``--resume DIR`` alone
continues with every one of them; one given again either matches, or, for the settings that
can change in the middle of a run (:data:`CHANGEABLE`), is applied as a change that is printed
and appended to ``config.yaml``'s ``history``, or else is refused (another preset, method,
seed, network or hyperparameter would make a different run). ``config.yaml`` keeps what the
run was started with; each resume appends one ``history`` entry.
"""

from __future__ import annotations

import datetime
import json
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import yaml

from sb3_mun.common.files import atomic_write_text, read_yaml
from sb3_mun.common.hp_schema import check_hyperparams
from sb3_mun.config import MUNConfig

#: the settings of a run a new run takes when not given, by :class:`TrainConfig` field
DEFAULTS: Dict[str, Any] = {"settings": ("setting1",), "reward_mode": "heatmap", "rb_model": "full_load",
                            "seed": 0, "save_freq": 100_000, "eval_freq": 50_000, "n_eval_uds": 25}
#: settings that a resumed run may change when they are given again (printed, recorded in
#: ``config.yaml``'s ``history``): the target, the budget, how often it evaluates and saves
CHANGEABLE = ("total_timesteps", "max_minutes", "save_freq", "eval_freq")
#: settings that define the run: given again on resume, they must match the recorded ones
FIXED = ("settings", "method", "reward_mode", "rb_model", "seed", "arch", "amp", "n_envs", "n_eval_uds")
#: the settings ``config.yaml`` records at its top level
RUN_SETTINGS = FIXED + CHANGEABLE
#: hyperparameters a resumed run may change with ``--params``, by method
RESUMABLE_HYPERPARAMS = {"teacher": ("max_minutes", "n_jobs", "eval_every_s"), "dqn": ("eval_every_s",)}


def _plain(value: Any) -> Any:
    """Lists for tuples, as YAML reads them back."""
    return [_plain(v) for v in value] if isinstance(value, (list, tuple)) else value


def flag(name: str) -> str:
    """The command-line flag of a :class:`TrainConfig` field (``n_eval_uds`` -> ``--n-eval-uds``)."""
    return "--" + ("setting" if name == "settings" else name.replace("_", "-"))


def recorded_settings(recorded: Dict[str, Any]) -> Dict[str, Any]:
    """The run settings a ``config.yaml`` records (:data:`RUN_SETTINGS`; those of older runs
    that it lacks are left out).

    :param recorded: the ``config.yaml`` content
    """
    out = {k: recorded[k] for k in RUN_SETTINGS if recorded.get(k) is not None}
    mun = recorded.get("mun") if isinstance(recorded.get("mun"), dict) else {}
    for key in ("reward_mode", "rb_model"):
        if key not in out and key in mun:
            out[key] = mun[key]
    hp = recorded.get("hyperparams") if isinstance(recorded.get("hyperparams"), dict) else {}
    if "n_envs" not in out and recorded.get("method", "dqn") == "dqn" and "n_envs" in hp:
        out["n_envs"] = hp["n_envs"]
    if "method" not in out and out:
        out["method"] = "dqn"
    if "amp" not in out and out.get("method") == "dqn" and "settings" in out:
        out["amp"] = None
    return out


def resolve_settings(given: Dict[str, Any], recorded: Optional[Dict[str, Any]],
                     run_dir: Optional[Path]) -> Tuple[Dict[str, Any], Dict[str, List[Any]]]:
    """The settings of a run, and the changes a resumed run makes to them.

    :param given: field -> value of the :class:`TrainConfig` (``None``: not given)
    :param recorded: the resumed run's ``config.yaml`` content (``None``: a new run)
    :param run_dir: the resumed run's folder (for messages)
    :return: ``(settings, changes)``: field -> value, and field -> ``[recorded, given]``
    :raises ValueError: a setting of :data:`FIXED` given again with another value
    """
    if recorded is None:
        return {k: (DEFAULTS.get(k) if given.get(k) is None else given[k]) for k in given}, {}
    rec = recorded_settings(recorded)
    out: Dict[str, Any] = {}
    changes: Dict[str, List[Any]] = {}
    for key, value in given.items():
        if key not in rec:  # a setting the run did not record (none, or an older run's)
            out[key] = DEFAULTS.get(key) if value is None else value
            if key in CHANGEABLE and value is not None:
                changes[key] = [None, value]
            continue
        old = rec[key]
        if value is None or _plain(value) == _plain(old):
            out[key] = old
        elif key in CHANGEABLE:
            out[key], changes[key] = value, [old, value]
        else:
            raise ValueError(f"{flag(key)} {_show(value)}: the resumed run {run_dir} was started with "
                             f"{flag(key)} {_show(old)} (its config.yaml); resume without {flag(key)}, "
                             "or start a new run")
    if isinstance(out.get("settings"), list):
        out["settings"] = tuple(out["settings"])
    return out, changes


def _show(value: Any) -> str:
    return ",".join(value) if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value) \
        else str(value)


def resumed_hyperparams(run_dir: Path, recorded: Dict[str, Any], method: str, path: Optional[Path],
                        overrides: Dict[str, Any]) -> Tuple[Dict[str, Any], Dict[str, List[Any]]]:
    """A resumed run's hyperparameters: those its ``config.yaml`` records, with only
    :data:`RESUMABLE_HYPERPARAMS` changed by ``overrides`` (``--params``).

    :param run_dir: the resumed run
    :param recorded: its ``config.yaml`` content
    :param method: its method
    :param path: a ``--hyperparams`` file (refused: the run keeps its own)
    :param overrides: ``--params``
    :return: ``(hyperparameters, changes)``
    """
    hp = recorded.get("hyperparams")
    if not isinstance(hp, dict):
        raise ValueError(f"--resume {run_dir}: its config.yaml records no hyperparams")
    resumable = RESUMABLE_HYPERPARAMS[method]
    if path is not None:
        raise ValueError(f"--hyperparams {path}: a resumed run keeps the hyperparameters its config.yaml "
                         f"records (change {', '.join(resumable)} with --params)")
    fixed = sorted(k for k, v in overrides.items() if k not in resumable and _plain(v) != _plain(hp.get(k)))
    if fixed:
        raise ValueError(f"--params {fixed}: a resumed run keeps the hyperparameters its config.yaml records "
                         f"({', '.join(f'{k}={hp.get(k)!r}' for k in fixed)}); only "
                         f"{', '.join(resumable)} may change")
    check_hyperparams({**hp, **overrides}, method, [str(Path(run_dir) / "config.yaml")]
                      + (["--params"] if overrides else []))
    changes = {f"hyperparams.{k}": [hp.get(k), v] for k, v in overrides.items()
               if k in resumable and _plain(v) != _plain(hp.get(k))}
    return {**hp, **overrides}, changes


def resumed_mun_overrides(recorded: Dict[str, Any], preset: MUNConfig, fixed_fields: Sequence[str]) -> Dict[str, Any]:
    """The ``--mun`` overrides a resumed run was started with: the fields its recorded scenario
    sets to other values than the preset (``fixed_fields`` left out).

    :param recorded: the ``config.yaml`` content
    :param preset: the preset's scenario (with the run's reward mode and RB model)
    :param fixed_fields: fields no override sets
    """
    mun = recorded.get("mun")
    if not isinstance(mun, dict):
        return {}
    try:
        rec = MUNConfig.from_dict(mun).to_dict()
    except ValueError:
        return {}
    now = json.loads(json.dumps(preset.to_dict()))
    return {k: v for k, v in rec.items() if k not in fixed_fields and now.get(k) != json.loads(json.dumps(v))}


def change_lines(changes: Dict[str, List[Any]]) -> List[str]:
    """``total_timesteps 8000 -> 20000`` for each change."""
    return [f"{k} {old} -> {new}" for k, (old, new) in changes.items()]


def append_history(run_dir: Path, entry: Dict[str, Any]) -> None:
    """Append one entry to ``config.yaml``'s ``history`` (atomically; the rest is kept as it is).

    :param run_dir: the run folder
    :param entry: what happened (``resumed`` at a timestep or round, ``changes``)
    """
    path = Path(run_dir) / "config.yaml"
    content = read_yaml(path) or {}
    stamp = datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0).isoformat()
    content.setdefault("history", []).append(json.loads(json.dumps({"at": stamp, **entry})))
    atomic_write_text(path, yaml.safe_dump(content, sort_keys=False))
