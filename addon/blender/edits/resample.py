"""Resample on Blender data: a new action at another frame rate, duration or speed.

The core plans the timing (``core.edits.resample.plan``). With the default method
the output keys are what Blender plays at the planned times: every F-curve is
evaluated there (so 120 to 29.97 fps or 240 fps reads between keys exactly as
playback does) and its values are written as they are, in each channel's own
numbers (no rotation is converted). 'cubic' and the low-pass filter resample the
source's own frames in the core instead.

The action's other F-curves of the armature's slot (custom properties, B-Bone
properties, the object's own channels: ``other_curves``) are resampled too, with
every method: each one's value as Blender plays it at the same planned source times,
so a retime retimes them like the bones.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import bpy
import numpy as np

from ...core.edits import resample as core
from ...core.edits.resample import ResampleOptions
from ...core.edit import Details
from ...core.errors import InputError
from .. import compat, other_curves, quality, read, write
from ..channels import ChannelValues
from .base import Edit, EditContext, Steps, new_result


def scene_rate(fps: float) -> tuple[int, float]:
    """(fps, fps_base) for Blender: integer fps over a base, e.g. 29.97 -> (30, 1.001); a rate no scene
    can play is an InputError (``core.edits.resample.scene_rate``)."""
    return core.scene_rate(fps)


@dataclass(frozen=True)
class ResampleDetails(Details):
    """Resample's own --json keys."""
    source_fps: float           # the clip's rate as read (samples per second of its keys' grid)
    extra_curves: int           # the action's curves besides the bones' transforms, resampled too


def resample_action(obj: bpy.types.Object, options: ResampleOptions, context: EditContext) -> Steps:
    """Resample the options' action into a new action assigned to ``obj`` (steps: read, core, write)."""
    scene = context.scene
    src = read.open_action(obj, context.resolve(options.action).action, scene)   # every key read once, checked
    grid = src.grid()
    clip_fps = src.grid_fps(grid)
    # The source spans its keys, first to last (a last key on a sub-frame ends it there): the keys are
    # the data. Its frames play at the scene's rate.
    frame_start, frame_end = src.key_range()
    others = other_curves.other_fcurves(obj, src.action)
    other_keys = [read.checked_keys(fc, src.action) for fc in others]
    yield context.mark("read", 0.3)
    timing = _timing(src, options, frame_start, len(others))
    frames = float(np.round(frame_start)) + np.arange(timing.n)
    name = _resampled_name(src.action.name, timing.fps if timing.fps != src.fps else None,
                           options.target_duration(), options.target_factor())
    source_frames = frame_start + timing.source_times * src.fps        # where each output frame reads the source
    values, channels = _resampled(src, grid, clip_fps, frame_start, timing, options)
    yield context.mark("core", 0.6)
    with write.undo_on_failure(obj):        # the bones' curves and the others, or nothing
        if channels is None:
            new = write.write_channels(obj, name, frames, values)
        else:
            new = write.write_action(obj, values, name, frames, channels, src.modes)
        other_curves.resample(others, other_keys, source_frames, compat.channels_for(obj, new), frames)
    warnings = list(src.warnings) + other_curves.resample_warnings(src.action, others, other_keys, frame_start,
                                                                   frame_end)
    del other_keys
    _retime_playback(src, new, frame_start, timing)
    if options.set_scene:
        scene.render.fps, scene.render.fps_base = scene_rate(timing.fps)
        scene.frame_start, scene.frame_end = int(frames[0]), int(frames[-1])
    context.mark("write", 1.0)
    measured = _quality(obj, scene, src.action, new, (frame_start, frame_end), src.fps, float(frames[0]), timing,
                        values if isinstance(values, dict) else None)
    return new_result(obj, new, [src.action], frames, timing.fps, _message(src, grid, clip_fps, timing, new, others),
                      ResampleDetails(clip_fps, len(others)), measured, warnings)


def _timing(src: read.ActionSource, options: ResampleOptions, frame_start: float, extra_curves: int) -> core.Plan:
    """The output's timing; without a target rate it plays at the scene's rate (sub-frame keys become
    whole frames). With Set Scene FPS, a rate the scene cannot be set to is refused before writing."""
    fps = src.fps if options.target_fps() is None else core.standard_rate(options.fps)
    frame_end = src.key_range()[1]
    timing = core.plan((frame_end - frame_start) / src.fps, src.fps, fps, options.target_duration(),
                       options.target_factor(), first_frame=frame_start, curves=len(src.curves) + extra_curves)
    if options.set_scene:
        scene_rate(timing.fps)
    return timing


def _retime_playback(src: read.ActionSource, new: bpy.types.Action, frame_start: float, timing: core.Plan) -> None:
    """Markers and a manual frame range (playback, not data) retimed like the keys."""
    retime = lambda f: core.retime_frame(f, frame_start, src.fps, timing.fps, timing.retime_speed)  # noqa: E731
    _copy_markers(src.action, new, retime)
    if src.action.use_frame_range:
        new.use_frame_range = True
        new.frame_start, new.frame_end = retime(src.action.frame_start), retime(src.action.frame_end)


def _quality(obj: bpy.types.Object, scene: bpy.types.Scene, source: bpy.types.Action, new: bpy.types.Action,
             span: tuple[float, float], scene_fps: float, first_out: float, timing: core.Plan,
             written: ChannelValues | None) -> dict[str, Any]:
    """The quality numbers on the source's time base: the analysis grid in source frames, the result read
    at the output frames that show the same source instants (output frame k shows source second
    k / fps * speed), so a speed change alone changes nothing."""
    at = quality.analysis_frames(span[0], span[1], scene_fps)
    shown = first_out + np.minimum((at - span[0]) / scene_fps, timing.source_duration) / timing.speed * timing.fps
    return quality.measure(obj, scene, source, new, at, shown, written=written)


def _message(src: read.ActionSource, grid: np.ndarray, clip_fps: float, timing: core.Plan, new: bpy.types.Action,
             others: list[Any]) -> str:
    message = (f"Resampled {src.action.name}: {len(grid)} frames at {clip_fps:.4g} fps to "
               f"{timing.n} frames at {timing.fps:.4g} fps ({new.name})")
    if others:
        message += f", with {other_curves.count(len(others))} (properties besides the bones' transforms)"
    return message


def _resampled(src: read.ActionSource, grid: np.ndarray, clip_fps: float, frame_start: float, timing: core.Plan,
               options: ResampleOptions) -> tuple:
    """What to write, (values, None) or (Motion, channels): with the default method each curve's values as
    Blender plays them at the planned times (no rotation converted, no Motion made); 'cubic' or the
    low-pass filter resample a Motion in the core (channels: the animated ones, to write)."""
    if options.method == "slerp" and not options.lowpass:
        values = src.evaluate(frame_start + timing.source_times * src.fps)
        src.release()
        return values, None
    motion, animated = src.sample(grid, clip_fps)
    src.release()
    # The grid's whole frames may run past a last key on a sub-frame (held there, as played):
    # the output plans on the keys' span, so the motion is resampled to exactly that many frames.
    out = core.resample(motion, options, timing=timing)
    return out, {b: props for b, props in animated.items() if props}


def _resampled_name(src: str, fps: float | None, duration: float | None, factor: float | None) -> str:
    parts = [src]
    if fps is not None:
        parts.append(f"{fps:.4g}fps")
    if duration is not None:
        parts.append(f"{duration:g}s")
    if factor is not None:
        parts.append(f"x{factor:g}")
    return "_".join(parts) if len(parts) > 1 else src + "_resampled"


def _copy_markers(source: bpy.types.Action, target: bpy.types.Action, remap: Callable[[float], Any]) -> None:
    for m in source.pose_markers:
        target.pose_markers.new(m.name).frame = int(round(float(remap(m.frame))))


# --------------------------------------------------------------------------- what the panel knows first

_RATES: dict[tuple[Any, ...], tuple[float, int]] = {}


def clip_rate(obj: bpy.types.Object, action: bpy.types.Action, scene: bpy.types.Scene) -> tuple[float, int]:
    """(samples per second, samples) of ``action`` as Resample reads it (cached per action and rate)."""
    fps = scene.render.fps / scene.render.fps_base
    key = (action.as_pointer(), action.name, fps, len(compat.all_fcurves(action)), tuple(action.frame_range))
    if key not in _RATES:
        src = read.open_action(obj, action, scene)
        grid = src.grid()
        if len(_RATES) > 64:
            _RATES.clear()
        _RATES[key] = (float(src.grid_fps(grid)), len(grid))
        src.release()
    return _RATES[key]


def unchanged(obj: bpy.types.Object, options: ResampleOptions) -> str | None:
    """Why the resample would change nothing (to the clip's own rate, speed 1, its own duration), or None."""
    ad = obj.animation_data
    action = bpy.data.actions.get(options.action) if options.action else (ad.action if ad else None)
    if action is None:
        return None
    try:
        rate, n = clip_rate(obj, action, bpy.context.scene)
    except InputError:
        return None
    if options.target == "FPS" and abs(core.standard_rate(options.fps) - rate) < 1e-6:
        return f"{action.name} is already at {rate:.4g} fps"
    if options.target == "FACTOR" and options.factor == 1.0:
        return "A speed of 1 changes nothing"
    if options.target == "DURATION" and n > 1 and abs(options.duration - (n - 1) / rate) < 0.5 / rate:
        return f"{action.name} already lasts {options.duration:g} s"
    return None


EDIT = Edit(core.SPEC, run=resample_action, unchanged=unchanged)
