#!/usr/bin/env python
"""Regenerate the tables of README.md and docs/*.md from the data files under results/.

    python scripts/make_docs.py            # rewrite every generated block
    python scripts/make_docs.py --check    # write nothing; exit 1 if a file would change
    python scripts/make_docs.py --list     # the registered tables and their sources

The renderers and the registry are :mod:`sb3_mun.evaluation.tables`; a new table is one
function registered there with ``@register(name, *sources)`` and a
``<!-- table:name -->`` / ``<!-- /table:name -->`` pair where it belongs.
"""

from __future__ import annotations

import sys
from pathlib import Path

from sb3_mun.evaluation.tables import main

if __name__ == "__main__":
    sys.exit(main(root=Path(__file__).resolve().parent.parent))
