"""Resample on Blender data, checked with Blender's own evaluation (frame_set + pose bones)."""
import math

import numpy as np
import pytest

from tests.conftest import CMU_METRES
from tests.builders import (blender_basis_matrices, curves_by_path, rotation_angle, run_edit,
                            world_heads_and_rotations)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["cmu_12_01_walk.bvh", "131_01.bvh"])
def test_resample_fidelity_on_real_mocap(bpy, mocap_dir, name):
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
        result = run_edit("resample", ob, fps=target)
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
    walk.animation_data.action.pose_markers.new("step").frame = 121
    result = run_edit("resample", walk, fps=30)
    assert [(m.name, m.frame) for m in result.action.pose_markers] == [("step", 31)]
    assert result.message == (f"Resampled {walk.name}: 524 frames at 120 fps to 132 frames at 30 fps "
                              f"({result.action.name})")


@pytest.mark.parametrize("target", [12, 30])
def test_resample_writes_what_blender_plays(bpy, target):
    """Bezier keys in every rotation mode, resampled on their own keys (24 to 12 fps: no
    interpolation is read) and between them (24 to 30 fps): at every output frame the new
    action poses each bone (matrix_basis after frame_set) as the source did at that time,
    played by Blender at the source frame (sub-frames included)."""
    from tests.builders import ROTATION_MODES, animate_randomly, random_tree
    rng = np.random.default_rng(8)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 24, 1.0
    ob = random_tree(bpy, len(ROTATION_MODES), rng)
    modes = {f"b{i}": m for i, m in enumerate(ROTATION_MODES)}
    source = animate_randomly(bpy, ob, rng, frames=np.arange(1, 50), modes=modes, interpolation="BEZIER")
    n_out = round(48 / 24 * target) + 1          # 2 s at the new rate, both ends included
    src_frames = 1 + np.arange(n_out) * 24 / target
    want = blender_basis_matrices(bpy, ob, src_frames)
    result = run_edit("resample", ob, fps=target, set_scene=False)
    assert ob.animation_data.action == result.action != source
    for keys in curves_by_path(ob, result.action).values():
        np.testing.assert_array_equal(keys[:, 0], 1 + np.arange(n_out))
    got = blender_basis_matrices(bpy, ob, 1 + np.arange(n_out))
    # float32 keys: the written values are Blender's float32 curve values.
    np.testing.assert_allclose(got, want, rtol=0, atol=2e-5 * max(1.0, np.abs(want).max()))




@pytest.mark.parametrize("sparse", [True, False])
@pytest.mark.parametrize("method, fps", [("slerp", 30), ("cubic", 12)])
def test_resample_spans_the_keys_not_a_manual_frame_range(bpy, sparse, method, fps):
    """An action with a manual frame range (10..20) and keys on 1..30, sparse Bezier or dense LINEAR:
    the keys are the data, so the result spans them (1..30 at 24 fps is 1..37 at 30) and plays the
    source at every output time, before, inside and after the manual range (with 'cubic' at 12 fps
    every output time is a source frame, which the cubic passes through)."""
    from tests.builders import animate_randomly, random_tree
    rng = np.random.default_rng(21)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 24, 1.0
    ob = random_tree(bpy, 4, rng)
    keys = np.array([1, 7, 15, 30]) if sparse else np.arange(1, 31)
    source = animate_randomly(bpy, ob, rng, frames=keys, interpolation="BEZIER" if sparse else "LINEAR")
    source.use_frame_range = True
    source.frame_start, source.frame_end = 10, 20
    n_out = round(29 / 24 * fps) + 1
    times = 1 + np.arange(n_out) * 24 / fps
    times[-1] = 30.0                                   # README: it ends on the source's last pose
    want = blender_basis_matrices(bpy, ob, times)
    result = run_edit("resample", ob, fps=float(fps), method=method, set_scene=False)
    assert (result.frame_start, result.frame_end) == (1.0, float(n_out))
    got = blender_basis_matrices(bpy, ob, 1 + np.arange(n_out))
    np.testing.assert_allclose(got, want, rtol=0, atol=2e-5 * max(1.0, np.abs(want).max()))
    assert source.use_frame_range and source.frame_range[:] == (10.0, 20.0)       # the source is untouched


def test_resample_keeps_a_manual_frame_range_retimed(bpy):
    from tests.builders import animate_randomly, random_tree
    rng = np.random.default_rng(22)
    bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = 24, 1.0
    ob = random_tree(bpy, 3, rng)
    source = animate_randomly(bpy, ob, rng, frames=np.arange(1, 31))
    source.use_frame_range = True
    source.frame_start, source.frame_end = 10, 20
    result = run_edit("resample", ob, fps=30, set_scene=False)
    assert result.action.use_frame_range
    # 10 and 20 at 24 fps are 1 + 9 * 1.25 and 1 + 19 * 1.25 at 30 fps, on whole frames.
    assert result.action.frame_range[:] == pytest.approx((12.25, 24.75), abs=0.5)
