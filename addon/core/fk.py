"""Forward kinematics: local channels to skeleton-space transforms, batched over frames.

A joint's local transform is ``basis = [R(q) @ diag(scale), location; 0 1]`` (Blender's
``matrix_basis``). With default inheritance, ``G_j = G_parent @ rest_local2parent_j @ basis_j``
(``G_root = rest_local2parent_root @ basis_root``). The other Blender bone options
(inherit_scale modes, hinge, local location off, connected) follow
``BKE_bone_parent_transform_calc_from_matrices`` in Blender's armature.cc exactly.

The loop runs over joints in parent-first order; every step is vectorised over the
leading (frames) dimensions.
"""
from __future__ import annotations

import numpy as np

from . import transforms as tf

_FLT_EPSILON = 1.1920928955078125e-07


def basis_matrices(rotations, locations=None, scales=None):
    """(..., 4) quaternions, (..., 3) locations and scales to (..., 4, 4) basis matrices."""
    r = tf.quat_to_matrix(rotations)
    out = np.zeros(r.shape[:-2] + (4, 4))
    out[..., :3, :3] = r if scales is None else r * np.asarray(scales, float)[..., None, :]
    if locations is not None:
        out[..., :3, 3] = locations
    out[..., 3, 3] = 1.0
    return out


def local2global(skeleton, rotations, locations=None, scales=None):
    """Skeleton-space transforms of every joint: (..., J, 4, 4).

    ``rotations`` (..., J, 4) w-first quaternions (normalised here), ``locations`` and
    ``scales`` (..., J, 3) or None (zero / one). Locations of connected joints are ignored.
    """
    rotations = np.asarray(rotations, dtype=np.float64)
    n = skeleton.n_joints
    if rotations.shape[-2:] != (n, 4):
        raise ValueError(f"rotations must have shape (..., {n}, 4), got {rotations.shape}")
    batch = rotations.shape[:-2]
    for name, arr in (("locations", locations), ("scales", scales)):
        if arr is not None and np.shape(arr) != batch + (n, 3):
            raise ValueError(f"{name} must have shape {batch + (n, 3)}, got {np.shape(arr)}")
    if locations is not None and skeleton.connected.any():
        locations = np.where(skeleton.connected[:, None], 0.0, locations)
    basis = basis_matrices(rotations, locations, scales)
    if skeleton.is_default_inheritance:
        return _chain_default(skeleton, basis)
    return _chain_blender(skeleton, basis)


def _chain_default(skeleton, basis):
    local = skeleton.rest_local2parent @ basis  # broadcasts (J,4,4) over the batch
    out = np.empty_like(local)
    for j, p in enumerate(skeleton.parents):
        out[..., j, :, :] = local[..., j, :, :] if p < 0 else out[..., p, :, :] @ local[..., j, :, :]
    return out


def _chain_blender(skeleton, basis):
    out = np.empty_like(basis)
    rest_global = skeleton.rest_global
    for j, p in enumerate(skeleton.parents):
        offs = skeleton.rest_local2parent[j]
        b = basis[..., j, :, :]
        if p < 0:
            rotscale, loc_mat, post = offs, offs, None
            if not skeleton.local_location[j]:
                loc_mat = tf.make_transform(None, offs[:3, 3])
        else:
            rotscale, loc_mat, post = _parent_transform(
                out[..., p, :, :], rest_global[p], offs, bool(skeleton.inherit_rotation[j]),
                skeleton.inherit_scale[j], bool(skeleton.local_location[j]))
        pose = np.matmul(rotscale, b)
        pose[..., :3, 3] = np.einsum("...ij,...j->...i", loc_mat[..., :3, :3], b[..., :3, 3]) + loc_mat[..., :3, 3]
        if post is not None:
            pose[..., :3, :3] *= post[..., None, :]
        out[..., j, :, :] = pose
    return out


def rotscale_from_parent(skeleton, j, parent_pose):
    """Blender's rotscale matrix of joint j: its pose is ``rotscale @ basis`` (rotation part).

    ``parent_pose`` (..., 4, 4) is the parent's skeleton-space pose (ignored for roots).
    """
    p = skeleton.parents[j]
    offs = skeleton.rest_local2parent[j]
    if p < 0:
        return np.broadcast_to(offs, np.shape(parent_pose)[:-2] + (4, 4)) if parent_pose is not None else offs
    return _parent_transform(parent_pose, skeleton.rest_global[p], offs, bool(skeleton.inherit_rotation[j]),
                             skeleton.inherit_scale[j], bool(skeleton.local_location[j]))[0]


def _parent_transform(parent_pose, parent_rest, offs, use_rotation, scale_mode, local_location):
    """Blender's rotscale and location matrices for a child bone (and its post-scale)."""
    full = use_rotation and scale_mode == "FULL"
    post = None
    if full:
        rotscale = parent_pose @ offs
    else:
        if use_rotation:
            t = parent_pose.copy()
            if scale_mode in ("NONE", "AVERAGE"):
                t = orthogonalize_stable(t, normalize=True)
            elif scale_mode == "ALIGNED":
                t = orthogonalize_stable(t, normalize=False)
                post = np.linalg.norm(t[..., :3, :3], axis=-2)
                t[..., :3, :3] /= np.where(post == 0, 1.0, post)[..., None, :]
            elif scale_mode == "NONE_LEGACY":
                n = np.linalg.norm(t[..., :3, :3], axis=-2)
                t[..., :3, :3] /= np.where(n == 0, 1.0, n)[..., None, :]
        else:
            t = np.broadcast_to(parent_rest, parent_pose.shape).copy()
            if scale_mode == "FULL":
                t[..., :3, :3] *= np.linalg.norm(parent_pose[..., :3, :3], axis=-2)[..., None, :]
            elif scale_mode == "FIX_SHEAR":
                t[..., :3, :3] *= size_fix_shear(parent_pose)[..., None, :]
            elif scale_mode == "ALIGNED":
                post = size_fix_shear(parent_pose)
        if scale_mode == "AVERAGE":
            t[..., :3, :3] *= np.cbrt(np.abs(np.linalg.det(parent_pose[..., :3, :3])))[..., None, None]
        rotscale = t @ offs
        if scale_mode == "FIX_SHEAR":
            rotscale = orthogonalize_stable(rotscale, normalize=False)
    if not local_location:
        loc_mat = parent_pose.copy()
        loc_mat[..., :3, 3] = tf.transform_points(parent_pose, offs[:3, 3])
    elif not full:
        loc_mat = parent_pose @ offs
    else:
        loc_mat = rotscale
    return rotscale, loc_mat, post


def size_fix_shear(m):
    """Blender's mat4_to_size_fix_shear: column lengths scaled to the true volume."""
    m3 = m[..., :3, :3]
    size = np.linalg.norm(m3, axis=-2)
    prod = np.prod(size, axis=-1)
    vol = np.abs(np.linalg.det(m3))
    fac = np.cbrt(np.divide(vol, prod, out=np.ones_like(prod), where=prod > 0))
    return size * fac[..., None]


def orthogonalize_stable(m, normalize):
    """Blender's orthogonalize_m4_stable(m, axis=Y): remove shear, keep the Y axis."""
    m = np.array(m, dtype=np.float64, copy=True)
    v1, v2, v3 = m[..., :3, 1], m[..., :3, 0], m[..., :3, 2]
    len_sq = np.sum(v1 * v1, axis=-1, keepdims=True)
    ok = len_sq > 0
    safe = np.where(ok, len_sq, 1.0)
    v2 = np.where(ok, v2 - v1 * (np.sum(v2 * v1, -1, keepdims=True) / safe), v2)
    v3 = np.where(ok, v3 - v1 * (np.sum(v3 * v1, -1, keepdims=True) / safe), v3)
    if normalize:
        v1 = np.where(ok, v1 / np.sqrt(safe), v1)
    len2 = np.linalg.norm(v2, axis=-1, keepdims=True)
    len3 = np.linalg.norm(v3, axis=-1, keepdims=True)
    n2 = v2 / np.where(len2 == 0, 1.0, len2)
    n3 = v3 / np.where(len3 == 0, 1.0, len3)
    c = np.sum(n2 * n3, axis=-1, keepdims=True)
    fix = (np.abs(c) > 1e-4) & (np.abs(c) < 1.0 - _FLT_EPSILON)
    angle = np.arccos(np.clip(c, -1.0, 1.0))
    target = angle + (np.pi / 2 - angle) / 2
    m2 = n2 - n3 * c
    m2_len = np.linalg.norm(m2, axis=-1, keepdims=True)
    m2 = m2 * (np.sin(target) / np.where(m2_len == 0, 1.0, m2_len)) + n3 * np.cos(target)
    m3 = np.cross(np.cross(m2, n3), m2)
    m3 = m3 / np.linalg.norm(np.where(fix, m3, 1.0), axis=-1, keepdims=True)
    if normalize:
        v2, v3 = np.where(fix, m2, n2), np.where(fix, m3, n3)
    else:
        scale = np.sqrt(np.sin(angle))
        v2 = np.where(fix, m2 * len2 * scale, v2)
        v3 = np.where(fix, m3 * len3 * scale, v3)
    m[..., :3, 1], m[..., :3, 0], m[..., :3, 2] = v1, v2, v3
    return m


def joint_positions(global_transforms):
    """Origins of (..., 4, 4) transforms: (..., 3)."""
    return np.asarray(global_transforms)[..., :3, 3].copy()


def point_in_other_frame(global_transforms, point, from_joint, to_joint):
    """Coordinates in ``to_joint``'s frame of ``point`` given in ``from_joint``'s frame.

    ``global_transforms`` (..., J, 4, 4) from ``local2global``; either joint may be
    None for the skeleton's own space. Uses the inverse chain ``G_to^-1 @ G_from``.
    """
    g = np.asarray(global_transforms, dtype=np.float64)
    eye = np.broadcast_to(np.eye(4), g.shape[:-3] + (4, 4))
    g_from = eye if from_joint is None else g[..., from_joint, :, :]
    g_to = eye if to_joint is None else g[..., to_joint, :, :]
    return tf.transform_points(tf.affine_inverse(g_to) @ g_from, point)
