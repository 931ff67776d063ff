"""Terrain on Blender data: a copy of the action whose feet stand on a ground mesh, the legs by IK.

The ground is a mesh object of the file, or one of another .blend file (``FILE.blend[:OBJECT]``,
appended for the ray casts and removed again: the result does not carry it). Its evaluated mesh
(modifiers applied, when the object is in the scene) is put in world space into a
``mathutils.bvhtree.BVHTree``; a ray cast straight down (world -Z) from above the mesh at each
foot's end joint, on every frame, gives the first surface under it, whose height along the
armature's up (``armature_axes``: a Y-up rig's +Y) is what the core gets (``core.edits.terrain``).

Writing: the legs' rotation curves and the pelvis's location curves are rewritten on the action's
frames (``write.rewrite_changed``), every other curve is the source's, bit-identical.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import bpy
import numpy as np

from ...core import transforms as tf
from ...core.edit import Details
from ...core.edits import terrain as core
from ...core.edits.terrain import TerrainOptions
from ...core.errors import InputError
from .. import quality, read, write
from ..armature import armature_axes, metres_per_unit, require_armature
from .base import Edit, EditContext, Hint, Steps, new_result


@dataclass(frozen=True)
class TerrainDetails(Details):
    """Terrain's own --json keys."""
    ground: str                 # the mesh object walked on
    feet: list                  # the feet's end bones
    floor_m: float              # the recorded floor's world height (what flat ground at it changes nothing over)
    contacts: dict              # per foot: [[first, last] Blender frames] of its contact spans
    pelvis_m: list              # [lowest, highest] move of the pelvis along up (world metres)
    unreached_frames: list      # Blender frames where a foot could not reach its target (legs at the source's reach)
    low_swing_frames: list      # Blender frames where a swinging foot clears the ground by less than it did the floor
    off_ground_frames: int      # frames where a foot was over no ground (the recorded floor used)


def terrain_action(obj: bpy.types.Object, options: TerrainOptions, context: EditContext) -> Steps:
    require_armature(obj)
    scene = context.scene
    ground, loaded = ground_object(options.ground)
    ground_name = ground.name
    try:
        tree, top = _world_tree(ground)
    finally:
        _remove(loaded)
    src = read.open_action(obj, context.resolve(options.action).action, scene)
    feet = [_bone(obj, src.skeleton, b) for b in options.feet]
    source = src.read()
    up, _ = armature_axes(obj)
    plan = core.plan(source.motion, up, feet or None)
    heights = _heights(obj, tree, top, plan)
    yield context.mark("read", 0.3)
    out, report = core.terrain(plan, heights)
    yield context.mark("core", 0.6)
    new = write.rewrite_changed(obj, source, out, f"{src.action.name}_terrain")
    context.mark("write", 1.0)
    at = quality.analysis_frames(float(source.frames[0]), float(source.frames[-1]), src.fps)
    measured = quality.measure(obj, scene, src.action, new, at)
    details = _details(obj, ground_name, plan, report, source.frames)
    message = (f"{src.action.name} walks on {ground_name} as {new.name}: pelvis "
               f"{details.pelvis_m[0] * 100:+.1f}..{details.pelvis_m[1] * 100:+.1f} cm"
               + (f"; out of reach on {len(details.unreached_frames)} frames" if details.unreached_frames else ""))
    return new_result(obj, new, [src.action], source.frames, source.motion.fps, message, details, measured,
                      list(src.warnings) + _warnings(ground_name, report, source.frames))


def _frames_text(frames: np.ndarray) -> str:
    """'N frames (a..b)' of a non-empty array of frames."""
    return f"{len(frames)} frame{'s' if len(frames) != 1 else ''} ({frames[0]:g}..{frames[-1]:g})"


def _warnings(ground: str, report: core.TerrainReport, frames: np.ndarray) -> list[str]:
    """What a TD checks before using the result: feet beyond the mesh, legs out of reach, swings low."""
    out = []
    if report.off_ground.any():
        out.append(f"a foot is over no part of {ground!r} on {_frames_text(frames[report.off_ground])}: "
                   f"it stays at the recorded floor there (make the ground larger or move it under the walk)")
    if report.unreached.any():
        out.append(f"a leg cannot reach the ground on {_frames_text(frames[report.unreached])}: "
                   f"the foot stays above it there")
    if report.low_swing.any():
        out.append(f"a swinging foot passes closer to the ground than it did over the floor on "
                   f"{_frames_text(frames[report.low_swing])}")
    return out


def _details(obj: bpy.types.Object, ground: str, plan: core.TerrainPlan, report: core.TerrainReport,
             frames: np.ndarray) -> TerrainDetails:
    names = plan.motion.skeleton.names
    metres = metres_per_unit(obj)
    floor = float(tf.transform_points(np.array(obj.matrix_world), plan.contacts.floor * plan.up)[2])
    contacts = {names[f]: [[float(frames[a]), float(frames[b])] for a, b in spans]
                for f, spans in zip(plan.contacts.feet, plan.contacts.spans)}
    return TerrainDetails(ground, [names[f] for f in plan.contacts.feet], floor, contacts,
                          [float(report.pelvis.min() * metres), float(report.pelvis.max() * metres)],
                          [float(f) for f in frames[report.unreached]], [float(f) for f in frames[report.low_swing]],
                          int(report.off_ground.sum()))


def _bone(obj: bpy.types.Object, skeleton, name: str) -> int:
    if name not in skeleton:
        raise InputError(f"armature {obj.name!r} has no bone named {name!r} (--feet)")
    return skeleton.index(name)


# --------------------------------------------------------------------------- the ground

def ground_object(text: str) -> tuple[bpy.types.Object, list]:
    """(the ground mesh object, the objects appended from a file for it: removed after use)."""
    ob = bpy.data.objects.get(text)
    loaded = []
    if ob is None:
        path, name = _file_and_name(text)
        if path is None:
            raise InputError(f"no object named {text!r} to walk on (--ground takes a mesh of the file or "
                             "FILE.blend[:OBJECT])")
        ob, loaded = _append(path, name)
    why = not_a_ground(ob)
    if why:
        _remove(loaded)
        raise InputError(why)
    return ob, loaded


def not_a_ground(ob: bpy.types.Object) -> str | None:
    if ob.type != "MESH":
        kind = ob.type.lower().replace("_", " ")
        return f"the ground {ob.name!r} is not a mesh (it is {'an' if kind[0] in 'aeiou' else 'a'} {kind})"
    if not len(ob.data.polygons):
        return f"mesh {ob.name!r} has no faces to walk on"
    return None


def _file_and_name(text: str) -> tuple[str | None, str]:
    """(FILE.blend, OBJECT or '') of ``FILE.blend[:OBJECT]``, or (None, '') when the text names no .blend."""
    i = text.lower().rfind(".blend")
    if i < 0:
        return None, ""
    path, rest = text[:i + len(".blend")], text[i + len(".blend"):]
    if rest and not rest.startswith(":"):
        return None, ""
    if not os.path.isfile(path):
        raise InputError(f"ground file not found: {path}")
    return path, rest[1:]


def _append(path: str, name: str) -> tuple[bpy.types.Object, list]:
    """The object ``name`` of the file (or its only mesh object) appended, and every object appended
    (none when the file is the open one: its objects are used as they are)."""
    if bpy.data.filepath and os.path.exists(bpy.data.filepath) and os.path.samefile(path, bpy.data.filepath):
        found = [bpy.data.objects[name]] if name in bpy.data.objects else []
        return _one(path, name, found, [o.name for o in bpy.data.objects]), []
    try:
        with bpy.data.libraries.load(path, link=False) as (data_from, data_to):
            names = list(data_from.objects)
            data_to.objects = [name] if name in names else [] if name else names
    except (OSError, ValueError, RuntimeError) as e:
        raise InputError(f"cannot read the ground file {path}: {e}") from None
    loaded = [o for o in data_to.objects if o is not None]
    try:
        return _one(path, name, loaded, names), loaded
    except InputError:
        _remove(loaded)
        raise


def _one(path: str, name: str, found: list, names: list) -> bpy.types.Object:
    """The object named ``name`` among ``found`` (or the only mesh among them when no name is given)."""
    if name:
        if not found:
            raise InputError(f"{os.path.basename(path)} has no object named {name!r} (objects: "
                             f"{', '.join(names) or 'none'})")
        return found[0]
    meshes = [o for o in found if o.type == "MESH"]
    if len(meshes) != 1:
        raise InputError(f"{os.path.basename(path)} holds {len(meshes)} mesh objects: name one "
                         f"(--ground {os.path.basename(path)}:OBJECT)")
    return meshes[0]


def _remove(objects: list) -> None:
    for ob in objects:
        data = ob.data
        bpy.data.objects.remove(ob)
        if isinstance(data, bpy.types.Mesh) and data.users == 0:
            bpy.data.meshes.remove(data)


def _world_tree(ob: bpy.types.Object):
    """(BVHTree of the object's evaluated mesh in world space, the mesh's top along world Z)."""
    from mathutils.bvhtree import BVHTree
    depsgraph = bpy.context.evaluated_depsgraph_get()
    in_scene = ob.name in bpy.context.view_layer.objects
    evaluated = ob.evaluated_get(depsgraph) if in_scene else ob
    mesh = evaluated.to_mesh()
    try:
        co = np.empty(3 * len(mesh.vertices))
        mesh.vertices.foreach_get("co", co)
        world = tf.transform_points(np.array(ob.matrix_world), co.reshape(-1, 3))
        polygons = [tuple(p.vertices) for p in mesh.polygons]
    finally:
        evaluated.to_mesh_clear()
    return BVHTree.FromPolygons(world.tolist(), polygons), float(world[:, 2].max())


def _heights(obj: bpy.types.Object, tree, top: float, plan: core.TerrainPlan) -> np.ndarray:
    """(F, K) the ground's height along the armature's up under each probe point (NaN: no ground)."""
    matrix = np.array(obj.matrix_world)
    world = tf.transform_points(matrix, plan.probe_points())
    hits = np.full(world.shape, np.nan)
    down = (0.0, 0.0, -1.0)
    start = top + 1.0
    for index in np.ndindex(world.shape[:2]):
        x, y, _ = world[index]
        location = tree.ray_cast((x, y, start), down)[0]
        if location is not None:
            hits[index] = tuple(location)
    local = tf.transform_points(np.linalg.inv(matrix), hits)
    return local @ plan.up


def preflight(obj: bpy.types.Object, options: TerrainOptions) -> str | None:
    ob = bpy.data.objects.get(options.ground.strip()) if options.ground.strip() else None
    return not_a_ground(ob) if ob is not None else None


def hints(obj: bpy.types.Object, options: TerrainOptions) -> tuple[Hint, ...]:
    text = options.ground.strip()
    if not text or text in bpy.data.objects or ".blend" in text.lower():
        return ()
    return (Hint(f"no object named {text!r}: type a mesh's name or FILE.blend:OBJECT", "ground", "ERROR"),)


EDIT = Edit(core.SPEC, run=terrain_action, preflight=preflight, hints=hints)
