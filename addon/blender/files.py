"""Opening inputs (.blend or .bvh) and saving results safely, for the CLI and batch jobs."""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

import bpy

from ..core.errors import InputError


def open_input(path, bvh_scale=1.0, bvh_rotate_mode="NATIVE"):
    """Load a .blend (scripts disabled) or import a .bvh into an empty scene.

    Returns the armature objects of the scene. A .bvh sets the scene's fps from
    its frame time, as Blender's importer does with "Update Scene FPS".
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"input file not found: {path}")
    suffix = path.suffix.lower()
    if suffix == ".blend":
        _check_readable_version(path)
        try:
            bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False, use_scripts=False)
        except RuntimeError as exc:
            raise InputError(f"cannot open {path}: {_first_line(exc)}") from None
    elif suffix == ".bvh":
        bpy.ops.wm.read_factory_settings(use_empty=True)
        import_bvh(path, bvh_scale, bvh_rotate_mode)
    else:
        raise InputError(f"{path.name}: expected a .blend or .bvh file")
    return armatures()


@contextlib.contextmanager
def append_from(path):
    """``bpy.data.libraries.load(path, link=False)`` with the checks of ``open_input``:
    a file this Blender cannot read, or no .blend at all, is an InputError."""
    _check_readable_version(path)
    try:
        with bpy.data.libraries.load(str(path), link=False) as (src, dst):
            yield src, dst
    except OSError as exc:
        raise InputError(f"cannot open {path}: {_first_line(exc)}") from None


def _check_readable_version(path):
    """Blender 5.0 changed the file header; versions before 4.5 cannot read such files."""
    with open(path, "rb") as fh:
        head = fh.read(9)
    if head == b"BLENDER17" and bpy.app.version < (4, 5, 0):
        raise InputError(f"cannot open {path}: it was saved by Blender 5.0 or newer, which "
                         f"Blender {bpy.app.version_string} cannot read")


def import_bvh(path, scale=1.0, rotate_mode="NATIVE", update_scene=True):
    """Import with Blender's BVH importer; returns the armature.

    ``update_scene`` sets the scene's fps and frame range from the file (one key per
    BVH frame either way).
    """
    before = set(bpy.data.objects)
    try:
        bpy.ops.import_anim.bvh(filepath=str(path), global_scale=float(scale), rotate_mode=rotate_mode,
                                update_scene_fps=update_scene, update_scene_duration=update_scene)
    except RuntimeError as exc:
        raise InputError(f"cannot import {Path(path).name}: {_first_line(exc)}") from None
    new = [o for o in bpy.data.objects if o not in before and o.type == "ARMATURE"]
    if not new:
        raise InputError(f"{Path(path).name}: the BVH importer made no armature")
    bpy.context.view_layer.update()
    return new[0]


def open_armature(path, bvh_scale=1.0, name=None):
    """Open (or import) ``path`` and pick its armature (``name``, or the only one)."""
    open_input(path, bvh_scale)
    return pick_armature(name)


def armatures():
    return [o for o in bpy.data.objects if o.type == "ARMATURE"]


def pick_armature(name=None):
    arms = armatures()
    if name is not None:
        ob = bpy.data.objects.get(name)
        if ob is None:
            raise InputError(f"no object named {name!r}")
        if ob.type != "ARMATURE":
            raise InputError(f"{name!r} is not an armature (it is a {ob.type.lower()})")
        return ob
    if not arms:
        raise InputError("the file has no armature")
    if len(arms) > 1:
        raise InputError(f"the file has {len(arms)} armatures ({', '.join(o.name for o in arms)}): "
                         "choose one with --armature")
    return arms[0]


def save_atomically(path):
    """Save the current file to ``path`` through a temporary file and a rename."""
    path = Path(path).resolve()
    if path.suffix.lower() != ".blend":
        raise InputError(f"output must be a .blend file, got {path.name}")
    if not path.parent.is_dir():
        raise InputError(f"output folder does not exist: {path.parent}")
    fd, tmp = tempfile.mkstemp(prefix="." + path.stem + "-", suffix=".blend", dir=path.parent)
    os.close(fd)
    try:
        bpy.ops.wm.save_as_mainfile(filepath=tmp, copy=True, compress=False)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    # Blender may leave a backup of the temporary name behind.
    if os.path.exists(tmp + "1"):
        os.unlink(tmp + "1")


def _first_line(exc):
    text = str(exc).strip().splitlines()
    line = text[-1] if text else type(exc).__name__
    return line[len("Error: "):] if line.startswith("Error: ") else line
