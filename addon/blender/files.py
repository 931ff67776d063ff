"""Files: opening inputs (.blend or .bvh), bringing in actions from other files, saving results safely."""
from __future__ import annotations

import contextlib
import math
import os
import re
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, TypeAlias

import bpy

from ..core.errors import InputError
from . import read
from .armature import not_an_armature, owner_armature
from .read import ActionRef

# (action, the armature it plays on or None, its fps or None, temporary IDs to remove afterwards)
LoadedAction: TypeAlias = tuple[bpy.types.Action, bpy.types.Object | None, float | None, list[bpy.types.ID]]


def open_input(path: str | os.PathLike, bvh_scale: float = 1.0) -> list[bpy.types.Object]:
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
def append_from(path: str | os.PathLike) -> Iterator[tuple[Any, Any]]:
    """``bpy.data.libraries.load(path, link=False)`` with the checks of ``open_input``:
    a file this Blender cannot read, or no .blend at all, is an InputError. Yields the
    (source, destination) data of ``libraries.load``."""
    _check_readable_version(path)
    try:
        with bpy.data.libraries.load(str(path), link=False) as (src, dst):
            yield src, dst
    except OSError as exc:
        raise InputError(f"cannot open {path}: {_first_line(exc)}") from None


def _check_readable_version(path: str | os.PathLike) -> None:
    """Blender 5.0 changed the file header; versions before 4.5 cannot read such files."""
    with open(path, "rb") as fh:
        head = fh.read(9)
    if head == b"BLENDER17" and bpy.app.version < (4, 5, 0):
        raise InputError(f"cannot open {path}: it was saved by Blender 5.0 or newer, which "
                         f"Blender {bpy.app.version_string} cannot read")


def import_bvh(path: str | os.PathLike, scale: float = 1.0, rotate_mode: str = "NATIVE",
               update_scene: bool = True) -> bpy.types.Object:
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


def open_armature(path: str | os.PathLike, bvh_scale: float = 1.0, name: str | None = None) -> bpy.types.Object:
    """Open (or import) ``path`` and pick its armature (``name``, or the only one)."""
    open_input(path, bvh_scale)
    return pick_armature(name)


def armatures() -> list[bpy.types.Object]:
    """The file's armature objects."""
    return [o for o in bpy.data.objects if o.type == "ARMATURE"]


def pick_armature(name: str | None = None) -> bpy.types.Object:
    """The armature object ``name``, or the file's only armature (else an InputError)."""
    arms = armatures()
    if name is not None:
        ob = bpy.data.objects.get(name)
        if ob is None:
            raise InputError(f"no object named {name!r}")
        if ob.type != "ARMATURE":
            raise not_an_armature(ob)
        return ob
    if not arms:
        raise InputError("the file has no armature")
    if len(arms) > 1:
        raise InputError(f"the file has {len(arms)} armatures ({', '.join(o.name for o in arms)}): "
                         "choose one with --armature")
    return arms[0]


def save_atomically(path: str | os.PathLike) -> None:
    """Save the current file to ``path`` (checked by ``check_output``) through a temporary file and a rename."""
    path = Path(path).resolve()
    fd, tmp = tempfile.mkstemp(prefix="." + path.stem + "-", suffix=".blend", dir=path.parent)
    os.close(fd)
    try:
        bpy.ops.wm.save_as_mainfile(filepath=tmp, copy=True, compress=False)
        os.replace(tmp, path)
    finally:
        # The temporary file, and the backup of it Blender may leave behind.
        for leftover in (tmp, tmp + "1"):
            if os.path.exists(leftover):
                os.unlink(leftover)


def check_output(output: str | os.PathLike, inputs: Iterable[str | os.PathLike], in_place: bool = False) -> Path:
    """``output`` must be a .blend in an existing folder, and not an input unless ``in_place``."""
    out = Path(output)
    if out.suffix.lower() != ".blend":
        raise InputError(f"-o must be a .blend file, got {out.name}")
    if not out.resolve().parent.is_dir():
        raise InputError(f"output folder does not exist: {out.resolve().parent}")
    if any(out.resolve() == Path(p).resolve() for p in inputs) and not in_place:
        raise InputError("-o is the input file: pass --in-place to overwrite it")
    return out


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    line = text[-1] if text else type(exc).__name__
    return line[len("Error: "):] if line.startswith("Error: ") else line


def bvh_fps(path: str | os.PathLike) -> float:
    """Frames per second from a BVH file's ``Frame Time:`` line."""
    with open(path, "r", errors="replace") as fh:
        for line in fh:
            if line.strip().lower().startswith("frame time:"):
                return _rate_from_frame_time(Path(path).name, line.strip())
    raise InputError(f"{Path(path).name}: no valid 'Frame Time:' line")


def _rate_from_frame_time(name: str, line: str) -> float:
    try:
        dt = float(line.split(":", 1)[1])
    except ValueError:
        dt = float("nan")
    if not math.isfinite(dt) or dt <= 0 or not math.isfinite(1.0 / dt):
        raise InputError(f"{name}: the frame time must be a positive number of seconds, got {line!r}")
    return 1.0 / dt


def load_action_file(path: Path, action_name: str | None, bvh_scale: float) -> LoadedAction:
    """Bring an action of another file (and the armature it plays on) into this one.

    Returns (action, armature object, fps, temporary IDs to remove afterwards).
    """
    if not path.is_file():
        raise InputError(f"file not found: {path}")
    if bpy.data.filepath and path.resolve() == Path(bpy.data.filepath).resolve():
        return _action_of_open_file(path, action_name)
    if path.suffix.lower() == ".bvh":
        return _load_bvh_action(path, action_name, bvh_scale)
    return _append_blend_action(path, action_name)


def _action_of_open_file(path: Path, action_name: str | None) -> LoadedAction:
    """The file being edited (Blender cannot append from it): its actions are already here."""
    if not action_name:
        raise InputError(f"{path.name} is the input file: name the action as {path.name}:ACTION")
    return read.find_action(action_name), None, None, []


def _load_bvh_action(path: Path, action_name: str | None, bvh_scale: float) -> LoadedAction:
    """Import a .bvh next to the open file's objects: its armature, action and frame rate."""
    # The open file's scene keeps its fps: the clip's rate comes from its frame time (read first,
    # so a bad one leaves nothing imported).
    fps = bvh_fps(path)
    arm = import_bvh(path, bvh_scale, update_scene=False)
    if arm.animation_data is None or arm.animation_data.action is None:
        remove_temporary([arm])
        raise InputError(f"{path.name}: the BVH importer made no animated armature")
    action = arm.animation_data.action
    action.name = action_name or action.name
    return action, arm, fps, [arm]


def _append_blend_action(path: Path, action_name: str | None) -> LoadedAction:
    """Append a .blend's objects, first scene and action (``action_name``, or its only
    animated armature's); the owning armature is linked to the current scene."""
    scene = bpy.context.scene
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
    action, owner = _appended_action_and_owner(path, action_name, dst.actions, arms, temp)
    scene.collection.objects.link(owner)
    bpy.context.view_layer.update()
    return action, owner, fps, temp


def _appended_action_and_owner(path: Path, action_name: str | None, appended_actions: list[bpy.types.Action],
                               arms: list[bpy.types.Object],
                               temp: list[bpy.types.ID]) -> tuple[bpy.types.Action, bpy.types.Object]:
    """The appended action and the armature it plays on; on failure ``temp`` is removed first."""
    if action_name:
        action = appended_actions[0]  # the appended copy (renamed if this file has one of that name)
        owner = owner_armature(action, arms[0] if arms else None, candidates=arms)
    else:
        animated = [o for o in arms if o.animation_data and o.animation_data.action]
        if len(animated) != 1:
            remove_temporary(temp)
            raise InputError(f"{path.name}: name the action as {path.name}:ACTION")
        owner, action = animated[0], animated[0].animation_data.action
    if owner is None:
        remove_temporary(temp)
        raise InputError(f"{path.name} has no armature for action {action.name!r}")
    return action, owner


def remove_temporary(ids: Iterable[bpy.types.ID], keep: Iterable[bpy.types.Action] = ()) -> None:
    """Delete temporary objects and scenes. The actions in ``keep`` (those asked for) stay, with a
    fake user so that saving keeps them; the temporary objects' other actions go with them."""
    keep = set(keep)
    for action in keep:
        action.use_fake_user = True
    dropped = set()
    for idb in ids:
        try:
            if isinstance(idb, bpy.types.Object):
                ad = idb.animation_data
                if ad and ad.action and ad.action not in keep:
                    dropped.add(ad.action)
                data = idb.data
                bpy.data.objects.remove(idb)
                if data is not None and data.users == 0:
                    if isinstance(data, bpy.types.Armature):
                        bpy.data.armatures.remove(data)
            elif isinstance(idb, bpy.types.Scene):
                bpy.data.scenes.remove(idb)
        except ReferenceError:
            pass
    for action in dropped:
        if action.users == 0 and not action.use_fake_user:
            bpy.data.actions.remove(action)


_ACTION_FILE = re.compile(r"^(?P<path>.+?\.(?:blend|bvh))(?::(?P<action>.+))?$", re.IGNORECASE)


class FileActions:
    """Resolves action options given on the command line: ``ACTION`` or ``FILE[:ACTION]``.

    Files are brought into the open file (``load_action_file``); the temporary
    objects and scenes this makes are removed on ``close`` (the actions stay, with a
    fake user). Use as a context manager.
    """

    def __init__(self, bvh_scale: float = 1.0) -> None:
        self.bvh_scale = bvh_scale
        self._kept: list = []
        self._temporary: list[bpy.types.ID] = []

    def __call__(self, text: str) -> ActionRef:
        m = _ACTION_FILE.match(text or "")
        if not m:
            return ActionRef(read.find_action(text))
        action, owner, fps, temporary = load_action_file(Path(m.group("path")), m.group("action"), self.bvh_scale)
        self._temporary += temporary
        self._kept.append(action)
        return ActionRef(action, owner, fps)

    def close(self) -> None:
        remove_temporary(self._temporary, keep=self._kept)
        self._temporary, self._kept = [], []

    def __enter__(self) -> "FileActions":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
