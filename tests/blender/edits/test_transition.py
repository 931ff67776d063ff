"""Transition on Blender data, checked with Blender's own evaluation (frame_set + pose bones).

Clips: the CMU 12_01 walk and the CMU 02_01 walk (another subject: other rests, 120.0048 fps
against 120.00048), both real mocap from ../shared/mocap.
"""
import math

import numpy as np
import pytest

from tests.builders import blender_pose_matrices, make_y_up, rotation_angle, run_edit
from tests.conftest import CMU_METRES


def world_pose(bpy, ob, frames):
    """(F, J, 4, 4) world matrices of every bone (object matrix included), armature bone order."""
    return np.array(ob.matrix_world) @ blender_pose_matrices(bpy, ob, frames)


def root_ground_and_heading(pose, up=np.array([0.0, 0.0, 1.0])):
    """Root (bone 0) ground position (F, 3) and yaw (F,) about world Z of its Y axis (the bone axis)."""
    p = pose[:, 0, :3, 3]
    y = pose[:, 0, :3, 1]
    return p - (p @ up)[:, None] * up, np.arctan2(y[:, 1], y[:, 0])


@pytest.fixture
def two_walks(bpy, mocap_dir):
    from addon.blender.files import import_bvh
    walk = import_bvh(mocap_dir / "cmu_12_01_walk.bvh", scale=CMU_METRES)
    other = import_bvh(mocap_dir / "02_01.bvh", scale=CMU_METRES, update_scene=False)
    bpy.context.view_layer.objects.active = walk
    return walk, other


def test_frames_before_the_cut_are_a_and_after_the_blend_are_b(bpy, two_walks):
    walk, other = two_walks
    source = walk.animation_data.action
    frames_a = np.arange(1, 301)
    before = world_pose(bpy, walk, frames_a)
    fps_a = 120.00047922325778
    result = run_edit("transition", walk, to_action=other.animation_data.action.name, cut=(300.0, 40.0),
                      blend=24.0)
    assert walk.animation_data.action == result.action != source
    assert result.details.cut_a == 300.0 and result.details.blend_frames == 24.0
    np.testing.assert_allclose(world_pose(bpy, walk, frames_a), before, atol=1e-5)
    # From cut + blend on: each bone's rotation relative to its parent, in armature axes, is B's at the
    # same time (B's rests differ, and B is resampled from 120.0048 to 120.00048 fps).
    k = np.arange(300 + 24, result.frame_end + 1, 5)
    b_frames = result.details.cut_b + (k - 300) * (other_fps(bpy, other) / fps_a)
    out = blender_pose_matrices(bpy, walk, k)
    ob_b = blender_pose_matrices(bpy, other, b_frames)
    names_a, names_b = [b.name for b in walk.data.bones], [b.name for b in other.data.bones]
    worst = 0.0
    for j, bone in enumerate(walk.data.bones):
        if bone.parent is None:
            continue
        p, jb, pb = names_a.index(bone.parent.name), names_b.index(bone.name), names_b.index(bone.parent.name)
        rel = lambda m, c, q, rest_c, rest_q: (m[:, q, :3, :3] @ rest_q.T).swapaxes(-1, -2) @ (m[:, c, :3, :3] @ rest_c.T)
        rest = lambda ob, n: np.array(ob.data.bones[n].matrix_local)[:3, :3]
        l_out = rel(out, j, p, rest(walk, bone.name), rest(walk, bone.parent.name))
        l_b = rel(ob_b, jb, pb, rest(other, bone.name), rest(other, bone.parent.name))
        worst = max(worst, math.degrees(rotation_angle(l_out, l_b).max()))
    assert worst < 0.5, worst


def other_fps(bpy, other):
    """The 02_01 take's own rate: its BVH frame time 0.008333 s."""
    return 1 / 0.008333


def test_ground_alignment_at_the_cut_and_a_rigid_path_after(bpy, two_walks):
    walk, other = two_walks
    fps_a = 120.00047922325778
    at_cut_a = world_pose(bpy, walk, [300])
    result = run_edit("transition", walk, to_action=other.animation_data.action.name, cut=(300.0, 40.0),
                      blend=24.0)
    size = 1.7
    out = world_pose(bpy, walk, [300])
    g_out, h_out = root_ground_and_heading(out)
    g_a, h_a = root_ground_and_heading(at_cut_a)
    np.testing.assert_allclose(g_out, g_a, atol=1e-5 * size)
    assert abs(math.degrees(h_out[0] - h_a[0])) < 0.01
    # After the blend the root's ground path is B's under one rigid motion: distances between frames
    # kept; its height is B's.
    k = np.arange(330, result.frame_end + 1, 10)
    b_frames = result.details.cut_b + (k - 300) * (other_fps(bpy, other) / fps_a)
    p_out = world_pose(bpy, walk, k)[:, 0, :3, 3]
    p_b = world_pose(bpy, other, b_frames)[:, 0, :3, 3]
    d = lambda p: np.linalg.norm(p[:, None, :2] - p[None, :, :2], axis=-1)
    np.testing.assert_allclose(d(p_out), d(p_b), atol=1e-3)
    np.testing.assert_allclose(p_out[:, 2], p_b[:, 2], atol=1e-3)


def test_auto_cut_has_no_pop_over_the_blend_window(bpy, two_walks):
    walk, other = two_walks
    src_a = world_pose(bpy, walk, np.arange(1, 525))
    result = run_edit("transition", walk, to_action=other.animation_data.action.name)
    cut_a, blend = int(result.details.cut_a), int(result.details.blend_frames)
    out = world_pose(bpy, walk, np.arange(cut_a - 1, cut_a + blend + 1))[..., :3, 3]
    step = np.linalg.norm(np.diff(out, axis=0), axis=-1)                        # (frames, joints)
    near_a = np.linalg.norm(np.diff(src_a[cut_a - 1 - blend:cut_a + blend, :, :3, 3], axis=0), axis=-1).max(0)
    cut_b = result.details.cut_b
    b = world_pose(bpy, other, np.arange(max(1, cut_b - blend), cut_b + blend + 1))[..., :3, 3]
    near_b = np.linalg.norm(np.diff(b, axis=0), axis=-1).max(0)
    limit = 1.5 * np.maximum(near_a, near_b) + 0.001
    assert np.all(step <= limit[None]), (step / limit).max()
    q = result.quality
    assert q["feet"] == ["LeftToeBase", "RightToeBase"] and q["sign_flips"] == 0
    assert q["seam"]["step_cm"] <= 1.5 * max(q["seam"]["a_step_cm"], q["seam"]["b_step_cm"]) + 0.1


def test_a_clip_into_itself_at_the_same_frame_changes_nothing(bpy, walk):
    source = walk.animation_data.action
    before = world_pose(bpy, walk, np.arange(1, 525, 3))
    result = run_edit("transition", walk, to_action=source.name, cut=(200.0, 200.0))
    assert result.frame_end == 524.0
    np.testing.assert_allclose(world_pose(bpy, walk, np.arange(1, 525, 3)), before, atol=2e-5)


def test_y_up_armature_gives_the_same_world_motion(bpy, mocap_dir):
    """Mixamo-style: the object rotated 90 deg about X and scaled 0.01, the armature data Y-up;
    the world motion (and so the alignment on the ground) is the Z-up one's."""
    from addon.blender.files import import_bvh
    results = []
    for y_up in (False, True):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        walk = import_bvh(mocap_dir / "cmu_12_01_walk.bvh", scale=CMU_METRES)
        other = import_bvh(mocap_dir / "02_01.bvh", scale=CMU_METRES, update_scene=False)
        if y_up:
            for ob in (walk, other):
                make_y_up(bpy, ob)
        result = run_edit("transition", walk, to_action=other.animation_data.action.name, cut=(300.0, 40.0))
        results.append(world_pose(bpy, walk, np.arange(290, result.frame_end, 7))[..., :3, 3])
    np.testing.assert_allclose(results[1], results[0], atol=1e-5 * 1.7)


@pytest.mark.parametrize("kwargs, message", [
    ({"cut": (900.0, 10.0)}, "the cut in A"),
    ({"cut": (100.0, 5000.0)}, "the cut in B"),
    ({"window_a": (1.0, 9000.0)}, "window A's end"),
    ({"cut": (100.0, 330.0), "blend": 50.0}, "longer than what follows the cut in B"),
])
def test_bad_cuts_and_windows_are_one_line_errors(bpy, two_walks, kwargs, message):
    from addon.core.errors import InputError
    walk, other = two_walks
    actions = {a.name for a in bpy.data.actions}
    with pytest.raises(InputError, match=message):
        run_edit("transition", walk, to_action=other.animation_data.action.name, **kwargs)
    assert {a.name for a in bpy.data.actions} == actions


def test_no_bones_in_common(bpy, walk, mocap_dir):
    from addon.blender.files import import_bvh
    from addon.core.errors import InputError
    daz = import_bvh(mocap_dir / "14_37.bvh", update_scene=False)
    with pytest.raises(InputError, match="no bones in common"):
        run_edit("transition", walk, to_action=daz.animation_data.action.name)


def test_same_rate_clips_b_exactly_after_the_blend(bpy, mocap_dir, walk):
    """The walk into the wave (another subject, the same 120.00048 fps): from cut + blend on every
    bone's rotation relative to its parent, in armature axes, is the wave's to float32 precision,
    and the root's path is the wave's under one rigid motion (distances kept to 1e-6 of the size)."""
    from addon.blender.files import import_bvh
    wave = import_bvh(mocap_dir / "cmu-13_26.bvh", scale=CMU_METRES, update_scene=False)
    bpy.context.view_layer.objects.active = walk
    result = run_edit("transition", walk, to_action=wave.animation_data.action.name, cut=(400.0, 900.0),
                      blend=24.0)
    assert result.details.cut_b == 900.0
    k = np.arange(424, 524)
    out, ob_b = blender_pose_matrices(bpy, walk, k), blender_pose_matrices(bpy, wave, 900 + (k - 400))
    names_a, names_b = [b.name for b in walk.data.bones], [b.name for b in wave.data.bones]
    rest = lambda ob, n: np.array(ob.data.bones[n].matrix_local)[:3, :3]
    worst = 0.0
    for j, bone in enumerate(walk.data.bones):
        if bone.parent is None:
            continue
        p, jb, pb = names_a.index(bone.parent.name), names_b.index(bone.name), names_b.index(bone.parent.name)
        w = lambda m, c, ob, n: m[:, c, :3, :3] @ rest(ob, n).T
        l_out = w(out, p, walk, bone.parent.name).swapaxes(-1, -2) @ w(out, j, walk, bone.name)
        l_b = w(ob_b, pb, wave, bone.parent.name).swapaxes(-1, -2) @ w(ob_b, jb, wave, bone.name)
        worst = max(worst, rotation_angle(l_out, l_b).max())
    assert worst < 2e-6, worst         # float32 keys on both sides
    p_out = world_pose(bpy, walk, k)[:, 0, :3, 3]
    p_b = world_pose(bpy, wave, 900 + (k - 400))[:, 0, :3, 3]
    d = lambda p: np.linalg.norm(p[:, None, :2] - p[None, :, :2], axis=-1)
    np.testing.assert_allclose(d(p_out), d(p_b), atol=1e-6 * 1.7)
    np.testing.assert_allclose(p_out[:, 2], p_b[:, 2], atol=1e-6 * 1.7)
