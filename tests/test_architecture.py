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
RERUN_MODULES = {"hopmission.planner.io.inspect", "hopmission.planner.io.record.adapter",
                 "hopmission.planner.io.record.atomic", "hopmission.planner.io.record.layout",
                 "hopmission.planner.io.record.charts", "hopmission.planner.io.record.legend",
                 "hopmission.planner.io.record.scene", "hopmission.planner.io.record.write"}

#: The only module that may touch anything private of Rerun (its ``_``-names).
RERUN_ADAPTER = "hopmission.planner.io.record.adapter"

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
    assert {"hopmission.planner.execute.run", "hopmission.planner.mission",
            "hopmission.guidance.flight",
            "hopmission.planner.io.cli"} <= set(MODULES)
    assert all(p.is_file() for p in MODULES.values())
    # function-level imports are seen: the CLI imports the planner inside its commands
    cli = {target for target, _, _ in IMPORTS["hopmission.planner.io.cli"]}
    assert "hopmission.planner.execute.run" in cli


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
    assert sorted(g.predecessors("hopmission.planner.io.cli")) == ["hopmission.__main__"]
    assert sorted(g.predecessors("hopmission.planner.io.pytest_plugin")) == []


def test_the_pytest_plugin_loads_no_numerics():
    # pytest loads the plugin in every run of the environment: numpy only once a mission runs
    code = ("import sys, hopmission.planner.io.pytest_plugin; "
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


#: Public functions take at most this many parameters (``self``/``cls`` not counted; ``*args``
#: and ``**kwargs`` count one each): beyond it, the arguments belong in a settings object.
MAX_PARAMETERS = 6

#: No function (public or not) is longer than this many lines, decorators excluded.
MAX_LINES = 80

#: The documented numerical kernels allowed to be longer, each with its reason (at most five).
LONG_KERNELS = {
    "hopmission.guidance.integrate.dopri45":
        "the scalar Dormand-Prince 5(4) step loop: step control, dense output and event "
        "location in one loop of Python floats, where a call per step costs a measured share",
    "hopmission.guidance.integrate.dopri45_batch":
        "the batched Dormand-Prince 5(4) step loop: the same loop over rows of arrays, with "
        "per-row acceptance, events and stalls",
}
assert len(LONG_KERNELS) <= 5


def _function_shapes(module):
    """``[(qualified name, public, parameters, lines)]`` of every function of ``module``."""
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    module_public = not any(_private(part) for part in module.split("."))
    out = []

    def walk(node, prefix, public):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                a = child.args
                names = [p.arg for p in a.posonlyargs + a.args + a.kwonlyargs]
                if names and names[0] in ("self", "cls"):
                    names = names[1:]
                n = len(names) + (a.vararg is not None) + (a.kwarg is not None)
                name = f"{prefix}{child.name}"
                pub = public and not _private(child.name)
                out.append((name, pub, n, child.end_lineno - child.lineno + 1))
                walk(child, f"{name}.", False)  # a nested function is nobody's interface
            elif isinstance(child, ast.ClassDef):
                walk(child, f"{prefix}{child.name}.", public and not _private(child.name))

    walk(tree, f"{module}.", module_public)
    return out


@pytest.mark.parametrize("module", sorted(MODULES))
def test_public_functions_take_few_parameters(module):
    wide = [(name, n) for name, pub, n, _ in _function_shapes(module)
            if pub and n > MAX_PARAMETERS]
    assert wide == [], f"more than {MAX_PARAMETERS} parameters: group them in a settings object"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_functions_are_short_outside_the_listed_kernels(module):
    long = [(name, lines) for name, _, _, lines in _function_shapes(module)
            if lines > MAX_LINES and name not in LONG_KERNELS]
    assert long == [], f"longer than {MAX_LINES} lines: split by phase, or list as a kernel"


def test_the_shape_check_sees_what_it_must():
    # every listed kernel exists and is long; a wide public method is counted without self
    shapes = {name: (pub, n, lines) for m in MODULES for name, pub, n, lines in
              _function_shapes(m)}
    for name in LONG_KERNELS:
        assert shapes[name][2] > MAX_LINES, name
    assert shapes["hopmission.planner.execute.run.run_mission"][0]


#: The planner's layers, bottom up. A module may import its own layer and those below, never one
#: above: the world knows nothing of decisions, decisions never fly a mission, and only the I/O
#: layer (command line, plugin, recordings) sees everything. The shared modules at the top of
#: ``planner/`` are values and vocabularies every layer uses.
PLANNER_LAYERS = (
    ("shared", {"hopmission.planner", "hopmission.planner.errors", "hopmission.planner.events",
                "hopmission.planner.expect", "hopmission.planner.fields",
                "hopmission.planner.interrupts", "hopmission.planner.reach",
                "hopmission.planner.resolution", "hopmission.planner.timeouts"}),
    ("world", "hopmission.planner.world"),
    ("mission", {"hopmission.planner.mission"}),
    ("decide", "hopmission.planner.decide"),
    ("execute", "hopmission.planner.execute"),
    ("io", "hopmission.planner.io"),
)


def _planner_layer(module):
    """Index in :data:`PLANNER_LAYERS` of a planner module's layer (None outside the planner)."""
    for i, (_, members) in enumerate(PLANNER_LAYERS):
        if isinstance(members, set):
            if module in members:
                return i
        elif module == members or module.startswith(members + "."):
            return i
    return None


def test_every_planner_module_has_a_layer():
    assert sorted(m for m in MODULES if m.startswith("hopmission.planner")
                  and _planner_layer(m) is None) == []


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m.startswith("hopmission.planner")))
def test_planner_layers_import_downward_only(module):
    here = _planner_layer(module)
    up = sorted({(target, PLANNER_LAYERS[_planner_layer(target)][0]) for target, _, _ in
                 IMPORTS[module] if target.startswith("hopmission.planner")
                 and _planner_layer(target) is not None and _planner_layer(target) > here})
    assert up == [], f"{PLANNER_LAYERS[here][0]} imports a layer above it"
