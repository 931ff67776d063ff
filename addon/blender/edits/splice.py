"""Splice on Blender data: a copy of the lower action with the upper body's curves rewritten.

The upper action may belong to another armature with the same bone names (its
rest pose defines its rotations). In LOCAL space only the splice root's subtree is
sampled from either action (the other joints keep their channels); WORLD and
HEADING read every joint (FK).

The result is the lower action's copy, so every curve besides the bones' transforms
(custom and B-Bone properties, the object's channels) is the lower action's,
bit-identical. The upper action's such curves of the spliced bones are not carried:
a warning names those that differ from the lower's.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import bpy
import numpy as np

from ...core import Skeleton
from ...core import transforms as tf
from ...core.edit import Details
from ...core.edits import splice as core
from ...core.edits.splice import SpliceOptions
from ...core.errors import InputError
from .. import other_curves, quality, read, write
from ..positions import motion_world_positions
from ..armature import (WORLD_UP, armature_axes, owner_armature, require_armature, require_not_flat,
                        skeleton_from_armature)
from .base import Edit, EditContext, Hint, Steps, new_result
from .transition import refuse_too_many_keys


@dataclass(frozen=True)
class SpliceDetails(Details):
    """Splice's own --json keys."""
    root_bone: str              # the splice root used (given, or chosen from the lower action's first frame)
    lower_action: str
    upper_action: str


def splice_action(obj: bpy.types.Object, options: SpliceOptions, context: EditContext) -> Steps:
    """Splice the upper action onto a copy of the lower one, assigned to ``obj``."""
    require_not_flat(require_armature(obj))
    scene = context.scene
    lower_ref = context.resolve(options.lower_action)
    lower_src = read.open_action(obj, lower_ref.action, scene)
    _check_lower(lower_src, float(options.offset), options.timing)
    upper_ref = context.resolve(options.upper_action)
    upper_obj = upper_ref.owner or owner_armature(upper_ref.action, obj)
    require_armature(upper_obj)
    upper_src = read.open_action(upper_obj, upper_ref.action, scene, fps=upper_ref.fps)
    refuse_too_many_keys(upper_src, upper_src.grid())
    root = _root_bone(obj, options, lower_src)
    lower_ids, upper_ids = _subtree_ids(lower_src.skeleton, upper_src.skeleton, root, options.space)
    lower = lower_src.read(joints=lower_ids)
    lower_src.release()           # the keys are no longer needed once sampled
    upper = upper_src.read(joints=upper_ids)
    upper_src.release()
    yield context.mark("read", 0.3)
    up, forward = armature_axes(obj)          # HEADING turns about the world's up, from the world's forward
    out = core.splice(lower.motion, upper.motion, root=root, weight=options.weight, space=options.space,
                      timing=options.timing, offset=float(options.offset) / lower.frame_step, up=up, forward=forward)
    upper.motion = None  # pyright: ignore[reportAttributeAccessIssue]  (released: not needed for writing)
    yield context.mark("core", 0.6)
    new = write.rewrite_changed(obj, lower, out, f"{lower.action.name}+{upper.action.name}")
    if not upper.action.use_fake_user and upper.action.users == 0:
        upper.action.use_fake_user = True
    context.mark("write", 1.0)
    message = (f"Spliced {upper.action.name} (from {root} up, {options.space}, weight {options.weight:g}) onto "
               f"{lower.action.name} as {new.name}")
    measured = quality.measure(obj, scene, lower.action, new,       # the lower action's time base
                               quality.analysis_frames(lower.frame_start, lower.frame_end, lower_src.fps))
    subtree = {lower_src.skeleton.names[j] for j in lower_src.skeleton.subtree(root)}
    dropped = _upper_curves_not_carried(obj, lower.action, upper_obj, upper.action, subtree)
    return new_result(obj, new, [lower.action, upper.action], lower.frames, lower.motion.fps, message,
                      SpliceDetails(root, lower.action.name, upper.action.name), measured,
                      lower.warnings + upper.warnings + dropped)


def _root_bone(obj: bpy.types.Object, options: SpliceOptions, lower: read.ActionSource) -> str:
    """The Root Bone given (a bone of ``obj``), else the one chosen from the lower action's first frame."""
    if options.root_bone and options.root_bone not in obj.pose.bones:
        raise InputError(f"armature {obj.name!r} has no bone named {options.root_bone!r}")
    return options.root_bone or _default_root_of_clip(obj, lower)


def _check_lower(lower: read.ActionSource, offset: float, timing: str) -> None:
    """The lower action holds no more keys than an edit writes; fit stretches the upper motion over its
    frames after the offset: there must be some."""
    grid = refuse_too_many_keys(lower, lower.grid())
    if timing != "fit":
        return
    name, first, span = lower.action.name, float(grid[0]), float(grid[-1] - grid[0])
    if len(grid) < 2:
        keys = sum(len(c.co) for c in lower.curves)
        what = "one key" if keys <= len(lower.curves) else "its keys"
        raise InputError(f"fit timing (--time fit) needs a lower action longer than one frame; "
                         f"{name!r} has {what} at frame {first:g}")
    if offset >= span:
        raise InputError(f"the offset ({offset:g} frames) leaves no time for the upper motion: {name!r} lasts "
                         f"{span:g} frames ({first:g}..{float(grid[-1]):g})")


def _upper_curves_not_carried(obj: bpy.types.Object, lower: bpy.types.Action, upper_obj: bpy.types.Object,
                              upper: bpy.types.Action, subtree: set[str]) -> list[str]:
    """A warning naming the upper action's curves of the spliced bones besides their transforms (custom and
    B-Bone properties) that the result, the lower action's copy, does not have as they are."""
    if upper == lower:
        return []
    kept = {(fc.data_path, fc.array_index): fc for fc in other_curves.other_fcurves(obj, lower)}
    missing = []
    for fc in other_curves.other_fcurves(upper_obj, upper):
        if other_curves.bone_of(fc.data_path) not in subtree:
            continue
        same = kept.get((fc.data_path, fc.array_index))
        if same is None or not np.array_equal(read.read_keys(same), read.read_keys(fc)):
            missing.append(fc)
    if not missing:
        return []
    return [f"the splice keeps the lower action's other F-curves, not {other_curves.count(len(missing))} of the "
            f"spliced bones in {upper.name!r}: {other_curves.describe(missing)}"]


def default_root(obj: bpy.types.Object) -> str:
    """The splice root chosen on ``obj`` when no Root Bone is given, from its current pose in the world
    (what the panel shows before the click; raises InputError if none fits, or for a flattened armature)."""
    sk = skeleton_from_armature(require_not_flat(obj))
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


_ROOTS: dict[tuple[Any, ...], str] = {}


def cached_default_root(obj: bpy.types.Object) -> str:
    """``default_root`` cached per armature (the panel draws often); raises InputError."""
    key = (obj.data.as_pointer(), obj.data.name, len(obj.data.bones))
    if key not in _ROOTS:
        try:
            _ROOTS[key] = default_root(obj)
        except InputError as exc:
            _ROOTS[key] = "!" + str(exc)
    root = _ROOTS[key]
    if root.startswith("!"):
        raise InputError(root[1:])
    return root


def hints(obj: bpy.types.Object, options: SpliceOptions) -> tuple[Hint, ...]:
    """Under an empty Root Bone, the root the edit will choose (or why none fits)."""
    if options.root_bone:
        return ()
    try:
        text = f"Automatic: {cached_default_root(obj)}"
    except InputError as exc:
        text = str(exc)
    return (Hint(text, "root_bone", "BONE_DATA"),)


EDIT = Edit(core.SPEC, run=splice_action, hints=hints)
