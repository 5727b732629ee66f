#!/usr/bin/env python
"""Train MA-CDQL on the paper's settings (the installed command is ``sb3-mun-train``).

    python train.py --setting setting1
    python train.py --setting setting1,setting2 --total-timesteps 2000000
    python train.py --resume runs/setting1_hm_0
    python train.py --setting general --max-minutes 65      # one policy for 2-6 UAVs, any UD

See ``python train.py --help`` and :mod:`sb3_mun.cli.train`.
"""

from __future__ import annotations

import sys
from typing import List, Optional

from sb3_mun.cli.train import build_parser, parse_params  # noqa: F401 - scripts and tests use them
from sb3_mun.cli.train import main as _main


def main(argv: Optional[List[str]] = None) -> int:
    """``sb3_mun.cli.train.main`` under this file's name."""
    return _main(argv, prog="train.py")


if __name__ == "__main__":
    sys.exit(main())
