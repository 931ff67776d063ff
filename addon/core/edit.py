"""What an edit is, readable without bpy: its name, its options and the words front ends show.

Each edit's core module (``addon.core.edits.<name>``) declares its ``SPEC``; the registry
(``addon.core.edits.EDIT_NAMES``) lists them in menu order. The CLI's parser and ``--help``
are built from these alone; the bpy adapter (``addon.blender.edits``) adds what runs the
edit on Blender data and the hooks the front ends call.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .options import Options


@dataclass(frozen=True)
class Details:
    """The typed part of an edit's result that only this edit has (its own ``--json`` keys, in
    declaration order): each edit subclasses it, one field per key."""

    def to_json(self) -> dict[str, object]:
        return {name: getattr(self, name) for name in self.__dataclass_fields__}


@dataclass(frozen=True)
class EditSpec:
    """One edit as every front end names it."""
    name: str                       # CLI command, JSON "command", settings group (scene.motion_toolkit.<name>)
    options: type[Options]          # its options dataclass
    label: str                      # operator and panel title
    description: str                # operator tooltip, CLI help
    operator: str                   # bl_idname suffix: bpy.ops.motion.<operator>
    icon: str = "NONE"
    button: str = ""                # the panel button's text (default: the label)
    verb: str = ""                  # what it does to the selection: "Select the bones to <verb>" (default: name)
    summary: Callable[[Any], str] | None = None      # what a run with its options will do (the button's tooltip)

    def summarise(self, options: Options | None) -> str:
        """The tooltip's first line for ``options`` (the description when there is no summary)."""
        if options is None or self.summary is None:
            return self.description
        return self.summary(options)
