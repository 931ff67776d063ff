"""Reach on Blender data: a copy of the action with the arm's two bones rewritten so the hand reaches a target.

The target is a point in world space (``X,Y,Z``) or an object of the file: its world position
as Blender evaluates it (``scene.frame_set``), at the range's first frame (``position``) or at
every frame of the range and its blends (``follow``). Points are taken into armature space by
the armature's current ``matrix_world`` (a rotated or scaled object, a Mixamo 0.01 rig).

Writing: only the upper arm's and the forearm's rotation curves are rewritten, keyed on the
action's frames in each bone's own rotation mode; where the weight is 0 (outside the range and
its blends) the keys are the source's own numbers as Blender plays them, bit-identical at its
keys (``write.rotation_keys``), so nothing outside changes. A miss over 1 mm in the world
inside the range is reported (frames, largest miss): the arm is never stretched past the
source's own largest extension.
"""
from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from ...core import transforms as tf
from ...core.edit import Details
from ...core.edits import reach as core
from ...core.edits.freeze import covered_range
from ...core.edits.reach import ReachOptions
from ...core.errors import InputError
from .. import quality, read, write
from ..armature import metres_per_unit, require_armature
from ..channels import ChannelValues
from .base import Edit, EditContext, Hint, Steps, new_result
from .transition import MILLIMETRE


@dataclass(frozen=True)
class ReachDetails(Details):
    """Reach's own --json keys."""
    bone: str
    chain: list                 # the bones rewritten (upper arm, forearm) and the hand
    target: str | list          # the object's name, or the world point [x, y, z]
    hold: str
    range: list                 # [first, last] Blender frames the hand is on the target
    blend: float
    reached_frames: int         # frames of the range where the hand is on the target (within 1 mm)
    unreached_frames: list      # Blender frames of the range where the target was out of the arm's reach
    max_miss_m: float           # the largest distance from the hand to the target inside the range (world metres)
    max_reach_m: float          # the source's largest shoulder-to-hand distance (the arm's clamp, world metres)


def reach_action(obj: bpy.types.Object, options: ReachOptions, context: EditContext) -> Steps:
    require_armature(obj)
    scene = context.scene
    point = core.target_point(options.target)
    target_obj = None if point is not None else target_object(options.target)
    src = read.open_action(obj, context.resolve(options.action).action, scene)
    hand = _bone(obj, src.skeleton, options.bone)
    grid = src.grid()
    span = covered_range(grid, options.frame_range)
    first, last = (int(np.searchsorted(grid, f - 1e-4)) for f in span)
    w = core.weights(len(grid), first, last, options.blend / read.grid_step(grid))
    needed = [hand] + src.skeleton.ancestors(hand)
    base = src.read(grid, joints=needed).motion
    world = np.broadcast_to(np.asarray(point, float), (len(grid), 3)) if target_obj is None else \
        _object_path(scene, target_obj, grid, w, first, options.hold)
    targets = tf.transform_points(np.linalg.inv(np.array(obj.matrix_world)), world)
    yield context.mark("read", 0.3)
    metres = metres_per_unit(obj)
    out, report = core.reach(base, base.skeleton.index(options.bone), targets, w, MILLIMETRE / metres)
    chain = [base.skeleton.names[j] for j in report.chain]
    values = _keys(src, grid, out, chain[:2], w)
    yield context.mark("core", 0.6)
    new = write.rewrite_channels(obj, src.action, f"{src.action.name}_reach", grid, values)
    context.mark("write", 1.0)
    at = quality.analysis_frames(float(grid[0]), float(grid[-1]), src.fps, span)
    measured = quality.measure(obj, scene, src.action, new, at)
    details = ReachDetails(options.bone, chain, options.target if point is None else list(point), options.hold,
                           [span[0], span[1]], options.blend, int(report.reached.sum()),
                           [float(f) for f in grid[report.unreached]], float(report.miss.max(initial=0.0) * metres),
                           float(report.max_reach * metres))
    return new_result(obj, new, [src.action], grid, base.fps, _message(src.action.name, new.name, details),
                      details, measured, list(src.warnings) + _out_of_reach(details))


def _out_of_reach(d: ReachDetails) -> list[str]:
    """The warning a TD needs when the hand could not get there (batch and --json users see no report line)."""
    if not d.unreached_frames:
        return []
    n, first, last = len(d.unreached_frames), d.unreached_frames[0], d.unreached_frames[-1]
    return [f"the target is out of {d.bone}'s reach on {n} frame{'s' if n != 1 else ''} ({first:g}..{last:g}): the "
            f"hand stops up to {d.max_miss_m * 100:.1f} cm short (the arm reaches {d.max_reach_m * 100:.1f} cm)"]


def target_object(name: str) -> bpy.types.Object:
    ob = bpy.data.objects.get(name)
    if ob is None:
        raise InputError(f"no object named {name!r} to reach (--target takes an object of the file or X,Y,Z)")
    return ob


def _bone(obj: bpy.types.Object, skeleton, name: str) -> int:
    if name not in skeleton:
        raise InputError(f"armature {obj.name!r} has no bone named {name!r} (--bone)")
    return skeleton.index(name)


def _object_path(scene: bpy.types.Scene, ob: bpy.types.Object, grid: np.ndarray, w: np.ndarray, first: int,
                 hold: str) -> np.ndarray:
    """(F, 3) the object's world position as Blender evaluates it: at every frame of weight > 0 (follow), or
    at the range's first frame on all (position); the scene's frame is put back after."""
    frames = np.flatnonzero(w > 0) if hold == "follow" else np.array([first])
    saved = (scene.frame_current, scene.frame_subframe)
    at = np.empty((len(frames), 3))
    try:
        for i, k in enumerate(frames):
            whole = int(np.floor(grid[k] + 1e-9))
            scene.frame_set(whole, subframe=float(grid[k] - whole))
            at[i] = np.array(ob.matrix_world.translation)
    finally:
        scene.frame_set(saved[0], subframe=saved[1])
    if hold != "follow":
        return np.broadcast_to(at[0], (len(grid), 3))
    out = np.zeros((len(grid), 3))
    out[frames] = at
    return out


def _keys(src: read.ActionSource, grid: np.ndarray, out, bones: list, w: np.ndarray) -> ChannelValues:
    """{bone: {rotation property: (F, k)}}: the solved rotations where w > 0, the source's own numbers elsewhere."""
    return write.rotation_keys(src, grid, {bone: out.rotations[:, out.skeleton.index(bone)] for bone in bones}, w)


def _message(action: str, new: str, d: ReachDetails) -> str:
    target = d.target if isinstance(d.target, str) else "(" + ", ".join(f"{v:g}" for v in d.target) + ")"
    missed = (f"; out of reach on {len(d.unreached_frames)} frames (missed by up to {d.max_miss_m * 100:.1f} cm)"
              if d.unreached_frames else "")
    return (f"{d.bone} of {action} reaches {target} over frames {d.range[0]:g}..{d.range[1]:g} ({d.hold}) "
            f"as {new}{missed}")


def preflight(obj: bpy.types.Object, options: ReachOptions) -> str | None:
    if options.bone and obj.type == "ARMATURE" and options.bone not in obj.data.bones:
        return f"armature {obj.name!r} has no bone named {options.bone!r}"
    return None


def hints(obj: bpy.types.Object, options: ReachOptions) -> tuple[Hint, ...]:
    """A target that names no object of the file (a point X,Y,Z is checked by the options)."""
    text = options.target.strip()
    if not text or "," in text or text in bpy.data.objects:
        return ()
    return (Hint(f"no object named {text!r}: type an object's name or X,Y,Z", "target", "ERROR"),)


EDIT = Edit(core.SPEC, run=reach_action, preflight=preflight, hints=hints)
