"""The CLI in subprocesses, as users run it: outputs, JSON, errors (exit 2, one line), safety."""
import hashlib
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from tests.conftest import REPO, _bpy

pytestmark = [pytest.mark.skipif(_bpy is None, reason="the CLI needs the bpy module (run scripts/setup.sh)"),
              pytest.mark.bpy_module, pytest.mark.slow]  # subprocesses: one bpy start-up each


def motion(*args, check=True):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-m", "addon.cli", *map(str, args)], capture_output=True, text=True,
                          env=env, cwd=REPO, timeout=300)
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}: {proc.stderr[-2000:]}")
    return proc


def digest(path):
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def error_line(proc):
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("error: ")]
    assert proc.returncode == 2, proc.stderr[-1000:]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr[-1000:]
    return lines[0]


def test_info_json_on_bvh(mocap_dir):
    data = json.loads(motion("info", mocap_dir / "cmu_12_01_walk.bvh", "--json").stdout)
    arm = data["armatures"][0]
    assert len(arm["bones"]) == 31 and arm["rotation_modes"] == {"ZYX": 31}
    act = data["actions"][0]
    assert act["frame_range"] == [1.0, 524.0] and act["channels"]["rotation_euler"] == 93
    assert abs(data["scene"]["effective_fps"] - 120) < 1e-3


def test_positions_npz_and_csv(tmp_path, mocap_dir):
    out = tmp_path / "walk.npz"
    motion("positions", mocap_dir / "fairmotion_sinusoidal.bvh", "--out", out)
    data = np.load(out)
    assert data["positions"].shape == (120, 4, 3)
    assert list(data["joints"]) == ["base", "child1", "child2", "child3"]
    np.testing.assert_array_equal(data["frames"], np.arange(1, 121))
    np.testing.assert_allclose(data["positions"][100, 2], [-8, -5, 11], atol=1e-4)  # fairmotion (-8,11,5) Y-up
    csv = tmp_path / "walk.csv"
    motion("positions", mocap_dir / "fairmotion_sinusoidal.bvh", "--out", csv, "--frames", "11:20")
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert table.shape == (10, 1 + 4 * 3)
    np.testing.assert_allclose(table[:, 1:].reshape(10, 4, 3), data["positions"][10:20], atol=1e-5)


def test_edit_commands_write_blend_and_json(tmp_path, mocap_dir):
    walk = mocap_dir / "cmu_12_01_walk.bvh"
    r = json.loads(motion("resample", walk, "--fps", "30000/1001", "-o", tmp_path / "r.blend", "--json",
                          "--bvh-scale", "0.056444").stdout)
    assert r["frame_start"] == 1 and r["frame_end"] == 1 + round(523 / 120.00048 * 30000 / 1001)
    assert abs(r["fps"] - 30000 / 1001) < 1e-9 and abs(r["source_fps"] - 120) < 1e-3
    f = json.loads(motion("freeze", walk, "--bones", "LeftArm,RightArm", "--euler", "0,0,45:ZYX",
                          "--space", "world", "--range", "100:300", "--blend", "10", "-o", tmp_path / "f.blend",
                          "--json").stdout)
    assert f["bones"] == ["LeftArm", "RightArm"] and f["source_actions"] == ["cmu_12_01_walk"]
    s = json.loads(motion("splice", walk, "--upper", f"{mocap_dir / 'cmu-13_26.bvh'}", "--space", "heading",
                          "--time", "loop", "-o", tmp_path / "s.blend", "--json").stdout)
    assert s["root_bone"] == "Spine1" and s["lower_action"] == "cmu_12_01_walk"
    assert s["upper_action"] == "cmu-13_26"
    # The output holds the new action assigned, and the sources kept.
    info = json.loads(motion("info", tmp_path / "s.blend", "--json").stdout)
    assert info["armatures"][0]["action"] == s["action"]
    assert {a["name"] for a in info["actions"]} >= {s["action"], "cmu_12_01_walk", "cmu-13_26"}
    assert len(info["armatures"]) == 1  # the upper armature was only borrowed


def test_splice_from_blend_file_action(tmp_path, mocap_dir):
    walk = mocap_dir / "cmu_12_01_walk.bvh"
    motion("resample", mocap_dir / "cmu-13_26.bvh", "--factor", "1", "-o", tmp_path / "wave.blend")
    s = json.loads(motion("splice", walk, "--upper", f"{tmp_path / 'wave.blend'}:cmu-13_26", "-o",
                          tmp_path / "s.blend", "--json").stdout)
    assert s["upper_action"] == "cmu-13_26"
    # The input file itself as the upper file: its own action is used (Blender cannot append
    # from the open file).
    both = tmp_path / "both.blend"
    motion("splice", tmp_path / "wave.blend", "--upper", f"{walk}", "-o", both)
    s = json.loads(motion("splice", both, "--upper", f"{both}:cmu-13_26", "--lower", "cmu_12_01_walk",
                          "-o", tmp_path / "s2.blend", "--json").stdout)
    assert (s["upper_action"], s["lower_action"]) == ("cmu-13_26", "cmu_12_01_walk")


def test_errors_are_one_line_exit_2_and_write_nothing(tmp_path, mocap_dir):
    walk = mocap_dir / "cmu_12_01_walk.bvh"
    out = tmp_path / "o.blend"
    cases = [
        (["resample", walk, "--fps", "0", "-o", out], "--fps must be positive"),
        (["resample", walk, "--fps", "abc", "-o", out], "--fps expects a number"),
        (["resample", walk, "-o", out], "one of the arguments --fps --duration --factor is required"),
        (["resample", tmp_path / "missing.blend", "--fps", "30", "-o", out], "input file not found"),
        (["resample", walk, "--fps", "30", "-o", tmp_path / "o.txt"], "-o must be a .blend file"),
        (["resample", walk, "--fps", "30", "--action", "Nope", "-o", out], "no action named 'Nope'"),
        (["resample", walk, "--fps", "30", "--armature", "Nope", "-o", out], "no object named 'Nope'"),
        (["freeze", walk, "--bones", "Tail", "--rest", "-o", out], "has no bone named 'Tail'"),
        (["freeze", walk, "--bones", "Head", "-o", out], "choose what to hold"),
        (["freeze", walk, "--bones", "Head", "--euler", "1,2", "-o", out], "--euler expects 3"),
        (["freeze", walk, "--bones", "Head", "--rest", "--range", "900:950", "-o", out], "outside the action"),
        (["splice", walk, "--upper", "Nope", "-o", out], "no action named 'Nope'"),
        (["splice", walk, "--upper", mocap_dir / "131_01.bvh", "-o", out], "is missing from the upper"),
        (["splice", walk, "--upper", walk, "--weight", "3", "-o", out], "between 0 and 1"),
        (["splice", walk, "--upper", f"{tmp_path / 'garbage.blend'}:Wave", "-o", out], "cannot open"),
        (["positions", walk, "--out", tmp_path / "p.txt"], "--out must end in .npz or .csv"),
        (["bogus"], "invalid choice"),
    ]
    (tmp_path / "garbage.blend").write_bytes(b"not a blend file")
    for args, message in cases:
        line = error_line(motion(*args, check=False))
        assert message in line, (args, line)
        assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["garbage.blend"]


def test_in_place_needs_the_flag_and_inputs_stay_untouched(tmp_path, mocap_dir):
    src = tmp_path / "walk.blend"
    motion("resample", mocap_dir / "cmu_12_01_walk.bvh", "--factor", "1", "-o", src)
    before = digest(src)
    line = error_line(motion("freeze", src, "--bones", "Head", "--rest", "-o", src, check=False))
    assert "pass --in-place" in line and digest(src) == before
    motion("freeze", src, "--bones", "Head", "--rest", "-o", tmp_path / "other.blend")
    assert digest(src) == before
    motion("freeze", src, "--bones", "Head", "--rest", "-o", src, "--in-place")
    assert digest(src) != before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other.blend", "walk.blend"]


def test_transition_json_and_errors(tmp_path, mocap_dir):
    walk, other = mocap_dir / "cmu_12_01_walk.bvh", mocap_dir / "02_01.bvh"
    out = tmp_path / "t.blend"
    t = json.loads(motion("transition", walk, "--to", other, "--bvh-scale", "0.056444", "-o", out, "--json").stdout)
    assert {"armature", "action", "source_actions", "frame_start", "frame_end", "fps", "from_action", "to_action",
            "cut_a", "cut_b", "blend_frames", "method", "align", "quality"} <= set(t)
    assert (t["from_action"], t["to_action"], t["method"], t["align"]) == ("cmu_12_01_walk", "02_01", "inertialize",
                                                                          "ground")
    assert 24.0 <= t["blend_frames"] <= 120.0 and 262 <= t["cut_a"] <= 523   # the default blend: 0.2..1 s; the
    #                                                                           default window: A's last half
    # frames: A's up to the cut, then B's from its cut (343 frames at 120.0048 fps, played at A's rate).
    assert t["frame_end"] == pytest.approx(t["cut_a"] - 1 + (343 - t["cut_b"]) * 120.00048 / 120.0048, abs=1.01)
    assert t["quality"]["seam"]["step_cm"] > 0 and t["quality"]["feet"] == ["LeftToeBase", "RightToeBase"]
    info = json.loads(motion("info", out, "--json").stdout)
    assert info["armatures"][0]["action"] == t["action"] == "cmu_12_01_walk>02_01"
    bad = tmp_path / "bad.blend"
    for args, message in [
        (["--to", other, "--cut", "900:5"], "the cut in A (900) is outside"),
        (["--to", other, "--cut", "x"], "--cut expects auto or A:B"),
        (["--to", other, "--window-b", "1:9000"], "window B's end (9000) is outside"),
        (["--to", other, "--cut", "100:330", "--blend", "40"], "longer than what follows the cut in B"),
        (["--to", mocap_dir / "14_37.bvh"], "no bones in common"),
        (["--to", other, "--method", "morph"], "invalid choice: 'morph'"),
    ]:
        line = error_line(motion("transition", walk, *args, "-o", bad, check=False))
        assert message in line, (args, line)
    assert not bad.exists()


def test_freeze_pose_holds_the_pose_the_file_stores(tmp_path, bpy):
    """``--pose``: the current pose is the pose bones' values as the .blend stores them, here an arm
    posed at frame 5 and saved without a key (opening the file plays the keys over it), in LOCAL and
    WORLD space; checked on the output with Blender's evaluation."""
    from addon.blender import compat
    from tests.builders import blender_orientations, edit_armature, humanoid_bones, key_curve, polar, rotation_angle
    ob = edit_armature(bpy, "Hum", humanoid_bones())
    _, bag = compat.new_action_for(ob, "Walk")
    for bone, values in (("Spine", [(0, 0, 0), (0.3, 0.2, -0.4)]), ("LeftArm", [(0, 0, 0), (1.0, 0.5, 0.2)])):
        pb = ob.pose.bones[bone]
        pb.rotation_mode = "XYZ"
        for i in range(3):
            key_curve(bpy, bag, ob, pb.path_from_id("rotation_euler"), i, bone, [1, 20], [v[i] for v in values])
    bpy.context.scene.frame_set(5)
    ob.pose.bones["LeftArm"].rotation_euler = (0.4, -0.2, 0.9)        # posed, not keyed
    bpy.context.view_layer.update()
    posed_basis = np.array(ob.pose.bones["LeftArm"].matrix_basis)
    posed_world = polar(np.array(ob.pose.bones["LeftArm"].matrix)[:3, :3])
    src = tmp_path / "posed.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(src))
    for space in ("local", "world"):
        out = tmp_path / f"{space}.blend"
        proc = motion("freeze", src, "--bones", "LeftArm", "--pose", "--space", space, "-o", out)
        assert f"({space.upper()}, the current pose)" in proc.stdout
        bpy.ops.wm.open_mainfile(filepath=str(out))
        ob = bpy.data.objects["Hum"]
        frames = [1, 5, 13, 20]
        if space == "local":
            for f in frames:
                bpy.context.scene.frame_set(f)
                np.testing.assert_allclose(np.array(ob.pose.bones["LeftArm"].matrix_basis), posed_basis, atol=1e-6)
        else:
            got = blender_orientations(bpy, ob, ["LeftArm"], frames)["LeftArm"]
            assert rotation_angle(got, posed_world).max() < 1e-6


def test_ctrl_c_and_sigterm_are_one_line_and_change_nothing(tmp_path, mocap_dir):
    """Ctrl+C (or SIGTERM) at any moment of a run, Python's and bpy's start-up included, answers exit 130
    with one line and no traceback, and leaves the old output as it was; a run that was not interrupted
    writes it. (Before: KeyboardInterrupt tracebacks, crashes inside bpy's start-up with SIGSEGV.)"""
    import signal
    import time
    out = tmp_path / "o.blend"
    out.write_bytes(b"old output")
    cmd = [sys.executable, "-m", "addon.cli", "resample", str(mocap_dir / "02_01.bvh"), "--fps", "30", "-o", str(out)]
    env = dict(os.environ, PYTHONPATH=str(REPO))
    outcomes = set()
    # (from 0.6 s: the first tenth of a second is Python's own start-up, before any of the CLI runs)
    for delay, sig in [(0.6, signal.SIGINT), (1.2, signal.SIGTERM), (2.0, signal.SIGINT), (2.8, signal.SIGTERM),
                       (3.6, signal.SIGINT)]:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=REPO)
        time.sleep(delay)
        proc.send_signal(sig)
        _out, err = proc.communicate(timeout=120)
        assert "Traceback" not in err, (delay, err[-2000:])
        if out.read_bytes()[:7] == b"BLENDER":      # it had finished (the signal came as it ended, or after)
            assert proc.returncode in (0, -sig), (delay, proc.returncode, err[-2000:])
            outcomes.add("done")
            out.write_bytes(b"old output")
            continue
        assert proc.returncode == 130, (delay, proc.returncode, err[-2000:])
        assert [ln for ln in err.splitlines() if "interrupted" in ln] == ["error: interrupted: nothing was written"]
        assert out.read_bytes() == b"old output"
        outcomes.add("interrupted")
    assert "interrupted" in outcomes
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.blend"]


def test_fbx_bone_axes_take_a_minus_without_equals(tmp_path, mocap_dir):
    proc = motion("info", mocap_dir / "02_01.bvh", "--fbx-bone-axes", "-Z,X", "--json")
    assert json.loads(proc.stdout)["armatures"][0]["name"]
    assert "got 'Y'" in error_line(motion("info", mocap_dir / "02_01.bvh", "--fbx-bone-axes", "Y", check=False))


def test_an_input_whose_name_starts_with_a_minus(tmp_path, mocap_dir):
    """``motion info -take.bvh`` (before: "the following arguments are required: IN")."""
    (tmp_path / "-take.bvh").write_bytes((mocap_dir / "02_01.bvh").read_bytes())
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-m", "addon.cli", "info", "-take.bvh", "--json"], capture_output=True,
                          text=True, env=env, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert len(json.loads(proc.stdout)["armatures"][0]["bones"]) == 31


def test_footlock_json_lists_the_contacts_and_bad_feet_write_nothing(tmp_path, mocap_dir):
    walk = mocap_dir / "cmu_12_01_walk.bvh"
    out = tmp_path / "locked.blend"
    data = json.loads(motion("footlock", walk, "--feet", "LeftToeBase,RightToeBase", "--blend", "12",
                             "--json", "-o", out).stdout)
    assert out.is_file() and data["command"] == "footlock" and data["options"]["blend"] == 12.0
    assert [c["foot"] for c in data["contacts"]] == ["LeftToeBase", "RightToeBase"]
    assert all(len(c["spans"]) == 4 for c in data["contacts"]) and data["quality"]["foot_slide_leg_s"]
    bad = motion("footlock", walk, "--feet", "LeftToe", "-o", tmp_path / "bad.blend", check=False)
    assert bad.returncode == 2 and error_line(bad) == (
        "error: armature 'cmu_12_01_walk' has no bone named 'LeftToe' (--feet)")
    assert not (tmp_path / "bad.blend").exists()
