"""The three edits on real mocap, checked with Blender's own evaluation (frame_set + pose_bone)."""
import math

import numpy as np
import pytest

from addon.core import transforms as tf
from tests.conftest import CMU_METRES
from tests.builders import blender_pose_matrices


def world_heads_and_rotations(bpy, ob, frames):
    """Bone heads in world space (F, J, 3) and rotations from rest W = R(pose) R(rest)^-1 (F, J, 3, 3)."""
    pose = blender_pose_matrices(bpy, ob, frames)
    mw = np.array(ob.matrix_world)
    heads = pose[..., :3, 3] @ mw[:3, :3].T + mw[:3, 3]
    rest = np.array([np.array(b.matrix_local)[:3, :3] for b in ob.data.bones])
    w = pose[..., :3, :3] @ np.swapaxes(rest, -1, -2)
    return heads, w


def rotation_angle(a, b):
    """Angles (radians) between rotation matrices."""
    r = np.swapaxes(a, -1, -2) @ b
    skew = np.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]], -1)
    return np.arctan2(np.linalg.norm(skew, axis=-1) / 2, (np.trace(r, axis1=-2, axis2=-1) - 1) / 2)


def curves_by_path(ob, action):
    from addon.blender import compat
    from addon.blender.action_io import read_keys
    return {(fc.data_path, fc.array_index): read_keys(fc) for fc in compat.channels_for(ob, action).fcurves}


@pytest.mark.parametrize("name", ["cmu_12_01_walk.bvh", "131_01.bvh"])
def test_resample_fidelity_on_real_mocap(bpy, mocap_dir, name):
    from addon.blender.edit_actions import resample_action
    from addon.blender.files import import_bvh
    scene = bpy.context.scene
    for target in (30, 24, 30000 / 1001, 240):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        ob = import_bvh(mocap_dir / name, scale=CMU_METRES)
        scene = bpy.context.scene
        src_fps = scene.render.fps / scene.render.fps_base
        source = ob.animation_data.action
        first, last = source.frame_range
        duration = (last - first) / src_fps
        n_out = round(duration * target) + 1
        t = np.minimum(np.arange(n_out) / target, duration)
        t[-1] = duration  # the last output frame is the source's last pose, by design
        src_heads, src_w = world_heads_and_rotations(bpy, ob, first + t * src_fps)
        result = resample_action(ob, fps=target)
        assert scene.render.fps / scene.render.fps_base == pytest.approx(target)
        assert (scene.frame_start, scene.frame_end) == (int(first), int(first) + n_out - 1)
        out_frames = first + np.arange(n_out)
        heads, w = world_heads_and_rotations(bpy, ob, out_frames)
        pos_err = np.linalg.norm(heads - src_heads, axis=-1).max()
        rot_err = math.degrees(rotation_angle(w, src_w).max())
        assert pos_err < 1e-3, (target, pos_err)
        assert rot_err < 0.5, (target, rot_err)
        # The source action is untouched and kept.
        assert source.frame_range[:] == (first, last) and source.use_fake_user
        keys = curves_by_path(ob, result.action)
        assert all(len(k) == n_out and np.all(k[:, 0] == out_frames) for k in keys.values())


def test_resample_moves_pose_markers_and_reports(bpy, walk):
    from addon.blender.edit_actions import resample_action
    walk.animation_data.action.pose_markers.new("step").frame = 121
    result = resample_action(walk, fps=30)
    assert [(m.name, m.frame) for m in result.action.pose_markers] == [("step", 31)]
    assert result.message == (f"Resampled {walk.name}: 524 frames at 120 fps to 132 frames at 30 fps "
                              f"({result.action.name})")


def test_freeze_local_and_world_on_real_mocap(bpy, walk):
    from addon.blender.edit_actions import freeze_bones
    source = walk.animation_data.action
    before = curves_by_path(walk, source)
    frames = np.arange(1, 525)
    for space in ("LOCAL", "WORLD"):
        walk.animation_data.action = source
        result = freeze_bones(walk, ["LeftArm", "RightArm"], value="frame", frame=100, space=space)
        names = [b.name for b in walk.data.bones]
        pose = blender_pose_matrices(bpy, walk, frames)
        for bone in ("LeftArm", "RightArm"):
            j = names.index(bone)
            if space == "LOCAL":
                basis = []
                for f in (1, 200, 524):
                    bpy.context.scene.frame_set(f)
                    basis.append(np.array(walk.pose.bones[bone].matrix_basis))
                np.testing.assert_allclose(basis[1], basis[0], atol=1e-6)
                np.testing.assert_allclose(basis[2], basis[0], atol=1e-6)
            else:
                rest = np.array(walk.data.bones[bone].matrix_local)[:3, :3]
                w = pose[:, j, :3, :3] @ rest.T
                assert rotation_angle(w, w[99]).max() < 1e-5  # float32 F-curves
        after = curves_by_path(walk, result.action)
        changed = {k for k in before if not np.array_equal(before[k], after.get(k))}
        assert {k[0] for k in changed} == {'pose.bones["LeftArm"].rotation_euler',
                                          'pose.bones["RightArm"].rotation_euler'}
        assert curves_by_path(walk, source).keys() == before.keys()
        assert all(np.array_equal(before[k], v) for k, v in curves_by_path(walk, source).items())


def test_splice_wave_onto_walk_two_imports(bpy, mocap_dir, walk):
    from addon.blender.edit_actions import splice_actions
    from addon.blender.files import import_bvh
    wave = import_bvh(mocap_dir / "cmu-13_26.bvh", scale=CMU_METRES)
    lower = walk.animation_data.action
    before = curves_by_path(walk, lower)
    result = splice_actions(walk, wave.animation_data.action, wave, space="LOCAL")
    assert result.data["root_bone"] == "Spine1"
    sub = {walk.data.bones["Spine1"].name} | {b.name for b in walk.data.bones["Spine1"].children_recursive}
    after = curves_by_path(walk, result.action)
    for key, keys in before.items():
        bone = key[0].split('"')[1]
        if bone not in sub:
            np.testing.assert_array_equal(after[key], keys)
    # Parent-relative rotations in armature axes equal the wave's, at the same frames.
    frames = np.arange(1, 525, 7)
    _, w_out = world_heads_and_rotations(bpy, walk, frames)
    _, w_wave = world_heads_and_rotations(bpy, wave, frames)
    names = [b.name for b in walk.data.bones]
    wave_names = [b.name for b in wave.data.bones]
    worst = 0.0
    for bone in sub:
        j, p = names.index(bone), names.index(walk.data.bones[bone].parent.name)
        ju, pu = wave_names.index(bone), wave_names.index(wave.data.bones[bone].parent.name)
        l_out = np.swapaxes(w_out[:, p], -1, -2) @ w_out[:, j]
        l_up = np.swapaxes(w_wave[:, pu], -1, -2) @ w_wave[:, ju]
        worst = max(worst, rotation_angle(l_out, l_up).max())
    assert worst < 1e-5  # float32 keys
    # Outside the subtree the world positions are the walk's.
    heads, _ = world_heads_and_rotations(bpy, walk, frames)
    walk.animation_data.action = lower
    heads_lower, _ = world_heads_and_rotations(bpy, walk, frames)
    outside = [names.index(n) for n in names if n not in sub]
    np.testing.assert_array_equal(heads[:, outside], heads_lower[:, outside])


def test_splice_walk_with_itself_changes_nothing(bpy, walk):
    from addon.blender.edit_actions import splice_actions
    lower = walk.animation_data.action
    result = splice_actions(walk, lower)
    a, b = curves_by_path(walk, lower), curves_by_path(walk, result.action)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def test_splice_missing_bone_is_an_error(bpy, walk, mocap_dir):
    from addon.blender.edit_actions import splice_actions
    from addon.blender.files import import_bvh
    from addon.core.errors import InputError
    other = import_bvh(mocap_dir / "131_01.bvh", scale=CMU_METRES)
    with pytest.raises(InputError, match="is missing from the upper motion's armature"):
        splice_actions(walk, other.animation_data.action, other)


@pytest.mark.parametrize("target", [12, 30])
def test_resample_writes_what_every_curve_plays(bpy, target):
    """Bezier keys in every rotation mode, resampled on their own keys (24 to 12 fps: no
    interpolation is read) and between them (24 to 30 fps): each new key is the source
    curve's own evaluation at that time (fcurve.evaluate, Blender's independent oracle)."""
    from addon.blender import compat
    from addon.blender.edit_actions import resample_action
    from tests.builders import ROTATION_MODES, animate_randomly, random_tree
    rng = np.random.default_rng(8)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 24, 1.0
    ob = random_tree(bpy, len(ROTATION_MODES), rng)
    modes = {f"b{i}": m for i, m in enumerate(ROTATION_MODES)}
    source = animate_randomly(bpy, ob, rng, frames=np.arange(1, 50), modes=modes, interpolation="BEZIER")
    src_curves = {(fc.data_path, fc.array_index): fc for fc in compat.channels_for(ob, source).fcurves}
    result = resample_action(ob, fps=target)
    n_out = round(48 / 24 * target) + 1
    src_frames = 1 + np.minimum(np.arange(n_out) / target * 24, 48.0)
    out = curves_by_path(ob, result.action)
    assert out.keys() == src_curves.keys()
    for key, keys in out.items():
        played = np.array([src_curves[key].evaluate(f) for f in src_frames], np.float32)
        np.testing.assert_array_equal(keys[:, 0], 1 + np.arange(n_out))
        np.testing.assert_allclose(keys[:, 1], played, rtol=0, atol=2e-6, err_msg=str(key))
