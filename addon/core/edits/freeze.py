"""Freeze joints at a constant rotation, or add a constant offset to their motion.

Spaces:
* LOCAL: the joint's rotation relative to its parent (its basis rotation) is held.
* WORLD: the joint's orientation in skeleton space is held while its parent moves;
  the local rotation is solved frame by frame through FK, parent-first.

World orientations are measured from the rest orientation, in skeleton axes:
``W_j = R(G_j) @ R(B_j)^-1`` with G the posed and B the rest transform, so the rest
pose has W = identity in both spaces. Solving assumes the parent chain carries no
non-uniform scale or shear (true of mocap and of most rigs).

Values: ``'frame'`` (the pose at a reference frame), ``'rest'``, ``'mean'`` (over the
range), ``'custom'`` (a quaternion) or ``'pose'`` (a pose given as a one-frame Motion: in
Blender, the pose bones' current values, keyed or not).

Mirror: ``mirror`` maps joints to the joint whose target they take mirrored across the
X = 0 plane of the skeleton (zombie arms: one rotation typed for the left arm holds both).
The mirror is taken in skeleton space: a WORLD target ``W`` becomes ``M W M`` with
``M = diag(-1, 1, 1)``; a LOCAL target (a basis rotation) is taken to skeleton space with
the parent at rest, mirrored, and brought back into the other joint's rest axes. Inside the range the weight is 1; it ramps
to 0 over ``blend_in`` frames before and ``blend_out`` frames after (smoothstep).
"""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from .. import fk
from .. import transforms as tf
from ..errors import InputError
from ..motion import Motion
from ..options import Choice, Cli, Options, option, parse_frame_range, parse_names, parse_numbers
from ..orientation import basis_for_world, mean_rotation, world_rotations_of_poses
from ..skeleton import Skeleton
from ..transforms import QuatWXYZ

VALUE_CHOICES = (Choice("frame", "Frame", "The pose at a frame"),
                 Choice("rest", "Rest Pose", "The rest pose"),
                 Choice("mean", "Mean", "The mean rotation over the range"),
                 Choice("custom", "Custom", "A rotation you enter"),
                 Choice("pose", "Current Pose", "The bones' current pose, keyed or not (what you posed)"))
SPACE_CHOICES = (Choice("LOCAL", "Local", "Constant rotation relative to the parent"),
                 Choice("WORLD", "World", "Constant orientation in armature space while the parent moves"))
VALUES = tuple(c.id for c in VALUE_CHOICES)
SPACES = tuple(c.id for c in SPACE_CHOICES)


def parse_euler_degrees(text: str, flag: str) -> tuple:
    """``X,Y,Z[:ORDER]`` in degrees (default order XYZ) to a w-first quaternion."""
    angles, _, order = text.partition(":")
    order = (order or "XYZ").upper()
    if order not in tf.EULER_ORDERS:
        raise InputError(f"{flag} order must be one of {', '.join(tf.EULER_ORDERS)}, got {order!r}")
    return tuple(float(v) for v in tf.euler_to_quat(np.radians(parse_numbers(angles, 3, flag)), order))


def parse_quaternion(text: str, flag: str) -> tuple:
    """``W,X,Y,Z``, normalised."""
    q = np.array(parse_numbers(text, 4, flag))
    if np.linalg.norm(q) == 0:
        raise InputError(f"{flag} must not be all zeros")
    return tuple(float(v) for v in q / np.linalg.norm(q))


@dataclass(frozen=True)
class FreezeOptions(Options):
    """Freeze joints: hold bones at a constant rotation, or add a constant offset to them."""
    bones: tuple = option((), "bones", "Bones", "Bones to freeze, comma-separated (default: the selected bones)",
                          in_panel=False,
                          cli=Cli(metavar="A,B", required=True, parse=parse_names, help="bone names, comma-separated"))
    action: str = option("", "action", "Action", "Source action (default: the armature's current one)",
                         cli=Cli(flags=("--action",), metavar="X", help="action to read (default: the armature's)"))
    value: str = option("frame", "choice", "Hold", "What the bones hold (or, with Offset, move toward)",
                        choices=VALUE_CHOICES,
                        cli=Cli(choice_flags=("rest", "mean"), group="value"))
    frame: float | None = option(None, "frame", "Frame", "Frame to hold, or the offset's reference frame",
                                 shown=lambda o: o.value == "frame" or o.offset,
                                 cli=Cli(metavar="N", help="hold the pose at frame N (with --rest/--mean/--euler/"
                                                           "--quat: the offset's reference)"))
    rotation_wxyz: tuple | None = option(
        None, "rotation", "Rotation", "The rotation to hold, relative to the rest pose",
        shown=lambda o: o.value == "custom",
        cli=Cli(flags=("--euler",), metavar="X,Y,Z[:ORDER]", parse=parse_euler_degrees, group="value",
                sets={"value": "custom"}, help="hold a rotation in degrees (default XYZ)",
                extra=(("--quat", "W,X,Y,Z", "hold a quaternion", parse_quaternion),)))
    mirror: bool = option(False, "bool", "Mirror",
                          "Also freeze each bone's counterpart on the other side (Left/Right, .L/.R, _l/_r) "
                          "with the rotation mirrored across the armature's X axis",
                          cli=Cli(help="also freeze the bones' mirror counterparts, mirrored across X"))
    space: str = option("LOCAL", "choice", "Space", "Where the rotation is held", choices=SPACE_CHOICES)
    frame_range: tuple | None = option(None, "frame_range", "Range", "Freeze only a frame range",
                                       cli=Cli(flags=("--range",), metavar="A:B", parse=parse_frame_range,
                                               help="frames to freeze (default: all)"))
    blend: float = option(0.0, "frames", "Blend", "Frames over which the freeze fades in before the range "
                          "and out after it", unit="FRAMES", min=0.0,
                          cli=Cli(metavar="N", help="blend-in and blend-out frames"))
    offset: bool = option(False, "bool", "Offset", "Add a constant offset to the joints' motion instead of holding",
                          cli=Cli(help="add a constant offset instead of holding"))
    children: bool = option(False, "bool", "Children", "Also freeze the bones' children",
                            cli=Cli(help="also freeze the bones' children"))

    def check(self) -> None:
        if self.offset and self.value == "frame":
            raise InputError("an offset needs a target other than the frame itself: "
                             "rest, mean or a custom rotation (--rest, --mean, --euler or --quat)")
        if self.value == "frame" and self.frame is None:
            raise InputError("choose what to hold: --frame N, --rest, --mean, --euler X,Y,Z or --quat W,X,Y,Z")
        if self.value == "custom" and self.rotation_wxyz is None:
            raise InputError("a custom freeze value needs a rotation")


def freeze(motion: Motion, joints: Iterable, value: str = "frame", frame: int = 0, rotation_wxyz: QuatWXYZ | None = None,
           space: str = "LOCAL", frame_range: tuple | None = None, blend_in: int = 0, blend_out: int = 0,
           offset: bool = False, pose: Motion | None = None, mirror: dict | None = None) -> Motion:
    """A new Motion whose ``joints`` hold a rotation (or carry an offset) in ``space``.

    ``frame`` is the reference frame (motion frame index) for ``value='frame'`` and for
    ``offset``; ``frame_range`` is (a, b) inclusive motion frame indices, default all.
    ``pose``: for ``value='pose'``, a one-frame Motion on the same skeleton holding the pose.
    ``mirror``: {joint: source joint} (names or ids): those joints take their source's
    target mirrored across X (they are frozen too; see the module docstring).
    """
    space = space.upper()
    sk = motion.skeleton
    mirror = {_joint_id(sk, d): _joint_id(sk, s) for d, s in (mirror or {}).items()}
    ids = sorted({sk.index(j) for j in joints} | set(mirror))
    n = motion.n_frames
    a, b = (0, n - 1) if frame_range is None else (int(frame_range[0]), int(frame_range[1]))
    rotation = _check_arguments(sk, n, ids, value, space, int(frame), (a, b), rotation_wxyz, offset, pose)
    weight = blend_weights(n, a, b, int(blend_in), int(blend_out))
    rotations = np.array(motion.rotations)          # only rotations change: the rest is shared
    rest_rot = tf.rotation_to_quat(sk.rest_global[:, :3, :3])
    if space == "LOCAL":
        targets = {j: _target(motion.rotations[:, j], value, int(frame), (a, b), rotation,
                              None if pose is None else pose.rotations[0, j]) for j in ids}
        for j, src in mirror.items():
            targets[j] = mirror_local(targets[src], rest_rot[src], rest_rot[j])
        for j in ids:
            rotations[:, j] = _apply(motion.rotations[:, j], targets[j], weight, offset, int(frame))
    else:
        _freeze_world(motion, rotations, ids, value, int(frame), (a, b), rotation, weight, offset, rest_rot,
                      pose, mirror)
    return motion.with_rotations(rotations)


def _check_arguments(sk: Skeleton, n: int, ids: list, value: str, space: str, frame: int, frame_range: tuple,
                     rotation_wxyz, offset: bool, pose: Motion | None) -> QuatWXYZ | None:
    """Refuse arguments freeze cannot use (InputError); returns the custom rotation, normalised."""
    if value not in VALUES:
        raise InputError(f"freeze value must be one of {', '.join(VALUES)}, got {value!r}")
    if space not in SPACES:
        raise InputError(f"freeze space must be LOCAL or WORLD, got {space!r}")
    if not ids:
        raise InputError("choose at least one joint to freeze")
    if value == "pose" and (pose is None or pose.n_frames < 1 or pose.skeleton.names != sk.names):
        raise InputError("the current-pose freeze value needs the pose (a one-frame motion of the same skeleton)")
    a, b = frame_range
    if not 0 <= a <= b <= n - 1:
        raise InputError(f"frame range {a}..{b} is outside the motion's frames 0..{n - 1}")
    if not 0 <= frame <= n - 1:
        raise InputError(f"reference frame {frame} is outside the motion's frames 0..{n - 1}")
    if offset and value == "frame":
        raise InputError("an offset needs a target other than the reference frame itself "
                         "(rest, mean or a custom rotation)")
    if value != "custom":
        return None
    if rotation_wxyz is None:
        raise InputError("a custom freeze value needs a rotation")
    return tf.quat_normalize(np.asarray(rotation_wxyz, float).reshape(4))


def _joint_id(sk, j) -> int:
    return int(j) if isinstance(j, (int, np.integer)) else sk.index(j)


def mirror_world(q: QuatWXYZ) -> QuatWXYZ:
    """A skeleton-space rotation (w, x, y, z) mirrored across the X = 0 plane: M R M, M = diag(-1, 1, 1)."""
    q = np.asarray(q, float)
    return q * np.array([1.0, 1.0, -1.0, -1.0])


def mirror_local(q: QuatWXYZ, rest_src: QuatWXYZ, rest_dst: QuatWXYZ) -> QuatWXYZ:
    """A basis rotation of the joint with rest rotation ``rest_src``, mirrored onto the joint with ``rest_dst``.

    The basis is taken to skeleton space with the parent at rest (``B q B^-1``), mirrored
    across X, and expressed in the other joint's rest axes.
    """
    world = tf.quat_multiply(tf.quat_multiply(rest_src, q), tf.quat_inverse(rest_src))
    return tf.quat_normalize(tf.quat_multiply(tf.quat_multiply(tf.quat_inverse(rest_dst), mirror_world(world)),
                                              rest_dst))


def blend_weights(n: int, a: int, b: int, blend_in: int, blend_out: int) -> np.ndarray:
    """Per-frame weight: 1 on [a, b], smoothstep ramps of blend_in / blend_out frames outside."""
    if blend_in < 0 or blend_out < 0:
        raise InputError("blend frames must be zero or more")
    k = np.arange(n, dtype=float)
    w = np.zeros(n)
    w[a:b + 1] = 1.0
    if blend_in:
        x = (k - (a - blend_in)) / blend_in
        m = (k < a) & (x > 0)
        w[m] = _smoothstep(x[m])
    if blend_out:
        x = ((b + blend_out) - k) / blend_out
        m = (k > b) & (x > 0)
        w[m] = _smoothstep(x[m])
    return w


def _smoothstep(x):
    return x * x * (3 - 2 * x)


def _target(q, value, frame, frame_range, custom, posed=None):
    """The held rotation for one joint's (N, 4) rotations in the chosen space (``posed``: its current pose)."""
    if value == "pose":
        return tf.quat_normalize(np.asarray(posed, float))
    if value == "frame":
        return q[frame]
    if value == "rest":
        return np.array([1.0, 0, 0, 0])
    if value == "mean":
        return mean_rotation(q[frame_range[0]:frame_range[1] + 1])
    return custom


def _apply(q, target, weight, offset, frame):
    """Blend each frame from its own rotation toward the frozen (or offset) one."""
    if offset:
        off = tf.quat_multiply(target, tf.quat_inverse(q[frame]))
        identity = np.broadcast_to([1.0, 0, 0, 0], q.shape)
        ramp = tf.quat_slerp(identity, np.broadcast_to(off, q.shape), weight)
        return tf.quat_normalize(tf.quat_multiply(ramp, q))
    held = np.broadcast_to(target, q.shape)
    # slerp returns its end point exactly at weight 1, so the range is exactly constant.
    out = tf.quat_slerp(q, held, weight)
    return np.where(weight[:, None] == 0, q, out)


def _freeze_world(motion, rotations, ids, value, frame, frame_range, custom, weight, offset, rest_rot,
                  pose=None, mirror=None):
    """Solve local rotations (written into ``rotations``) so frozen joints hold their skeleton-space orientation."""
    sk = motion.skeleton
    parents = {j: int(sk.parents[j]) for j in ids}
    # FK keeps only the frozen joints and their parents: (F, K, 4, 4), not every joint's.
    kept = sorted(set(ids) | {p for p in parents.values() if p >= 0})
    column = {j: k for k, j in enumerate(kept)}

    def poses(rot: QuatWXYZ) -> np.ndarray:
        return fk.local2global(sk, rot, motion.locations, motion.scales, joints=kept)

    g = poses(motion.rotations)
    world = {j: world_rotations_of_poses(g[:, column[j]], rest_rot[j]) for j in ids}
    posed = {}
    if value == "pose":
        gp = fk.local2global(sk, pose.rotations[:1], pose.locations[:1], pose.scales[:1], joints=kept)
        posed = {j: world_rotations_of_poses(gp[:, column[j]], rest_rot[j])[0] for j in ids}
    targets = {j: _target(world[j], value, frame, frame_range, custom, posed.get(j)) for j in ids}
    for j, src in (mirror or {}).items():
        targets[j] = mirror_world(targets[src])
    frozen = set(ids)
    # Parent-first: a frozen joint's new world orientation depends on its (possibly edited) parent.
    for j in ids:
        p = parents[j]
        if offset:
            off = tf.quat_multiply(targets[j], tf.quat_inverse(world[j][frame]))
            want_world = tf.quat_multiply(np.broadcast_to(off, world[j].shape), world[j])
        else:
            want_world = np.broadcast_to(targets[j], world[j].shape)
        solved = basis_for_world(sk, j, None if p < 0 else g[:, column[p]], want_world, rest_rot[j])
        original = motion.rotations[:, j]
        solved = np.where((np.sum(solved * original, -1) < 0)[:, None], -solved, solved)
        rotations[:, j] = np.where(weight[:, None] == 0, original, tf.quat_slerp(original, solved, weight))
        if any(k in frozen and k != j for k in sk.subtree(j)):
            g = poses(rotations)
