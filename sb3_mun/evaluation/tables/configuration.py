"""Configuration tables: ``MUNConfig``'s fields and presets, the default DQN hyperparameters
with their comments, ``ImitationConfig`` and the search spaces of ``--optimize``, each from
its source."""

from __future__ import annotations

import ast
import dataclasses
import re
from pathlib import Path
from typing import Any, Dict, List, Tuple

import yaml

from sb3_mun.config import MUNConfig
from sb3_mun.evaluation.tables.markdown import md_table
from sb3_mun.evaluation.tables.registry import register

def _rst(text: str) -> str:
    return re.sub(r"``(.+?)``", r"`\1`", re.sub(r":(?:func|class|data|mod|meth):`~?([^`]+)`", r"`\1`", text))


def _param_docs(doc: str) -> Dict[str, str]:
    """``:param name: text`` entries of a docstring (continuation lines joined)."""
    out: Dict[str, str] = {}
    for m in re.finditer(r":param (\w+): (.*?)(?=\n\s*:param |\n\s*\n|\Z)", doc or "", re.DOTALL):
        out[m.group(1)] = _rst(" ".join(m.group(2).split()))
    return out


def _fmt_value(v: Any) -> str:
    if isinstance(v, tuple):
        return "(" + ", ".join(_fmt_value(x) for x in v) + ("," if len(v) == 1 else "") + ")"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


@register("mun_config", "sb3_mun/config.py")
def mun_config(path: Path) -> str:
    """Every ``MUNConfig`` field with its default and docstring."""
    docs = _param_docs(MUNConfig.__doc__ or "")
    body = [[f"`{f.name}`", f"`{_fmt_value(f.default)}`", docs.get(f.name, "")]
            for f in dataclasses.fields(MUNConfig)]
    derived = MUNConfig()
    note = (f"Derived: `coverage_radius_m` = {derived.coverage_radius_m:.2f} m, `side_m` = "
            f"{derived.side_m:g} m, `grid_m` = {derived.grid_m}, `n_users` = {derived.n_users}.")
    return f"{md_table(['field', 'default', 'meaning'], body)}\n\n{note}"


@register("presets", "sb3_mun/config.py")
def presets(path: Path) -> str:
    """The presets' fields (``MUNConfig.PRESETS``)."""
    names = list(MUNConfig.PRESETS)
    fields = list(dict.fromkeys(k for p in MUNConfig.PRESETS.values() for k in p))
    body = [[f"`{k}`"] + [f"`{_fmt_value(MUNConfig.PRESETS[n].get(k, getattr(MUNConfig(), k)))}`" for n in names]
            for k in fields]
    body.append(["users `U`"] + [str(MUNConfig.preset(n).n_users) for n in names])
    return f"{md_table(['field'] + names, body)}\n"




#: the default hyperparameter file (package data), relative to the repository root
HYPERPARAMS_FILE = "sb3_mun/hyperparams/dqn.yml"


@register("hyperparams", HYPERPARAMS_FILE)
def hyperparams(path: Path) -> str:
    """The DQN hyperparameters: ``default``, each setting's overrides, and the file's comments."""
    text = path.read_text()
    data = yaml.safe_load(text) or {}
    if "default" not in data:
        raise ValueError(f"{path}: needs a 'default' entry")
    comments = _yaml_comments(text, "default")
    others = [k for k in data if k != "default"]
    body = []
    for key, value in data["default"].items():
        over = [f"`{_yaml_value(data[o][key])}`" if key in (data[o] or {}) else "" for o in others]
        body.append([f"`{key}`", f"`{_yaml_value(value)}`"] + over + [comments.get(key, "")])
    head = ["key", "default"] + [f"{o}" for o in others] + ["comment in the file"]
    return f"{md_table(head, body)}\n"


def _yaml_value(value: Any) -> str:
    text = yaml.safe_dump(value, default_flow_style=True).strip()
    return text[:-4].strip() if text.endswith("\n...") else text.removesuffix("...").strip()


def _yaml_comments(text: str, section: str) -> Dict[str, str]:
    """Comments of the keys of one top-level section of a YAML file: a key's inline comment
    and its continuation lines, or the comment block just above it."""
    out: Dict[str, str] = {}
    inside, pending, last = False, [], None
    for line in text.splitlines():
        if re.match(r"^\S", line):  # a top-level key (or comment) ends the section
            inside = line.startswith(f"{section}:")
            pending, last = [], None
            continue
        if not inside:
            continue
        key = re.match(r"^\s{2}(\w+):[^#]*(?:#\s?(.*))?$", line)
        only = re.match(r"^\s+#\s?(.*)$", line)
        if key:
            last = key.group(1)
            parts = pending + ([key.group(2)] if key.group(2) else [])
            out[last] = " ".join(p.strip() for p in parts)
            pending = []
        elif only and last is not None and line.index("#") > 2:  # continuation of an inline comment
            out[last] = f"{out[last]} {only.group(1).strip()}".strip()
        elif only:
            pending.append(only.group(1))
        else:
            pending, last = [], None
    return {k: _rst(v.replace("`", "``")).strip() for k, v in out.items()}


def _dataclass_fields(path: Path, cls_name: str) -> Tuple[List[Tuple[str, Any]], str]:
    """Field defaults and docstring of a dataclass, read from source (no import)."""
    tree = ast.parse(path.read_text())
    cls = next((n for n in ast.walk(tree) if isinstance(n, ast.ClassDef) and n.name == cls_name), None)
    if cls is None:
        raise ValueError(f"{path}: no class {cls_name}")
    fields = [(s.target.id, ast.literal_eval(s.value)) for s in cls.body
              if isinstance(s, ast.AnnAssign) and isinstance(s.target, ast.Name) and s.value is not None]
    return fields, ast.get_docstring(cls) or ""


@register("imitation_config", "sb3_mun/imitation/config.py")
def imitation_config(path: Path) -> str:
    """``ImitationConfig`` (teacher-guided training of the general policy): defaults and meaning."""
    fields, doc = _dataclass_fields(path, "ImitationConfig")
    docs = _param_docs(doc)
    body = [[f"`{name}`", f"`{_fmt_value(value)}`", docs.get(name, "")] for name, value in fields]
    return f"{md_table(['key', 'default', 'meaning'], body)}\n"



@register("search_spaces", "sb3_mun/experiment/search_spaces.py")
def search_spaces(path: Path) -> str:
    """The search spaces of ``--optimize`` (``SEARCH_SPACES``, read from source: no import)."""
    tree = ast.parse(path.read_text())
    node = next((n for n in ast.walk(tree) if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)
                 and n.target.id == "SEARCH_SPACES"), None)
    if node is None or node.value is None:
        raise ValueError(f"{path}: no SEARCH_SPACES")
    spaces = ast.literal_eval(node.value)
    kinds = {"log": "log-uniform in [{0}, {1}]", "float": "uniform in [{0}, {1}]", "int": "integer in [{0}, {1}]"}
    body = []
    for space, params in spaces.items():
        for name, (kind, args) in params.items():
            where = "`--params`" if space in ("dqn", "teacher") else "`--mun`"
            values = (", ".join(map(str, args)) if kind == "cat" else kinds[kind].format(*args))
            if name == "learning_rate":
                values += (" (the initial rate of the linear decay, `lin_<value>`)" if space == "dqn"
                           else " (Adam's initial rate of the wall-time decay)")
            body.append([f"`{space}`", f"`{name}`", values, where])
    return (md_table(["--search", "parameter", "values", "passed as"], body)
            + "\n\n`--search all` samples every space of the run's method: `dqn`, `reward` and `heatmap` "
              "for `--method dqn`, `teacher` and `heatmap` for `--method teacher`.")
