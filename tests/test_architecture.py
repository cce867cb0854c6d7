"""The package's layering, read from the source of every installed module.

The AST of each module of ``hopmission``, ``hopmission.guidance`` and ``hopmission.planner``
(found through the packages' ``__path__``) gives its imports, at module level and inside
functions alike; from them the import graph, and the rules:

* no cycle among hopmission modules (``networkx.simple_cycles``);
* no name starting with ``_`` imported from another hopmission module;
* ``hopmission.guidance`` (pure numerics) never imports ``hopmission.planner``;
* Rerun is imported only where recordings are written and read, and nothing private of
  Rerun (a name starting with ``_``) is touched outside its adapter;
* the entry points (the CLI, the pytest plugin) are imported by no module, and the plugin
  loads no numerics until a mission item runs.
"""

from __future__ import annotations

import ast
import importlib
import pkgutil
import subprocess
import sys
from pathlib import Path

import networkx as nx
import pytest

PACKAGES = ("hopmission", "hopmission.guidance", "hopmission.planner")
"""The installed packages; their subpackages are walked too."""

#: The only modules that may import rerun: writing and reading recordings.
RERUN_MODULES = {"hopmission.planner.inspect", "hopmission.planner.record.adapter",
                 "hopmission.planner.record.atomic", "hopmission.planner.record.layout",
                 "hopmission.planner.record.charts", "hopmission.planner.record.legend",
                 "hopmission.planner.record.scene", "hopmission.planner.record.write"}

#: The only module that may touch anything private of Rerun (its ``_``-names).
RERUN_ADAPTER = "hopmission.planner.record.adapter"

def _modules():
    """``{module name: source path}`` of every module of the installed packages."""
    out = {}
    todo = list(PACKAGES)
    while todo:
        pkg_name = todo.pop()
        pkg = importlib.import_module(pkg_name)
        out[pkg_name] = Path(pkg.__file__)
        for info in pkgutil.iter_modules(pkg.__path__):
            name = f"{pkg_name}.{info.name}"
            if info.ispkg:
                if name not in PACKAGES:
                    todo.append(name)
                continue
            out[name] = Path(info.module_finder.path) / f"{info.name}.py"
    return out


MODULES = _modules()


def _resolve(module, node):
    """Absolute module named by an ``ImportFrom`` node inside ``module``."""
    if node.level == 0:
        return node.module
    pkg = module if MODULES[module].name == "__init__.py" else module.rpartition(".")[0]
    for _ in range(node.level - 1):
        pkg = pkg.rpartition(".")[0]
    return f"{pkg}.{node.module}" if node.module else pkg


def _imports(module):
    """``[(imported module, imported name or None, line)]`` of every import in ``module``."""
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"), filename=str(MODULES[module]))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, None, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, node)
            for a in node.names:
                sub = f"{base}.{a.name}"
                if sub in MODULES:  # `from pkg import submodule`
                    out.append((sub, None, node.lineno))
                else:
                    out.append((base, a.name, node.lineno))
    return out


IMPORTS = {m: _imports(m) for m in MODULES}


def _ours(name):
    return name in MODULES


def _private(name):
    return name is not None and name.startswith("_") and not name.endswith("__")


def test_every_module_is_found():
    # the walk sees the planner, guidance and the public face (not an empty package list)
    assert {"hopmission.planner.run", "hopmission.planner.mission", "hopmission.guidance.flight",
            "hopmission.planner.cli"} <= set(MODULES)
    assert all(p.is_file() for p in MODULES.values())
    # function-level imports are seen: the CLI imports the planner inside its commands
    cli = {target for target, _, _ in IMPORTS["hopmission.planner.cli"]}
    assert "hopmission.planner.run" in cli


def import_graph():
    g = nx.DiGraph()
    g.add_nodes_from(MODULES)
    for m, imports in IMPORTS.items():
        for target, _, _ in imports:
            if _ours(target) and target != m:
                g.add_edge(m, target)
    return g


def test_no_import_cycles():
    cycles = sorted(" -> ".join(c + [c[0]]) for c in nx.simple_cycles(import_graph()))
    assert cycles == []


def test_no_private_names_across_modules():
    bad = sorted(
        (m, target, name, line)
        for m, imports in IMPORTS.items()
        for target, name, line in imports
        if _ours(target) and target != m and _private(name)
    )
    assert bad == []


def test_guidance_never_imports_the_planner():
    bad = sorted(
        (m, target)
        for m, imports in IMPORTS.items()
        if m.startswith("hopmission.guidance")
        for target, _, _ in imports
        if target.startswith("hopmission.planner") or target == "hopmission"
    )
    assert bad == []


@pytest.mark.parametrize("module", sorted(MODULES))
def test_rerun_only_where_recordings_are_written_and_read(module):
    uses = any(t == "rerun" or t.startswith("rerun.") for t, _, _ in IMPORTS[module])
    assert uses == (module in RERUN_MODULES), module


def test_entry_points_are_imported_by_no_module():
    # the CLI and the pytest plugin sit on top: only `python -m hopmission` imports the CLI
    g = import_graph()
    assert sorted(g.predecessors("hopmission.planner.cli")) == ["hopmission.__main__"]
    assert sorted(g.predecessors("hopmission.planner.pytest_plugin")) == []


def test_the_pytest_plugin_loads_no_numerics():
    # pytest loads the plugin in every run of the environment: numpy only once a mission runs
    code = ("import sys, hopmission.planner.pytest_plugin; "
            "print(sorted(m for m in ('numpy', 'scipy', 'rerun', 'hopmission.guidance.flight') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def _rerun_private_uses(tree):
    """``[(line, dotted name)]`` of the private Rerun names a module's AST touches: a name
    starting with ``_`` imported from rerun, or an attribute starting with ``_`` anywhere on a
    chain rooted at a name bound to rerun (``rr._x``, ``rr.components.Batch._ARROW_DATATYPE``,
    ``Batch._x`` after ``from rerun.components import Batch``)."""
    bound, out = set(), []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name == "rerun" or a.name.startswith("rerun."):
                    bound.add(a.asname or a.name.split(".")[0])
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module and (
                node.module == "rerun" or node.module.startswith("rerun.")):
            for a in node.names:
                bound.add(a.asname or a.name)
                if _private(a.name):
                    out.append((node.lineno, f"{node.module}.{a.name}"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute):
            chain, base = [], node
            while isinstance(base, ast.Attribute):
                chain.append(base.attr)
                base = base.value
            if isinstance(base, ast.Name) and base.id in bound and any(
                    _private(a) for a in chain):
                out.append((node.lineno, ".".join([base.id, *reversed(chain)])))
    return sorted(set(out))


@pytest.mark.parametrize("module", sorted(MODULES))
def test_only_the_rerun_adapter_touches_private_rerun_names(module):
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    uses = _rerun_private_uses(tree)
    assert module == RERUN_ADAPTER or uses == [], uses


def test_the_private_rerun_check_sees_what_it_must():
    # the check itself: each form is found, public names and other modules' names are not
    src = ("import rerun as rr\nimport numpy as np\nfrom rerun.components import Batch\n"
           "from rerun import _hidden\n"
           "a = rr.components.LineStrip2DBatch._ARROW_DATATYPE\nb = rr._bindings\n"
           "c = Batch._ARROW_DATATYPE\nd = rr.Points3D\ne = np._core\n")
    assert [n for _, n in _rerun_private_uses(ast.parse(src))] == [
        "rerun._hidden", "rr.components.LineStrip2DBatch._ARROW_DATATYPE", "rr._bindings",
        "Batch._ARROW_DATATYPE"]
