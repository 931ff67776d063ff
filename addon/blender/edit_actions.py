"""The three edits on Blender data: read the action, run the core edit, write a new action.

Shared by the operators and the CLI. Source actions are never modified: resample
writes a new action; freeze and splice copy the source action and rewrite only
the F-curves of the joints they change, so every other channel stays bit-identical.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import bpy
import numpy as np

from ..core import edits
from ..core.errors import InputError
from . import action_io, compat
from .armature import require_armature


@dataclass
class EditResult:
    action: object
    message: str
    data: dict
    warnings: list = field(default_factory=list)


def _noop(_fraction):
    pass


class _Phases:
    """Adds the seconds since the last mark to ``timings[phase]`` (when a dict is given).

    Phases: 'read' (opening the action: foreach_get of the keys, checks, sampling
    them into quaternions), 'core' (the edit itself, in numpy; for the default
    resample, evaluating the curves at the output times), 'write' (channel values,
    copying the action, F-curves and foreach_set).
    """

    def __init__(self, timings):
        self.timings = timings
        self.t = time.perf_counter()

    def mark(self, phase):
        now = time.perf_counter()
        if self.timings is not None:
            self.timings[phase] = self.timings.get(phase, 0.0) + (now - self.t)
        self.t = now


@dataclass(frozen=True)
class _Clip:
    """A source motion's timing, before (or without) sampling it: what output_plan reads."""
    fps: float
    n_frames: int

    @property
    def duration(self):
        return (self.n_frames - 1) / self.fps


# --------------------------------------------------------------------------- resample

def scene_rate(fps):
    """(fps, fps_base) for Blender: integer fps over a base, e.g. 29.97 -> (30, 1.001)."""
    fps = edits.resample.standard_rate(fps)
    whole = max(1, int(round(fps)))
    return whole, whole / fps


def resample_action(obj, action=None, fps=None, duration=None, factor=None, method="slerp",
                    lowpass=False, set_scene=True, scene=None, progress=_noop, timings=None):
    """Resample to ``fps`` (default: the scene's), a ``duration`` (s) or a speed ``factor``.

    With the default method the output keys are what Blender plays at the output
    times: every F-curve is evaluated there (so 120 to 29.97 fps or 240 fps reads
    between keys exactly as playback does) and its values are written as they are.
    'cubic' and ``lowpass`` resample the source's own frames in the core instead.
    ``timings`` (a dict) receives the seconds spent reading, in the core and writing.
    """
    phases = _Phases(timings)
    scene = scene or bpy.context.scene
    src = action_io.open_action(obj, action, scene)   # every key read once, checked
    grid = src.grid()
    frame_start = float(grid[0])
    frame_step = float(action_io.grid_step(grid))
    clip = _Clip(src.fps / action_io.grid_step(grid), len(grid))
    src_fps = src.fps
    phases.mark("read")
    progress(0.3)
    fps = src_fps if fps is None else edits.resample.standard_rate(fps)
    name = _resampled_name(src.action.name, fps if fps != src_fps else None, duration, factor)
    start = float(np.round(frame_start))
    if method == "slerp" and not lowpass:
        # What Blender plays at the output times, channel by channel, in each channel's own
        # values: the source's frames never become a Motion and no rotation is converted.
        fps_out, speed, n = edits.resample.output_plan(clip, fps, duration, factor)
        t = np.minimum(np.arange(n) / fps_out * speed, clip.duration)
        t[-1] = clip.duration
        values = src.evaluate(frame_start + t * (clip.fps * frame_step))
        src.release()
        phases.mark("core")
        progress(0.6)
        frames = start + np.arange(n)
        new = action_io.write_channels(obj, name, frames, values)
        out_duration = (n - 1) / fps_out
    else:
        motion, animated = src.sample(grid, clip.fps)
        src.release()
        phases.mark("read")
        out = edits.resample.resample(motion, fps=fps, duration=duration, factor=factor, method=method,
                             lowpass=lowpass)
        del motion
        phases.mark("core")
        progress(0.6)
        fps_out, n, out_duration = out.fps, out.n_frames, out.duration
        frames = start + np.arange(n)
        channels = {b: props for b, props in animated.items() if props}
        new = action_io.write_action(obj, out, name, frames, channels, src.modes)
    speed = clip.duration / out_duration if out_duration > 0 else 1.0
    _copy_markers(src.action, new, lambda f: edits.resample.retime_frame(f, frame_start, src_fps, fps_out, speed))
    if set_scene:
        scene.render.fps, scene.render.fps_base = scene_rate(fps_out)
        scene.frame_start, scene.frame_end = int(frames[0]), int(frames[-1])
    phases.mark("write")
    progress(1.0)
    message = (f"Resampled {src.action.name}: {clip.n_frames} frames at {clip.fps:.4g} fps to "
               f"{n} frames at {fps_out:.4g} fps ({new.name})")
    data = _common(obj, new, [src.action], frames, fps_out)
    data["source_fps"] = clip.fps
    return EditResult(new, message, data, list(src.warnings))


def _resampled_name(src, fps, duration, factor):
    parts = [src]
    if fps is not None:
        parts.append(f"{fps:.4g}fps")
    if duration is not None:
        parts.append(f"{duration:g}s")
    if factor is not None:
        parts.append(f"x{factor:g}")
    return "_".join(parts) if len(parts) > 1 else src + "_resampled"


def _copy_markers(source, target, remap):
    for m in source.pose_markers:
        target.pose_markers.new(m.name).frame = int(round(float(remap(m.frame))))


def _common(obj, action, sources, frames, fps):
    return {"armature": obj.name, "action": action.name, "source_actions": [a.name for a in sources],
            "frame_start": float(frames[0]), "frame_end": float(frames[-1]), "fps": float(fps)}


# --------------------------------------------------------------------------- freeze

def frame_index(read, frame, what="frame"):
    """Motion frame index of a Blender frame (must be inside the action's range)."""
    k = (float(frame) - read.frame_start) / read.frame_step
    if not -1e-6 <= k <= read.motion.n_frames - 1 + 1e-6:
        raise InputError(f"{what} {frame:g} is outside the action's frames "
                         f"{read.frame_start:g}..{read.frame_end:g}")
    return int(round(k))


def freeze_bones(obj, bones, action=None, value="frame", frame=None, rotation=None, space="LOCAL",
                 frame_range=None, blend=0.0, offset=False, children=False, scene=None, progress=_noop,
                 timings=None):
    """Freeze ``bones`` (names) of ``obj``; ``frame`` and ``frame_range`` are Blender frames.

    Only the frozen joints (and, in WORLD space, their ancestors, which FK needs) are
    sampled into a Motion; every other channel is copied with the action untouched.
    """
    phases = _Phases(timings)
    require_armature(obj)
    bones = _expand_bones(obj, bones, children)
    src = action_io.open_action(obj, action, scene or bpy.context.scene)
    grid = src.grid()
    sk = src.skeleton
    needed = {sk.index(b) for b in bones}
    if isinstance(space, str) and space.upper() == "WORLD":
        for j in list(needed):
            needed.update(sk.ancestors(j))
    read = src.read(grid, src.fps / action_io.grid_step(grid), joints=needed or None)
    src.release()
    phases.mark("read")
    progress(0.3)
    rng = None
    if frame_range is not None:
        rng = (frame_index(read, frame_range[0], "range start"), frame_index(read, frame_range[1], "range end"))
        if rng[1] < rng[0]:
            raise InputError(f"frame range {frame_range[0]:g}..{frame_range[1]:g} is empty")
    ref = frame if frame is not None else (frame_range[0] if frame_range is not None else read.frame_start)
    blend_frames = int(round(float(blend) / read.frame_step))
    out = edits.freeze.freeze(read.motion, bones, value=value, frame=frame_index(read, ref), rotation=rotation,
                       space=space, frame_range=rng, blend_in=blend_frames, blend_out=blend_frames, offset=offset)
    phases.mark("core")
    progress(0.6)
    new = rewrite_changed(obj, read, out, f"{read.action.name}_frozen")
    phases.mark("write")
    progress(1.0)
    what = {"frame": f"the pose at frame {ref:g}", "rest": "the rest pose", "mean": "the mean pose",
            "custom": "a custom rotation"}[value]
    message = (f"{'Offset' if offset else 'Froze'} {', '.join(bones)} in {read.action.name} "
               f"({space.upper()}, {what}) as {new.name}")
    data = _common(obj, new, [read.action], read.frames, read.motion.fps)
    data["bones"] = bones
    return EditResult(new, message, data, read.warnings)


def _expand_bones(obj, bones, children):
    names = []
    for b in bones:
        if b not in obj.pose.bones:
            raise InputError(f"armature {obj.name!r} has no bone named {b!r}")
        names.append(b)
        if children:
            names.extend(c.name for c in obj.data.bones[b].children_recursive)
    return list(dict.fromkeys(names))


def rewrite_changed(obj, read, out, name):
    """Copy the source action and rewrite only the channels whose values changed.

    ``read.motion`` may hold only some of the armature's joints: the others are
    unchanged by definition and stay as the copy has them.
    """
    with action_io.undo_on_failure(obj):
        return _rewrite_changed(obj, read, out, name)


def _rewrite_changed(obj, read, out, name):
    action, container = action_io.copy_action_for(obj, read.action, name)
    src = read.motion
    same_rot = _same_per_joint(src.rotations, out.rotations)
    same_loc = _same_per_joint(src.locations, out.locations)
    same_scale = _same_per_joint(src.scales, out.scales)
    rotated = {j: read.rotation_modes[bone] for j, bone in enumerate(src.skeleton.names) if not same_rot[j]}
    rotations = action_io.rotation_values(out, rotated)
    writer = None
    for j, bone in enumerate(src.skeleton.names):
        changed = []
        if not same_rot[j]:
            changed.append("rotation")
        if not same_loc[j] and not src.skeleton.connected[j]:
            changed.append("location")
        if not same_scale[j]:
            changed.append("scale")
        if not changed:
            continue
        pb = obj.pose.bones[bone]
        mode = read.rotation_modes[bone]
        props = {action_io.rotation_prop(mode) if c == "rotation" else c for c in changed}
        action_io.remove_channel_curves(container, bone, props)
        arrays = action_io.joint_channel_arrays(out, j, mode, set(changed), rotations.get(j))
        writer = writer or action_io.KeyWriter(read.frames)
        action_io.write_joint_channels(container, pb, arrays, read.frames, writer)
    return action


def _same_per_joint(a, b):
    """Per joint (axis 1): are all of its values equal (np.array_equal of a[:, j], b[:, j])?"""
    if a.shape != b.shape:
        return np.zeros(a.shape[1] if a.ndim > 1 else 0, bool)
    return np.all(a == b, axis=tuple(k for k in range(a.ndim) if k != 1))


# --------------------------------------------------------------------------- splice

def owner_armature(action, default):
    """The armature an action belongs to (its rest pose defines the rotations)."""
    users = [o for o in bpy.data.objects if o.type == "ARMATURE" and o.animation_data
             and o.animation_data.action == action]
    if users:
        return default if default in users else users[0]
    if compat.HAS_SLOTS:
        for slot in action.slots:
            ob = bpy.data.objects.get(slot.identifier[2:])
            if ob is not None and ob.type == "ARMATURE" and slot.identifier.startswith("OB") and ob != default \
                    and slot.identifier != "OBSlot":
                return ob
    return default


def splice_actions(obj, upper_action, upper_obj=None, lower_action=None, root=None, weight=1.0,
                   space="LOCAL", timing="hold", offset=0.0, scene=None, upper_fps=None, progress=_noop,
                   timings=None):
    """Splice ``upper_action`` (played by ``upper_obj``'s rest pose) onto ``obj``'s lower action.

    In LOCAL space only the splice root's subtree is sampled from either action (the
    other joints keep their channels); WORLD and HEADING read every joint (FK).
    """
    phases = _Phases(timings)
    require_armature(obj)
    scene = scene or bpy.context.scene
    lower_src = action_io.open_action(obj, lower_action, scene)
    if upper_action is None:
        raise InputError("choose the upper-body action")
    upper_obj = upper_obj or owner_armature(upper_action, obj)
    require_armature(upper_obj)
    upper_src = action_io.open_action(upper_obj, upper_action, scene, fps=upper_fps)
    if root is not None and root not in obj.pose.bones:
        raise InputError(f"armature {obj.name!r} has no bone named {root!r}")
    sk_l, sk_u = lower_src.skeleton, upper_src.skeleton
    root = root or edits.splice.default_splice_root(sk_l)
    lower_ids = upper_ids = None
    if isinstance(space, str) and space.upper() == "LOCAL":
        lower_ids = sk_l.subtree(root)
        upper_ids = [sk_u.index(sk_l.names[j]) for j in lower_ids if sk_l.names[j] in sk_u] or None
    grid_l, grid_u = lower_src.grid(), upper_src.grid()
    lower = lower_src.read(grid_l, lower_src.fps / action_io.grid_step(grid_l), joints=lower_ids)
    lower_src.release()           # the keys are no longer needed once sampled
    upper = upper_src.read(grid_u, upper_src.fps / action_io.grid_step(grid_u), joints=upper_ids)
    upper_src.release()
    phases.mark("read")
    progress(0.3)
    out = edits.splice.splice(lower.motion, upper.motion, root=root, weight=weight, space=space, timing=timing,
                       offset=float(offset) / lower.frame_step)
    upper.motion = None           # not needed for writing
    phases.mark("core")
    progress(0.6)
    new = rewrite_changed(obj, lower, out, f"{lower.action.name}+{upper.action.name}")
    if not upper.action.use_fake_user and upper.action.users == 0:
        upper.action.use_fake_user = True
    phases.mark("write")
    progress(1.0)
    message = (f"Spliced {upper.action.name} (from {root} up, {space.upper()}, weight {weight:g}) onto "
               f"{lower.action.name} as {new.name}")
    data = _common(obj, new, [lower.action, upper.action], lower.frames, lower.motion.fps)
    data.update(root_bone=root, lower_action=lower.action.name, upper_action=upper.action.name)
    return EditResult(new, message, data, lower.warnings + upper.warnings)
