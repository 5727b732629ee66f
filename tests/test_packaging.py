"""What a non-editable install needs: the default hyperparameters as package data, every
imported distribution declared and pinned, the console scripts and the thin top-level files.
(.ci/run builds the wheel and runs both commands from a fresh venv.)"""

from __future__ import annotations

import ast
import importlib
import importlib.metadata
import re
import sys
from pathlib import Path

import pytest
import tomllib

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def _name(requirement: str) -> str:
    return re.split(r"[<>=!~;\[ ]", requirement, maxsplit=1)[0].strip().lower().replace("_", "-")


def test_default_hyperparameters_are_package_data():
    import sb3_mun
    from sb3_mun.common.hyperparams import DEFAULT_HYPERPARAMS, HYPERPARAMS, load_hyperparams

    assert Path(str(DEFAULT_HYPERPARAMS)) == Path(sb3_mun.__file__).parent / "hyperparams" / "dqn.yml"
    for method, path in HYPERPARAMS.items():
        assert Path(str(path)) == Path(sb3_mun.__file__).parent / "hyperparams" / f"{method}.yml"
        assert path.is_file()
    assert "hyperparams/*.yml" in PYPROJECT["tool"]["setuptools"]["package-data"]["sb3_mun"]
    assert not (ROOT / "hyperparams").exists()  # one copy: the package's
    assert load_hyperparams(["setting1"])["batch_size"] == 128


def _third_party_imports():
    """Top-level modules imported anywhere in sb3_mun/ (at module level or inside functions)."""
    found = set()
    for path in (ROOT / "sb3_mun").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split(".")[0])
    return sorted(found - set(sys.stdlib_module_names) - {"sb3_mun", "__future__"})


#: modules of the optional extras (imported inside functions of their own modules, never pinned
#: in requirements.txt): module -> (extra, distribution)
EXTRA_MODULES = {"sionna": ("raytracing", "sionna-rt"), "mitsuba": ("raytracing", "mitsuba")}


def test_every_imported_distribution_is_declared_and_pinned():
    """Every distribution sb3_mun imports is a dependency pinned in requirements.txt, or one of
    an optional extra's (``cluster``: Ray, ``raytracing``: Sionna RT, imported lazily only when
    asked for; not needed by the README's commands, so not pinned there)."""
    dists = importlib.metadata.packages_distributions()
    declared = {_name(r) for r in PYPROJECT["project"]["dependencies"]}
    extras = {_name(r) for reqs in PYPROJECT["project"].get("optional-dependencies", {}).values() for r in reqs}
    pinned = {_name(line): line.split("==")[1].strip()
              for line in (ROOT / "requirements.txt").read_text().splitlines()
              if "==" in line and not line.startswith("#")}
    modules = _third_party_imports()
    assert {"scipy", "joblib", "torch", "stable_baselines3"} <= set(modules)
    extra_reqs = PYPROJECT["project"]["optional-dependencies"]
    for module, (extra, dist) in EXTRA_MODULES.items():
        assert dist in {_name(r) for r in extra_reqs[extra]}, f"{module}: not in the {extra!r} extra"
        assert dist not in pinned, f"{dist}: an optional extra, not pinned in requirements.txt"
    for module in (m for m in modules if m not in EXTRA_MODULES):
        names = {_name(d) for d in dists.get(module, [])}
        if not names & declared and (names or {_name(module)}) & extras:
            continue  # an extra's, installed or not
        assert names, f"{module}: imported by sb3_mun but not installed"
        assert names & declared, f"{module} ({names}): not in pyproject's dependencies"
        assert names & set(pinned), f"{module} ({names}): not pinned in requirements.txt"
    for name in ("scipy", "joblib", "ruff"):
        assert name in pinned
    for name in ("scipy", "joblib"):
        installed = importlib.metadata.version(name)
        assert pinned[name] == installed, f"requirements.txt pins {name}=={pinned[name]}, {installed} is installed"


@pytest.mark.parametrize("script,module", [("sb3-mun-train", "sb3_mun.cli.train"),
                                           ("sb3-mun-evaluate", "sb3_mun.cli.evaluate")])
def test_console_scripts_point_at_the_cli_modules(script, module):
    target = PYPROJECT["project"]["scripts"][script]
    assert target == f"{module}:main"
    mod_name, func = target.split(":")
    assert callable(getattr(importlib.import_module(mod_name), func))


def test_top_level_files_are_thin_entry_points():
    for name in ("train.py", "evaluate.py"):
        tree = ast.parse((ROOT / name).read_text())
        functions = [n.name for n in tree.body if isinstance(n, ast.FunctionDef)]
        assert functions == ["main"], (name, functions)
        assert len((ROOT / name).read_text().splitlines()) < 40


def test_ruff_is_configured():
    lint = PYPROJECT["tool"]["ruff"]["lint"]
    assert set(lint["select"]) >= {"E", "F"} and PYPROJECT["tool"]["ruff"]["line-length"] == 120


def test_one_version_in_the_metadata_the_package_and_the_changelog():
    """``sb3_mun.__version__`` is the one version: pyproject.toml takes it as dynamic metadata,
    and the top release of CHANGELOG.md is it."""
    from setuptools.config.pyprojecttoml import read_configuration

    import sb3_mun

    assert "version" not in PYPROJECT["project"] and "version" in PYPROJECT["project"]["dynamic"]
    assert PYPROJECT["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "sb3_mun.__version__"}
    metadata = read_configuration(ROOT / "pyproject.toml", expand=True)["project"]["version"]
    releases = re.findall(r"^## \[(\d+\.\d+\.\d+)\]", (ROOT / "CHANGELOG.md").read_text(), re.MULTILINE)
    assert releases, "CHANGELOG.md names no release"
    assert metadata == sb3_mun.__version__ == releases[0], (metadata, sb3_mun.__version__, releases[0])
