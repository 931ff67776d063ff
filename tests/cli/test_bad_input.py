"""Bad input to every command, table-driven: each case must exit 2 with exactly one ``error: ...``
line naming the problem, write no output, and leave every input byte-identical (issue 9).

The cases run in a few bpy processes (``addon.cli.main`` called in a loop, this file run as a
script), not one process per case: the whole table takes seconds, not minutes. The fixtures
(broken BVH files, actions a script left broken, ...) are made by one more such process.
"""
import hashlib
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
if __name__ != "__main__":
    from tests.conftest import _bpy
    pytestmark = [pytest.mark.skipif(_bpy is None, reason="the CLI needs the bpy module (run scripts/setup.sh)"),
                  pytest.mark.bpy_module, pytest.mark.slow]

SMALL_BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 1 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.04
0 0 0 0 0 0 0 0 0
0 0 0 10 0 0 5 0 0
0 0 0 20 0 0 10 0 0
"""


# ------------------------------------------------------------------------------------------- subprocesses

def _run_script(*args, timeout=600):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, str(Path(__file__).resolve()), *map(str, args)], capture_output=True,
                          text=True, env=env, cwd=REPO, timeout=timeout)
    if proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}: {proc.stderr[-3000:]}")
    return proc.stdout


def run_batch(cases, workers=2):
    """Run [(argv, ...)] cases in ``workers`` processes; returns {case id: result}."""
    chunks = [cases[i::workers] for i in range(workers)]
    paths = []
    for i, chunk in enumerate(chunks):
        path = Path(cases[0]["tmp"]) / f".cases-{i}.json"
        path.write_text(json.dumps(chunk))
        paths.append(path)
    with ThreadPoolExecutor(workers) as pool:
        outs = list(pool.map(lambda p: _run_script("run", p), paths))
    for p in paths:
        p.unlink()
    results = {}
    for out in outs:
        for line in out.splitlines():
            if line.startswith("{"):
                r = json.loads(line)
                results[r["id"]] = r
    return results


def digest(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# ------------------------------------------------------------------------------------------- inside bpy

def _capture_call(argv):
    """(exit status, stderr) of ``addon.cli.main(argv)``, with C-level output captured too."""
    import tempfile
    from addon.cli import main
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with tempfile.TemporaryFile() as err, tempfile.TemporaryFile() as out:
        os.dup2(out.fileno(), 1)
        os.dup2(err.fileno(), 2)
        try:
            rc = main(argv)
        except BaseException as exc:  # noqa: BLE001 - reported as a failed case
            rc = f"raised {type(exc).__name__}: {exc}"
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            try:
                import ctypes
                ctypes.CDLL(None).fflush(None)
            except OSError:
                pass
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
        err.seek(0)
        return rc, err.read().decode(errors="replace")


def _sha(path):
    return hashlib.sha256(open(path, "rb").read()).hexdigest() if os.path.isfile(path) else None


def _listing(folder):
    return sorted(os.listdir(folder)) if os.path.isdir(folder) else []


def run_cases(path):
    """Run the cases of a JSON file; print one JSON result a line."""
    for case in json.loads(Path(path).read_text()):
        watched = case["inputs"] + case["outputs"]
        before = {p: _sha(p) for p in watched}
        folders = sorted({os.path.dirname(os.path.abspath(p)) for p in case["outputs"]})
        listing = {f: _listing(f) for f in folders}
        rc, stderr = _capture_call(case["argv"])
        result = {"id": case["id"], "rc": rc, "stderr": stderr[-4000:],
                  "changed": [p for p in watched if _sha(p) != before[p]],
                  "listing_changed": [f for f in folders if _listing(f) != listing[f]]}
        print(json.dumps(result), flush=True)


def make_fixtures(folder, mocap):
    """The files the cases read, made with Blender's own API (not the add-on's writer)."""
    import shutil

    import bpy
    import numpy as np
    sys.path.insert(0, str(REPO))
    from addon.blender import compat
    from tests.builders import edit_armature

    folder, mocap = Path(folder), Path(mocap)
    shutil.copy(mocap / "fairmotion_sinusoidal.bvh", folder / "walk.bvh")
    (folder / "slow_walk.bvh").write_text((folder / "walk.bvh").read_text().replace(
        "Frame Time: 0.016666666666666666", "Frame Time: 10000"))      # 10000 s per frame
    shutil.copy(REPO / "sample_blends" / "humanoid_walk_wave.blend", folder / "humanoid.blend")
    bvh = {"small.bvh": SMALL_BVH,
           "negative_time.bvh": SMALL_BVH.replace("Frame Time: 0.04", "Frame Time: -0.04"),
           "zero_time.bvh": SMALL_BVH.replace("Frame Time: 0.04", "Frame Time: 0"),
           "word_time.bvh": SMALL_BVH.replace("Frame Time: 0.04", "Frame Time: fast"),
           "trailing_time.bvh": SMALL_BVH.replace("Frame Time: 0.04", "Frame Time: 0.04 seconds"),
           "no_time.bvh": SMALL_BVH.replace("Frame Time: 0.04\n", ""),
           "garbage.bvh": "this is not motion capture\n" * 50,
           "bad_offset.bvh": SMALL_BVH.replace("OFFSET 0 1 0", "OFFSET a b c", 1),
           "short_rows.bvh": SMALL_BVH.replace("0 0 0 10 0 0 5 0 0", "0 0 0 10") + "1 2\n" * 4000,
           "empty.bvh": "",
           "tiny_time.bvh": SMALL_BVH.replace("Frame Time: 0.04", "Frame Time: 1e-300")}
    for name, text in bvh.items():
        (folder / name).write_text(text)
    (folder / "garbage.blend").write_bytes(b"not a blend file at all" * 10)
    (folder / "empty.blend").write_bytes(b"")
    header50 = b"BLENDER17-01v0500" + b"\0" * 200
    (folder / "from50.blend").write_bytes(header50)
    import zstandard
    (folder / "from50_zstd.blend").write_bytes(zstandard.ZstdCompressor().compress(header50))
    (folder / "notes.txt").write_text("hello")
    (folder / "garbage.fbx").write_bytes(b"Kaydara FBX Binary  \x00 and then nothing")
    (folder / "garbage.glb").write_bytes(b"glTF\x02\x00\x00\x00 truncated")

    def rig_file(name, build):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        ob = edit_armature(bpy, "Rig", [("Root", None, (0, 0, 0), (0, 0, 1), 0.0, False),
                                        ("L,R", "Root", (0, 0, 1), (0, 0, 2), 0.0, True)])
        build(ob)
        bpy.ops.wm.save_as_mainfile(filepath=str(folder / name))

    def keyed(ob, frames=(1, 5, 10), update=True, modifier=False):
        action, bag = compat.new_action_for(ob, "Act")
        fc = compat.new_fcurve(bag, 'pose.bones["Root"].location', 0, "Root")
        if modifier:
            fc.modifiers.new("NOISE")
        if frames:
            fc.keyframe_points.add(len(frames))
            co = np.column_stack([np.asarray(frames, float), np.arange(len(frames), dtype=float)])
            fc.keyframe_points.foreach_set("co", co.ravel())
            if update:
                fc.update()
        fc2 = compat.new_fcurve(bag, 'pose.bones["L,R"].rotation_quaternion', 0, "L,R")
        if not modifier:
            fc2.keyframe_points.add(2)
            fc2.keyframe_points.foreach_set("co", [1.0, 1.0, 10.0, 1.0])
            fc2.update()
        return action

    rig_file("comma_bone.blend", lambda ob: keyed(ob))
    rig_file("unsorted.blend", lambda ob: keyed(ob, frames=(1, 10, 5), update=False))
    rig_file("modifier_only.blend", lambda ob: keyed(ob, frames=(), modifier=True))

    def empty_action(ob):
        action = bpy.data.actions.new("Empty")
        ad = ob.animation_data_create()
        ad.action = action
        if compat.HAS_SLOTS:
            ad.action_slot = action.slots.new(id_type="OBJECT", name=ob.name)
    rig_file("empty_action.blend", empty_action)

    def uneven_scale(ob):       # freeze item 14: the root scaled unevenly shears L,R
        action = keyed(ob)
        fc = compat.new_fcurve(compat.channels_for(ob, action), 'pose.bones["Root"].scale', 1, "Root")
        fc.keyframe_points.add(3)
        fc.keyframe_points.foreach_set("co", [1.0, 1.0, 5.0, 2.0, 10.0, 1.5])
        fc.update()
    rig_file("uneven_scale.blend", uneven_scale)

    def one_frame(ob):
        action, bag = compat.new_action_for(ob, "Pose")
        for path, bone in (('pose.bones["Root"].location', "Root"), ('pose.bones["L,R"].rotation_quaternion', "L,R")):
            fc = compat.new_fcurve(bag, path, 0, bone)
            fc.keyframe_points.add(1)
            fc.keyframe_points.foreach_set("co", [5.0, 1.0])
            fc.update()
    rig_file("one_frame.blend", one_frame)

    def keys_in_another_slot(ob):
        action = bpy.data.actions.new("Elsewhere")
        ad = ob.animation_data_create()
        ad.action = action
        ad.action_slot = action.slots.new(id_type="OBJECT", name=ob.name)
        other = action.slots.new(id_type="OBJECT", name="Other")
        strip = action.layers.new("Layer").strips.new(type="KEYFRAME")
        fc = strip.channelbag(other, ensure=True).fcurves.new('pose.bones["Root"].location', index=0)
        fc.keyframe_points.insert(1.0, 0.0)
    if compat.HAS_SLOTS:
        rig_file("other_slot.blend", keys_in_another_slot)

    def two_rigs(ob):
        keyed(ob)
        bpy.context.view_layer.update()
    rig_file("rig.blend", two_rigs)

    # Items 3 and 8: a rig linked from a library (shot_linked), its override (shot_override), NLA.
    from tests.blender.test_linked_and_nla import make_library, make_nla_file, make_shot
    lib = make_library(bpy, folder)
    for kind in ("linked", "override"):
        make_shot(bpy, folder, lib, kind)
    make_nla_file(bpy, folder, tweak=False)     # nla_only.blend: the motion only in a strip
    make_nla_file(bpy, folder, tweak=True)      # nla_tweak.blend: that strip in tweak mode


# ------------------------------------------------------------------------------------------- the table

def _version():
    return tuple(_bpy.app.version)


NO_FEET = "no feet found: the skeleton has no end bones near the bottom of the body (--feet)"


def cases_for(d, mocap):
    """[(argv, message, extra inputs)]: every case, over every command."""
    walk, hum, small = d / "walk.bvh", d / "humanoid.blend", d / "small.bvh"
    out, npz = d / "out" / "o.blend", d / "out" / "p.npz"
    edits = {"resample": ["--fps", "30"], "freeze": ["--bones", "child1", "--rest"],
             "splice": ["--upper", small], "transition": ["--to", small], "footlock": []}
    hum_edits = {"resample": ["--fps", "30"], "freeze": ["--bones", "LeftArm", "--rest"],
                 "splice": ["--upper", "Wave"], "transition": ["--to", "Wave"], "footlock": []}
    c = []

    def add(argv, message, inputs=()):
        c.append((list(map(str, argv)), message, [str(p) for p in inputs]))

    # Every command: files it cannot read.
    for cmd, opts in [("info", []), ("positions", ["--out", npz])] + [(k, v + ["-o", out]) for k, v in edits.items()]:
        add([cmd, d / "missing.bvh", *opts], "input file not found")
        add([cmd, d / "notes.txt", *opts], "expected a .blend, .bvh, .fbx, .glb or .gltf file")
        add([cmd, d / "garbage.bvh", *opts], "garbage.bvh: not a BVH file")
        add([cmd, d / "empty.bvh", *opts], "empty.bvh: not a BVH file")
        add([cmd, d / "negative_time.bvh", *opts], "Frame Time: -0.04")
        add([cmd, d / "zero_time.bvh", *opts], "Frame Time: 0")
        add([cmd, d / "word_time.bvh", *opts], "Frame Time: fast")
        add([cmd, d / "no_time.bvh", *opts], "no valid 'Frame Time:' line")
        add([cmd, d / "bad_offset.bvh", *opts], "could not convert string to float")
        add([cmd, d / "short_rows.bvh", *opts], "cannot import short_rows.bvh: IndexError")
        add([cmd, d / "garbage.blend", *opts], "cannot open")
        add([cmd, d / "garbage.fbx", *opts], "cannot import garbage.fbx")
        add([cmd, d / "garbage.glb", *opts], "cannot import garbage.glb")
        add([cmd, d / "garbage.fbx", "--fbx-bone-axes", "Y,-Y", *opts], "secondary bone axes must differ")
        add([cmd, d / "garbage.fbx", "--fbx-bone-axes", "-Z", *opts],      # (no '=' needed before a minus)
            "--fbx-bone-axes expects two axes, PRIMARY,SECONDARY (such as Y,X or -Z,X), got '-Z'")
        add([cmd, d / "garbage.fbx", "--fbx-scale", "0", *opts], "import scale must be between")
        add([cmd, d / "empty.blend", *opts], "cannot open")
        add([cmd, walk, "--bvh-scale", "0", *opts], "--bvh-scale must be between 0.0001 and 1e+06, got 0")
        add([cmd, walk, "--bvh-scale", "-1", *opts], "--bvh-scale must be between")
        add([cmd, walk, "--bvh-scale", "1e30", *opts], "got 1e+30")
        add([cmd, walk, "--bvh-scale", "nan", *opts], "--bvh-scale must be between")
        if _version() < (4, 5, 0):
            add([cmd, d / "from50.blend", *opts], "needs Blender 4.5 or newer")
            add([cmd, d / "from50_zstd.blend", *opts], "needs Blender 4.5 or newer")
        else:
            add([cmd, d / "from50_zstd.blend", *opts], "cannot open")
        # Actions a script left broken (every command that reads the action).
        rig_opts = ["--bones", "Root", "--rest", "-o", out] if cmd == "freeze" else opts
        for name, message in [("empty_action", "is empty: it has no F-curves"),
                              ("unsorted", "has keys out of order (key 2 at frame 5 comes after frame 10)"),
                              ("modifier_only", "has no keys on the bones")]:
            if cmd != "info":
                # The rig (two bones) has no legs: footlock's preflight says so before the action is read.
                add([cmd, d / f"{name}.blend", *rig_opts], NO_FEET if cmd == "footlock" else message)
        add([cmd, "--json"], "required: IN" if cmd == "info" else "required")

    # Every edit: outputs that cannot be, or must not be, written.
    (d / "out" / "folder.blend").mkdir(parents=True, exist_ok=True)
    for cmd, opts in edits.items():
        add([cmd, walk, *opts, "-o", d / "o.txt"], "-o must be a .blend file, got o.txt")
        add([cmd, walk, *opts, "-o", d / "nowhere" / "o.blend"], "output folder does not exist")
        add([cmd, walk, *opts, "-o", d / "out" / "folder.blend"], "is a folder")
        add([cmd, walk, *opts, "-o", "/proc/x.blend"], "cannot write /proc/x.blend")
        add([cmd, walk, *opts, "-o", d / "out" / ("n" * 250 + ".blend")], "more than the 255")
        add([cmd, hum, *hum_edits[cmd], "-o", hum], "-o is the input file: pass --in-place")
        add([cmd, hum, *hum_edits[cmd], "-o", d / "sub" / ".." / "humanoid.blend"], "pass --in-place")
        add([cmd, hum, *hum_edits[cmd], "--armature", "Nope", "-o", out], "no object named 'Nope'")
        add([cmd, hum, *hum_edits[cmd], "--bogus", "-o", out], "unrecognized arguments: --bogus")
        add([cmd, walk, *opts], "required: -o/--output")
    (d / "sub").mkdir(exist_ok=True)
    os.link(d / "humanoid.blend", d / "hardlink.blend") if not (d / "hardlink.blend").exists() else None
    add(["freeze", hum, "--bones", "LeftArm", "--rest", "-o", d / "hardlink.blend"], "pass --in-place")

    # Item 1: every input file is protected, --in-place or not.
    for flag in ([], ["--in-place"]):
        add(["splice", walk, "--upper", hum, "-o", hum, *flag], "-o is an input file (--upper): choose another")
        add(["splice", walk, "--upper", f"{hum}:Wave", "-o", hum, *flag], "-o is an input file (--upper)")
        add(["transition", walk, "--to", f"{hum}:Wave", "-o", hum, *flag], "-o is an input file (--to)")
        add(["splice", walk, "--upper", f"{hum}:Wave", "-o", d / "hardlink.blend", *flag], "input file (--upper)")

    # resample: options, and outputs Blender cannot hold (items 9, 10, 17).
    r = ["resample", walk]
    for fps, message in [("0", "--fps must be positive"), ("-30", "--fps must be positive"),
                         ("abc", "--fps expects a number"), ("1/0", "--fps expects a number"),
                         ("nan", "--fps must be positive"), ("inf", "--fps must be positive"),
                         ("1e308", "FPS must be between 1e-06 and 32767, got 1e+308"),
                         ("1e9", "FPS must be between 1e-06 and 32767, got 1e+09"),
                         ("1e6", "got 1e+06"), ("60000", "got 60000"), ("32767.6", "got 32767.6"),
                         ("1e-300", "FPS must be between 1e-06 and 32767, got 1e-300"),
                         ("1e-7", "got 1e-07")]:
        add([*r, "--fps", fps, "-o", out], message)
    add([*r, "--fps", "30", "--duration", "2", "-o", out], "not allowed with argument --fps")
    add([*r, "-o", out], "one of the arguments --fps --duration --factor is required")
    add([*r, "--duration", "0", "-o", out], "Duration must be positive, got 0")
    add([*r, "--duration", "-2", "-o", out], "Duration must be positive")
    add([*r, "--duration", "nan", "-o", out], "Duration must be a finite number")
    add([*r, "--duration", "1e6", "-o", out], "Blender's last frame is 1048574")
    add([*r, "--duration", "1e300", "-o", out], "Blender's last frame is 1048574")
    add([*r, "--factor", "1e-9", "-o", out], "Blender's last frame is 1048574")
    add([*r, "--factor", "1e-300", "-o", out], "Blender's last frame is 1048574")
    add([*r, "--factor", "0", "-o", out], "Speed must be positive")
    add([*r, "--factor", "inf", "-o", out], "Speed must be a finite number")
    add([*r, "--factor", "x2", "-o", out], "--factor expects a number")
    add(["resample", hum, "--duration", "30000", "-o", out], "Blender's last frame is 1048574")
    add(["resample", mocap / "cmu_12_01_walk.bvh", "--factor", "0.0005", "-o", out],
        "1,046,001 frames x 96 F-curves = 100,416,096 keys: more than the 100,000,000", [mocap / "cmu_12_01_walk.bvh"])
    add(["resample", hum, "--fps", "30000", "--keep-scene-fps", "-o", out], "")
    c.pop()
    add([*r, "--fps", "30", "--method", "spline", "-o", out], "invalid choice: 'spline'")
    add([*r, "--fps", "30", "--action", "Nope", "-o", out], "no action named 'Nope'")

    # freeze: options (items 10, 21).
    f = ["freeze", walk, "--bones"]
    f_bone = "child1"
    add([*f, f_bone, "--rest", "--blend", "nan", "-o", out], "Blend must be a finite number")
    add([*f, f_bone, "--rest", "--blend", "inf", "-o", out], "Blend must be a finite number")
    add([*f, f_bone, "--rest", "--blend", "-3", "-o", out], "Blend must be at least 0")
    add([*f, f_bone, "--rest", "--blend", "1e300", "-o", out], "past what Blender can hold")
    for flag, text, message in [("--quat", "nan,0,0,0", "--quat expects 4 finite numbers"),
                                ("--quat", "1,inf,0,0", "--quat expects 4 finite numbers"),
                                ("--quat", "1e200,0,0,0", "at most 1e+09"),
                                ("--quat", "0,0,0,0", "--quat must not be all zeros"),
                                ("--quat", "1,0,0", "--quat expects 4 comma-separated numbers"),
                                ("--euler", "nan,0,0", "--euler expects 3 finite numbers"),
                                ("--euler", "0,-inf,0", "--euler expects 3 finite numbers"),
                                ("--euler", "1e200,0,0", "at most 1e+09"),
                                ("--euler", "0,0,0:QXZ", "--euler order must be one of"),
                                ("--euler", "1,2", "--euler expects 3 comma-separated numbers")]:
        add([*f, f_bone, flag, text, "-o", out], message)
    add([*f, f_bone, "--rest", "--mean", "-o", out], "not allowed with argument --rest")
    add([*f, f_bone, "-o", out], "choose what to hold")
    add([*f, "Tail", "--rest", "-o", out], "has no bone named 'Tail'")
    add([*f, ",", "--rest", "-o", out], "--bones needs at least one name")
    add(["freeze", walk, "--rest", "-o", out], "the following arguments are required: --bones (or --bone NAME")
    add(["freeze", walk, "--bone", "child1", "--bones", "Spine", "--rest", "-o", out], "no bone named 'Spine'")
    add(["freeze", d / "comma_bone.blend", "--bones", "L,R", "--rest", "-o", out], "has no bone named 'L'")
    add(["freeze", d / "comma_bone.blend", "--bone", "L,R", "--bone", "Tail", "--rest", "-o", out],
        "has no bone named 'Tail'")
    add(["freeze", d / "comma_bone.blend", "--bone", " ", "--rest", "-o", out], "--bone needs a name")
    add([*f, f_bone, "--rest", "--range", "1:inf", "-o", out], "--range expects A:B (two finite frame numbers)")
    add([*f, f_bone, "--rest", "--range", "nan:5", "-o", out], "two finite frame numbers")
    add([*f, f_bone, "--rest", "--range", "10:5", "-o", out], "--range 10:5: the end is before the start")
    add([*f, f_bone, "--rest", "--range", "-15:-5", "-o", out], "range start -15 is outside the action")
    add([*f, f_bone, "--rest", "--range", "1:2e6", "-o", out], "Blender's frames go from -1048574 to 1048574")
    add([*f, f_bone, "--rest", "--range", "900:950", "-o", out], "outside the action")
    add([*f, f_bone, "--frame", "nan", "-o", out], "Frame must be a finite number")
    add([*f, f_bone, "--frame", "1e300", "-o", out], "past what Blender can hold")
    add([*f, f_bone, "--frame", "5000", "-o", out], "frame 5000 is outside the action")
    add([*f, f_bone, "--frame", "x", "-o", out], "--frame expects a number")
    add([*f, f_bone, "--frame", "3", "--offset", "-o", out], "an offset needs a target other than the frame")
    add([*f, f_bone, "--rest", "--space", "sky", "-o", out], "invalid choice: 'sky'")
    # freeze: fractional ranges, uneven scale under WORLD (issue 9 #14, #16).
    add([*f, f_bone, "--rest", "--range", "3.2:3.8", "-o", out],
        "frame range 3.2..3.8 holds no frame (the frames on either side are 3 and 4)")
    add([*f, f_bone, "--frame", "0.5", "-o", out], "frame 0.5 is outside the action's frames 1..120")
    add([*f, f_bone, "--rest", "--range", "0.5:3", "-o", out], "range start 0.5 is outside the action's frames")
    add(["freeze", d / "uneven_scale.blend", "--bone", "L,R", "--rest", "--space", "world", "-o", out],
        "cannot hold 'L,R' in WORLD space: its ancestor 'Root' is scaled unevenly (scale 1, 2, 1 at frame 5)")

    # splice (items 1, 10, 22).
    s = ["splice", hum]
    add([*s, "--upper", "Wave", "--offset", "nan", "-o", out], "Offset must be a finite number")
    add([*s, "--upper", "Wave", "--offset", "inf", "-o", out], "Offset must be a finite number")
    add([*s, "--upper", "Wave", "--offset", "1e300", "-o", out], "past what Blender can hold")
    add([*s, "--upper", "Wave", "--weight", "3", "-o", out], "between 0 and 1")
    add([*s, "--upper", "Wave", "--weight", "nan", "-o", out], "Weight must be a finite number")
    add([*s, "--upper", "Nope", "-o", out], "no action named 'Nope'")
    add([*s, "--upper", d / "negative_time.bvh", "-o", out], "Frame Time: -0.04")
    add([*s, "--upper", d / "trailing_time.bvh", "-o", out], "Frame Time: 0.04 seconds")
    add([*s, "--upper", d / "garbage.bvh", "-o", out], "garbage.bvh: not a BVH file")
    add([*s, "--upper", f"{d / 'garbage.blend'}:Wave", "-o", out], "cannot open")
    add([*s, "--upper", d / "missing.blend", "-o", out], "file not found")
    add([*s, "--upper", f"{hum}:Nope", "-o", out], "no action named 'Nope'")
    add([*s, "--upper", "Wave", "--root-bone", "Tail", "-o", out], "Tail")
    add([*s, "--upper", "Wave", "--time", "later", "-o", out], "invalid choice: 'later'")
    add(["splice", d / "one_frame.blend", "--upper", "Pose", "--time", "fit", "-o", out],
        "fit timing (--time fit) needs a lower action longer than one frame; 'Pose' has one key at frame 5")
    add([*s, "--upper", "Wave", "--time", "fit", "--offset", "5000", "-o", out],
        "the offset (5000 frames) leaves no time for the upper motion: 'Walk' lasts")
    if _version() >= (4, 4, 0):
        for cmd, opts in edits.items():
            opts = ["--bones", "Root", "--rest"] if cmd == "freeze" else opts
            add([cmd, d / "other_slot.blend", *opts, "-o", out], NO_FEET if cmd == "footlock" else
                "action 'Elsewhere' has no F-curves (no keys) for armature 'Rig': its slot 'OBRig' holds none")
    add([*s, "--upper", mocap / "131_01.bvh", "--root-bone", "Spine1", "-o", out],
        "bone 'Spine1' is missing from the upper motion's armature", [mocap / "131_01.bvh"])

    # transition.
    t = ["transition", hum, "--to", "Wave"]
    add([*t, "--cut", "x", "-o", out], "--cut expects auto or A:B")
    add([*t, "--cut", "900:5", "-o", out], "the cut in A (900) is outside")
    add([*t, "--window-b", "1:9000", "-o", out], "window B's end (9000) is outside")
    add([*t, "--window-a", "1:inf", "-o", out], "--window-a expects A:B (two finite frame numbers)")
    add([*t, "--blend", "nan", "-o", out], "Blend must be a finite number")
    add([*t, "--method", "morph", "-o", out], "invalid choice: 'morph'")
    add(["transition", hum, "--to", "Nope", "-o", out], "no action named 'Nope'")
    add(["transition", hum, "--to", d / "tiny_time.bvh", "-o", out], "1e+300 frames per second, more than 32767")
    add(["transition", walk, "--to", d / "slow_walk.bvh", "-o", out], "more than the 100,000,000 an edit writes")

    # blend: clip B, the weight and its curve, the additive base, the mask.
    b = ["blend", hum, "--with", "Wave"]
    add([*b, "--weight", "1.5", "-o", out], "Weight must be between 0 and 1, got 1.5")
    add([*b, "--weight", "-0.1", "-o", out], "Weight must be between 0 and 1, got -0.1")
    add([*b, "--weight", "nan", "-o", out], "Weight must be a finite number, got nan")
    add([*b, "--weight", "inf", "-o", out], "Weight must be a finite number, got inf")
    add([*b, "--weight", "x", "-o", out], "--weight expects a number, got 'x'")
    add([*b, "--weight-curve", "1:0,9000:1", "-o", out], "the weight curve's frame (9000) is outside Walk's frames 1..265")
    add([*b, "--weight-curve", "-50:0,10:1", "-o", out], "the weight curve's frame (-50) is outside Walk's frames")
    add([*b, "--weight-curve", "abc", "-o", out], "--weight-curve expects F:W,F:W,... (frames and weights), got 'abc'")
    add([*b, "--weight-curve", "1:2", "-o", out], "--weight-curve: the weight at frame 1 must be between 0 and 1, got 2")
    add([*b, "--weight-curve", "1:nan", "-o", out], "'1:nan' is not a frame Blender can hold and a finite weight")
    add([*b, "--weight-curve", "10:0,5:1", "-o", out], "--weight-curve: the frames must increase, got '10:0,5:1'")
    add([*b, "--weight-curve", ",", "-o", out], "--weight-curve needs at least one F:W point")
    add([*b, "--weight-curve", "1:0,2:1", "--weight", "0.3", "-o", out], "not allowed with argument --weight-curve")
    add([*b, "--mode", "add", "-o", out], "add mode needs a base to measure B from (--base ACTION|FILE[:ACTION])")
    add([*b, "--mode", "add", "--base", "Nope", "-o", out], "no action named 'Nope'")
    add([*b, "--mode", "add", "--base", "Walk", "--base-frame", "9000", "-o", out],
        "the base frame (9000) is outside Walk's frames 1..265")
    add([*b, "--mode", "add", "--base", "Walk", "--base-frame", "nan", "-o", out], "Base Frame must be a finite number")
    add([*b, "--mode", "sub", "-o", out], "invalid choice: 'sub'")
    add([*b, "--bones", "Tail", "-o", out], "armature 'Humanoid' has no bone named 'Tail' (--bones)")
    add([*b, "--root-bone", "Tail", "-o", out], "armature 'Humanoid' has no bone named 'Tail' (--root-bone)")
    add([*b, "--bones", ",", "-o", out], "--bones needs at least one name")
    add([*b, "--bones", "LeftArm", "--root-bone", "Spine", "-o", out], "not allowed with argument --bones")
    add([*b, "--timewarp", "sideways", "-o", out], "invalid choice: 'sideways'")
    add([*b, "--timing", "b", "-o", out], "invalid choice: 'b'")
    add([*b, "--action", "Nope", "-o", out], "no action named 'Nope'")
    add(["blend", hum, "-o", out], "the following arguments are required: --with")
    add(["blend", hum, "--with", "Nope", "-o", out], "no action named 'Nope'")
    add(["blend", hum, "--with", f"{hum}:Nope", "-o", out], "no action named 'Nope'")
    add(["blend", hum, "--with", d / "missing.blend", "-o", out], "file not found")
    add(["blend", hum, "--with", d / "garbage.bvh", "-o", out], "garbage.bvh: not a BVH file")
    add(["blend", walk, "--with", small, "-o", out], "the two armatures have no bones in common")
    add(["blend", hum, "--with", small, "-o", out],
        "the clips' lengths differ more than 3 times (45 and 3 samples): the time warp's slope is limited to 1/3..3")
    # footlock.
    fl = ["footlock", hum]
    add([*fl, "--feet", "Nope,LeftToeBase", "-o", out], "armature 'Humanoid' has no bone named 'Nope' (--feet)")
    add([*fl, "--feet", "LeftToeBase,LeftToeBase", "-o", out], "--feet names a bone twice")
    add([*fl, "--floor", "nan", "-o", out], "--floor expects auto or a finite height, got 'nan'")
    add([*fl, "--floor", "low", "-o", out], "--floor expects auto or a height (a number), got 'low'")
    add([*fl, "--range", "1:99999", "-o", out], "the range end (99999) is outside the action's frames 1..265")
    add([*fl, "--range", "-50:10", "-o", out], "the range start (-50) is outside the action's frames 1..265")
    add([*fl, "--blend", "-1", "-o", out], "Blend must be at least 0, got -1")
    add([*fl, "--lock", "heel", "-o", out], "invalid choice: 'heel'")

    # positions (items 4, 10).
    p = ["positions", walk, "--out"]
    add([*p, d / "p.txt"], "--out must end in .npz or .csv")
    add([*p, d / "nowhere" / "p.npz"], "output folder does not exist")
    add([*p, "/proc/p.npz"], "cannot write /proc/p.npz")
    add([*p, npz, "--frames", "1:inf"], "--frames expects A:B (two finite frame numbers)")
    add([*p, npz, "--frames", "1:1e9"], "Blender's frames go from -1048574 to 1048574")
    add([*p, npz, "--frames", "5:1"], "the end is before the start")
    add([*p, npz, "--frames", "a:b"], "--frames expects A:B")
    add([*p, npz, "--action", "Nope"], "no action named 'Nope'")
    add([*p, npz, "--armature", "Nope"], "no object named 'Nope'")
    add(["positions", walk], "required: --out")
    add(["bogus"], "invalid choice")

    # Items 3 and 8: results that would not stick (linked rig, NLA tweak mode), motion only in NLA strips.
    for cmd, opts in hum_edits.items():
        add([cmd, d / "shot_linked.blend", *opts, "-o", out],
            "armature 'Hero' is linked from //lib.blend: make it local (Object > Relations > Make Local) or add a "
            "library override (Object > Library Override > Make) first")
        add([cmd, d / "shot_override.blend", "--armature", "Hero [lib.blend]", *opts, "-o", out],
            "armature 'Hero' is linked from //lib.blend: make it local")
        add([cmd, d / "nla_tweak.blend", *opts, "-o", out],
            "armature 'Hero' is in NLA tweak mode (editing strip 'Walk' of track 'Moves'): exit tweak mode first "
            "(Tab in the NLA editor)")
        add([cmd, d / "nla_only.blend", *opts, "-o", out],
            "armature 'Hero' has no active action: its motion is in NLA strips (Walk); choose one of their actions")
    add(["positions", d / "nla_only.blend", "--out", npz], "has no active action: its motion is in NLA strips (Walk)")
    add(["resample", d / "shot_override.blend", "--armature", "Hero [nope.blend]", "--fps", "30", "-o", out],
        "no object named 'Hero [nope.blend]'")
    return c


def _table(tmp_path, mocap_dir):
    d = tmp_path / "in"
    d.mkdir()
    (d / "out").mkdir()
    _run_script("fixtures", d, mocap_dir)
    raw = cases_for(d, mocap_dir)
    inputs = sorted(str(x) for x in d.iterdir() if x.is_file())
    return d, [{"id": i, "argv": argv, "message": message, "inputs": inputs + extra,
                "outputs": [str(d / "out" / "o.blend"), str(d / "out" / "p.npz")], "tmp": str(tmp_path)}
               for i, (argv, message, extra) in enumerate(raw)]


def test_bad_input_table(tmp_path, mocap_dir):
    d, cases = _table(tmp_path, mocap_dir)
    assert len(cases) >= 120
    before = {p: digest(p) for p in cases[0]["inputs"]}
    results = run_batch(cases)
    failures = []
    for case in cases:
        r = results.get(case["id"])
        if r is None:
            failures.append(f"{case['argv']}: no result (the runner died)")
            continue
        errors = [ln for ln in r["stderr"].splitlines() if ln.startswith("error: ")]
        problems = []
        if r["rc"] != 2:
            problems.append(f"exit {r['rc']}")
        if len(errors) != 1 or "Traceback" in r["stderr"]:
            problems.append(f"{len(errors)} error lines")
        elif case["message"] not in errors[0]:
            problems.append(f"message {errors[0]!r} lacks {case['message']!r}")
        if r["changed"] or r["listing_changed"]:
            problems.append(f"files changed: {r['changed'] + r['listing_changed']}")
        if problems:
            failures.append(f"{case['argv'][:6]}: {'; '.join(problems)}\n    {r['stderr'][-600:]}")
    assert not failures, f"{len(failures)} of {len(cases)} cases failed:\n" + "\n".join(failures)
    assert {p: digest(p) for p in before} == before
    assert sorted(x.name for x in (d / "out").iterdir()) == ["folder.blend"]


def test_good_input_next_to_the_table(tmp_path, mocap_dir):
    """What the table refuses has a spelling that works: ``--bone`` with a comma, ``--upper IN``
    (its assigned action), a 255-character output name, and ``--in-place`` keeps mode and owner."""
    d = tmp_path / "in"
    d.mkdir()
    _run_script("fixtures", d, mocap_dir)
    hum = d / "humanoid.blend"
    os.chmod(hum, 0o640)
    os.chown(hum, 1234, 2345) if os.geteuid() == 0 else None
    long_name = d / ("n" * 249 + ".blend")
    assert len(long_name.name) == 255
    cases = [["freeze", d / "comma_bone.blend", "--bone", "L,R", "--rest", "-o", d / "comma_out.blend"],
             ["splice", hum, "--upper", hum, "-o", d / "self_splice.blend"],
             ["resample", d / "walk.bvh", "--fps", "32767", "-o", d / "fast.blend"],
             ["resample", d / "walk.bvh", "--fps", "30", "-o", long_name],
             ["positions", d / "walk.bvh", "--out", d / "p.csv", "--frames", "-15:-5"],
             ["freeze", hum, "--bones", "LeftArm", "--rest", "-o", hum, "--in-place"]]
    tagged = [{"id": i, "argv": list(map(str, a)), "inputs": [], "outputs": [], "tmp": str(tmp_path)}
              for i, a in enumerate(cases)]
    results = run_batch(tagged, workers=1)
    for case in tagged:
        r = results[case["id"]]
        assert r["rc"] == 0, (case["argv"], r["stderr"][-2000:])
    st = os.stat(hum)
    assert oct(st.st_mode & 0o777) == oct(0o640)
    if os.geteuid() == 0:
        assert (st.st_uid, st.st_gid) == (1234, 2345)
    assert long_name.is_file() and (d / "p.csv").is_file()
    leftovers = [x.name for x in d.iterdir() if x.name.startswith(".")]
    assert not leftovers


def _mount_tiny_tmpfs(folder, size="200k"):
    if os.geteuid() != 0:
        pytest.skip("a full disk is simulated with a tiny tmpfs, which needs root")
    folder.mkdir()
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)], capture_output=True,
                          text=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs to fill up: {proc.stderr.strip()}")


def test_full_disk_is_one_error_line_and_keeps_the_old_output(tmp_path, mocap_dir):
    d = tmp_path / "in"
    d.mkdir()
    _run_script("fixtures", d, mocap_dir)
    full = tmp_path / "full"
    _mount_tiny_tmpfs(full)
    try:
        (full / "o.blend").write_bytes(b"old output")
        (full / "p.npz").write_bytes(b"old positions")
        st = os.statvfs(full)
        (full / "filler").write_bytes(b"\0" * max(st.f_bavail * st.f_frsize - 16384, 0))   # 16 KB left
        cases = [(["resample", d / "humanoid.blend", "--fps", "30", "-o", full / "o.blend"], "cannot write"),
                 (["positions", d / "humanoid.blend", "--out", full / "p.npz"], "cannot write"),
                 (["resample", d / "humanoid.blend", "--fps", "30", "-o", full / "new.blend"], "cannot write")]
        tagged = [{"id": i, "argv": list(map(str, a)), "inputs": [str(d / "humanoid.blend")], "outputs": [],
                   "tmp": str(tmp_path)} for i, (a, _m) in enumerate(cases)]
        results = run_batch(tagged, workers=1)
        for case, (_a, message) in zip(tagged, cases):
            r = results[case["id"]]
            errors = [ln for ln in r["stderr"].splitlines() if ln.startswith("error: ")]
            assert r["rc"] == 2 and len(errors) == 1 and message in errors[0], r["stderr"][-2000:]
            assert "Traceback" not in r["stderr"] and not r["changed"]
        assert (full / "o.blend").read_bytes() == b"old output"
        assert (full / "p.npz").read_bytes() == b"old positions"
        assert sorted(x.name for x in full.iterdir()) == ["filler", "o.blend", "p.npz"]
    finally:
        subprocess.run(["umount", str(full)], check=False)


def test_a_disk_too_small_for_the_file_is_named_full(tmp_path, mocap_dir):
    """2 MB free, a 3.4 MB .blend to write: Blender's save fails, says only "Inappropriate ioctl for
    device" (errno as it was) and removes what it wrote, so the disk looks free again afterwards."""
    full = tmp_path / "full"
    _mount_tiny_tmpfs(full, "2m")
    try:
        case = {"id": 0, "argv": ["resample", str(mocap_dir / "02_01.bvh"), "--fps", "120", "-o", str(full / "o.blend")],
                "inputs": [], "outputs": [], "tmp": str(tmp_path)}
        r = run_batch([case], workers=1)[0]
        errors = [ln for ln in r["stderr"].splitlines() if ln.startswith("error: ")]
        assert r["rc"] == 2 and len(errors) == 1, r["stderr"][-2000:]
        assert "the disk is full (2048 KB free, the file needs at least" in errors[0] and "ioctl" not in errors[0]
        assert list(full.iterdir()) == []
    finally:
        subprocess.run(["umount", str(full)], check=False)


def test_a_disk_with_room_for_the_keys_but_not_the_meshes_is_named_full(bpy, tmp_path):
    """A scene whose mesh is most of the file: the disk has room for the keys (so the free space alone
    does not tell) but not for the file; a probe write after the failed save finds the disk full."""
    from tests.builders import animate_randomly, edit_armature, humanoid_bones
    ob = edit_armature(bpy, "Rig", humanoid_bones())
    animate_randomly(bpy, ob, np.random.default_rng(1), np.arange(1, 41), scale_sigma=0.0)
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=700, y_subdivisions=700)     # about 20 MB of mesh
    heavy = tmp_path / "heavy.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(heavy), compress=False)
    assert heavy.stat().st_size > 12 << 20
    full = tmp_path / "full"
    _mount_tiny_tmpfs(full, "8m")
    try:
        case = {"id": 0, "argv": ["resample", str(heavy), "--armature", "Rig", "--fps", "60",
                                  "-o", str(full / "o.blend")], "inputs": [], "outputs": [], "tmp": str(tmp_path)}
        r = run_batch([case], workers=1)[0]
        errors = [ln for ln in r["stderr"].splitlines() if ln.startswith("error: ")]
        assert r["rc"] == 2 and len(errors) == 1, r["stderr"][-2000:]
        assert "the disk is full" in errors[0] and "ioctl" not in errors[0], errors[0]
        assert list(full.iterdir()) == []
    finally:
        subprocess.run(["umount", str(full)], check=False)


if __name__ == "__main__":
    sys.path.insert(0, str(REPO))
    if sys.argv[1] == "fixtures":
        make_fixtures(sys.argv[2], sys.argv[3])
    else:
        run_cases(sys.argv[2])
