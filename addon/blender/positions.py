"""World positions of joints (bone heads) computed by the core's FK."""
from __future__ import annotations

import bpy
import numpy as np

from ..core import fk
from ..core.motion import Motion
from ..core import transforms as tf
from ..core.transforms import Vector3
from .read import ActionRead


def world_positions(obj: bpy.types.Object, read: ActionRead) -> Vector3:
    """(frames, joints, 3) bone heads in world space, joints in ``read.motion.skeleton`` order.

    The object's transform is its current ``matrix_world`` (object animation is not read).
    """
    return motion_world_positions(obj, read.motion)


def motion_world_positions(obj: bpy.types.Object, motion: Motion) -> Vector3:
    """(frames, joints, 3) bone heads of ``motion`` placed by ``obj``'s current ``matrix_world``."""
    g = fk.local2global(motion.skeleton, motion.rotations, motion.locations, motion.scales)
    return tf.transform_points(np.array(obj.matrix_world), fk.joint_positions(g))
