"""Atomic file writes: a killed process leaves either the old file or the new one."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import shutil
import tempfile
import zipfile
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence, Union

PathLike = Union[str, "os.PathLike[str]"]


def _umask() -> int:
    """This process's file-mode creation mask."""
    umask = os.umask(0)
    os.umask(umask)
    return umask


@contextlib.contextmanager
def atomic_path(path: PathLike, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    The temporary file is in the same directory, so the final ``os.replace`` is atomic.
    On an exception the temporary file is removed and ``path`` is left untouched.

    :param path: the destination
    :param suffix: suffix of the temporary file (some writers, e.g. SB3's ``save``, append
        ``.zip`` to a path without it)
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{suffix}", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp's 0600 would make results private
    try:
        yield tmp_path
        with open(tmp_path, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def folder_bytes(folder: PathLike) -> bytes:
    """A folder's files as one zip archive in memory (paths relative to the folder), e.g. a run
    folder sent from a worker machine to the driver (:func:`atomic_write_folder` writes it).

    :param folder: an existing folder
    :raises FileNotFoundError: ``folder`` is not a folder
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: not a folder")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as archive:
        for path in sorted(folder.rglob("*")):
            if path.is_file():
                archive.write(path, path.relative_to(folder).as_posix())
    return buf.getvalue()


def atomic_write_folder(path: PathLike, data: bytes) -> None:
    """Write the folder of a :func:`folder_bytes` archive to ``path``, replacing what is there.

    The archive is unpacked into a temporary folder beside ``path``, which is then renamed onto
    it: a killed process leaves the old folder or the new one, never a partial one (an old
    folder in the way is first renamed aside, then removed; one left aside by a kill between
    the two renames is ``.<name>.old*`` beside it).

    :param path: the destination folder
    :param data: a zip archive (:func:`folder_bytes`)
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            archive.extractall(tmp)
        os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp's 0700 would make the folder private
        old = None
        if path.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".old", dir=path.parent))
            os.replace(path, old / path.name)
        os.replace(tmp, path)
        if old is not None:
            shutil.rmtree(old)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)


def read_jsonl(path: PathLike) -> list:
    """The JSON objects of a JSON-lines file (``evaluations.jsonl``), in order; a torn line (a
    run killed while appending) and blank lines are skipped.

    :param path: the file (a missing file reads as no lines)
    """
    path = Path(path)
    if not path.is_file():
        return []
    rows = []
    for line in path.read_text().splitlines():
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return rows


def atomic_write_bytes(path: PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically.

    :param path: the destination
    :param data: the content
    """
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically.

    :param path: the destination
    :param text: the content
    """
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_csv(path: PathLike, rows: Sequence[Mapping[str, Any]]) -> None:
    """Write ``rows`` as a CSV file with a header (the first row's keys) to ``path`` atomically.

    :param path: the destination
    :param rows: at least one row; every row has the first row's keys
    """
    if not rows:
        raise ValueError(f"rows for {path}: need at least one row")
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(path, buf.getvalue())


def atomic_write_with(path: PathLike, writer: Callable[[Path], None], suffix: str = "") -> None:
    """Let ``writer`` write a temporary file, then move it onto ``path`` atomically.

    :param path: the destination
    :param writer: called with the temporary path
    :param suffix: suffix the temporary file needs (e.g. ``".zip"``)
    """
    with atomic_path(path, suffix=suffix) as tmp:
        writer(tmp)


def numbered_paths(base: PathLike) -> Iterator[Path]:
    """``base``, then ``base_1``, ``base_2``, ... (SB3's numbering of run folders).

    :param base: the first path
    """
    base = Path(base)
    yield base
    k = 1
    while True:
        yield base.with_name(f"{base.name}_{k}")
        k += 1


def next_free_path(base: PathLike, in_use: Callable[[Path], bool]) -> Path:
    """The first of :func:`numbered_paths` that is not ``in_use``.

    :param base: the preferred path
    :param in_use: whether a candidate is taken (e.g. a run folder that holds ``config.yaml``)
    """
    return next(p for p in numbered_paths(base) if not in_use(p))


def claim_free_dir(base: PathLike) -> Path:
    """Create and return the first of :func:`numbered_paths` that does not exist.

    Each candidate is created with ``mkdir(exist_ok=False)``, so two processes never get the
    same folder.

    :param base: the preferred folder
    """
    for path in numbered_paths(base):
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            path.mkdir()
        except FileExistsError:
            continue
        return path
    raise AssertionError("unreachable")  # numbered_paths never ends


def portable_path(path: PathLike, bases: Sequence[PathLike] = ()) -> str:
    """``path`` as a results file records it: relative to the first of ``bases`` (default:
    the working directory) that holds it, with ``/`` separators, so a committed result names no
    folder of the machine that made it; a path outside every base stays absolute.

    :param path: a file or folder
    :param bases: folders to express it in, first match wins
    """
    resolved = Path(path).resolve()
    for base in list(bases) or [Path.cwd()]:
        base = Path(base).resolve()
        if resolved == base or resolved.is_relative_to(base):
            return resolved.relative_to(base).as_posix() or "."
    return resolved.as_posix()


#: the name pattern of :func:`atomic_path`'s temporary files
TEMP_PATTERN = ".*.tmp*"


def remove_stale_temp_files(folder: PathLike) -> list:
    """Remove the temporary files that killed writes (:func:`atomic_path`) left in ``folder``
    and its subfolders; for a folder one process writes into (a run folder, an evaluation's
    output folder) at its start.

    :param folder: the folder (a missing one has none)
    :return: the removed files
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    removed = []
    for path in folder.rglob(TEMP_PATTERN):
        if path.is_file() and ".tmp" in path.name:
            path.unlink(missing_ok=True)
            removed.append(path)
    return removed


def ensure_writable_dir(path: PathLike, what: str = "output folder") -> None:
    """Check that ``path`` can be a folder this process writes into, before any work: no file
    in its way (itself or a parent), and the folder (or its nearest existing parent)
    writable. Nothing is created.

    :param path: the folder
    :param what: what it is, for the message (``"--run-dir"``, ``"--out"``)
    :raises ValueError: naming ``what``, the path and the reason
    """
    path = Path(path)
    for p in [path, *path.parents]:
        if p.exists():
            if not p.is_dir():
                raise ValueError(f"{what} {path}: {p} is a file, not a folder")
            if not os.access(p, os.W_OK | os.X_OK):
                raise ValueError(f"{what} {path}: {p} is not writable")
            return


def read_yaml(path: PathLike, what: str = "") -> Any:
    """The content of a YAML file; a file that is not YAML is one ``ValueError`` naming the
    file, the line and the column of the fault.

    :param path: the file
    :param what: what the file is for the message (``"--hyperparams"``), prefixed to it
    """
    import yaml

    path = Path(path)
    prefix = f"{what} " if what else ""
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{path}, line {mark.line + 1}, column {mark.column + 1}" if mark is not None else str(path)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ValueError(f"{prefix}{where}: not valid YAML ({problem})") from None
    except UnicodeDecodeError:
        raise ValueError(f"{prefix}{path}: not a text file") from None
    except IsADirectoryError:
        raise ValueError(f"{prefix}{path}: a folder, not a YAML file") from None
