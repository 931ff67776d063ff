"""Transition on Blender data, checked with Blender's own evaluation (frame_set + pose bones).

Clips: the CMU 12_01 walk and the CMU 02_01 walk (another subject: other rests, 120.0048 fps
against 120.00048), both real mocap from ../shared/mocap.
"""
import math
import re

import numpy as np
import pytest

from tests.builders import blender_pose_matrices, curves_by_path, make_y_up, rotation_angle, run_edit
from tests.conftest import CMU_METRES


def world_pose(bpy, ob, frames):
    """(F, J, 4, 4) world matrices of every bone (object matrix included), armature bone order."""
    return np.array(ob.matrix_world) @ blender_pose_matrices(bpy, ob, frames)


def root_ground_and_heading(pose, up=np.array([0.0, 0.0, 1.0])):
    """Root (bone 0) ground position (F, 3) and yaw (F,) about world Z of its Y axis (the bone axis)."""
    p = pose[:, 0, :3, 3]
    y = pose[:, 0, :3, 1]
    return p - (p @ up)[:, None] * up, np.arctan2(y[:, 1], y[:, 0])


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
    # Subject 02's legs are 2.9 % longer than 12's (1.096 m, 1.064 m): one size, nothing scaled.
    assert not [w for w in result.warnings if "differ in size" in w]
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


def test_a_smaller_subject_is_scaled_to_a_s_size(bpy, mocap_dir, walk):
    """The wave's subject (13) has legs 1.166 m long against the walk's 1.064 m: a warning with the
    numbers, and after the blend the pelvis's path is the wave's scaled by 0.913 (its ground distances
    between frames), its floor the walk's."""
    from addon.blender.files import import_bvh
    wave = import_bvh(mocap_dir / "cmu-13_26.bvh", scale=CMU_METRES, update_scene=False)
    bpy.context.view_layer.objects.active = walk
    result = run_edit("transition", walk, to_action=wave.animation_data.action.name, cut=(400.0, 900.0),
                      blend=24.0)
    (warning,) = [w for w in result.warnings if "differ in size" in w]
    assert "legs 1.064 m in cmu_12_01_walk, 1.166 m in cmu-13_26 (ratio 0.913)" in warning
    ratio = float(re.search(r"ratio ([0-9.]+)", warning).group(1))
    k = np.arange(424, 524, 5)
    p_out = world_pose(bpy, walk, k)[:, 0, :3, 3]
    p_b = world_pose(bpy, wave, 900 + (k - 400))[:, 0, :3, 3]
    d = lambda p: np.linalg.norm(p[:, None, :2] - p[None, :, :2], axis=-1)
    np.testing.assert_allclose(d(p_out), ratio * d(p_b), atol=5e-4 * d(p_b).max() + 1e-6)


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
                      blend=24.0, scale_root="none")       # subject 13 is 9 % smaller: kept as it is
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


# --------------------------------------------------------------------------- generated takes
# BVH walks written by tests/bvh_takes.py, imported as a user would: a static all-zero top joint
# above the pelvis, pelvis OFFSETs that differ, bodies of other sizes, other rates.

def _take(bpy, tmp_path, name, active=False, **kwargs):
    from addon.blender.files import import_bvh
    from tests.bvh_takes import walk_bvh
    ob = import_bvh(walk_bvh(tmp_path / f"{name}.bvh", **kwargs), update_scene=active)
    if active:
        bpy.context.view_layer.objects.active = ob
    return ob


def _hips_world(bpy, ob, frames):
    names = [pb.name for pb in ob.pose.bones]
    return world_pose(bpy, ob, frames)[:, names.index("Hips"), :3, 3]


@pytest.mark.parametrize("static_top", [True, False])
def test_a_static_top_joint_aligns_the_pelvis_without_a_slide(bpy, tmp_path, static_top):
    """B starts 2 m away, turned 90 degrees. Aligned on a static top joint (it never moves) B stayed
    there and the blend slid the body 2 m in 6 frames: 30.3 m/s. Aligned on the pelvis, the pelvis
    moves at the walk's own speed (1.2 m/s) through the blend, and after it B's path is rigid."""
    a = _take(bpy, tmp_path, "a", active=True, fps=30, frames=60, static_top=static_top)
    b = _take(bpy, tmp_path, "b", fps=30, frames=60, static_top=static_top, start=(2.0, 0.0), yaw=90)
    at_cut = _hips_world(bpy, a, [40])[0]
    result = run_edit("transition", a, to_action=b.animation_data.action.name, cut=(40.0, 10.0), blend=6.0)
    p = _hips_world(bpy, a, np.arange(30, 61))
    speed = np.linalg.norm(np.diff(p, axis=0), axis=-1) * 30
    assert speed.max() < 1.3, speed.max()
    np.testing.assert_allclose(p[10, :2], at_cut[:2], atol=1e-6)
    k = np.arange(47, 61)
    d = lambda q: np.linalg.norm(q[:, None, :2] - q[None, :, :2], axis=-1)
    p_out, p_b = _hips_world(bpy, a, k), _hips_world(bpy, b, 10 + k - 40)
    np.testing.assert_allclose(d(p_out), d(p_b), atol=1e-5)
    np.testing.assert_allclose(p_out[:, 2], p_b[:, 2], atol=1e-5)
    if static_top:              # the static joint keeps its zero channels: nothing above the pelvis moves
        ref = world_pose(bpy, a, [30, 45, 60])[:, [pb.name for pb in a.pose.bones].index("Reference")]
        np.testing.assert_allclose(ref[:, :3, 3], 0.0, atol=1e-6)
    assert result.to_json()["frame_end"] == 40 + 50


@pytest.mark.parametrize("static_top", [True, False])
def test_a_pelvis_offset_that_differs_plays_where_b_plays(bpy, tmp_path, static_top):
    """Two takes of one walk whose pelvis OFFSETs differ by (5, 30, -20) cm: every joint after the
    blend is where B plays it (carried relative to B's own rest it was 30-36 cm off)."""
    a = _take(bpy, tmp_path, "a", active=True, fps=30, frames=60, static_top=static_top)
    b = _take(bpy, tmp_path, "b", fps=30, frames=60, static_top=static_top, hips_offset=(0.05, 0.3, -0.2))
    run_edit("transition", a, to_action=b.animation_data.action.name, cut=(30.0, 30.0), blend=6.0)
    k = np.arange(37, 61)
    out, played = world_pose(bpy, a, k)[..., :3, 3], world_pose(bpy, b, k)[..., :3, 3]
    assert np.linalg.norm(out - played, axis=-1).max() < 1e-5


def test_a_flattened_armature_is_refused_in_one_line(bpy, tmp_path):
    """Scaled to zero on an axis it has no up to align on (it was numpy's LinAlgError)."""
    from addon.core.errors import InputError
    a = _take(bpy, tmp_path, "a", active=True, fps=30, frames=20)
    a.scale = (0.0, 1.0, 1.0)
    bpy.context.view_layer.update()
    actions = set(bpy.data.actions)
    with pytest.raises(InputError, match="is flattened"):
        run_edit("transition", a, to_action=a.animation_data.action.name, cut=(10.0, 5.0))
    assert set(bpy.data.actions) == actions


def _lowest_heights(bpy, ob, frames):
    """(F,) the lowest bone head or tail (head + bone axis * length) in the world at each frame: the toes."""
    pose = world_pose(bpy, ob, frames)
    lengths = np.array([b.length for b in ob.data.bones])
    heads = pose[..., 2, 3]
    return np.minimum(heads, heads + pose[..., 2, 1] * lengths).min(axis=1)


@pytest.mark.parametrize("scale_root", ["auto", "none"])
def test_a_smaller_body_walks_on_a_s_floor_at_a_s_scale(bpy, tmp_path, scale_root):
    """B is the walk of a body 0.8 times A's. Auto: its root translation is scaled by 1.25, so after
    the blend its feet are on A's floor (the toes' lowest height A's, within 1 mm; with B's own root
    height they sank 19 cm) and the pelvis travels 1.25 times B's speed; a warning gives the numbers."""
    a = _take(bpy, tmp_path, "a", active=True, fps=30, frames=60)
    b = _take(bpy, tmp_path, "b", fps=30, frames=60, size=0.8)
    floor_a = np.median(_lowest_heights(bpy, a, np.arange(1, 61)))
    speed_b = np.linalg.norm(np.diff(_hips_world(bpy, b, [20, 50]), axis=0)[0, :2]) / 1.0
    result = run_edit("transition", a, to_action=b.animation_data.action.name, cut=(30.0, 10.0), blend=6.0,
                      scale_root=scale_root)
    (warning,) = [w for w in result.warnings if "differ in size" in w]
    assert "legs 0.962 m in a, 0.769 m in b (ratio 1.250)" in warning
    k = np.arange(37, 61)
    floor_out = np.median(_lowest_heights(bpy, a, k))
    speed_out = np.linalg.norm(np.diff(_hips_world(bpy, a, [40, 55]), axis=0)[0, :2]) / 0.5
    if scale_root == "auto":
        assert "scaled by 1.250" in warning
        assert abs(floor_out - floor_a) < 1e-3, (floor_out, floor_a)
        assert speed_out == pytest.approx(1.25 * speed_b, rel=1e-4)
    else:
        assert "--scale-root auto scales it" in warning
        assert floor_out - floor_a == pytest.approx(-0.19, abs=0.01)
        assert speed_out == pytest.approx(speed_b, rel=1e-4)


def test_one_size_has_no_size_warning(bpy, tmp_path):
    a = _take(bpy, tmp_path, "a", active=True, fps=30, frames=60)
    b = _take(bpy, tmp_path, "b", fps=30, frames=60, size=1.02)
    result = run_edit("transition", a, to_action=b.animation_data.action.name, cut=(30.0, 10.0), blend=6.0)
    assert not [w for w in result.warnings if "differ in size" in w]


@pytest.mark.parametrize("renamed, refused", [(3, False), (12, True)])
def test_few_bones_in_common_warn_and_below_half_refuse(bpy, tmp_path, renamed, refused):
    """B's armature has only some of A's bones (the others renamed): the missing ones would hold their
    rest pose after the cut. A warning counts them; below half the transition is refused unless
    allowed (--allow-few-bones), and nothing is changed."""
    from addon.core.errors import InputError
    a = _take(bpy, tmp_path, "a", active=True, fps=30, frames=40)
    b = _take(bpy, tmp_path, "b", fps=30, frames=40)
    for bone in list(b.data.bones)[-renamed:]:
        bone.name = "other_" + bone.name
    to = b.animation_data.action.name
    kept = 17 - renamed
    if refused:
        actions = set(bpy.data.actions)
        with pytest.raises(InputError, match=f"has {kept} of A's 17 bones.*fewer than half.*--allow-few-bones"):
            run_edit("transition", a, to_action=to, cut=(20.0, 10.0))
        assert set(bpy.data.actions) == actions
    result = run_edit("transition", a, to_action=to, cut=(20.0, 10.0), allow_few_bones=refused)
    (warning,) = [w for w in result.warnings if "bones" in w]
    assert f"clip B's armature has {kept} of A's 17 bones: the other {renamed}" in warning


def _with_files(name, ob, **options):
    """Run edit ``name`` resolving FILE[:ACTION] options as the command line does."""
    from addon.blender.edits import edit_named
    from addon.blender.edits.base import EditContext
    from addon.blender.files import FileActions
    edit = edit_named(name)
    with FileActions() as files:
        return edit(ob, edit.options(**options), EditContext(resolve=files))


def test_a_one_frame_clip_a_with_the_automatic_cut(bpy, tmp_path):
    """A holds one pose (a one-frame BVH): the automatic cut is at that frame (it was numpy's
    ValueError 'need at least one array to stack'); the output is A's pose, then B."""
    from tests.bvh_takes import walk_bvh
    a = _take(bpy, tmp_path, "a", active=True, fps=30, frames=1)
    result = _with_files("transition", a, to_action=str(walk_bvh(tmp_path / "b.bvh", fps=30, frames=40)))
    assert result.to_json()["cut_a"] == 1.0
    assert result.to_json()["frame_end"] == 1 + 40 - 1 - result.to_json()["cut_b"] + 1


def test_a_clip_b_of_more_keys_than_an_edit_writes_is_refused(bpy, tmp_path):
    """B's frame time is 10000 s: 40 frames last 390000 s, 11.7 million frames at A's 30 fps
    (it was a 43 GiB MemoryError). Refused before anything is made."""
    from addon.core.errors import InputError
    from tests.bvh_takes import walk_bvh
    a = _take(bpy, tmp_path, "a", active=True, fps=30, frames=40)
    slow = walk_bvh(tmp_path / "slow.bvh", fps=1e-4, frames=40)
    source = a.animation_data.action
    with pytest.raises(InputError, match=r"clip B lasts 390000 s: at 30 fps that is 11,700,001 frames .* "
                                         r"more than the 100,000,000 an edit writes"):
        _with_files("transition", a, to_action=str(slow))
    assert a.animation_data.action == source and not [x for x in bpy.data.actions if ">" in x.name]


@pytest.mark.parametrize("fps_a, fps_b", [(5, 24), (100, 60), (24, 120)])
def test_the_result_keeps_the_higher_rate_and_plays_b_as_blender_does(bpy, tmp_path, fps_a, fps_b):
    """A and B are one walk taken at two rates, cut at the same time (2 s): from the end of the blend on
    the result is B as Blender plays it at the output's times, at the higher rate. At A's rate it was
    decimated (5 fps: B's 24 fps detail lost between frames) or slerped between B's keys (60 onto 100 fps:
    0.8-1.4 degrees off B's Euler curves as played)."""
    from tests.bvh_takes import walk_bvh
    a = _take(bpy, tmp_path, "a", active=True, fps=fps_a, frames=4 * fps_a)
    path_b = walk_bvh(tmp_path / "b.bvh", fps=fps_b, frames=4 * fps_b)
    reference = _take(bpy, tmp_path, "reference", fps=fps_b, frames=4 * fps_b)   # B's keys on frames 1, 2, ...
    result = _with_files("transition", a, to_action=str(path_b), cut=(1.0 + 2 * fps_a, 1.0 + 2 * fps_b),
                         blend=0.2 * fps_a)
    assert result.to_json()["fps"] == max(fps_a, fps_b)
    step = fps_a / max(fps_a, fps_b)                       # A's scene frames per output frame
    k = np.arange(0.25 * max(fps_a, fps_b), 1.5 * max(fps_a, fps_b))   # 0.25 s .. 1.5 s after the cut
    out = world_pose(bpy, a, 1.0 + 2 * fps_a + k * step)[..., :3, 3]
    played = world_pose(bpy, reference, 1.0 + 2 * fps_b + k * fps_b / max(fps_a, fps_b))[..., :3, 3]
    assert np.linalg.norm(out - played, axis=-1).max() < 2e-5


def test_a_s_keys_between_frames_stay_as_they_are_before_the_cut(bpy, tmp_path):
    """A's leg curves keyed 0.4 frames later than its other curves (keys between whole frames, as FBX and
    glTF files have them): before the cut the result plays A exactly, between frames too."""
    from addon.blender import compat
    a = _take(bpy, tmp_path, "a", active=True, fps=30, frames=60)
    for fc in compat.channels_for(a, a.animation_data.action).fcurves:
        if "Leg" in fc.data_path:
            for kp in fc.keyframe_points:
                kp.co[0] += 0.4
                kp.handle_left[0] += 0.4
                kp.handle_right[0] += 0.4
            fc.update()
    frames = np.arange(2.0, 30.0, 0.3)
    want = world_pose(bpy, a, frames)[..., :3, 3]
    b = _take(bpy, tmp_path, "b", fps=30, frames=60)
    run_edit("transition", a, to_action=b.animation_data.action.name, cut=(31.0, 20.0))
    got = world_pose(bpy, a, frames)[..., :3, 3]
    assert np.linalg.norm(got - want, axis=-1).max() < 1e-5


def test_the_default_blend_follows_the_offset_and_a_visible_seam_is_reported(bpy, tmp_path):
    """Idle into idle (legs swaying 3 degrees, B half a cycle later) cut where they differ most: the old
    fixed 0.2 s blend (6 frames) makes the seam move 2.7 times the clips' own steps, and says so in
    a warning; the default chosen from the offset (28 frames) keeps the seam at the clips' own steps."""
    a = _take(bpy, tmp_path, "a", active=True, fps=30, frames=90, speed=0.0, steps=0.5, swing=3.0)
    b = _take(bpy, tmp_path, "b", fps=30, frames=90, speed=0.0, steps=0.5, swing=3.0, phase=math.pi)
    fixed = run_edit("transition", a, to_action=b.animation_data.action.name, cut=(46.0, 46.0), blend=6.0)
    seam = fixed.to_json()["quality"]["seam"]
    assert seam["step_cm"] > 2.5 * seam["a_step_cm"]
    (warning,) = [w for w in fixed.warnings if "seam" in w]
    assert re.search(r"the seam moves a joint 0\.75 cm per frame, 2\.7 times the clips' own steps", warning)
    chosen = run_edit("transition", a, from_action=fixed.to_json()["from_action"], to_action=b.animation_data.action.name,
                      cut=(46.0, 46.0))
    seam = chosen.to_json()["quality"]["seam"]
    assert chosen.to_json()["blend_frames"] == 28.0
    assert seam["step_cm"] <= 1.01 * max(seam["a_step_cm"], seam["b_step_cm"])
    assert not [w for w in chosen.warnings if "seam" in w]


def _gltf_take(bpy, tmp_path, name, **kwargs):
    """A walk with a static top joint renamed ``_rootJoint``, written by Blender's glTF exporter
    and imported back (the glTF importer's bone orientations, its keys on the scene's frames)."""
    from addon.blender.importers import import_motion
    ob = _take(bpy, tmp_path, name, static_top=True, **kwargs)
    ob.data.bones["Reference"].name = "_rootJoint"
    bpy.ops.object.select_all(action="DESELECT")
    ob.select_set(True)
    bpy.context.view_layer.objects.active = ob
    path = tmp_path / f"{name}.glb"
    bpy.ops.export_scene.gltf(filepath=str(path), export_format="GLB", use_selection=True, export_animations=True)
    bpy.data.objects.remove(ob)
    (imported,) = import_motion(path)
    return imported


@pytest.mark.skipif("not __import__('bpy').app.version >= (4, 3, 0)",
                    reason="the bpy 4.2 module crashes at exit after its glTF exporter ran")
def test_a_gltf_rootjoint_above_the_pelvis_aligns_on_the_pelvis(bpy, tmp_path):
    """glTF files put a static ``_rootJoint`` above the hips: B (2 m away, turned 90 degrees) is aligned
    on the pelvis, which moves at the walk's speed through the blend (on _rootJoint it slid)."""
    bpy.context.scene.render.fps = 30
    a = _gltf_take(bpy, tmp_path, "a", fps=30, frames=60)
    b = _gltf_take(bpy, tmp_path, "b", fps=30, frames=60, start=(2.0, 0.0), yaw=90)
    assert a.data.bones[0].name == "_rootJoint" and a.data.bones["Hips"].parent.name == "_rootJoint"
    bpy.context.view_layer.objects.active = a
    first = min(float(curve[0, 0]) for curve in curves_by_path(a, a.animation_data.action).values())
    cut = first + 30
    before = _hips_world(bpy, a, [cut])[0]
    run_edit("transition", a, to_action=b.animation_data.action.name, cut=(cut, first + 10), blend=6.0)
    p = _hips_world(bpy, a, np.arange(cut - 10, cut + 20))
    assert np.linalg.norm(np.diff(p, axis=0), axis=-1).max() * 30 < 1.3
    np.testing.assert_allclose(p[10, :2], before[:2], atol=1e-5)


@pytest.mark.skipif("not __import__('bpy').app.version >= (4, 3, 0)",
                    reason="the bpy 4.2 module crashes at exit after its glTF exporter ran")
def test_a_120_hz_gltf_on_a_24_fps_scene_keeps_its_keys_and_rate(bpy, tmp_path):
    """A glTF at 120 Hz lands on a 24 fps scene with keys every 0.2 frames: the result keeps A's keys
    before the cut where they are (starting where A starts) and runs at 120 Hz after it (it was thinned
    to the scene's 24 fps)."""
    bpy.context.scene.render.fps = 120
    a = _gltf_take(bpy, tmp_path, "a", fps=120, frames=240)
    bpy.context.scene.render.fps = 24
    from addon.blender.importers import import_motion
    bpy.data.objects.remove(a)
    (a,) = import_motion(tmp_path / "a.glb")
    b = _take(bpy, tmp_path, "b", fps=24, frames=48)
    bpy.context.view_layer.objects.active = a
    source = curves_by_path(a, a.animation_data.action)
    first = min(float(keys[0, 0]) for keys in source.values())
    want = world_pose(bpy, a, first + np.arange(0, 20.0, 0.1))[..., :3, 3]
    result = run_edit("transition", a, to_action=b.animation_data.action.name, cut=(first + 20.0, 10.0))
    assert result.to_json()["fps"] == pytest.approx(120.0) and result.to_json()["frame_start"] == pytest.approx(first)
    got = curves_by_path(a, result.action)
    hips = [k for k in got if '"Hips"' in k[0] and k[0].endswith("location")][0]
    steps = np.diff(got[hips][:, 0])
    np.testing.assert_allclose(steps, 0.2, atol=1e-4)                     # A's 0.2-frame keys, then 120 Hz
    np.testing.assert_allclose(world_pose(bpy, a, first + np.arange(0, 20.0, 0.1))[..., :3, 3], want, atol=1e-5)


def test_the_automatic_cut_under_a_static_top_joint_joins_in_phase(bpy, tmp_path):
    """B is A's walk half a stride later, 2 m away and turned, under a static 'Reference': the cut search
    compares poses aligned on the pelvis and finds frames in phase (the seam within the clips' own
    steps); on the reference the offset to B's pelvis dominated every pair."""
    a = _take(bpy, tmp_path, "a", active=True, fps=30, frames=90, static_top=True)
    b = _take(bpy, tmp_path, "b", fps=30, frames=90, static_top=True, start=(2.0, 0.0), yaw=90, phase=math.pi / 2)
    result = run_edit("transition", a, to_action=b.animation_data.action.name)
    seam = result.to_json()["quality"]["seam"]
    assert seam["step_cm"] <= 1.05 * max(seam["a_step_cm"], seam["b_step_cm"]), seam
    t_a, t_b = (result.to_json()["cut_a"] - 1) / 30, (result.to_json()["cut_b"] - 1) / 30
    stride = 2.0                                          # one stride (two steps) every 2 s at 1 step/s
    assert abs(((t_a - t_b - 0.5) + stride / 2) % stride - stride / 2) < 0.05, (t_a, t_b)


def test_a_clip_spanning_more_keys_than_an_edit_writes_is_refused_before_it_is_read(bpy):
    """B keyed at frames 1 and 400,000 on 40 bones (about 400 F-curves): read on every frame that is
    over 150 million keys. Refused in one line before anything is sampled."""
    from addon.core.errors import InputError
    from tests.builders import animate_randomly, random_tree
    rng = np.random.default_rng(5)
    ob = random_tree(bpy, 40, rng)
    animate_randomly(bpy, ob, rng, frames=[1.0, 2.0, 3.0], action_name="A").use_fake_user = True
    animate_randomly(bpy, ob, rng, frames=[1.0, 400_000.0], action_name="Long").use_fake_user = True
    from addon.blender import compat
    compat.assign_action(ob, bpy.data.actions["A"])
    with pytest.raises(InputError, match=r"action 'Long' spans 400,000 frames of \d+ F-curves, [\d,]+ keys: more "
                                         r"than the 100,000,000 an edit writes"):
        run_edit("transition", ob, to_action="Long")
    assert ob.animation_data.action.name == "A"


def _ground_distance(bpy, ob, bone, first, last):
    """The ground-plane distance (world metres) between ``bone``'s head at two frames, as Blender
    plays the armature (frame_set + pose bone matrices)."""
    heads = world_pose(bpy, ob, [first, last])[:, [b.name for b in ob.data.bones].index(bone), :3, 3]
    return float(np.linalg.norm(heads[1, :2] - heads[0, :2]))


def test_the_worst_foot_slide_near_the_cut_is_said_in_words_and_marked(bpy, mocap_dir, walk):
    """Walk into wave with the automatic cut: the report names the planted foot that slides furthest
    near the cut, in centimetres over frames (Blender's own evaluation of that bone at those two frames
    gives the same distance), and the timeline gets a "Cut" and a "Blend end" marker; a second run
    replaces them, a marker of the user's (even one named "Cut") stays."""
    from addon.blender.files import import_bvh
    wave = import_bvh(mocap_dir / "cmu-13_26.bvh", scale=CMU_METRES, update_scene=False)
    bpy.context.view_layer.objects.active = walk
    scene = bpy.context.scene
    scene.timeline_markers.new("Cut", frame=5)              # the user's own
    result = run_edit("transition", walk, to_action=wave.animation_data.action.name)
    slide = result.to_json()["quality"]["worst_slide"]
    d = result.to_json()
    assert f"cut at frame {d['cut_a']:g} of {d['from_action']}, frame {d['cut_b']:g} of {d['to_action']}" \
        in result.message
    assert slide["foot"] in ("LeftToeBase", "RightToeBase", "LeftFoot", "RightFoot"), slide
    side = "left" if slide["foot"].startswith("Left") else "right"
    cm = 100 * slide["m"]
    words = f"{side} foot ({slide['foot']}) slides {cm:.0f} cm over {slide['frames']:g} frames"
    assert words in result.message, (words, result.message)
    assert slide["first_frame"] >= d["cut_a"] - 120 and slide["last_frame"] <= d["cut_a"] + d["blend_frames"] + 120
    assert _ground_distance(bpy, walk, slide["foot"], slide["first_frame"], slide["last_frame"]) == \
        pytest.approx(slide["m"], rel=0.02, abs=0.002)
    assert slide["m"] > slide["a_m"] and slide["m"] > slide["b_m"]     # the skate is the edit's, not the capture's
    marks = sorted((m.name, m.frame) for m in scene.timeline_markers)
    blend_end = round(d["cut_a"] + d["blend_frames"])
    assert marks == sorted([("Cut", 5), ("Cut", round(d["cut_a"])), ("Blend end", blend_end)])
    again = run_edit("transition", walk, to_action=wave.animation_data.action.name, cut=(300.0, 100.0))
    marks = sorted((m.name, m.frame) for m in scene.timeline_markers)
    blend_end = 300 + round(again.to_json()["blend_frames"])
    assert marks == sorted([("Cut", 5), ("Cut", 300), ("Blend end", blend_end)]), marks
