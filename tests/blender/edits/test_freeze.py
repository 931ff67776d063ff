"""Freeze on Blender data, checked with Blender's own evaluation (frame_set + pose bones)."""

import numpy as np
import pytest

from tests.conftest import CMU_METRES
from tests.builders import blender_pose_matrices, curves_by_path, rotation_angle, run_edit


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


# --------------------------------------------------------------------------- rigs and actions people have (issue 9)

CHAIN = [("Root", None, (0, 0, 0), (0, 0.1, 1), 0.3, False),
         ("Spine", "Root", (0, 0.1, 1), (0.1, 0, 1.6), -0.4, True),
         ("Arm", "Spine", (0.1, 0, 1.5), (0.6, 0.2, 1.4), 0.7, False),
         ("Hand", "Arm", (0.6, 0.2, 1.4), (0.8, 0.3, 1.3), 0.2, True)]
MODES = {"Root": "ZXY", "Spine": "QUATERNION", "Arm": "XYZ", "Hand": "AXIS_ANGLE"}


def chain_rig(bpy, object_matrix=None):
    """Root > Spine > Arm > Hand (rolls and directions off the axes), one rotation mode each, an empty action."""
    from addon.blender import compat
    from tests.builders import edit_armature
    ob = edit_armature(bpy, "Rig", CHAIN, object_matrix)
    for pb in ob.pose.bones:
        pb.rotation_mode = MODES[pb.name]
    _, bag = compat.new_action_for(ob, "Act")
    bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = 24, 1.0
    return ob, bag


def key_rotations(bpy, ob, bag, bone, frames, rng, step=0.1, interpolation="LINEAR"):
    """A random walk of ``step`` radians per key on ``bone``'s rotation channels (Blender's per-key API)."""
    from tests.builders import key_curve
    pb = ob.pose.bones[bone]
    n = len(frames)
    walk = np.cumsum(rng.normal(scale=step, size=(n, 3)), axis=0)
    if pb.rotation_mode == "QUATERNION":
        prop, values = "rotation_quaternion", np.concatenate([np.ones((n, 1)), walk / 2], axis=1)
    elif pb.rotation_mode == "AXIS_ANGLE":
        prop, values = "rotation_axis_angle", np.concatenate([0.5 + walk[:, :1], np.ones((n, 1)), walk[:, 1:]], 1)
    else:
        prop, values = "rotation_euler", walk
    for i in range(values.shape[1]):
        key_curve(bpy, bag, ob, pb.path_from_id(prop), i, bone, frames, values[:, i], interpolation)


def key_channel(bpy, ob, bag, bone, prop, frames, values):
    from tests.builders import key_curve
    for i in range(values.shape[1]):
        key_curve(bpy, bag, ob, ob.pose.bones[bone].path_from_id(prop), i, bone, frames, values[:, i])


def rest_orientation(ob, bone):
    from tests.builders import polar
    return polar(np.array(ob.data.bones[bone].matrix_local)[:3, :3])


def test_manual_frame_range_never_changes_frames_outside_the_range(bpy):
    """Keys at 1, 7, 15, 30 and a manual range 10..20, frozen on 12..14: every frame outside 12..14
    plays as before and the frozen bone's keys at 1, 7, 15 and 30 are bit-identical; the result keeps
    the manual range (the keys are the data, the manual range is playback)."""
    from tests.builders import blender_basis_matrices, blender_orientations
    ob, bag = chain_rig(bpy)
    rng = np.random.default_rng(4)
    for bone in ("Root", "Spine", "Arm", "Hand"):
        key_rotations(bpy, ob, bag, bone, [1, 7, 15, 30], rng, step=0.5, interpolation="BEZIER")
    source = ob.animation_data.action
    source.use_frame_range = True
    source.frame_start, source.frame_end = 10, 20
    source_keys = curves_by_path(ob, source)
    frames = np.arange(1, 31)
    before = blender_basis_matrices(bpy, ob, frames)
    outside = (frames < 12) | (frames > 14)
    arm = [pb.name for pb in ob.pose.bones].index("Arm")
    for space in ("LOCAL", "WORLD"):
        ob.animation_data.action = source
        result = run_edit("freeze", ob, bones=("Arm",), value="rest", space=space, frame_range=(12.0, 14.0))
        assert (result.frame_start, result.frame_end) == (1.0, 30.0)     # the keys' span
        assert result.details.frozen_frames == [12.0, 14.0] and "frames 12..14" in result.message
        assert result.action.use_frame_range and result.action.frame_range[:] == (10.0, 20.0)
        after = blender_basis_matrices(bpy, ob, frames)
        np.testing.assert_array_equal(after[outside], before[outside])
        keys = curves_by_path(ob, result.action)
        for (path, index), old in source_keys.items():
            if '"Arm"' not in path:
                np.testing.assert_array_equal(keys[path, index], old)
                continue
            new = keys[path, index]
            at_old = new[np.searchsorted(new[:, 0], old[:, 0])]
            np.testing.assert_array_equal(at_old, old)          # keys 1, 7, 15 and 30, bit for bit
        if space == "LOCAL":
            rot = after[11:14, arm, :3, :3]
            assert np.abs(rot - np.eye(3)).max() < 1e-6
        else:
            held = blender_orientations(bpy, ob, ["Arm"], np.arange(12, 15))["Arm"]
            assert rotation_angle(held, rest_orientation(ob, "Arm")).max() < 1e-6
    assert curves_by_path(ob, source).keys() == source_keys.keys()
    assert all(np.array_equal(v, source_keys[k]) for k, v in curves_by_path(ob, source).items())


def test_world_freeze_holds_between_frames_where_the_ancestors_have_sub_frame_keys(bpy):
    """An FBX-like action: the spine keyed at 30 fps in a 24 fps scene (every 0.8 frame), the arm on
    whole frames. The WORLD hold is checked where Blender plays between frames: at the ancestors'
    sub-frame key times and half way between whole frames (before: 0.1 rad off there)."""
    from tests.builders import blender_orientations
    ob, bag = chain_rig(bpy)
    rng = np.random.default_rng(7)
    sub = 1 + 0.8 * np.arange(37)                               # 1 .. 29.8
    key_rotations(bpy, ob, bag, "Root", sub, rng, step=0.08)
    key_rotations(bpy, ob, bag, "Spine", sub, rng, step=0.08)
    for bone in ("Arm", "Hand"):
        key_rotations(bpy, ob, bag, bone, np.arange(1, 31), rng)
    source = ob.animation_data.action
    hand = {k: v for k, v in curves_by_path(ob, source).items() if '"Hand"' in k[0]}
    result = run_edit("freeze", ob, bones=("Arm",), value="frame", frame=10.0, space="WORLD")
    assert not result.warnings
    target = blender_orientations(bpy, ob, ["Arm"], [10.0])["Arm"][0]
    whole = blender_orientations(bpy, ob, ["Arm"], np.arange(1, 31))["Arm"]
    assert rotation_angle(whole, target).max() < 1e-6
    between = np.concatenate([sub[(sub > 1) & (sub < 30) & (sub != np.round(sub))], np.arange(1, 30) + 0.5])
    played = blender_orientations(bpy, ob, ["Arm"], between)["Arm"]
    assert rotation_angle(played, target).max() < 1e-4
    after = curves_by_path(ob, result.action)
    assert all(np.array_equal(after[k], v) for k, v in hand.items())      # the child keeps its own keys


def test_world_freeze_under_uniform_scale_holds_and_under_uneven_scale_is_refused(bpy):
    from mathutils import Matrix
    from addon.core.errors import InputError
    from tests.builders import blender_orientations
    turned = Matrix.Translation((0.3, -1, 0)) @ Matrix.Rotation(0.7, 4, (1, 2, 3)) @ Matrix.Scale(2.5, 4)
    ob, bag = chain_rig(bpy, object_matrix=turned)
    rng = np.random.default_rng(11)
    frames = np.arange(1, 21)
    for bone in ("Root", "Spine", "Arm"):
        key_rotations(bpy, ob, bag, bone, frames, rng)
    grow = np.repeat(np.linspace(0.6, 1.8, 20)[:, None], 3, axis=1)    # uniform, animated
    key_channel(bpy, ob, bag, "Root", "scale", frames, grow)
    key_channel(bpy, ob, bag, "Spine", "scale", frames, grow[::-1])
    source = ob.animation_data.action
    run_edit("freeze", ob, bones=("Arm",), value="rest", space="WORLD")
    got = blender_orientations(bpy, ob, ["Arm"], np.concatenate([frames, frames[:-1] + 0.5]))["Arm"]
    assert rotation_angle(got, rest_orientation(ob, "Arm")).max() < 1e-6
    # Spine scaled unevenly: the arm's axes shear as the spine turns, so nothing can hold them: refused.
    ob.animation_data.action = source
    uneven = np.ones((20, 3))
    uneven[:, 1] = 1 + 0.5 * np.sin(frames / 3)
    for fc in [fc for fc in bag.fcurves if fc.data_path == 'pose.bones["Spine"].scale']:
        bag.fcurves.remove(fc)
    key_channel(bpy, ob, bag, "Spine", "scale", frames, uneven)
    actions = set(bpy.data.actions)
    with pytest.raises(InputError, match=r"cannot hold 'Arm' in WORLD space: its ancestor 'Spine' is scaled "
                                         r"unevenly \(scale 1, \d\.\d+, 1 at frame \d+\)"):
        run_edit("freeze", ob, bones=("Arm",), value="rest", space="WORLD")
    assert set(bpy.data.actions) == actions and ob.animation_data.action == source
    run_edit("freeze", ob, bones=("Arm",), value="rest", space="LOCAL")      # LOCAL has nothing to shear
    # An arm that does not inherit the spine's scale keeps square axes: held exactly.
    ob.animation_data.action = source
    ob.data.bones["Arm"].inherit_scale = "NONE"
    run_edit("freeze", ob, bones=("Arm",), value="rest", space="WORLD")
    got = blender_orientations(bpy, ob, ["Arm"], frames)["Arm"]
    assert rotation_angle(got, rest_orientation(ob, "Arm")).max() < 1e-6


def test_range_holds_the_frames_inside_it_and_a_frame_between_keys_is_played(bpy):
    """--range 3.5:8.5 freezes frames 4..8 (3 and 9 are untouched), a range with no frame inside is
    refused, and --frame 2.5 holds the pose Blender plays at 2.5 (not frame 3's)."""
    from addon.core.errors import InputError
    from tests.builders import blender_basis_matrices, blender_orientations
    ob, bag = chain_rig(bpy)
    rng = np.random.default_rng(2)
    for bone in ("Root", "Spine", "Arm"):
        key_rotations(bpy, ob, bag, bone, np.arange(1, 13), rng, step=0.4)
    source = ob.animation_data.action
    frames = np.arange(1, 13)
    before = blender_basis_matrices(bpy, ob, frames)
    at = blender_basis_matrices(bpy, ob, [2.5, 2.6])
    world_at = blender_orientations(bpy, ob, ["Arm"], [2.5])["Arm"][0]
    arm = [pb.name for pb in ob.pose.bones].index("Arm")
    result = run_edit("freeze", ob, bones=("Arm",), value="rest", frame_range=(3.5, 8.5))
    assert "frames 4..8" in result.message and result.details.frozen_frames == [4.0, 8.0]
    after = blender_basis_matrices(bpy, ob, frames)
    assert np.abs(after[3:8, arm, :3, :3] - np.eye(3)).max() < 1e-6
    np.testing.assert_array_equal(after[[0, 1, 2, 8, 9, 10, 11]], before[[0, 1, 2, 8, 9, 10, 11]])
    ob.animation_data.action = source
    with pytest.raises(InputError, match=r"frame range 3\.2\.\.3\.8 holds no frame \(the frames on either side "
                                         r"are 3 and 4\)"):
        run_edit("freeze", ob, bones=("Arm",), value="rest", frame_range=(3.2, 3.8))
    result = run_edit("freeze", ob, bones=("Arm",), value="frame", frame=2.5)
    assert "the pose at frame 2.5" in result.message
    held = blender_basis_matrices(bpy, ob, frames)[:, arm]
    np.testing.assert_allclose(held, np.broadcast_to(at[0, arm], held.shape), atol=1e-6)
    assert np.abs(at[1, arm] - at[0, arm]).max() > 1e-3 and np.abs(before[1, arm] - at[0, arm]).max() > 1e-2
    ob.animation_data.action = source
    run_edit("freeze", ob, bones=("Arm",), value="frame", frame=2.5, space="WORLD")
    got = blender_orientations(bpy, ob, ["Arm"], frames)["Arm"]
    assert rotation_angle(got, world_at).max() < 1e-6


@pytest.mark.slow
def test_world_freeze_holds_to_1e6_on_every_real_skeleton(bpy, mocap_dir):
    """Every take in ../shared/mocap (rest matrices off orthonormal by up to 4e-6), every bone with
    children frozen in WORLD, a depth of the tree at a time: held to 1e-6 rad as Blender plays it,
    or to the float32 spacing of the bone's key values where they wind past a few turns (a bone held
    still under a body that turns round accumulates whole turns of its Euler angles)."""
    from addon.blender.files import import_bvh
    from tests.builders import blender_orientations
    for path in sorted(mocap_dir.glob("*.bvh")):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        ob = import_bvh(path, scale=CMU_METRES)
        source = ob.animation_data.action
        first, last = (int(f) for f in source.frame_range)
        ref = (first + last) // 2
        frames = np.unique(np.linspace(first, last, 60).astype(int))
        depth = {b.name: len(b.parent_recursive) for b in ob.data.bones}
        for d in sorted({depth[b.name] for b in ob.data.bones if b.children}):
            bones = tuple(b.name for b in ob.data.bones if depth[b.name] == d and b.children)
            ob.animation_data.action = source
            result = run_edit("freeze", ob, bones=bones, value="frame", frame=float(ref), space="WORLD")
            keys = curves_by_path(ob, result.action)
            got = blender_orientations(bpy, ob, bones, np.append(frames, ref))
            for b in bones:
                size = max(np.abs(k[:, 1]).max() for (p, _), k in keys.items() if f'["{b}"].rotation' in p)
                tol = max(1e-6, 1.5 * float(np.spacing(np.float32(size))))
                err = rotation_angle(got[b][:-1], got[b][-1]).max()
                assert err < tol, (path.name, b, err, size)
