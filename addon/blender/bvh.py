"""Blender's BVH importer with its per-frame loop done in numpy (``addon.core.bvh``).

The hierarchy is parsed by Blender's own ``read_bvh`` (given the file up to the motion
rows) and the armature, action, slot, F-curves and axis conversion are made by Blender's
own ``bvh_node_dict2armature`` from one frame; the keys of every frame are then computed
in bulk and written with ``foreach_set``. The result is what ``bpy.ops.import_anim.bvh``
makes with the same options (bones, rolls, connections, rotation modes, curve paths,
groups, linear keys, scene rate and range), about 10x faster on long takes
(tests/blender/test_bvh_import.py compares the two on every shared mocap file and on
generated files).

Files the fast path does not take are left to Blender's operator (``import_motion``
returns None): quaternion rotation mode, joints with one or two of the three rotation
channels (Blender reads such files in its own way), motion rows that are not a regular
table of numbers, and no motion rows at all.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import bpy
import numpy as np
from bpy_extras.io_utils import axis_conversion

from ..core import bvh
from ..core.transforms import EULER_ORDERS
from . import compat

LINEAR = 1      # Keyframe.interpolation's enum value for 'LINEAR' (CONSTANT, LINEAR, BEZIER)


def _blender_importer() -> Any:
    """Blender's own importer module (``io_anim_bvh.import_bvh``, bundled with Blender)."""
    from io_anim_bvh import import_bvh
    return import_bvh


def _split_at_motion(path: str | os.PathLike) -> tuple[list[str], str] | None:
    """(the lines up to and including the two header lines after MOTION, the motion rows'
    text), read as Blender's importer reads the file; None when there is no MOTION line."""
    with open(path, "r") as fh:         # Blender's importer: the default encoding, universal newlines
        text = fh.read()
    lines = text.splitlines(keepends=True)
    kept, header_left, rest = [], None, None
    for i, line in enumerate(lines):
        words = line.split()
        if not words:
            continue
        kept.append(line)
        if header_left is not None:
            header_left -= 1
            if header_left == 0:
                rest = "".join(lines[i + 1:])
                break
        elif len(words) == 1 and words[0].lower() == "motion":
            header_left = 2             # "Frames: N" and "Frame Time: T", whatever they say
    return None if rest is None else (kept, rest)


def import_motion(path: str | os.PathLike, scale: float = 1.0, rotate_mode: str = "NATIVE",
                  update_scene: bool = True) -> bpy.types.Object | None:
    """Import ``path`` as ``import_anim.bvh`` does (``global_scale=scale``, the given rotation
    mode, Update Scene FPS and Duration when ``update_scene``, default axes, frame 1 on);
    None (nothing changed) when the file is one Blender's operator must read."""
    if rotate_mode != "NATIVE" and rotate_mode not in EULER_ORDERS:
        return None
    split = _split_at_motion(path)
    if split is None:
        return None
    importer = _blender_importer()
    try:
        nodes, frame_time, frame_count = _read_hierarchy(importer, split[0], rotate_mode, scale)
    except Exception:  # noqa: BLE001 - a malformed hierarchy: the operator reads it again and says why
        return None
    ordered = importer.sorted_nodes(nodes)
    if frame_time is None or not ordered or any(_partial_rotation(n) for n in ordered):
        return None
    rows = bvh.motion_rows(split[1], 1 + max(max(n.channels) for n in ordered))
    if rows is None:
        return None
    return _build(importer, Path(path), ordered, nodes, rows, frame_time, frame_count, scale, rotate_mode,
                  update_scene)


def _read_hierarchy(importer: Any, header: list[str], rotate_mode: str, scale: float) -> tuple[dict, Any, Any]:
    """Blender's ``read_bvh`` on the file's hierarchy and motion header alone."""
    fd, name = tempfile.mkstemp(prefix="motion-bvh-", suffix=".bvh")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.writelines(header)
        return importer.read_bvh(bpy.context, name, rotate_mode=rotate_mode, global_scale=scale)
    finally:
        os.unlink(name)


def _partial_rotation(node: Any) -> bool:
    return node.has_rot and -1 in node.channels[3:]


def _build(importer: Any, path: Path, ordered: list, nodes: dict, rows: np.ndarray, frame_time: float,
           frame_count: int | None, scale: float, rotate_mode: str, update_scene: bool) -> bpy.types.Object:
    """Blender's armature and action from the first frame, then every frame's keys in bulk."""
    context = bpy.context
    scene = context.scene
    frame_orig = scene.frame_current
    if update_scene:
        importer._update_scene_fps(context, _no_report, frame_time)
        importer._update_scene_duration(context, _no_report, frame_count, frame_time, 1, False)
    locations = {n.name: bvh.channel_values(rows, n.channels[bvh.POSITION]) * scale for n in ordered}
    degrees = {n.name: bvh.channel_values(rows, n.channels[bvh.ROTATION]) for n in ordered}
    for n in ordered:   # the importer's own table: a rest row, then the first frame
        n.anim_data = [(0.0,) * 6, (*locations[n.name][0], *np.radians(degrees[n.name][0]))]
    arm = importer.bvh_node_dict2armature(context, bpy.path.display_name_from_filepath(str(path)), nodes,
                                          frame_time, rotate_mode=rotate_mode, frame_start=1,
                                          global_matrix=axis_conversion(from_forward="-Z", from_up="Y").to_4x4(),
                                          use_fps_scale=False)
    curves = {(fc.data_path, fc.array_index): fc
              for fc in compat.all_fcurves(arm.animation_data.action)}
    frames = np.arange(1, len(rows) + 1, dtype=np.float64)
    for n in ordered:    # the importer keeps each bone's rest from before its axis conversion
        pose_bone, _bone, rest, _rest_inv = n.temp
        rest3 = np.array(rest, dtype=np.float64)[:3, :3]
        path_of = f'pose.bones["{bpy.utils.escape_identifier(pose_bone.name)}"].'
        if n.has_loc:
            values = bvh.local_locations(locations[n.name], np.array(n.rest_head_local), rest3)
            _set_keys(curves, path_of + "location", frames, values)
        if n.has_rot:
            values = bvh.local_eulers(degrees[n.name], n.rot_order_str, rest3, pose_bone.rotation_mode)
            _set_keys(curves, path_of + "rotation_euler", frames, values)
    scene.frame_set(frame_orig)
    return arm


def _set_keys(curves: dict, data_path: str, frames: np.ndarray, values: np.ndarray) -> None:
    """Give the one-key curves ``data_path`` [0..2] a linear key per frame."""
    for axis in range(values.shape[1]):
        points = curves[(data_path, axis)].keyframe_points
        points.add(len(frames) - len(points))
        points.foreach_set("co", np.column_stack([frames, values[:, axis]]).astype(np.float32).ravel())
        points.foreach_set("interpolation", np.full(len(frames), LINEAR, dtype=np.int32))


def _no_report(_kind: set[str], _message: str) -> None:
    """The importer's warnings (a zero frame time, no frame count) are refused or harmless here."""
