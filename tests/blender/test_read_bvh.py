"""Real CMU mocap imported with Blender's BVH importer: the core's FK equals Blender's pose."""
import numpy as np
import pytest

from tests.builders import blender_pose_matrices, core_order
from tests.conftest import SHARED_MOCAP

BVH_FILES = sorted(p.name for p in SHARED_MOCAP.glob("*.bvh")) or ["cmu_12_01_walk.bvh"]


@pytest.mark.slow
@pytest.mark.parametrize("rotate_mode", ["NATIVE", "QUATERNION"])
@pytest.mark.parametrize("name", BVH_FILES)
def test_fk_matches_blender_on_real_mocap(bpy, mocap_dir, name, rotate_mode):
    from addon.blender.read import read_action
    from addon.blender.files import import_bvh
    from addon.core import fk
    ob = import_bvh(mocap_dir / name, rotate_mode=rotate_mode)  # the importer's default options otherwise
    read = read_action(ob)
    n_keys = len(_fcurves(ob)[0].keyframe_points)
    assert read.motion.n_frames == n_keys
    assert read.frames[0] == 1.0
    m = read.motion
    got = fk.local2global(m.skeleton, m.rotations, m.locations, m.scales)
    want = blender_pose_matrices(bpy, ob, read.frames)[:, core_order(ob, m.skeleton)]
    size = m.skeleton.size()
    assert np.abs(got[..., :3, 3] - want[..., :3, 3]).max() < 1e-5 * max(size, np.abs(want[..., :3, 3]).max())
    assert np.abs(got[..., :3, :3] - want[..., :3, :3]).max() < 1e-5


def _fcurves(ob):
    from addon.blender import compat
    return compat.channels_for(ob, ob.animation_data.action).fcurves


def test_fairmotion_reference_positions(bpy, mocap_dir):
    """fairmotion's own test numbers for its synthetic file (BVH Y-up; Blender (x, -z, y))."""
    from addon.blender.read import read_action
    from addon.blender.files import import_bvh
    from addon.blender.positions import world_positions
    ob = import_bvh(mocap_dir / "fairmotion_sinusoidal.bvh")
    read = read_action(ob)
    pos = world_positions(ob, read)
    names = list(read.motion.skeleton.names)
    bvh_to_blender = lambda p: np.array([p[0], -p[2], p[1]])  # noqa: E731
    np.testing.assert_allclose(pos[0, names.index("base")], bvh_to_blender((-3, 6, 5)), atol=1e-4)
    np.testing.assert_allclose(pos[100, names.index("base")], bvh_to_blender((-3, 6, 5)), atol=1e-4)
    np.testing.assert_allclose(pos[100, names.index("child2")], bvh_to_blender((-8, 11, 5)), atol=1e-4)


def test_unkeyed_channels_are_read_as_constants(bpy, walk):
    """The importer keys the root's location and every rotation: the rest is stored once."""
    from addon.blender.read import open_action
    from addon.core.motion import is_constant
    src = open_action(walk)
    grid = src.grid()
    full = src.read(grid).motion
    sub_ids = full.skeleton.subtree("Spine1")
    sub = src.read(grid, joints=sub_ids).motion
    assert is_constant(full.scales) and not is_constant(full.locations)
    assert is_constant(sub.locations) and is_constant(sub.scales)
    assert sub.locations.shape == (len(grid), len(sub_ids), 3)
    np.testing.assert_array_equal(sub.locations[0], full.locations[0, sub_ids])
    np.testing.assert_array_equal(sub.rotations, full.rotations[:, sub_ids])
    hips = full.skeleton.index("Hips")
    assert np.ptp(full.locations[:, hips], axis=0).max() > 0.1     # the root walks
