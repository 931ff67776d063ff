"""3D Viewport > Sidebar > Motion: one panel per edit, settings from scene.motion_toolkit."""
import bpy

from .operators import MOTION_OT_freeze_joints, MOTION_OT_resample, MOTION_OT_splice_upper_body


class _MotionPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Motion"

    @classmethod
    def poll(cls, context):
        ob = context.object
        return ob is not None and ob.type == "ARMATURE" and context.mode in ("OBJECT", "POSE")


def _current_action_label(layout, ob):
    ad = ob.animation_data
    layout.label(text=f"Action: {ad.action.name}" if ad and ad.action else "No action assigned",
                 icon="ACTION")


class VIEW3D_PT_motion_resample(_MotionPanel, bpy.types.Panel):
    bl_label = "Resample"
    bl_idname = "VIEW3D_PT_motion_resample"

    def draw(self, context):
        s = context.scene.motion_toolkit
        layout = self.layout
        layout.use_property_split = True
        _current_action_label(layout, context.object)
        layout.prop(s, "resample_target")
        layout.prop(s, {"FPS": "resample_fps", "DURATION": "resample_duration",
                        "FACTOR": "resample_factor"}[s.resample_target])
        layout.prop(s, "resample_method")
        layout.prop(s, "resample_lowpass")
        layout.prop(s, "resample_set_scene")
        op = layout.operator(MOTION_OT_resample.bl_idname, text="Resample", icon="TIME")
        op.target, op.fps, op.duration, op.factor = (s.resample_target, s.resample_fps, s.resample_duration,
                                                     s.resample_factor)
        op.method, op.lowpass, op.set_scene = s.resample_method, s.resample_lowpass, s.resample_set_scene


class VIEW3D_PT_motion_freeze(_MotionPanel, bpy.types.Panel):
    bl_label = "Freeze Joints"
    bl_idname = "VIEW3D_PT_motion_freeze"

    def draw(self, context):
        s = context.scene.motion_toolkit
        layout = self.layout
        layout.use_property_split = True
        _current_action_label(layout, context.object)
        layout.prop(s, "freeze_value")
        if s.freeze_value == "frame" or s.freeze_offset:
            layout.prop(s, "freeze_frame", text="Reference" if s.freeze_offset else "Frame")
        if s.freeze_value == "custom":
            layout.prop(s, "freeze_rotation")
            layout.prop(s, "freeze_order")
        layout.prop(s, "freeze_space")
        layout.prop(s, "freeze_use_range")
        if s.freeze_use_range:
            col = layout.column(align=True)
            col.prop(s, "freeze_start")
            col.prop(s, "freeze_end")
        layout.prop(s, "freeze_blend")
        layout.prop(s, "freeze_offset")
        layout.prop(s, "freeze_children")
        op = layout.operator(MOTION_OT_freeze_joints.bl_idname, text="Freeze Selected Bones", icon="FREEZE")
        op.value, op.frame, op.rotation, op.order = s.freeze_value, s.freeze_frame, s.freeze_rotation, s.freeze_order
        op.space, op.use_range, op.frame_start, op.frame_end = (s.freeze_space, s.freeze_use_range, s.freeze_start,
                                                                s.freeze_end)
        op.blend, op.offset, op.children = s.freeze_blend, s.freeze_offset, s.freeze_children


class VIEW3D_PT_motion_splice(_MotionPanel, bpy.types.Panel):
    bl_label = "Splice Upper Body"
    bl_idname = "VIEW3D_PT_motion_splice"

    def draw(self, context):
        s = context.scene.motion_toolkit
        ob = context.object
        layout = self.layout
        layout.use_property_split = True
        layout.prop(s, "splice_lower")
        layout.prop(s, "splice_upper")
        layout.prop_search(s, "splice_root", ob.data, "bones")
        layout.prop(s, "splice_weight")
        layout.prop(s, "splice_space")
        layout.prop(s, "splice_timing")
        layout.prop(s, "splice_offset")
        row = layout.row()
        row.enabled = s.splice_upper is not None
        op = row.operator(MOTION_OT_splice_upper_body.bl_idname, text="Splice", icon="MOD_ARMATURE")
        op.upper_action = s.splice_upper.name if s.splice_upper else ""
        op.lower_action = s.splice_lower.name if s.splice_lower else ""
        op.root_bone, op.weight, op.space = s.splice_root, s.splice_weight, s.splice_space
        op.timing, op.offset = s.splice_timing, s.splice_offset


CLASSES = (VIEW3D_PT_motion_resample, VIEW3D_PT_motion_freeze, VIEW3D_PT_motion_splice)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
