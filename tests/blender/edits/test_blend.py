"""Blend on Blender data, checked with Blender's own evaluation (frame_set + pose bones).

Clips: the CMU 12_01 walk (real mocap from ../shared/mocap) and its ``resample --factor 0.8``
result (the same walk at 0.8 times the speed: 655 frames for 524), made by the resample edit.
"""
import math

import numpy as np
import pytest

from tests.builders import blender_basis_matrices, curves_by_path, run_edit


@pytest.fixture
def walk_and_slow(bpy, walk):
    """(armature, the walk, the walk at 0.8 times the speed); the walk assigned."""
    source = walk.animation_data.action
    slow = run_edit("resample", walk, target="FACTOR", factor=0.8).action
    run_edit_assign(walk, source)
    return walk, source, slow


def run_edit_assign(ob, action):
    from addon.blender import compat
    compat.assign_action(ob, action)


def basis_quats(bpy, ob, frames):
    """(F, J, 4) the rotation of every pose bone's matrix_basis as Blender plays each (sub-)frame."""
    from addon.core import transforms as tf
    m = blender_basis_matrices(bpy, ob, frames)[..., :3, :3]
    return tf.rotation_to_quat(m / np.linalg.norm(m, axis=-2, keepdims=True))


def worst_nearest_degrees(poses, clip):
    """The largest, over the frames of ``poses`` (F, J, 4), of the largest joint angle (degrees) to the
    closest pose of ``clip`` (S, J, 4)."""
    worst = 0.0
    for q in poses:
        dots = np.abs(np.einsum("sjc,jc->sj", clip, q))
        worst = max(worst, float(np.degrees(2 * np.arccos(np.clip(dots, 0, 1))).max(axis=1).min()))
    return worst


def test_weight_zero_is_a_as_played_and_its_curves_bit_for_bit(bpy, walk_and_slow):
    walk, source, slow = walk_and_slow
    frames = np.arange(1, 525, 3)
    before = blender_basis_matrices(bpy, walk, frames)
    result = run_edit("blend", walk, with_action=slow.name, weight=0.0)
    assert walk.animation_data.action == result.action != source
    np.testing.assert_allclose(blender_basis_matrices(bpy, walk, frames), before, atol=1e-6)
    src, out = curves_by_path(walk, source), curves_by_path(walk, result.action)
    assert src.keys() == out.keys()
    assert all(np.array_equal(src[k], out[k]) for k in src)
    assert result.to_json()["timewarp"]["mode"] == "auto" and result.to_json()["weight"] == 0.0


def test_bones_outside_the_mask_keep_their_curves_bit_for_bit(bpy, walk_and_slow):
    walk, source, slow = walk_and_slow
    result = run_edit("blend", walk, with_action=slow.name, weight=0.7, root_bone="LeftArm")
    arm = {b.name for b in walk.data.bones["LeftArm"].children_recursive} | {"LeftArm"}
    src, out = curves_by_path(walk, source), curves_by_path(walk, result.action)
    assert src.keys() == out.keys()
    inside = {k for k in src if k[0].split('"')[1] in arm}
    assert inside and all(np.array_equal(src[k], out[k]) for k in src if k not in inside)
    assert any(not np.array_equal(src[k], out[k]) for k in inside)
    assert result.to_json()["timing"] == "a"                 # a mask keeps A's timeline


@pytest.mark.slow
def test_the_walk_blended_with_its_slow_copy_plays_only_poses_of_the_walk(bpy, walk_and_slow):
    walk, source, slow = walk_and_slow
    # The walk as Blender plays it, every 1/16 frame: the result's poses fall between its frames, and
    # a toe turns up to 8 degrees a frame at toe-off. Its first frame is CMU's T-pose, one frame from
    # the walk: the clip's poses from frame 2 on.
    clip = basis_quats(bpy, walk, np.arange(2, 524.01, 1 / 16))
    for weight in (0.3, 0.6):
        run_edit_assign(walk, source)
        result = run_edit("blend", walk, with_action=slow.name, weight=weight)
        first, last = result.to_json()["frame_start"], result.to_json()["frame_end"]
        assert 523 <= last - first <= 654                # the duration between the two clips'
        out = basis_quats(bpy, walk, np.arange(first + 3, last + 1))
        assert worst_nearest_degrees(out, clip) <= 1.0, weight
        low, high = result.to_json()["timewarp"]["slope_range"]
        assert 1 / 3 <= low <= 1.25 <= high <= 3
    # Frame by frame (no time warp) the two clips drift out of phase: poses no clip has.
    run_edit_assign(walk, source)
    result = run_edit("blend", walk, with_action=slow.name, weight=0.6, timewarp="none")
    out = basis_quats(bpy, walk, np.arange(result.to_json()["frame_start"] + 3, result.to_json()["frame_end"] + 1))
    assert worst_nearest_degrees(out, clip) > 5.0


@pytest.mark.parametrize("options, message", [
    ({"mask_bones": ("NoSuchBone",)}, "no bone named 'NoSuchBone'"),
    ({"root_bone": "NoSuchBone"}, "no bone named 'NoSuchBone'"),
    ({"weight_curve": "1:0,900:1"}, "weight curve's frame \\(900\\) is outside"),
    ({"mode": "add"}, "add mode needs a base"),
    ({"weight": 1.5}, "between 0 and 1"),
])
def test_bad_input_is_one_line_errors_and_changes_nothing(bpy, walk_and_slow, options, message):
    from addon.core.errors import InputError
    walk, source, slow = walk_and_slow
    actions = {a.name for a in bpy.data.actions}
    with pytest.raises(InputError, match=message):
        run_edit("blend", walk, with_action=slow.name, **options)
    assert {a.name for a in bpy.data.actions} == actions and walk.animation_data.action == source


def test_no_bones_in_common(bpy, walk, mocap_dir):
    from addon.blender.files import import_bvh
    from addon.core.errors import InputError
    daz = import_bvh(mocap_dir / "14_37.bvh", update_scene=False)
    with pytest.raises(InputError, match="no bones in common"):
        run_edit("blend", walk, with_action=daz.animation_data.action.name)


def test_add_of_the_walk_onto_itself_from_itself_is_the_walk(bpy, walk_and_slow):
    walk, source, slow = walk_and_slow
    frames = np.arange(1, 525, 7)
    before = blender_basis_matrices(bpy, walk, frames)
    run_edit("blend", walk, with_action=slow.name, mode="add", base_action=slow.name, weight=0.8)
    np.testing.assert_allclose(blender_basis_matrices(bpy, walk, frames), before, atol=1e-6)


def test_weight_one_without_warp_is_b_with_its_path_moved_onto_a(bpy, walk_and_slow):
    from addon.blender import compat
    walk, source, slow = walk_and_slow
    # B recorded elsewhere: its root's location keys shifted (in the root's rest axes) by 1.5 units.
    for fc in compat.channels_for(walk, slow).fcurves:
        if fc.data_path == 'pose.bones["Hips"].location' and fc.array_index in (0, 2):
            for kp in fc.keyframe_points:
                kp.co[1] += 1.5
                kp.handle_left[1] += 1.5
                kp.handle_right[1] += 1.5
    frames = np.arange(1, 525, 4)
    run_edit_assign(walk, slow)
    want = blender_basis_matrices(bpy, walk, frames)
    want_hips = world_hips(bpy, walk, frames)
    run_edit_assign(walk, source)
    a_start = world_hips(bpy, walk, [1])[0]
    result = run_edit("blend", walk, with_action=slow.name, weight=1.0, timewarp="none")
    assert result.to_json()["frame_end"] == 524.0                # no warp: A's timeline, B at A's frames
    got = blender_basis_matrices(bpy, walk, frames)
    np.testing.assert_allclose(got[:, 1:, :3, :3], want[:, 1:, :3, :3], atol=1e-6)   # every joint's rotation
    np.testing.assert_allclose(got[:, 0, :3, :3], want[:, 0, :3, :3], atol=1e-6)     # the root's: no turn
    # The root's path: B's, moved on the ground (world XY) so that it starts where A's does.
    shift = want_hips[0] - a_start
    shift[2] = 0.0
    np.testing.assert_allclose(world_hips(bpy, walk, frames), want_hips - shift, atol=1e-5)
    assert np.linalg.norm(shift) > 0.05


def world_hips(bpy, ob, frames):
    scene = bpy.context.scene
    out = []
    for f in frames:
        scene.frame_set(int(f))
        out.append(np.array(ob.matrix_world) @ np.array(ob.pose.bones["Hips"].matrix) @ [0, 0, 0, 1.0])
    return np.array(out)[:, :3]


def local_rotations(pose, ob, names):
    """{bone: (F, 3, 3)} each bone's rotation relative to its parent in armature axes, from pose matrices
    (rest orientations taken out, so two armatures with other rests compare)."""
    order = [b.name for b in ob.data.bones]
    rest = {b.name: np.array(b.matrix_local)[:3, :3] for b in ob.data.bones}
    out = {}
    for name in names:
        parent = ob.data.bones[name].parent.name
        own = pose[:, order.index(name), :3, :3] @ rest[name].T
        up = pose[:, order.index(parent), :3, :3] @ rest[parent].T
        out[name] = up.swapaxes(-1, -2) @ own
    return out


def test_b_from_another_subject_at_another_rate_is_played_by_a_s_rests(bpy, two_walks):
    """The 02_01 walk (another subject: other rests, 120.0048 fps against 120.00048) at weight 1 without
    the warp: every bone's rotation relative to its parent, in armature axes, is B's at the same time."""
    from tests.builders import blender_pose_matrices, rotation_angle
    walk, other = two_walks
    result = run_edit("blend", walk, with_action=other.animation_data.action.name, weight=1.0, timewarp="none")
    k = np.arange(2, result.to_json()["frame_end"] + 1, 9)
    names = [b.name for b in walk.data.bones if b.parent is not None]
    out = local_rotations(blender_pose_matrices(bpy, walk, k), walk, names)
    fps_a, fps_b = 120.00047922325778, 1 / 0.008333
    theirs = local_rotations(blender_pose_matrices(bpy, other, 1 + (k - 1) * fps_b / fps_a), other, names)
    worst = max(math.degrees(rotation_angle(out[n], theirs[n]).max()) for n in names)
    assert worst < 0.5, worst
    assert result.to_json()["fps"] == pytest.approx(fps_a) and result.to_json()["quality"]["sign_flips"] == 0


def test_a_weight_curve_is_reported_and_its_zero_frames_are_a(bpy, walk_and_slow):
    walk, source, slow = walk_and_slow
    frames = np.arange(1, 100, 5)
    before = blender_basis_matrices(bpy, walk, frames)
    result = run_edit("blend", walk, with_action=slow.name, weight_curve="100:0,300:1,400:0.5", timing="a")
    assert result.to_json()["weight"] == [[100.0, 0.0], [300.0, 1.0], [400.0, 0.5]]
    # Before the first point the weight is held at 0: A's local channels there (the root's travel too,
    # since the weight has not changed yet).
    np.testing.assert_allclose(blender_basis_matrices(bpy, walk, frames), before, atol=1e-6)
    changed = blender_basis_matrices(bpy, walk, [350])[0]
    run_edit_assign(walk, source)
    assert np.abs(changed - blender_basis_matrices(bpy, walk, [350])[0]).max() > 1e-3


def test_y_up_armature_gives_the_same_world_motion(bpy, two_walks):
    """Mixamo-style: the object rotated 90 deg about X and scaled 0.01, the armature data Y-up; the
    walk blended with the 02_01 walk (time-warped, B turned and moved on the world's ground) moves
    in the world as the Z-up one does."""
    from addon.blender import compat
    from tests.blender.edits.test_transition import world_pose
    from tests.builders import make_y_up
    walk, other = two_walks
    source = walk.animation_data.action

    def blended_world_heads():
        result = run_edit("blend", walk, with_action=other.animation_data.action.name, weight=0.5)
        return world_pose(bpy, walk, np.arange(1, result.to_json()["frame_end"], 11))[..., :3, 3]
    z_up = blended_world_heads()
    compat.assign_action(walk, source)
    for ob in (walk, other):
        make_y_up(bpy, ob)                   # the actions' root keys are scaled with the armatures
    np.testing.assert_allclose(blended_world_heads(), z_up, atol=1e-5 * 1.7)
