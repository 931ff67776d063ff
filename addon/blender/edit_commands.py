"""CLI commands that edit motion: resample, freeze, splice. Each writes OUT.blend atomically."""
from __future__ import annotations

import re
from fractions import Fraction
from pathlib import Path

import bpy
import numpy as np

from ..core import transforms as tf
from ..core.errors import InputError
from . import action_io, edit_actions, files


def add_parsers(sub, add_input, add_pick):
    r = sub.add_parser("resample", help="rebuild an action at another fps, duration or speed")
    add_input(r)
    add_pick(r)
    target = r.add_mutually_exclusive_group(required=True)
    target.add_argument("--fps", type=str, help="target frame rate: 30, 29.97 or 30000/1001")
    target.add_argument("--duration", type=float, metavar="S", help="target duration in seconds")
    target.add_argument("--factor", type=float, metavar="K", help="speed factor (2 = twice as fast)")
    r.add_argument("--method", choices=("slerp", "cubic"), default="slerp")
    r.add_argument("--lowpass", action="store_true", help="low-pass filter before downsampling")
    r.add_argument("--keep-scene-fps", action="store_true", help="leave the scene's fps and frame range alone")
    _add_output(r)

    f = sub.add_parser("freeze", help="hold bones at a constant rotation, or offset them")
    add_input(f)
    add_pick(f)
    f.add_argument("--bones", required=True, metavar="A,B", help="bone names, comma-separated")
    f.add_argument("--frame", type=float, metavar="N",
                   help="hold the pose at frame N (with --rest/--mean/--euler/--quat: the offset's reference)")
    value = f.add_mutually_exclusive_group()
    value.add_argument("--rest", action="store_true", help="hold the rest pose")
    value.add_argument("--mean", action="store_true", help="hold the mean over the range")
    value.add_argument("--euler", metavar="X,Y,Z[:ORDER]", help="hold a rotation in degrees (default XYZ)")
    value.add_argument("--quat", metavar="W,X,Y,Z", help="hold a quaternion")
    f.add_argument("--space", choices=("local", "world"), default="local")
    f.add_argument("--range", metavar="A:B", help="frames to freeze (default: all)")
    f.add_argument("--blend", type=float, default=0.0, metavar="N", help="blend-in and blend-out frames")
    f.add_argument("--offset", action="store_true", help="add a constant offset instead of holding")
    f.add_argument("--children", action="store_true", help="also freeze the bones' children")
    _add_output(f)

    s = sub.add_parser("splice", help="splice the upper body of one action onto another")
    add_input(s)
    s.add_argument("--armature", metavar="A", help="armature object (implied when there is one)")
    s.add_argument("--upper", required=True, metavar="ACTION|FILE[:ACTION]", help="upper-body action")
    s.add_argument("--lower", metavar="ACTION", help="lower-body action (default: the armature's)")
    s.add_argument("--root-bone", metavar="B", help="splice root (default: the lowest joint above the legs)")
    s.add_argument("--weight", type=float, default=1.0, metavar="W", help="blend weight 0..1 (default 1)")
    s.add_argument("--space", choices=("local", "heading", "world"), default="local")
    s.add_argument("--time", choices=("hold", "loop", "fit"), default="hold")
    s.add_argument("--offset", type=float, default=0.0, metavar="FRAMES", help="start the upper motion later")
    _add_output(s)


def _add_output(p):
    p.add_argument("-o", "--output", required=True, metavar="OUT.blend", help="output file")
    p.add_argument("--in-place", action="store_true", help="allow OUT to be IN")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _check_output(args):
    out = Path(args.output)
    if out.suffix.lower() != ".blend":
        raise InputError(f"-o must be a .blend file, got {out.name}")
    if not out.resolve().parent.is_dir():
        raise InputError(f"output folder does not exist: {out.resolve().parent}")
    if out.resolve() == Path(args.input).resolve() and not args.in_place:
        raise InputError("-o is the input file: pass --in-place to overwrite it")
    return out


def parse_fps(text):
    try:
        value = float(Fraction(text.strip())) if "/" in text else float(text)
    except (ValueError, ZeroDivisionError):
        raise InputError(f"--fps expects a number like 30, 29.97 or 30000/1001, got {text!r}") from None
    if not np.isfinite(value) or value <= 0:
        raise InputError(f"--fps must be positive, got {text}")
    return value


def _numbers(text, n, flag):
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) != n:
        raise InputError(f"{flag} expects {n} comma-separated numbers, got {text!r}")
    return np.array(vals)


def parse_rotation(args):
    """(value kind, quaternion or None) from the freeze value flags."""
    if args.euler:
        angles, _, order = args.euler.partition(":")
        order = (order or "XYZ").upper()
        if order not in tf.EULER_ORDERS:
            raise InputError(f"--euler order must be one of {', '.join(tf.EULER_ORDERS)}, got {order!r}")
        return "custom", tf.euler_to_quat(np.radians(_numbers(angles, 3, "--euler")), order)
    if args.quat:
        q = _numbers(args.quat, 4, "--quat")
        if np.linalg.norm(q) == 0:
            raise InputError("--quat must not be all zeros")
        return "custom", q / np.linalg.norm(q)
    if args.rest:
        return "rest", None
    if args.mean:
        return "mean", None
    if args.frame is None:
        raise InputError("choose what to hold: --frame N, --rest, --mean, --euler X,Y,Z or --quat W,X,Y,Z")
    return "frame", None


def _finish(args, result):
    files.save_atomically(args.output)
    lines = [f"warning: {w}" for w in result.warnings] + [result.message, f"Saved {args.output}"]
    data = dict(result.data, output=str(args.output), warnings=result.warnings)
    from .commands import Result
    return Result("\n".join(lines), data)


def cmd_resample(args):
    _check_output(args)
    fps = parse_fps(args.fps) if args.fps is not None else None
    ob = files.open_armature(args.input, args.bvh_scale, args.armature)
    action = action_io.find_action(args.action)
    result = edit_actions.resample_action(ob, action, fps=fps, duration=args.duration, factor=args.factor,
                                          method=args.method, lowpass=args.lowpass,
                                          set_scene=not args.keep_scene_fps)
    return _finish(args, result)


def cmd_freeze(args):
    _check_output(args)
    value, rotation = parse_rotation(args)
    if args.offset and value == "frame":
        raise InputError("--offset needs a target: --rest, --mean, --euler or --quat (and --frame as reference)")
    bones = [b.strip() for b in args.bones.split(",") if b.strip()]
    if not bones:
        raise InputError("--bones needs at least one bone name")
    frame_range = None
    if args.range:
        from .commands import parse_frame_range
        frame_range = parse_frame_range(args.range)
    ob = files.open_armature(args.input, args.bvh_scale, args.armature)
    action = action_io.find_action(args.action)
    result = edit_actions.freeze_bones(ob, bones, action, value=value, frame=args.frame, rotation=rotation,
                                       space=args.space.upper(), frame_range=frame_range, blend=args.blend,
                                       offset=args.offset, children=args.children)
    return _finish(args, result)


_UPPER_FILE = re.compile(r"^(?P<path>.+?\.(?:blend|bvh))(?::(?P<action>.+))?$", re.IGNORECASE)


def cmd_splice(args):
    _check_output(args)
    ob = files.open_armature(args.input, args.bvh_scale, args.armature)
    lower = action_io.find_action(args.lower)
    m = _UPPER_FILE.match(args.upper)
    upper_obj = upper_fps = None
    cleanup = []
    try:
        if m:
            upper_action, upper_obj, upper_fps, cleanup = _load_upper(Path(m.group("path")), m.group("action"),
                                                                       args.bvh_scale)
        else:
            upper_action = action_io.find_action(args.upper)
        result = edit_actions.splice_actions(ob, upper_action, upper_obj, lower, root=args.root_bone,
                                             weight=args.weight, space=args.space.upper(), timing=args.time,
                                             offset=args.offset, upper_fps=upper_fps)
    finally:
        _remove(cleanup)
    return _finish(args, result)


def bvh_fps(path):
    """Frames per second from a BVH file's ``Frame Time:`` line."""
    with open(path, "r", errors="replace") as fh:
        for line in fh:
            if line.strip().lower().startswith("frame time:"):
                dt = float(line.split(":", 1)[1])
                if dt > 0:
                    return 1.0 / dt
    raise InputError(f"{Path(path).name}: no valid 'Frame Time:' line")


def _load_upper(path, action_name, bvh_scale):
    """Bring the upper-body action (and the armature it plays on) into this file.

    Returns (action, armature object, fps, temporary IDs to remove afterwards).
    """
    if not path.is_file():
        raise InputError(f"upper-body file not found: {path}")
    if bpy.data.filepath and path.resolve() == Path(bpy.data.filepath).resolve():
        # The file being edited (Blender cannot append from it): its actions are already here.
        if not action_name:
            raise InputError(f"{path.name} is the input file: name the upper action as {path.name}:ACTION")
        return action_io.find_action(action_name), None, None, []
    scene = bpy.context.scene
    if path.suffix.lower() == ".bvh":
        # The lower file's scene keeps its fps: the upper clip's rate comes from its frame time.
        arm = files.import_bvh(path, bvh_scale, update_scene=False)
        if arm.animation_data is None or arm.animation_data.action is None:
            _remove([arm])
            raise InputError(f"{path.name}: the BVH importer made no animated armature")
        action = arm.animation_data.action
        action.name = action_name or action.name
        return action, arm, bvh_fps(path), [arm]
    with files.append_from(path) as (src, dst):
        if action_name and action_name not in src.actions:
            raise InputError(f"{path.name} has no action named {action_name!r}")
        dst.objects = list(src.objects)
        dst.scenes = list(src.scenes[:1])
        dst.actions = [action_name] if action_name else []
    objects = [o for o in dst.objects if o is not None]
    arms = [o for o in objects if o.type == "ARMATURE"]
    temp = objects + [s for s in dst.scenes if s is not None]
    fps = action_io.effective_fps(dst.scenes[0]) if dst.scenes and dst.scenes[0] is not None else None
    if action_name:
        action = dst.actions[0]  # the appended copy (renamed if this file has one of that name)
        owner = edit_actions.owner_armature(action, arms[0] if arms else None)
    else:
        animated = [o for o in arms if o.animation_data and o.animation_data.action]
        if len(animated) != 1:
            _remove(temp)
            raise InputError(f"{path.name}: name the upper action as {path.name}:ACTION")
        owner, action = animated[0], animated[0].animation_data.action
    if owner is None:
        _remove(temp)
        raise InputError(f"{path.name} has no armature for action {action.name!r}")
    scene.collection.objects.link(owner)
    bpy.context.view_layer.update()
    return action, owner, fps, temp


def _remove(ids):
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


COMMANDS = {"resample": cmd_resample, "freeze": cmd_freeze, "splice": cmd_splice}
