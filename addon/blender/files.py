"""Files: opening inputs (.blend or .bvh), bringing in actions from other files, saving results safely."""
from __future__ import annotations

import contextlib
import os
import re
import tempfile
from pathlib import Path

import bpy

from ..core.errors import InputError
from . import read
from .armature import owner_armature
from .read import ActionRef


def open_input(path, bvh_scale: float = 1.0) -> list:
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
        import_bvh(path, bvh_scale)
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
    """Save the current file to ``path`` (checked by ``check_output``) through a temporary file and a rename."""
    path = Path(path).resolve()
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


def check_output(output, inputs, in_place: bool = False) -> Path:
    """``output`` must be a .blend in an existing folder, and not an input unless ``in_place``."""
    out = Path(output)
    if out.suffix.lower() != ".blend":
        raise InputError(f"-o must be a .blend file, got {out.name}")
    if not out.resolve().parent.is_dir():
        raise InputError(f"output folder does not exist: {out.resolve().parent}")
    if any(out.resolve() == Path(p).resolve() for p in inputs) and not in_place:
        raise InputError("-o is the input file: pass --in-place to overwrite it")
    return out


def _first_line(exc):
    text = str(exc).strip().splitlines()
    line = text[-1] if text else type(exc).__name__
    return line[len("Error: "):] if line.startswith("Error: ") else line


def bvh_fps(path):
    """Frames per second from a BVH file's ``Frame Time:`` line."""
    with open(path, "r", errors="replace") as fh:
        for line in fh:
            if line.strip().lower().startswith("frame time:"):
                dt = float(line.split(":", 1)[1])
                if dt > 0:
                    return 1.0 / dt
    raise InputError(f"{Path(path).name}: no valid 'Frame Time:' line")


def load_action_file(path, action_name, bvh_scale):
    """Bring an action of another file (and the armature it plays on) into this one.

    Returns (action, armature object, fps, temporary IDs to remove afterwards).
    """
    if not path.is_file():
        raise InputError(f"file not found: {path}")
    if bpy.data.filepath and path.resolve() == Path(bpy.data.filepath).resolve():
        # The file being edited (Blender cannot append from it): its actions are already here.
        if not action_name:
            raise InputError(f"{path.name} is the input file: name the action as {path.name}:ACTION")
        return read.find_action(action_name), None, None, []
    scene = bpy.context.scene
    if path.suffix.lower() == ".bvh":
        # The lower file's scene keeps its fps: the upper clip's rate comes from its frame time.
        arm = import_bvh(path, bvh_scale, update_scene=False)
        if arm.animation_data is None or arm.animation_data.action is None:
            remove_temporary([arm])
            raise InputError(f"{path.name}: the BVH importer made no animated armature")
        action = arm.animation_data.action
        action.name = action_name or action.name
        return action, arm, bvh_fps(path), [arm]
    with append_from(path) as (src, dst):
        if action_name and action_name not in src.actions:
            raise InputError(f"{path.name} has no action named {action_name!r}")
        dst.objects = list(src.objects)
        dst.scenes = list(src.scenes[:1])
        dst.actions = [action_name] if action_name else []
    objects = [o for o in dst.objects if o is not None]
    arms = [o for o in objects if o.type == "ARMATURE"]
    temp = objects + [s for s in dst.scenes if s is not None]
    fps = read.effective_fps(dst.scenes[0]) if dst.scenes and dst.scenes[0] is not None else None
    if action_name:
        action = dst.actions[0]  # the appended copy (renamed if this file has one of that name)
        owner = owner_armature(action, arms[0] if arms else None)
    else:
        animated = [o for o in arms if o.animation_data and o.animation_data.action]
        if len(animated) != 1:
            remove_temporary(temp)
            raise InputError(f"{path.name}: name the action as {path.name}:ACTION")
        owner, action = animated[0], animated[0].animation_data.action
    if owner is None:
        remove_temporary(temp)
        raise InputError(f"{path.name} has no armature for action {action.name!r}")
    scene.collection.objects.link(owner)
    bpy.context.view_layer.update()
    return action, owner, fps, temp


def remove_temporary(ids):
    """Delete temporary objects and scenes; their actions stay (with a fake user)."""
    for idb in ids:
        try:
            if isinstance(idb, bpy.types.Object):
                ad = idb.animation_data
                if ad and ad.action and not ad.action.use_fake_user:
                    ad.action.use_fake_user = True
                data = idb.data
                bpy.data.objects.remove(idb)
                if data is not None and data.users == 0:
                    if isinstance(data, bpy.types.Armature):
                        bpy.data.armatures.remove(data)
            elif isinstance(idb, bpy.types.Scene):
                bpy.data.scenes.remove(idb)
        except ReferenceError:
            pass


_ACTION_FILE = re.compile(r"^(?P<path>.+?\.(?:blend|bvh))(?::(?P<action>.+))?$", re.IGNORECASE)


class FileActions:
    """Resolves action options given on the command line: ``ACTION`` or ``FILE[:ACTION]``.

    Files are brought into the open file (``load_action_file``); the temporary
    objects and scenes this makes are removed on ``close`` (the actions stay, with a
    fake user). Use as a context manager.
    """

    def __init__(self, bvh_scale: float = 1.0):
        self.bvh_scale = bvh_scale
        self._temporary = []

    def __call__(self, text: str) -> ActionRef:
        m = _ACTION_FILE.match(text or "")
        if not m:
            return ActionRef(read.find_action(text))
        action, owner, fps, temporary = load_action_file(Path(m.group("path")), m.group("action"), self.bvh_scale)
        self._temporary += temporary
        return ActionRef(action, owner, fps)

    def close(self) -> None:
        remove_temporary(self._temporary)
        self._temporary = []

    def __enter__(self) -> "FileActions":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
