"""Hyperparameter files, rl-baselines3-zoo style: one YAML per training method in the package's
``sb3_mun/hyperparams/`` (``dqn.yml``, ``teacher.yml``), each with a ``default`` entry and one
entry per preset that overrides it.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any, Dict, Optional, Sequence

from sb3_mun.common.files import read_yaml
from sb3_mun.common.hp_schema import check_hyperparams

#: the training methods and their default hyperparameter files (package data)
HYPERPARAMS = {method: resources.files("sb3_mun") / "hyperparams" / f"{method}.yml" for method in ("dqn", "teacher")}
#: the DQN method's file, ``sb3_mun/hyperparams/dqn.yml``
DEFAULT_HYPERPARAMS = HYPERPARAMS["dqn"]


def load_hyperparams(settings: Sequence[str], path: Optional[Path] = None,
                     overrides: Optional[Dict[str, Any]] = None, method: str = "dqn") -> Dict[str, Any]:
    """Hyperparameters for a run: ``default``, then each setting's entry, then ``overrides``.

    :param settings: preset names of the run
    :param path: the YAML file (default: the method's, :data:`HYPERPARAMS`)
    :param overrides: key -> value replacing the file's values
    :param method: ``"dqn"`` or ``"teacher"`` (the default file)
    """
    if method not in HYPERPARAMS:
        raise ValueError(f"method={method!r}: expected one of {tuple(HYPERPARAMS)}")
    path = Path(path) if path is not None else Path(str(HYPERPARAMS[method]))
    if not path.is_file():
        raise FileNotFoundError(f"hyperparameter file {path} does not exist")
    data = read_yaml(path, "hyperparameter file") or {}
    if not isinstance(data, dict) or not isinstance(data.get("default"), dict):
        raise ValueError(f"hyperparameter file {path}: needs a 'default' entry of KEY: VALUE pairs")
    hp = dict(data["default"])
    for s in settings:
        entry = data.get(s) or {}
        if not isinstance(entry, dict):
            raise ValueError(f"hyperparameter file {path}: its {s!r} entry holds no KEY: VALUE pairs")
        hp.update(entry)
    known = set(hp)
    for key, value in (overrides or {}).items():
        if key not in known:
            raise ValueError(f"hyperparameter {key!r}={value!r}: unknown key; known keys are {sorted(known)}")
        hp[key] = value
    check_hyperparams(hp, method, [str(path)] + (["--params"] if overrides else []))
    return hp
