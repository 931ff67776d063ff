"""The layers of addon/, checked statically: no import cycles; the core never imports bpy,
mathutils (or any Blender-only module), the bpy adapter, the UI or the CLI; the adapter
(addon/blender) never imports the UI or the CLI.

Every module under addon/ is parsed with ``ast``: nothing is imported or executed, so
this runs without bpy. Every import statement counts, wherever it is (module level,
inside functions, under ``if``/``try``), since each one runs some time. Relative imports
are resolved against the importing module; ``from P import x`` is an import of the
module ``P.x`` when that module exists, else of ``P``; literal ``importlib.import_module``
and ``__import__`` calls count too. Layer rules follow imports transitively (a core
module that imports a helper that imports bpy breaks the rule), and failures name the
import chain with file:line of each step.

The first tests check the checker itself on small packages written to a temporary
directory, so the real checks below cannot pass by finding nothing.
"""
from __future__ import annotations

import ast
import functools
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "addon"

# Modules that exist only inside Blender (or the bpy module).
BLENDER_ONLY = ("bpy", "bpy_extras", "bpy_types", "bmesh", "mathutils", "gpu", "gpu_extras", "blf", "bgl",
                "aud", "bl_math", "bl_ui", "bl_operators", "idprop", "imbuf", "freestyle")


@dataclass(frozen=True)
class Import:
    importer: str       # the importing module's dotted name
    target: str         # the imported module: a module of the package, or an external dotted name
    path: Path
    line: int
    code: str           # the statement's source text
    function: str | None  # the enclosing class/function, if the import is not at module level

    def where(self, root: Path) -> str:
        try:
            rel = self.path.relative_to(root)
        except ValueError:
            rel = self.path
        inside = f" (inside {self.function}())" if self.function else ""
        return f"{rel}:{self.line}{inside}: {self.code}"


# --------------------------------------------------------------------------- the checker

def find_modules(root: Path, package: str) -> dict[str, Path]:
    """Dotted module name -> file, for every .py file of ``package`` under ``root``."""
    base = root / package
    modules = {}
    for path in sorted(base.rglob("*.py")):
        rel = path.relative_to(root).with_suffix("")
        parts = list(rel.parts)
        if "__pycache__" in parts or any(not p.isidentifier() for p in parts):
            continue
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    return modules


def _resolve_relative(importer: str, is_package: bool, level: int, module: str | None) -> str:
    parts = importer.split(".")
    if not is_package:
        parts = parts[:-1]                       # a module's imports are relative to its package
    if level - 1 > len(parts) - 1:
        raise ValueError(f"{importer}: relative import beyond the top-level package (level {level})")
    base = parts[:len(parts) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def _known(name: str, modules: dict) -> str:
    """The longest prefix of ``name`` that is a module of the package (else ``name``)."""
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        if ".".join(parts[:k]) in modules:
            return ".".join(parts[:k])
    return name


class _Collector(ast.NodeVisitor):
    def __init__(self, name, path, is_package, modules, source):
        self.name, self.path, self.is_package, self.modules = name, path, is_package, modules
        self.source = source
        self.functions = []
        self.found = []

    def _add(self, node, target):
        code = " ".join((ast.get_source_segment(self.source, node) or "").split())
        self.found.append(Import(self.name, _known(target, self.modules), self.path, node.lineno, code,
                                 ".".join(self.functions) or None))

    def _function(self, node):
        self.functions.append(node.name)
        self.generic_visit(node)
        self.functions.pop()

    visit_FunctionDef = visit_AsyncFunctionDef = visit_ClassDef = _function

    def visit_Import(self, node):
        for alias in node.names:
            self._add(node, alias.name)

    def visit_ImportFrom(self, node):
        base = node.module if node.level == 0 else _resolve_relative(self.name, self.is_package, node.level,
                                                                     node.module)
        for alias in node.names:
            sub = f"{base}.{alias.name}"
            self._add(node, sub if alias.name != "*" and sub in self.modules else base)

    def visit_Call(self, node):
        # importlib.import_module("name"[, "package"]) and __import__("name") with literal names.
        f = node.func
        dynamic = (isinstance(f, ast.Attribute) and f.attr == "import_module") or \
                  (isinstance(f, ast.Name) and f.id in ("import_module", "__import__"))
        args = node.args
        if dynamic and args and isinstance(args[0], ast.Constant) and isinstance(args[0].value, str):
            target = args[0].value
            if target.startswith("."):
                level = len(target) - len(target.lstrip("."))
                if len(args) > 1 and isinstance(args[1], ast.Constant) and isinstance(args[1].value, str):
                    target = _resolve_relative(args[1].value, True, level, target.lstrip(".") or None)
                else:
                    target = _resolve_relative(self.name, self.is_package, level, target.lstrip(".") or None)
            self._add(node, target)
        self.generic_visit(node)


@functools.lru_cache(maxsize=None)
def collect_imports(root: Path, package: str) -> tuple[dict[str, Path], tuple[Import, ...]]:
    """Every module of ``package`` and every import statement in them (parsed once per session)."""
    modules = find_modules(root, package)
    found = []
    for name, path in modules.items():
        source = path.read_text(encoding="utf-8")
        collector = _Collector(name, path, path.name == "__init__.py", modules, source)
        collector.visit(ast.parse(source, filename=str(path)))
        found.extend(collector.found)
    return modules, tuple(found)


def internal_edges(modules: dict, imports: list[Import]) -> dict[str, dict[str, list[Import]]]:
    """importer -> {imported module of the package -> the statements importing it}."""
    edges = {m: {} for m in modules}
    for imp in imports:
        if imp.target in modules:
            edges[imp.importer].setdefault(imp.target, []).append(imp)
    return edges


def find_cycles(edges: dict[str, dict]) -> list[list[str]]:
    """One shortest cycle [a, b, ..., a] per strongly connected component that has one."""
    index, low, on_stack, stack, sccs = {}, {}, set(), [], []
    counter = [0]

    def strongconnect(v):                      # Tarjan; the graphs here are small
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                strongconnect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.add(w)
                if w == v:
                    break
            sccs.append(comp)

    for v in sorted(edges):
        if v not in index:
            strongconnect(v)
    cycles = []
    for comp in sccs:
        start = min(comp)
        if len(comp) == 1 and start not in edges.get(start, ()):
            continue
        # Shortest path start -> ... -> start inside the component (breadth first).
        prev, queue, end = {}, deque([start]), None
        while queue and end is None:
            v = queue.popleft()
            for w in sorted(edges.get(v, ())):
                if w not in comp:
                    continue
                if w == start:
                    end = v
                    break
                if w not in prev:
                    prev[w] = v
                    queue.append(w)
        path = [start]
        v = end
        while v != start:
            path.append(v)
            v = prev[v]
        cycles.append([start] + path[:0:-1] + [start])
    return sorted(cycles)


def describe_cycle(cycle, edges, root):
    lines = ["  " + " -> ".join(cycle)]
    for a, b in zip(cycle, cycle[1:]):
        for imp in edges[a][b]:
            lines.append(f"      {imp.where(root)}")
    return "\n".join(lines)


def reachable(start: str, edges, imports_by_importer) -> dict[str, list[Import]]:
    """Every import target reachable from ``start`` -> the chain of statements leading to it."""
    chains, queue = {start: []}, deque([start])
    while queue:
        v = queue.popleft()
        for imp in imports_by_importer.get(v, ()):
            if imp.target not in chains:
                chains[imp.target] = chains[v] + [imp]
                if imp.target in edges:
                    queue.append(imp.target)
    del chains[start]
    return chains


def layer_violations(root: Path, package: str, layer: str, forbidden) -> list[str]:
    """Chains from any module of ``layer`` (a dotted prefix) to a module matching ``forbidden``."""
    modules, imports = collect_imports(root, package)
    edges = internal_edges(modules, imports)
    by_importer = {}
    for imp in imports:
        by_importer.setdefault(imp.importer, []).append(imp)
    out = []
    for m in sorted(modules):
        if m != layer and not m.startswith(layer + "."):
            continue
        for target, chain in sorted(reachable(m, edges, by_importer).items()):
            if forbidden(target):
                steps = "\n".join(f"      {imp.where(root)}" for imp in chain)
                out.append(f"  {m} imports {target}" + (f" (through {' -> '.join(i.importer for i in chain[1:])})"
                                                         if len(chain) > 1 else "") + f":\n{steps}")
    return out


def _matches(name, prefixes):
    return any(name == p or name.startswith(p + ".") for p in prefixes)


# --------------------------------------------------------------------------- the checker, checked

def _write(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return root


TOY = {
    "pkg/__init__.py": "from . import a\n",
    "pkg/a.py": "import os\nfrom .sub import b\n",
    "pkg/sub/__init__.py": "",
    "pkg/sub/b.py": "def later():\n    from .. import a\n    return a\n",
    "pkg/sub/c.py": ("import importlib\nfrom ..a import thing\nfrom . import b as bb, missing\nimport pkg.sub.b\n"
                     "try:\n    import bpy.props\nexcept ImportError:\n    pass\n"
                     "def f():\n    importlib.import_module('.b', 'pkg.sub')\n    __import__('mathutils')\n"),
    "pkg/core/__init__.py": "",
    "pkg/core/pure.py": "from . import helper\n",
    "pkg/core/helper.py": "class C:\n    def m(self):\n        from ..ui import panel\n",
    "pkg/ui/__init__.py": "",
    "pkg/ui/panel.py": "import bpy\n",
}


def test_checker_resolves_every_kind_of_import(tmp_path):
    root = _write(tmp_path, TOY)
    modules, imports = collect_imports(root, "pkg")
    assert set(modules) == {"pkg", "pkg.a", "pkg.sub", "pkg.sub.b", "pkg.sub.c", "pkg.core", "pkg.core.pure",
                            "pkg.core.helper", "pkg.ui", "pkg.ui.panel"}
    got = {(i.importer, i.target, i.function) for i in imports}
    assert got == {
        ("pkg", "pkg.a", None), ("pkg.a", "os", None), ("pkg.a", "pkg.sub.b", None),
        ("pkg.sub.b", "pkg.a", "later"),
        ("pkg.sub.c", "importlib", None), ("pkg.sub.c", "pkg.a", None), ("pkg.sub.c", "pkg.sub.b", None),
        ("pkg.sub.c", "pkg.sub", None),                   # 'missing' is not a module: the package itself
        ("pkg.sub.c", "bpy.props", None), ("pkg.sub.c", "pkg.sub.b", "f"), ("pkg.sub.c", "mathutils", "f"),
        ("pkg.core.pure", "pkg.core.helper", None), ("pkg.core.helper", "pkg.ui.panel", "C.m"),
        ("pkg.ui.panel", "bpy", None),
    }
    where = next(i for i in imports if i.importer == "pkg.sub.b").where(root)
    assert where == "pkg/sub/b.py:2 (inside later()): from .. import a"
    assert ("pkg.core.helper", "pkg.ui.panel", "C.m") in {(i.importer, i.target, i.function) for i in imports}


def test_checker_finds_and_names_cycles(tmp_path):
    root = _write(tmp_path, TOY)
    modules, imports = collect_imports(root, "pkg")
    edges = internal_edges(modules, imports)
    assert find_cycles(edges) == [["pkg.a", "pkg.sub.b", "pkg.a"]]
    text = describe_cycle(["pkg.a", "pkg.sub.b", "pkg.a"], edges, root)
    assert "pkg/a.py:2: from .sub import b" in text and "pkg/sub/b.py:2 (inside later()): from .. import a" in text
    # Self-loops and several components.
    assert find_cycles({"x": {"x": []}, "y": {"z": []}, "z": {"w": []}, "w": {"y": []}}) == \
        [["w", "y", "z", "w"], ["x", "x"]]
    assert find_cycles({"x": {"y": []}, "y": {}}) == []


def test_checker_follows_layer_rules_transitively(tmp_path):
    root = _write(tmp_path, TOY)
    bad = layer_violations(root, "pkg", "pkg.core", lambda t: _matches(t, BLENDER_ONLY + ("pkg.ui",)))
    assert len(bad) == 4                # helper and pure (through helper), each to ui.panel and to bpy
    assert any("pkg.core.pure imports bpy (through pkg.core.helper -> pkg.ui.panel)" in b for b in bad)
    assert layer_violations(root, "pkg", "pkg.ui", lambda t: t.startswith("pkg.core")) == []


def test_relative_import_beyond_the_package_is_an_error(tmp_path):
    root = _write(tmp_path, {"pkg/__init__.py": "", "pkg/a.py": "from ... import x\n"})
    with pytest.raises(ValueError, match="beyond the top-level package"):
        collect_imports(root, "pkg")


# --------------------------------------------------------------------------- the rules, on addon/

def test_the_walker_sees_the_addon():
    modules, imports = collect_imports(REPO, PACKAGE)
    assert {"addon", "addon.core", "addon.core.transforms", "addon.core.fk", "addon.core.edits"} <= set(modules)
    assert any(m.startswith("addon.blender.") for m in modules) and any(m.startswith("addon.ui") for m in modules)
    edges = internal_edges(modules, imports)
    assert sum(len(v) for k, v in edges.items() if k.startswith("addon.core")) >= 5
    assert any(i.target.split(".")[0] == "bpy" for i in imports)        # the adapter does use bpy


def test_no_import_cycles():
    modules, imports = collect_imports(REPO, PACKAGE)
    edges = internal_edges(modules, imports)
    cycles = find_cycles(edges)
    assert not cycles, ("import cycle(s) in addon/ (a -> b: a imports b; each import listed below):\n"
                        + "\n".join(describe_cycle(c, edges, REPO) for c in cycles))


def test_core_imports_neither_blender_nor_the_layers_above_it():
    forbidden = BLENDER_ONLY + ("addon.blender", "addon.ui", "addon.cli")
    bad = layer_violations(REPO, PACKAGE, "addon.core", lambda t: _matches(t, forbidden))
    assert not bad, "addon/core must stay numpy-only:\n" + "\n".join(bad)


def test_blender_adapter_imports_neither_ui_nor_cli():
    bad = layer_violations(REPO, PACKAGE, "addon.blender", lambda t: _matches(t, ("addon.ui", "addon.cli")))
    assert not bad, "addon/blender must not depend on the UI or the CLI:\n" + "\n".join(bad)
