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
from .base import Edit, EditContext, Hint, Steps, new_result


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
    new[RATE_KEY] = float(timing.fps)
    if options.set_scene:
        warnings += _retimed_warning(scene, timing.fps, (src.action, new))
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


# --------------------------------------------------------------------------- the other actions a new scene rate retimes

RATE_KEY = "motion_toolkit_fps"     # custom property of a resample's result: the rate its keys are made for
NAMED_MAX = 3                       # actions a warning names before "and N more"


def retimed_actions(scene_fps: float, fps: float, exclude: tuple[bpy.types.Action | None, ...]) -> list[str]:
    """The actions of the file that play at another speed once the scene plays ``fps`` instead of
    ``scene_fps``: Blender plays every action on the scene's frames, so each keyed one does, except
    ``exclude`` (the source and the result), a resample's result made for ``fps``, and an action
    such a result was made from (its copy at that rate exists)."""
    if abs(scene_fps - fps) < 1e-6:
        return []
    at_rate = [a for a in bpy.data.actions if abs(float(a.get(RATE_KEY, 0.0)) - fps) < 1e-6 and write.is_result(a)]
    copied = {str(a.get(write.SOURCE_KEY, "")) for a in at_rate}
    return [a.name for a in bpy.data.actions if a not in exclude and a not in at_rate and a.name not in copied
            and compat.all_fcurves(a)]


def speed_words(scene_fps: float, fps: float) -> str:
    """How an action made for ``scene_fps`` plays on a scene at ``fps``: '4x slower', '1.25x faster'."""
    return f"{scene_fps / fps:.3g}x slower" if fps < scene_fps else f"{fps / scene_fps:.3g}x faster"


def names_words(names: list[str]) -> str:
    """'Wave', 'Wave and Run', 'Wave, Run, Jump and 4 more'."""
    shown = names[:NAMED_MAX] if len(names) <= NAMED_MAX else names[:NAMED_MAX - 1]
    rest = len(names) - len(shown)
    if rest:
        return f"{', '.join(shown)} and {rest} more"
    return shown[0] if len(shown) == 1 else f"{', '.join(shown[:-1])} and {shown[-1]}"


def _retimed_warning(scene: bpy.types.Scene, fps: float, exclude: tuple[bpy.types.Action, ...]) -> list[str]:
    """The warning naming the actions a new scene rate retimes (``retimed_actions``), or none."""
    old = scene.render.fps / scene.render.fps_base
    names = retimed_actions(old, core.standard_rate(fps), exclude)
    if not names:
        return []
    verb = "plays" if len(names) == 1 else "play"
    return [f"the scene now plays {fps:.4g} fps: {names_words(names)}, keyed for its {old:.4g} fps, {verb} "
            f"{speed_words(old, core.standard_rate(fps))} (--keep-scene-fps leaves the scene's rate alone)"]


def _source_of(obj: bpy.types.Object, options: ResampleOptions) -> bpy.types.Action | None:
    ad = obj.animation_data
    return bpy.data.actions.get(options.action) if options.action else (ad.action if ad else None)


def hints(obj: bpy.types.Object, options: ResampleOptions) -> tuple[Hint, ...]:
    """What the panel says under the settings when a new frame rate changes another action's speed:
    with Set Scene FPS, which actions then play slower or faster; without it, that the result does
    until the scene is set to its rate."""
    if options.target != "FPS":
        return ()
    scene = bpy.context.scene
    old, fps = scene.render.fps / scene.render.fps_base, core.standard_rate(options.fps)
    names = retimed_actions(old, fps, (_source_of(obj, options),))
    if not names:
        return ()
    if options.set_scene:
        verb = "plays" if len(names) == 1 else "play"
        return (Hint(f"{names_words(names)} then {verb} {speed_words(old, fps)} (keyed for {old:.4g} fps): "
                     "untick Set Scene FPS to keep the scene's rate", None, "ERROR"),)
    return (Hint(f"The scene stays at {old:.4g} fps for {names_words(names)}: the result plays "
                 f"{speed_words(fps, old)} in it", None, "INFO"),)


def defaults(action: bpy.types.Action, scene: bpy.types.Scene) -> dict[str, Any]:
    """The settings that follow the clip: Set Scene FPS off when other actions are keyed for the scene's
    rate (setting it would retime them; the hint says which)."""
    fps = scene.render.fps / scene.render.fps_base
    others = retimed_actions(fps, fps + 1.0, (action,))       # any rate but the scene's: who is made for it
    return {"set_scene": False} if others else {}


EDIT = Edit(core.SPEC, run=resample_action, unchanged=unchanged, hints=hints, clip_defaults=defaults)
