"""The run folder: its name, where a new run goes, and its last checkpoint.

Layout (``runs/<name>/``)::

    config.yaml            the run's scenario, method, hyperparameters and versions
    final_model.zip        model at the end of training (or where it was stopped)
    best_model.zip         best evaluation so far
    evaluations.jsonl      one line per evaluation
    progress.csv           SB3's logged values (continued by a resumed run)
    checkpoints/           what ``--resume`` continues from, and ``latest.json`` naming it
    events.out.tfevents.*  TensorBoard (``tensorboard --logdir runs/``)

A new run whose default folder already holds a run goes to the first free ``<name>_1``,
``<name>_2``, ... (SB3's numbering); a folder named with ``run_dir`` is refused instead.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Dict, Optional, Sequence

from sb3_mun.common.files import next_free_path


def run_name(settings: Sequence[str], reward_mode: str, seed: int, method: Optional[str] = None) -> str:
    """``<settings>[_<method>]_<mode>_<seed>``, e.g. ``setting1-setting2_hm_0`` or
    ``general_teacher_hm_0``.

    :param settings: preset names
    :param reward_mode: ``heatmap`` or ``non_hm``
    :param seed: seed
    :param method: the method, when the name should carry it (runs on the stream)
    """
    mode = "hm" if reward_mode == "heatmap" else "non_hm"
    return "-".join(settings) + (f"_{method}" if method else "") + f"_{mode}_{seed}"


def holds_run(path: Path) -> bool:
    return (path / "config.yaml").exists()


def choose_run_dir(run_dir: Optional[Path], default: Path, resuming: bool = False,
                   overwrite: bool = False) -> Path:
    """The folder of a run.

    A named ``run_dir`` is used as it is; one that holds a run (``config.yaml``) is refused for
    a new run unless ``overwrite``. Without one, a new run takes ``default``, or when that
    holds a run the first free ``default_1``, ``default_2``, ... (``overwrite``: ``default``).

    :param run_dir: the folder asked for (``--run-dir``, or the resumed run's)
    :param default: ``<tensorboard_log>/<run_name>``
    :param resuming: a resumed run (its folder holds the run by design)
    :param overwrite: start afresh in a folder that holds a run
    :raises FileExistsError: a named folder that holds a run, for a new run without ``overwrite``
    """
    if run_dir is not None:
        run_dir = Path(run_dir)
        if not resuming and not overwrite and holds_run(run_dir):
            raise FileExistsError(f"{run_dir} already holds a run: pass --resume {run_dir} to continue it, "
                                  "--overwrite to start again, "
                                  "or another --run-dir (or none: a new numbered folder)")
        return run_dir
    return Path(default) if overwrite else next_free_path(default, holds_run)


#: the checkpoint index of a run folder, ``checkpoints/latest.json``, written last by every method
LATEST_CHECKPOINT = Path("checkpoints") / "latest.json"
#: entries of the index that name a file beside it
CHECKPOINT_FILES = ("model", "replay_buffer", "dataset", "state")


def latest_checkpoint(run_dir: Path) -> Optional[Dict[str, object]]:
    """The last complete checkpoint of a run (``checkpoints/latest.json``), or ``None``: the
    index with its files (:data:`CHECKPOINT_FILES`) as paths.

    :param run_dir: the run folder
    """
    path = Path(run_dir) / LATEST_CHECKPOINT
    if not path.exists():
        return None
    try:
        entry = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a checkpoint index ({exc}); remove it to resume from the "
                         "checkpoint files by hand, or start afresh with --overwrite") from None
    if not isinstance(entry, dict) or not isinstance(entry.get("model"), str):
        raise ValueError(f"{path}: not a checkpoint index (no 'model' entry)")
    for key in CHECKPOINT_FILES:
        if entry.get(key):
            entry[key] = path.parent / entry[key]
    return entry
