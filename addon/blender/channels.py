"""Pose-bone channels as F-curves see them: data paths, array sizes, rotation properties, key enums.

Shared by the reader and the writer, with the shape of the channel values passed
between them (``ChannelValues``).
"""
from __future__ import annotations

import re
from typing import TypeAlias

import bpy
import numpy as np

# property -> number of array components, for the pose bone channels the reader knows
CHANNEL_SIZES: dict[str, int] = {"location": 3, "rotation_quaternion": 4, "rotation_euler": 3,
                                 "rotation_axis_angle": 4, "scale": 3}
ROTATION_PROPS: dict[str, str] = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}
_BONE_PATH = re.compile(r'^pose\.bones\["((?:[^"\\]|\\.)*)"\]\.(\w+)$')
_INTERP = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items
LINEAR = _INTERP["LINEAR"].value
CONSTANT = _INTERP["CONSTANT"].value

# {bone name: {data property: (N, k) values}}: channels in their own numbers (Euler angles,
# quaternion (w, x, y, z) or axis-angle components as stored), one row per frame
ChannelValues: TypeAlias = dict[str, dict[str, np.ndarray]]


def rotation_prop(mode: str) -> str:
    """The pose bone property that holds rotations in ``mode``."""
    return ROTATION_PROPS.get(mode, "rotation_euler")


def bone_name_from_path(path: str) -> tuple[str | None, str | None]:
    """(bone name, property) of a ``pose.bones["name"].prop`` data path, or (None, None)."""
    m = _BONE_PATH.match(path)
    if not m:
        return None, None
    return bpy.utils.unescape_identifier(m.group(1)), m.group(2)
