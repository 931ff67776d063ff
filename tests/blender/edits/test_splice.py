"""Splice on Blender data, checked with Blender's own evaluation (frame_set + pose bones)."""
import math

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
