"""Motion of one skeleton played by another with the same joint names but other rests.

Rotations are transferred so that each joint's rotation relative to its parent
*in skeleton axes* is kept. With B the rest rotation and R the basis rotation,
``L_j = B_j R_j B_j^-1`` (``= W_parent^-1 W_j`` with ``W = R(G) R(B)^-1``), so the other
skeleton's basis is ``R'_j = B'_j^-1 B_j R_j B_j^-1 B'_j``; locations turn by the same
``B'^-1 B``. Splice and transition use it for clips of two imports of one rig.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import transforms as tf
from .arrays import Floats, einsum
from .errors import InputError
from .motion import Motion, constant_channel, is_constant
from .skeleton import Skeleton
from .transforms import Matrix3, QuatWXYZ, Vector3


def rest_change(sk_to: Skeleton, ids_to: Sequence[int], sk_from: Skeleton,
                ids_from: Sequence[int]) -> QuatWXYZ | None:
    """(K, 4) quaternions B_to^-1 B_from per joint pair, or None when the rests agree."""
    b_to = sk_to.rest_global[list(ids_to), :3, :3]
    b_from = sk_from.rest_global[list(ids_from), :3, :3]
    if np.array_equal(b_to, b_from):
        return None
    return tf.rotation_to_quat(np.swapaxes(b_to, -1, -2) @ b_from)


def convert(rotations: QuatWXYZ, locations: Vector3, change: QuatWXYZ | None) -> tuple[QuatWXYZ, Vector3]:
    """(F, K, 4) rotations and (F, K, 3) locations expressed in the other rests (``rest_change``)."""
    if change is None:
        return rotations, locations
    rotations = tf.quat_multiply(tf.quat_multiply(change, rotations), tf.quat_conjugate(change))
    return rotations, per_joint_matrix(tf.quat_to_matrix(change), locations)


def per_joint_matrix(m: Floats, v: Vector3) -> Vector3:
    """(J, 3, 3) matrices applied to (F, J, 3) vectors, joint by joint (constant channels stay constant)."""
    if is_constant(v):
        return constant_channel(einsum("jab,jb->ja", m, v[0]), len(v))
    return einsum("jab,fjb->fja", m, v)


def onto_skeleton(motion: Motion, skeleton: Skeleton) -> Motion:
    """``motion`` played by ``skeleton``: joints with a name in both take its channels (converted
    to ``skeleton``'s rests); the others hold the rest pose. Constant channels stay constant."""
    shared = [j for j, name in enumerate(skeleton.names) if name in motion.skeleton]
    if not shared:
        raise InputError("the two armatures have no bones in common")
    src = [motion.skeleton.index(skeleton.names[j]) for j in shared]
    rot, loc = convert(_gather(motion.rotations, src), _gather(motion.locations, src),
                       rest_change(skeleton, shared, motion.skeleton, src))
    loc = _located_as_played(loc, skeleton, shared, motion, src)
    n, jn = motion.n_frames, skeleton.n_joints
    return Motion(skeleton, motion.fps, _place(rot, shared, n, jn, (1.0, 0.0, 0.0, 0.0)),
                  _place(loc, shared, n, jn, (0.0, 0.0, 0.0)),
                  _place(_gather(motion.scales, src), shared, n, jn, (1.0, 1.0, 1.0)), motion.start_time)


def _located_as_played(loc: Vector3, sk_to: Skeleton, ids_to: list[int], motion: Motion,
                       ids_from: list[int]) -> Vector3:
    """``loc`` with the located joints' (a location channel not zero on every frame, not connected) put
    where ``motion`` plays them: the same offset from the parent, in the parent's rest axes (skeleton
    axes), whatever each skeleton's rest offset (two BVH takes whose pelvis OFFSET differs play the same
    pelvis position; carried relative to their own rests they would differ by the OFFSETs' difference)."""
    sk_from = motion.skeleton
    located = [k for k, jf in enumerate(ids_from) if not sk_from.connected[jf]
               and not sk_to.connected[ids_to[k]] and np.any(_gather(motion.locations, [jf]) != 0.0)]
    if not located:
        return loc
    loc = np.array(loc)
    for k in located:
        parent_offset = _offset_in_parent_axes(sk_from, ids_from[k], motion.locations[:, ids_from[k]])
        loc[:, k] = _location_for_offset(sk_to, ids_to[k], parent_offset)
    return loc


def _location_frame(sk: Skeleton, j: int) -> tuple[Matrix3, Vector3, Matrix3]:
    """(A, b, P): a joint's offset from its parent in the parent's local axes is ``A @ location + b``;
    P (3x3) turns the parent's local axes into skeleton axes (its rest rotation; identity for a root)."""
    offs = sk.rest_local2parent[j]
    a: Matrix3 = offs[:3, :3] if sk.local_location[j] else np.eye(3)
    p = sk.parents[j]
    turn: Matrix3 = sk.rest_global[p, :3, :3] if p >= 0 else np.eye(3)
    return a, offs[:3, 3], turn


def _offset_in_parent_axes(sk: Skeleton, j: int, locations: Vector3) -> Vector3:
    """(F, 3) joint j's offset from its parent, in skeleton axes turned by the parent's rest."""
    a, b, turn = _location_frame(sk, j)
    return (np.asarray(locations, float) @ a.T + b) @ turn.T


def _location_for_offset(sk: Skeleton, j: int, offset: Vector3) -> Vector3:
    """(F, 3) the locations of joint j that give it ``offset`` (``_offset_in_parent_axes``)."""
    a, b, turn = _location_frame(sk, j)
    return (offset @ turn - b) @ np.linalg.inv(a).T


def _gather(a: Floats, ids: list[int]) -> Floats:
    """a[:, ids] (joints on axis 1); a constant channel stays a constant view, all joints in order stay a."""
    if ids == list(range(a.shape[1])):
        return a
    return constant_channel(a[0, ids], len(a)) if is_constant(a) else a[:, ids]


def _place(values: Floats, ids: list[int], n: int, n_joints: int, fill: tuple[float, ...]) -> Floats:
    """(n, n_joints, k) with ``values`` at joints ``ids`` and ``fill`` elsewhere."""
    if ids == list(range(n_joints)):
        return values
    if is_constant(values):
        row = np.empty((n_joints, values.shape[-1]))
        row[...] = fill
        row[ids] = values[0]
        return constant_channel(row, n)
    out = np.empty((n, n_joints, values.shape[-1]))
    out[...] = fill
    out[:, ids] = values
    return out
