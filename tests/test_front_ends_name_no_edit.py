"""The front ends (addon/ui, addon/cli) are generated from the registry: none of them names an edit.

Every module under addon/ui and addon/cli is parsed with ``ast`` (nothing is imported): a
string constant that is an edit's name, its operator or one of its option fields, a name
or attribute spelled like an edit (``splice.default_root``, ``edit.name == "freeze"``), or
an option field read off the options or an operator's properties (``current.root_bone``,
``self.bones``) means a front end knows one edit, which only the edit's entry may.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

from addon.core.edits import specs
from addon.core.options import KINDS, fields

REPO = Path(__file__).resolve().parents[1]
FRONT_ENDS = ("addon/ui", "addon/cli")
# Where options and operator properties are read in the front ends.
OWNERS = {"options", "current", "properties", "settings", "self", "op", "owner", "cls"}
# Objects of other libraries whose own attributes may be spelled like an edit (Dask's ``client.loop``).
FOREIGN = {"client"}


def edit_words() -> tuple[set[str], set[str]]:
    """(edit names and operators, option field names) of every registered edit. A field named like an
    option kind (``action``, ``bones``, ``frame``, ``frame_range``) is left out of the strings: the
    front ends draw and parse each kind, which every edit shares."""
    names = {s.name for s in specs()} | {s.operator for s in specs()}
    option_fields = {f.name for s in specs() for f in fields(s.options)}
    return names, option_fields


def field_strings(option_fields: set[str]) -> set[str]:
    return option_fields - set(KINDS)


def _docstrings(tree: ast.AST) -> set[int]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                out.add(id(first.value))
    return out


def _owner_name(node: ast.Attribute) -> str | None:
    """The last name of what the attribute is read off (``client`` of ``self.client.loop``)."""
    v = node.value
    return v.id if isinstance(v, ast.Name) else v.attr if isinstance(v, ast.Attribute) else None


def namings(source: str, names: set[str], option_fields: set[str]) -> list[str]:
    """Where ``source`` names an edit: 'line N: what' for each place."""
    tree = ast.parse(source)
    docs = _docstrings(tree)
    found = []
    for node in ast.walk(tree):
        what = None
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            if node.value in names | field_strings(option_fields):
                what = f"the string {node.value!r}"
        elif isinstance(node, ast.Name) and node.id in names:
            what = f"the name {node.id}"
        elif isinstance(node, ast.Attribute):
            if node.attr in names and _owner_name(node) not in FOREIGN:
                what = f"the attribute .{node.attr}"
            elif node.attr in option_fields and isinstance(node.value, ast.Name) and node.value.id in OWNERS:
                what = f"the option field {node.value.id}.{node.attr}"
        elif isinstance(node, ast.alias) and node.name.split(".")[-1] in names | {n.split(" as ")[0] for n in names}:
            what = f"the import {node.name}"
        if what is not None:
            found.append(f"line {getattr(node, 'lineno', '?')}: {what}")
    return sorted(found, key=lambda s: int(s.split(":")[0].split()[1]))


def test_the_check_finds_an_edit_named_in_each_way():
    names, option_fields = {"freeze", "freeze_joints"}, {"bones", "root_bone", "weight"}
    source = '''
"""A docstring may say freeze."""
from ..blender.edits import freeze
def f(edit, current, self, layout):
    if edit.name == "freeze":
        pass
    hints = {"root_bone": 1}
    x = current.root_bone
    self.bones = ""
    layout.prop(self, "weight")
    layout.prop(self, "bones")    # a kind's name: every edit's bones are drawn alike
    freeze.default_root()
    ob.pose.bones             # Blender's own attribute, not an option read
'''
    found = namings(source, names, option_fields)
    assert [f.split(": ", 1)[1] for f in found] == [
        "the import freeze", "the string 'freeze'", "the string 'root_bone'", "the option field current.root_bone",
        "the option field self.bones", "the string 'weight'", "the name freeze"], found
    assert namings('"""freeze"""\nx = ob.pose.bones\n', names, option_fields) == []


@pytest.mark.parametrize("path", sorted(p.relative_to(REPO).as_posix() for d in FRONT_ENDS
                                        for p in (REPO / d).glob("*.py")))
def test_no_front_end_module_names_an_edit(path):
    names, option_fields = edit_words()
    assert namings((REPO / path).read_text(), names, option_fields) == []
