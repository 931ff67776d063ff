"""Splice on Blender data, checked with Blender's own evaluation (frame_set + pose bones)."""

import numpy as np
import pytest

from tests.conftest import CMU_METRES
from tests.builders import blender_pose_matrices, curves_by_path, rotation_angle, run_edit, world_heads_and_rotations


def test_splice_wave_onto_walk_two_imports(bpy, mocap_dir, walk):
    from addon.blender.files import import_bvh
    wave = import_bvh(mocap_dir / "cmu-13_26.bvh", scale=CMU_METRES)
    lower = walk.animation_data.action
    before = curves_by_path(walk, lower)
    result = run_edit("splice", walk, upper_action=wave.animation_data.action.name, space="LOCAL")
    assert result.details.root_bone == "Spine1"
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
    lower = walk.animation_data.action
    result = run_edit("splice", walk, upper_action=lower.name)
    a, b = curves_by_path(walk, lower), curves_by_path(walk, result.action)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def test_splice_missing_bone_is_an_error(bpy, walk, mocap_dir):
    from addon.blender.files import import_bvh
    from addon.core.errors import InputError
    other = import_bvh(mocap_dir / "131_01.bvh", scale=CMU_METRES)
    with pytest.raises(InputError, match="is missing from the upper motion's armature"):
        run_edit("splice", walk, upper_action=other.animation_data.action.name)


@pytest.mark.parametrize("name, root, holds", [
    ("131_01.bvh", "Chest2", ["Head", "LeftShoulder", "RightShoulder"]),   # fingers below the hips in rest
    ("14_37.bvh", "chest", ["head", "lShldr", "rShldr"]),                 # Daz names
    ("reactidle_003_genuine.bvh", "spine.001", ["face", "shoulder.L", "shoulder.R"]),   # hip stubs at the pelvis
])
def test_default_root_on_other_studios_skeletons(bpy, mocap_dir, name, root, holds):
    from addon.blender.files import import_bvh
    ob = import_bvh(mocap_dir / name, scale=CMU_METRES)
    result = run_edit("splice", ob, upper_action=ob.animation_data.action.name)
    assert result.details.root_bone == root
    inside = {root} | {b.name for b in ob.data.bones[root].children_recursive}
    assert set(holds) <= inside
    # The two end bones lowest in the world at frame 1 (the feet) are left out.
    bpy.context.scene.frame_set(1)
    ends = [pb for pb in ob.pose.bones if not pb.bone.children]
    feet = sorted(ends, key=lambda pb: (ob.matrix_world @ pb.head).z)[:2]
    assert not {pb.name for pb in feet} & inside, [pb.name for pb in feet]


def test_heading_splice_and_its_root_do_not_depend_on_the_armatures_up(bpy, mocap_dir):
    """The same walk + wave with the objects' rotation applied (Z-up) or not (Mixamo-style Y-up inside a
    90-degree X rotation and 0.01 scale): the same root and the same world motion."""
    from addon.blender.files import import_bvh
    from tests.builders import make_y_up
    results = []
    for y_up in (False, True):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        walk = import_bvh(mocap_dir / "cmu_12_01_walk.bvh", scale=CMU_METRES)
        wave = import_bvh(mocap_dir / "cmu-13_26.bvh", scale=CMU_METRES, update_scene=False)
        if y_up:
            make_y_up(bpy, walk)
            make_y_up(bpy, wave)
        result = run_edit("splice", walk, upper_action=wave.animation_data.action.name, space="HEADING")
        pose = np.array(walk.matrix_world) @ blender_pose_matrices(bpy, walk, np.arange(1, 525, 9))
        results.append((result.details.root_bone, pose[..., :3, 3]))
    assert results[0][0] == results[1][0] == "Spine1"
    np.testing.assert_allclose(results[1][1], results[0][1], atol=1e-5 * 1.7)


def _take(bpy, tmp_path, name, **kwargs):
    from addon.blender.files import import_bvh
    from tests.bvh_takes import walk_bvh
    return import_bvh(walk_bvh(tmp_path / f"{name}.bvh", **kwargs), update_scene=False)


def _yaw_of(bpy, ob, bone, frames):
    """Yaw (degrees about world Z) of a bone's rest-relative world rotation applied to -Y."""
    _, w = world_heads_and_rotations(bpy, ob, frames)
    fwd = w[:, [b.name for b in ob.data.bones].index(bone)] @ np.array([0.0, -1.0, 0.0])
    return np.degrees(np.arctan2(fwd[:, 0], -fwd[:, 1]))


def test_static_top_joint_default_root_and_heading_on_the_pelvis(bpy, tmp_path):
    """A static all-zero top joint above the pelvis (a BVH 'Reference'): the default root is found
    (it said "no legs found below 'Reference'"), and HEADING turns the upper chest with the
    pelvis's heading: the upper walk faces 90 degrees away, its chest lands facing the lower
    walk's way (on the static joint, which has no heading, HEADING was WORLD: 90 degrees off)."""
    lower = _take(bpy, tmp_path, "lower", fps=30, frames=40, static_top=True)
    upper = _take(bpy, tmp_path, "upper", fps=30, frames=40, static_top=True, yaw=90.0)
    bpy.context.view_layer.objects.active = lower
    frames = np.arange(1, 41, 3)
    want = _yaw_of(bpy, lower, "Chest", frames)
    result = run_edit("splice", lower, upper_action=upper.animation_data.action.name, space="HEADING")
    assert result.to_json()["root_bone"] == "Chest"
    np.testing.assert_allclose(_yaw_of(bpy, lower, "Chest", frames), want, atol=1e-3)
    run_edit("splice", lower, lower_action=result.to_json()["lower_action"],
             upper_action=upper.animation_data.action.name, space="WORLD")
    assert np.abs(_yaw_of(bpy, lower, "Chest", frames) - want - 90.0).max() < 1e-3


def test_a_flattened_armature_is_refused_in_one_line(bpy, tmp_path):
    from addon.core.errors import InputError
    ob = _take(bpy, tmp_path, "flat", fps=30, frames=10)
    ob.scale = (1.0, 0.0, 1.0)
    bpy.context.view_layer.update()
    actions = set(bpy.data.actions)
    with pytest.raises(InputError, match=r"is flattened: its world matrix scales an axis to zero \(scale 1, 0, 1\)"):
        run_edit("splice", ob, upper_action=ob.animation_data.action.name)
    assert set(bpy.data.actions) == actions


@pytest.mark.parametrize("which", ["upper_action", "lower_action"])
def test_an_action_spanning_more_keys_than_an_edit_writes_is_refused(bpy, which):
    """An action keyed at frames 1 and 400,000 on 40 bones (about 400 F-curves, 150 million keys read on
    every frame) as the upper or the lower action: one line, before anything is read."""
    from addon.core.errors import InputError
    from tests.builders import animate_randomly, random_tree
    from addon.blender import compat
    rng = np.random.default_rng(5)
    ob = random_tree(bpy, 40, rng)
    animate_randomly(bpy, ob, rng, frames=[1.0, 2.0, 3.0], action_name="A").use_fake_user = True
    animate_randomly(bpy, ob, rng, frames=[1.0, 400_000.0], action_name="Long").use_fake_user = True
    compat.assign_action(ob, bpy.data.actions["A"])
    names = {a.name for a in bpy.data.actions}
    other = {"upper_action": "lower_action", "lower_action": "upper_action"}[which]
    with pytest.raises(InputError, match=r"action 'Long' spans 400,000 frames of \d+ F-curves"):
        run_edit("splice", ob, root_bone="b1", **{which: "Long", other: "A"})
    assert {a.name for a in bpy.data.actions} == names
