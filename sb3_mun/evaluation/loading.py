"""Loading saved models with clear errors (no traceback from deep inside torch or zipfile),
with the MUNConfig they were trained with (:func:`load_model`, :func:`load_models`), and the
shipped models of ``models/``."""

from __future__ import annotations

import warnings
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import torch
import yaml

from sb3_mun.common.files import PathLike
from sb3_mun.common.run_folder import latest_checkpoint
from sb3_mun.config import MUNConfig
from sb3_mun.core.observation import observation_shape
from sb3_mun.evaluation.controller import load_refinement
from sb3_mun.dqn.dqn import MUNDQN, intended_dqn_warnings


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
    """Load a saved DQN, checking its observation shape, with the refinement phase of its
    controller (``model.refinement``: the model folder's ``controller.yaml``, else ``None``;
    :mod:`sb3_mun.evaluation.controller`).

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
    with torch.no_grad():  # a shipped zip stores the target network as zeros: it follows the Q-network
        target = list(model.q_net_target.parameters())
        if target and all(not t.any() for t in target):
            model.q_net_target.load_state_dict(model.q_net.state_dict())
    shape = tuple(model.observation_space.shape or ())
    if env is not None:
        expected_shape = tuple(env.observation_space.shape)
    if expected_shape is not None and shape != tuple(expected_shape):
        raise ValueError(f"{path} was trained on observations of shape {shape}, "
                         f"not {tuple(expected_shape)}: another grid size")
    if env is not None:
        model.set_env(env)
    model.refinement = load_refinement(run_folder(path))  # the controller's finishing phase, if any
    return model


@dataclass(frozen=True)
class ShippedModel:
    """A model file as bytes, with its refinement phase, for a worker on another machine (no
    shared filesystem): :meth:`load` gives the model :func:`load_dqn` gives from the file.

    :param name: the file's name
    :param data: the file's bytes
    :param refinement: the model folder's refinement phase (``controller.yaml``), or ``None``
    """

    name: str
    data: bytes
    refinement: Any = None

    @classmethod
    def of(cls, path: PathLike) -> "ShippedModel":
        """The model file at ``path``, read.

        :param path: the model ``.zip``
        """
        path = check_model_file(path)
        return cls(path.name, path.read_bytes(), load_refinement(run_folder(path)))

    def load(self, device: str = "cpu") -> MUNDQN:
        """The model (:func:`load_dqn` of the bytes, written to a temporary folder).

        :param device: torch device
        """
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / self.name
            path.write_bytes(self.data)
            model = load_dqn(path, device=device)
        model.refinement = self.refinement
        return model


@dataclass
class LoadedModel:
    """A model with its training config and where it came from.

    :param name: display name (the run folder's name)
    :param path: the model file
    :param model: the SB3 model
    :param cfg: the MUNConfig it was trained with
    :param run_dir: the run folder (holds ``config.yaml`` and the TensorBoard events)
    :param run_config: the whole ``config.yaml`` (settings, hyperparameters, ...)
    """

    name: str
    path: Path
    model: Any
    cfg: MUNConfig
    run_dir: Path
    run_config: Dict[str, Any] = field(default_factory=dict)


def _resolve_model_file(path: Path) -> Path:
    """A run folder stands for its ``best_model.zip``, else ``final_model.zip``, else (with a
    warning) the latest checkpoint of ``checkpoints/latest.json``."""
    if path.is_dir():
        for name in ("best_model.zip", "final_model.zip"):
            if (path / name).is_file():
                return path / name
        entry = latest_checkpoint(path)
        if entry is not None and Path(entry["model"]).is_file():
            warnings.warn(f"{path} has no best_model.zip or final_model.zip: evaluating its latest "
                          f"checkpoint {entry['model']} ({entry.get('timesteps')} timesteps)", stacklevel=3)
            return Path(entry["model"])
        raise ValueError(f"{path} is a folder without best_model.zip, final_model.zip or a checkpoint "
                         "(checkpoints/latest.json)")
    return path


def copy_q_network(model: MUNDQN, source: PathLike, device: str = "cpu") -> Path:
    """Start ``model`` from a saved model's weights (a fine-tuning): its Q-network and target
    network take those of ``source``, which must have the same observation shape and network.

    :param model: a new DQN (:func:`~sb3_mun.dqn.dqn.build_dqn`)
    :param source: a model ``.zip``, or a model folder (its ``best_model.zip``, else ``final_model.zip``)
    :param device: torch device to load it on
    :return: the model file read
    :raises ValueError: another observation shape or network
    """
    path = _resolve_model_file(Path(source))
    other = load_dqn(path, device=device, expected_shape=tuple(model.observation_space.shape or ()))
    mine, theirs = model.q_net.state_dict(), other.q_net.state_dict()
    differ = sorted(k for k in set(mine) | set(theirs)
                    if k not in mine or k not in theirs or mine[k].shape != theirs[k].shape)
    if differ:
        raise ValueError(f"init model {path}: its network differs from this run's (arch/extractor) in "
                         f"{differ[:3]}{' ...' if len(differ) > 3 else ''}")
    model.q_net.load_state_dict(theirs)
    model.q_net_target.load_state_dict(theirs)
    return path


def run_folder(model_path: PathLike) -> Path:
    """The run folder of a model file: its folder, or the parent of ``checkpoints/``.

    :param model_path: a model ``.zip``
    """
    parent = Path(model_path).resolve().parent
    return parent.parent if parent.name == "checkpoints" else parent


def _read_run_config(model_path: Path) -> Tuple[MUNConfig, Dict[str, Any], Path]:
    run_dir = run_folder(model_path)
    candidates = [model_path.parent / "config.yaml", run_dir / "config.yaml"]
    cfg_path = next((p for p in candidates if p.is_file()), None)
    if cfg_path is None:
        raise ValueError(f"{model_path}: no config.yaml beside it or in its run folder {run_dir} "
                         "(the MUNConfig it was trained with)")
    try:
        content = yaml.safe_load(cfg_path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"{cfg_path} is not valid YAML: {exc}") from None
    if not isinstance(content, dict) or not isinstance(content.get("mun"), dict):
        raise ValueError(f"{cfg_path} has no 'mun' mapping (the MUNConfig of the run)")
    cfg = MUNConfig.from_dict(content["mun"])
    return cfg, content, run_dir


def load_model(path: PathLike, cfg: Optional[MUNConfig] = None,
               device: str = "cpu") -> Tuple[Any, MUNConfig]:
    """Load a saved model and the MUNConfig it was trained with.

    The config is the ``mun`` entry of the run's ``config.yaml``, beside the model or in the
    run folder above ``checkpoints/``. A run folder stands for its ``best_model.zip``
    (else ``final_model.zip``).

    :param path: the model ``.zip`` (``final_model.zip``, ``best_model.zip``,
        ``checkpoints/model_<t>.zip``) or its run folder
    :param cfg: the scenario it will be evaluated on (default: the presets' grid,
        ``MUNConfig()``); only its grid shape is checked, and not for a model over the window
        of its UAV (``observation="local"``), which flies every grid
    :param device: torch device
    :return: ``(model, training MUNConfig)``
    :raises FileNotFoundError: ``path`` does not exist
    :raises ValueError: not a model of this package, no readable ``config.yaml``, or trained on
        another grid shape than ``cfg``'s (or than its own config says)
    """
    return _load(path, cfg, device)[:2]


def _load(path: PathLike, cfg: Optional[MUNConfig], device: str):
    path = check_model_file(_resolve_model_file(Path(path)))  # a missing path: FileNotFoundError
    train_cfg, content, run_dir = _read_run_config(path)
    target = cfg if cfg is not None else MUNConfig()
    if train_cfg.grid_m != target.grid_m and train_cfg.observation != "local":
        raise ValueError(f"{path} was trained on a {train_cfg.grid_m}x{train_cfg.grid_m} grid "
                         f"(grid_cells={train_cfg.grid_cells}), not the {target.grid_m}x{target.grid_m} "
                         f"grid evaluated here (grid_cells={target.grid_cells})")
    # the saved observation space must agree with the config (catches a wrong config.yaml)
    model = load_dqn(path, device=device, expected_shape=observation_shape(train_cfg))
    return model, train_cfg, content, run_dir, path


def load_models(paths: Sequence[PathLike], cfg: Optional[MUNConfig] = None,
                device: str = "cpu") -> List[LoadedModel]:
    """Load several models, named by their run folders (made unique when two share one).

    :param paths: model files or run folders
    :param cfg: the scenario they will be evaluated on (grid check)
    :param device: torch device
    """
    out: List[LoadedModel] = []
    for p in paths:
        model, train_cfg, content, run_dir, file = _load(p, cfg, device)
        out.append(LoadedModel(run_dir.name, file, model, train_cfg, run_dir, content))
    names = [m.name for m in out]
    for m in out:
        if names.count(m.name) > 1:
            rel = m.path.relative_to(m.run_dir) if m.path.is_relative_to(m.run_dir) else m.path.name
            m.name = f"{m.name}/{Path(rel).with_suffix('')}"
    seen: Dict[str, int] = {}
    for m in out:  # still equal (the same file twice): number them
        seen[m.name] = seen.get(m.name, 0) + 1
        if seen[m.name] > 1:
            m.name = f"{m.name}#{seen[m.name]}"
    return out


def shipped_models(root: PathLike) -> List[Path]:
    """The shipped models: ``<root>/*/best_model.zip``, else ``final_model.zip``, by folder name.

    :param root: the ``models/`` folder
    """
    root = Path(root)
    if not root.is_dir():
        return []
    out = []
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        for name in ("best_model.zip", "final_model.zip"):
            if (d / name).is_file():
                out.append(d / name)
                break
    return out
