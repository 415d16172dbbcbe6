"""The import contract and the size rules of the four packages (docs/architecture.md).

- Layers: ``models`` at the bottom; ``estimation`` and ``hw_sim`` beside each other on it,
  neither importing the other; ``benchctl`` on top. No module imports one of a higher layer.
- No import cycle between any two modules of the tree, counting the imports inside functions
  and under ``TYPE_CHECKING`` (a cycle that only type checking sees is still one a reader has
  to untangle).
- No module over 500 lines, no function over 80 (the style rule of the README); a
  function's docstring does not count (the equations it states are wanted, not a size).

The import graph is grimp's (the engine of import-linter), built from the source files.
"""

from __future__ import annotations

import ast
from pathlib import Path

import grimp
import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("benchctl", "models", "estimation", "hw_sim")
# package -> the packages it may import
ALLOWED = {"models": set(), "estimation": {"models"}, "hw_sim": {"models"},
           "benchctl": {"models", "estimation", "hw_sim"}}
MAX_FILE_LINES = 500
MAX_FUNCTION_LINES = 80


@pytest.fixture(scope="module")
def graph() -> grimp.ImportGraph:
    return grimp.build_graph(*PACKAGES)


def _edges(graph: grimp.ImportGraph) -> list[tuple[str, str]]:
    return [(m, d) for m in sorted(graph.modules)
            for d in sorted(graph.find_modules_directly_imported_by(m))
            if d.split(".")[0] in PACKAGES]


def test_the_graph_is_built_from_this_tree(graph: grimp.ImportGraph) -> None:
    # a contract checked on an empty or foreign graph would pass whatever the code does
    assert "benchctl.bench.controller" in graph.modules
    assert "estimation.wind.estimate" in graph.modules
    assert ("benchctl.bench.controller", "benchctl.bench.safety") in _edges(graph)


def test_no_module_imports_a_higher_layer(graph: grimp.ImportGraph) -> None:
    bad = [f"{m} imports {d}" for m, d in _edges(graph)
           if (top := m.split(".")[0]) != (dep := d.split(".")[0]) and dep not in ALLOWED[top]]
    assert bad == [], "\n".join(bad)


def test_no_import_cycle(graph: grimp.ImportGraph) -> None:
    """Strongly connected components of the module graph (Tarjan's, through scipy) have
    one member each."""
    edges = _edges(graph)
    mods = sorted({m for e in edges for m in e} | set(graph.modules))
    index = {m: i for i, m in enumerate(mods)}
    rows = [index[a] for a, _ in edges]
    cols = [index[b] for _, b in edges]
    adj = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(mods), len(mods)))
    n, label = connected_components(adj, directed=True, connection="strong")
    cycles = [sorted(mods[i] for i in np.flatnonzero(label == c)) for c in range(n)
              if np.count_nonzero(label == c) > 1]
    assert cycles == [], "\n".join(" <-> ".join(c) for c in cycles)


def _sources() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def test_no_module_over_the_size_limit() -> None:
    long = [f"{p.relative_to(ROOT)}: {n} lines" for p in _sources()
            if (n := p.read_text().count("\n")) > MAX_FILE_LINES]
    assert long == [], "\n".join(long)


def _code_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Lines from ``def`` to the function's end, less those of its docstring."""
    n = (node.end_lineno or node.lineno) - node.lineno + 1
    first = node.body[0]
    if (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
            and isinstance(first.value.value, str)):
        n -= (first.end_lineno or first.lineno) - first.lineno + 1
    return n


def test_no_function_over_the_size_limit() -> None:
    long = []
    for p in _sources():
        for node in ast.walk(ast.parse(p.read_text(), filename=str(p))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = _code_lines(node)
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{p.relative_to(ROOT)}:{node.lineno} {node.name}: {n} lines")
    assert long == [], "\n".join(long)
