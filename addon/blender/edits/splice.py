"""Splice on Blender data: a copy of the lower action with the upper body's curves rewritten.

The upper action may belong to another armature with the same bone names (its
rest pose defines its rotations). In LOCAL space only the splice root's subtree is
sampled from either action (the other joints keep their channels); WORLD and
HEADING read every joint (FK).
"""
from __future__ import annotations

import bpy
import numpy as np

from ...core import Skeleton
from ...core import transforms as tf
from ...core.edits import splice as core
from ...core.edits.splice import SpliceOptions
from ...core.errors import InputError
from .. import quality, read, write
from ..positions import motion_world_positions
from ..armature import WORLD_UP, armature_axes, owner_armature, require_armature, skeleton_from_armature
from .base import Edit, EditContext, EditResult, common_data


def splice_action(obj: bpy.types.Object, options: SpliceOptions, context: EditContext) -> EditResult:
    """Splice the upper action onto a copy of the lower one, assigned to ``obj``."""
    require_armature(obj)
    scene = context.scene
    lower_ref = context.resolve(options.lower_action)
    lower_src = read.open_action(obj, lower_ref.action, scene)
    upper_ref = context.resolve(options.upper_action)
    upper_obj = upper_ref.owner or owner_armature(upper_ref.action, obj)
    require_armature(upper_obj)
    upper_src = read.open_action(upper_obj, upper_ref.action, scene, fps=upper_ref.fps)
    root = options.root_bone or None
    if root is not None and root not in obj.pose.bones:
        raise InputError(f"armature {obj.name!r} has no bone named {root!r}")
    root = root or _default_root_of_clip(obj, lower_src)
    lower_ids, upper_ids = _subtree_ids(lower_src.skeleton, upper_src.skeleton, root, options.space)
    lower = lower_src.read(joints=lower_ids)
    win = quality.window(lower.motion.n_frames, lower.motion.fps)
    before = lower_src.read(lower.frames[win]).motion          # every joint, on the quality window
    lower_src.release()           # the keys are no longer needed once sampled
    upper = upper_src.read(joints=upper_ids)
    upper_src.release()
    context.mark("read", 0.3)
    up, forward = armature_axes(obj)          # HEADING turns about the world's up, from the world's forward
    out = core.splice(lower.motion, upper.motion, root=root, weight=options.weight, space=options.space,
                      timing=options.timing, offset=float(options.offset) / lower.frame_step, up=up, forward=forward)
    upper.motion = None           # not needed for writing
    context.mark("core", 0.6)
    new = write.rewrite_changed(obj, lower, out, f"{lower.action.name}+{upper.action.name}")
    if not upper.action.use_fake_user and upper.action.users == 0:
        upper.action.use_fake_user = True
    context.mark("write", 1.0)
    message = (f"Spliced {upper.action.name} (from {root} up, {options.space}, weight {options.weight:g}) onto "
               f"{lower.action.name} as {new.name}")
    data = common_data(obj, new, [lower.action, upper.action], lower.frames, lower.motion.fps)
    data.update(root_bone=root, lower_action=lower.action.name, upper_action=upper.action.name,
                quality=quality.measure(obj, before, quality.with_channels(before, out.take(win)), new))
    return EditResult(new, message, data, lower.warnings + upper.warnings)


def default_root(obj: bpy.types.Object) -> str:
    """The splice root chosen on ``obj`` when no Root Bone is given, from its current pose in the world
    (what the panel shows before the click; raises InputError if none fits)."""
    sk = skeleton_from_armature(obj)
    world = np.array(obj.matrix_world)
    heads = np.array([tuple(obj.pose.bones[name].head) for name in sk.names])
    return core.default_splice_root(sk, WORLD_UP, tf.transform_points(world, heads))


def _default_root_of_clip(obj: bpy.types.Object, src: read.ActionSource) -> str:
    """The splice root from the lower action's first frame, posed in the world (up is the world's)."""
    first = src.read(src.grid()[:1]).motion
    return core.default_splice_root(first.skeleton, WORLD_UP, motion_world_positions(obj, first)[0])


def _subtree_ids(sk_lower: Skeleton, sk_upper: Skeleton, root: str,
                 space: str) -> tuple[list[int] | None, list[int] | None]:
    """Joint ids to sample from each action: the root's subtree in LOCAL space, else all (None)."""
    if space != "LOCAL":
        return None, None
    lower_ids = sk_lower.subtree(root)
    upper_ids = [sk_upper.index(sk_lower.names[j]) for j in lower_ids if sk_lower.names[j] in sk_upper] or None
    return lower_ids, upper_ids


EDIT = Edit(name="splice", options=SpliceOptions, run=splice_action, label="Splice Upper Body",
            description="Splice the upper body of one action onto the lower body of another",
            operator="splice_upper_body", icon="MOD_ARMATURE", button="Splice", needs_action=False)
