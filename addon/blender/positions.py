"""World positions of joints (bone heads) computed by the core's FK."""
from __future__ import annotations

import bpy
import numpy as np

from ..core import fk
from ..core import transforms as tf
from ..core.transforms import Vector3
from .read import ActionRead


def world_positions(obj: bpy.types.Object, read: ActionRead) -> Vector3:
    """(frames, joints, 3) bone heads in world space, joints in ``read.motion.skeleton`` order.

    The object's transform is its current ``matrix_world`` (object animation is not read).
    """
    m = read.motion
    g = fk.local2global(m.skeleton, m.rotations, m.locations, m.scales)
    return tf.transform_points(np.array(obj.matrix_world), fk.joint_positions(g))
