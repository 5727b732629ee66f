"""The package's layers as folders: every module in one layer, imports only downward (or
within a layer), no import circle (lazy imports inside functions counted), the model layers
free of RL libraries, no module over 600 lines."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path
from typing import Dict, List, Optional, Set

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "sb3_mun"

#: the layers, lowest first; a module may import from its own layer and the layers below
LAYERS = (
    ("config", "common", "core", "uds", "testing"),
    ("placements",),
    ("envs", "policies"),
    ("dqn", "imitation", "evaluation", "raytracing"),
    ("experiment", "cli"),
)
LAYER_OF = {room: i for i, rooms in enumerate(LAYERS) for room in rooms}
#: the numerical model: numpy, numba, scipy, scikit-learn and PyYAML only
MODEL_ROOMS = ("config", "common", "core", "uds", "placements", "testing")
RL_LIBRARIES = ("pettingzoo", "supersuit", "stable_baselines3", "torch", "gymnasium", "optuna", "matplotlib")


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def room(module: str) -> str:
    """``sb3_mun.<room>...`` -> ``<room>`` (``__init__`` of the package: ``""``)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _is_type_checking(node: ast.AST) -> bool:
    """An ``if TYPE_CHECKING:`` block (imports for type hints only, never run)."""
    return isinstance(node, ast.If) and getattr(node.test, "id", getattr(node.test, "attr", None)) == "TYPE_CHECKING"


def _run_nodes(tree: ast.AST):
    """Every node of ``tree`` that can run: ``if TYPE_CHECKING:`` blocks left out."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        if _is_type_checking(node):
            stack.extend(node.orelse)
            continue
        stack.extend(ast.iter_child_nodes(node))


def imports_of(path: Path) -> Set[str]:
    """The ``sb3_mun`` modules a file imports, at module level or inside functions (not under
    ``if TYPE_CHECKING:``), with the packages that importing them runs (importing a module
    runs the ``__init__`` of every package above it first)."""
    found: Set[str] = set()
    for node in _run_nodes(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("sb3_mun")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("sb3_mun"):
            found.add(node.module)
            found |= {f"{node.module}.{a.name}" for a in node.names
                      if (PACKAGE.parent / f"{node.module}.{a.name}".replace(".", "/")).with_suffix(".py").is_file()
                      or (PACKAGE.parent / f"{node.module}.{a.name}".replace(".", "/") / "__init__.py").is_file()}
    parents = {".".join(m.split(".")[:i]) for m in found for i in range(2, m.count(".") + 1)}
    return found | parents


MODULES: Dict[str, Path] = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}
GRAPH = {m: {i for i in imports_of(p) if i in MODULES and i != m} for m, p in MODULES.items()}


def test_at_most_two_modules_at_the_top():
    top = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert top == ["__init__.py", "config.py"]


def test_every_module_lies_in_one_layer():
    rooms = {room(m) for m in MODULES} - {""}
    assert rooms == set(LAYER_OF), f"rooms without a layer: {sorted(rooms - set(LAYER_OF))}"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_go_down_or_sideways(module):
    if module == "sb3_mun":
        assert GRAPH[module] <= {"sb3_mun.config", "sb3_mun.uds"}
        return
    up = sorted(i for i in GRAPH[module] if room(i) and LAYER_OF[room(i)] > LAYER_OF[room(module)])
    assert not up, f"{module} imports from a higher layer: {up}"


def top_level_imports(path: Path) -> Set[str]:
    """The ``sb3_mun`` modules a file imports at module level (what runs when it is loaded)."""
    out: Set[str] = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("sb3_mun"):
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("sb3_mun")}
    return {m for m in out if m in MODULES}


TOP_GRAPH = {m: top_level_imports(p) - {m} for m, p in MODULES.items()}


def find_circle(graph: Dict[str, Set[str]]) -> Optional[List[str]]:
    """A circle of ``graph`` (node -> nodes it imports) as a path ``[a, b, ..., a]``, or ``None``.
    A package's ``__init__`` importing its own modules (or a module its package) is no circle."""
    state: Dict[str, int] = {}

    def visit(node: str, path: List[str]) -> Optional[List[str]]:
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if nxt.startswith(node + ".") or node.startswith(nxt + "."):
                continue
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [node, nxt] if nxt in path else path + [node, nxt]
            if nxt not in state:
                found = visit(nxt, path + [node])
                if found:
                    return found
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node, [])
            if found:
                return found
    return None


def test_the_circle_finder_finds_circles():
    assert find_circle({"a": {"b"}, "b": {"c"}, "c": set()}) is None
    assert find_circle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_circle({"p": {"p.x"}, "p.x": {"p"}}) is None  # a package and its module


def test_rooms_import_each_other_without_circles():
    """Between rooms, every import counted (module level and inside functions)."""
    edges: Dict[str, Set[str]] = {r: set() for r in LAYER_OF}
    for m, targets in GRAPH.items():
        edges.setdefault(room(m), set()).update(room(t) for t in targets if room(m) and room(t) and room(t) != room(m))
    assert find_circle(edges) is None


def test_modules_import_each_other_without_circles_at_module_level():
    assert find_circle(TOP_GRAPH) is None


def test_modules_import_each_other_without_circles_even_lazily():
    """Every import counted, those inside functions too: no function imports lazily from a
    module that imports (or will import) its own."""
    assert find_circle(GRAPH) is None


def test_the_graph_sees_lazy_imports_and_packages(tmp_path):
    code = ("from typing import TYPE_CHECKING\n"
            "if TYPE_CHECKING:\n    from sb3_mun.envs import mun_env\n"
            "def f():\n    from sb3_mun.uds.registry import FAMILIES\n    return FAMILIES\n")
    (tmp_path / "m.py").write_text(code)
    assert imports_of(tmp_path / "m.py") == {"sb3_mun.uds.registry", "sb3_mun.uds"}


def test_config_imports_only_common():
    """The configuration is the bottom of the model: ``sb3_mun.uds`` imports it, never the
    other way (the UD families register their names in :data:`sb3_mun.config.UD_FAMILY_NAMES`)."""
    assert {room(m) for m in GRAPH["sb3_mun.config"]} <= {"common"}


def test_the_model_layers_load_no_rl_library():
    modules = sorted(m for m in MODULES if room(m) in MODEL_ROOMS)
    code = ("import sys\n" + "".join(f"import {m}\n" for m in modules)
            + f"print([m for m in {RL_LIBRARIES!r} if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


#: the longest a module of ``sb3_mun/`` may be (lines)
MAX_LINES = 600
def _lines(path: Path) -> int:
    return len(path.read_text().splitlines())


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_is_over_600_lines(module):
    path = MODULES[module]
    assert _lines(path) <= MAX_LINES, f"{path.relative_to(PACKAGE)}: {_lines(path)} lines (at most {MAX_LINES})"
