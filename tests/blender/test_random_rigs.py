"""Every edit on generated rigs and actions, checked against Blender's own evaluation.

A seeded generator (no hypothesis needed: every case is reproducible from its seed) makes
a rig and an action per seed: random bone rolls and directions, connected bones, every
rotation mode, every inherit-scale mode with inherit rotation and local location on and
off, an object transform (none, Mixamo-like Y-up at scale 0.01, or a random rotation and
scale), LINEAR or sparse BEZIER keys, keys on whole frames or on half frames, and a custom
property curve. Then each edit runs through the registry (the CLI's and operators' path)
and its guarantee is checked with scene.frame_set + pose bones:

* resample: every output frame plays what the source played at that time;
* freeze LOCAL: the frozen bone's basis rotation is constant over the range, every frame
  outside it plays as before, the other bones' curves are bit-identical, a manual range is kept;
* freeze WORLD (the smooth seeds): the frozen bone's orientation (the rotation nearest its pose
  matrix) is constant on every frame and between frames, at the sub-frame key times of its
  ancestors and half way between frames;
* splice LOCAL (an action into itself and into another one of the same rig): the
  subtree plays the upper action's basis, everything else the lower's;
* transition (same rig): before the cut A's poses, from cut + blend on B's.

SMOOTH_SEEDS (16 on) are what people's files have on top: a manual frame range (playback) inside
the keys, the root keyed on sub-frames (an FBX take at 30 fps in a 24 fps scene: every 0.8 frame)
while the other bones are keyed on the frames, and uniform animated bone scales (uneven ones make
a WORLD freeze refuse, tested in tests/blender/edits/test_freeze.py), with smooth rotations (a
random walk) so that a hold between frames is meaningful. Seeds that ever failed stay in SEEDS.
Not generated yet: NLA and linked rigs.
"""
import math

import numpy as np
import pytest

from tests.builders import (INHERIT_SCALE, ROTATION_MODES, animate_randomly, blender_basis_matrices,
                            blender_orientations, curves_by_path, key_curve, random_tree, rotation_angle, run_edit)

SMOOTH_SEEDS = list(range(16, 24))
SEEDS = list(range(8)) + SMOOTH_SEEDS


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
    if seed in SMOOTH_SEEDS:
        action = smooth_action(bpy, ob, rng, sparse, modes, interpolation, f"Gen{seed}")
    else:
        action = animate_randomly(bpy, ob, rng, frames=sparse, modes=modes, scale_sigma=0.2,
                                  interpolation=interpolation, action_name=f"Gen{seed}")
    from addon.blender import compat
    ob.pose.bones[0]["weight"] = 0.0
    key_curve(bpy, compat.channels_for(ob, action), ob, 'pose.bones["b0"]["weight"]', 0, "b0", sparse,
              rng.uniform(0, 1, len(sparse)), interpolation)
    bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = 24, 1.0
    return ob, action, frames


def smooth_action(bpy, ob, rng, frames, modes, interpolation, name):
    """Random-walk rotations in every mode (0.03 rad per key and axis: fast for a body, up to a few radians
    a second down a chain), uniform bone scales and locations on ``frames``; the root on sub-frames
    (every 0.8 frame); a manual frame range 6..18 inside the keys."""
    from addon.blender import compat
    action, bag = compat.new_action_for(ob, name)
    sub = np.arange(frames[0], frames[-1], 0.8)
    for pb in ob.pose.bones:
        pb.rotation_mode = modes[pb.name]
        keys = sub if pb.name == "b0" else frames
        n = len(keys)
        walk = np.cumsum(rng.normal(scale=0.03, size=(n, 3)), axis=0) + rng.uniform(-1, 1, 3)
        if pb.rotation_mode == "QUATERNION":
            prop, rot = "rotation_quaternion", tf_quat(walk) * rng.uniform(0.5, 2.0)     # not unit on purpose
        elif pb.rotation_mode == "AXIS_ANGLE":
            prop, rot = "rotation_axis_angle", np.concatenate([walk[:, :1], np.ones((n, 1)), walk[:, 1:]], 1)
        else:
            prop, rot = "rotation_euler", walk
        scale = np.repeat(np.exp(np.cumsum(rng.normal(scale=0.03, size=(n, 1)), axis=0)), 3, axis=1)
        loc = np.cumsum(rng.normal(scale=0.02, size=(n, 3)), axis=0)
        for channel, values in ((prop, rot), ("scale", scale), ("location", loc)):
            for i in range(values.shape[1]):
                key_curve(bpy, bag, ob, pb.path_from_id(channel), i, pb.name, keys, values[:, i], interpolation)
    action.use_frame_range = True
    action.frame_start, action.frame_end = 6, 18
    return action


def tf_quat(euler_xyz):
    from addon.core import transforms as tf
    return tf.euler_to_quat(euler_xyz, "XYZ")


def key_span(action):
    """(first, last) frames of the action's keys (its manual frame range, if any, is playback only)."""
    return tuple(float(f) for f in action.curve_frame_range)


def close(a, b, tol=2e-4):
    """Basis matrices equal up to float32 keys (relative to their size)."""
    return np.abs(a - b).max() <= tol * max(1.0, np.abs(b).max())


@pytest.mark.parametrize("seed", SEEDS)
def test_resample_plays_the_source_at_every_output_time(bpy, seed):
    ob, source, frames = generated_rig(bpy, seed)
    first, last = key_span(source)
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
    first, last = key_span(source)
    times = np.arange(int(first), int(last) + 1) if seed % 2 == 0 else np.arange(first, last + 0.25, 0.5)
    played = blender_basis_matrices(bpy, ob, times)
    frame_range = (8.5, 15.5) if seed in SMOOTH_SEEDS else None
    result = run_edit("freeze", ob, bones=(bone,), value="rest", space="LOCAL", frame_range=frame_range)
    got = blender_basis_matrices(bpy, ob, times)
    # The range holds the action's frames inside it (half frames where every curve is keyed on them)
    # and the times between them; the frames outside it play as before.
    held_from, held_to = result.details.frozen_frames
    after = curves_by_path(ob, result.action)
    written = next(k for (p, _), k in after.items() if f'["{bone}"].rotation' in p)[:, 0]
    inside = (times >= held_from) & (times <= held_to)
    before_range = written[written < held_from].max(initial=-np.inf)
    after_range = written[written > held_to].min(initial=np.inf)
    outside = np.isin(times, written) & ((times <= before_range) | (times >= after_range))
    j = [pb.name for pb in ob.pose.bones].index(bone)
    rot = got[inside, j, :3, :3] / np.linalg.norm(got[inside, j, :3, :3], axis=-2, keepdims=True)
    assert np.abs(rot - np.eye(3)).max() < 1e-5                  # the rest rotation, every frame held
    np.testing.assert_array_equal(got[outside], played[outside])  # every frame outside the range: as before
    assert inside.sum() + outside.sum() >= len(written) - 2 or frame_range is None
    for key, keys in before.items():
        if f'["{bone}"].rotation' not in key[0]:
            np.testing.assert_array_equal(after[key], keys, err_msg=str(key))   # custom property too
    assert curves_by_path(ob, source).keys() == before.keys()
    assert result.action.use_frame_range == source.use_frame_range
    if source.use_frame_range:
        assert result.action.frame_range[:] == source.frame_range[:]


@pytest.mark.parametrize("seed", SMOOTH_SEEDS)
def test_freeze_world_holds_on_frames_and_between_them(bpy, seed):
    ob, source, frames = generated_rig(bpy, seed)
    depth = {b.name: len(b.parent_recursive) for b in ob.data.bones}
    bone = max(depth, key=lambda b: (depth[b], b))                 # the deepest bone: the most ancestors moving
    before = curves_by_path(ob, source)
    first, last = key_span(source)
    reference = float(frames[len(frames) // 2])
    result = run_edit("freeze", ob, bones=(bone,), value="frame", frame=reference, space="WORLD")
    assert not [w for w in result.warnings if "between frames" in w]
    target = blender_orientations(bpy, ob, [bone], [reference])[bone][0]
    whole = np.arange(np.ceil(first), np.floor(last) + 1)        # the action's frames (the root is off them)
    on = blender_orientations(bpy, ob, [bone], whole)[bone]
    size = max(np.abs(k[:, 1]).max() for (p, _), k in curves_by_path(ob, result.action).items()
               if f'["{bone}"].rotation' in p)
    assert rotation_angle(on, target).max() < max(2e-6, 1.5 * float(np.spacing(np.float32(size))))
    root_keys = before['pose.bones["b0"].location', 0][:, 0]
    between = np.concatenate([root_keys[(root_keys > first) & (root_keys < last)],
                              whole[:-1] + 0.5])
    off = blender_orientations(bpy, ob, [bone], between)[bone]
    assert rotation_angle(off, target).max() < 1e-4
    after = curves_by_path(ob, result.action)
    for key, keys in before.items():
        if f'["{bone}"].rotation' not in key[0]:
            np.testing.assert_array_equal(after[key], keys, err_msg=str(key))
    assert result.action.use_frame_range and result.action.frame_range[:] == (6.0, 18.0)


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
    first, last = (int(f) for f in key_span(lower))       # the output spans the lower action's keys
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
    assert result.frame_start == 1.0
    got = blender_basis_matrices(bpy, ob, np.arange(1, 13))
    assert close(got, a_pose)
    # Output frame 13 + k shows B at 5 + k: from the blend's end (k >= 4) exactly B.
    after = blender_basis_matrices(bpy, ob, 13 + np.arange(4, int(frames[-1]) - 5 + 1))
    assert close(after, b_pose[3:3 + len(after)])
