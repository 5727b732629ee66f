#!/usr/bin/env python
"""Evaluate MA-CDQL models against the placement baselines (the installed command is
``sb3-mun-evaluate``).

    python evaluate.py                                   # the shipped models in models/
    python evaluate.py --model runs/setting1_hm_0/best_model.zip
    python evaluate.py --model A.zip --model B.zip --setting setting1 --pool test --n-uds 25

See ``python evaluate.py --help`` and :mod:`sb3_mun.cli.evaluate`.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import List, Optional

from sb3_mun.cli.evaluate import build_parser  # noqa: F401 - tests use it
from sb3_mun.cli.evaluate import main as _main

#: the repository: its models/ are the shipped models, whatever the working directory
ROOT = Path(__file__).resolve().parent


def main(argv: Optional[List[str]] = None) -> int:
    """``sb3_mun.cli.evaluate.main`` under this file's name, with the repository's models/."""
    return _main(argv, prog="evaluate.py", models_root=ROOT / "models")


if __name__ == "__main__":
    sys.exit(main())
