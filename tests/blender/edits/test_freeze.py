"""Freeze on Blender data, checked with Blender's own evaluation (frame_set + pose bones)."""
import math

import numpy as np
import pytest

from tests.conftest import CMU_METRES
from tests.builders import blender_pose_matrices, curves_by_path, rotation_angle, run_edit, world_heads_and_rotations


def test_freeze_local_and_world_on_real_mocap(bpy, walk):
    source = walk.animation_data.action
    before = curves_by_path(walk, source)
    frames = np.arange(1, 525)
    for space in ("LOCAL", "WORLD"):
        walk.animation_data.action = source
        result = run_edit("freeze", walk, bones=("LeftArm", "RightArm"), value="frame", frame=100, space=space)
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
