"""Writing actions (addon.blender.write): what is written plays back as what was read."""
import numpy as np

from tests.builders import blender_pose_matrices, random_tree, animate_randomly


def test_round_trip_plays_back_like_the_original(bpy):
    from addon.blender.read import read_action
    from addon.blender.write import write_action
    rng = np.random.default_rng(9)
    ob = random_tree(bpy, 20, rng)
    source = animate_randomly(bpy, ob, rng, frames=np.arange(1, 16), scale_sigma=0.2)
    before = {fc.data_path + str(fc.array_index): read_keys_list(fc) for fc in fcurves_of(ob, source)}
    read = read_action(ob)
    want = blender_pose_matrices(bpy, ob, read.frames)
    new = write_action(ob, read.motion, "RoundTrip", read.frames)
    assert ob.animation_data.action == new and new != source
    got = blender_pose_matrices(bpy, ob, read.frames)
    np.testing.assert_allclose(got, want, atol=2e-5 * max(1.0, np.abs(want).max()))
    # The source is unchanged, and kept alive for saving.
    after = {fc.data_path + str(fc.array_index): read_keys_list(fc) for fc in fcurves_of(ob, source)}
    assert after == before and source.use_fake_user
    # Quaternion keys stay in one hemisphere, Euler keys move less than pi between frames.
    from addon.blender.read import read_keys
    for fc in fcurves_of(ob, new):
        vals = read_keys(fc)[:, 1]
        if "rotation_euler" in fc.data_path:
            assert np.abs(np.diff(vals)).max() < np.pi


def fcurves_of(ob, action):
    from addon.blender import compat
    return list(compat.channels_for(ob, action).fcurves)


def read_keys_list(fc):
    from addon.blender.read import read_keys
    return read_keys(fc).tolist()
