"""Transition on Blender data: a new action playing clip A up to a cut, then clip B, aligned and blended.

Clip B may be another action of the armature or come from another armature with the
same bone names (another file, another import): it is played by this armature's rest
pose as splice does (``core.retarget``). B is sampled by time at A's rate. Up and
forward come from the world: the world's +Z and -Y taken into the armature's space
through its object matrix, so a Y-up (FBX) armature aligns on the ground like a Z-up one.

The result holds the bones' transforms only: the clips' other F-curves (custom and
B-Bone properties, the object's channels) are not carried, and a warning names them.
"""
from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from ...core import fk, quality
from ...core.edit import Details
from ...core.edits import transition as core
from ...core.edits.transition import Cut, TransitionOptions
from ...core.errors import InputError
from ...core.motion import Motion
from ...core.skeleton import Skeleton
from .. import quality as quality_io
from .. import other_curves, read, write
from ..channels import rotation_prop
from ..positions import motion_world_positions
from ..armature import WORLD_UP, armature_axes, owner_armature, require_armature
from .base import Edit, EditContext, EditResult, Steps, new_result

MILLIMETRE = 0.001                            # metres: the smallest per-frame motion the cut search counts
QUALITY_SECONDS = 1.0                         # the quality numbers look this far before and after the blend


class _Clip:
    """An action read into a Motion, with what maps its motion frames to Blender frames."""

    def __init__(self, obj: bpy.types.Object, action: bpy.types.Action | None, scene: bpy.types.Scene,
                 fps: float | None = None, keep_keys: bool = False):
        src = read.open_action(obj, action, scene, fps)
        self.owner = obj
        self.grid = src.grid()
        self.scene_fps = src.fps
        self.motion, self.animated = src.sample(self.grid, src.grid_fps(self.grid))
        self.action, self.modes, self.warnings = src.action, src.modes, list(src.warnings)
        self.source = src if keep_keys else None     # A's keys give its values before the cut as stored
        if not keep_keys:
            src.release()

    def frame_of(self, seconds: float) -> float:
        """The Blender frame at ``seconds`` after the clip's first frame."""
        return float(self.grid[0] + seconds * self.scene_fps)

    def seconds_of(self, frame: float) -> float:
        return (float(frame) - float(self.grid[0])) / self.scene_fps


@dataclass(frozen=True)
class TransitionDetails(Details):
    """Transition's own --json keys."""
    from_action: str
    to_action: str
    cut_a: float                # the cut, in each clip's own frames (B's: not whole when the rates differ)
    cut_b: float
    blend_frames: float         # frames of A
    method: str
    align: str


def transition_action(obj: bpy.types.Object, options: TransitionOptions, context: EditContext) -> Steps:
    require_armature(obj)
    scene = context.scene
    clip_a = _Clip(obj, context.resolve(options.from_action).action, scene, keep_keys=True)
    ref_b = context.resolve(options.to_action)
    owner_b = ref_b.owner or owner_armature(ref_b.action, obj)
    require_armature(owner_b)
    clip_b = _Clip(owner_b, ref_b.action, scene, ref_b.fps)
    yield context.mark("read", 0.2)
    a = clip_a.motion
    b_all = core.AtRateOn(clip_b.motion, a.fps, a.skeleton)
    step_a = float(clip_a.grid[1] - clip_a.grid[0]) if len(clip_a.grid) > 1 else 1.0
    blend = core.blend_frames(None if options.blend is None else options.blend / step_a, a.fps)
    up, forward = armature_axes(obj)
    cut = _choose_cut(obj, a, b_all, clip_a, clip_b, options, blend, up, forward, step_a)
    # Only B's frames from a second before its cut on are made (the quality numbers look there).
    start = max(0, cut.b - int(round(QUALITY_SECONDS * a.fps)))
    b, local = b_all.take(np.arange(start, b_all.n_frames)), Cut(cut.a, cut.b - start)
    core.check_cut(a, b, local, blend)
    if options.align == "ground":
        b = core.move_roots(b, core.ground_alignment(a, local.a, b, local.b, up, forward))
    out = core.transition(a, b, local, blend, options.method)
    yield context.mark("core", 0.6)
    frames = clip_a.grid[0] + np.arange(out.n_frames) * step_a
    channels = _channels(a.skeleton, clip_a.animated, clip_b.animated)
    name = f"{clip_a.action.name}>{clip_b.action.name}"
    new = write.write_channels(obj, name, frames, _output_values(clip_a, out, cut.a, channels))
    clip_a.source.release()
    if options.set_scene:
        scene.frame_start, scene.frame_end = int(np.floor(frames[0])), int(np.ceil(frames[-1]))
    context.mark("write", 0.9)
    report = _quality(obj, a, b, out, local, blend, new)
    context.mark("core", 1.0)
    return _result(obj, new, clip_a, clip_b, cut, blend * step_a, options, frames, report)


def _output_values(clip_a: _Clip, out: Motion, cut_a: int, channels: dict) -> dict:
    """{bone: {data property: (N, k) key values}}: before the cut A's own values as Blender plays
    them (no rotation converted back), from the cut on the output's, continuing A's Euler branch
    and quaternion sign."""
    head = clip_a.source.evaluate(clip_a.grid[:cut_a])
    names = out.skeleton.names
    values = {}
    for bone, kinds in channels.items():
        j, mode = names.index(bone), clip_a.modes[bone]
        before = head.get(bone, {})
        arrays = {}
        for kind in kinds:
            prop = rotation_prop(mode) if kind == "rotation" else kind
            h = before.get(prop)
            if h is None:
                h = write.joint_channel_arrays(clip_a.motion.take(np.arange(cut_a)), j, mode, {kind})[prop]
            if kind == "rotation":
                t = write.channel_values(out.rotations[cut_a:, j], mode, h[-1] if len(h) else None)
            else:
                t = (out.locations if kind == "location" else out.scales)[cut_a:, j]
            arrays[prop] = np.concatenate([h, t], axis=0)
        values[bone] = arrays
    return values


def _choose_cut(obj: bpy.types.Object, a: Motion, b: core.AtRateOn, clip_a: _Clip, clip_b: _Clip,
                options: TransitionOptions, blend: int, up: np.ndarray, forward: np.ndarray, step_a: float) -> Cut:
    """The cut as motion frame indices: given (Blender frames of each clip) or searched."""
    if options.cut is not None:
        return Cut(_index_a(clip_a, options.cut[0], step_a, "the cut in A"),
                   _index_b(clip_b, options.cut[1], a.fps, b.n_frames, "the cut in B"))
    wa, wb = core.default_windows(a.n_frames, b.n_frames, blend)
    if options.window_a is not None:
        wa = (_index_a(clip_a, options.window_a[0], step_a, "window A's start"),
              _index_a(clip_a, options.window_a[1], step_a, "window A's end"))
    if options.window_b is not None:
        wb = (_index_b(clip_b, options.window_b[0], a.fps, b.n_frames, "window B's start"),
              _index_b(clip_b, options.window_b[1], a.fps, b.n_frames, "window B's end"))
    wb = (wb[0], min(wb[1], b.n_frames - 1 - blend))
    if wb[1] < wb[0]:
        raise InputError(f"window B leaves no room for the blend ({blend} frames) before B's end")
    feet = _feet(a, up)
    floor = MILLIMETRE / _metres_per_unit(obj)
    return core.search_cut(lambda f: core.features(a, f, feet, up, forward, floor, blend),
                           lambda f: core.features(b, f, feet, up, forward, floor, blend), wa, wb)


def _metres_per_unit(obj: bpy.types.Object) -> float:
    """World metres per armature unit (the object's mean scale; Mixamo's 0.01 gives 0.01)."""
    return float(np.cbrt(abs(np.linalg.det(np.array(obj.matrix_world)[:3, :3]))))


def _index_a(clip: _Clip, frame: float, step: float, what: str) -> int:
    k = (float(frame) - float(clip.grid[0])) / step
    if not -1e-6 <= k <= len(clip.grid) - 1 + 1e-6:
        raise InputError(f"{what} ({frame:g}) is outside {clip.action.name}'s frames "
                         f"{clip.grid[0]:g}..{clip.grid[-1]:g}")
    return int(round(k))


def _index_b(clip: _Clip, frame: float, fps: float, n: int, what: str) -> int:
    k = clip.seconds_of(frame) * fps
    if not -1e-6 <= k <= n - 1 + 1e-6:
        raise InputError(f"{what} ({frame:g}) is outside {clip.action.name}'s frames "
                         f"{clip.grid[0]:g}..{clip.frame_of((n - 1) / fps):g}")
    return int(round(k))


def _positions(motion: Motion, frames: slice = slice(None)) -> np.ndarray:
    """(F, J, 3) skeleton-space joint positions at ``frames``."""
    g = fk.local2global(motion.skeleton, motion.rotations[frames], motion.locations[frames],
                        motion.scales[frames])
    return fk.joint_positions(g)


def _feet(motion: Motion, up: np.ndarray) -> list:
    return quality.find_feet(motion.skeleton, _positions(motion, slice(0, 1)), up)


def _channels(skeleton: Skeleton, animated_a: dict, animated_b: dict) -> dict:
    """Channels to key: what either clip animates, and the roots' rotation and location (alignment)."""
    out = {}
    for j, name in enumerate(skeleton.names):
        kinds = set(animated_a.get(name, ())) | set(animated_b.get(name, ()))
        if skeleton.parents[j] < 0:
            kinds |= {"rotation", "location"}
        if skeleton.connected[j]:
            kinds.discard("location")
        if kinds:
            out[name] = kinds
    return out


def _quality(obj: bpy.types.Object, a: Motion, b: Motion, out: Motion, cut: Cut, blend: int,
             action: bpy.types.Action) -> dict:
    """Seam and foot slide around the cut (world space, cm) and the written quaternion sign flips.

    The clips are measured where the edit joins them: from QUALITY_SECONDS before the cut to
    QUALITY_SECONDS after the end of the blend, A and B on their own and the result, so the
    numbers say what the transition did and cost the same however long the clips are.
    """
    margin = int(round(QUALITY_SECONDS * a.fps))
    ka, kb = min(margin, cut.a), min(margin, cut.b)
    after = blend + margin

    def around(m: Motion, k: int, before: int) -> np.ndarray:
        return motion_world_positions(obj, m.take(np.arange(k - before, min(k + after + 1, m.n_frames))))
    pa, pb, po = around(a, cut.a, ka), around(b, cut.b, kb), around(out, cut.a, ka)
    up = WORLD_UP
    feet = quality.find_feet(a.skeleton, pa, up)
    height = quality.body_height(pa, up)
    seam = quality.seam(po, ka, pa, ka, pb, kb, max(blend, 1))
    return {"seam": seam.as_dict(),
            "foot_slide_cm_s": {"a": quality.foot_slide(pa, feet, a.fps, up, height),
                                "b": quality.foot_slide(pb, feet, a.fps, up, height),
                                "result": quality.foot_slide(po, feet, a.fps, up, height)},
            "feet": [a.skeleton.names[j] for j in feet],
            "window_frames": [int(cut.a - ka), int(cut.a + after)],
            "sign_flips": quality_io.written_quaternion_flips(obj, action)}


def _result(obj: bpy.types.Object, new: bpy.types.Action, clip_a: _Clip, clip_b: _Clip, cut: Cut,
            blend_frames: float, options: TransitionOptions, frames: np.ndarray, report: dict) -> EditResult:
    cut_a = float(clip_a.grid[cut.a]) if cut.a < len(clip_a.grid) else float(frames[cut.a])
    cut_b = round(clip_b.frame_of(cut.b / clip_a.motion.fps), 6)   # B's own frames: not whole when rates differ
    seam = report["seam"]
    slide = report["foot_slide_cm_s"]
    message = (f"Transition {clip_a.action.name} to {clip_b.action.name} at {cut_a:g}/{cut_b:g} "
               f"({options.method}, {blend_frames:g} frames) as {new.name}: seam {seam['step_cm']:.1f} cm/frame, "
               f"A {seam['a_step_cm']:.1f}, B {seam['b_step_cm']:.1f}; foot slide {slide['result']:.1f} cm/s")
    details = TransitionDetails(from_action=clip_a.action.name, to_action=clip_b.action.name, cut_a=cut_a,
                                cut_b=cut_b, blend_frames=blend_frames, method=options.method, align=options.align)
    return new_result(obj, new, [clip_a.action, clip_b.action], frames, clip_a.motion.fps, message, details,
                      report, clip_a.warnings + clip_b.warnings + _not_carried(clip_a, clip_b))


def _not_carried(clip_a: _Clip, clip_b: _Clip) -> list[str]:
    """Warnings naming each clip's F-curves besides the bones' transforms: the result does not hold them."""
    clips = [clip_a] if clip_b.action == clip_a.action else [clip_a, clip_b]
    out = []
    for clip in clips:
        others = other_curves.other_fcurves(clip.owner, clip.action)
        if others:
            out.append(f"the transition writes the bones' transforms only, not {other_curves.count(len(others))} "
                       f"of {clip.action.name!r}: {other_curves.describe(others)}")
    return out


EDIT = Edit(core.SPEC, run=transition_action)
