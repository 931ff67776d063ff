"""Freeze joints on Blender data: a copy of the action with the frozen bones' rotation curves rewritten.

Only the frozen joints (and, in WORLD space, their ancestors, which FK needs) are
sampled into a Motion; every other curve is copied with the action, bit-identical.
Frames and ranges in the options are Blender frames.

What is read and written (the keys are the data; a manual frame range is playback):
* The edit reads the keys' whole span, whatever the action's manual frame range
  (``use_frame_range``) says, and the result keeps that range as it is.
* A range holds the frames inside it (``--range 3.5:8.5`` freezes frames 4..8); one with
  no frame inside is refused. A reference frame that is not a frame of the action
  (``--frame 2.5``) is the pose Blender plays there.
* The frozen bones' rotation curves are rewritten with a key on every frame of the span:
  where the freeze does not act (weight 0) the keys are the source's own numbers as
  Blender plays them there, bit-identical at its keys, so no frame outside what was
  asked for changes.
* In WORLD space the orientation must hold between frames too (Blender plays sub-frames:
  motion blur, time remapping, NLA scale): the curves also get keys where the ancestors
  have keys inside the range (FBX imports key on sub-frames), and where Blender's
  interpolation between two keys would drift more than ``BETWEEN_FRAMES_TOL`` at their
  midpoint, a key there too (halving again, at most ``MAX_SPLITS`` times).
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import bpy
import numpy as np

from ...core import Motion
from ...core import transforms as tf
from ...core.edits import freeze as core
from ...core.edit import Details
from ...core.edits.freeze import FreezeOptions
from ...core.errors import InputError
from .. import quality, read, write
from ..armature import require_armature
from ..channels import ChannelValues, rotation_prop
from ..bones import expand_bones, selected_bones
from .base import Edit, EditContext, Hint, Steps, new_result

BETWEEN_FRAMES_TOL = 1e-4   # radians a WORLD hold may drift between two keys, at their midpoint
MAX_SPLITS = 5              # halvings of a segment between two keys at most (keys 1/32 frame apart)
CHUNK = 1 << 15             # samples solved at once: bounds the memory of a long take (a read passes over its keys)


@dataclass(frozen=True)
class FreezeDetails(Details):
    """Freeze's own --json keys."""
    bones: list[str]                    # the bones rewritten (mirror counterparts included)
    frozen_frames: list[float]          # the first and last frames the range holds


@dataclass(frozen=True)
class Plan:
    """Where a freeze reads and writes, in Blender frames."""
    base: np.ndarray                    # the action's frames: the keys' span (``ActionSource.grid``)
    frozen: tuple[str, ...]             # the bones rewritten (mirror counterparts included)
    needed: tuple[int, ...]             # joint ids sampled: the frozen ones and, in WORLD, their ancestors
    span: tuple[float, float]           # the first and last frames the range holds (``core.covered_range``)
    blend: float                        # frames of blend-in before the span and of blend-out after it
    reference: float | None             # the reference frame, when the value or the offset uses one

    def weights(self, frames: np.ndarray) -> np.ndarray:
        return core.weights_at(frames, self.span[0], self.span[1], self.blend, self.blend)


def freeze_action(obj: bpy.types.Object, options: FreezeOptions, context: EditContext) -> Steps:
    """Freeze (or offset) the options' bones in a copy of the action, assigned to ``obj`` (steps: read,
    core, write; nothing is written before the last)."""
    require_armature(obj)
    bones = expand_bones(obj, options.bones, options.children, verb=core.SPEC.verb or core.SPEC.name)
    mirror = mirror_pairs(obj, bones) if options.mirror else {}
    src = read.open_action(obj, context.resolve(options.action).action, context.scene)
    plan = make_plan(src, bones, mirror, options)
    base = src.read(plan.base, joints=plan.needed).motion
    src.release(keep={src.skeleton.names[j] for j in plan.needed})     # what playback needs from here on
    yield context.mark("read", 0.3)
    pose = current_pose(obj, base) if options.value == "pose" else None
    held = _hold(src, base, plan, options, bones, mirror, pose)
    frames, rotations, residual = solve_for_playback(src, plan, held, options.space, base)
    values = written_values(src, plan, frames, rotations)
    fps = base.fps
    del base
    src.release()
    yield context.mark("core", 0.6)
    new = write.rewrite_channels(obj, src.action, f"{src.action.name}_frozen", frames, values)
    context.mark("write", 1.0)
    # The source and the result as played around the frozen range, on the source's time base.
    at = quality.analysis_frames(float(plan.base[0]), float(plan.base[-1]), src.fps, plan.span)
    measured = quality.measure(obj, context.scene, src.action, new, at)
    warnings = list(src.warnings) + _residual_warning(residual, options.space)
    return new_result(obj, new, [src.action], plan.base, fps, _message(src.action.name, new.name, bones, mirror,
                                                                       plan, options),
                      FreezeDetails(list(plan.frozen), [plan.span[0], plan.span[1]]), measured, warnings)


def make_plan(src: read.ActionSource, bones: Sequence[str], mirror: dict[str, str], options: FreezeOptions) -> Plan:
    """Where the freeze reads and writes. A range outside the action or holding none of its frames,
    and a reference frame outside it, are InputErrors; the reference frame is checked only when
    used (Hold = Frame, or an offset), so a Frame left at its default never refuses Rest."""
    base = src.grid()
    sk = src.skeleton
    needed = {sk.index(b) for b in bones} | {sk.index(b) for b in mirror}
    if options.space == "WORLD":
        for j in list(needed):
            needed.update(sk.ancestors(j))
    first, last = float(base[0]), float(base[-1])
    rng = options.frame_range
    if rng is not None:
        _check_inside(rng[0], first, last, "range start")
        _check_inside(rng[1], first, last, "range end")
    span = core.covered_range(base, rng)
    reference = None
    if options.value == "frame" or options.offset:
        reference = float(options.frame) if options.frame is not None else span[0]
        _check_inside(reference, first, last, "frame")
    frozen = tuple(bones) + tuple(b for b in mirror if b not in bones)
    return Plan(base, frozen, tuple(sorted(needed)), span, float(options.blend), reference)


def _check_inside(frame: float, first: float, last: float, what: str) -> None:
    if not first - core.ON_FRAME <= float(frame) <= last + core.ON_FRAME:
        raise InputError(f"{what} {float(frame):g} is outside the action's frames {first:g}..{last:g}")


def _hold(src: read.ActionSource, base: Motion, plan: Plan, options: FreezeOptions, bones: Sequence[str],
          mirror: dict[str, str], pose: Motion | None) -> core.Hold:
    """What the bones hold, from the action's frames; a reference frame between them is read as played."""
    reference, frame = None, plan.base[0]
    if plan.reference is not None:
        k = int(np.argmin(np.abs(plan.base - plan.reference)))
        if abs(plan.base[k] - plan.reference) <= core.ON_FRAME:
            frame = float(plan.base[k])       # on a frame: that sample, bit for bit
        else:
            reference = src.read(np.array([plan.reference]), joints=plan.needed).motion
    on_frames = options.replace(frame=frame, frame_range=plan.span)     # the adapter's frames, checked above
    return core.hold(base, on_frames, joints=bones, mirror=mirror, pose=pose, times=plan.base, reference=reference)


def _message(action: str, new: str, bones: Sequence[str], mirror: dict[str, str], plan: Plan,
             options: FreezeOptions) -> str:
    """One line: what was frozen and how, and over which frames when a range was given (those it holds)."""
    what = {"frame": f"the pose at frame {plan.reference:g}" if plan.reference is not None else "",
            "rest": "the rest pose", "mean": "the mean pose", "custom": "a custom rotation",
            "pose": "the current pose"}[options.value]
    if options.offset:
        what += f" relative to frame {plan.reference:g}"
    mirrored = f", mirrored to {', '.join(mirror)}" if mirror else ""
    frames = f", frames {plan.span[0]:g}..{plan.span[1]:g}" if options.frame_range is not None else ""
    return (f"{'Offset' if options.offset else 'Froze'} {', '.join(bones)} in {action} "
            f"({options.space}, {what}{mirrored}{frames}) as {new}")


def _residual_warning(residual: float, space: str) -> list[str]:
    """A warning when WORLD drifts between keys beyond the promise even with keys MAX_SPLITS halvings apart."""
    if space != "WORLD" or residual <= BETWEEN_FRAMES_TOL:
        return []
    return [f"between frames the held orientation still drifts up to {np.degrees(residual):.3g} degrees "
            f"(keys 1/{2 ** MAX_SPLITS} frame apart): its ancestors turn too fast there to hold between keys"]


# --------------------------------------------------------------------------- where Blender plays

def solve_for_playback(src: read.ActionSource, plan: Plan, held: core.Hold, space: str,
                       base: Motion) -> tuple[np.ndarray, dict[str, np.ndarray], float]:
    """(frames to key, {frozen bone: (N, 4) rotations there}, largest drift left between keys, radians).

    The frames are the action's (``base``: the motion read there), plus the key times inside the
    range of the curves the held bones' playback depends on; in WORLD space, a segment between
    two keys whose midpoint Blender would play further than BETWEEN_FRAMES_TOL from the hold
    gets a key there, and its halves are checked in turn.
    """
    extra = _key_times(src, plan, held, space)
    frames = np.union1d(plan.base, extra)
    rotations = _solved(src, plan, held, frames, motion=None if len(extra) else base)
    if space != "WORLD":
        return frames, rotations, 0.0
    # Where the freeze acts at both keys (the range and its blends): at the range's edges without a
    # blend, Blender steps from the source to the hold between two keys, as asked.
    w = plan.weights(frames)
    pairs = np.flatnonzero((w[:-1] > 0) & (w[1:] > 0))
    segments = np.stack([frames[pairs], frames[pairs + 1]], -1)
    residual = 0.0
    for split in range(MAX_SPLITS + 1):
        if not len(segments):
            break
        mids = segments.mean(axis=1)
        drift, at_mid = _check_midpoints(src, plan, held, frames, rotations, segments)
        # Keys closer than float32 can tell apart (frames past about 10^5) are not split further.
        bad = (drift > BETWEEN_FRAMES_TOL) & _separable(segments)
        residual = float(drift.max(initial=0.0))
        if not bad.any() or split == MAX_SPLITS:
            break
        frames, rotations = _merge(frames, rotations, mids[bad], {b: q[bad] for b, q in at_mid.items()})
        halves = np.concatenate([np.stack([segments[bad, 0], mids[bad]], -1),
                                 np.stack([mids[bad], segments[bad, 1]], -1)])
        segments = halves[np.argsort(halves[:, 0])]
    return frames, rotations, residual


def _separable(segments: np.ndarray) -> np.ndarray:
    """(S,) whether a segment's midpoint is a key float32 keeps apart from both ends."""
    mids = segments.mean(axis=1)
    return (segments[:, 1] - segments[:, 0]) > 8 * np.spacing(np.abs(mids).astype(np.float32)).astype(np.float64)


def _key_times(src: read.ActionSource, plan: Plan, held: core.Hold, space: str) -> np.ndarray:
    """Key times inside the blended range, off the action's frames, of the curves the held bones'
    playback depends on: in WORLD their ancestors' and their own; with an offset their own."""
    if space != "WORLD" and not held.offset:
        return np.empty(0)
    sk = src.skeleton
    names = set(plan.frozen)
    if space == "WORLD":
        names |= {sk.names[a] for b in plan.frozen for a in sk.ancestors(b)}
    base32 = plan.base.astype(np.float32)
    keyed = [c.co[:, 0] for c in src.curves if c.bone in names and len(c.co)
             and not (len(c.co) == len(base32) and np.array_equal(c.co[:, 0], base32))]   # dense: keyed on the frames
    if not keyed:
        return np.empty(0)
    t = np.unique(np.concatenate(keyed).astype(np.float64))
    t = t[(t > plan.span[0] - plan.blend) & (t < plan.span[1] + plan.blend)]
    k = np.clip(np.searchsorted(plan.base, t), 1, max(1, len(plan.base) - 1))
    near = np.minimum(np.abs(plan.base[k] - t), np.abs(plan.base[k - 1] - t)) if len(plan.base) > 1 else \
        np.abs(plan.base[0] - t)
    apart = np.maximum(core.ON_FRAME, 4 * np.spacing(np.abs(t).astype(np.float32)).astype(np.float64))
    return t[near > apart]          # off the frames, also once stored as float32 keys


def _solved(src: read.ActionSource, plan: Plan, held: core.Hold, frames: np.ndarray, check: bool = True,
            motion: Motion | None = None) -> dict[str, np.ndarray]:
    """{frozen bone: (N, 4)} the held rotations at ``frames`` (the source's own where the weight is 0),
    CHUNK frames at a time (each sample is solved on its own); ``check``: refuse a WORLD hold under
    an unevenly scaled ancestor (``core.check_orientation_held``); ``motion``: the motion already
    read at ``frames``."""
    out = {b: np.empty((len(frames), 4)) for b in plan.frozen}
    for a in range(0, len(frames), CHUNK):
        part = frames[a:a + CHUNK]
        m = src.read(part, joints=plan.needed).motion if motion is None else \
            motion.take(np.arange(a, a + len(part)))
        solved = core.apply_hold(m, held, plan.weights(part), part, check)
        for b, q in out.items():
            q[a:a + len(part)] = solved.rotations[:, m.skeleton.index(b)]
    return out


def _merge(frames: np.ndarray, rotations: dict[str, np.ndarray], new: np.ndarray,
           new_rotations: dict[str, np.ndarray]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Frames and rotations with the ``new`` frames (none of them there yet) put in order."""
    order = np.argsort(np.concatenate([frames, new]), kind="stable")
    merged = np.concatenate([frames, new])[order]
    return merged, {b: np.concatenate([q, new_rotations[b]])[order] for b, q in rotations.items()}


def _check_midpoints(src: read.ActionSource, plan: Plan, held: core.Hold, frames: np.ndarray,
                     rotations: dict[str, np.ndarray],
                     segments: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(drift (S,) radians, {frozen bone: (S, 4) the hold}) at the midpoints of ``segments`` (S, 2),
    between keys at ``frames`` holding ``rotations``; CHUNK midpoints at a time."""
    values = written_values(src, plan, frames, rotations)
    drift = np.empty(len(segments))
    at_mid = {b: np.empty((len(segments), 4)) for b in plan.frozen}
    for a in range(0, len(segments), CHUNK):
        part = segments[a:a + CHUNK]
        solved = _solved(src, plan, held, part.mean(axis=1), check=False)
        drift[a:a + CHUNK] = _drift(src, plan, frames, values, part, solved)
        for b, q in solved.items():
            at_mid[b][a:a + CHUNK] = q
    return drift, at_mid


def _drift(src: read.ActionSource, plan: Plan, frames: np.ndarray, values: ChannelValues,
           segments: np.ndarray, at_mid: dict[str, np.ndarray]) -> np.ndarray:
    """(S,) radians: at each segment's midpoint, how far what Blender plays between its two keys (the
    key ``values`` at ``frames`` interpolated linearly) is from the hold there, for the frozen bone
    that is furthest off; a frozen bone's error adds to its frozen descendants'."""
    left, right = np.searchsorted(frames, segments[:, 0]), np.searchsorted(frames, segments[:, 1])
    sk = src.skeleton
    own, worst = {}, np.zeros(len(segments))
    for bone in sorted(plan.frozen, key=sk.index):       # parent-first
        mode = src.modes[bone]
        v = values[bone][rotation_prop(mode)].astype(np.float32).astype(np.float64)   # as Blender stores them
        err = tf.quat_angle(read.played_rotation(0.5 * (v[left] + v[right]), mode), at_mid[bone])
        own[bone] = err + sum((own[sk.names[a]] for a in sk.ancestors(bone) if sk.names[a] in own), 0.0)
        worst = np.maximum(worst, own[bone])
    return worst


# --------------------------------------------------------------------------- the keys written

def written_values(src: read.ActionSource, plan: Plan, frames: np.ndarray,
                   rotations: dict[str, np.ndarray]) -> ChannelValues:
    """{bone: {rotation property: (N, k)}} the frozen bones' keys at ``frames``: where the weight is 0
    the source's own numbers as Blender plays them (bit-identical at its keys), elsewhere the
    rotations in the bone's mode, following on from them without a turn or a sign flip."""
    return write.rotation_keys(src, frames, {bone: rotations[bone] for bone in plan.frozen}, plan.weights(frames))


def mirror_pairs(obj: bpy.types.Object, bones: Sequence[str]) -> dict[str, str]:
    """{counterpart: bone} for the bones' mirror counterparts (``bpy.utils.flip_name``).

    A bone whose counterpart is also in ``bones`` is the source only if it comes first;
    a bone without a counterpart (Spine, Head) is frozen without one.
    """
    pairs = {}
    chosen = set(bones)
    for b in bones:
        other = bpy.utils.flip_name(b)
        if other == b or other in pairs or b in pairs:
            continue
        if other not in obj.pose.bones:
            continue
        if other in chosen and bones.index(other) < bones.index(b):
            continue
        pairs[other] = b
    if not pairs:
        raise InputError(f"none of {', '.join(bones)} has a mirror counterpart (Left/Right, .L/.R, _l/_r names)")
    return pairs


def current_pose(obj: bpy.types.Object, motion: Motion) -> Motion:
    """The pose bones' current values (keyed or not) as a one-frame Motion on ``motion``'s skeleton."""
    names = motion.skeleton.names
    rot = np.empty((1, len(names), 4))
    loc = np.empty((1, len(names), 3))
    scale = np.empty((1, len(names), 3))
    for j, name in enumerate(names):
        pb = obj.pose.bones[name]
        if pb.rotation_mode == "QUATERNION":
            q = np.array(pb.rotation_quaternion, float)
            rot[0, j] = q / np.linalg.norm(q) if np.linalg.norm(q) > 0 else (1.0, 0.0, 0.0, 0.0)
        elif pb.rotation_mode == "AXIS_ANGLE":
            rot[0, j] = tf.axis_angle_to_quat(np.array(pb.rotation_axis_angle, float))
        else:
            rot[0, j] = tf.euler_to_quat(np.array(pb.rotation_euler, float), pb.rotation_mode)
        loc[0, j] = pb.location
        scale[0, j] = pb.scale
    return Motion(motion.skeleton, motion.fps, rot, loc, scale)


def hints(obj: bpy.types.Object, options: FreezeOptions) -> tuple[Hint, ...]:
    """With Mirror on, the counterparts the selected (or given) bones are mirrored to, under the bones."""
    if not options.mirror or obj is None or obj.type != "ARMATURE":
        return ()
    bones = list(options.bones) or list(selected_bones(obj))
    if not bones:
        return ()
    try:
        pairs = mirror_pairs(obj, bones)
    except InputError as exc:
        return (Hint(str(exc), None, "ERROR"),)
    names = list(pairs)
    shown = ", ".join(names) if len(names) <= 3 else f"{', '.join(names[:2])} and {len(names) - 2} more"
    return (Hint(f"Mirrored to {shown}", None, "MOD_MIRROR"),)


EDIT = Edit(core.SPEC, run=freeze_action, hints=hints)
