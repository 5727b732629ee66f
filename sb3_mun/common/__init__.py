"""Utilities with numpy only, for every layer: atomic file writes and run-folder numbering
(:mod:`~sb3_mun.common.files`), numba's on-disk cache guard
(:mod:`~sb3_mun.common.numba_cache`), the statistics of every table
(:mod:`~sb3_mun.common.statistics`), SIGTERM handled as Ctrl-C
(:mod:`~sb3_mun.common.signals`), work shared out over workers
(:mod:`~sb3_mun.common.scheduling`, and the runner of every engine: :mod:`~sb3_mun.common.runner`) and the allocator setting of long rollouts
(:mod:`~sb3_mun.common.memory`)."""
