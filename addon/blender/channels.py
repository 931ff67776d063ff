"""Pose-bone channels as F-curves see them: data paths, array sizes, rotation properties, key enums.

Shared by the reader and the writer.
"""
from __future__ import annotations

import re

import bpy

# property -> number of array components, for the pose bone channels the reader knows
CHANNEL_SIZES = {"location": 3, "rotation_quaternion": 4, "rotation_euler": 3,
                 "rotation_axis_angle": 4, "scale": 3}
ROTATION_PROPS = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}
_BONE_PATH = re.compile(r'^pose\.bones\["((?:[^"\\]|\\.)*)"\]\.(\w+)$')
_INTERP = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items
LINEAR = _INTERP["LINEAR"].value
CONSTANT = _INTERP["CONSTANT"].value


def rotation_prop(mode: str) -> str:
    """The pose bone property that holds rotations in ``mode``."""
    return ROTATION_PROPS.get(mode, "rotation_euler")


def bone_name_from_path(path: str) -> tuple:
    """(bone name, property) of a ``pose.bones["name"].prop`` data path, or (None, None)."""
    m = _BONE_PATH.match(path)
    if not m:
        return None, None
    return bpy.utils.unescape_identifier(m.group(1)), m.group(2)
