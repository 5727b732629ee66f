"""Copy a run's best model into ``models/<name>/`` with the config it was trained with and a
small file of expected episodes that ``tests/test_shipped_models.py`` reproduces. The shipped zip
leaves out Adam's moment estimates (half the file; see :func:`slim_copy`).

``models/<name>/`` gets ``best_model.zip`` (the run's ``--model-file``, by default its
``best_model.zip``; ``expected_episodes.json`` names the source), ``config.yaml``, ``evaluations.jsonl`` (the
training-time evaluations) and ``expected_episodes.json``: the model's and K-means' final served users
on the first ``--n-uds`` test UDs of each setting the model was trained on (deterministic, so
the test compares exactly); with ``--controller FILE`` also ``controller.yaml``, the refinement
phase the model flies after its network's moves (:mod:`sb3_mun.evaluation.controller`; a
shipped folder keeps the one it has).

Run: ``python scripts/ship_model.py runs/setting1_hm_0 setting1_hm`` (``python
scripts/ship_model.py models/<name> <name>`` only rewrites ``expected_episodes.json``)
"""

from __future__ import annotations

import argparse
import json
import shutil
import zipfile
from pathlib import Path

import numpy as np

from sb3_mun.common.files import atomic_write_text, atomic_write_with
from sb3_mun.evaluation.controller import CONTROLLER_FILE, Refinement
from sb3_mun.evaluation.loading import load_dqn
from sb3_mun.evaluation.shipped import expected_episodes

ROOT = Path(__file__).resolve().parent.parent


def slim_copy(src: Path, dst: Path, half: bool = False) -> None:
    """Save the model at ``src`` to ``dst`` without Adam's moment estimates and with the
    target network's weights as zeros.

    Adam's moments are half of an SB3 zip and only matter to continue training (which then
    restarts them); the target network is not used to act, zeros compress to almost nothing,
    and :func:`sb3_mun.evaluation.loading.load_dqn` copies the Q-network into a zero target
    network on load. With ``half``, the Q-network's weights are stored in float16 (it runs in
    float32 after loading): the shipped model is then the rounded one, and every number
    reported for it comes from the shipped file.
    """
    import torch

    model = load_dqn(src, device="cpu")
    model.policy.optimizer.state.clear()
    with torch.no_grad():
        for t in list(model.q_net_target.parameters()) + list(model.q_net_target.buffers()):
            t.zero_()
    if half:
        model.policy.half()

    def write(path: Path) -> None:  # SB3 stores its zip members uncompressed: deflate them
        raw = path.with_name(path.stem + "_raw.zip")
        model.save(raw)
        with zipfile.ZipFile(raw) as zin, zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zout:
            for item in zin.infolist():
                zout.writestr(item.filename, zin.read(item.filename))
        raw.unlink()

    atomic_write_with(dst, write, suffix=".zip")


def load_refinement_file(path: Path) -> Refinement:
    """The refinement of a ``controller.yaml`` file (its errors name the file)."""
    import yaml

    if not path.is_file():
        raise ValueError("no such file")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"not valid YAML: {exc}") from None
    return Refinement.from_dict(data, source=str(path))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path, help="run folder with best_model.zip and config.yaml")
    parser.add_argument("name", help="folder name under models/")
    parser.add_argument("--model-file", default="best_model.zip")
    parser.add_argument("--n-uds", type=int, default=8)
    parser.add_argument("--half", action="store_true", help="store the Q-network's weights in float16")
    parser.add_argument("--controller", type=Path, default=None,
                        help="a controller.yaml to ship beside the model (its refinement phase)")
    args = parser.parse_args()
    if args.controller is not None:
        try:
            load_refinement_file(args.controller)
        except (OSError, ValueError) as exc:
            parser.error(f"--controller {args.controller}: {exc}")
    dest = ROOT / "models" / args.name
    dest.mkdir(parents=True, exist_ok=True)
    if args.run.resolve() != dest.resolve():  # else: only refresh expected_episodes.json of a shipped model
        slim_copy(args.run / args.model_file, dest / "best_model.zip", half=args.half)
        shutil.copyfile(args.run / "config.yaml", dest / "config.yaml")
        if (args.run / "evaluations.jsonl").exists():
            shutil.copyfile(args.run / "evaluations.jsonl", dest / "evaluations.jsonl")
    if args.controller is not None and args.controller.resolve() != (dest / CONTROLLER_FILE).resolve():
        shutil.copyfile(args.controller, dest / CONTROLLER_FILE)
    expected = expected_episodes(dest / "best_model.zip", args.n_uds)
    previous = dest / "expected_episodes.json"
    if args.run.resolve() != dest.resolve():  # which file of which run was shipped
        expected["source"] = f"{args.run.name}/{args.model_file}"
    elif previous.is_file():  # a refresh keeps the recorded source
        source = json.loads(previous.read_text()).get("source")
        if source is not None:
            expected["source"] = source
    atomic_write_text(dest / "expected_episodes.json", json.dumps(expected, indent=1))
    for s, r in expected["settings"].items():
        print(f"{args.name} {s}: model {np.mean(r['model_final_served']):.2f}, + sym "
              f"{np.mean(r['sym_final_served']):.2f} vs K-means {np.mean(r['kmeans_served']):.2f} "
              f"on {args.n_uds} test UDs")
    print(f"wrote {dest} ({(dest / 'best_model.zip').stat().st_size / 1e6:.1f} MB model)")


if __name__ == "__main__":
    main()
