"""Reach on Blender data, checked with Blender's own evaluation (frame_set + pose bones): the hand's head on
the target inside the range, the action bit-identical outside the range and its blends, only the arm's
two bones rekeyed (rotations, in their own modes), clamped and reported out of reach, no pop."""
import math

import numpy as np
import pytest

from tests.builders import blender_pose_matrices, curves_by_path, edit_armature, key_curve, run_edit


def hand_heads(bpy, ob, bone, frames):
    """(F, 3) the bone's head in world space as Blender plays each frame."""
    pose = blender_pose_matrices(bpy, ob, frames)
    j = [b.name for b in ob.data.bones].index(bone)
    mw = np.array(ob.matrix_world)
    return pose[:, j, :3, 3] @ mw[:3, :3].T + mw[:3, 3]


def world_heads(bpy, ob, frames):
    pose = blender_pose_matrices(bpy, ob, frames)
    mw = np.array(ob.matrix_world)
    return pose[..., :3, 3] @ mw[:3, :3].T + mw[:3, 3]


def empty_at(bpy, name, location):
    ob = bpy.data.objects.new(name, None)
    bpy.context.scene.collection.objects.link(ob)
    ob.location = location
    return ob


def max_step(p):
    return np.linalg.norm(np.diff(p, axis=0), axis=-1).max()


def test_a_cmu_walk_reaches_a_cup_and_the_rest_is_bit_identical(bpy, walk):
    source = walk.animation_data.action
    frames = np.arange(1, 525)
    src_pose = blender_pose_matrices(bpy, walk, frames)
    src_hand = hand_heads(bpy, walk, "LeftHand", frames)
    cup = empty_at(bpy, "Cup", src_hand[250] + np.array([0.05, -0.08, 0.1]))
    walk.animation_data.action = source
    before = curves_by_path(walk, source)
    result = run_edit("reach", walk, bone="LeftHand", target="Cup", frame_range=(240, 260), blend=24)
    d = result.details
    assert d.chain == ["LeftArm", "LeftForeArm", "LeftHand"]
    assert d.unreached_frames == [] and d.reached_frames == 21 and d.max_miss_m < 1e-3
    out_pose = blender_pose_matrices(bpy, walk, frames)
    hand = hand_heads(bpy, walk, "LeftHand", frames)
    target = np.array(cup.matrix_world.translation)
    assert np.linalg.norm(hand[239:260] - target, axis=-1).max() < 1e-3          # frames 240..260
    outside = (frames < 240 - 24) | (frames > 260 + 24)
    assert np.array_equal(out_pose[outside], src_pose[outside])                    # bit for bit
    names = [b.name for b in walk.data.bones]
    moved = {names[j] for j in range(len(names)) if not np.array_equal(out_pose[:, j], src_pose[:, j])}
    arm = {"LeftArm", "LeftForeArm", "LeftHand", "LeftFingerBase", "LeftHandIndex1", "LThumb"}
    assert moved and moved <= arm                                                  # the arm and what hangs on it
    after = curves_by_path(walk, result.action)
    changed = {k[0] for k in before if not np.array_equal(before[k], after.get(k))}
    assert changed == {'pose.bones["LeftArm"].rotation_euler', 'pose.bones["LeftForeArm"].rotation_euler'}
    assert max_step(hand) <= 1.5 * max_step(src_hand) + 1e-3                       # no pop
    assert result.quality is not None and result.to_json()["reached_frames"] == 21


def arm_rig(bpy):
    """Root > Spine > UpperArm (quaternion) > ForeArm (axis-angle) > Hand (YXZ), rolls off the axes, on an
    object turned 90 deg about X and scaled 0.01 (as Mixamo's FBX rigs come in); a swinging, walking arm."""
    from mathutils import Matrix

    from addon.blender import compat
    bones = [("Root", None, (0, 0, 0), (0, 0, 10), 0.0, False),
             ("Spine", "Root", (0, 0, 10), (0, 0, 140), 0.2, True),
             ("UpperArm", "Spine", (20, 0, 140), (22, 3, 110), 0.7, False),
             ("ForeArm", "UpperArm", (22, 3, 110), (22, 8, 85), -0.4, True),
             ("Hand", "ForeArm", (22, 8, 85), (22, 9, 77), 0.3, True)]
    # Y-up armature data (heads given Z-up, turned -90 deg about X), the object turning it back.
    bones = [(n, p, (h[0], h[2], -h[1]), (t[0], t[2], -t[1]), r, c) for n, p, h, t, r, c in bones]
    ob = edit_armature(bpy, "Mixamo", bones, Matrix.Rotation(math.pi / 2, 4, "X") @ Matrix.Scale(0.01, 4))
    modes = {"Root": "XYZ", "Spine": "XYZ", "UpperArm": "QUATERNION", "ForeArm": "AXIS_ANGLE", "Hand": "YXZ"}
    for pb in ob.pose.bones:
        pb.rotation_mode = modes[pb.name]
    action, bag = compat.new_action_for(ob, "Swing")
    frames = np.arange(1, 61)
    t = (frames - 1) / 30.0
    a = 0.4 * np.sin(2 * np.pi * t)
    for i, v in enumerate([np.cos(a / 2), np.sin(a / 2), 0 * a, 0 * a]):
        key_curve(bpy, bag, ob, 'pose.bones["UpperArm"].rotation_quaternion', i, "UpperArm", frames, v)
    for i, v in enumerate([-0.4 - 0.2 * np.cos(2 * np.pi * t), 1 + 0 * t, 0.1 + 0 * t, 0 * t]):
        key_curve(bpy, bag, ob, 'pose.bones["ForeArm"].rotation_axis_angle', i, "ForeArm", frames, v)
    for i, v in enumerate([0.3 * np.sin(4 * np.pi * t), 0 * t, 0 * t]):
        key_curve(bpy, bag, ob, 'pose.bones["Hand"].rotation_euler', i, "Hand", frames, v)
    key_curve(bpy, bag, ob, 'pose.bones["Root"].location', 2, "Root", frames, 40 * t)    # walks along -Y (world)
    bpy.context.scene.render.fps = 30
    return ob, action


def test_a_scaled_y_up_rig_follows_a_moving_target_in_world_space(bpy):
    ob, source = arm_rig(bpy)
    frames = np.arange(1, 61)
    src_hand = hand_heads(bpy, ob, "Hand", frames)
    ball = empty_at(bpy, "Ball", src_hand[30] + np.array([0.03, -0.04, 0.06]))
    for f, dx in ((20, -0.03), (45, 0.03)):                    # the ball drifts sideways
        ball.location.x = src_hand[30, 0] + 0.03 + dx
        ball.keyframe_insert("location", index=0, frame=f)
    ob.animation_data.action = source
    before = curves_by_path(ob, source)
    result = run_edit("reach", ob, bone="Hand", target="Ball", frame_range=(25, 40), blend=20, hold="follow")
    hand = hand_heads(bpy, ob, "Hand", frames)
    path = []
    for f in range(25, 41):
        bpy.context.scene.frame_set(f)
        path.append(np.array(ball.matrix_world.translation))
    assert np.linalg.norm(hand[24:40] - np.array(path), axis=-1).max() < 1e-3      # metres, in the world
    assert result.details.reached_frames == 16
    after = curves_by_path(ob, result.action)
    changed = {k[0] for k in before if not np.array_equal(before[k], after.get(k))}
    assert changed == {'pose.bones["UpperArm"].rotation_quaternion', 'pose.bones["ForeArm"].rotation_axis_angle'}
    assert max_step(hand) <= 1.5 * max_step(src_hand) + 1e-3


def test_a_point_out_of_reach_is_clamped_at_the_sources_extension_and_reported(bpy):
    ob, source = arm_rig(bpy)
    frames = np.arange(1, 61)
    heads = world_heads(bpy, ob, frames)
    names = [b.name for b in ob.data.bones]
    ua, hd = names.index("UpperArm"), names.index("Hand")
    source_max = np.linalg.norm(heads[:, hd] - heads[:, ua], axis=-1).max()
    far = heads[30, ua] + np.array([0.0, -2.0, 0.0])             # two metres ahead of the shoulder
    ob.animation_data.action = source
    result = run_edit("reach", ob, bone="Hand", target=",".join(f"{v:.6f}" for v in far), frame_range=(20, 40),
                      blend=5)
    d = result.details
    assert d.unreached_frames == [float(f) for f in range(20, 41)] and d.reached_frames == 0
    assert d.max_reach_m == pytest.approx(source_max, rel=1e-5)
    out = world_heads(bpy, ob, frames)
    assert np.linalg.norm(out[:, hd] - out[:, ua], axis=-1).max() <= source_max + 1e-5
    assert d.max_miss_m == pytest.approx(np.linalg.norm(out[19:40, hd] - far, axis=-1).max(), abs=1e-4)
    assert "out of reach on 21 frames" in result.message
    assert [w for w in result.warnings if w.startswith("the target is out of Hand's reach on 21 frames (20..40)")]
