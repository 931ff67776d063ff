"""The CLI's commands over an opened file: ``info``, ``positions`` and every edit."""
from __future__ import annotations

import argparse
import io
from dataclasses import dataclass
from pathlib import Path

import bpy
import numpy as np

from ..blender import files
from ..blender.describe import describe_file
from ..blender.edits import EDITS, Edit, EditContext
from ..blender.positions import world_positions
from ..blender.read import find_action, read_action
from ..core.errors import InputError
from ..core.options import Options, fields, parse_frame_range
from .parser import import_options, options_from_args


@dataclass
class Result:
    text: str       # what is printed
    data: dict      # what --json prints


def run(args: argparse.Namespace) -> Result:
    """Run a parsed command: ``info``, ``positions`` or an edit of the registry."""
    if args.command == "info":
        return cmd_info(args)
    if args.command == "positions":
        return cmd_positions(args)
    return run_edit(next(e for e in EDITS if e.name == args.command), args)


def cmd_info(args: argparse.Namespace) -> Result:
    """``info``: the scene, armatures and actions of IN."""
    files.open_input(args.input, args.bvh_scale, import_options(args))
    data = describe_file(str(Path(args.input)))
    sc = data["scene"]
    lines = [f"{data['file']}: scene {sc['name']!r} at {sc['effective_fps']:.6g} fps, "
             f"frames {sc['frame_start']}..{sc['frame_end']}"]
    for a in data["armatures"]:
        lines.append(f"armature {a['name']!r}{_origin(a)}: {len(a['bones'])} bones, action {a['action']!r}, "
                     f"rotation modes {a['rotation_modes']}")
    for a in data["actions"]:
        lines.append(f"action {a['name']!r}{_origin(a)}: frames {a['frame_range'][0]:g}..{a['frame_range'][1]:g}, "
                     f"{a['fcurves']} F-curves on {a['bones']} bones, {a['keys']} keys, channels {a['channels']}")
    return Result("\n".join(lines), data)


def _origin(described: dict) -> str:
    """" (linked from //lib.blend)" for a linked or overridden ID of ``info``, else ""."""
    return f" ({described['origin']})" if described.get("origin") else ""


def cmd_positions(args: argparse.Namespace) -> Result:
    """``positions``: every joint's world position at every frame of an action, to .npz or .csv
    (written atomically: an existing file is replaced only by a complete one)."""
    out = files.check_output(args.out, [args.input], suffixes=(".npz", ".csv"), flag="--out")
    frame_range = parse_frame_range(args.frames, "--frames") if args.frames else None
    ob = files.open_armature(args.input, args.bvh_scale, args.armature, import_options(args))
    read = read_action(ob, find_action(args.action), bpy.context.scene, frame_range)
    pos = world_positions(ob, read)
    joints = list(read.motion.skeleton.names)
    if out.suffix.lower() == ".npz":
        buf = io.BytesIO()     # in memory first: numpy's zip writer leaves its file half-closed when a write fails
        np.savez(buf, positions=pos, joints=np.array(joints), frames=read.frames)
        files.write_atomically(out, lambda fh: fh.write(buf.getbuffer()))
    else:
        header = "frame," + ",".join(f"{j}.{a}" for j in joints for a in "xyz")
        table = np.column_stack([read.frames, pos.reshape(len(pos), -1)])
        files.write_atomically(out, lambda fh: np.savetxt(fh, table, delimiter=",", header=header, comments="",
                                                          fmt="%.7g"))
    data = {"armature": ob.name, "action": read.action.name, "frames": len(read.frames),
            "frame_start": read.frame_start, "frame_end": read.frame_end, "joints": len(joints),
            "out": str(out), "warnings": read.warnings}
    text = "\n".join([f"warning: {w}" for w in read.warnings] +
                     [f"Wrote {out}: {len(joints)} joints x {len(read.frames)} frames of {read.action.name!r} "
                      f"({read.frame_start:g}..{read.frame_end:g})"])
    return Result(text, data)


def run_edit(edit: Edit, args: argparse.Namespace) -> Result:
    """Check the output, parse the options, open IN, run the edit, save OUT atomically.

    Every file the command reads is protected: OUT may be IN only with ``--in-place``, and is
    never a file an action option names (``--upper FILE[:ACTION]``, ``--to FILE``).
    """
    options = options_from_args(edit.options, args)
    files.check_output(args.output, [args.input], args.in_place, other_inputs=option_files(edit, options))
    ob = files.open_armature(args.input, args.bvh_scale, args.armature, import_options(args))
    why = edit.problem(ob, options)         # what greys the panel's button refuses here in the same words
    if why is not None:
        raise InputError(why)
    with files.FileActions(args.bvh_scale, import_options(args)) as resolve:
        result = edit(ob, options, EditContext(resolve=resolve))
    files.save_atomically(args.output)
    lines = [f"warning: {w}" for w in result.warnings] + [edit.describe(result), f"Saved {args.output}"]
    data = dict(result.to_json(), output=str(args.output), warnings=result.warnings, command=edit.name,
                options=options.to_json())
    return Result("\n".join(lines), data)


def option_files(edit: Edit, options: Options) -> dict[str, list[Path]]:
    """{flag: files} of the files the edit's action options name (``FILE[:ACTION]``)."""
    out: dict[str, list[Path]] = {}
    for f in fields(edit.options):
        if f.kind.holds_action and f.spec.cli is not None:
            path = files.action_option_file(getattr(options, f.name))
            if path is not None:
                out.setdefault(f.flag, []).append(path)
    return out
