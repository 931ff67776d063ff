"""Loop on Blender data: a range of a clip made to cycle without a hitch, playing as a loop.

The clip is read on its own key grid (as the transition reads it); the range, given in Blender
frames or found (``core.edits.loop.find_range``), is snapped to that grid. The core repairs the
wrap and returns the range's frames, the last one the first's twin (one cycle's travel on with
``--root travel``); they are written to a new action covering the range.

Cyclic (the default): every written F-curve gets a Cycles F-modifier, so Blender plays the
loop beyond its range in every version (4.2 to 5.0): ``REPEAT_OFFSET`` on the curves whose last
key differs from their first (the root's location with ``travel``: each cycle starts one
cycle's travel on; an Euler angle's whole turns), ``REPEAT`` on the others. The action also gets
its manual frame range, the loop's, with ``use_cyclic`` (``Action.use_frame_range`` and
``use_cyclic`` exist in 4.2 and 5.0): that makes the NLA and the action editor treat it as a
cycle, and Blender's cycle-aware keying keep it one, but it does not by itself repeat the curves:
the modifiers do.

The result holds the bones' transforms only (the clip's other F-curves are named in a warning).
"""
from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from ...core import fk
from ...core.body import body_root
from ...core.edit import Details
from ...core.edits import loop as core
from ...core.edits.loop import LoopOptions, Range
from ...core.errors import InputError
from ...core.motion import Motion
from .. import compat, other_curves, quality, write
from ..armature import WORLD_UP, armature_axes, metres_per_unit, require_armature, require_not_flat
from ..positions import motion_world_positions
from .base import Edit, EditContext, EditResult, Hint, Steps, new_result
from .transition import _Clip

_SAME = 1e-4            # Blender frames: a range end this close to a grid frame is on it


@dataclass(frozen=True)
class LoopDetails(Details):
    """Loop's own --json keys."""
    range: list                 # [A, B] Blender frames: the loop's first frame and its twin one cycle on
    range_found: bool           # whether the range was found (auto) or given
    seam_cost: float            # the cut search's distance between the range's two frames (before the repair)
    repair: str                 # the repair used: 'spread' or 'inertialize'
    largest_offset_m: float     # the largest joint displacement from the source (metres)
    offsets_m: dict             # per bone: its largest displacement from the source (metres)
    root: str
    cycle_offset_m: list        # the body root's ground travel per cycle, in the world (metres)
    cyclic: str                 # how it plays as a loop: 'cycles_modifiers+cyclic_range' or 'none'


@dataclass
class _Plan:
    """The clip read, and the loop's range on its grid."""
    clip: _Clip
    range: Range
    found: bool
    up: np.ndarray
    forward: np.ndarray


def _plan(obj: bpy.types.Object, options: LoopOptions, context: EditContext) -> _Plan:
    require_not_flat(require_armature(obj))
    clip = _Clip(obj, context.resolve(options.action).action, context.scene)
    up, forward = armature_axes(obj)
    m = clip.motion
    if options.frame_range is None:
        found = core.find_range(m, up, forward)
        return _Plan(clip, found, True, up, forward)
    a, b = (_grid_index(clip, f, options.frame_range) for f in options.frame_range)
    if b - a < 2:
        raise InputError(core.short_range(options.frame_range))
    return _Plan(clip, Range(a, b, core.seam_cost(m, a, b, up, forward)), False, up, forward)


def _grid_index(clip: _Clip, frame: float, rng: tuple) -> int:
    """The motion frame of Blender frame ``frame`` (the nearest of the clip's grid), refused outside it."""
    grid = clip.grid
    if not grid[0] - _SAME <= frame <= grid[-1] + _SAME:
        raise InputError(f"the range {rng[0]:g}:{rng[1]:g} is outside {clip.action.name}'s frames "
                         f"{grid[0]:g}..{grid[-1]:g}")
    return int(np.argmin(np.abs(grid - frame)))


def loop_action(obj: bpy.types.Object, options: LoopOptions, context: EditContext) -> Steps:
    plan = _plan(obj, options, context)
    clip, rng = plan.clip, plan.range
    yield context.mark("read", 0.2)
    frames_in, following = core.loop_frames(clip.motion.n_frames, rng)
    part = clip.motion.take(frames_in)
    out, report = core.loop(part, plan.up, options.repair, options.root_motion,
                            core.blend_frames(options.blend, clip.motion.fps), following)
    yield context.mark("core", 0.6)
    frames = clip.grid[rng.start] + np.arange(out.n_frames) * _step(clip)
    new = write.write_action(obj, out, f"{clip.action.name}_loop", frames, _channels(obj, out, clip.animated),
                             clip.modes)
    cyclic = _make_cyclic(new, frames) if options.cyclic else "none"
    if options.set_scene:       # the last frame is the first's twin: the scene's playback wraps onto it
        context.scene.frame_start, context.scene.frame_end = int(np.floor(frames[0])), int(np.ceil(frames[-2]))
    context.mark("write", 0.9)
    measured = quality.measure(obj, context.scene, clip.action, new,
                               quality.analysis_frames(float(frames[0]), float(frames[-1]), clip.scene_fps))
    context.mark("core", 1.0)
    return _result(obj, new, plan, options, (part, out, report), frames, measured, cyclic)


def _step(clip: _Clip) -> float:
    return float(clip.grid[1] - clip.grid[0]) if len(clip.grid) > 1 else 1.0


def _channels(obj: bpy.types.Object, out: Motion, animated: dict) -> dict:
    """What the clip animates, and the body root's location (the loop moves it on or in place)."""
    sk = out.skeleton
    pelvis = body_root(sk, motion_world_positions(obj, out.take([0]))[0], WORLD_UP)
    channels = {name: set(kinds) for name, kinds in animated.items() if kinds}
    if not sk.connected[pelvis]:
        channels.setdefault(sk.names[pelvis], set()).update({"location", "rotation"})
    return channels


def _make_cyclic(action: bpy.types.Action, frames: np.ndarray) -> str:
    """Cycles modifiers on every curve (with offset where the last key is not the first's value) and the
    action's cyclic manual frame range; what was used."""
    for fc in compat.all_fcurves(action):
        co = np.empty(2 * len(fc.keyframe_points), np.float32)
        fc.keyframe_points.foreach_get("co", co)
        mode = "REPEAT" if co[1] == co[-1] else "REPEAT_OFFSET"
        mod = fc.modifiers.new("CYCLES")
        mod.mode_before = mod.mode_after = mode
    action.use_frame_range = True
    action.frame_start, action.frame_end = float(frames[0]), float(frames[-1])
    action.use_cyclic = True
    return "cycles_modifiers+cyclic_range"


def _result(obj: bpy.types.Object, new: bpy.types.Action, plan: _Plan, options: LoopOptions, run: tuple,
            frames: np.ndarray, measured: dict, cyclic: str) -> EditResult:
    part, out, report = run
    clip = plan.clip
    metres = metres_per_unit(obj)
    n = out.n_frames - 1
    sk = out.skeleton
    moved = _per_joint_offsets(out, part.take(np.arange(n)))
    world = np.array(obj.matrix_world)[:3, :3]
    travel = world @ np.asarray(report.travel)       # world units (metres) per cycle
    a, b = float(frames[0]), float(frames[-1])
    how = "found" if plan.found else "given"
    message = (f"Looped {clip.action.name} frames {a:g}..{b:g} ({how}, {n} frames, {options.root_motion}) as {new.name}: "
               + (f"repaired by {report.repair}, largest offset {report.largest_offset * metres * 100:.2g} cm"
                  if report.largest_offset * metres >= 1e-5 else "the ends already meet (nothing moved 0.01 mm)"))
    details = LoopDetails([a, b], plan.found, plan.range.cost, report.repair, report.largest_offset * metres,
                          {sk.names[j]: float(moved[j] * metres) for j in range(sk.n_joints)}, options.root_motion,
                          [float(v) for v in travel], cyclic)
    warnings = list(clip.warnings) + _poor_loop(part, moved, sk.names, a, b, metres)
    others = other_curves.other_fcurves(obj, clip.action)
    if others:
        warnings.append(f"the loop holds the bones' transforms only, not {other_curves.count(len(others))} of "
                        f"{clip.action.name!r}: {other_curves.describe(others)}")
    return new_result(obj, new, [clip.action], frames, clip.rate, message, details, measured, warnings)


POOR_LOOP = 0.1    # a repair moving a joint by more than this share of the body's size: the take hardly loops


def _poor_loop(part: Motion, moved: np.ndarray, names: tuple[str, ...], a: float, b: float,
               metres: float) -> list[str]:
    """A warning when closing the loop had to move a joint far (a take that is no cycle: a dance, a
    gesture), naming the joint and the share of the body's size; nothing otherwise."""
    size = _size(part)
    j = int(np.argmax(moved))
    if moved[j] <= POOR_LOOP * size:
        return []
    return [f"frames {a:g} and {b:g} are far apart in pose: closing the loop moves {names[j]} by up to "
            f"{moved[j] * metres * 100:.0f} cm ({moved[j] / size:.0%} of the body's size); a cyclic stretch of the "
            f"take (a walk, a run, an idle) loops better: pick one with the Range option (--range A:B)"]


def _per_joint_offsets(out: Motion, source: Motion) -> np.ndarray:
    """(J,) each joint's largest displacement from the source over the loop's own frames."""
    def positions(m: Motion) -> np.ndarray:
        return fk.joint_positions(fk.local2global(m.skeleton, m.rotations, m.locations, m.scales))
    return np.linalg.norm(positions(out.take(np.arange(source.n_frames))) - positions(source), axis=-1).max(axis=0)


# --------------------------------------------------------------------------- what the panel knows first

_PLANS: dict = {}


def _cached(obj: bpy.types.Object, options: LoopOptions) -> tuple:
    """(range in Blender frames, already seamless) of the options on ``obj``, or (None, reason it cannot
    run): computed once per action, its curves and the options that matter."""
    ad = obj.animation_data
    action = bpy.data.actions.get(options.action) if options.action else (ad.action if ad else None)
    if action is None:
        return None, None
    scene = bpy.context.scene
    key = (obj.name, action.as_pointer(), action.name, len(compat.all_fcurves(action)), tuple(action.frame_range),
           scene.render.fps, scene.render.fps_base, options.frame_range, options.root_motion, options.repair, options.blend)
    if key not in _PLANS:
        if len(_PLANS) > 32:
            _PLANS.clear()
        try:
            _PLANS[key] = _analyse(obj, options)
        except InputError as exc:
            _PLANS[key] = (None, str(exc))
    return _PLANS[key]


def _analyse(obj: bpy.types.Object, options: LoopOptions) -> tuple:
    plan = _plan(obj, options, EditContext())
    clip, rng = plan.clip, plan.range
    frames_in, following = core.loop_frames(clip.motion.n_frames, rng)
    part = clip.motion.take(frames_in)
    out, report = core.loop(part, plan.up, options.repair, options.root_motion,
                            core.blend_frames(options.blend, clip.motion.fps), following)
    frames = (float(clip.grid[rng.start]), float(clip.grid[rng.end]))
    return frames, report.largest_offset < 1e-6 * max(_size(part), 1e-9)


def _size(m: Motion) -> float:
    p = fk.joint_positions(fk.local2global(m.skeleton, m.rotations[:1], m.locations[:1], m.scales[:1]))[0]
    return float(np.ptp(p, axis=0).max())


def preflight(obj: bpy.types.Object, options: LoopOptions) -> str | None:
    """Why the loop cannot run: a range outside the clip or too short, a clip too short to search."""
    if obj is None or obj.type != "ARMATURE":
        return None
    frames, second = _cached(obj, options)
    return second if frames is None and isinstance(second, str) else None


def unchanged(obj: bpy.types.Object, options: LoopOptions) -> str | None:
    """A given range that already loops seamlessly: the loop would change nothing."""
    if obj is None or obj.type != "ARMATURE" or options.frame_range is None:
        return None
    frames, seamless = _cached(obj, options)
    if frames is not None and seamless is True:
        return f"frames {frames[0]:g}..{frames[1]:g} already loop seamlessly"
    return None


def hints(obj: bpy.types.Object, options: LoopOptions) -> tuple[Hint, ...]:
    """Under an automatic Range, the range it will use."""
    if obj is None or obj.type != "ARMATURE" or options.frame_range is not None:
        return ()
    frames, second = _cached(obj, options)
    if frames is None:
        return () if second is None else (Hint(str(second), "frame_range", "ERROR"),)
    return (Hint(f"Automatic: frames {frames[0]:g}..{frames[1]:g}", "frame_range", "FILE_REFRESH"),)


def describe(result: EditResult) -> str:
    return result.message


EDIT = Edit(core.SPEC, run=loop_action, preflight=preflight, unchanged=unchanged, hints=hints, describe=describe)
