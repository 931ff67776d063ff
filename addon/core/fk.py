"""Forward kinematics: local channels to skeleton-space transforms, batched over frames.

A joint's local transform is ``basis = [R(q) @ diag(scale), location; 0 1]`` (Blender's
``matrix_basis``). With default inheritance, ``G_j = G_parent @ rest_local2parent_j @ basis_j``
(``G_root = rest_local2parent_root @ basis_root``). The other Blender bone options
(inherit_scale modes, hinge, local location off, connected) follow
``BKE_bone_parent_transform_calc_from_matrices`` in Blender's armature.cc exactly.

The loop runs over joints in parent-first order; every step is vectorised over the
leading (frames) dimensions. With default inheritance the frames are processed in
cache-sized blocks, joint-major inside a block, so a long take costs about 0.1 us per
joint and frame instead of being bound by memory traffic on (frames, joints, 4, 4) arrays.
"""
from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from . import transforms as tf
from .arrays import Bools, cross, einsum
from .motion import is_constant
from .skeleton import Skeleton
from .transforms import Matrix4, QuatWXYZ, Vector3

_FLT_EPSILON = 1.1920928955078125e-07


def basis_matrices(rotations: QuatWXYZ, locations: Vector3 | None = None,
                   scales: Vector3 | None = None) -> Matrix4:
    """(..., 4) quaternions, (..., 3) locations and scales to (..., 4, 4) basis matrices."""
    rotations = np.asarray(rotations, dtype=np.float64)
    out = np.empty(rotations.shape[:-1] + (4, 4))
    shape = out.shape[:-2]
    locations = None if locations is None else np.broadcast_to(np.asarray(locations, float), shape + (3,))
    scales = None if scales is None else np.broadcast_to(np.asarray(scales, float), shape + (3,))
    if out.ndim == 2:
        _basis_block(out, rotations, locations, scales)
        return out
    return _by_blocks(out, rotations, locations, scales)


def _by_blocks(out: Matrix4, rotations: QuatWXYZ, locations: Vector3 | None,
               scales: Vector3 | None) -> Matrix4:
    """``_basis_block`` over blocks of the leading axis (about _BLOCK matrices each)."""
    n = out.shape[0]
    step = max(1, _BLOCK // max(1, int(np.prod(out.shape[1:-2], dtype=np.int64))))
    for a in range(0, n, step):
        e = min(n, a + step)
        _basis_block(out[a:e], rotations[a:e], None if locations is None else locations[a:e],
                     None if scales is None else scales[a:e])
    return out


_BLOCK = 1 << 13   # joint-frames per block (about 1 MB of 4x4 matrices)


def _basis_block(out: Matrix4, q: QuatWXYZ, locations: Vector3 | None, scales: Vector3 | None,
                 constant_part: bool = True) -> None:
    """Write [R(q) @ diag(scale), location; 0 0 0 1] into ``out`` (..., 4, 4).

    ``constant_part=False`` leaves the bottom row (and, without locations, the
    translation column) as they are, for a buffer that already holds them.
    """
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    n2 = w * w + x * x + y * y + z * z
    if np.any(n2 == 0):
        raise ValueError("cannot normalize a zero quaternion")
    s = 2.0 / n2               # normalises: R(q / |q|) without dividing every component
    xs, ys, zs = x * s, y * s, z * s
    wx, wy, wz = w * xs, w * ys, w * zs
    xx, xy, xz = x * xs, x * ys, x * zs
    yy, yz, zz = y * ys, y * zs, z * zs
    out[..., 0, 0] = 1.0 - (yy + zz)
    out[..., 0, 1] = xy - wz
    out[..., 0, 2] = xz + wy
    out[..., 1, 0] = xy + wz
    out[..., 1, 1] = 1.0 - (xx + zz)
    out[..., 1, 2] = yz - wx
    out[..., 2, 0] = xz - wy
    out[..., 2, 1] = yz + wx
    out[..., 2, 2] = 1.0 - (xx + yy)
    if scales is not None:
        for c in range(3):
            out[..., :3, c] *= scales[..., c, None]
    if locations is not None:
        for r in range(3):
            out[..., r, 3] = locations[..., r]
    elif constant_part:
        out[..., :3, 3] = 0.0
    if constant_part:
        out[..., 3, :3] = 0.0
        out[..., 3, 3] = 1.0


def local2global(skeleton: Skeleton, rotations: QuatWXYZ, locations: Vector3 | None = None,
                 scales: Vector3 | None = None, joints: Iterable[int] | None = None,
                 out: Matrix4 | None = None) -> Matrix4:
    """Skeleton-space transforms of every joint: (..., J, 4, 4).

    ``rotations`` (..., J, 4) w-first quaternions (normalised here), ``locations`` and
    ``scales`` (..., J, 3) or None (zero / one). Locations of connected joints are ignored.
    ``joints`` (ids) keeps only those joints: (..., len(joints), 4, 4). Frames are then
    processed in blocks, so the other joints' transforms are never all stored at once.
    ``out``: a C-contiguous float64 array of the result's shape to write into (reusing
    one across calls saves allocating, and first touching, a large array each time).
    """
    rotations = np.asarray(rotations, dtype=np.float64)
    keep = _kept_joints(skeleton, rotations, locations, scales, joints)
    n = skeleton.n_joints
    out = _result_array(out, rotations.shape[:-2] + (len(keep), 4, 4))
    result = out.reshape((-1, len(keep), 4, 4))
    q = rotations.reshape((-1, n, 4))
    loc = None if locations is None else np.asarray(locations, dtype=np.float64).reshape((-1, n, 3))
    scl = None if scales is None else np.asarray(scales, dtype=np.float64).reshape((-1, n, 3))
    if skeleton.is_default_inheritance:
        _fk_default(skeleton, q, loc, scl, keep, result)
    elif joints is None:
        result[...] = _fk_blender(skeleton, q, loc, scl)
    else:
        _fk_blender_blocks(skeleton, q, loc, scl, keep, result)
    return out


def _kept_joints(skeleton: Skeleton, rotations: QuatWXYZ, locations: Vector3 | None,
                 scales: Vector3 | None, joints: Iterable[int] | None) -> list[int]:
    """The ids of the joints to return, after checking the channels' shapes and the ids."""
    n = skeleton.n_joints
    if rotations.shape[-2:] != (n, 4):
        raise ValueError(f"rotations must have shape (..., {n}, 4), got {rotations.shape}")
    batch = rotations.shape[:-2]
    for name, arr in (("locations", locations), ("scales", scales)):
        if arr is not None and np.shape(arr) != batch + (n, 3):
            raise ValueError(f"{name} must have shape {batch + (n, 3)}, got {np.shape(arr)}")
    keep = list(range(n)) if joints is None else [int(j) for j in joints]
    if any(not 0 <= j < n for j in keep):
        raise ValueError(f"joint ids must be in 0..{n - 1}, got {joints}")
    return keep


def _result_array(out: Matrix4 | None, shape: tuple[int, ...]) -> Matrix4:
    """A new array of ``shape``, or ``out`` once checked to be a C-contiguous float64 one of it."""
    if out is None:
        return np.empty(shape)
    if out.shape != shape or out.dtype != np.float64 or not out.flags.c_contiguous:
        raise ValueError(f"out must be a C-contiguous float64 array of shape {shape}, "
                         f"got {out.dtype} {out.shape}")
    return out


def _drop_connected(loc: Vector3 | None, connected: Bools) -> Vector3 | None:
    """Locations (..., J, 3) with the connected joints' set to zero (Blender ignores them)."""
    if loc is not None and connected.any():
        loc = np.where(connected[:, None], 0.0, loc)
    return loc


def _fk_blender(skeleton: Skeleton, q: QuatWXYZ, loc: Vector3 | None, scl: Vector3 | None) -> Matrix4:
    """Every Blender inheritance option: whole (frames, J, 4, 4) arrays, joint by joint."""
    return _chain_blender(skeleton, basis_matrices(q, _drop_connected(loc, skeleton.connected), scl))


def _fk_blender_blocks(skeleton: Skeleton, q: QuatWXYZ, loc: Vector3 | None, scl: Vector3 | None,
                       keep: list[int], out: Matrix4) -> None:
    """``_fk_blender`` in blocks of frames, the ``keep`` joints of each copied to ``out`` (frames, K, 4, 4)."""
    step = max(1, _BLOCK // skeleton.n_joints)
    for a in range(0, q.shape[0], step):
        e = a + step
        out[a:e] = _fk_blender(skeleton, q[a:e], None if loc is None else loc[a:e],
                               None if scl is None else scl[a:e])[:, keep]


_BLOCK_ITEM = np.dtype((np.void, 16 * 8))   # one 4x4 float64 matrix as a single item


def _fk_default(skeleton: Skeleton, q: QuatWXYZ, loc: Vector3 | None, scl: Vector3 | None,
                keep: list[int], out: Matrix4) -> None:
    """``G_j = G_parent @ rest_local2parent_j @ basis_j``, blocks of frames, joint-major inside.

    Per block: the basis matrices written joint-major, (J, frames, 4, 4), so that every
    joint's matrices are contiguous; ``rest @ basis``; the parent-first chain of matmuls;
    the kept joints copied to ``out`` (frames, K, 4, 4) as one 128-byte item per matrix.
    """
    n = skeleton.n_joints
    f = q.shape[0]
    if scl is not None and np.all(scl[:1] == 1.0) and (is_constant(scl) or np.all(scl == 1.0)):
        scl = None                       # R @ diag(1) == R: skip the multiply
    out_items = out.reshape(f, len(keep), 16).view(_BLOCK_ITEM)[..., 0]   # (F, K) matrices as items
    chain = _with_ancestors(skeleton, keep)
    rest = skeleton.rest_local2parent[chain, None]      # (J, 1, 4, 4)
    connected = skeleton.connected[chain]
    if len(chain) < n:      # only the kept joints' chains: a root's transform needs no other joint's
        q = q[:, chain]
        loc = None if loc is None else loc[:, chain]
        scl = None if scl is None else scl[:, chain]
        keep = [chain.index(j) for j in keep]
        n = len(chain)
    parents = [chain.index(p) if p >= 0 else -1 for p in skeleton.parents[chain].tolist()]
    keep_all = keep == list(range(n))
    step = max(1, _BLOCK // n)
    buf = np.zeros((n, min(step, max(f, 1)), 4, 4))    # joint-major basis of one block
    buf[..., 3, 3] = 1.0
    for a in range(0, f, step):
        e = min(f, a + step)
        b = buf[:, :e - a]
        _joint_major_basis(b, q[a:e], _drop_connected(None if loc is None else loc[a:e], connected),
                           None if scl is None else scl[a:e])
        g = _chain_default(np.matmul(rest, b), parents)
        items = g.reshape(n, e - a, 16).view(_BLOCK_ITEM)[..., 0]
        out_items[a:e] = (items if keep_all else items[keep]).T


def _with_ancestors(skeleton: Skeleton, joints: list[int]) -> list[int]:
    """``joints`` and every ancestor of them, in id order (parents before children)."""
    needed = set(joints)
    for j in joints:
        needed.update(skeleton.ancestors(j))
    return sorted(needed)


def _joint_major_basis(out: Matrix4, q: QuatWXYZ, loc: Vector3 | None, scl: Vector3 | None) -> None:
    """Basis matrices of channels (frames, J, ...) written joint-major into ``out`` (J, frames, 4, 4).

    ``out``'s bottom row, and its translation column when ``loc`` is None, are left as they are.
    """
    # Quaternion components as contiguous (J, frames) arrays: the element-wise maths then runs on
    # unit-stride data (reading them straight from (frames, J, 4) strides by 32 bytes).
    qc = np.ascontiguousarray(np.moveaxis(q, -1, 0).transpose(0, 2, 1))
    _basis_block(out, np.moveaxis(qc, 0, -1), None if loc is None else loc.transpose(1, 0, 2),
                 None if scl is None else scl.transpose(1, 0, 2), constant_part=False)


def _chain_default(local: Matrix4, parents: list[int]) -> Matrix4:
    """``G_j = G_parent @ local_j`` (``G_root = local_root``) for joint-major (J, frames, 4, 4)."""
    g = np.empty_like(local)
    for j, p in enumerate(parents):
        if p < 0:
            g[j] = local[j]
        else:
            np.matmul(g[p], local[j], out=g[j])
    return g


def _chain_blender(skeleton: Skeleton, basis: Matrix4) -> Matrix4:
    """Skeleton-space poses (frames, J, 4, 4) from basis matrices, with each joint's bone options."""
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
        pose[..., :3, 3] = einsum("...ij,...j->...i", loc_mat[..., :3, :3], b[..., :3, 3]) + loc_mat[..., :3, 3]
        if post is not None:
            pose[..., :3, :3] *= post[..., None, :]
        out[..., j, :, :] = pose
    return out


def rotscale_from_parent(skeleton: Skeleton, j: int, parent_pose: Matrix4 | None) -> Matrix4:
    """Blender's rotscale matrix of joint j: its pose is ``rotscale @ basis`` (rotation part).

    ``parent_pose`` (..., 4, 4) is the parent's skeleton-space pose (ignored for roots).
    """
    p = skeleton.parents[j]
    offs = skeleton.rest_local2parent[j]
    if p < 0:
        return np.broadcast_to(offs, np.shape(parent_pose)[:-2] + (4, 4)) if parent_pose is not None else offs
    if parent_pose is None:
        raise ValueError(f"joint {skeleton.names[j]!r} has a parent: its rotscale needs the parent's pose")
    return _parent_transform(parent_pose, skeleton.rest_global[p], offs, bool(skeleton.inherit_rotation[j]),
                             skeleton.inherit_scale[j], bool(skeleton.local_location[j]))[0]


def location_frame(skeleton: Skeleton, j: int, parent_pose: Matrix4 | None) -> Matrix4:
    """Blender's location matrix of joint j: its skeleton-space position is ``L[:3, :3] @ location + L[:3, 3]``.

    ``parent_pose`` (..., 4, 4) is the parent's skeleton-space pose (ignored for roots). Solving that
    for the location places a joint at a chosen position through parents that stay as they are.
    """
    p = skeleton.parents[j]
    offs = skeleton.rest_local2parent[j]
    if p < 0:
        frame = offs if skeleton.local_location[j] else tf.make_transform(None, offs[:3, 3])
        return np.broadcast_to(frame, np.shape(parent_pose)[:-2] + (4, 4)) if parent_pose is not None else frame
    if parent_pose is None:
        raise ValueError(f"joint {skeleton.names[j]!r} has a parent: its location frame needs the parent's pose")
    return _parent_transform(parent_pose, skeleton.rest_global[p], offs, bool(skeleton.inherit_rotation[j]),
                             skeleton.inherit_scale[j], bool(skeleton.local_location[j]))[1]


def location_for_head(skeleton: Skeleton, j: int, parent_pose: Matrix4 | None, head: Vector3) -> Vector3:
    """The location channel (F, 3) that puts joint j's head at ``head`` (F, 3) given its parent's pose
    (F, 4, 4; None for a root). Joint j must not be connected (its location would be ignored)."""
    frame = location_frame(skeleton, j, parent_pose)
    frame = np.broadcast_to(frame, np.shape(head)[:-1] + (4, 4))
    return tf.transform_points(tf.affine_inverse(frame), head)


def _parent_transform(parent_pose: Matrix4, parent_rest: Matrix4, offs: Matrix4, use_rotation: bool,
                      scale_mode: str, local_location: bool) -> tuple[Matrix4, Matrix4, Vector3 | None]:
    """Blender's rotscale and location matrices for a child bone (and its post-scale)."""
    full = use_rotation and scale_mode == "FULL"
    if full:
        rotscale, post = parent_pose @ offs, None
    else:
        rotscale, post = _partial_rotscale(parent_pose, parent_rest, offs, use_rotation, scale_mode)
    if not local_location:
        loc_mat = parent_pose.copy()
        loc_mat[..., :3, 3] = tf.transform_points(parent_pose, offs[:3, 3])
    elif not full:
        loc_mat = parent_pose @ offs
    else:
        loc_mat = rotscale
    return rotscale, loc_mat, post


def _partial_rotscale(parent_pose: Matrix4, parent_rest: Matrix4, offs: Matrix4, use_rotation: bool,
                      scale_mode: str) -> tuple[Matrix4, Vector3 | None]:
    """The rotscale matrix (and post-scale) of a child that does not inherit the full parent pose."""
    if use_rotation:
        t, post = _parent_rotation(parent_pose, scale_mode)
    else:
        t, post = _parent_rest_scaled(parent_pose, parent_rest, scale_mode)
    if scale_mode == "AVERAGE":
        t[..., :3, :3] *= np.cbrt(np.abs(np.linalg.det(parent_pose[..., :3, :3])))[..., None, None]
    rotscale = t @ offs
    if scale_mode == "FIX_SHEAR":
        rotscale = orthogonalize_stable(rotscale, normalize=False)
    return rotscale, post


def _parent_rotation(parent_pose: Matrix4, scale_mode: str) -> tuple[Matrix4, Vector3 | None]:
    """Inherit rotation: the parent pose, with its scale removed as ``scale_mode`` says (and post-scale)."""
    t = parent_pose.copy()
    post = None
    if scale_mode in ("NONE", "AVERAGE"):
        t = orthogonalize_stable(t, normalize=True)
    elif scale_mode == "ALIGNED":
        t = orthogonalize_stable(t, normalize=False)
        post = np.linalg.norm(t[..., :3, :3], axis=-2)
        t[..., :3, :3] /= np.where(post == 0, 1.0, post)[..., None, :]
    elif scale_mode == "NONE_LEGACY":
        n = np.linalg.norm(t[..., :3, :3], axis=-2)
        t[..., :3, :3] /= np.where(n == 0, 1.0, n)[..., None, :]
    return t, post


def _parent_rest_scaled(parent_pose: Matrix4, parent_rest: Matrix4,
                        scale_mode: str) -> tuple[Matrix4, Vector3 | None]:
    """No rotation inherited: the parent's rest, with the pose's scale as ``scale_mode`` says (and post-scale)."""
    t = np.broadcast_to(parent_rest, parent_pose.shape).copy()
    post = None
    if scale_mode == "FULL":
        t[..., :3, :3] *= np.linalg.norm(parent_pose[..., :3, :3], axis=-2)[..., None, :]
    elif scale_mode == "FIX_SHEAR":
        t[..., :3, :3] *= size_fix_shear(parent_pose)[..., None, :]
    elif scale_mode == "ALIGNED":
        post = size_fix_shear(parent_pose)
    return t, post


def size_fix_shear(m: Matrix4) -> Vector3:
    """Blender's mat4_to_size_fix_shear: column lengths scaled to the true volume."""
    m3 = m[..., :3, :3]
    size = np.linalg.norm(m3, axis=-2)
    prod = np.prod(size, axis=-1)
    vol = np.abs(np.linalg.det(m3))
    fac = np.cbrt(np.divide(vol, prod, out=np.ones_like(prod), where=prod > 0))
    return size * fac[..., None]


def orthogonalize_stable(m: Matrix4, normalize: bool) -> Matrix4:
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
    m3 = cross(cross(m2, n3), m2)
    m3 = m3 / np.linalg.norm(np.where(fix, m3, 1.0), axis=-1, keepdims=True)
    if normalize:
        v2, v3 = np.where(fix, m2, n2), np.where(fix, m3, n3)
    else:
        scale = np.sqrt(np.sin(angle))
        v2 = np.where(fix, m2 * len2 * scale, v2)
        v3 = np.where(fix, m3 * len3 * scale, v3)
    m[..., :3, 1], m[..., :3, 0], m[..., :3, 2] = v1, v2, v3
    return m


def joint_positions(global_transforms: Matrix4) -> Vector3:
    """Origins of (..., 4, 4) transforms: (..., 3)."""
    return np.asarray(global_transforms)[..., :3, 3].copy()


def point_in_other_frame(global_transforms: Matrix4, point: Vector3, from_joint: int | None,
                         to_joint: int | None) -> Vector3:
    """Coordinates in ``to_joint``'s frame of ``point`` given in ``from_joint``'s frame.

    ``global_transforms`` (..., J, 4, 4) from ``local2global``; either joint may be
    None for the skeleton's own space. Uses the inverse chain ``G_to^-1 @ G_from``.
    """
    g = np.asarray(global_transforms, dtype=np.float64)
    eye = np.broadcast_to(np.eye(4), g.shape[:-3] + (4, 4))
    g_from = eye if from_joint is None else g[..., from_joint, :, :]
    g_to = eye if to_joint is None else g[..., to_joint, :, :]
    return tf.transform_points(tf.affine_inverse(g_to) @ g_from, point)
