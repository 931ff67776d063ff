"""Files: opening inputs (.blend or .bvh), bringing in actions from other files, saving results safely."""
from __future__ import annotations

import contextlib
import errno
import math
import os
import re
import stat
import sys
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import IO, Any, TypeAlias

import bpy

from ..core import atomic
from ..core.errors import InputError
from . import armature, bvh, compat, importers, read
from .armature import owner_armature
from .importers import ImportOptions
from .read import ActionRef

# (action, the armature it plays on or None, its fps or None, temporary IDs to remove afterwards)
LoadedAction: TypeAlias = tuple[bpy.types.Action, bpy.types.Object | None, float | None, list[bpy.types.ID]]


def open_input(path: str | os.PathLike, bvh_scale: float = 1.0,
               import_options: ImportOptions | None = None) -> list[bpy.types.Object]:
    """Load a .blend (scripts disabled), or import a .bvh, .fbx, .glb or .gltf into an empty scene.

    Returns the armature objects of the scene. A .bvh sets the scene's fps from its frame
    time, as Blender's importer does with "Update Scene FPS"; an .fbx sets it where the file
    states its rate; glTF keys land on the scene's frames at its rate (``importers``).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"input file not found: {path}")
    suffix = path.suffix.lower()
    if suffix == ".blend":
        _check_readable_version(path)
        try:
            with blender_output_ended(), pose_as_saved():
                bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False, use_scripts=False)
        except RuntimeError as exc:
            raise InputError(f"cannot open {path}: {_first_line(exc)}") from None
    elif suffix == ".bvh":
        bvh_fps(path)       # a file that is no BVH, or has no usable frame time, is refused before importing
        check_bvh_scale(bvh_scale)
        bpy.ops.wm.read_factory_settings(use_empty=True)
        import_bvh(path, bvh_scale)
    elif importers.kind_of(path) is not None:
        (import_options or ImportOptions()).check()
        bpy.ops.wm.read_factory_settings(use_empty=True)
        with blender_output_ended():
            importers.import_motion(path, import_options or ImportOptions())
    else:
        raise InputError(f"{path.name}: expected a .blend, .bvh, .fbx, .glb or .gltf file")
    return armatures()


_POSE_CHANNELS = ("location", "rotation_quaternion", "rotation_euler", "rotation_axis_angle", "scale")


@contextlib.contextmanager
def pose_as_saved() -> Iterator[None]:
    """Around opening a .blend: the armatures' pose bones keep the values the file stores (the
    pose as saved, e.g. one the user posed and did not key: freeze's Current Pose). Blender
    evaluates the animation right after loading, over the keyed channels; a load_post handler
    (which runs before that) reads them, and they are put back once the file is open."""
    saved: dict[tuple[str, str], dict[str, tuple]] = {}

    @bpy.app.handlers.persistent        # a plain handler is dropped when the file loads
    def read_pose(*_args: Any) -> None:
        for ob in bpy.data.objects:
            if ob.type == "ARMATURE" and ob.pose is not None and ob.library is None:
                for pb in ob.pose.bones:
                    saved[ob.name, pb.name] = {p: tuple(getattr(pb, p)) for p in _POSE_CHANNELS}

    bpy.app.handlers.load_post.append(read_pose)
    try:
        yield
    finally:
        bpy.app.handlers.load_post.remove(read_pose)
    for (ob_name, bone), values in saved.items():
        pb = bpy.data.objects[ob_name].pose.bones[bone]
        for prop, value in values.items():
            setattr(pb, prop, value)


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


_ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"   # a compressed .blend (Blender 3.0+) starts with a Zstandard frame


def _check_readable_version(path: str | os.PathLike) -> None:
    """Blender 5.0 changed the file header; versions before 4.5 cannot read such files (compressed
    or not: a compressed file's header is read from the start of its first Zstandard frame)."""
    with open(path, "rb") as fh:
        head = fh.read(9)
        if head.startswith(_ZSTD_MAGIC):
            fh.seek(0)
            head = _zstd_head(fh, 9)
    if head == b"BLENDER17" and bpy.app.version < (4, 5, 0):
        raise InputError(f"cannot open {path}: it was saved by Blender 5.0 or newer, which "
                         f"Blender {bpy.app.version_string} cannot read (it needs Blender 4.5 or newer)")


def _zstd_head(fh: IO[bytes], size: int) -> bytes:
    """The first ``size`` bytes of a Zstandard stream (b"" when it cannot be read)."""
    try:
        import zstandard   # bundled with Blender (and the bpy module)
        reader = zstandard.ZstdDecompressor().stream_reader(fh)
        return reader.read(size)
    except Exception:  # noqa: BLE001 - no header found: Blender itself says what is wrong
        return b""


def import_bvh(path: str | os.PathLike, scale: float = 1.0, rotate_mode: str = "NATIVE",
               update_scene: bool = True) -> bpy.types.Object:
    """Import as Blender's BVH importer does; returns the armature.

    ``update_scene`` sets the scene's fps and frame range from the file (one key per
    BVH frame either way). Most files take ``bvh.import_motion`` (Blender's importer with its
    per-frame loop in numpy); the others go through ``import_anim.bvh`` itself.
    """
    check_bvh_scale(scale)
    with blender_output_ended():
        fast = bvh.import_motion(path, scale, rotate_mode, update_scene)
    if fast is not None:
        bpy.context.view_layer.update()
        return fast
    before = set(bpy.data.objects)
    try:
        with blender_output_ended():
            bpy.ops.import_anim.bvh(filepath=str(path), global_scale=float(scale), rotate_mode=rotate_mode,
                                    update_scene_fps=update_scene, update_scene_duration=update_scene)
    except RuntimeError as exc:
        raise InputError(f"cannot import {Path(path).name}: {_first_line(exc)}") from None
    new = [o for o in bpy.data.objects if o not in before and o.type == "ARMATURE"]
    if not new:
        raise InputError(f"{Path(path).name}: the BVH importer made no armature")
    bpy.context.view_layer.update()
    return new[0]


def open_armature(path: str | os.PathLike, bvh_scale: float = 1.0, name: str | None = None,
                  import_options: ImportOptions | None = None) -> bpy.types.Object:
    """Open (or import) ``path`` and pick its armature (``name``, or the only one)."""
    open_input(path, bvh_scale, import_options)
    return pick_armature(name)


def armatures() -> list[bpy.types.Object]:
    """The file's armature objects."""
    return [o for o in bpy.data.objects if o.type == "ARMATURE"]


def pick_armature(name: str | None = None) -> bpy.types.Object:
    """The armature object ``name``, or the file's only armature (else an InputError; ``armature.pick_armature``)."""
    return armature.pick_armature(name, armatures())


class OutputError(InputError, OSError, RuntimeError):
    """Writing an output failed (full disk, no permission): an InputError (one line, nothing written)
    that is still the OSError / RuntimeError the failure was."""


def save_atomically(path: str | os.PathLike) -> None:
    """Save the current file to ``path`` (checked by ``check_output``) through a temporary file and a rename.

    An existing ``path`` keeps its mode and (as root) its owner. A failure (Blender's save, a full
    disk, the rename) leaves ``path`` as it was and no temporary file: an ``OutputError`` naming the cause.
    """
    def save(tmp: str) -> None:
        try:
            with blender_output_ended():
                bpy.ops.wm.save_as_mainfile(filepath=tmp, copy=True, compress=False)
        except RuntimeError as exc:
            raise _save_error(Path(tmp).parent, exc) from None
        if os.path.getsize(tmp) == 0:       # Blender reported nothing, but wrote nothing either
            raise OSError(errno.EIO, "the file came out empty")

    _write_atomically(path, save, ".blend")


def _save_error(folder: Path, exc: RuntimeError) -> BaseException:
    """Blender's failed save says only what errno last held ("Inappropriate ioctl for device"), and
    removes what it wrote, so the disk looks free again: a folder with less room than the keys alone
    take, or in which a file of twice that (and PROBE_SLACK more, for meshes and images) cannot be
    written, is named as a full disk."""
    free, needed = _free_bytes(folder), _blend_size_lower_bound()
    if free is not None and free < needed:
        return OSError(errno.ENOSPC, f"the disk is full ({free // 1024} KB free, the file needs at least "
                                     f"{needed // 1024} KB)")
    if free is not None and _fills_up(folder, 2 * needed + PROBE_SLACK):
        return OSError(errno.ENOSPC, f"the disk is full ({free // 1024} KB free: the file did not fit)")
    return exc


PROBE_SLACK = 64 << 20      # bytes a .blend may hold besides its keys (meshes, images) for the probe


def _fills_up(folder: Path, size: int) -> bool:
    """Whether writing ``size`` bytes to a temporary file in ``folder`` runs out of room (the file is
    removed either way)."""
    chunk = b"\0" * (1 << 20)
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".motion-toolkit-probe-") as fh:
            for _ in range(0, size, len(chunk)):
                fh.write(chunk)
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as probe:
        return probe.errno in (errno.ENOSPC, errno.EDQUOT)
    return False


_KEY_BYTES = 72     # a key as a .blend stores it (a BezTriple): keys are most of a motion file


def _blend_size_lower_bound() -> int:
    return _KEY_BYTES * sum(len(fc.keyframe_points) for action in bpy.data.actions
                            for fc in compat.all_fcurves(action))


def write_atomically(path: str | os.PathLike, write: Callable[[IO[bytes]], object]) -> None:
    """Write ``path`` with ``write(binary file)`` through a temporary file in its folder and a rename
    (as ``save_atomically``): on any failure ``path`` is untouched and nothing is left behind."""
    def fill(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())

    _write_atomically(path, fill, Path(path).suffix)


def _write_atomically(path: str | os.PathLike, fill: Callable[[str], None], suffix: str) -> None:
    """``fill(temporary)``, then rename it over ``path``. Temporaries of ``path`` that a killed write
    left (their process is gone: ``core.atomic``), Blender's 100 MB ``...blend@`` among them, go first."""
    path = Path(path).resolve()
    atomic.stop_if_interrupted()
    atomic.remove_leftovers(path, dead_only=True)
    try:
        fd, tmp = tempfile.mkstemp(prefix=atomic.temporary_prefix(path), suffix=suffix, dir=path.parent)
    except OSError as exc:
        raise _write_error(path, exc) from None
    os.close(fd)
    try:
        fill(tmp)
        atomic.stop_if_interrupted()        # Ctrl+C during the save: the output stays as it was
        _copy_mode(path, tmp)
        os.replace(tmp, path)
    except (OSError, RuntimeError) as exc:
        raise _write_error(path, exc) from None
    finally:
        for leftover in atomic.temporaries_of(tmp):   # the save's own temporary and backup too
            if os.path.lexists(leftover):
                os.unlink(leftover)


def _copy_mode(path: Path, tmp: str) -> None:
    """Give the temporary file ``path``'s mode and owner (a new file: the mode the umask gives)."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        return
    os.chmod(tmp, stat.S_IMODE(st.st_mode))
    if hasattr(os, "chown") and os.geteuid() == 0:
        os.chown(tmp, st.st_uid, st.st_gid)


def _write_error(path: Path, exc: BaseException) -> OutputError:
    if isinstance(exc, OutputError):
        return exc
    if isinstance(exc, OSError) and exc.strerror:
        cause = exc.strerror
    else:
        # Blender's failed save says only what errno last held ("Error: Success", "... ioctl ..."):
        # the free space says more.
        cause = f"Blender's save failed ({_first_line(exc)})"
    free = _free_bytes(path.parent)
    if free is not None and free < _NEARLY_FULL and "No space left" not in cause and "disk is full" not in cause:
        cause += f"; the disk is full ({free // 1024} KB free)"
    return OutputError(f"cannot write {path}: {cause}")


_NEARLY_FULL = 1 << 20


def _free_bytes(folder: Path) -> int | None:
    try:
        st = os.statvfs(folder)
    except OSError:
        return None
    return st.f_bavail * st.f_frsize


_PATH_MAX = 1023    # Blender's FILE_MAX less its terminator: longer paths are cut


def check_output(output: str | os.PathLike, inputs: Iterable[str | os.PathLike], in_place: bool = False,
                 other_inputs: Mapping[str, Iterable[str | os.PathLike]] | None = None,
                 suffixes: tuple[str, ...] = (".blend",), flag: str = "-o") -> Path:
    """``output`` must be a file with one of ``suffixes`` that can be written in an existing folder,
    not ``inputs`` unless ``in_place``, and never one of ``other_inputs`` ({flag: files}: the files
    the options read, such as ``--upper FILE``)."""
    out = Path(output)
    if out.suffix.lower() not in suffixes:
        kinds = f"be a {suffixes[0]} file" if len(suffixes) == 1 else f"end in {' or '.join(suffixes)}"
        raise InputError(f"{flag} must {kinds}, got {out.name}")
    folder = out.absolute().parent.resolve()
    if not folder.is_dir():
        raise InputError(f"output folder does not exist: {folder}")
    name_max = _name_max(folder)
    if len(os.fsencode(out.name)) > name_max:
        raise InputError(f"{flag}: the file name is {len(os.fsencode(out.name))} bytes long, more than "
                         f"the {name_max} this file system allows")
    resolved = out.resolve()
    if len(str(resolved)) > _PATH_MAX:
        raise InputError(f"{flag}: the path is {len(str(resolved))} characters long, more than Blender's "
                         f"{_PATH_MAX}")
    if resolved.is_dir():
        raise InputError(f"{flag} {out} is a folder: give a file name")
    if resolved.exists() and not resolved.is_file():
        raise InputError(f"{flag} {out} is not a regular file")
    if _same_file(out, inputs) and not in_place:
        raise InputError(f"{flag} is the input file: pass --in-place to overwrite it")
    for option_flag, paths in (other_inputs or {}).items():
        if _same_file(out, paths):
            raise InputError(f"{flag} is an input file ({option_flag}): choose another output")
    if not os.access(folder, os.W_OK | os.X_OK) or not _writable_file_system(folder):
        raise InputError(f"cannot write {resolved}: the folder {folder} is not writable")
    return out


def _same_file(path: Path, others: Iterable[str | os.PathLike]) -> bool:
    """Is ``path`` one of ``others`` (spelt differently, through a link, or a hard link)?"""
    resolved = path.resolve()
    for other in others:
        other = Path(other)
        if resolved == other.resolve():
            return True
        with contextlib.suppress(OSError):
            if os.path.samefile(path, other):
                return True
    return False


def _name_max(folder: Path) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):
        return 255


def _writable_file_system(folder: Path) -> bool:
    """False where files cannot be made at all (``/proc``, ``/sys``, a read-only mount), even as root."""
    try:
        st = os.statvfs(folder)
    except OSError:
        return False
    return not st.f_flag & os.ST_RDONLY and not str(folder).startswith(("/proc", "/sys"))


def _first_line(exc: BaseException) -> str:
    """The cause in an error's text: its last line that is not Blender's "Location: ..." of the failure
    (an operator's Python traceback ends with the exception, then the location)."""
    lines = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()]
    lines = [ln for ln in lines if not ln.startswith("Location:")] or lines
    line = lines[-1] if lines else type(exc).__name__
    for prefix in ("Error: ", "Exception: ", "RuntimeError: ", "ValueError: "):
        if line.startswith(prefix):
            line = line[len(prefix):]
    return line or type(exc).__name__


def _flush_output() -> None:
    """Flush Python's and C's stdio buffers (Blender prints through C's)."""
    with contextlib.suppress(Exception):
        sys.stdout.flush()
        sys.stderr.flush()
    with contextlib.suppress(Exception):
        import ctypes
        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def blender_output_ended() -> Iterator[None]:
    """What Blender prints in the block (its reports end without a newline, long ones cut off) is
    passed on to stdout afterwards with its last line ended, so the next line starts a line of its
    own. When the block fails, it is dropped: the ``error: ...`` line made from the failure says
    the cause (Blender's dump is the operator's traceback)."""
    _flush_output()
    try:
        saved = (os.dup(1), os.dup(2))
        buf = tempfile.TemporaryFile()
    except OSError:
        yield
        return
    failed = False
    try:
        os.dup2(buf.fileno(), 1)
        os.dup2(buf.fileno(), 2)
        yield
    except BaseException:
        failed = True   # the caller's one-line error says why: Blender's dump (a traceback) is dropped
        raise
    finally:
        _flush_output()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)
        with buf:
            buf.seek(0)
            text = buf.read()
        if text and not failed:
            with contextlib.suppress(OSError):
                os.write(1, text if text.endswith(b"\n") else text + b"\n")


def check_bvh_scale(scale: float) -> float:
    """A BVH import scale Blender's importer takes (its ``global_scale`` is 0.0001..1000000)."""
    if not math.isfinite(scale) or not BVH_SCALE_MIN <= scale <= BVH_SCALE_MAX:
        raise InputError(f"--bvh-scale must be between {BVH_SCALE_MIN:g} and {BVH_SCALE_MAX:g}, got {scale:g}")
    return scale


BVH_SCALE_MIN, BVH_SCALE_MAX = 1e-4, 1e6


def bvh_fps(path: str | os.PathLike) -> float:
    """Frames per second from a BVH file's ``Frame Time:`` line; a file that does not start with
    ``HIERARCHY`` (what Blender's importer requires) is not a BVH file."""
    name = Path(path).name
    with open(path, "r", errors="replace") as fh:
        first = next((ln.strip() for ln in fh if ln.strip()), "")
        if (first.split() or [""])[0].lower() != "hierarchy":
            raise InputError(f"cannot import {name}: not a BVH file (it does not start with HIERARCHY)")
        for line in fh:
            if line.strip().lower().startswith("frame time:"):
                return _rate_from_frame_time(name, line.strip())
    raise InputError(f"cannot import {name}: no valid 'Frame Time:' line")


def _rate_from_frame_time(name: str, line: str) -> float:
    try:
        dt = float(line.split(":", 1)[1])
    except ValueError:
        dt = float("nan")
    if not math.isfinite(dt) or dt <= 0 or not math.isfinite(1.0 / dt):
        raise InputError(f"cannot import {name}: the frame time must be a positive number of seconds, got {line!r}")
    if 1.0 / dt > BVH_MAX_FPS:      # Blender's importer crashes on such rates: refused before importing
        raise InputError(f"cannot import {name}: the frame time {dt:g} s is {1.0 / dt:g} frames per second, "
                         f"more than {BVH_MAX_FPS:g}")
    return 1.0 / dt


BVH_MAX_FPS = 32767.0       # Blender's highest scene frame rate


def load_action_file(path: Path, action_name: str | None, bvh_scale: float,
                     import_options: ImportOptions | None = None) -> LoadedAction:
    """Bring an action of another file (and the armature it plays on) into this one.

    Returns (action, armature object, fps, temporary IDs to remove afterwards).
    """
    if not path.is_file():
        raise InputError(f"file not found: {path}")
    if bpy.data.filepath and path.resolve() == Path(bpy.data.filepath).resolve():
        return _action_of_open_file(path, action_name)
    if path.suffix.lower() == ".bvh":
        return _load_bvh_action(path, action_name, bvh_scale)
    if importers.kind_of(path) in ("fbx", "gltf"):
        return _import_action(path, action_name, import_options or ImportOptions())
    return _append_blend_action(path, action_name)


def _action_of_open_file(path: Path, action_name: str | None) -> LoadedAction:
    """The file being edited (Blender cannot append from it): its actions are already here. Without a
    name, the action of its only animated armature, as for any other file."""
    if action_name:
        return read.find_action(action_name), None, None, []
    animated = [o for o in armatures() if o.animation_data and o.animation_data.action]
    if len(animated) != 1:
        raise InputError(f"{path.name} is the input file: name the action as {path.name}:ACTION")
    return animated[0].animation_data.action, None, None, []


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


def _import_action(path: Path, action_name: str | None, options: ImportOptions) -> LoadedAction:
    """Import an .fbx or glTF file next to the open file's objects: its armature, the action (the
    one named, or the armature's) and the rate the importer gave it; the open scene keeps its own."""
    scene = bpy.context.scene
    kept = (scene.render.fps, scene.render.fps_base, scene.frame_start, scene.frame_end)
    before_actions = set(bpy.data.actions)
    try:
        with blender_output_ended():
            made = importers.import_motion(path, options)
        fps = read.effective_fps(scene)
    finally:
        scene.render.fps, scene.render.fps_base, scene.frame_start, scene.frame_end = kept
    new_actions = [a for a in bpy.data.actions if a not in before_actions]
    named = _named_as_in_file(new_actions, action_name)
    if action_name and not named:
        names = ", ".join(_as_in_file(a.name) for a in new_actions) or "none"   # before they are removed
        remove_temporary(made)
        raise InputError(f"{path.name} has no action named {action_name!r} (it has {names})")
    action, owner = _appended_action_and_owner(path, action_name, named, made, list(made))
    return action, owner, fps, list(made)


_RENAMED = re.compile(r"\.\d{3}(?=\||$)")    # Blender's ".001" when a name is taken (object or action)


def _as_in_file(name: str) -> str:
    """An imported action's name as the file has it (what ``info`` prints): without the ".001" Blender adds
    when the open file already has an action of that name, or an object of the armature's (FBX names its
    actions ``OBJECT|TAKE``)."""
    return _RENAMED.sub("", name)


def _named_as_in_file(actions: list[bpy.types.Action], name: str | None) -> list[bpy.types.Action]:
    """The imported action called ``name``: by its name here, else by the name the file has."""
    if not name:
        return []
    exact = [a for a in actions if a.name == name]
    return exact or [a for a in actions if _as_in_file(a.name) == _as_in_file(name)][:1]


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


def append_action(path: str | os.PathLike, action_name: str | None = None,
                  bvh_scale: float = 1.0) -> tuple[bpy.types.Action, bpy.types.Object | None]:
    """An action of another file brought in to stay, as File > Import or Append would: the action (with
    a fake user) and the armature it plays on, linked to this scene (its rest pose is what the action's
    rotations mean); a .blend's other objects and its scene are not kept. For the sidebar's file button."""
    action, owner, _fps, temporary = load_action_file(Path(path), action_name or None, bvh_scale)
    remove_temporary([t for t in temporary if t is not owner and not _is_import_result(t, owner)], keep=[action])
    return action, owner


def _is_import_result(idb: bpy.types.ID, owner: bpy.types.Object | None) -> bool:
    """Whether ``idb`` belongs with the armature an importer made (its meshes, parented to it)."""
    return owner is not None and isinstance(idb, bpy.types.Object) and idb.parent == owner


_ACTION_FILE = re.compile(r"^(?P<path>.+?\.(?:blend|bvh|fbx|glb|gltf))(?::(?P<action>.+))?$", re.IGNORECASE)


def action_option_file(text: str) -> Path | None:
    """The file an action option names (``FILE[:ACTION]``), or None for an action of the open file."""
    m = _ACTION_FILE.match(text or "")
    return Path(m.group("path")) if m else None


class FileActions:
    """Resolves action options given on the command line: ``ACTION`` or ``FILE[:ACTION]``.

    Files are brought into the open file (``load_action_file``); the temporary
    objects and scenes this makes are removed on ``close`` (the actions stay, with a
    fake user). Use as a context manager.
    """

    def __init__(self, bvh_scale: float = 1.0, import_options: ImportOptions | None = None) -> None:
        self.bvh_scale = bvh_scale
        self.import_options = import_options
        self._kept: list = []
        self._temporary: list[bpy.types.ID] = []

    def __call__(self, text: str) -> ActionRef:
        m = _ACTION_FILE.match(text or "")
        if not m:
            return ActionRef(read.find_action(text))
        action, owner, fps, temporary = load_action_file(Path(m.group("path")), m.group("action"), self.bvh_scale,
                                                         self.import_options)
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
