"""Loading saved models with clear errors (no traceback from deep inside torch or zipfile)."""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any, Optional, Tuple

from sb3_mun.algorithm import MUNDQN, intended_dqn_warnings
from sb3_mun.io_utils import PathLike


def check_model_file(path: PathLike) -> Path:
    """Raise ``FileNotFoundError`` / ``ValueError`` unless ``path`` looks like an SB3 model zip.

    :param path: the model file
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"model file {path} does not exist")
    if path.is_dir():
        raise ValueError(f"{path} is a folder, not a model file (did you mean {path / 'best_model.zip'}?)")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{path} is not a model of this package (not an SB3 .zip archive)")
    with zipfile.ZipFile(path) as zf:
        names = set(zf.namelist())
    if "data" not in names or "policy.pth" not in names:
        raise ValueError(f"{path} is not a DQN model of this package (archive lacks data/policy.pth)")
    return path


def load_dqn(path: PathLike, env: Any = None, device: str = "cpu",
             expected_shape: Optional[Tuple[int, ...]] = None) -> MUNDQN:
    """Load a saved DQN, checking its observation shape.

    :param path: the model ``.zip``
    :param env: env to attach (its observation shape must match the model's)
    :param device: torch device
    :param expected_shape: observation shape the caller needs, e.g. ``(3, 11, 11)``
    """
    path = check_model_file(path)
    try:
        with intended_dqn_warnings():
            model = MUNDQN.load(path, env=None, device=device)
    except Exception as exc:  # corrupt archive members, foreign pickles, ...
        raise ValueError(f"{path} could not be loaded as a DQN model of this package: "
                         f"{type(exc).__name__}: {exc}") from None
    shape = tuple(model.observation_space.shape or ())
    if env is not None:
        expected_shape = tuple(env.observation_space.shape)
    if expected_shape is not None and shape != tuple(expected_shape):
        raise ValueError(f"{path} was trained on observations of shape {shape}, "
                         f"not {tuple(expected_shape)}: another grid size")
    if env is not None:
        model.set_env(env)
    return model
