"""The package's import graph has no cycle.

The graph is built from the source with :mod:`ast`, not by importing anything: every
``import`` and ``from ... import`` statement of a module counts, function-local ones
included (they run on the first call, and a cycle through them still ties the two
modules together), except those under ``if TYPE_CHECKING:``, which never run.

* ``from pkg import name`` is an import of ``pkg.name`` when that is a module of the
  package, else of ``pkg``;
* relative imports are resolved against the importing module's package;
* importing ``a.b.c`` runs ``a/__init__.py`` and ``a/b/__init__.py`` first, so it is
  an import of each parent package too, except the importing module's own packages,
  which Python has initialised (or begun to) before the module runs; an explicit
  ``import a`` or ``from a import name`` (a name defined by ``a/__init__.py``) from
  below ``a`` still counts, since it reads a package that may be half-initialised.
"""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx
import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "mustpass"


def module_names(src: Path, package: str) -> dict[str, Path]:
    """Every module of ``package`` under ``src``, by dotted name (a package by the
    name of its ``__init__``)."""
    out: dict[str, Path] = {}
    for path in sorted((src / package).rglob("*.py")):
        parts = list(path.relative_to(src).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(tree: ast.AST) -> list[ast.Import | ast.ImportFrom]:
    """The import statements of ``tree``, anywhere, but not under ``if TYPE_CHECKING:``."""
    found: list[ast.Import | ast.ImportFrom] = []

    def visit(node: ast.AST) -> None:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            found.append(node)
            return
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for child in node.orelse:
                visit(child)
            return
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return found


def _with_parents(name: str, modules: dict[str, Path]) -> list[str]:
    """``name`` and every parent package of it that is a module of ours."""
    parts = name.split(".")
    return [p for p in (".".join(parts[:i]) for i in range(1, len(parts) + 1)) if p in modules]


def import_graph(src: Path | None = None, package: str = PACKAGE) -> nx.DiGraph:
    """Directed graph: an edge ``a -> b`` when module ``a`` imports module ``b``
    (``src``: the directory holding ``package``, by default this checkout's ``src``)."""
    src = SRC if src is None else src
    modules = module_names(src, package)
    G = nx.DiGraph()
    G.add_nodes_from(modules)
    for name, path in modules.items():
        is_pkg = path.name == "__init__.py"
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in _imports(tree):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            else:
                if node.level:
                    base = name.split(".") if is_pkg else name.split(".")[:-1]
                    base = base[: len(base) - (node.level - 1)]
                    pkg = ".".join(base + ([node.module] if node.module else []))
                else:
                    pkg = node.module or ""
                for alias in node.names:
                    sub = f"{pkg}.{alias.name}"
                    targets.append(sub if sub in modules else pkg)
            own = set(_with_parents(name, modules))  # initialised before this module runs
            for target in targets:
                implied = [t for t in _with_parents(target, modules)[:-1] if t not in own]
                for t in implied + [target]:
                    if t != name and t in modules:
                        G.add_edge(name, t)
    return G


def cycles(G: nx.DiGraph) -> list[list[str]]:
    """The strongly connected components of more than one module, each sorted."""
    return sorted(sorted(c) for c in nx.strongly_connected_components(G) if len(c) > 1)


def test_graph_sees_the_package():
    G = import_graph()
    assert "mustpass" in G and "mustpass.api" in G
    assert G.has_edge("mustpass", "mustpass.api")  # `from mustpass.api import solve`


def test_graph_models_parents_and_local_imports(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    files = {
        "__init__.py": "from pkg.a import f\n",
        "a.py": "def f():\n    from pkg.sub import deep\n",  # runs pkg/sub/__init__ too
        "b.py": "from pkg import a\n",  # a module of pkg: not an import of pkg itself
        "c.py": "from pkg import f\n",  # a name of pkg/__init__
        "sub/__init__.py": "from pkg.a import f\n",
        "sub/deep.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg import c\nfrom . import leaf\n",
        "sub/leaf.py": "from ..a import f\nimport pkg\n",
    }
    for name, text in files.items():
        (pkg / name).write_text(text)
    G = import_graph(tmp_path, "pkg")
    assert G.has_edge("pkg.a", "pkg.sub.deep") and G.has_edge("pkg.a", "pkg.sub")  # the parent package
    assert not G.has_edge("pkg.a", "pkg")  # its own package ran before it
    assert G.has_edge("pkg.b", "pkg.a") and not G.has_edge("pkg.b", "pkg")
    assert G.has_edge("pkg.c", "pkg")
    assert G.has_edge("pkg.sub.deep", "pkg.sub.leaf") and not G.has_edge("pkg.sub.deep", "pkg.c")
    assert G.has_edge("pkg.sub.leaf", "pkg.a") and G.has_edge("pkg.sub.leaf", "pkg")
    assert cycles(G) == [["pkg", "pkg.a", "pkg.sub", "pkg.sub.deep", "pkg.sub.leaf"]]


def test_no_import_cycles():
    G = import_graph()
    found = cycles(G)
    if found:
        lines = []
        for comp in found:
            cycle = next(nx.simple_cycles(G.subgraph(comp)))
            lines.append(f"{len(comp)} modules: {', '.join(comp)}\n    e.g. {' -> '.join(cycle + cycle[:1])}")
        pytest.fail("import cycles in src/mustpass:\n  " + "\n  ".join(lines), pytrace=False)


def test_moved_names_keep_their_old_import_paths():
    """Names that moved to break cycles are still importable where they were, as the same objects."""
    import mustpass
    import mustpass.families as families
    import mustpass.scenarios as scenarios
    import mustpass.solvers.dp as dp
    import mustpass.solvers.warmup as old_warmup
    from mustpass import _files, _kernels, graph
    from mustpass.families import generators, store
    from mustpass.solvers import backends, calibration, result

    assert scenarios.graph_hash is graph.graph_hash
    assert dp.DEFAULT_MEMORY_LIMIT == calibration.DEFAULT_MEMORY_LIMIT and dp.dp_memory_bytes is calibration.dp_memory_bytes
    assert mustpass.__version__ == _files.package_version()
    assert (old_warmup.load_kernels, old_warmup.KERNEL_LOAD_S) == (_kernels.load_kernels, _kernels.KERNEL_LOAD_S)
    assert (old_warmup.walk_result, old_warmup.REPORT_MARGIN) == (result.walk_result, result.REPORT_MARGIN)
    for name in ("backend", "run_until", "BACKENDS", "IMPORT_GUARD", "IMPORT_S", "_loads"):
        assert getattr(old_warmup, name) is getattr(backends, name)
    for module in (generators, store):
        for name in module.__all__:
            assert getattr(families, name) is getattr(module, name), name
    assert set(families.__all__) == set(generators.__all__) | set(store.__all__)
