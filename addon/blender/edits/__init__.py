"""The edits on Blender data: the Blender half of each registered edit.

The registry is ``addon.core.edits.EDIT_NAMES`` (readable without bpy); each name has
a core module (``addon/core/edits/<name>.py``: its options, ``SPEC`` and core function)
and an adapter module here (its ``run``, hooks and ``EDIT`` entry). The CLI subcommand,
the operator, its sidebar panel, the menu entry and the JSON come from the entry.
"""
from __future__ import annotations

import importlib

from ...core.edits import EDIT_NAMES
from .base import ActionRef, Edit, EditContext, EditResult, Hint  # noqa: F401

EDITS: tuple[Edit, ...] = tuple(importlib.import_module(f"{__name__}.{name}").EDIT for name in EDIT_NAMES)


def edit_named(name: str) -> Edit:
    return next(e for e in EDITS if e.name == name)
