"""A whole motion mirrored left to right: each joint plays its partner's motion reflected.

The reflection ``S`` flips one skeleton axis (``x``: the X = 0 plane, the symmetry plane of
Blender characters, Z-up or Y-up alike). Joint k's partner j (``pairs``; centre joints are
their own partner) gives k its skeleton-space pose

    G'_k = S G_j S @ (S B_j S)^-1 @ B_k

with B the rest transforms: on a symmetric rest (``B_k = S B_j S``) simply ``S G_j S``, the
partner's pose reflected; on an asymmetric one, the partner's motion *from its rest* reflected
onto k's own rest (so the rest pose mirrors to the rest pose whatever the rest is). ``S M S``
of a rotation is a rotation, so every pose stays proper.

The channels are solved joint by joint in parent-first order from the mirrored poses of the
parents: rotations through ``orientation.basis_for_world`` (every inheritance option), and
locations where the joint has them (not connected) from the head's mirrored position; scales
are the partner's. Mirroring twice gives the motion back.
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from . import fk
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
    poses = fk.local2global(sk, motion.rotations, motion.locations, motion.scales)
    want = mirrored_poses(sk, poses, partners, axis)
    rest = rest_rotations(sk)
    world = world_rotations_of_poses(want, rest)
    rotations = np.empty_like(motion.rotations)
    locations = np.array(motion.locations[:, partners])
    for k in range(sk.n_joints):                               # parents first: their poses are final
        parent = int(sk.parents[k])
        parent_pose = want[:, parent] if parent >= 0 else None
        q = basis_for_world(sk, k, parent_pose, world[:, k], rest[k])
        rotations[:, k] = _near(q, motion.rotations[:, partners[k]])
        if not sk.connected[k]:
            locations[:, k] = fk.location_for_head(sk, k, parent_pose, want[:, k, :3, 3])
    return Motion(sk, motion.fps, rotations, locations, np.array(motion.scales[:, partners]), motion.start_time)


def _near(q: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``q`` with each row's sign on the reference's side (a mirrored curve keeps its hemisphere)."""
    return np.where((np.sum(q * reference, axis=-1) < 0)[:, None], -q, q)


def rest_asymmetry(skeleton: Skeleton, pairs: Mapping[str, str], axis: str = "x") -> dict[str, float]:
    """Joints whose rest is not the mirror of their partner's: name -> how far off (the largest
    difference of the 4x4 rest matrices, in the skeleton's length units and radians alike)."""
    partners = partner_ids(skeleton, pairs)
    s = reflection(axis)
    rest = skeleton.rest_global
    off = np.abs(s @ rest[partners] @ s - rest).max(axis=(-2, -1))
    tolerance = 1e-4 * skeleton.size()
    return {skeleton.names[k]: float(off[k]) for k in np.flatnonzero(off > max(tolerance, 1e-6))}
