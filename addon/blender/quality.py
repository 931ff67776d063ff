"""The quality numbers of an edit's result (``core.quality``) on Blender data.

Measured in world space (the object's matrix applied, world +Z up) over a window of at most
QUALITY_SECONDS where the edit works (the middle of its range), so the cost does not grow
with the clip: the source and the result there, and the sign flips of every quaternion curve
the result holds.
"""
from __future__ import annotations

import bpy
import numpy as np

from ..core import quality
from ..core.motion import Motion
from . import compat
from .armature import WORLD_UP
from .channels import ChannelValues
from .positions import motion_world_positions
from .read import read_keys

QUALITY_SECONDS = 2.0


def window(n_frames: int, fps: float, first: int = 0, last: int | None = None) -> np.ndarray:
    """Frame indices of at most QUALITY_SECONDS around the middle of first..last (default: all)."""
    last = n_frames - 1 if last is None else last
    half = int(round(QUALITY_SECONDS * fps / 2))
    mid = (first + last) // 2
    return np.arange(max(0, mid - half), min(n_frames - 1, mid + half) + 1)


def with_channels(full: Motion, part: Motion) -> Motion:
    """``full`` with the joints of ``part`` (same frames, joints by name) taking ``part``'s channels."""
    ids = [full.skeleton.index(name) for name in part.skeleton.names]
    channels = []
    for a, b in ((full.rotations, part.rotations), (full.locations, part.locations), (full.scales, part.scales)):
        out = np.array(a)
        out[:, ids] = b
        channels.append(out)
    return Motion(full.skeleton, full.fps, *channels)


def measure(obj: bpy.types.Object, before: Motion, after: Motion, action: bpy.types.Action,
            written: ChannelValues | None = None) -> dict:
    """Foot slide of the source and the result over their windows (cm/s), the feet, and sign flips
    (counted on ``written``, the values just written to every curve of ``action``, when given:
    reading the keys back costs as much as writing them)."""
    pa, pb = motion_world_positions(obj, before), motion_world_positions(obj, after)
    feet = quality.find_feet(before.skeleton, pa, WORLD_UP)
    height = quality.body_height(pa, WORLD_UP)
    return {"feet": [before.skeleton.names[j] for j in feet],
            "foot_slide_cm_s": {"source": quality.foot_slide(pa, feet, before.fps, WORLD_UP, height),
                                "result": quality.foot_slide(pb, feet, after.fps, WORLD_UP, height)},
            "window_seconds": QUALITY_SECONDS,
            "sign_flips": written_quaternion_flips(obj, action) if written is None else value_flips(written)}


def headline(q: dict) -> str:
    """The numbers a report shows: 'foot slide 0.4 cm/s (source 0.4), 0 quaternion sign flips'."""
    slide = q["foot_slide_cm_s"]
    return (f"foot slide {slide['result']:.1f} cm/s (source {slide['source']:.1f}), "
            f"{q['sign_flips']} quaternion sign flips")


def value_flips(values: ChannelValues) -> int:
    """Sign flips between consecutive quaternion keys of channel values ({bone: {data property: (N, k)}})."""
    return sum(quality.sign_flips(np.asarray(props["rotation_quaternion"])[:, None])
               for props in values.values() if "rotation_quaternion" in props)


def written_quaternion_flips(obj: bpy.types.Object, action: bpy.types.Action) -> int:
    """Sign flips between consecutive keys of the action's quaternion curves (Blender plays such a
    flip as a spin the long way round)."""
    by_bone: dict = {}
    for fc in compat.channels_for(obj, action).fcurves:
        if fc.data_path.endswith(".rotation_quaternion"):
            by_bone.setdefault(fc.data_path, {})[fc.array_index] = read_keys(fc)[:, 1]
    # Whole quaternions only: all four components keyed on the same number of keys.
    values = {path: {"rotation_quaternion": np.stack([comps[i] for i in range(4)], -1)}
              for path, comps in by_bone.items() if len(comps) == 4 and len({len(c) for c in comps.values()}) == 1}
    return value_flips(values)
