"""Armature objects: the check that one is usable, its core Skeleton, and the armature an action belongs to."""
from __future__ import annotations

import bpy
import numpy as np

from ..core import Skeleton
from ..core.errors import InputError
from . import compat


def require_armature(obj: bpy.types.Object | None) -> bpy.types.Object:
    """``obj``, checked to be an armature object with bones (else an InputError)."""
    if obj is None:
        raise InputError("no object given: select an armature")
    if obj.type != "ARMATURE":
        raise InputError(f"{obj.name!r} is not an armature (it is a {obj.type.lower()})")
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


def owner_armature(action: bpy.types.Action, default: bpy.types.Object | None) -> bpy.types.Object | None:
    """The armature an action belongs to (its rest pose defines the rotations)."""
    users = [o for o in bpy.data.objects if o.type == "ARMATURE" and o.animation_data
             and o.animation_data.action == action]
    if users:
        return default if default in users else users[0]
    if compat.HAS_SLOTS:
        for slot in action.slots:
            ob = bpy.data.objects.get(slot.identifier[2:])
            if ob is not None and ob.type == "ARMATURE" and slot.identifier.startswith("OB") and ob != default \
                    and slot.identifier != "OBSlot":
                return ob
    return default
