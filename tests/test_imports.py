"""The package's import graph has no cycle, imports inside functions included.

The graph is built from the AST of every module: ``import a.b``, ``from a import b`` and
relative imports (resolved against the importing module), at module level, inside
functions and under ``TYPE_CHECKING`` alike. ``from pkg import name`` is an edge to
``pkg.name`` when that is a module, else to ``pkg``. A cycle is printed as the chain of
modules that closes it. Importing a package runs its ``__init__``, so an edge to
``a.b.c`` is also an edge to ``a`` and ``a.b``; the edges from a package's ``__init__`` to
its own submodules are what a package is, and are left out, so a cycle means a real loop
of modules that need each other.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import napari_curved_sections

PKG_DIR = Path(napari_curved_sections.__file__).parent
PKG = "napari_curved_sections"
CORE = ("geometry", "flatten", "sampling", "io", "vessel", "measure")


def _modules() -> dict[str, Path]:
    out = {}
    for path in PKG_DIR.rglob("*.py"):
        parts = list(path.relative_to(PKG_DIR).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join([PKG, *parts])] = path
    return out


def _resolve(module: str, is_pkg: bool, level: int, name: str | None) -> str:
    base = module.split(".") if is_pkg else module.split(".")[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def import_graph() -> dict[str, set[str]]:
    """Module → the package modules it imports (anywhere in its source)."""
    mods = _modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        is_pkg = path.name == "__init__.py"
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        targets = []
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets += [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                src = (
                    node.module
                    if node.level == 0
                    else _resolve(mod, is_pkg, node.level, node.module)
                )
                if src is None:
                    continue
                for alias in node.names:
                    full = f"{src}.{alias.name}"
                    targets.append(full if full in mods else src)
        for target in targets:
            if not target.startswith(PKG):
                continue
            parts = target.split(".")
            # importing a.b.c runs a/__init__ and a/b/__init__ first
            for k in range(2, len(parts) + 1):
                dep = ".".join(parts[:k])
                if dep in mods and dep != mod and not (is_pkg and dep.startswith(mod + ".")):
                    graph[mod].add(dep)
    return graph


def find_cycles(graph: dict[str, set[str]], keep=lambda m: True) -> list[list[str]]:
    """The strongly connected components (of more than one module) among ``keep``'s
    modules, each as one cycle through them (Tarjan's algorithm)."""
    nodes = [m for m in graph if keep(m)]
    index, low, stack, on, comps = {}, {}, [], set(), []
    counter = [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if not keep(w):
                continue
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(comp)

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in nodes:
        if v not in index:
            strong(v)
    return [_one_cycle(graph, set(c)) for c in comps]


def _one_cycle(graph, comp: set[str]) -> list[str]:
    """A closed chain ``a → b → … → a`` inside the component (breadth first from ``a``)."""
    start = min(comp)
    prev = {start: None}
    queue = [start]
    while queue:
        v = queue.pop(0)
        for w in sorted(graph[v] & comp):
            if w == start:
                chain = [v]
                while prev[chain[-1]] is not None:
                    chain.append(prev[chain[-1]])
                return [*reversed(chain), start]
            if w not in prev:
                prev[w] = v
                queue.append(w)
    return sorted(comp)  # pragma: no cover


def _short(m: str) -> str:
    return m[len(PKG) + 1 :] or PKG


def _report(cycles) -> str:
    return "\n".join("import cycle: " + " → ".join(_short(m) for m in c) for c in cycles)


def _is_plugin(m: str) -> bool:
    rest = _short(m)
    return rest.startswith("plugin") or rest in ("napari_api",)


def test_the_graph_sees_nested_and_relative_imports():
    g = import_graph()
    # a relative import inside a function, and one two levels up
    assert f"{PKG}.flatten.mesh" in g[f"{PKG}.flatten.radial"]
    assert f"{PKG}.geometry.frames" in g[f"{PKG}.vessel.straighten"]
    # a synthetic cycle is found and printed
    fake = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    (cycle,) = find_cycles(fake)
    assert cycle[0] == cycle[-1] and set(cycle) == {"a", "b", "c"}


def test_no_import_cycle_outside_the_plugin():
    cycles = find_cycles(import_graph(), keep=lambda m: not _is_plugin(m))
    assert not cycles, _report(cycles)


def test_no_import_cycle_at_all():
    cycles = find_cycles(import_graph())
    assert not cycles, _report(cycles)


def test_the_core_imports_without_napari_qt_or_magicgui():
    code = (
        "import sys\n"
        + "".join(f"import {PKG}.{c}\n" for c in CORE)
        + "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('napari', 'qtpy', "
        "'PyQt5', 'PyQt6', 'PySide2', 'PySide6', 'magicgui', 'vispy'))\n"
        "print(','.join(bad))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "", res.stdout


def test_the_core_never_imports_the_plugin():
    g = import_graph()
    for mod, deps in g.items():
        if _short(mod).split(".")[0] in CORE:
            bad = sorted(_short(d) for d in deps if _is_plugin(d))
            assert not bad, f"{_short(mod)} imports {bad}"


def test_qt_and_magicgui_are_imported_only_in_plugin_qt():
    """All Qt (and magicgui, which builds Qt widgets) lives in ``plugin/_qt``."""
    qt = ("qtpy", "PyQt5", "PyQt6", "PySide2", "PySide6", "magicgui", "superqt")
    found = []
    for path in PKG_DIR.rglob("*.py"):
        if "_qt" in path.relative_to(PKG_DIR).parts:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            found += [f"{path.relative_to(PKG_DIR)}: {n}" for n in names if n.split(".")[0] in qt]
    assert found == []


def test_importing_the_package_loads_names_on_first_use():
    """``import napari_curved_sections`` loads no numerical stack; each public name comes
    from its subpackage on first use (napari's plugin discovery stays quick)."""
    code = (
        "import sys\n"
        f"import {PKG} as ncs\n"
        "print(sorted(m for m in ('numpy', 'scipy', 'numba', 'dask') if m in sys.modules))\n"
        "from napari_curved_sections.flatten import flatten_parallel\n"
        "assert ncs.flatten_parallel is flatten_parallel and 'flatten_parallel' in dir(ncs)\n"
        "assert all(getattr(ncs, n) is not None for n in ncs.__all__)\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "[]", res.stdout
