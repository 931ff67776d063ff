"""Analytic two-bone IK (hip-knee-ankle, shoulder-elbow-wrist), batched over frames.

The chain is three joints ``a`` (hip), ``b`` (knee), ``c`` (ankle) with the segment lengths
of the source pose. For a target ``t`` the solve keeps both lengths, keeps the bend in the
source's own plane sense (the knee points where it pointed: the new knee lies on the side of
the line a-t towards which the source knee stood off the line a-c), and reports targets
beyond reach, which it clamps softly: the reach ``|t - a|`` approaches, and never passes,
``max_reach`` (by default the full length of the chain; edits pass the source's own largest
extension, so a leg is never straightened past what the actor did). Only the reach beyond the
source's own at that frame is eased (within the last ``SOFTNESS`` of the limit), so a target
where the source's end already is gives back the source exactly.

Rotations are world-space (skeleton-space) rotations applied to the two segments: the upper
segment turns by ``upper`` about ``a`` and the lower by ``lower`` about ``b``, so
``G_a' = upper * G_a`` and ``G_b' = lower * G_b`` for the joints' orientations. Each is the
rotation taking the segment's old frame (its direction, the bend plane's normal) to its new
one, so the knee's hinge axis maps onto the new plane's normal: the knee bends about the
same axis relative to the thigh as in the source and does not twist.

Anchors: Holden, "Inverse Kinematics and Foot Locking" (2019); the law of cosines.
Quaternions are w-first; positions are (F, 3) in one space (the skeleton's, or the world).
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import fk
from . import transforms as tf
from .motion import Motion
from .orientation import basis_for_world, rest_rotations, world_rotations_of_poses
from .transforms import QuatWXYZ, Vector3

SOFTNESS = 0.02     # the last 2% of the reach is approached softly (no kink when a target runs past it)
_TINY = 1e-12


@dataclass(frozen=True)
class TwoBoneSolution:
    upper: QuatWXYZ         # (F, 4) world rotation of the upper segment about a
    lower: QuatWXYZ         # (F, 4) world rotation of the lower segment (absolute, not relative to upper)
    mid: Vector3            # (F, 3) the middle joint's new position
    end: Vector3            # (F, 3) where the end joint lands (the target unless clamped)
    clamped: np.ndarray     # (F,) bool: the target was out of reach (too far, or too close to fold to)
    miss: np.ndarray        # (F,) how far the end lands from the target (0 where not clamped)


def soft_limit(excess: np.ndarray, cap: np.ndarray, band: np.ndarray) -> np.ndarray:
    """``excess`` unchanged up to ``cap - band``, then eased towards (never past) ``cap``.

    The ease is ``cap - band * exp(-(x - (cap - band)) / band)``: continuous in value and slope
    where it starts. A cap at or below zero allows no excess at all.
    """
    cap = np.maximum(cap, 0.0)
    band = np.clip(band, _TINY, np.maximum(cap, _TINY))
    start = cap - band
    eased = cap - band * np.exp(-np.maximum(excess - start, 0.0) / band)
    return np.where(excess > start, eased, excess)


def two_bone_ik(a: Vector3, b: Vector3, c: Vector3, target: Vector3, max_reach: np.ndarray | float | None = None,
                pole: Vector3 | None = None) -> TwoBoneSolution:
    """Solve the chain a-b-c (each (F, 3)) for ``target`` (F, 3); see the module docstring.

    ``pole`` (F, 3 or 3): the direction the knee points where the source chain is straight (no bend
    to keep); by default the nearest frame's bend, or any direction across the chain if none has one.
    """
    a, b, c, t = (np.asarray(x, float) for x in (a, b, c, target))
    l1 = np.linalg.norm(b - a, axis=-1)
    l2 = np.linalg.norm(c - b, axis=-1)
    full = l1 + l2
    limit = full if max_reach is None else np.minimum(np.asarray(max_reach, float), full)
    to_t = t - a
    d_want = np.linalg.norm(to_t, axis=-1)
    d_source = np.linalg.norm(c - a, axis=-1)
    fold = np.abs(l1 - l2) + 1e-9 * full
    # Reaching farther than the source did at this frame is eased towards the limit; anything the
    # source itself reached (so a target where the end already is) is solved exactly.
    excess = d_want - d_source
    d = np.where(excess > 0, d_source + soft_limit(excess, limit - d_source, SOFTNESS * limit), d_want)
    d = np.maximum(d, fold)
    u = _unit(to_t, fallback=c - a)
    bend = _bend_direction(a, b, c, u, pole)
    x = (l1 ** 2 - l2 ** 2 + d ** 2) / (2 * d)                 # along u, from a to the knee's foot
    h = np.sqrt(np.maximum(l1 ** 2 - x ** 2, 0.0))            # the knee's distance off the line a-t
    mid = a + x[:, None] * u + h[:, None] * bend
    end = a + d[:, None] * u
    old_normal = _plane_normal(a, b, c, bend)
    new_normal = np.cross(u, bend)
    upper = _frame_rotation(b - a, old_normal, mid - a, new_normal)
    lower = _frame_rotation(c - b, old_normal, end - mid, new_normal)
    miss = np.linalg.norm(end - t, axis=-1)
    return TwoBoneSolution(upper, lower, mid, end, miss > 1e-9 * full, miss)


def _unit(v: Vector3, fallback: Vector3) -> Vector3:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    fb = fallback / np.maximum(np.linalg.norm(fallback, axis=-1, keepdims=True), _TINY)
    return np.where(n > _TINY, v / np.maximum(n, _TINY), fb)


def _reject(v: Vector3, u: Vector3) -> Vector3:
    """The part of ``v`` across the unit vectors ``u``."""
    return v - np.sum(v * u, axis=-1, keepdims=True) * u


def _bend_direction(a: Vector3, b: Vector3, c: Vector3, u: Vector3, pole: Vector3 | None) -> Vector3:
    """Unit vectors across ``u`` towards which the knee points: the source's bend, carried onto u."""
    source = _reject(b - a, _unit(c - a, fallback=u))          # the knee's stand-off from the line a-c
    size = np.linalg.norm(source, axis=-1)
    bent = size > 1e-6 * np.maximum(np.linalg.norm(c - a, axis=-1), _TINY)
    if pole is not None:
        source = np.where(bent[:, None], source, np.broadcast_to(np.asarray(pole, float), source.shape))
    elif bent.any():
        source = source[_nearest_true(bent)]
    else:
        source = np.cross(u, _least_aligned_axis(u))
    across = _reject(source, u)
    return _unit(across, fallback=np.cross(u, _least_aligned_axis(u)))


def _nearest_true(mask: np.ndarray) -> np.ndarray:
    """For every index, the nearest index where ``mask`` is True (ties to the earlier)."""
    idx = np.flatnonzero(mask)
    pos = np.searchsorted(idx, np.arange(len(mask)))
    lo = idx[np.clip(pos - 1, 0, len(idx) - 1)]
    hi = idx[np.clip(pos, 0, len(idx) - 1)]
    here = np.arange(len(mask))
    return np.where(np.abs(here - lo) <= np.abs(hi - here), lo, hi)


def _least_aligned_axis(u: Vector3) -> Vector3:
    """Per row, the coordinate axis least aligned with ``u`` (something surely not parallel to it)."""
    axes = np.eye(3)[np.argmin(np.abs(u), axis=-1)]
    return axes


def _plane_normal(a: Vector3, b: Vector3, c: Vector3, bend: Vector3) -> Vector3:
    """The source chain's bend-plane normal, oriented like cross(a->c, knee side); from ``bend`` where straight."""
    ac = _unit(c - a, fallback=b - a)
    side = _reject(b - a, ac)
    straight = np.linalg.norm(side, axis=-1) <= 1e-6 * np.maximum(np.linalg.norm(c - a, axis=-1), _TINY)
    side = np.where(straight[:, None], _reject(bend, ac), side)
    return _unit(np.cross(ac, side), fallback=np.cross(ac, _least_aligned_axis(ac)))


def _frame_rotation(old_dir: Vector3, old_normal: Vector3, new_dir: Vector3, new_normal: Vector3) -> QuatWXYZ:
    """The rotation taking the frame (old_dir, old_normal) to (new_dir, new_normal), as (F, 4) quaternions."""
    old = _frame(old_dir, old_normal)
    new = _frame(new_dir, new_normal)
    return tf.matrix_to_quat(new @ np.swapaxes(old, -1, -2))


def _frame(direction: Vector3, normal: Vector3) -> np.ndarray:
    """(F, 3, 3) orthonormal columns [direction, normal across it, their cross]."""
    e1 = _unit(direction, fallback=np.cross(normal, _least_aligned_axis(normal)))
    e2 = _unit(_reject(normal, e1), fallback=np.cross(e1, _least_aligned_axis(e1)))
    return np.stack([e1, e2, np.cross(e1, e2)], axis=-1)


# --------------------------------------------------------------------------- on a Motion

def solve_chain(motion: Motion, chain: Sequence[int], target: Vector3, max_reach: float | None = None,
                keep_end: str = "world", *, transforms: np.ndarray | None = None) -> tuple[Motion, TwoBoneSolution]:
    """Motion with the chain ``(a, b, c)`` (joint ids) solved so that c's head is on ``target`` (F, 3).

    Targets are in skeleton space. Only a's and b's rotation channels change, and c's when
    ``keep_end`` is ``"world"`` (c keeps its source world orientation, as a planted foot does);
    ``"local"`` keeps c's own channel (it turns with the shin). Every other channel is shared with
    ``motion`` unchanged. ``max_reach`` defaults to the chain's full length. ``transforms`` (F, J, 4, 4):
    the motion's skeleton-space transforms (``fk.local2global``) when the caller has them: the solve
    then runs no FK pass for the chain's source pose nor for a's parent (only for a's and b's new poses).
    """
    a, b, c = (int(j) for j in chain)
    sk = motion.skeleton
    if transforms is None:
        g = fk.local2global(sk, motion.rotations, motion.locations, motion.scales, joints=[a, b, c])
    else:
        g = transforms[:, [a, b, c]]
    p = g[..., :3, 3]
    sol = two_bone_ik(p[:, 0], p[:, 1], p[:, 2], target, max_reach=max_reach)
    rest = rest_rotations(sk)
    world = world_rotations_of_poses(g, rest[[a, b, c]])
    wanted = {a: tf.quat_multiply(sol.upper, world[:, 0]), b: tf.quat_multiply(sol.lower, world[:, 1])}
    if keep_end == "world":
        wanted[c] = world[:, 2]
    elif keep_end != "local":
        raise ValueError(f"keep_end must be 'world' or 'local', got {keep_end!r}")
    known = None
    if transforms is not None and sk.parents[a] >= 0:
        known = {int(sk.parents[a]): transforms[:, int(sk.parents[a])]}
    return _with_world_rotations(motion, wanted, known), sol


def _with_world_rotations(motion: Motion, wanted: dict[int, QuatWXYZ],
                          known: dict[int, np.ndarray] | None = None) -> Motion:
    """Motion whose joints in ``wanted`` (parent-first ids) get those skeleton-space orientations.
    ``known``: skeleton-space poses (F, 4, 4) of joints no joint in ``wanted`` moves (no FK for those)."""
    sk = motion.skeleton
    rotations = motion.rotations.copy()
    rest = rest_rotations(sk)
    known = known or {}
    for j in sorted(wanted):                       # parents first: each sees its solved parent
        parent = sk.parents[j]
        pose = None
        if parent in known:
            pose = known[int(parent)]
        elif parent >= 0:
            pose = fk.local2global(sk, rotations, motion.locations, motion.scales, joints=[int(parent)])[:, 0]
        q = basis_for_world(sk, j, pose, wanted[j], rest[j])
        rotations[:, j] = tf.quat_toward(q, motion.rotations[:, j])
        if sk.is_default_inheritance:          # the next joint's parent pose: one FK step, not a pass
            known[j] = _pose_step(motion, j, pose, rotations[:, j])
    return motion.with_rotations(rotations)


def _pose_step(motion: Motion, j: int, parent_pose: np.ndarray | None, rotation: QuatWXYZ) -> np.ndarray:
    """(F, 4, 4) joint j's skeleton-space pose for ``rotation`` given its parent's: the textbook chain's
    ``G_parent @ rest_local2parent_j @ basis_j``, in ``fk.local2global``'s order (the same numbers)."""
    sk = motion.skeleton
    loc = None
    if motion.locations is not None and not sk.connected[j]:   # a connected joint's location is ignored
        loc = motion.locations[:, j]
    scl = None if motion.scales is None else motion.scales[:, j]
    local = np.matmul(sk.rest_local2parent[j], fk.basis_matrices(rotation, loc, scl))
    return local if parent_pose is None else np.matmul(parent_pose, local)


def chain_extension(motion: Motion, chain: Sequence[int]) -> float:
    """The largest distance from a's head to c's head the source reaches (what a solve may not exceed)."""
    a, _, c = (int(j) for j in chain)
    p = fk.local2global(motion.skeleton, motion.rotations, motion.locations, motion.scales,
                        joints=[a, c])[..., :3, 3]
    return float(np.linalg.norm(p[:, 1] - p[:, 0], axis=-1).max())
