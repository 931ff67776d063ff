"""BVH motion rows to the keys Blender's BVH importer writes, for every frame at once.

Blender's importer (``io_anim_bvh.import_bvh``) turns each frame of each joint into
bone-space values in a Python loop over frames, which is most of the cost of opening a
mocap take (about 1 s for 35 s at 120 fps). The host side (``addon.blender.bvh``) lets
Blender's own code parse the hierarchy and build the armature, and takes the per-frame
values from here. The formulas are the importer's, batched:

* location: ``R^-1 @ (p - h)`` with ``p`` the joint's position channels (scaled; a missing
  channel reads 0), ``h`` its rest offset from the parent (scaled) and ``R`` the bone's
  rest rotation (``Bone.matrix_local`` 3x3 before the importer's axis conversion);
* rotation: ``R^-1 @ E @ R`` with ``E`` the Euler rotation of the joint's rotation channels
  in the file's channel order, converted to the pose bone's Euler mode continuously from
  frame to frame, as ``Matrix.to_euler(mode, previous)`` does, starting from (0, 0, 0).

``R^-1`` is the inverse, not the transpose: the rest rotations of very short bones (finger
tips) are off orthonormal by up to 1e-4 in single precision, and the importer's inverse is
what makes the posed bone show the file's rotation (``R @ local @ R^-1 = E``).

Motion rows are one line per frame of whitespace-separated numbers.
"""
from __future__ import annotations

import io
import warnings

import numpy as np

from . import transforms as tf
from .arrays import Floats
from .transforms import EulerOrder, EulerRadians, Matrix3, Vector3

# Blender's importer keys index (x, y, z) position and rotation channels in this order.
POSITION, ROTATION = slice(0, 3), slice(3, 6)


def motion_rows(text: str, columns: int) -> Floats | None:
    """The motion rows (one line per frame) as an (F, columns) float array, or None when they
    are not a regular table of at least ``columns`` numbers per line, or there are none
    (then Blender's importer decides)."""
    if columns <= 0:
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)     # "input contained no data"
            rows = np.loadtxt(io.StringIO(text), dtype=np.float64, ndmin=2, comments=None)
    except ValueError:      # a ragged line or a word that is not a number
        return None
    if rows.shape[0] == 0 or rows.shape[1] < columns:
        return None
    return rows[:, :columns]    # the importer ignores numbers past the channels it declared


def channel_values(rows: Floats, channels: list[int] | tuple[int, ...]) -> Floats:
    """(F, 3) values of three channel indices into the rows; a channel that is -1 reads 0."""
    out = np.zeros((len(rows), 3))
    for axis, index in enumerate(channels):
        if index >= 0:
            out[:, axis] = rows[:, index]
    return out


def local_locations(positions: Vector3, rest_offset: Vector3, rest_rotation: Matrix3) -> Vector3:
    """(F, 3) bone-space locations of the position channels ``positions`` (scaled)."""
    inverse = np.linalg.inv(rest_rotation)
    return (np.asarray(positions) - rest_offset) @ inverse.T


def local_eulers(degrees: Floats, channel_order: EulerOrder, rest_rotation: Matrix3,
                 mode: EulerOrder) -> EulerRadians:
    """(F, 3) Euler angles in ``mode`` of the rotation channels ``degrees`` (x, y, z), whose
    rotation order in the file is ``channel_order`` (the order of the channel names, e.g.
    'ZXY' for "Zrotation Xrotation Yrotation", which applies Y first)."""
    rest = np.asarray(rest_rotation, dtype=np.float64)
    e = tf.euler_to_matrix(np.radians(degrees), channel_order[::-1])
    local = np.linalg.inv(rest) @ e @ rest
    return tf.euler_compatible_many(local[:, None], mode, np.zeros((1, 3)))[:, 0]
