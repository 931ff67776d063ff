"""Armature objects: the check that one is usable, its core Skeleton, and the armature an action belongs to."""
from __future__ import annotations

import re
from collections.abc import Iterable

import bpy
import numpy as np

from ..core import Skeleton
from ..core.errors import InputError
from . import compat


def not_an_armature(obj: bpy.types.Object) -> InputError:
    """The error for an object that is not an armature, naming what it is ("it is an empty")."""
    kind = obj.type.lower().replace("_", " ")
    return InputError(f"{obj.name!r} is not an armature (it is {'an' if kind[0] in 'aeiou' else 'a'} {kind})")


def require_armature(obj: bpy.types.Object | None) -> bpy.types.Object:
    """``obj``, checked to be an armature object with bones (else an InputError)."""
    if obj is None:
        raise InputError("no object given: select an armature")
    if obj.type != "ARMATURE":
        raise not_an_armature(obj)
    if len(obj.data.bones) == 0:
        raise InputError(f"armature {obj.name!r} has no bones")
    return obj


def skeleton_from_armature(obj: bpy.types.Object) -> Skeleton:
    """The armature's rest skeleton in armature space (bones' ``matrix_local``)."""
    require_armature(obj)
    bones = list(obj.data.bones)
    names = [b.name for b in bones]
    parents = [b.parent.name if b.parent else None for b in bones]
    rest = np.array([np.array(b.matrix_local) for b in bones], dtype=np.float64)
    return Skeleton.from_rest_global(
        names, parents, rest,
        inherit_rotation=[b.use_inherit_rotation for b in bones],
        inherit_scale=[b.inherit_scale for b in bones],
        local_location=[b.use_local_location for b in bones],
        connected=[b.use_connect for b in bones],
    )


def owner_armature(action: bpy.types.Action, default: bpy.types.Object | None,
                   candidates: Iterable[bpy.types.Object] | None = None) -> bpy.types.Object | None:
    """The armature an action belongs to (its rest pose defines the rotations).

    An armature playing it; else (4.4+) the armature its object slot is named after, looked
    for among ``candidates`` (e.g. the objects just appended with it, which Blender may have
    renamed ``Name.001``) or, without candidates, the file's objects; else ``default``.
    """
    pool = list(bpy.data.objects) if candidates is None else list(candidates)
    users = [o for o in pool if o.type == "ARMATURE" and o.animation_data and o.animation_data.action == action]
    if users:
        return default if default in users else users[0]
    if compat.HAS_SLOTS:
        for slot in action.slots:
            if not slot.identifier.startswith("OB") or slot.identifier == "OBSlot":
                continue
            named = [o for o in pool if o.type == "ARMATURE" and o != default
                     and _DUPLICATE_SUFFIX.sub("", o.name) == slot.identifier[2:]]
            if named:
                return named[0]
    return default


_DUPLICATE_SUFFIX = re.compile(r"\.\d{3}$")    # Blender's "Name.001" for a second ID of one name


WORLD_UP = np.array([0.0, 0.0, 1.0])
WORLD_FORWARD = np.array([0.0, -1.0, 0.0])   # Blender characters face -Y


def armature_axes(obj: bpy.types.Object) -> tuple:
    """(up, forward) unit vectors in the armature's space: the world's +Z and -Y through the object's
    matrix, so a Y-up (FBX, Mixamo) armature's up is its +Y."""
    inv = np.linalg.inv(np.array(obj.matrix_world)[:3, :3])
    up = inv @ WORLD_UP
    forward = inv @ WORLD_FORWARD
    up /= np.linalg.norm(up)
    forward = forward - (forward @ up) * up
    return up, forward / np.linalg.norm(forward)
