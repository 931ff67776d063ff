"""The core's whole-motion mirror (addon.core.mirror) against Blender's own Paste X-Flipped, frame by
frame, on a symmetric rig built in Blender: every rotation mode, located and scaled bones, rolls mirrored."""
import numpy as np
import pytest

from tests.builders import ROTATION_MODES, animate_randomly, core_order, edit_armature

SIDES = [("Arm", (0.2, 0, 1.45), (0.5, 0.05, 1.4), 0.7, "Spine"),
         ("Hand", (0.5, 0.05, 1.4), (0.65, 0.1, 1.35), -0.4, "Arm"),
         ("Thigh", (0.1, 0, 0.95), (0.12, -0.02, 0.5), 1.1, "Hips"),
         ("Shin", (0.12, -0.02, 0.5), (0.1, 0.03, 0.08), -0.2, "Thigh")]


def symmetric_rig(bpy):
    """Centre bones in the X = 0 plane with no roll; each .R bone the .L one reflected, roll negated."""
    bones = [("Hips", None, (0, 0, 1), (0, 0, 1.1), 0.0, False),
             ("Spine", "Hips", (0, 0, 1.1), (0, 0.02, 1.5), 0.0, False)]
    for name, head, tail, roll, parent in SIDES:
        for side, x in (("L", 1), ("R", -1)):
            p = parent if parent in ("Spine", "Hips") else f"{parent}.{side}"
            bones.append((f"{name}.{side}", p, (x * head[0], head[1], head[2]), (x * tail[0], tail[1], tail[2]),
                          x * roll, False))
    return edit_armature(bpy, "Rig", bones)


def paste_flipped(bpy, ob, frames):
    """(F, J, 4, 4) pose matrices after Blender's Copy Pose + Paste X-Flipped at each frame."""
    out = []
    for f in frames:
        bpy.context.scene.frame_set(int(f))
        for pb in ob.pose.bones:
            if hasattr(pb, "select"):      # 5.0: selection lives on the pose bone
                pb.select = True
            else:
                pb.bone.select = True
        with bpy.context.temp_override(object=ob, active_object=ob, selected_pose_bones=list(ob.pose.bones)):
            bpy.ops.object.mode_set(mode="POSE")
            bpy.ops.pose.copy()
            bpy.ops.pose.paste(flipped=True)
        bpy.context.view_layer.update()
        out.append([np.array(pb.matrix) for pb in ob.pose.bones])
    return np.array(out)


@pytest.mark.parametrize("seed", [5, 6, 7])
def test_core_mirror_equals_paste_x_flipped(bpy, seed):
    """Each pair of bones shares a rotation mode, drawn at random (Blender's paste converts between
    two Euler orders through the source's stale quaternion, so a pair must agree, as on real rigs)."""
    from addon.blender import read
    from addon.core import fk
    from addon.core.mirror import mirror_motion, rest_asymmetry

    ob = symmetric_rig(bpy)
    frames = np.arange(1, 9)
    rng = np.random.default_rng(seed)
    modes = {}
    for name in ["Hips", "Spine"] + [s[0] for s in SIDES]:
        mode = ROTATION_MODES[rng.integers(len(ROTATION_MODES))]
        modes.update({name: mode, f"{name}.L": mode, f"{name}.R": mode})
    action = animate_randomly(bpy, ob, rng, frames, modes=modes, scale_sigma=0.1)
    motion = read.open_action(ob, action, bpy.context.scene).read().motion
    pairs = {n: bpy.utils.flip_name(n) for n in motion.skeleton.names if n.endswith(".L")}
    assert rest_asymmetry(motion.skeleton, pairs) == {}
    mirrored = mirror_motion(motion, pairs)
    ours = fk.local2global(mirrored.skeleton, mirrored.rotations, mirrored.locations, mirrored.scales)
    theirs = paste_flipped(bpy, ob, frames)[:, core_order(ob, motion.skeleton)]
    size = float(np.ptp(theirs[..., :3, 3].reshape(-1, 3), axis=0).max())
    assert np.abs(ours[..., :3, 3] - theirs[..., :3, 3]).max() <= 1e-5 * size
    assert np.abs(ours[..., :3, :3] - theirs[..., :3, :3]).max() <= 1e-5      # rotation and scale parts


def test_an_asymmetric_rest_is_named(bpy):
    from addon.blender.armature import skeleton_from_armature
    from addon.core.mirror import rest_asymmetry

    ob = symmetric_rig(bpy)
    with bpy.context.temp_override(active_object=ob, object=ob):
        bpy.ops.object.mode_set(mode="EDIT")
        ob.data.edit_bones["Hand.R"].roll += 0.2
        bpy.ops.object.mode_set(mode="OBJECT")
    sk = skeleton_from_armature(ob)
    pairs = {f"{name}.L": f"{name}.R" for name, *_ in SIDES}
    assert set(rest_asymmetry(sk, pairs)) == {"Hand.L", "Hand.R"}


def test_the_pure_python_flip_name_is_blenders(bpy):
    """``core.mirror.blender_flip_name`` against ``bpy.utils.flip_name`` on 20,000 names drawn from side
    words, separators, numbers and letters (both with and without strip_digits)."""
    import random

    from addon.core.mirror import blender_flip_name

    rng = random.Random(1)
    words = ["Left", "Right", "left", "right", "LEFT", "RIGHT", "L", "R", "l", "r", ".", "_", "-", " ", "Arm",
             "hand", "001", ".001", ".1a2", "ight", "eft", "x", ":"]
    letters = "lrLRabcftEIGHTighteft._- 0123456789:"
    for _ in range(10000):
        name = "".join(rng.choice(words) if rng.random() < 0.6 else rng.choice(letters)
                       for _ in range(rng.randint(0, 6)))
        for strip in (False, True):
            assert blender_flip_name(name, strip) == bpy.utils.flip_name(name, strip_digits=strip), name
