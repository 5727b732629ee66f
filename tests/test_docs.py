"""The README and docs/: generated tables equal their data, links resolve, no development
history (in the Python sources either), and the README's code runs."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from sb3_mun.evaluation import tables

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOCS = tables.doc_files(ROOT)


def test_generated_tables_match_the_committed_data():
    stale = tables.stale_files(ROOT)
    assert not stale, (f"{sorted(str(p.relative_to(ROOT)) for p in stale)} differ from what "
                       "scripts/make_docs.py writes from the data files: run python scripts/make_docs.py")
    assert tables.main(["--check", "--root", str(ROOT)]) == 0


def test_the_script_checks_this_checkout():
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "make_docs.py"), "--check"], cwd=ROOT.parent,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and "docs up to date" in proc.stdout, proc.stdout + proc.stderr


def test_the_renderers_load_no_torch_or_matplotlib():
    code = ("import sys\nimport sb3_mun.evaluation.tables\n"
            "print([m for m in ('torch', 'matplotlib', 'stable_baselines3') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300)
    assert out.stdout.strip() == "[]"


def test_every_registered_table_appears_in_the_docs():
    text = "".join(p.read_text() for p in DOCS)
    unused = [name for name in tables.TABLES if f"<!-- table:{name} -->" not in text]
    assert not unused, f"registered tables no document shows: {unused}"


def test_readme_is_short():
    n = len(README.read_text().splitlines())
    assert n <= 300, f"README.md has {n} lines; results and details belong in docs/"


# patterns of a development diary, not of documentation ("session" or "issue" alone are fine
# words); \s+ between the words, so a phrase broken over two lines is found too
HISTORY = [r"\bsession[ -]?\d", r"(?<![\w&/])#\d+\b", r"\bissue\s+\d", r"\b(?:the|this|that|an)\s+issue\b",
           r"\b(?:this|last|previous|earlier|next)\s+session\b", r"\bbefore\s+the\s+fix\b",
           r"\bround\s+of\s+work\b", r"\bpredates?\s+a\s+fix\b"]
#: the Python files whose comments, docstrings and tests are read the same way
SOURCES = sorted([*ROOT.glob("*.py"), *ROOT.glob("sb3_mun/**/*.py"), *ROOT.glob("scripts/*.py"),
                  *ROOT.glob("bench/*.py"), *ROOT.glob("tests/*.py")])


@pytest.mark.parametrize("path", DOCS + SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_development_history(path):
    text = path.read_text()
    for pattern in HISTORY:
        m = re.search(pattern, text, re.IGNORECASE)
        assert m is None, (f"{path.relative_to(ROOT)}:{text.count(chr(10), 0, m.start()) + 1}: "
                           f"{m.group(0)!r} reads as development history; it belongs in CHANGELOG.md")


def test_the_history_check_reads_the_sources():
    names = {p.relative_to(ROOT).as_posix() for p in SOURCES}
    assert {"sb3_mun/config.py", "sb3_mun/evaluation/tables/fill.py", "scripts/make_docs.py",
            "tests/test_docs.py", "evaluate.py"} <= names
    assert any(n.startswith("bench/") for n in names)
    assert re.search(HISTORY[3], "as listed in the\n" "issue", re.IGNORECASE)  # across a line break


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _anchors(path: Path) -> set:
    return {_slug(m.group(1)) for m in re.finditer(r"^#+ (.+)$", path.read_text(), re.MULTILINE)}


LINK = re.compile(r"\]\(([^)\s]+)\)")


@pytest.mark.parametrize("path", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_local_links_and_anchors_resolve(path):
    for target in LINK.findall(path.read_text()):
        if re.match(r"[a-z]+://", target):
            continue
        file, _, anchor = target.partition("#")
        dest = (path.parent / file).resolve() if file else path
        assert dest.exists(), f"{path.relative_to(ROOT)} links to {target}, which does not exist"
        if anchor and dest.suffix == ".md":
            assert anchor in _anchors(dest), f"{path.relative_to(ROOT)} links to {target}: no such heading"


def test_every_figure_appears_once():
    seen = {}
    for path in DOCS:
        for m in re.finditer(r"!\[[^\]]*\]\(([^)\s]+\.png)\)", path.read_text()):
            fig = (path.parent / m.group(1)).resolve()
            seen.setdefault(fig, []).append(path.name)
    assert seen, "no figure is shown"
    twice = {str(f.relative_to(ROOT)): where for f, where in seen.items() if len(where) > 1}
    assert not twice, f"figures shown more than once: {twice}"


def test_readme_python_example_runs(tmp_path):
    code = "\n".join(re.findall(r"```python\n(.*?)```", README.read_text(), re.DOTALL))
    assert "mun_v0.parallel_env" in code and "ResNetExtractor" in code
    script = tmp_path / "example.py"
    script.write_text("import torch\ntorch.set_num_threads(1)\n" + code)
    # from the repository's root, as the README's commands (models/ is there)
    proc = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]


# ----------------------------------------------------------------------------- the registry and filling
def _mini_repo(tmp_path: Path, readme: str) -> Path:
    (tmp_path / "results").mkdir()
    shutil.copy(ROOT / "results" / "table2.json", tmp_path / "results" / "table2.json")
    (tmp_path / "README.md").write_text(readme)
    return tmp_path


def test_rewrite_then_check(tmp_path, capsys):
    root = _mini_repo(tmp_path, "# x\n\n<!-- table:table2 -->\nstale\n<!-- /table:table2 -->\n")
    assert tables.main(["--check", "--root", str(root)]) == 1
    assert "stale" in (root / "README.md").read_text()  # --check writes nothing
    assert tables.main(["--root", str(root)]) == 0
    text = (root / "README.md").read_text()
    assert "stale" not in text and "| K-means |" in text and "`results/table2.json`" in text
    assert tables.main(["--check", "--root", str(root)]) == 0


@pytest.mark.parametrize("text, match", [
    ("<!-- table:no_such_table -->\n<!-- /table:no_such_table -->\n", "unknown table 'no_such_table'"),
    ("<!-- table:table2 -->\nnever closed\n", "no closing"),
])
def test_bad_markers_fail_with_the_line(tmp_path, text, match):
    with pytest.raises(ValueError, match=match):
        tables.render_text("intro\n" + text, tmp_path, "README.md")
    root = _mini_repo(tmp_path, "intro\n" + text)
    assert tables.main(["--check", "--root", str(root)]) == 2


def _benchmark_results() -> dict:
    columns, cells = {}, {"K-means": {}, "general": {}, "best known": {}}
    for family, held_out in (("hotspots", False), ("spiral", True)):
        for k in (2, 3):
            col = f"{family}_{k}"
            columns[col] = {"ud_family": family, "n_uavs": k, "held_out": held_out, "n_uds": 10}
            cells["K-means"][col] = {"mean": 40.0, "ci95": 1.0, "pct_best_known": 80.0}
            cells["general"][col] = {"mean": 45.0, "ci95": 1.0, "pct_best_known": 90.0,
                                     "paired_diff_kmeans": {"mean": 5.0, "ci95": 0.5}}
            cells["best known"][col] = {"mean": 50.0, "ci95": 0.5, "pct_best_known": 100.0}
    rows = [{"name": n, "kind": "baseline" if n != "general" else "model", "cells": c} for n, c in cells.items()]
    return {"columns": columns, "rows": rows}


def test_benchmark_table_is_optional_then_generated(tmp_path):
    table = tables.TABLES["benchmark"]
    assert table.optional
    assert "Not generated yet" in table.markdown(tmp_path)
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "ud_benchmark.json").write_text(json.dumps(_benchmark_results()))
    text = table.markdown(tmp_path)
    assert "**2 UAVs** (10 UDs per family)" in text and "**3 UAVs**" in text
    assert "spiral (held out)" in text and "hotspots (held out)" not in text
    assert "45.00 ± 1.00 (90.0 %); vs K-means +5.00 ± 0.50" in text
    summary = text.split("\n\n")[1]
    assert "2 UAVs, held out" in summary and "90.0 %" in summary


def test_benchmark_schema_errors_name_the_column(tmp_path):
    results = _benchmark_results()
    del results["columns"]["spiral_3"]["n_uavs"]
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "ud_benchmark.json").write_text(json.dumps(results))
    with pytest.raises(ValueError, match="spiral_3.*n_uavs"):
        tables.TABLES["benchmark"].markdown(tmp_path)


def test_register_adds_a_table(tmp_path):
    (tmp_path / "data.csv").write_text("row,mean\na,1.5\n")

    @tables.register("test_only_table", "data.csv")
    def test_only_table(path: Path) -> str:
        return tables.md_table(["row", "mean"], [[r["row"], r["mean"]] for r in tables.read_csv(path)])

    try:
        out = tables.render_text("<!-- table:test_only_table -->\n<!-- /table:test_only_table -->\n",
                                    tmp_path)
        assert "| a | 1.5 |" in out and "`data.csv`" in out
        with pytest.raises(ValueError, match="registered twice"):
            tables.register("test_only_table")(test_only_table)
    finally:
        del tables.TABLES["test_only_table"]


def _resolves(ref: str) -> bool:
    """Whether a dotted ``sb3_mun...`` name is a module or an attribute of one."""
    import importlib

    parts = ref.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for name in parts[i:]:
                obj = getattr(obj, name)
        except AttributeError:
            return False
        return True
    return False


def test_every_package_name_the_docs_and_docstrings_mention_exists():
    """The README, docs/, the hyperparameter files and every module speak of names that exist
    (CHANGELOG.md, which records where names moved, is exempt; so are results schemas,
    ``sb3_mun.<name>/<version>``, which name a file format that stays as it was written)."""
    files = subprocess.run(["git", "ls-files", "*.md", "*.py", "*.yml"], cwd=ROOT, capture_output=True,
                           text=True, check=True).stdout.split()
    missing = {}
    for f in files:
        if f == "CHANGELOG.md":
            continue
        text = (ROOT / f).read_text()
        refs = {m.group(0) for m in re.finditer(r"\bsb3_mun(?:\.[A-Za-z_]\w*)+", text)
                if not re.match(r"/\d", text[m.end():m.end() + 2])}
        for ref in sorted(refs):
            if not _resolves(ref):
                missing.setdefault(ref, f)
    assert not missing, f"names that do not exist: {missing}"
