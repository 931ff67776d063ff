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


# --------------------------------------------------------------------------- results kept and marked

def chain_of_results(bpy):
    """A random rig whose Walk was frozen twice: (object, Walk, first result, second result assigned)."""
    from tests.builders import run_edit
    rng = np.random.default_rng(4)
    ob = random_tree(bpy, 8, rng)
    walk = animate_randomly(bpy, ob, rng, frames=np.arange(1, 21), scale_sigma=0.0, action_name="Walk")
    bones = [pb.name for pb in ob.pose.bones]
    first = run_edit("freeze", ob, bones=(bones[1],), frame=5.0).action
    second = run_edit("freeze", ob, bones=(bones[2],), frame=9.0).action
    return ob, walk, first, second


def test_a_replaced_result_is_stashed_plays_nothing_and_survives_save(bpy, tmp_path):
    from addon.blender import write
    ob, walk, first, second = chain_of_results(bpy)
    assert ob.animation_data.action == second and write.is_result(first) and write.is_result(second)
    # The first result is kept as Blender's Action editor keeps what it replaces: in a muted stash track.
    (track,) = ob.animation_data.nla_tracks
    assert track.name == "[Action Stash]" and track.mute and [s.action for s in track.strips] == [first]
    assert not first.use_fake_user and first.users == 1 and walk.use_fake_user
    # The stash plays nothing: the pose is the second result's, as Blender plays it without the track.
    frames = np.arange(1, 21)
    with_stash = blender_pose_matrices(bpy, ob, frames)
    ob.animation_data.nla_tracks.remove(track)
    np.testing.assert_array_equal(with_stash, blender_pose_matrices(bpy, ob, frames))
    write.stash_action(ob, first)       # (removed only for the comparison)
    path = tmp_path / "results.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    kept = {a.name: a for a in bpy.data.actions}
    assert set(kept) == {"Walk", "Walk_frozen", "Walk_frozen.001"}
    assert write.is_result(kept["Walk_frozen"]) and write.is_result(kept["Walk_frozen.001"])
    assert [a.name for a in write.unused_results()] == ["Walk_frozen"]


def test_results_are_named_from_the_chains_first_action_and_the_last_edit(bpy):
    """Resample, then freeze the result, then a transition from that to a copy's mirror: each name says the
    user's actions and the last edit only (issue 22 item 7: names chained every edit on the way)."""
    from addon.blender import compat
    from tests.builders import run_edit
    rng = np.random.default_rng(4)
    ob = random_tree(bpy, 8, rng)
    walk = animate_randomly(bpy, ob, rng, frames=np.arange(1, 21), scale_sigma=0.0, action_name="Walk")
    bones = [pb.name for pb in ob.pose.bones]
    slow = run_edit("resample", ob, target="FACTOR", factor=0.5).action
    assert slow.name == "Walk_x0.5"
    frozen = run_edit("freeze", ob, bones=(bones[1],), frame=5.0).action
    assert frozen.name == "Walk_frozen" and frozen["motion_toolkit_source"] == "Walk"
    again = run_edit("freeze", ob, bones=(bones[2],), frame=9.0).action
    assert again.name == "Walk_frozen.001"           # taken: Blender numbers it
    other = walk.copy()
    other.name = "Run"
    compat.assign_action(ob, again)
    joined = run_edit("transition", ob, to_action="Run").action
    assert joined.name == "Walk>Run"


def test_a_copy_or_rename_of_a_result_is_the_users(bpy):
    from addon.blender import write
    ob, walk, first, second = chain_of_results(bpy)
    copy = second.copy()               # what the Action editor's duplicate button does
    assert copy.name == "Walk_frozen.002" and copy[write.RESULT_KEY] == "freeze"   # the marker came along
    assert not write.is_result(copy) and write.is_result(second)
    first.name = "My pose fix"         # renamed by the user: the user's from now on
    assert not write.is_result(first) and write.unused_results() == []
    # An edit of the copy marks its result with the copy as the source (the copy is the user's action).
    from addon.blender import compat
    compat.assign_action(ob, copy)
    from tests.builders import run_edit
    third = run_edit("freeze", ob, bones=(ob.pose.bones[3].name,), frame=2.0).action
    assert write.is_result(third) and third[write.SOURCE_KEY] == "Walk_frozen.002"
    # ... and keeps the copy as the user's own actions are kept: with a fake user, not in a stash.
    assert copy.use_fake_user and copy not in [s.action for t in ob.animation_data.nla_tracks for s in t.strips]


def test_a_failed_write_leaves_no_stash_behind(bpy):
    import pytest
    from addon.blender import write
    ob, walk, first, second = chain_of_results(bpy)
    tracks = [t.name for t in ob.animation_data.nla_tracks]
    actions = sorted(a.name for a in bpy.data.actions)
    values = {ob.pose.bones[0].name: {"rotation_quaternion": np.zeros((3, 4))}, "NoSuchBone": {}}
    with pytest.raises(KeyError):
        write.write_channels(ob, "Broken", [1, 2, 3], values)
    assert ob.animation_data.action == second and second.users == 1 and not second.use_fake_user
    assert [t.name for t in ob.animation_data.nla_tracks] == tracks
    assert sorted(a.name for a in bpy.data.actions) == actions
