"""Motion files in, with Blender's own importers: BVH, FBX and glTF (.glb/.gltf).

Only the options that matter for animation are exposed, with defaults that keep the rig
as the file has it:

* BVH (``import_anim.bvh``): ``scale`` (global_scale), Blender's own rotation modes; the
  scene's fps and frame range from the file's frame time when ``update_scene``.
* FBX (``import_scene.fbx``): ``scale`` (global_scale), automatic bone orientation off
  (so bones keep the file's axes and the keys mean what they meant there), primary and
  secondary bone axes Y and X (Blender's), animation on, leaf bones kept. The armature
  object keeps the transform the file gives it (a Mixamo character: rotated 90 degrees
  about X and scaled 0.01, its armature space Y-up): every edit takes up and forward from
  the world. Where the file states its frame rate the importer sets the scene's.
* glTF (``import_scene.gltf``): Blender's bone heuristic ("BLENDER"); animation times are
  seconds in the file and land on the scene's frames at its current rate. A file with
  several animations gives one action each: ``--action`` names the one to edit.

A failure of the importer is an InputError whose message is the importer's own reason.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import bpy

from ..core.errors import InputError
from . import compat

SUFFIXES = {".bvh": "bvh", ".fbx": "fbx", ".glb": "gltf", ".gltf": "gltf"}
BONE_AXES = ("X", "Y", "Z", "-X", "-Y", "-Z")


@dataclass(frozen=True)
class ImportOptions:
    """How a motion file is imported (defaults: as the file has it)."""
    scale: float = 1.0                        # BVH and FBX global scale
    automatic_bone_orientation: bool = False  # FBX: let the importer re-orient bones
    primary_bone_axis: str = "Y"              # FBX
    secondary_bone_axis: str = "X"            # FBX

    def check(self) -> "ImportOptions":
        import math
        if not (math.isfinite(self.scale) and 1e-6 <= self.scale <= 1e6):
            raise InputError(f"the import scale must be between 1e-06 and 1e+06, got {self.scale:g}")
        for axis in (self.primary_bone_axis, self.secondary_bone_axis):
            if axis not in BONE_AXES:
                raise InputError(f"bone axes must be one of {', '.join(BONE_AXES)}, got {axis!r}")
        if self.primary_bone_axis.strip("-") == self.secondary_bone_axis.strip("-"):
            raise InputError("the primary and secondary bone axes must differ")
        return self


def kind_of(path: str | os.PathLike) -> str | None:
    """'bvh', 'fbx' or 'gltf' for a file this module imports, else None."""
    return SUFFIXES.get(Path(path).suffix.lower())


def import_motion(path: str | os.PathLike, options: ImportOptions = ImportOptions(),
                  update_scene: bool = True) -> list:
    """Import ``path`` into the current file; returns the armature objects it made."""
    path = Path(path)
    kind = kind_of(path)
    if kind is None:
        raise InputError(f"{path.name}: expected a .bvh, .fbx, .glb or .gltf file")
    options.check()
    before = set(bpy.data.objects)
    try:
        if kind == "bvh":
            bpy.ops.import_anim.bvh(filepath=str(path), global_scale=float(options.scale),
                                    update_scene_fps=update_scene, update_scene_duration=update_scene)
        elif kind == "fbx":
            with compat.fbx_importer_lights():
                bpy.ops.import_scene.fbx(filepath=str(path), global_scale=float(options.scale), use_anim=True,
                                         automatic_bone_orientation=options.automatic_bone_orientation,
                                         primary_bone_axis=options.primary_bone_axis,
                                         secondary_bone_axis=options.secondary_bone_axis, ignore_leaf_bones=False)
        else:
            bpy.ops.import_scene.gltf(filepath=str(path), bone_heuristic="BLENDER")
    except (RuntimeError, TypeError, ValueError, KeyError, AttributeError, IndexError, UnicodeDecodeError,
            OSError) as exc:
        raise InputError(f"cannot import {path.name}: {_reason(exc)}") from None
    made = [o for o in bpy.data.objects if o not in before and o.type == "ARMATURE"]
    if not made:
        raise InputError(f"{path.name}: the {kind.upper()} importer made no armature")
    bpy.context.view_layer.update()
    return made


def _reason(exc: BaseException) -> str:
    """The importer's own reason: the last meaningful line of its error (Blender prefixes 'Error: ')."""
    lines = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()]
    for line in reversed(lines):
        if line.startswith("Error:"):
            line = line[len("Error:"):].strip()
        if line and not line.startswith(("Location:", "File ", "Traceback")):
            return line
    return type(exc).__name__
