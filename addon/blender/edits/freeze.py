"""Freeze joints on Blender data: a copy of the action with the frozen bones' curves rewritten.

Only the frozen joints (and, in WORLD space, their ancestors, which FK needs) are
sampled into a Motion; every other channel is copied with the action untouched.
Frames and ranges in the options are Blender frames.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence

import bpy
import numpy as np

from ...core import Motion
from ...core import transforms as tf
from ...core.edits import freeze as core
from ...core.edits.freeze import FreezeOptions
from ...core.errors import InputError
from .. import compat, quality, read, write
from ..armature import require_armature
from ..read import ActionRead
from .base import Edit, EditContext, EditResult, common_data


def frame_index(action_read: ActionRead, frame: float, what: str = "frame") -> int:
    """Motion frame index of a Blender frame (must be inside the action's range)."""
    k = (float(frame) - action_read.frame_start) / action_read.frame_step
    if not -1e-6 <= k <= action_read.motion.n_frames - 1 + 1e-6:
        raise InputError(f"{what} {frame:g} is outside the action's frames "
                         f"{action_read.frame_start:g}..{action_read.frame_end:g}")
    return int(round(k))


def selected_bones(obj: bpy.types.Object) -> tuple[str, ...]:
    """The armature's selected pose bones, in armature order."""
    return tuple(pb.name for pb in obj.pose.bones if compat.is_pose_bone_selected(pb))


def freeze_action(obj: bpy.types.Object, options: FreezeOptions, context: EditContext) -> EditResult:
    """Freeze (or offset) the options' bones in a copy of the action, assigned to ``obj``."""
    require_armature(obj)
    bones = _expand_bones(obj, options.bones or selected_bones(obj), options.children)
    mirror = mirror_pairs(obj, bones) if options.mirror else {}
    src = read.open_action(obj, context.resolve(options.action).action, context.scene)
    sk = src.skeleton
    needed = {sk.index(b) for b in bones} | {sk.index(b) for b in mirror}
    if options.space == "WORLD":
        for j in list(needed):
            needed.update(sk.ancestors(j))
    action_read = src.read(joints=needed or None)
    win = _quality_window(action_read, options)
    before = src.read(action_read.frames[win]).motion          # every joint, on the quality window
    src.release()
    context.mark("read", 0.3)
    pose = current_pose(obj, action_read.motion) if options.value == "pose" else None
    out, ref = _freeze_motion(action_read, bones, options, pose, mirror)
    context.mark("core", 0.6)
    new = write.rewrite_changed(obj, action_read, out, f"{action_read.action.name}_frozen")
    context.mark("write", 1.0)
    what = {"frame": f"the pose at frame {ref:g}", "rest": "the rest pose", "mean": "the mean pose",
            "custom": "a custom rotation", "pose": "the current pose"}[options.value]
    frozen = list(bones) + [b for b in mirror if b not in bones]
    mirrored = f", mirrored to {', '.join(mirror)}" if mirror else ""
    message = (f"{'Offset' if options.offset else 'Froze'} {', '.join(bones)} in {action_read.action.name} "
               f"({options.space}, {what}{mirrored}) as {new.name}")
    data = common_data(obj, new, [action_read.action], action_read.frames, action_read.motion.fps)
    data["bones"] = frozen
    data["quality"] = quality.measure(obj, before, quality.with_channels(before, out.take(win)), new)
    return EditResult(new, message, data, action_read.warnings)


def _quality_window(action_read: read.ActionRead, options: FreezeOptions) -> np.ndarray:
    """Motion frame indices the quality numbers look at: the middle of the frozen range."""
    n, step = action_read.motion.n_frames, action_read.frame_step
    first, last = 0, n - 1
    if options.frame_range is not None:
        first = int(np.clip(round((options.frame_range[0] - action_read.frame_start) / step), 0, n - 1))
        last = int(np.clip(round((options.frame_range[1] - action_read.frame_start) / step), first, n - 1))
    return quality.window(n, action_read.motion.fps, first, last)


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


def _freeze_motion(action_read: ActionRead, bones: Sequence[str], options: FreezeOptions,
                   pose: Motion | None = None, mirror: dict[str, str] | None = None) -> tuple[Motion, float]:
    """(frozen Motion, reference Blender frame): the options' Blender frames become motion indices."""
    rng = None
    frame_range = options.frame_range
    if frame_range is not None:
        rng = (frame_index(action_read, frame_range[0], "range start"),
               frame_index(action_read, frame_range[1], "range end"))
        if rng[1] < rng[0]:
            raise InputError(f"frame range {frame_range[0]:g}..{frame_range[1]:g} is empty")
    ref = options.frame if options.frame is not None else (
        frame_range[0] if frame_range is not None else action_read.frame_start)
    blend_frames = int(round(float(options.blend) / action_read.frame_step))
    out = core.freeze(action_read.motion, bones, value=options.value, frame=frame_index(action_read, ref),
                      rotation_wxyz=options.rotation_wxyz, space=options.space, frame_range=rng,
                      blend_in=blend_frames, blend_out=blend_frames, offset=options.offset, pose=pose,
                      mirror=mirror)
    return out, ref


def _expand_bones(obj: bpy.types.Object, bones: Iterable[str], children: bool) -> list[str]:
    if not bones:
        raise InputError("select the bones to freeze (none are selected)")
    names = []
    for b in bones:
        if b not in obj.pose.bones:
            raise InputError(f"armature {obj.name!r} has no bone named {b!r}")
        names.append(b)
        if children:
            names.extend(c.name for c in obj.data.bones[b].children_recursive)
    return list(dict.fromkeys(names))


EDIT = Edit(name="freeze", options=FreezeOptions, run=freeze_action, label="Freeze Joints",
            description="Hold the selected bones at a constant rotation, or add a constant offset to them",
            operator="freeze_joints", icon="FREEZE", button="Freeze Selected Bones")
