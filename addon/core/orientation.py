"""Skeleton-space orientations of joints, shared by the edits that hold or transfer them.

A joint's world orientation is measured from its rest orientation, in skeleton axes:
``W_j = R(G_j) @ R(B_j)^-1`` with G the posed and B the rest transform (both in
skeleton space), so the rest pose has W = identity. Quaternions are w-first.

``R`` is the polar rotation (``transforms.polar_rotation``), not the columns normalised:
rest matrices from importers are off by up to 1e-5, and only the polar rotation satisfies
``R(M @ Q) = R(M) @ Q`` for a rotation Q exactly, which is what solving a basis for a
wanted orientation (``basis_for_world``) relies on.

Up and forward default to Blender's character convention (+Z up, facing -Y) in
skeleton space.
"""
from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from . import fk
from . import transforms as tf
from .motion import Motion
from .skeleton import Skeleton
from .transforms import Matrix4, QuatWXYZ, Vector3

FORWARD: Vector3 = np.array([0.0, -1.0, 0.0])  # Blender characters face -Y
UP: Vector3 = np.array([0.0, 0.0, 1.0])


def world_rotations_of_poses(poses: Matrix4, rest_rot_wxyz: QuatWXYZ) -> QuatWXYZ:
    """W_j = R(G_j) @ R(B_j)^-1 as quaternions: (..., 4, 4) poses and (..., 4) rests to (..., 4)."""
    return tf.quat_multiply(tf.polar_to_quat(poses[..., :3, :3]), tf.quat_conjugate(rest_rot_wxyz))


def world_rotations(motion: Motion, joints: Iterable[int] | None = None) -> QuatWXYZ:
    """Skeleton-space rotations from rest, W_j = R(G_j) R(B_j)^-1: (F, J, 4), or (F, K, 4) for ``joints``."""
    sk = motion.skeleton
    ids = list(range(sk.n_joints)) if joints is None else list(joints)
    g = fk.local2global(sk, motion.rotations, motion.locations, motion.scales, joints=ids)
    return world_rotations_of_poses(g, rest_rotations(sk)[ids])


def rest_rotations(sk: Skeleton) -> QuatWXYZ:
    """(J, 4) the joints' rest orientations in skeleton space, R(B_j) (polar rotations)."""
    return tf.polar_to_quat(sk.rest_global[:, :3, :3])


def basis_for_world(sk: Skeleton, j: int, parent_pose: Matrix4 | None, want_world_wxyz: QuatWXYZ,
                    rest_rot_wxyz: QuatWXYZ) -> QuatWXYZ:
    """Basis rotations of joint j that give it skeleton-space rotations ``want_world_wxyz`` (F, 4).

    Its pose rotation is R(rotscale) R(basis) and W = pose rotation R(B)^-1, hence
    R(basis) = R(rotscale)^-1 W R(B); ``parent_pose`` (F, 4, 4) is None for a root. Exact when
    the rotscale is a rotation times a uniform scale, up to how far it is from one (a rest matrix
    off by 1e-5 costs nothing: R is the polar rotation); a sheared one has no orientation to hold.
    """
    rotscale = fk.rotscale_from_parent(sk, j, parent_pose)
    q_rs = tf.polar_to_quat(rotscale[..., :3, :3])
    q = tf.quat_multiply(tf.quat_multiply(tf.quat_conjugate(q_rs), want_world_wxyz), rest_rot_wxyz)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def mean_rotation(q_wxyz: QuatWXYZ) -> QuatWXYZ:
    """Mean of clustered rotations (N, 4): sign-aligned to the first, summed, normalised."""
    q = tf.quat_normalize(q_wxyz)
    aligned = np.where((q @ q[0] < 0)[:, None], -q, q)
    return tf.quat_normalize(aligned.sum(axis=0))


def heading_quat(w_wxyz: QuatWXYZ, up: Vector3 = UP, forward: Vector3 = FORWARD) -> QuatWXYZ:
    """Rotation about ``up`` that takes ``forward`` to w's forward projected on the ground."""
    up = np.asarray(up, float)
    fwd = tf.transform_vectors(tf.make_transform(tf.quat_to_matrix(w_wxyz)), forward)
    fwd = fwd - (fwd @ up)[..., None] * up
    ref = forward - (forward @ up) * up
    side = np.cross(up, ref)
    angle = np.arctan2(fwd @ side, fwd @ ref)
    return tf.axis_angle_to_quat(np.concatenate([angle[..., None], np.broadcast_to(up, angle.shape + (3,))], -1))
