"""The F-curves of an action besides the bones' transforms: custom properties (``pose.bones["Hips"]["prop"]``,
``["prop"]`` on the object), B-Bone and other pose-bone properties, the object's own channels.

The reader reads only the bones' location, rotation and scale, as the pose. What the
edits do with the other curves of the armature's slot:

* freeze and splice copy the source (splice: the lower) action and rewrite only the bone
  transforms they change, so these curves stay bit-identical; splice names the upper
  action's curves of the spliced bones it does not carry (``describe``);
* resample samples each one at its output times as Blender plays it (``resample``);
* transition writes the bones' transforms only and names the curves it leaves out.
"""
from __future__ import annotations

import re
from collections.abc import Sequence

import bpy
import numpy as np

from . import compat, read
from .channels import CHANNEL_SIZES, CONSTANT, bone_name_from_path
from .compat import Container
from .write import KeyWriter

_BONE_PREFIX = re.compile(r'^pose\.bones\["((?:[^"\\]|\\.)*)"\]')
LABEL_LIMIT = 8         # curves named in a warning; the rest are counted


def is_pose_channel(data_path: str) -> bool:
    """Whether the reader takes ``data_path`` as a bone transform (or warns about it as one)."""
    return bone_name_from_path(data_path)[1] in CHANNEL_SIZES


def bone_of(data_path: str) -> str | None:
    """The bone a ``pose.bones["name"]...`` path belongs to (custom properties included), or None."""
    m = _BONE_PREFIX.match(data_path)
    return bpy.utils.unescape_identifier(m.group(1)) if m else None


def other_fcurves(obj: bpy.types.Object, action: bpy.types.Action) -> list[bpy.types.FCurve]:
    """The F-curves of ``action`` that animate ``obj`` (its slot's) and are not bone transforms."""
    container = compat.channels_for(obj, action)
    if container is None:
        return []
    return [fc for fc in container.fcurves if not is_pose_channel(fc.data_path)]


def describe(fcurves: Sequence[bpy.types.FCurve], limit: int = LABEL_LIMIT) -> str:
    """The curves by path for a warning: 'pose.bones["Hips"]["prop"], pose.bones["Hips"].bbone_scalein[0, 1, 2]'
    (index 0 alone is the path alone), the first ``limit`` paths and how many more."""
    by_path: dict[str, list[int]] = {}
    for fc in fcurves:
        by_path.setdefault(fc.data_path, []).append(fc.array_index)
    labels = [p if idx == [0] else f"{p}[{', '.join(map(str, sorted(idx)))}]" for p, idx in by_path.items()]
    more = len(labels) - limit
    return ", ".join(labels[:limit]) + (f" and {more} more" if more > 0 else "")


def count(n: int) -> str:
    return f"{n} other F-curve{'s' * (n != 1)}"


def _plays_nothing(fcurve: bpy.types.FCurve, keys: np.ndarray) -> bool:
    """No keys and no modifiers: Blender skips the curve in playback (FCurve.evaluate would give 0)."""
    return len(keys) == 0 and len(fcurve.modifiers) == 0


def resample(fcurves: Sequence[bpy.types.FCurve], keys: Sequence[np.ndarray], source_frames: np.ndarray,
             container: Container, frames: np.ndarray) -> None:
    """Write every curve of ``fcurves`` (``keys``: each one's ``read.checked_keys``) into ``container`` as a new
    curve with the same data path, index, group, mute and extrapolation, keyed at ``frames`` with its
    values as Blender plays it at ``source_frames``.

    The keys are LINEAR, or CONSTANT where every source key is (a stepped property stays stepped
    between frames). A curve that plays nothing (no keys, no modifier) is copied empty, so the
    result does not set a value the source never set.
    """
    writer = KeyWriter(frames)
    stepped = np.full(len(frames), CONSTANT, np.uint8)
    for fc, co in zip(fcurves, keys):
        group = fc.group.name if fc.group is not None else ""
        if _plays_nothing(fc, co):
            new = compat.new_fcurve(container, fc.data_path, fc.array_index, group)
        else:
            new = writer.write(container, fc.data_path, fc.array_index, group,
                               read.sample_fcurve(fc, co, source_frames))
            if len(co) and np.all(read.read_interpolation(fc)[:-1] == CONSTANT):
                new.keyframe_points.foreach_set("interpolation", stepped)
        new.mute = fc.mute
        new.extrapolation = fc.extrapolation


def resample_warnings(action: bpy.types.Action, fcurves: Sequence[bpy.types.FCurve], keys: Sequence[np.ndarray],
                      first: float, last: float) -> list[str]:
    """What resampling the other curves of ``action`` over its frames ``first``..``last`` does not keep:
    modifiers (their effect is sampled, they are not copied) and keys outside those frames."""
    out = []
    modified = [fc for fc in fcurves if len(fc.modifiers)]
    if modified:
        out.append(f"resampled as they play, without their modifiers: {count(len(modified))} of {action.name!r} "
                   f"({describe(modified)})")
    outside = [fc for fc, co in zip(fcurves, keys)
               if len(co) and (co[0, 0] < first - 1e-4 or co[-1, 0] > last + 1e-4)]
    if outside:
        out.append(f"resampled over the bones' keys, frames {first:g}..{last:g}, only: {count(len(outside))} of "
                   f"{action.name!r} keyed outside them ({describe(outside)})")
    return out
