"""The CLI's commands: parse-free functions over an opened file, shared by every launcher."""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import bpy
import numpy as np

from ..core.errors import InputError
from . import action_io, compat, files
from .positions import world_positions


@dataclass
class Result:
    text: str
    data: dict


def run(args):
    return COMMANDS[args.command](args)


def parse_frame_range(text):
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise InputError(f"--frames expects A:B (two frame numbers), got {text!r}") from None
    if b < a:
        raise InputError(f"--frames {text}: the end is before the start")
    return a, b


# --------------------------------------------------------------------------- info

def cmd_info(args):
    files.open_input(args.input, args.bvh_scale)
    scene = bpy.context.scene
    data = {
        "file": str(Path(args.input)),
        "scene": {"name": scene.name, "fps": scene.render.fps, "fps_base": scene.render.fps_base,
                  "effective_fps": scene.render.fps / scene.render.fps_base,
                  "frame_start": scene.frame_start, "frame_end": scene.frame_end},
        "armatures": [_armature_info(ob) for ob in files.armatures()],
        "actions": [_action_info(a) for a in bpy.data.actions],
    }
    lines = [f"{data['file']}: scene {scene.name!r} at {data['scene']['effective_fps']:.6g} fps, "
             f"frames {scene.frame_start}..{scene.frame_end}"]
    for a in data["armatures"]:
        lines.append(f"armature {a['name']!r}: {len(a['bones'])} bones, action {a['action']!r}, "
                     f"rotation modes {a['rotation_modes']}")
    for a in data["actions"]:
        lines.append(f"action {a['name']!r}: frames {a['frame_range'][0]:g}..{a['frame_range'][1]:g}, "
                     f"{a['fcurves']} F-curves on {a['bones']} bones, {a['keys']} keys, channels {a['channels']}")
    return Result("\n".join(lines), data)


def _armature_info(ob):
    ad = ob.animation_data
    return {
        "name": ob.name,
        "bones": [b.name for b in ob.data.bones],
        "parents": [b.parent.name if b.parent else None for b in ob.data.bones],
        "action": ad.action.name if ad and ad.action else None,
        "slot": compat.slot_identifier(ob),
        "rotation_modes": dict(Counter(pb.rotation_mode for pb in ob.pose.bones)),
    }


def _action_info(action):
    curves = compat.all_fcurves(action)
    bones, channels = set(), Counter()
    for fc in curves:
        bone, prop = action_io.bone_name_from_path(fc.data_path)
        if bone is not None:
            bones.add(bone)
            channels[prop] += 1
        else:
            channels["object " + fc.data_path] += 1
    lo, hi = action.frame_range
    return {"name": action.name, "frame_range": [float(lo), float(hi)], "fcurves": len(curves),
            "bones": len(bones), "keys": sum(len(fc.keyframe_points) for fc in curves),
            "channels": dict(channels), "slots": compat.slot_names(action), "users": action.users,
            "fake_user": action.use_fake_user}


# --------------------------------------------------------------------------- positions

def read_input_motion(args):
    """Open IN, pick the armature and action, and read it."""
    ob = files.open_armature(args.input, args.bvh_scale, args.armature)
    action = action_io.find_action(args.action)
    frame_range = parse_frame_range(args.frames) if getattr(args, "frames", None) else None
    return ob, action_io.read_action(ob, action, bpy.context.scene, frame_range)


def cmd_positions(args):
    out = Path(args.out)
    if out.suffix.lower() not in (".npz", ".csv"):
        raise InputError(f"--out must end in .npz or .csv, got {out.name}")
    if not out.resolve().parent.is_dir():
        raise InputError(f"output folder does not exist: {out.resolve().parent}")
    ob, read = read_input_motion(args)
    pos = world_positions(ob, read)
    joints = list(read.motion.skeleton.names)
    if out.suffix.lower() == ".npz":
        np.savez(out, positions=pos, joints=np.array(joints), frames=read.frames)
    else:
        header = "frame," + ",".join(f"{j}.{a}" for j in joints for a in "xyz")
        table = np.column_stack([read.frames, pos.reshape(len(pos), -1)])
        np.savetxt(out, table, delimiter=",", header=header, comments="", fmt="%.7g")
    data = {"armature": ob.name, "action": read.action.name, "frames": len(read.frames),
            "frame_start": read.frame_start, "frame_end": read.frame_end, "joints": len(joints),
            "out": str(out), "warnings": read.warnings}
    text = "\n".join([f"warning: {w}" for w in read.warnings] +
                     [f"Wrote {out}: {len(joints)} joints x {len(read.frames)} frames of {read.action.name!r} "
                      f"({read.frame_start:g}..{read.frame_end:g})"])
    return Result(text, data)


COMMANDS = {"info": cmd_info, "positions": cmd_positions}


def add_edit_parsers(sub, add_input, add_pick):
    """Parsers of the edit commands (resample, freeze, splice); see edit_commands."""
    from . import edit_commands
    edit_commands.add_parsers(sub, add_input, add_pick)
    COMMANDS.update(edit_commands.COMMANDS)
