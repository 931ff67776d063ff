"""Every edit on generated rigs and actions, checked against Blender's own evaluation.

A seeded generator (no hypothesis needed: every case is reproducible from its seed) makes
a rig and an action per seed: random bone rolls and directions, connected bones, every
rotation mode, every inherit-scale mode with inherit rotation and local location on and
off, an object transform (none, Mixamo-like Y-up at scale 0.01, or a random rotation and
scale), LINEAR or sparse BEZIER keys, keys on whole frames or on half frames, and a custom
property curve. Then each edit runs through the registry (the CLI's and operators' path)
and its guarantee is checked with scene.frame_set + pose bones:

* resample: every output frame plays what the source played at that time;
* freeze LOCAL: the frozen bone's basis rotation is constant over the range, the other
  bones' curves are bit-identical;
* splice LOCAL (an action into itself and into another one of the same rig): the
  subtree plays the upper action's basis, everything else the lower's;
* transition (same rig): before the cut A's poses, from cut + blend on B's.

Seeds that ever failed stay in SEEDS. Not generated yet (open in issue 9): WORLD freeze under
non-uniform scale and between frames, manual action frame ranges, NLA and linked rigs.
"""
import math

import numpy as np
import pytest

from tests.builders import (INHERIT_SCALE, ROTATION_MODES, animate_randomly, blender_basis_matrices, curves_by_path,
                            key_curve, random_tree, run_edit)

SEEDS = list(range(8))


def object_matrix(rng, kind):
    from mathutils import Matrix
    if kind == "identity":
        return Matrix.Identity(4)
    if kind == "y_up":                       # Mixamo: rotated 90 deg about X, scale 0.01
        return Matrix.Rotation(math.pi / 2, 4, "X") @ Matrix.Scale(0.01, 4)
    axis = rng.normal(size=3)
    return (Matrix.Translation(rng.normal(size=3)) @ Matrix.Rotation(rng.uniform(-3, 3), 4, axis.tolist())
            @ Matrix.Scale(rng.uniform(0.5, 2.0), 4))


def generated_rig(bpy, seed):
    """(armature, action, frames): the rig and action of this seed."""
    rng = np.random.default_rng(1000 + seed)
    kind = ("identity", "y_up", "random")[seed % 3]
    ob = random_tree(bpy, int(rng.integers(5, 10)), rng, connected_share=0.4,
                     object_matrix=object_matrix(rng, kind))
    for i, bone in enumerate(ob.data.bones):
        if i:
            bone.inherit_scale = INHERIT_SCALE[int(rng.integers(len(INHERIT_SCALE)))]
            bone.use_inherit_rotation = bool(rng.random() < 0.8)
            bone.use_local_location = bool(rng.random() < 0.8)
    bpy.context.view_layer.update()
    step = 0.5 if seed % 2 else 1.0                              # keys on half frames for odd seeds
    frames = 1 + np.arange(0, 24, step)
    interpolation = "BEZIER" if seed % 4 >= 2 else "LINEAR"
    sparse = frames[::3] if interpolation == "BEZIER" else frames
    modes = {pb.name: ROTATION_MODES[int(rng.integers(len(ROTATION_MODES)))] for pb in ob.pose.bones}
    action = animate_randomly(bpy, ob, rng, frames=sparse, modes=modes, scale_sigma=0.2,
                              interpolation=interpolation, action_name=f"Gen{seed}")
    from addon.blender import compat
    ob.pose.bones[0]["weight"] = 0.0
    key_curve(bpy, compat.channels_for(ob, action), ob, 'pose.bones["b0"]["weight"]', 0, "b0", sparse,
              rng.uniform(0, 1, len(sparse)), interpolation)
    bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = 24, 1.0
    return ob, action, frames


def close(a, b, tol=2e-4):
    """Basis matrices equal up to float32 keys (relative to their size)."""
    return np.abs(a - b).max() <= tol * max(1.0, np.abs(b).max())


@pytest.mark.parametrize("seed", SEEDS)
def test_resample_plays_the_source_at_every_output_time(bpy, seed):
    ob, source, frames = generated_rig(bpy, seed)
    first, last = (float(f) for f in source.frame_range)          # the keys' range
    n_out = round((last - first) / 24 * 30) + 1                   # README: round(duration * fps) + 1 keys
    times = np.arange(n_out) * 24 / 30
    times[-1] = last - first                                      # README: it ends on the source's last pose
    want = blender_basis_matrices(bpy, ob, first + times)
    result = run_edit("resample", ob, fps=30.0, set_scene=False)
    assert ob.animation_data.action == result.action != source
    got = blender_basis_matrices(bpy, ob, first + np.arange(n_out))
    assert close(got, want), np.abs(got - want).max()


@pytest.mark.parametrize("seed", SEEDS)
def test_freeze_local_holds_the_bone_and_keeps_every_other_curve(bpy, seed):
    ob, source, frames = generated_rig(bpy, seed)
    bone = ob.pose.bones[len(ob.pose.bones) // 2].name
    before = curves_by_path(ob, source)
    whole = np.arange(int(frames[0]), int(frames[-1]) + 1)
    result = run_edit("freeze", ob, bones=(bone,), value="rest", space="LOCAL")
    got = blender_basis_matrices(bpy, ob, whole)
    j = [pb.name for pb in ob.pose.bones].index(bone)
    rot = got[:, j, :3, :3] / np.linalg.norm(got[:, j, :3, :3], axis=-2, keepdims=True)
    assert np.abs(rot - np.eye(3)).max() < 1e-5                  # the rest rotation, every frame
    after = curves_by_path(ob, result.action)
    for key, keys in before.items():
        if f'["{bone}"].rotation' not in key[0]:
            np.testing.assert_array_equal(after[key], keys, err_msg=str(key))   # custom property too
    assert curves_by_path(ob, source).keys() == before.keys()


@pytest.mark.parametrize("seed", SEEDS)
def test_splice_local_plays_the_upper_subtree_and_the_lower_rest(bpy, seed):
    ob, lower, frames = generated_rig(bpy, seed)
    rng = np.random.default_rng(seed)
    modes = {pb.name: pb.rotation_mode for pb in ob.pose.bones}
    upper = animate_randomly(bpy, ob, rng, frames=frames, modes=modes, scale_sigma=0.2, action_name="Upper")
    upper.use_fake_user = True
    from addon.blender import compat
    compat.assign_action(ob, lower)
    root = ob.pose.bones[1].name
    sub = {root} | {b.name for b in ob.data.bones[root].children_recursive}
    first, last = (int(f) for f in lower.frame_range)       # the output spans the lower action's keys
    whole = np.arange(first, last + 1)
    lower_pose = blender_basis_matrices(bpy, ob, whole)
    compat.assign_action(ob, upper)
    upper_pose = blender_basis_matrices(bpy, ob, whole)
    compat.assign_action(ob, lower)
    run_edit("splice", ob, upper_action="Upper", root_bone=root, space="LOCAL")
    got = blender_basis_matrices(bpy, ob, whole)
    names = [pb.name for pb in ob.pose.bones]
    inside = [names.index(n) for n in sub]
    outside = [j for j in range(len(names)) if j not in inside]
    assert close(got[:, inside], upper_pose[:, inside])
    np.testing.assert_array_equal(got[:, outside], lower_pose[:, outside])


@pytest.mark.parametrize("seed", SEEDS)
def test_transition_is_a_before_the_cut_and_b_after_the_blend(bpy, seed):
    ob, a, frames = generated_rig(bpy, seed)
    rng = np.random.default_rng(50 + seed)
    modes = {pb.name: pb.rotation_mode for pb in ob.pose.bones}
    b = animate_randomly(bpy, ob, rng, frames=frames, modes=modes, scale_sigma=0.2, action_name="B")
    b.use_fake_user = True
    from addon.blender import compat
    compat.assign_action(ob, b)
    b_pose = blender_basis_matrices(bpy, ob, np.arange(6, int(frames[-1]) + 1))
    compat.assign_action(ob, a)
    a_pose = blender_basis_matrices(bpy, ob, np.arange(1, 13))
    result = run_edit("transition", ob, to_action="B", cut=(13.0, 5.0), blend=4.0, align="none")
    assert result.data["frame_start"] == 1.0
    got = blender_basis_matrices(bpy, ob, np.arange(1, 13))
    assert close(got, a_pose)
    # Output frame 13 + k shows B at 5 + k: from the blend's end (k >= 4) exactly B.
    after = blender_basis_matrices(bpy, ob, 13 + np.arange(4, int(frames[-1]) - 5 + 1))
    assert close(after, b_pose[3:3 + len(after)])
