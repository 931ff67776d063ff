"""Operators through bpy.ops (headless Blender raises RuntimeError with the report), registration."""
import numpy as np
import pytest

from tests.builders import edit_armature, humanoid_bones, animate_randomly


def make_rig(bpy, rng_seed=0, frames=30):
    ob = edit_armature(bpy, "Hum", humanoid_bones())
    animate_randomly(bpy, ob, np.random.default_rng(rng_seed), frames=np.arange(1, frames + 1),
                     scale_sigma=0.0, action_name="Walk", with_location=False)
    bpy.context.view_layer.objects.active = ob
    ob.select_set(True)
    return ob


def test_poll_messages_say_why(bpy, addon):
    with pytest.raises(RuntimeError, match="Select an armature"):
        bpy.ops.motion.resample()
    mesh = bpy.data.objects.new("Cube", bpy.data.meshes.new("Cube"))
    bpy.context.scene.collection.objects.link(mesh)
    bpy.context.view_layer.objects.active = mesh
    with pytest.raises(RuntimeError, match="Select an armature"):
        bpy.ops.motion.freeze_joints()
    ob = edit_armature(bpy, "Bare", humanoid_bones())
    bpy.context.view_layer.objects.active = ob
    with pytest.raises(RuntimeError, match="'Bare' has no action to edit"):
        bpy.ops.motion.resample()


def test_resample_operator_reports_and_keeps_source(bpy, addon, capfd):
    ob = make_rig(bpy)
    capfd.readouterr()
    source = ob.animation_data.action
    assert bpy.ops.motion.resample(target="FACTOR", factor=2.0) == {"FINISHED"}
    new = ob.animation_data.action
    assert new != source and source.use_fake_user
    # 30 frames at 24 fps played twice as fast: 29 / 2 = 14.5 frame steps, rounded (half to even) to 14.
    assert new.frame_range[:] == (1.0, 15.0)
    # Headless Blender prints an operator's reports.
    out = capfd.readouterr()
    assert "Info: Resampled Walk: 30 frames at 24 fps to 15 frames at 24 fps (Walk_x2)" in out.out + out.err


def test_freeze_operator_on_selected_bones_and_errors(bpy, addon):
    from addon.blender import compat
    ob = make_rig(bpy)
    with pytest.raises(RuntimeError, match="Select the bones to freeze"):
        bpy.ops.motion.freeze_joints()
    compat.select_pose_bone(ob.pose.bones["LeftArm"])
    assert bpy.ops.motion.freeze_joints(value="rest") == {"FINISHED"}
    assert ob.animation_data.action.name.startswith("Walk_frozen")
    with pytest.raises(RuntimeError, match="has no bone named 'Tail'"):
        bpy.ops.motion.freeze_joints(bones="Tail")
    with pytest.raises(RuntimeError, match="outside the action's frames"):
        bpy.ops.motion.freeze_joints(bones="LeftArm", frame=500)
    with pytest.raises(RuntimeError, match="An offset needs a target"):
        bpy.ops.motion.freeze_joints(bones="LeftArm", offset=True)


def test_splice_operator(bpy, addon):
    ob = make_rig(bpy)
    lower = ob.animation_data.action
    upper = animate_randomly(bpy, ob, np.random.default_rng(3), frames=np.arange(1, 11), scale_sigma=0.0,
                             action_name="Wave", with_location=False,
                             modes={pb.name: pb.rotation_mode for pb in ob.pose.bones})
    upper.use_fake_user = True
    ob.animation_data.action = lower
    compat_assign(ob, lower)
    with pytest.raises(RuntimeError, match="Choose the upper-body action"):
        bpy.ops.motion.splice_upper_body()
    with pytest.raises(RuntimeError, match="No action named 'Nope'"):
        bpy.ops.motion.splice_upper_body(upper_action="Nope")
    assert bpy.ops.motion.splice_upper_body(upper_action="Wave", weight=0.5, timing="loop") == {"FINISHED"}
    assert ob.animation_data.action.name.startswith("Walk+Wave")


def compat_assign(ob, action):
    from addon.blender import compat
    compat.assign_action(ob, action)


def menu_entries(bpy, menus):
    return {m: len(getattr(getattr(bpy.types, m).draw, "_draw_funcs", [])) for m in menus}


def test_register_unregister_leaves_nothing_behind(bpy):
    import addon as motion_addon
    before_menus = menu_entries(bpy, ("VIEW3D_MT_pose", "VIEW3D_MT_object_animation"))
    for _ in range(2):
        motion_addon.register()
        # In Object > Animation only, which is also Pose > Animation (not at the Pose menu's top level).
        assert menu_entries(bpy, before_menus) == {"VIEW3D_MT_pose": before_menus["VIEW3D_MT_pose"],
                                                   "VIEW3D_MT_object_animation":
                                                   before_menus["VIEW3D_MT_object_animation"] + 1}
        assert hasattr(bpy.types, "MOTION_OT_resample") and hasattr(bpy.types, "VIEW3D_PT_motion_splice")
        assert hasattr(bpy.types.Scene, "motion_toolkit")
        motion_addon.unregister()
        for name in ("MOTION_OT_resample", "MOTION_OT_freeze_joints", "MOTION_OT_splice_upper_body",
                     "MOTION_MT_edit", "VIEW3D_PT_motion_resample", "VIEW3D_PT_motion_freeze",
                     "VIEW3D_PT_motion_splice", "MotionToolkitSettings"):
            assert not hasattr(bpy.types, name), name
        assert not hasattr(bpy.types.Scene, "motion_toolkit")
        assert menu_entries(bpy, before_menus) == before_menus


def test_freeze_operator_custom_euler_and_quaternion(bpy, addon):
    import math
    ob = make_rig(bpy)
    ob.pose.bones["Head"].rotation_mode = "QUATERNION"
    source = ob.animation_data.action
    assert bpy.ops.motion.freeze_joints(bones="Head", value="custom", rotation_order="QUATERNION",
                                        rotation_quaternion=(0.0, 0.0, 0.0, 2.0)) == {"FINISHED"}
    for f in (1, 15, 30):
        bpy.context.scene.frame_set(f)
        np.testing.assert_allclose(ob.pose.bones["Head"].rotation_quaternion, [0, 0, 0, 1], atol=1e-6)
    ob.animation_data.action = source
    assert bpy.ops.motion.freeze_joints(bones="Head", value="custom", rotation_order="ZYX",
                                        rotation_euler=(0.0, 0.0, math.radians(90))) == {"FINISHED"}
    bpy.context.scene.frame_set(7)
    q = np.array(ob.pose.bones["Head"].rotation_quaternion)
    np.testing.assert_allclose(abs(q @ [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)]), 1.0, atol=1e-6)
    with pytest.raises(RuntimeError, match="must not be all zeros"):
        bpy.ops.motion.freeze_joints(bones="Head", value="custom", rotation_order="QUATERNION", rotation_quaternion=(0, 0, 0, 0))


@pytest.mark.parametrize("value", ["rest", "mean", "custom", "pose"])
def test_freeze_operator_on_an_action_without_frame_1(bpy, addon, value):
    """Keys on 50..80 only: Rest, Mean, Custom and Current Pose run; the hidden Frame field keeps its
    default (1), which only Hold = Frame and Offset use (issue 9 #18)."""
    ob = edit_armature(bpy, "Hum", humanoid_bones())
    animate_randomly(bpy, ob, np.random.default_rng(3), frames=np.arange(50, 81), scale_sigma=0.0,
                     action_name="Late", with_location=False)
    bpy.context.view_layer.objects.active = ob
    ob.select_set(True)
    assert bpy.ops.motion.freeze_joints(bones="LeftArm", value=value) == {"FINISHED"}
    new = ob.animation_data.action
    assert new.name.startswith("Late_frozen") and new.frame_range[:] == (50.0, 80.0)
    with pytest.raises(RuntimeError, match=r"Frame 1 is outside the action's frames 50\.\.80"):
        bpy.ops.motion.freeze_joints(bones="LeftArm", value="frame")


@pytest.mark.parametrize("edit", ["resample", "freeze"])
def test_a_failed_write_leaves_the_source_assigned_and_no_new_action(bpy, addon, monkeypatch, edit):
    from addon.blender import write
    ob = make_rig(bpy)
    source = ob.animation_data.action
    names = {a.name for a in bpy.data.actions}
    calls = []

    def broken(*args, **kwargs):
        calls.append(1)
        if len(calls) > 1:
            raise MemoryError("simulated failure half-way through writing")
        return real(*args, **kwargs)
    real = write.write_joint_channels
    monkeypatch.setattr(write, "write_joint_channels", broken)
    with pytest.raises(RuntimeError, match="simulated failure"):
        if edit == "resample":
            bpy.ops.motion.resample(fps=12)
        else:
            bpy.ops.motion.freeze_joints(bones="LeftArm,RightArm", value="rest")
    assert len(calls) == 2
    assert ob.animation_data.action == source and not source.use_fake_user
    assert {a.name for a in bpy.data.actions} == names
    assert bpy.context.scene.render.fps == 24
