"""Reading actions (addon.blender.read) against Blender's own evaluation: FK, every channel kind, bad input."""
import numpy as np
import pytest

from tests.builders import (INHERIT_SCALE, animate_randomly, blender_pose_matrices, core_order,
                            humanoid_bones, edit_armature, random_tree)


def core_pose(read):
    from addon.core import fk
    return fk.local2global(read.motion.skeleton, read.motion.rotations, read.motion.locations, read.motion.scales)


def assert_matches_blender(bpy, ob, read, tol_rel=1e-5):
    got = core_pose(read)
    want = blender_pose_matrices(bpy, ob, read.frames)[:, core_order(ob, read.motion.skeleton)]
    size = read.motion.skeleton.size()
    err = np.abs(got - want)
    # Rotation-scale part relative to its magnitude, translations relative to the skeleton size.
    rs = err[..., :3, :3].max() / max(1.0, np.abs(want[..., :3, :3]).max())
    tr = err[..., :3, 3].max() / max(size, np.abs(want[..., :3, 3]).max())
    assert rs < tol_rel and tr < tol_rel, (rs, tr)


@pytest.mark.parametrize("seed", [0, 1])
def test_fk_matches_blender_default_flags(bpy, seed):
    from addon.blender.read import read_action
    rng = np.random.default_rng(seed)
    ob = random_tree(bpy, 25, rng, object_matrix=None)
    animate_randomly(bpy, ob, rng, frames=np.arange(1, 13), scale_sigma=0.3)
    read = read_action(ob)
    assert read.motion.n_frames == 12 and read.frames[0] == 1.0
    assert_matches_blender(bpy, ob, read)


def test_fk_matches_blender_every_bone_option(bpy):
    from addon.blender.read import read_action
    rng = np.random.default_rng(5)
    ob = random_tree(bpy, 48, rng, connected_share=0.4)
    # Every inherit_scale mode with and without inherit rotation and local location, cycled.
    for i, bone in enumerate(ob.data.bones):
        if i == 0:
            bone.use_local_location = False
            continue
        bone.inherit_scale = INHERIT_SCALE[i % 6]
        bone.use_inherit_rotation = (i // 6) % 2 == 0
        bone.use_local_location = (i // 12) % 2 == 0
    bpy.context.view_layer.update()
    animate_randomly(bpy, ob, rng, frames=np.arange(1, 9), scale_sigma=0.4)
    read = read_action(ob)
    assert not read.motion.skeleton.is_default_inheritance
    assert_matches_blender(bpy, ob, read)


def test_sparse_bezier_keys_read_as_played(bpy):
    from addon.blender.read import read_action
    rng = np.random.default_rng(11)
    ob = edit_armature(bpy, "Hum", humanoid_bones())
    animate_randomly(bpy, ob, rng, frames=[1, 9, 20, 31], interpolation="BEZIER", scale_sigma=0.0,
                     modes={pb.name: "XYZ" for pb in ob.pose.bones})
    read = read_action(ob)
    np.testing.assert_array_equal(read.frames, np.arange(1, 32))
    assert_matches_blender(bpy, ob, read)


def test_fractional_keys_keep_their_grid(bpy):
    from addon.blender.read import read_action
    rng = np.random.default_rng(2)
    ob = edit_armature(bpy, "Hum", humanoid_bones())
    frames = 1.5 + 0.25 * np.arange(17)
    animate_randomly(bpy, ob, rng, frames=frames, scale_sigma=0.0)
    bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = 30, 1.001
    read = read_action(ob)
    np.testing.assert_allclose(read.frames, frames)
    assert read.motion.fps == pytest.approx(4 * 30 / 1.001)
    assert_matches_blender(bpy, ob, read)


def fcurves_of(ob, action):
    from addon.blender import compat
    return list(compat.channels_for(ob, action).fcurves)


def read_keys_list(fc):
    from addon.blender.read import read_keys
    return read_keys(fc).tolist()


def test_bad_input_messages(bpy):
    from addon.blender.read import read_action
    from addon.core.errors import InputError
    mesh = bpy.data.objects.new("Cube", bpy.data.meshes.new("Cube"))
    with pytest.raises(InputError, match="'Cube' is not an armature"):
        read_action(mesh)
    ob = edit_armature(bpy, "Hum", humanoid_bones())
    with pytest.raises(InputError, match="armature 'Hum' has no action"):
        read_action(ob)
    from addon.blender import compat
    action, bag = compat.new_action_for(ob, "Other")
    from tests.builders import key_curve
    key_curve(bpy, bag, ob, 'pose.bones["Ghost"].location', 0, "Ghost", [1, 2], [0, 1])
    with pytest.raises(InputError, match="'Other' animates none of the bones of 'Hum'"):
        read_action(ob)
    fc = key_curve(bpy, bag, ob, 'pose.bones["Hips"].location', 0, "Hips", [1, 2, 3], [0, 1, 2])
    read = read_action(ob)
    assert any("missing from 'Hum', skipped: Ghost" in w for w in read.warnings)
    fc.keyframe_points[1].co[1] = float("nan")
    with pytest.raises(InputError, match=r"Hips.*NaN or infinite key"):
        read_action(ob)
    fc.keyframe_points[1].co[1] = 1.0
    ob.pose.bones["Head"].constraints.new("COPY_ROTATION")
    assert any("constraints (Head)" in w and "bake" in w for w in read_action(ob).warnings)
    # Blender clamps fps >= 1 and fps_base > 0, so the reader's fps check is only for scene stand-ins.
    from addon.blender.read import effective_fps

    class Render:
        fps, fps_base = 0, 1.0

    class Scene:
        name, render = "Broken", Render()
    with pytest.raises(InputError, match="scene 'Broken' has a frame rate of 0 fps: it must be positive"):
        effective_fps(Scene())


def test_warnings_for_modifiers_drivers_and_other_modes(bpy):
    from addon.blender.read import read_action
    from tests.builders import key_curve
    from addon.blender import compat
    ob = edit_armature(bpy, "Hum", humanoid_bones())
    ob.pose.bones["Head"].rotation_mode = "QUATERNION"
    action, bag = compat.new_action_for(ob, "Mixed")
    fc = key_curve(bpy, bag, ob, 'pose.bones["Head"].rotation_quaternion', 1, "Head", [1, 10], [0.0, 0.5])
    fc.modifiers.new("NOISE")
    key_curve(bpy, bag, ob, 'pose.bones["Head"].rotation_euler', 0, "Head", [1, 10], [0.0, 1.0])
    drv = ob.driver_add('pose.bones["Neck"].rotation_euler', 2)
    drv.driver.expression = "0.5"
    read = read_action(ob)
    text = " | ".join(read.warnings)
    assert "have modifiers" in text and "bake" in text
    assert "are driven (Neck)" in text
    assert "Head (rotation_euler while the bone is in QUATERNION)" in text
    # The modifier is evaluated, as Blender plays it.
    bpy.context.scene.frame_set(5)
    head = read.motion.skeleton.index("Head")
    q = ob.pose.bones["Head"].rotation_quaternion
    np.testing.assert_allclose(read.motion.rotations[4, head], np.array(q) / np.linalg.norm(q), atol=1e-6)


def test_action_without_a_slot_for_the_armature(bpy):
    from addon.blender import compat
    from addon.blender.read import read_action
    from addon.core.errors import InputError
    if not compat.HAS_SLOTS:
        pytest.skip("Blender before 4.4 has no action slots: every action applies to any object")
    ob = edit_armature(bpy, "Hum", humanoid_bones())
    action = bpy.data.actions.new("ForMesh")
    action.slots.new(id_type="MESH", name="Cube")
    with pytest.raises(InputError, match="action 'ForMesh' has no slot for armature 'Hum'"):
        read_action(ob, action)
