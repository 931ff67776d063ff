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


def _source_action(layout, settings, ob):
    layout.prop(settings, "source_action")
    if settings.source_action is None:
        ad = ob.animation_data
        layout.label(text=f"Using {ad.action.name}" if ad and ad.action else "No action assigned",
                     icon="ACTION")


def fill(op, settings, prefix, names):
    """Copy the panel's settings (``prefix + name``) into the operator button's properties."""
    for name in names:
        setattr(op, name, getattr(settings, prefix + name))
    if hasattr(op, "action") and settings.source_action is not None:
        op.action = settings.source_action.name


class VIEW3D_PT_motion_resample(_MotionPanel, bpy.types.Panel):
    bl_label = "Resample"
    bl_idname = "VIEW3D_PT_motion_resample"

    def draw(self, context):
        s = context.scene.motion_toolkit
        layout = self.layout
        layout.use_property_split = True
        _source_action(layout, s, context.object)
        layout.prop(s, "resample_target")
        layout.prop(s, {"FPS": "resample_fps", "DURATION": "resample_duration",
                        "FACTOR": "resample_factor"}[s.resample_target])
        layout.prop(s, "resample_method")
        layout.prop(s, "resample_lowpass")
        layout.prop(s, "resample_set_scene")
        op = layout.operator(MOTION_OT_resample.bl_idname, text="Resample", icon="TIME")
        fill(op, s, "resample_", ("target", "fps", "duration", "factor", "method", "lowpass", "set_scene"))


class VIEW3D_PT_motion_freeze(_MotionPanel, bpy.types.Panel):
    bl_label = "Freeze Joints"
    bl_idname = "VIEW3D_PT_motion_freeze"

    def draw(self, context):
        s = context.scene.motion_toolkit
        layout = self.layout
        layout.use_property_split = True
        _source_action(layout, s, context.object)
        layout.prop(s, "freeze_value")
        if s.freeze_value == "frame" or s.freeze_offset:
            layout.prop(s, "freeze_frame", text="Reference" if s.freeze_offset else "Frame")
        if s.freeze_value == "custom":
            layout.prop(s, "freeze_order")
            layout.prop(s, "freeze_quaternion" if s.freeze_order == "QUATERNION" else "freeze_rotation")
        layout.prop(s, "freeze_space")
        layout.prop(s, "freeze_use_range")
        if s.freeze_use_range:
            col = layout.column(align=True)
            col.prop(s, "freeze_frame_start")
            col.prop(s, "freeze_frame_end")
        layout.prop(s, "freeze_blend")
        layout.prop(s, "freeze_offset")
        layout.prop(s, "freeze_children")
        op = layout.operator(MOTION_OT_freeze_joints.bl_idname, text="Freeze Selected Bones", icon="FREEZE")
        fill(op, s, "freeze_", ("value", "frame", "rotation", "quaternion", "order", "space", "use_range",
                               "frame_start", "frame_end", "blend", "offset", "children"))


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
        layout.prop_search(s, "splice_root_bone", ob.data, "bones")
        layout.prop(s, "splice_weight")
        layout.prop(s, "splice_space")
        layout.prop(s, "splice_timing")
        layout.prop(s, "splice_offset")
        row = layout.row()
        row.enabled = s.splice_upper is not None
        op = row.operator(MOTION_OT_splice_upper_body.bl_idname, text="Splice", icon="MOD_ARMATURE")
        op.upper_action = s.splice_upper.name if s.splice_upper else ""
        op.lower_action = s.splice_lower.name if s.splice_lower else ""
        fill(op, s, "splice_", ("root_bone", "weight", "space", "timing", "offset"))


CLASSES = (VIEW3D_PT_motion_resample, VIEW3D_PT_motion_freeze, VIEW3D_PT_motion_splice)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
