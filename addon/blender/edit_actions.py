"""The three edits on Blender data: read the action, run the core edit, write a new action.

Shared by the operators and the CLI. Source actions are never modified: resample
writes a new action; freeze and splice copy the source action and rewrite only
the F-curves of the joints they change, so every other channel stays bit-identical.
"""
from __future__ import annotations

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


# --------------------------------------------------------------------------- resample

def scene_rate(fps):
    """(fps, fps_base) for Blender: integer fps over a base, e.g. 29.97 -> (30, 1.001)."""
    fps = edits.standard_rate(fps)
    whole = max(1, int(round(fps)))
    return whole, whole / fps


def resample_action(obj, action=None, fps=None, duration=None, factor=None, method="slerp",
                    lowpass=False, set_scene=True, scene=None, progress=_noop):
    """Resample to ``fps`` (default: the scene's), a ``duration`` (s) or a speed ``factor``.

    With the default method the output poses are what Blender plays at the output
    times: every F-curve is evaluated there (so 120 to 29.97 fps or 240 fps reads
    between keys exactly as playback does). 'cubic' and ``lowpass`` resample the
    source's own frames in the core instead.
    """
    scene = scene or bpy.context.scene
    read = action_io.read_action(obj, action, scene)
    progress(0.3)
    src_fps = read.scene_fps
    fps = src_fps if fps is None else edits.standard_rate(fps)
    if method == "slerp" and not lowpass:
        fps_out, speed, n = edits.output_plan(read.motion, fps, duration, factor)
        t = np.minimum(np.arange(n) / fps_out * speed, read.motion.duration)
        t[-1] = read.motion.duration
        played = read.frame_start + t * (read.motion.fps * read.frame_step)
        out = action_io.read_action(obj, read.action, scene, sample_frames=played, sample_fps=fps_out).motion
    else:
        out = edits.resample(read.motion, fps=fps, duration=duration, factor=factor, method=method,
                             lowpass=lowpass)
    progress(0.6)
    start = float(np.round(read.frame_start))
    frames = start + np.arange(out.n_frames)
    channels = {b: props for b, props in read.animated.items() if props}
    name = _resampled_name(read.action.name, fps if fps != src_fps else None, duration, factor)
    new = action_io.write_action(obj, out, name, frames, channels, read.rotation_modes)
    speed = read.motion.duration / out.duration if out.duration > 0 else 1.0
    _copy_markers(read.action, new, lambda f: edits.retime_frame(f, read.frame_start, src_fps, out.fps, speed))
    if set_scene:
        scene.render.fps, scene.render.fps_base = scene_rate(out.fps)
        scene.frame_start, scene.frame_end = int(frames[0]), int(frames[-1])
    progress(1.0)
    message = (f"Resampled {read.action.name}: {read.motion.n_frames} frames at {read.motion.fps:.4g} fps to "
               f"{out.n_frames} frames at {out.fps:.4g} fps ({new.name})")
    data = _common(obj, new, [read.action], frames, out.fps)
    data["source_fps"] = read.motion.fps
    return EditResult(new, message, data, read.warnings)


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
                 frame_range=None, blend=0.0, offset=False, children=False, scene=None, progress=_noop):
    """Freeze ``bones`` (names) of ``obj``; ``frame`` and ``frame_range`` are Blender frames."""
    require_armature(obj)
    bones = _expand_bones(obj, bones, children)
    read = action_io.read_action(obj, action, scene or bpy.context.scene)
    progress(0.3)
    rng = None
    if frame_range is not None:
        rng = (frame_index(read, frame_range[0], "range start"), frame_index(read, frame_range[1], "range end"))
        if rng[1] < rng[0]:
            raise InputError(f"frame range {frame_range[0]:g}..{frame_range[1]:g} is empty")
    ref = frame if frame is not None else (frame_range[0] if frame_range is not None else read.frame_start)
    blend_frames = int(round(float(blend) / read.frame_step))
    out = edits.freeze(read.motion, bones, value=value, frame=frame_index(read, ref), rotation=rotation,
                       space=space, frame_range=rng, blend_in=blend_frames, blend_out=blend_frames, offset=offset)
    progress(0.6)
    new = rewrite_changed(obj, read, out, f"{read.action.name}_frozen")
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
    """Copy the source action and rewrite only the channels whose values changed."""
    action, container = action_io.copy_action_for(obj, read.action, name)
    src = read.motion
    for j, bone in enumerate(src.skeleton.names):
        changed = []
        if not np.array_equal(src.rotations[:, j], out.rotations[:, j]):
            changed.append("rotation")
        if not np.array_equal(src.locations[:, j], out.locations[:, j]) and not src.skeleton.connected[j]:
            changed.append("location")
        if not np.array_equal(src.scales[:, j], out.scales[:, j]):
            changed.append("scale")
        if not changed:
            continue
        pb = obj.pose.bones[bone]
        mode = read.rotation_modes[bone]
        props = {action_io.rotation_prop(mode) if c == "rotation" else c for c in changed}
        action_io.remove_channel_curves(container, bone, props)
        arrays = action_io.joint_channel_arrays(out, j, mode, set(changed))
        action_io.write_joint_channels(container, pb, arrays, read.frames)
    return action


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
                   space="LOCAL", timing="hold", offset=0.0, scene=None, upper_fps=None, progress=_noop):
    """Splice ``upper_action`` (played by ``upper_obj``'s rest pose) onto ``obj``'s lower action."""
    require_armature(obj)
    scene = scene or bpy.context.scene
    lower = action_io.read_action(obj, lower_action, scene)
    if upper_action is None:
        raise InputError("choose the upper-body action")
    upper_obj = upper_obj or owner_armature(upper_action, obj)
    require_armature(upper_obj)
    upper = action_io.read_action(upper_obj, upper_action, scene, fps=upper_fps)
    progress(0.3)
    if root is not None and root not in obj.pose.bones:
        raise InputError(f"armature {obj.name!r} has no bone named {root!r}")
    root = root or edits.default_splice_root(lower.motion.skeleton)
    out = edits.splice(lower.motion, upper.motion, root=root, weight=weight, space=space, timing=timing,
                       offset=float(offset) / lower.frame_step)
    progress(0.6)
    new = rewrite_changed(obj, lower, out, f"{lower.action.name}+{upper.action.name}")
    if not upper.action.use_fake_user and upper.action.users == 0:
        upper.action.use_fake_user = True
    progress(1.0)
    message = (f"Spliced {upper.action.name} (from {root} up, {space.upper()}, weight {weight:g}) onto "
               f"{lower.action.name} as {new.name}")
    data = _common(obj, new, [lower.action, upper.action], lower.frames, lower.motion.fps)
    data.update(root_bone=root, lower_action=lower.action.name, upper_action=upper.action.name)
    return EditResult(new, message, data, lower.warnings + upper.warnings)
