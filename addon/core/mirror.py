"""A whole motion mirrored left to right: each joint plays its partner's motion reflected.

The reflection ``S`` flips one skeleton axis (``x``: the X = 0 plane, the symmetry plane of
Blender characters, Z-up or Y-up alike). Joint k's partner j (``pairs``; centre joints are
their own partner) gives k its skeleton-space pose

    G'_k = S G_j S @ (S B_j S)^-1 @ B_k

with B the rest transforms: on a symmetric rest (``B_k = S B_j S``) simply ``S G_j S``, the
partner's pose reflected; on an asymmetric one, the partner's motion *from its rest* reflected
onto k's own rest (so the rest pose mirrors to the rest pose whatever the rest is). ``S M S``
of a rotation is a rotation, so every pose stays proper.

Where a joint and all its ancestors have symmetric rests this is the partner's own channels
reflected: ``basis_k = S basis_j S`` (the quaternion's two components across the axis and the
location's along it negated, the scale kept), exact under every inheritance option and
non-uniform scale, and what Blender's Paste X-Flipped writes. Elsewhere the channels are solved
joint by joint in parent-first order from the mirrored poses of the parents: rotations through
``orientation.basis_for_world``, locations where the joint has them (not connected) from the
head's mirrored position; scales are the partner's. Mirroring twice gives the motion back.
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from . import fk
from . import transforms as tf
from .motion import Motion
from .orientation import basis_for_world, rest_rotations, world_rotations_of_poses
from .skeleton import Skeleton
from .transforms import Matrix4

AXES = {"x": 0, "y": 1, "z": 2}


def reflection(axis: str) -> Matrix4:
    """The 4x4 reflection that negates skeleton axis ``axis`` ('x', 'y' or 'z')."""
    s = np.eye(4)
    s[AXES[axis], AXES[axis]] = -1.0
    return s


def partner_ids(skeleton: Skeleton, pairs: Mapping[str, str]) -> np.ndarray:
    """(J,) the joint whose motion each joint takes: ``pairs`` both ways, every other joint itself."""
    out = np.arange(skeleton.n_joints)
    for a, b in pairs.items():
        ia, ib = skeleton.index(a), skeleton.index(b)
        out[ia], out[ib] = ib, ia
    return out


def mirrored_poses(skeleton: Skeleton, poses: Matrix4, partners: np.ndarray, axis: str = "x") -> Matrix4:
    """(F, J, 4, 4) skeleton-space poses reflected onto the partners (the formula of the module docstring)."""
    s = reflection(axis)
    rest = skeleton.rest_global
    mirrored_rest = s @ rest[partners] @ s
    correction = np.linalg.solve(mirrored_rest, rest)            # (S B_j S)^-1 B_k, identity on a symmetric rest
    return s @ poses[:, partners] @ s @ correction


def mirror_motion(motion: Motion, pairs: Mapping[str, str], axis: str = "x") -> Motion:
    """``motion`` mirrored (see the module docstring); ``pairs`` maps left joint names to right ones."""
    sk = motion.skeleton
    partners = partner_ids(sk, pairs)
    symmetric = symmetric_chains(sk, partners, axis)
    flip = np.ones(4)
    flip[[i + 1 for i in range(3) if i != AXES[axis]]] = -1.0      # S R S of a quaternion (w, x, y, z)
    rotations = motion.rotations[:, partners] * flip
    locations = np.array(motion.locations[:, partners])
    locations[..., AXES[axis]] *= -1.0
    if symmetric.all():
        return Motion(sk, motion.fps, rotations, locations, np.array(motion.scales[:, partners]), motion.start_time)
    poses = fk.local2global(sk, motion.rotations, motion.locations, motion.scales)
    want = mirrored_poses(sk, poses, partners, axis)
    rest = rest_rotations(sk)
    world = world_rotations_of_poses(want, rest)
    for k in np.flatnonzero(~symmetric):                       # parents first: their poses are final
        parent = int(sk.parents[k])
        parent_pose = want[:, parent] if parent >= 0 else None
        q = basis_for_world(sk, k, parent_pose, world[:, k], rest[k])
        rotations[:, k] = tf.quat_toward(q, motion.rotations[:, partners[k]])
        if not sk.connected[k]:
            locations[:, k] = fk.location_for_head(sk, k, parent_pose, want[:, k, :3, 3])
    return Motion(sk, motion.fps, rotations, locations, np.array(motion.scales[:, partners]), motion.start_time)


def symmetric_chains(skeleton: Skeleton, partners: np.ndarray, axis: str = "x") -> np.ndarray:
    """(J,) bool: the joint's rest is its partner's reflected (``B_k = S B_j S``), and so are its ancestors'."""
    own = _rest_mismatch(skeleton, partners, axis) <= _tolerance(skeleton)
    out = own.copy()
    for k in range(skeleton.n_joints):                         # parent-first order
        p = skeleton.parents[k]
        out[k] = own[k] and (p < 0 or out[p])
    return out


def rest_asymmetry(skeleton: Skeleton, pairs: Mapping[str, str], axis: str = "x") -> dict[str, float]:
    """Joints whose rest is not the mirror of their partner's: name -> how far off (the largest
    difference of the 4x4 rest matrices, in the skeleton's length units and radians alike)."""
    off = _rest_mismatch(skeleton, partner_ids(skeleton, pairs), axis)
    return {skeleton.names[k]: float(off[k]) for k in np.flatnonzero(off > _tolerance(skeleton))}


def _rest_mismatch(skeleton: Skeleton, partners: np.ndarray, axis: str) -> np.ndarray:
    """(J,) the largest entry of ``S B_j S - B_k``: how far each joint's rest is from its partner's mirrored."""
    s = reflection(axis)
    rest = skeleton.rest_global
    return np.abs(s @ rest[partners] @ s - rest).max(axis=(-2, -1))


def _tolerance(skeleton: Skeleton) -> float:
    """Rest matrices from importers are off by about 1e-5: a mirror closer than this is symmetric."""
    return max(1e-4 * skeleton.size(), 1e-6)
