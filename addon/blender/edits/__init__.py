"""The edits on Blender data, and their registry.

Adding an edit: a core module (``addon/core/edits/<name>.py``: its options
dataclass and ``f(motion, ...) -> Motion``), an adapter module here (its ``run``
and ``EDIT`` entry), one line in ``EDITS``, and its tests. The CLI subcommand, the
operator, its sidebar panel, the menu entry and the JSON come from the entry.
"""
from __future__ import annotations

from . import blend, freeze, resample, splice, transition
from .base import ActionRef, Edit, EditContext, EditResult  # noqa: F401

EDITS = (resample.EDIT, freeze.EDIT, splice.EDIT, transition.EDIT, blend.EDIT)


def edit_named(name: str) -> Edit:
    return next(e for e in EDITS if e.name == name)
