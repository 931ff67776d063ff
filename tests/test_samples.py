"""The sample .blend files: what scripts/make_samples.py writes, and the committed copies.

The committed files in sample_blends/ must be what the script writes (saved by
Blender 4.2 so every supported version opens them); regenerate them with
``~/.cache/motion-toolkit/venvs/bpy-4.2.23/bin/python scripts/make_samples.py``.
"""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.bpy_module, pytest.mark.slow]  # subprocesses of the bpy-module Python

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "scripts" / "make_samples.py"
COMMITTED = REPO / "sample_blends"
WALK_WAVE, JUMP = "humanoid_walk_wave.blend", "keyframed_jump.blend"
EXPECTED = {WALK_WAVE: {"Walk": 265, "Wave": 361}, JUMP: {"Jump": 30}}
CMU_NAMES = {"Hips", "Spine", "Spine1", "Neck", "Head"} | {
    side + part for side in ("Left", "Right")
    for part in ("UpLeg", "Leg", "Foot", "ToeBase", "Shoulder", "Arm", "ForeArm", "Hand")}


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """(folder, stdout lines) of one run of the script into a temp folder."""
    out = tmp_path_factory.mktemp("samples")
    proc = subprocess.run([sys.executable, str(SCRIPT), "--out", str(out)],
                          capture_output=True, text=True, timeout=600, cwd=str(out))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out, [line for line in proc.stdout.splitlines() if line.strip()]


def open_blend(bpy, path):
    assert Path(path).is_file(), f"{path} is missing"
    bpy.ops.wm.open_mainfile(filepath=str(path))
    return bpy.data.objects["Humanoid"]


def positions(ob, read, bone):
    from addon.blender.positions import world_positions
    return world_positions(ob, read)[:, read.motion.skeleton.names.index(bone)]


def fcurves_of(ob, action):
    from addon.blender import compat
    return list(compat.channels_for(ob, action).fcurves)


def summary(bpy, ob):
    """What must not drift between the script and the committed files."""
    from addon.blender.read import read_action
    from addon.blender.positions import world_positions
    scene = bpy.context.scene
    out = {"fps": (scene.render.fps, scene.render.fps_base, scene.frame_start, scene.frame_end),
           "bones": [(b.name, b.parent.name if b.parent else None, b.use_connect) for b in ob.data.bones],
           "modes": {pb.name: pb.rotation_mode for pb in ob.pose.bones},
           "assigned": ob.animation_data.action.name, "actions": {}, "positions": {}}
    for action in sorted(bpy.data.actions, key=lambda a: a.name):
        curves = fcurves_of(ob, action)
        read = read_action(ob, action)
        out["actions"][action.name] = {
            "frame_range": tuple(action.frame_range), "frames": read.motion.n_frames,
            "fcurves": sorted((fc.data_path, fc.array_index, len(fc.keyframe_points)) for fc in curves),
            "markers": sorted((m.name, m.frame) for m in action.pose_markers),
            "fake_user": action.use_fake_user}
        out["positions"][action.name] = world_positions(ob, read)
    return out


def test_script_prints_one_line_per_file_and_leaves_nothing_else(generated):
    out, lines = generated
    assert sorted(p.name for p in out.iterdir()) == sorted(EXPECTED)  # no temp files, no .blend1
    assert len(lines) == 2
    for line, (name, actions) in zip(lines, EXPECTED.items()):
        assert line.startswith(str(out / name)) and "Humanoid" in line
        for action, frames in actions.items():
            assert f"{action} {frames} frames" in line


def test_walk_wave_file(bpy, generated):
    from addon.blender import compat
    from addon.blender.channels import LINEAR
    from addon.blender.read import read_action
    ob = open_blend(bpy, generated[0] / WALK_WAVE)
    scene = bpy.context.scene
    assert (scene.render.fps, scene.render.fps_base, scene.frame_start, scene.frame_end) == (120, 1.0, 1, 265)
    assert {b.name for b in ob.data.bones} == CMU_NAMES and ob.data.bones["Hips"].parent is None
    connected = {b.use_connect for b in ob.data.bones if b.parent}
    assert connected == {True, False}
    for name in ("LeftArm", "RightArm", "LeftForeArm", "RightForeArm"):
        bone = ob.data.bones[name]
        _axis, roll = bpy.types.Bone.AxisRollFromMatrix(bone.matrix_local.to_3x3())
        assert abs(roll) > 0.1, (name, roll)
    assert {pb.rotation_mode for pb in ob.pose.bones} == {"QUATERNION", "XYZ"}
    walk, wave = bpy.data.actions["Walk"], bpy.data.actions["Wave"]
    assert ob.animation_data.action == walk and wave.use_fake_user and wave.users == 1  # the fake user only
    if compat.HAS_SLOTS:
        assert ob.animation_data.action_slot is not None

    reads = {}
    for action, frames in ((walk, 265), (wave, 361)):
        read = read_action(ob, action)
        assert read.warnings == []
        assert read.motion.n_frames == frames and read.motion.fps == 120.0
        assert np.array_equal(read.frames, np.arange(1, frames + 1))
        for fc in fcurves_of(ob, action):   # dense LINEAR keys on every frame
            assert len(fc.keyframe_points) == frames
            interp = np.empty(frames, np.int32)
            fc.keyframe_points.foreach_get("interpolation", interp)
            assert (interp == LINEAR).all(), fc.data_path
        reads[action.name] = read

    walk_read = reads["Walk"]
    feet = positions(ob, walk_read, "LeftFoot")
    assert np.ptp(feet, axis=0).max() > 0.2
    assert feet[:, 2].min() > 0.07                       # above the ground (ankle at 0.08 standing)
    hips = positions(ob, walk_read, "Hips")
    assert hips[0, 1] - hips[-1, 1] > 2.0                # about 1.1 m/s forward, along -Y
    assert 0.01 < np.ptp(hips[:, 2]) < 0.1               # a small bob
    markers = {m.name: m.frame for m in walk.pose_markers}
    assert set(markers) == {"contact_L", "contact_R"} and all(1 <= f <= 265 for f in markers.values())
    i = markers["contact_L"] - 1                         # the left foot is ahead at its contact
    assert feet[i, 1] < positions(ob, walk_read, "RightFoot")[i, 1]

    wave_read = reads["Wave"]
    assert np.ptp(positions(ob, wave_read, "LeftFoot"), axis=0).max() < 0.01      # standing still
    hand = positions(ob, wave_read, "RightHand")
    assert hand[:, 2].max() > positions(ob, wave_read, "Head")[:, 2].max()      # raised over the head
    assert np.ptp(hand[:, 0]) > 0.2                                              # and moving sideways


def test_jump_file(bpy, generated):
    from addon.blender.read import read_action
    ob = open_blend(bpy, generated[0] / JUMP)
    scene = bpy.context.scene
    assert (scene.render.fps, scene.render.fps_base, scene.frame_start, scene.frame_end) == (24, 1.0, 1, 30)
    assert {b.name for b in ob.data.bones} == CMU_NAMES
    assert {pb.rotation_mode for pb in ob.pose.bones} == {"XYZ"}
    jump = bpy.data.actions["Jump"]
    assert ob.animation_data.action == jump
    curves = fcurves_of(ob, jump)
    assert any(fc.data_path.endswith(".location") for fc in curves)
    assert sum(fc.data_path.endswith(".rotation_euler") for fc in curves) >= 6
    for fc in curves:
        frames = [kp.co[0] for kp in fc.keyframe_points]
        assert set(frames) >= {1, 8, 14, 20, 30} and len(frames) <= 7, (fc.data_path, frames)
        for kp in fc.keyframe_points:
            assert (kp.interpolation, kp.handle_left_type, kp.handle_right_type) == (
                "BEZIER", "AUTO_CLAMPED", "AUTO_CLAMPED")
    read = read_action(ob)
    assert read.warnings == [] and read.motion.n_frames == 30 and read.motion.fps == 24.0
    hips = positions(ob, read, "Hips")
    assert np.ptp(hips[:, 2]) > 0.3 and hips[0, 1] - hips[-1, 1] > 0.5
    assert positions(ob, read, "LeftFoot")[:, 2].min() > 0.07   # the feet stay out of the ground


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_committed_sample_matches_script(bpy, generated, name):
    fresh = summary(bpy, open_blend(bpy, generated[0] / name))
    ob = open_blend(bpy, COMMITTED / name)
    assert bpy.data.version[:2] == (4, 2), (
        f"{name} was saved by Blender {bpy.data.version}: regenerate it with the 4.2.23 venv "
        "so that Blender 4.2 can open it")
    committed = summary(bpy, ob)
    assert {a: v["frames"] for a, v in committed["actions"].items()} == EXPECTED[name]
    fresh_positions, committed_positions = fresh.pop("positions"), committed.pop("positions")
    assert committed == fresh, "sample_blends/ is out of date: rerun scripts/make_samples.py with bpy 4.2.23"
    for action, p in fresh_positions.items():
        np.testing.assert_allclose(committed_positions[action], p, atol=1e-4, err_msg=action)
