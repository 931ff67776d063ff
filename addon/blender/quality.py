"""The quality numbers of an edit's result (``core.quality``, ``core.contacts``) on Blender data.

What is compared, and on what grid:
* The source and the result are both measured as Blender plays them (each F-curve evaluated
  by Blender), at the same instants of the **source's** time: ANALYSIS_FPS samples per second
  of the source, over at most QUALITY_SECONDS around the middle of what the edit changed.
  The result is read at the frames that show those instants (a retime maps them), and
  speeds are per source second. So an exact resample (120 to 30 fps) or an edit that
  changes nothing reports the same numbers for both, and a speed change does not change
  them by itself: the numbers say whether the motion got worse, not that it plays faster.
* Lengths in **metres of the scene**: world positions (the armature object's matrix applied,
  its scale included: a Mixamo rig's 0.01) in Blender units, times the scene's unit scale
  (``scene.unit_settings.scale_length``: 1 BU = that many metres). A centimetre BVH imported
  at scale 1 into a scene whose unit scale says 1 BU = 1 cm (0.01) reports metres; at the
  default unit scale (1) Blender treats its units as metres and so do these numbers.
  Each length is also given **normalised** by the body's size, in leg lengths
  (``contacts.leg_length``), which does not depend on any unit.
* Contacts: ``core.contacts`` (near the clip's floor, slow relative to the ground the feet
  stand on, so an in-place cycle's planted feet are found). The feet are the source's.
"""
from __future__ import annotations

import bpy
import numpy as np

from ..core import contacts as core_contacts
from ..core import quality
from ..core.motion import Motion
from . import compat
from .armature import WORLD_UP, skeleton_from_armature
from .channels import ChannelValues, bone_name_from_path
from .positions import motion_world_positions
from .read import motion_from_values, read_keys

ANALYSIS_FPS = 30.0       # samples per source second on which source and result are compared
QUALITY_SECONDS = 4.0     # at most this long a window of source time is compared
TIME_BASE = "source seconds"
UNITS = {"m": "metres of the scene: world Blender units x scene.unit_settings.scale_length",
         "leg": "leg lengths of the body (its root to the feet in the source's first sampled pose)"}


def analysis_frames(first: float, last: float, scene_fps: float, edited: tuple[float, float] | None = None
                    ) -> np.ndarray:
    """Source frames of the analysis grid: ANALYSIS_FPS a second (at ``scene_fps`` frames a second),
    over at most QUALITY_SECONDS centred on the middle of ``edited`` (default: first..last),
    inside first..last, on the grid that starts at ``first``."""
    lo_edit, hi_edit = (first, last) if edited is None else edited
    width = min(QUALITY_SECONDS * scene_fps, last - first)
    lo = min(max(first, 0.5 * (lo_edit + hi_edit) - 0.5 * width), last - width)   # shifted inside, not cut short
    step = scene_fps / ANALYSIS_FPS
    hi = lo + width
    lo = first + step * np.floor((lo - first) / step + 1e-9)     # on the grid from the first frame (a resample's keys)
    return lo + step * np.arange(int(np.floor((hi - lo) / step + 1e-9)) + 1)


def played_motion(obj: bpy.types.Object, action: bpy.types.Action, frames: np.ndarray) -> Motion:
    """The armature's motion as Blender plays ``action`` at ``frames``: every bone F-curve evaluated by
    Blender (``FCurve.evaluate``; the grid is short, so its cost does not grow with the clip), the
    components without a curve holding the pose bone's value."""
    skeleton = skeleton_from_armature(obj)
    values: dict = {}
    for fc in _curves(obj, action):
        bone, prop = bone_name_from_path(fc.data_path)
        if bone is None or bone not in skeleton or fc.mute or prop not in ("location", "scale", _rotation_prop(obj, bone)):
            continue
        arrays = values.setdefault(bone, {})
        if prop not in arrays:
            arrays[prop] = np.tile(np.array(getattr(obj.pose.bones[bone], prop), np.float64), (len(frames), 1))
        if fc.array_index < arrays[prop].shape[1]:
            arrays[prop][:, fc.array_index] = [fc.evaluate(float(f)) for f in frames]
    modes = {pb.name: pb.rotation_mode for pb in obj.pose.bones}
    return motion_from_values(obj, skeleton, values, np.arange(len(frames)), modes, ANALYSIS_FPS)


def _rotation_prop(obj: bpy.types.Object, bone: str) -> str:
    mode = obj.pose.bones[bone].rotation_mode
    return {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(mode, "rotation_euler")


def metres_per_unit(scene: bpy.types.Scene) -> float:
    """Metres of the scene per Blender unit (its unit scale)."""
    return float(scene.unit_settings.scale_length)


def measure(obj: bpy.types.Object, scene: bpy.types.Scene, source: bpy.types.Action, result: bpy.types.Action,
            frames: np.ndarray, result_frames: np.ndarray | None = None, written: ChannelValues | None = None) -> dict:
    """The quality numbers of ``result`` against ``source`` (see the module docstring): both played on the
    analysis grid ``frames`` (source frames; the result at ``result_frames``, the frames showing the same
    instants, default the same frames). Sign flips and Euler jumps are counted on the result's keys
    (on ``written``, the values just written to every curve, when given)."""
    frames = np.asarray(frames, float)
    result_frames = frames if result_frames is None else np.asarray(result_frames, float)
    pa = motion_world_positions(obj, played_motion(obj, source, frames))
    pb = motion_world_positions(obj, played_motion(obj, result, result_frames))
    sk = skeleton_from_armature(obj)
    ca = core_contacts.detect(sk, pa, ANALYSIS_FPS, WORLD_UP)
    cb = core_contacts.detect(sk, pb, ANALYSIS_FPS, WORLD_UP, feet=ca.feet)
    slides = {"source": quality.foot_slide(pa, ANALYSIS_FPS, WORLD_UP, ca),
              "result": quality.foot_slide(pb, ANALYSIS_FPS, WORLD_UP, cb)}
    out = {"feet": [sk.names[j] for j in ca.feet], "units": UNITS, "time_base": TIME_BASE,
           "analysis_fps": ANALYSIS_FPS, "window_source_frames": [float(frames[0]), float(frames[-1])],
           "leg_length_m": ca.leg_length * metres_per_unit(scene)}
    out.update(slide_numbers(slides, {"source": ca, "result": cb}, ca.leg_length, metres_per_unit(scene)))
    out["sign_flips"] = written_quaternion_flips(obj, result) if written is None else value_flips(written)
    out["euler_jumps"] = written_euler_jumps(obj, result) if written is None else value_euler_jumps(written)
    return out


def slide_numbers(slides: dict, found: dict, leg: float, metres: float) -> dict:
    """The foot-slide keys of the JSON for each clip of ``slides`` ({clip: units per second}) and
    ``found`` ({clip: Contacts}): in scene metres, in leg lengths, and what the contacts were."""
    return {"foot_slide_m_s": {k: v * metres for k, v in slides.items()},
            "foot_slide_leg_s": {k: v / leg for k, v in slides.items()},
            "contact_share": {k: float(c.mask.mean()) if c.mask.size else 0.0 for k, c in found.items()},
            "ground_speed_m_s": {k: c.ground_speed * metres for k, c in found.items()}}


def headline(q: dict) -> str:
    """The numbers a report shows, in an animator's words: 'feet slide 4.1 cm/s while planted (source 4.1
    cm/s)' (cm of the scene's metres, per source second), then the keys that make Blender spin the long
    way round, when there are any; leg lengths per second and zero counts are in the JSON."""
    m = q["foot_slide_m_s"]
    out = f"feet slide {m['result'] * 100:.1f} cm/s while planted (source {m['source'] * 100:.1f} cm/s)"
    flips, jumps = q["sign_flips"], q["euler_jumps"]
    if flips:
        out += f", {flips} quaternion key{'s' * (flips != 1)} flip sign (a spin the long way round)"
    if jumps:
        out += f", {jumps} Euler key{'s' * (jumps != 1)} jump more than half a turn"
    return out


def value_flips(values: ChannelValues) -> int:
    """Sign flips between consecutive quaternion keys of channel values ({bone: {data property: (N, k)}})."""
    return sum(quality.sign_flips(np.asarray(props["rotation_quaternion"])[:, None])
               for props in values.values() if "rotation_quaternion" in props)


def value_euler_jumps(values: ChannelValues) -> int:
    """Jumps of more than 180 degrees between consecutive Euler keys of channel values."""
    return sum(quality.euler_jumps(np.asarray(props["rotation_euler"]))
               for props in values.values() if "rotation_euler" in props)


def written_quaternion_flips(obj: bpy.types.Object, action: bpy.types.Action) -> int:
    """Sign flips between consecutive keys of the action's quaternion curves (Blender plays such a
    flip as a spin the long way round)."""
    by_bone: dict = {}
    for fc in _curves(obj, action):
        if fc.data_path.endswith(".rotation_quaternion"):
            by_bone.setdefault(fc.data_path, {})[fc.array_index] = read_keys(fc)[:, 1]
    # Whole quaternions only: all four components keyed on the same number of keys.
    values = {path: {"rotation_quaternion": np.stack([comps[i] for i in range(4)], -1)}
              for path, comps in by_bone.items() if len(comps) == 4 and len({len(c) for c in comps.values()}) == 1}
    return value_flips(values)


def written_euler_jumps(obj: bpy.types.Object, action: bpy.types.Action) -> int:
    """Jumps of more than 180 degrees between consecutive keys of the action's Euler curves (each curve
    on its own: Blender interpolates each angle, so such a jump plays as more than half a turn)."""
    return sum(quality.euler_jumps(read_keys(fc)[:, 1:2]) for fc in _curves(obj, action)
               if fc.data_path.endswith(".rotation_euler"))


def _curves(obj: bpy.types.Object, action: bpy.types.Action) -> list:
    """The F-curves of ``obj``'s slot in ``action`` (none when the action has no slot for it)."""
    container = compat.channels_for(obj, action)
    return list(container.fcurves) if container is not None else []
