"""Command-line programs: ``sb3-mun-train`` (:mod:`sb3_mun.cli.train`) and ``sb3-mun-evaluate``
(:mod:`sb3_mun.cli.evaluate`); the repository's ``train.py`` and ``evaluate.py`` call them."""

from __future__ import annotations

import argparse
import os
from typing import Any, Dict, List, Optional

import yaml

from sb3_mun.common.files import read_yaml


def csv_list(text: str) -> List[str]:
    """``"a, b,,c"`` -> ``["a", "b", "c"]`` (comma-separated option values)."""
    return [s.strip() for s in text.split(",") if s.strip()]


def threads_per_worker(n_workers: int) -> int:
    """torch threads of each of ``n_workers`` processes sharing this machine's cores."""
    return max(1, (os.cpu_count() or 1) // n_workers)


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """argparse's default-showing help, each default said once.

    A help text that already says its default (``"default: hyperparams n_timesteps"``) is
    left as written; ``(default: ...)`` is appended to the others, except where the default is
    ``None`` (the help says what happens then) or a switch's ``False``.
    """

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" in text or action.default is None or action.default is False:
            return text
        return super()._get_help_string(action)


def parse_params(items: Optional[List[str]], flag: str = "--params") -> Dict[str, Any]:
    """``KEY=VALUE`` pairs (values parsed as YAML scalars), or YAML files of such a mapping
    (``best_mun.yml`` of a study), in order -> dict."""
    from pathlib import Path

    out: Dict[str, Any] = {}
    for item in items or []:
        if "=" not in item and item.endswith((".yml", ".yaml")):
            path = Path(item)
            if not path.is_file():
                raise ValueError(f"{flag} {item!r}: no such YAML file")
            content = read_yaml(path, flag)
            if content is None:
                content = {}
            if not isinstance(content, dict):
                raise ValueError(f"{flag} {item!r}: the file holds no KEY: VALUE mapping")
            out.update(content)
            continue
        if "=" not in item:
            raise ValueError(f"{flag} {item!r}: expected KEY=VALUE or a .yml file")
        key, value = item.split("=", 1)
        if not key.strip():
            raise ValueError(f"{flag} {item!r}: expected KEY=VALUE, the key is empty")
        try:
            out[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
            raise ValueError(f"{flag} {item!r}: the value is not a YAML scalar ({problem})") from None
    return out
