"""Thin operators: a cheap poll that says why, then read, core, write, report."""
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty, StringProperty

from ..core import transforms as tf
from ..core.errors import InputError
from ..blender import compat, edit_actions
from ..blender.action_io import find_action
from . import settings as S


def armature_poll(cls, context, need_action=True):
    ob = context.object
    if ob is None or ob.type != "ARMATURE":
        cls.poll_message_set("Select an armature (the active object is not one)")
        return False
    if context.mode not in ("OBJECT", "POSE"):
        cls.poll_message_set("Switch to Object or Pose mode")
        return False
    if need_action and not (ob.animation_data and ob.animation_data.action):
        cls.poll_message_set(f"Armature {ob.name!r} has no action to edit")
        return False
    return True


class _MotionOperator:
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        wm = context.window_manager
        wm.progress_begin(0.0, 1.0)
        try:
            result = self.run(context, wm.progress_update)
        except InputError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except Exception as exc:  # noqa: BLE001 - an operator must report, not leave a traceback
            self.report({"ERROR"}, f"{self.bl_label} failed: {type(exc).__name__}: {exc}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        for w in result.warnings:
            self.report({"WARNING"}, w)
        self.report({"INFO"}, result.message)
        return {"FINISHED"}


class MOTION_OT_resample(_MotionOperator, bpy.types.Operator):
    """Rebuild the action at another frame rate, duration or speed, keeping its timing"""
    bl_idname = "motion.resample"
    bl_label = "Resample Motion"

    action: StringProperty(name="Action", description="Source action (default: the armature's)")
    target: EnumProperty(name="Target", items=S.RESAMPLE_TARGETS, default="FPS")
    fps: FloatProperty(name="FPS", default=30.0, min=0.001, soft_max=240.0, precision=3)
    duration: FloatProperty(name="Duration", default=1.0, min=0.001)
    factor: FloatProperty(name="Speed", default=1.0, min=0.001, soft_max=10.0)
    method: EnumProperty(name="Method", items=S.RESAMPLE_METHODS, default="slerp")
    lowpass: BoolProperty(name="Low-pass", default=False)
    set_scene: BoolProperty(name="Set Scene FPS", default=True)

    @classmethod
    def poll(cls, context):
        return armature_poll(cls, context)

    def run(self, context, progress):
        t = self.target
        return edit_actions.resample_action(
            context.object, find_action(self.action), fps=self.fps if t == "FPS" else None,
            duration=self.duration if t == "DURATION" else None, factor=self.factor if t == "FACTOR" else None,
            method=self.method, lowpass=self.lowpass, set_scene=self.set_scene, scene=context.scene,
            progress=progress)


class MOTION_OT_freeze_joints(_MotionOperator, bpy.types.Operator):
    """Hold the selected bones at a constant rotation, or add a constant offset to them"""
    bl_idname = "motion.freeze_joints"
    bl_label = "Freeze Joints"

    bones: StringProperty(name="Bones", description="Comma-separated bone names (default: the selected bones)")
    action: StringProperty(name="Action", description="Source action (default: the armature's)")
    value: EnumProperty(name="Hold", items=S.FREEZE_VALUES, default="frame")
    frame: IntProperty(name="Frame", default=1, description="Frame to hold, or the offset's reference frame")
    rotation: FloatVectorProperty(name="Rotation", size=3, subtype="EULER", unit="ROTATION")
    order: EnumProperty(name="Order", items=S.ROTATION_ORDERS, default="XYZ")
    quaternion: FloatVectorProperty(name="Quaternion", size=4, subtype="QUATERNION", default=(1.0, 0.0, 0.0, 0.0))
    space: EnumProperty(name="Space", items=S.FREEZE_SPACES, default="LOCAL")
    use_range: BoolProperty(name="Range", default=False)
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=100)
    blend: IntProperty(name="Blend", default=0, min=0)
    offset: BoolProperty(name="Offset", default=False)
    children: BoolProperty(name="Children", default=False)

    @classmethod
    def poll(cls, context):
        return armature_poll(cls, context)

    def run(self, context, progress):
        ob = context.object
        bones = [b.strip() for b in self.bones.split(",") if b.strip()]
        if not bones:
            bones = [pb.name for pb in ob.pose.bones if compat.is_pose_bone_selected(pb)]
        if not bones:
            raise InputError("select the bones to freeze (none are selected)")
        rotation = self.custom_rotation() if self.value == "custom" else None
        if self.offset and self.value == "frame":
            raise InputError("an offset needs a target other than the frame itself: choose Rest, Mean or Custom")
        return edit_actions.freeze_bones(
            ob, bones, find_action(self.action), value=self.value, frame=self.frame, rotation=rotation,
            space=self.space, frame_range=(self.frame_start, self.frame_end) if self.use_range else None,
            blend=self.blend, offset=self.offset, children=self.children, scene=context.scene, progress=progress)


    def custom_rotation(self):
        if self.order != "QUATERNION":
            return tf.euler_to_quat(list(self.rotation), self.order)
        if not any(self.quaternion):
            raise InputError("the custom quaternion must not be all zeros")
        return list(self.quaternion)


class MOTION_OT_splice_upper_body(_MotionOperator, bpy.types.Operator):
    """Splice the upper body of one action onto the lower body of another"""
    bl_idname = "motion.splice_upper_body"
    bl_label = "Splice Upper Body"

    upper_action: StringProperty(name="Upper Body", description="Action for the splice root's subtree")
    lower_action: StringProperty(name="Lower Body", description="Default: the armature's current action")
    root_bone: StringProperty(name="Root Bone", description="Default: the lowest joint above the legs")
    weight: FloatProperty(name="Weight", default=1.0, min=0.0, max=1.0, subtype="FACTOR")
    space: EnumProperty(name="Space", items=S.SPLICE_SPACES, default="LOCAL")
    timing: EnumProperty(name="Timing", items=S.SPLICE_TIMINGS, default="hold")
    offset: FloatProperty(name="Offset", default=0.0, description="Start the upper motion this many frames later")

    @classmethod
    def poll(cls, context):
        return armature_poll(cls, context, need_action=False)

    def run(self, context, progress):
        ob = context.object
        if not self.upper_action:
            raise InputError("choose the upper-body action")
        lower = find_action(self.lower_action)
        if lower is None and not (ob.animation_data and ob.animation_data.action):
            raise InputError(f"armature {ob.name!r} has no action: choose a lower-body action")
        return edit_actions.splice_actions(
            ob, find_action(self.upper_action), None, lower, root=self.root_bone or None, weight=self.weight,
            space=self.space, timing=self.timing, offset=self.offset, scene=context.scene, progress=progress)


class MOTION_MT_edit(bpy.types.Menu):
    bl_idname = "MOTION_MT_edit"
    bl_label = "Motion"

    def draw(self, context):
        layout = self.layout
        layout.operator(MOTION_OT_resample.bl_idname, text="Resample...")
        layout.operator(MOTION_OT_freeze_joints.bl_idname, text="Freeze Joints...")
        layout.operator(MOTION_OT_splice_upper_body.bl_idname, text="Splice Upper Body...")


def _menu_entry(self, context):
    self.layout.menu(MOTION_MT_edit.bl_idname)


CLASSES = (MOTION_OT_resample, MOTION_OT_freeze_joints, MOTION_OT_splice_upper_body, MOTION_MT_edit)
MENUS = ("VIEW3D_MT_pose", "VIEW3D_MT_object_animation")


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    for menu in MENUS:
        getattr(bpy.types, menu).append(_menu_entry)


def unregister():
    for menu in MENUS:
        getattr(bpy.types, menu).remove(_menu_entry)
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
