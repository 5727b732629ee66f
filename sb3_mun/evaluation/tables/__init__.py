"""The generated tables of ``README.md`` and ``docs/*.md``.

A generated table lives between two marker comments in a Markdown file::

    <!-- table:table2 -->
    (written by scripts/make_docs.py: do not edit by hand)
    <!-- /table:table2 -->

Each name is a renderer registered with :func:`register`: a function of the paths of its
sources (data files under ``results/``, or the package's own sources, relative to the
repository root) that returns Markdown::

    @register("my_table", "results/my_results.csv")
    def my_table(path: Path) -> str:
        rows = read_csv(path)
        return md_table(["row", "mean"], [[r["row"], r["mean"]] for r in rows])

:func:`~sb3_mun.evaluation.tables.fill.render_text` fills every block of a text and adds a
line naming the sources under each table; :func:`~sb3_mun.evaluation.tables.fill.stale_files`
lists the files whose blocks differ from their data; ``python scripts/make_docs.py``
(:func:`~sb3_mun.evaluation.tables.fill.main`) rewrites them, ``--check`` only reports them.
A table registered with ``optional=True`` (e.g. ``benchmark``, from
``results/ud_benchmark.json``) writes a "not generated yet" line while one of its sources is
missing, instead of failing.

The renderers, by topic: :mod:`.table2` (Table II), :mod:`.benchmark` (the UD benchmark), :mod:`.scale`
(the scale benchmark), :mod:`.dynamic` (the dynamic benchmark), :mod:`.channels` (the
cross-channel benchmark), :mod:`.cities` (the city benchmark and its radio maps), :mod:`.cluster` (Optuna on PostgreSQL),
:mod:`.seeds` (rows over training seeds), :mod:`.training` (the shipped models, training
cost, the general policy's curves, the study), :mod:`.studies` (generalisation, heatmap
sweeps, reward landscape and alignment), :mod:`.configuration` (``MUNConfig``, presets,
hyperparameters, ``ImitationConfig``, search spaces) and :mod:`.finishing` (the shipped
controller's targets on every benchmark). Importing this package registers them
all; none loads torch or matplotlib.
"""

from sb3_mun.evaluation.tables import (  # noqa: F401
    benchmark,
    channels,
    cities,
    cluster,
    configuration,
    dynamic,
    finishing,
    scale,
    seeds,
    studies,
    table2,
    training,
)
from sb3_mun.evaluation.tables.fill import DOC_GLOBS, doc_files, main, render_text, stale_files
from sb3_mun.evaluation.tables.markdown import md_table, mean_ci, read_csv, read_json
from sb3_mun.evaluation.tables.registry import TABLES, Table, register

__all__ = ["DOC_GLOBS", "TABLES", "Table", "doc_files", "main", "md_table", "mean_ci", "read_csv", "read_json",
           "register", "render_text", "stale_files"]
