"""Freeze joints at a constant rotation, or add a constant offset to their motion.

Spaces:
* LOCAL: the joint's rotation relative to its parent (its basis rotation) is held.
* WORLD: the joint's orientation in skeleton space is held while its parent moves;
  the local rotation is solved sample by sample through FK, parent-first.

World orientations are measured from the rest orientation, in skeleton axes:
``W_j = R(G_j) @ R(B_j)^-1`` with G the posed and B the rest transform and R the polar
rotation (``core.orientation``), so the rest pose has W = identity in both spaces. The
solve is exact when the joint's parent transform is a rotation times a uniform scale
(an object's or bones' uniform scale included); under an ancestor scaled unevenly the
bone's axes shear as the parent turns and nothing can hold them, so that is refused
(an InputError naming the bone and the ancestor).

Values: ``'frame'`` (the pose at a reference frame), ``'rest'``, ``'mean'`` (over the
range), ``'custom'`` (a quaternion) or ``'pose'`` (a pose given as a one-frame Motion: in
Blender, the pose bones' current values, keyed or not).

Time: ``hold`` works out what is held from the motion's frames; ``apply_hold`` applies it
to any samples of the motion (between frames too: the adapter adds the times where the
ancestors have keys, so that WORLD holds wherever Blender plays). Samples carry times in
frames (``times``; default the frame indices). A range holds the samples inside it
(3.5..8.5 holds frames 4..8). Inside the range the weight is 1; it ramps to 0 over
``blend_in`` frames before and ``blend_out`` frames after (smoothstep of the time).

Mirror: ``mirror`` maps joints to the joint whose target they take mirrored across the
X = 0 plane of the skeleton (zombie arms: one rotation typed for the left arm holds both).
The mirror is taken in skeleton space: a WORLD target ``W`` becomes ``M W M`` with
``M = diag(-1, 1, 1)``; a LOCAL target (a basis rotation) is taken to skeleton space with
the parent at rest, mirrored, and brought back into the other joint's rest axes.
"""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from .. import fk
from .. import transforms as tf
from ..errors import InputError
from ..motion import Motion
from ..edit import EditSpec
from ..options import Choice, Cli, Options, option, parse_frame_range, parse_quaternion
from ..orientation import basis_for_world, mean_rotation, rest_rotations, world_rotations_of_poses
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


@dataclass(frozen=True)
class FreezeOptions(Options):
    """Freeze joints: hold bones at a constant rotation, or add a constant offset to them."""
    bones: tuple = option((), "bones", "Bones", "Bones to freeze, comma-separated (default: the selected bones)",
                          in_panel=False, from_selection=True,
                          cli=Cli(metavar="A,B", required=True, help="bone names, comma-separated"))
    action: str = option("", "action", "Action", "Source action (default: the armature's current one)",
                         cli=Cli(flags=("--action",), metavar="X", help="action to read (default: the armature's)"))
    value: str = option("frame", "choice", "Hold", "What the bones hold (or, with Offset, move toward)",
                        choices=VALUE_CHOICES,
                        cli=Cli(choice_flags=("rest", "mean", "pose"), group="value",
                                choice_help={"pose": "hold: the current pose, the pose bones' values as the .blend "
                                                     "file stores them (what was posed when it was saved, keyed "
                                                     "or not)"}))
    frame: float | None = option(None, "frame", "Frame", "Frame to hold, or the offset's reference frame",
                                 shown=lambda o: o.value == "frame" or o.offset,
                                 cli=Cli(metavar="N", help="hold the pose at frame N, as played there (with "
                                                           "--rest/--mean/--pose/--euler/--quat: the offset's "
                                                           "reference)"))
    rotation_wxyz: tuple | None = option(
        None, "rotation", "Rotation", "The rotation to hold, relative to the rest pose",
        shown=lambda o: o.value == "custom",
        cli=Cli(flags=("--euler",), metavar="X,Y,Z[:ORDER]", group="value",
                sets={"value": "custom"}, help="hold a rotation in degrees (default XYZ)",
                extra=(("--quat", "W,X,Y,Z", "hold a quaternion", parse_quaternion),)))
    mirror: bool = option(False, "bool", "Mirror",
                          "Also freeze each bone's counterpart on the other side (Left/Right, .L/.R, _l/_r) "
                          "with the rotation mirrored across the armature's X axis",
                          cli=Cli(help="also freeze the bones' mirror counterparts, mirrored across X"))
    space: str = option("LOCAL", "choice", "Space", "Where the rotation is held", choices=SPACE_CHOICES)
    frame_range: tuple | None = option(None, "frame_range", "Range", "Freeze only a frame range", advanced=True,
                                       cli=Cli(flags=("--range",), metavar="A:B", parse=parse_frame_range,
                                               help="freeze the frames inside A:B (3.5:8.5 freezes 4..8; "
                                                    "default: all)"))
    blend: float = option(0.0, "frames", "Blend", "Frames over which the freeze fades in before the range "
                          "and out after it", unit="FRAMES", min=0.0,
                          advanced=True, drawn=lambda o: o.frame_range is not None,
                          cli=Cli(metavar="N", help="blend-in and blend-out frames"))
    offset: bool = option(False, "bool", "Offset", "Add a constant offset to the joints' motion instead of holding",
                          advanced=True,
                          cli=Cli(help="add a constant offset instead of holding"))
    children: bool = option(False, "bool", "Children", "Also freeze the bones' children", advanced=True,
                            cli=Cli(help="also freeze the bones' children"))

    def check(self) -> None:
        if self.offset and self.value == "frame":
            raise InputError("an offset needs a target other than the frame itself: "
                             "rest, mean or a custom rotation (--rest, --mean, --euler or --quat)")
        if self.value == "frame" and self.frame is None:
            raise InputError("choose what to hold: --frame N, --rest, --mean, --pose, --euler X,Y,Z or "
                             "--quat W,X,Y,Z")
        if self.value == "custom" and self.rotation_wxyz is None:
            raise InputError("a custom freeze value needs a rotation")


SPEC = EditSpec(name="freeze", options=FreezeOptions, label="Freeze Joints",
                description="Hold the selected bones at a constant rotation, or add a constant offset to them",
                operator="freeze_joints", icon="FREEZE", button="Freeze Selected Bones")


def freeze(motion: Motion, options: FreezeOptions, *, joints: Iterable[str | int] | None = None,
           mirror: dict[str, str] | dict[int, int] | None = None, times: np.ndarray | None = None,
           pose: Motion | None = None, reference: Motion | None = None) -> Motion:
    """A new Motion whose joints hold a rotation (or carry an offset) in ``options.space``.

    ``options`` are validated options (``FreezeOptions.validate``: choices and the rules between
    fields are checked there, once). ``joints``: the joints frozen (names or ids; default
    ``options.bones``; the adapter passes them expanded with their children). ``times`` (N,)
    increasing: the time of each sample in frames (default 0..N-1, the motion's frame indices);
    ``options.frame`` (default: the first sample), ``frame_range`` and ``blend`` are in the same units.
    ``frame`` is the reference frame for ``value='frame'`` and for ``offset`` (a sample's time;
    ``reference``, a one-frame Motion, gives the pose there instead, e.g. between samples);
    ``frame_range`` is (a, b), default all: it holds the samples inside it (see
    ``covered_range``). ``pose``: for ``value='pose'``, a one-frame Motion on the same skeleton
    holding the pose. ``mirror``: {joint: source joint} (names or ids): those joints take their
    source's target mirrored across X (they are frozen too; see the module docstring).
    """
    times = sample_times(motion, times)
    rng = covered_range(times, options.frame_range)
    held = hold(motion, options, joints=joints, mirror=mirror, times=times, pose=pose, reference=reference)
    return apply_hold(motion, held, weights_at(times, rng[0], rng[1], options.blend, options.blend), times)


@dataclass(frozen=True)
class Hold:
    """What the frozen joints hold: per joint id, a basis rotation (LOCAL) or a skeleton-space
    orientation (WORLD); with ``offset``, the constant turn added to each sample's instead.

    It is computed once from the motion's frames (``hold``) and applied to any samples of the
    same motion (``apply_hold``): between frames too, where Blender also plays.
    """
    space: str
    offset: bool
    targets: dict           # {joint id: (4,) quaternion (w, x, y, z)}

    @property
    def joints(self) -> list[int]:
        """The frozen joints' ids, parent-first."""
        return sorted(self.targets)


def sample_times(motion: Motion, times: np.ndarray | None) -> np.ndarray:
    """(N,) float times of the motion's samples (default its frame indices), checked to increase."""
    if times is None:
        return np.arange(motion.n_frames, dtype=float)
    times = np.asarray(times, float).reshape(-1)
    if len(times) != motion.n_frames or (len(times) > 1 and not np.all(np.diff(times) > 0)):
        raise ValueError(f"times must be {motion.n_frames} increasing numbers")
    return times


ON_FRAME = 1e-4     # frames: a time this close to a sample's is that sample's (float32 key times)


def covered_range(times: np.ndarray, frame_range: tuple | None) -> tuple[float, float]:
    """(first, last) sample times inside ``frame_range`` (a, b): a range holds the frames inside it
    (3.5..8.5 on whole frames holds 4..8); one outside the samples, or with none inside, is an InputError."""
    first, last = float(times[0]), float(times[-1])
    if frame_range is None:
        return first, last
    a, b = float(frame_range[0]), float(frame_range[1])
    if not first - ON_FRAME <= a <= b <= last + ON_FRAME:
        raise InputError(f"frame range {a:g}..{b:g} is outside the motion's frames {first:g}..{last:g}")
    inside = times[(times >= a - ON_FRAME) & (times <= b + ON_FRAME)]
    if not len(inside):
        before, after = times[times < a][-1], times[times > b][0]
        raise InputError(f"frame range {a:g}..{b:g} holds no frame (the frames on either side are {before:g} "
                         f"and {after:g}): a range freezes the frames inside it")
    return float(inside[0]), float(inside[-1])


def hold(motion: Motion, options: FreezeOptions, *, joints: Iterable[str | int] | None = None,
         mirror: dict[str, str] | dict[int, int] | None = None, times: np.ndarray | None = None,
         pose: Motion | None = None, reference: Motion | None = None) -> Hold:
    """What ``freeze`` holds (its arguments, see there), from the motion's frames: 'mean' averages
    the samples inside ``options.frame_range``; the reference pose is only read for 'frame' and offsets."""
    space, value, offset = options.space, options.value, options.offset
    sk = motion.skeleton
    mirror_ids = {_joint_id(sk, d): _joint_id(sk, s) for d, s in (mirror or {}).items()}
    ids = sorted({_joint_id(sk, j) for j in (options.bones if joints is None else joints)} | set(mirror_ids))
    times = sample_times(motion, times)
    a, b = covered_range(times, options.frame_range)
    rotation = _check_arguments(sk, ids, options, pose)
    frame = times[0] if options.frame is None else options.frame
    ref = _reference(motion, times, frame, reference) if value == "frame" or offset else None
    rest_rot = rest_rotations(sk)
    inside = (times >= a - ON_FRAME) & (times <= b + ON_FRAME)
    known = {"mean": motion.take(np.flatnonzero(inside)) if value == "mean" else None, "frame": ref, "pose": pose}
    targets = {}
    for j in sorted(set(ids) - set(mirror_ids)):
        own = _orientations(known.get(value), j, space, rest_rot)
        targets[j] = _target(own, value, rotation)
    for j, src in mirror_ids.items():
        targets[j] = mirror_world(targets[src]) if space == "WORLD" else \
            mirror_local(targets[src], rest_rot[src], rest_rot[j])
    if offset:
        targets = {j: tf.quat_multiply(q, tf.quat_inverse(_reference_orientation(ref, j, space, rest_rot)))
                   for j, q in targets.items()}
    return Hold(space, bool(offset), targets)


def _reference(motion: Motion, times: np.ndarray, frame: float, reference: Motion | None) -> Motion:
    """The one-frame pose at the reference frame: ``reference``, else the sample at ``frame``."""
    if reference is not None:
        if reference.skeleton.names != motion.skeleton.names:
            raise InputError("the reference pose must be a one-frame motion of the same skeleton")
        return reference.take([0])
    k = int(np.argmin(np.abs(times - float(frame))))
    if abs(times[k] - float(frame)) > ON_FRAME:
        where = "outside" if not times[0] <= float(frame) <= times[-1] else "not one of"
        raise InputError(f"reference frame {float(frame):g} is {where} the motion's frames "
                         f"{times[0]:g}..{times[-1]:g}")
    return motion.take([k])


def _reference_orientation(ref: Motion | None, j: int, space: str, rest_rot: QuatWXYZ) -> QuatWXYZ:
    """(4,) joint j's orientation in the one-frame reference pose (an offset is measured from it)."""
    own = _orientations(ref, j, space, rest_rot)
    assert own is not None                      # an offset always reads its reference pose
    return own[0]


def _orientations(m: Motion | None, j: int, space: str, rest_rot: QuatWXYZ) -> QuatWXYZ | None:
    """(F, 4) joint j's basis rotations (LOCAL) or skeleton-space orientations (WORLD) in ``m``."""
    if m is None:
        return None
    if space == "LOCAL":
        return np.asarray(m.rotations[:, j])
    sk = m.skeleton
    kept = sorted({j} | set(sk.ancestors(j)))
    g = fk.local2global(sk, m.rotations, m.locations, m.scales, joints=kept)
    return world_rotations_of_poses(g[:, kept.index(j)], rest_rot[j])


def _check_arguments(sk: Skeleton, ids: list[int], options: FreezeOptions, pose: Motion | None) -> QuatWXYZ | None:
    """Refuse what validated options still leave open (InputError); returns the custom rotation, normalised."""
    if not ids:
        raise InputError("choose at least one joint to freeze")
    if options.value == "pose" and (pose is None or pose.n_frames < 1 or pose.skeleton.names != sk.names):
        raise InputError("the current-pose freeze value needs the pose (a one-frame motion of the same skeleton)")
    if options.value != "custom" or options.rotation_wxyz is None:
        return None
    return tf.quat_normalize(np.asarray(options.rotation_wxyz, float).reshape(4))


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


def blend_weights(n: int, a: float, b: float, blend_in: float, blend_out: float) -> np.ndarray:
    """Per-frame weight of frames 0..n-1: 1 on [a, b], smoothstep ramps of blend_in / blend_out frames outside."""
    return weights_at(np.arange(n, dtype=float), a, b, blend_in, blend_out)


def weights_at(times: np.ndarray, a: float, b: float, blend_in: float, blend_out: float) -> np.ndarray:
    """Weight at each of ``times``: 1 on [a, b], smoothstep ramps over ``blend_in`` before and
    ``blend_out`` after (the same curve between frames as on them)."""
    if blend_in < 0 or blend_out < 0:
        raise InputError("blend frames must be zero or more")
    t = np.asarray(times, float)
    w = ((t >= a - ON_FRAME) & (t <= b + ON_FRAME)).astype(float)
    if blend_in:
        x = (t - (a - blend_in)) / blend_in
        m = (t < a - ON_FRAME) & (x > 0)
        w[m] = _smoothstep(x[m])
    if blend_out:
        x = ((b + blend_out) - t) / blend_out
        m = (t > b + ON_FRAME) & (x > 0)
        w[m] = _smoothstep(x[m])
    return w


def _smoothstep(x):
    return x * x * (3 - 2 * x)


def _target(own: QuatWXYZ | None, value: str, custom: QuatWXYZ | None) -> QuatWXYZ:
    """The held rotation, from the joint's (F, 4) rotations ``own`` in the chosen space: the range's
    samples for 'mean', the reference (or current) pose for 'frame' and 'pose'."""
    if value == "rest":
        return np.array([1.0, 0, 0, 0])
    if value == "custom":
        assert custom is not None               # validate: a custom value has its rotation
        return custom
    assert own is not None                      # hold reads the rotations its value needs
    if value == "frame":
        return np.asarray(own[0], float)            # the sample itself, bit for bit
    if value == "pose":
        return tf.quat_normalize(np.asarray(own[0], float))
    return mean_rotation(own)


def apply_hold(motion: Motion, held: Hold, weight: np.ndarray, times: np.ndarray | None = None,
               check: bool = True) -> Motion:
    """``motion`` (any samples: the frames, or times between them) with the held joints blended from
    their own rotations toward the hold by ``weight`` (N,); only rotations change. ``times``: the
    samples' times, for messages (default their indices). ``check=False`` skips the refusal of a
    WORLD hold under an unevenly scaled ancestor (``check_orientation_held``: for samples between
    ones already checked, whose scales are interpolated)."""
    rotations = np.array(motion.rotations)          # the rest is shared
    weight = np.asarray(weight, float)
    if held.space == "LOCAL":
        for j, target in held.targets.items():
            rotations[:, j] = _apply(motion.rotations[:, j], target, weight, held.offset)
    else:
        _freeze_world(motion, rotations, held, weight, sample_times(motion, times), check)
    return motion.with_rotations(rotations)


def _apply(q: QuatWXYZ, target: QuatWXYZ, weight: np.ndarray, offset: bool) -> QuatWXYZ:
    """Blend each sample from its own rotation toward the frozen one (or by the offset turn ``target``)."""
    if offset:
        identity = np.broadcast_to([1.0, 0, 0, 0], q.shape)
        ramp = tf.quat_slerp(identity, np.broadcast_to(target, q.shape), weight)
        return np.where(weight[:, None] == 0, q, tf.quat_normalize(tf.quat_multiply(ramp, q)))
    held = np.broadcast_to(target, q.shape)
    # slerp returns its end point exactly at weight 1, so the range is exactly constant.
    out = tf.quat_slerp(q, held, weight)
    return np.where(weight[:, None] == 0, q, out)


# A rotscale whose Gram matrix is further than this from a multiple of the identity shears the bone.
CONFORMAL_TOL = 1e-3


def _freeze_world(motion: Motion, rotations: QuatWXYZ, held: Hold, weight: np.ndarray, times: np.ndarray,
                  check: bool = True) -> None:
    """Solve local rotations (written into ``rotations``) so frozen joints hold their skeleton-space orientation."""
    sk = motion.skeleton
    ids = held.joints
    rest_rot = rest_rotations(sk)
    parents = {j: int(sk.parents[j]) for j in ids}
    # FK keeps only the frozen joints and their parents: (F, K, 4, 4), not every joint's.
    kept = sorted(set(ids) | {p for p in parents.values() if p >= 0})
    column = {j: k for k, j in enumerate(kept)}

    def poses(rot: QuatWXYZ) -> np.ndarray:
        return fk.local2global(sk, rot, motion.locations, motion.scales, joints=kept)

    g = poses(motion.rotations)
    active = weight > 0
    for j in ids if check else ():
        if parents[j] >= 0:
            check_orientation_held(sk, j, g[:, column[parents[j]]], motion.scales, times, active)
    # An offset turns each sample's own orientation, the one before any joint is edited.
    world = {j: world_rotations_of_poses(g[:, column[j]], rest_rot[j]) for j in ids} if held.offset else {}
    # Parent-first: a frozen joint's new world orientation depends on its (possibly edited) parent.
    for j in ids:
        p = parents[j]
        q = held.targets[j]
        want = tf.quat_multiply(np.broadcast_to(q, world[j].shape), world[j]) if held.offset else \
            np.broadcast_to(q, (motion.n_frames, 4))
        solved = basis_for_world(sk, j, None if p < 0 else g[:, column[p]], want, rest_rot[j])
        original = motion.rotations[:, j]
        solved = np.where((np.sum(solved * original, -1) < 0)[:, None], -solved, solved)
        rotations[:, j] = np.where(weight[:, None] == 0, original, tf.quat_slerp(original, solved, weight))
        if any(k in held.targets and k != j for k in sk.subtree(j)):
            g = poses(rotations)


def check_orientation_held(sk: Skeleton, j: int, parent_pose: np.ndarray, scales: np.ndarray,
                           times: np.ndarray, active: np.ndarray) -> None:
    """Refuse (InputError) a WORLD freeze of joint j where its parent's transform shears it.

    A bone under an ancestor scaled differently along its axes has axes that are not at right
    angles, and the shear changes as the ancestors turn, so no basis rotation can hold them
    still. Uniform scale (an object's or a bone's) keeps the axes square and is held exactly.
    ``parent_pose`` (N, 4, 4), ``scales`` (N, J, 3): the parent's poses and every joint's scale at
    the samples, at ``times`` (N,); ``active`` (N,): where the freeze acts.
    """
    # Rest matrices are rotations (to 1e-5): only the scales of the bones above can shear j.
    ancestors = sk.ancestors(j)
    if not any(np.ptp(scales[:, a], axis=-1).max(initial=0.0) > 0 for a in ancestors):
        return
    scales, times = scales[active], times[active]
    m = fk.rotscale_from_parent(sk, j, parent_pose[active])[..., :3, :3]
    gram = np.swapaxes(m, -1, -2) @ m
    size = np.trace(gram, axis1=-2, axis2=-1)[..., None, None] / 3.0
    off = np.abs(gram / np.where(size == 0, 1.0, size) - np.eye(3)).max(axis=(-2, -1))
    if not len(off) or off.max() <= CONFORMAL_TOL:
        return
    k = int(np.argmax(off))
    at = np.abs(np.asarray(scales[k], float))
    uneven = [a for a in ancestors if np.ptp(at[a]) > CONFORMAL_TOL * at[a].max()]
    who = uneven[0] if uneven else int(sk.parents[j])
    s = ", ".join(f"{v:.3g}" for v in np.asarray(scales[k][who]))
    raise InputError(f"cannot hold {sk.names[j]!r} in WORLD space: its ancestor {sk.names[who]!r} is scaled "
                     f"unevenly (scale {s} at frame {float(times[k]):g}), which shears the bone's axes as it "
                     f"turns; freeze it in LOCAL space, or give {sk.names[who]!r} the same scale on X, Y and Z")
