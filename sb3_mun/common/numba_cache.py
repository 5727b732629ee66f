"""Guard numba's on-disk cache against changes in other modules.

numba's cache notices changes of the file that defines a function, not of the compiled
functions it calls from other files (a documented limitation). Kernels that inline kernels of
another module call :func:`flush_if_dependencies_changed` at import: a stamp of the
dependencies' source beside the cache decides whether the cached machine code is dropped.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from types import ModuleType
from typing import Sequence


def flush_if_dependencies_changed(kernels: Sequence, dependencies: Sequence[ModuleType], name: str) -> None:
    """Drop the cached compilations of ``kernels`` if a dependency's source changed.

    :param kernels: numba dispatchers compiled with ``cache=True``
    :param dependencies: modules whose compiled functions the kernels call
    :param name: stamp file name (one per guarded module)
    """
    try:
        digest = hashlib.sha256()
        for module in dependencies:
            digest.update(Path(module.__file__).read_bytes())
        stamp = digest.hexdigest()
        stamp_file = Path(kernels[0]._cache._cache_path) / f"{name}.deps-stamp"
        if stamp_file.is_file() and stamp_file.read_text() == stamp:
            return
        for kernel in kernels:
            kernel._cache.flush()
        stamp_file.parent.mkdir(parents=True, exist_ok=True)
        stamp_file.write_text(stamp)
    except Exception:  # noqa: BLE001 - a cache guard must never break an import
        pass
