"""Skeleton-level edits of Motions, one module each: its options, ``SPEC`` and core function.

Inputs are never modified. Each module declares its edit's options and words (``SPEC``,
``addon.core.edit.EditSpec``): the one place the CLI, operators and panels are generated
from. ``EDIT_NAMES`` is the registry: adding an edit is ``addon/core/edits/<name>.py``,
``addon/blender/edits/<name>.py`` and its name here.
"""
from __future__ import annotations

import importlib

from ..edit import EditSpec

# The registry, in menu order: one line per edit.
EDIT_NAMES = (
    "resample",
    "freeze",
    "splice",
    "transition",
    "blend",
    "footlock",
    "terrain",
    "reach",
    "loop",
    "mirror",
)


def specs() -> tuple[EditSpec, ...]:
    """Every registered edit's SPEC, in registry order (imports no bpy)."""
    return tuple(importlib.import_module(f"{__name__}.{name}").SPEC for name in EDIT_NAMES)


def spec_named(name: str) -> EditSpec | None:
    return next((s for s in specs() if s.name == name), None)
