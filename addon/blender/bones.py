"""The bones an edit acts on: the selected ones, and named ones checked and expanded (any edit
with a bones option filled from the selection uses these)."""
from __future__ import annotations

from collections.abc import Iterable

import bpy

from ..core.errors import InputError
from . import compat


def selected_bones(obj: bpy.types.Object) -> tuple[str, ...]:
    """The armature's selected pose bones, in armature order."""
    return tuple(pb.name for pb in obj.pose.bones if compat.is_pose_bone_selected(pb))


def selection_problem(verb: str) -> str:
    """What an edit of the selected bones says when none are: "select the bones to freeze"."""
    return f"select the bones to {verb}"


def expand_bones(obj: bpy.types.Object, bones: Iterable[str], children: bool = False, verb: str = "edit") -> list[str]:
    """``bones`` (default: the selected ones; none: an InputError saying to select them to ``verb``) checked
    to be bones of ``obj``, with their children when ``children``, each once, in the order given."""
    bones = tuple(bones) or selected_bones(obj)
    if not bones:
        raise InputError(f"{selection_problem(verb)} (none are selected)")
    names = []
    for b in bones:
        if b not in obj.pose.bones:
            raise InputError(f"armature {obj.name!r} has no bone named {b!r}")
        names.append(b)
        if children:
            names.extend(c.name for c in obj.data.bones[b].children_recursive)
    return list(dict.fromkeys(names))
