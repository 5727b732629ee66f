"""Filling the generated blocks of the Markdown files: every block between
``<!-- table:<name> -->`` and ``<!-- /table:<name> -->`` of ``README.md`` and ``docs/*.md``
is rewritten from the data of the registered table ``<name>``; :func:`main` is the command
line of ``scripts/make_docs.py``."""

from __future__ import annotations

import argparse
import difflib
import re
import sys
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from sb3_mun.common.files import atomic_write_text
from sb3_mun.evaluation.tables.registry import TABLES

#: the Markdown files whose marker blocks are generated (relative to the repository root)
DOC_GLOBS = ("README.md", "docs/*.md")
MARKER = re.compile(r"<!-- table:(?P<name>[A-Za-z0-9_-]+) -->\n(?P<body>.*?)<!-- /table:(?P=name) -->",
                    re.DOTALL)
OPEN_MARKER = re.compile(r"<!-- table:(?P<name>[A-Za-z0-9_-]+) -->")


def doc_files(root: Path) -> List[Path]:
    """The Markdown files whose blocks are generated, under ``root`` (:data:`DOC_GLOBS`)."""
    out: List[Path] = []
    for pattern in DOC_GLOBS:
        out += sorted(root.glob(pattern))
    return out


def render_text(text: str, root: Path, where: str = "<text>") -> str:
    """``text`` with every marker block regenerated.

    :param text: Markdown
    :param root: repository root the tables' sources are read from
    :param where: the file's name, for error messages
    """
    closed = {m.start() for m in MARKER.finditer(text)}
    for m in OPEN_MARKER.finditer(text):
        if m.start() not in closed:
            line = text.count("\n", 0, m.start()) + 1
            raise ValueError(f"{where}:{line}: <!-- table:{m.group('name')} --> has no closing "
                             f"<!-- /table:{m.group('name')} --> after it")

    def replace(m: re.Match) -> str:
        name = m.group("name")
        if name not in TABLES:
            line = text.count("\n", 0, m.start()) + 1
            raise ValueError(f"{where}:{line}: unknown table {name!r}; registered tables are {sorted(TABLES)}")
        return f"<!-- table:{name} -->\n{TABLES[name].markdown(root)}\n<!-- /table:{name} -->"

    return MARKER.sub(replace, text)


def stale_files(root: Path) -> Dict[Path, Tuple[str, str]]:
    """Files under ``root`` whose generated blocks differ from their data: path ->
    ``(current, regenerated)``."""
    out = {}
    for path in doc_files(root):
        current = path.read_text()
        new = render_text(current, root, path.relative_to(root).as_posix())
        if new != current:
            out[path] = (current, new)
    return out


def main(argv: Optional[List[str]] = None, root: Optional[Path] = None, prog: str = "make_docs.py") -> int:
    """Rewrite the generated blocks (``--check``: write nothing, exit 1 if a file would change;
    ``--list``: print the registered tables and their sources).

    Exit status: 0 (rewritten, or up to date), 1 (``--check``: a file would change), 2 (an
    unknown or unclosed marker, a missing or malformed data file).

    :param argv: the command line's arguments
    :param root: the default of ``--root``, the repository root (default: the working directory)
    :param prog: the program's name in messages
    """
    p = argparse.ArgumentParser(prog=prog, description="Regenerate the tables of README.md and docs/*.md "
                                "from the data files under results/ and the package's sources.")
    p.add_argument("--check", action="store_true", help="write nothing; exit 1 if a file would change")
    p.add_argument("--list", action="store_true", help="print the registered tables and their sources")
    p.add_argument("--root", type=Path, default=Path.cwd() if root is None else root,
                   help=f"repository root (default: {'the working directory' if root is None else root})")
    args = p.parse_args(argv)
    if args.list:
        for t in TABLES.values():
            print(f"{t.name:28s} {', '.join(t.sources) or '(constants)'}{'  (optional)' if t.optional else ''}")
        return 0
    try:
        stale = stale_files(args.root)
    except (ValueError, OSError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    for path, (old, new) in stale.items():
        name = path.relative_to(args.root)
        if args.check:
            diff = list(difflib.unified_diff(old.splitlines(), new.splitlines(), f"{name} (committed)",
                                             f"{name} (from the data)", n=0, lineterm=""))
            print("\n".join(diff[:40] + ([f"... {len(diff) - 40} more diff lines"] if len(diff) > 40 else [])))
        else:
            atomic_write_text(path, new)
            print(f"rewrote {name}")
    if args.check and stale:
        print(f"\n{len(stale)} file(s) out of date: run python scripts/make_docs.py", file=sys.stderr)
        return 1
    if not stale:
        print("docs up to date")
    return 0
