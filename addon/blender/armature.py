"""Armature objects to core Skeletons."""
from __future__ import annotations

import numpy as np

from ..core import Skeleton
from ..core.errors import InputError


def require_armature(obj):
    if obj is None:
        raise InputError("no object given: select an armature")
    if obj.type != "ARMATURE":
        raise InputError(f"{obj.name!r} is not an armature (it is a {obj.type.lower()})")
    if len(obj.data.bones) == 0:
        raise InputError(f"armature {obj.name!r} has no bones")
    return obj


def skeleton_from_armature(obj):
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
