"""Freeze joints on Blender data: a copy of the action with the frozen bones' curves rewritten.

Only the frozen joints (and, in WORLD space, their ancestors, which FK needs) are
sampled into a Motion; every other channel is copied with the action untouched.
Frames and ranges in the options are Blender frames.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence

import bpy

from ...core import Motion
from ...core.edits import freeze as core
from ...core.edits.freeze import FreezeOptions
from ...core.errors import InputError
from .. import compat, read, write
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
    src = read.open_action(obj, context.resolve(options.action).action, context.scene)
    sk = src.skeleton
    needed = {sk.index(b) for b in bones}
    if options.space == "WORLD":
        for j in list(needed):
            needed.update(sk.ancestors(j))
    action_read = src.read(joints=needed or None)
    src.release()
    context.mark("read", 0.3)
    out, ref = _freeze_motion(action_read, bones, options)
    context.mark("core", 0.6)
    new = write.rewrite_changed(obj, action_read, out, f"{action_read.action.name}_frozen")
    context.mark("write", 1.0)
    what = {"frame": f"the pose at frame {ref:g}", "rest": "the rest pose", "mean": "the mean pose",
            "custom": "a custom rotation"}[options.value]
    message = (f"{'Offset' if options.offset else 'Froze'} {', '.join(bones)} in {action_read.action.name} "
               f"({options.space}, {what}) as {new.name}")
    data = common_data(obj, new, [action_read.action], action_read.frames, action_read.motion.fps)
    data["bones"] = list(bones)
    return EditResult(new, message, data, action_read.warnings)


def _freeze_motion(action_read: ActionRead, bones: Sequence[str], options: FreezeOptions) -> tuple[Motion, float]:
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
                      blend_in=blend_frames, blend_out=blend_frames, offset=options.offset)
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
