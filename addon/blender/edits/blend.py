"""Blend on Blender data: A and B played together (time-warped), or B's difference from a base added onto A.

B (and the base) may be another action of the armature or come from another armature with
the same bone names, at any rate: they are read as the transition reads its clip B
(``transition._Clip``), sampled by time at A's rate and played by A's rest pose. Up and
forward come from the world (``armature_axes``).

Writing: when the result plays on A's timeline (``--timing a``, a mask, the additive mode,
no time warp, or a weight of 0 throughout) it is a copy of A's action with only the
channels that changed rewritten, so every other curve stays bit-identical (bones outside
a mask, A's custom properties). With ``--timing blend`` the result has its own length: a
new action holding the bones' transforms (A's other F-curves are named in a warning).
"""
from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from ...core import quality as core_quality
from ...core.edit import Details
from ...core.edits import blend as core
from ...core.edits import transition as core_transition
from ...core.edits.blend import BlendOptions
from ...core.errors import InputError
from ...core.motion import Motion
from .. import other_curves, quality, read, write
from ..armature import armature_axes, metres_per_unit, owner_armature, require_armature
from ..positions import motion_world_positions
from ..read import ActionRead
from .base import Edit, EditContext, EditResult, Steps, new_result
from .transition import MILLIMETRE, _channels, _Clip


@dataclass(frozen=True)
class BlendDetails(Details):
    """Blend's own --json keys."""
    with_action: str
    base_action: str | None
    mode: str
    weight: float | list            # the constant, or the curve's (A frame, weight) points
    timing: str
    align: str
    timewarp: dict                  # mode, a few (A frame, B frame) pairs of the time map, its slope range


def blend_action(obj: bpy.types.Object, options: BlendOptions, context: EditContext) -> Steps:
    require_armature(obj)
    scene = context.scene
    clip_a = _Clip(obj, context.resolve(options.action).action, scene)
    clip_b = _other_clip(obj, options.with_action, context)
    clip_base = _other_clip(obj, options.base_action, context) if options.mode == "add" else None
    yield context.mark("read", 0.2)
    a = clip_a.motion
    b = _at_a_rate(clip_b, a)
    layer = core.Layer(options.mode, None if clip_base is None else _at_a_rate(clip_base, a),
                       None if clip_base is None or options.base_frame is None
                       else _base_index(clip_base, options.base_frame, a.fps))
    up, forward = armature_axes(obj)
    result = core.blend(a, b, _weight(options, clip_a), layer, options.timewarp, options.timing,
                        _mask(obj, options, a), options.align, up, forward, MILLIMETRE / metres_per_unit(obj))
    yield context.mark("core", 0.6)
    new, frames, dropped, written = _write(obj, clip_a, clip_b, result)
    if options.set_scene:
        scene.frame_start, scene.frame_end = int(np.floor(frames[0])), int(np.ceil(frames[-1]))
    context.mark("write", 0.9)
    report = _quality(obj, scene, clip_a, result, new, frames, written)
    context.mark("core", 1.0)
    return _result(obj, new, (clip_a, clip_b, clip_base), options, result, frames, report, dropped)


def _other_clip(obj: bpy.types.Object, name: str, context: EditContext) -> _Clip:
    """B or the base: an action of this file (of ``obj`` or an armature with its bone names) or of a file."""
    ref = context.resolve(name)
    owner = ref.owner or owner_armature(ref.action, obj)
    require_armature(owner)
    return _Clip(owner, ref.action, context.scene, ref.fps)


def _at_a_rate(clip: _Clip, a: Motion) -> Motion:
    """The clip sampled by time at A's rate and played by A's skeleton."""
    at_rate = core_transition.AtRateOn(clip.motion, a.fps, a.skeleton)
    return at_rate.take(np.arange(at_rate.n_frames))


def _index(clip: _Clip, frame: float, fps: float, n: int, what: str) -> float:
    """The fractional motion frame (at ``fps``) of Blender frame ``frame`` of the clip, checked inside it."""
    k = clip.seconds_of(frame) * fps
    if not -1e-6 <= k <= n - 1 + 1e-6:
        raise InputError(f"{what} ({frame:g}) is outside {clip.action.name}'s frames "
                         f"{clip.grid[0]:g}..{clip.frame_of((n - 1) / fps):g}")
    return float(min(max(k, 0.0), n - 1))


def _base_index(clip: _Clip, frame: float, fps: float) -> float:
    n = int(np.floor(clip.motion.duration * fps + 1e-9)) + 1
    return _index(clip, frame, fps, n, "the base frame")


def _weight(options: BlendOptions, clip_a: _Clip) -> core.Weight:
    """The weight over A's motion frames: the constant, or the curve's Blender frames converted."""
    if not options.weight_curve:
        return core.Weight.constant(options.weight)
    a = clip_a.motion
    return core.Weight(tuple((_index(clip_a, f, a.fps, a.n_frames, "the weight curve's frame"), w)
                             for f, w in core.weight_points(options.weight_curve)))


def _mask(obj: bpy.types.Object, options: BlendOptions, a: Motion) -> list | None:
    """Joint ids that blend (None: all), from --bones or --root-bone."""
    sk = a.skeleton
    if options.root_bone:
        if options.root_bone not in sk:
            raise InputError(f"armature {obj.name!r} has no bone named {options.root_bone!r} (--root-bone)")
        return sk.subtree(options.root_bone)
    if not options.mask_bones:
        return None
    missing = [n for n in options.mask_bones if n not in sk]
    if missing:
        raise InputError(f"armature {obj.name!r} has no bone named {', '.join(repr(n) for n in missing)} (--bones)")
    return [sk.index(n) for n in options.mask_bones]


def _write(obj: bpy.types.Object, clip_a: _Clip, clip_b: _Clip, result: core.BlendResult) -> tuple:
    """(new action, Blender frames of the output, warnings of what it does not carry, the rotation key
    values of every curve of a new action as Blender stores them, or None for a copy of A's)."""
    out = result.motion
    name = f"{clip_a.action.name}*{clip_b.action.name}"
    on_a = out.n_frames == len(clip_a.grid) and np.array_equal(result.a_frames, np.arange(out.n_frames))
    if on_a:
        read_a = ActionRead(clip_a.motion, clip_a.action, clip_a.grid, clip_a.modes, [])
        return write.rewrite_changed(obj, read_a, out, name), clip_a.grid, [], None
    step = float(clip_a.grid[1] - clip_a.grid[0])
    frames = clip_a.grid[0] + np.arange(out.n_frames) * step
    channels = _channels(out.skeleton, clip_a.animated, clip_b.animated, result.placed)
    values = write.motion_channel_values(obj, out, channels, clip_a.modes)
    new = write.write_channels(obj, name, frames, values)
    others = other_curves.other_fcurves(obj, clip_a.action)
    dropped = [] if not others else [
        f"with --timing blend the result has its own length and holds the bones' transforms only, not "
        f"{other_curves.count(len(others))} of {clip_a.action.name!r}: {other_curves.describe(others)}"]
    return new, frames, dropped, _as_stored(values)


_ROTATION_KEYS = ("rotation_quaternion", "rotation_euler")


def _as_stored(values: dict) -> dict:
    """The rotation key values just written, rounded to float32 as Blender keeps them, so that the
    quality's sign flips and Euler jumps count what reading the new curves back would."""
    return {bone: {p: np.asarray(v, np.float32).astype(np.float64) for p, v in props.items() if p in _ROTATION_KEYS}
            for bone, props in values.items()}


def _quality(obj: bpy.types.Object, scene: bpy.types.Scene, clip_a: _Clip, result: core.BlendResult,
             new: bpy.types.Action, frames: np.ndarray, written: dict | None) -> dict:
    """The common numbers (foot slide of A and of the result, sign flips, Euler jumps) on A's time base:
    the analysis grid over A's frames, the result read at the output frames that show those instants
    of A; and the largest per-frame joint step of the result against A's and B's at the same times."""
    out, a = result.motion, clip_a.motion
    shown = clip_a.grid[0] + np.asarray(result.a_frames, float) * _step(clip_a)    # A's frame at each output frame
    at = quality.analysis_frames(float(clip_a.grid[0]), float(clip_a.grid[-1]), read.effective_fps(scene))
    at = at[(at >= shown[0]) & (at <= shown[-1])]
    report = quality.measure(obj, scene, clip_a.action, new, at, np.interp(at, shown, frames), written)
    win = np.arange(out.n_frames)[np.searchsorted(frames, at[0]):np.searchsorted(frames, at[-1], "right")]
    steps = {}
    for key, motion, times in (("a", a, result.a_frames), ("b", result.b, result.b_frames), ("result", out, None)):
        played = motion.take(win) if times is None else _played(motion, times[win])
        steps[key] = float(core_quality.steps(motion_world_positions(obj, played))[1:].max(initial=0.0)
                           * core_quality.CM)
    report["step_cm"] = steps
    return report


def _played(motion: Motion, frames: np.ndarray) -> Motion:
    p = motion.sample(motion.start_time + frames / motion.fps)
    return Motion(motion.skeleton, motion.fps, p.rotations, p.locations, p.scales)


def _result(obj: bpy.types.Object, new: bpy.types.Action, clips: tuple, options: BlendOptions,
            result: core.BlendResult, frames: np.ndarray, report: dict, dropped: list) -> EditResult:
    clip_a, clip_b, clip_base = clips
    tmap = result.time_map
    low, high = tmap.slope_range()
    pairs = [[float(clip_a.grid[0] + k * _step(clip_a)), round(clip_b.frame_of(j / clip_a.motion.fps), 6)]
             for k, j in tmap.pairs()]
    weight = [list(p) for p in core.weight_points(options.weight_curve)] if options.weight_curve else options.weight
    warp = "time-warped" if tmap.warped else "frame by frame"
    message = (f"Blended {clip_b.action.name} into {clip_a.action.name} ({options.mode}, {warp}, timing "
               f"{result.timing}) as {new.name}: {len(frames)} frames")
    sources = [c.action for c in clips if c is not None]
    details = BlendDetails(clip_b.action.name, None if clip_base is None else clip_base.action.name, options.mode,
                           weight, result.timing, options.align,
                           {"mode": options.timewarp, "pairs": pairs, "slope_range": [low, high]})
    warnings = clip_a.warnings + clip_b.warnings + (clip_base.warnings if clip_base else []) + dropped
    return new_result(obj, new, sources, frames, clip_a.motion.fps, message, details, report, warnings)


def _step(clip: _Clip) -> float:
    return float(clip.grid[1] - clip.grid[0]) if len(clip.grid) > 1 else 1.0


EDIT = Edit(core.SPEC, run=blend_action)
