"""Per-scene settings shown by the sidebar panels (the operators have their own copies)."""
import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty,
                       PointerProperty, StringProperty)

RESAMPLE_TARGETS = [("FPS", "Frame Rate", "Same timing at another frame rate"),
                    ("DURATION", "Duration", "Stretch or squash to a duration in seconds"),
                    ("FACTOR", "Speed", "Play faster or slower by a factor")]
RESAMPLE_METHODS = [("slerp", "Slerp", "Linear in time, spherical for rotations"),
                    ("cubic", "Smooth", "Cubic (Catmull-Rom) through the source poses")]
FREEZE_VALUES = [("frame", "Frame", "The pose at a frame"), ("rest", "Rest Pose", "The rest pose"),
                 ("mean", "Mean", "The mean rotation over the range"), ("custom", "Custom", "A rotation you enter")]
FREEZE_SPACES = [("LOCAL", "Local", "Constant rotation relative to the parent"),
                 ("WORLD", "World", "Constant orientation in armature space while the parent moves")]
EULER_ORDERS = [(o, o, f"Euler {o}") for o in ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")]
ROTATION_ORDERS = EULER_ORDERS + [("QUATERNION", "Quaternion", "A quaternion (W, X, Y, Z)")]
SPLICE_SPACES = [("LOCAL", "Local", "Copy the splice root's rotation relative to its parent"),
                 ("HEADING", "Heading", "Keep the upper torso's orientation relative to its root's heading"),
                 ("WORLD", "World", "Keep the upper torso's armature-space orientation")]
SPLICE_TIMINGS = [("hold", "Hold", "Hold the upper motion's last pose"), ("loop", "Loop", "Loop the upper motion"),
                  ("fit", "Fit", "Stretch the upper motion to the lower one's length")]


class MotionToolkitSettings(bpy.types.PropertyGroup):
    source_action: PointerProperty(name="Action", type=bpy.types.Action,
                                   description="Action to resample or freeze (default: the armature's current one)")
    resample_target: EnumProperty(name="Target", items=RESAMPLE_TARGETS, default="FPS")
    resample_fps: FloatProperty(name="FPS", default=30.0, min=0.001, soft_max=240.0, precision=3)
    resample_duration: FloatProperty(name="Duration", default=1.0, min=0.001, unit="TIME_ABSOLUTE")
    resample_factor: FloatProperty(name="Speed", default=1.0, min=0.001, soft_max=10.0)
    resample_method: EnumProperty(name="Method", items=RESAMPLE_METHODS, default="slerp")
    resample_lowpass: BoolProperty(name="Low-pass", description="Filter before downsampling", default=False)
    resample_set_scene: BoolProperty(name="Set Scene FPS", default=True,
                                     description="Set the scene's fps and frame range so timing is unchanged")

    freeze_value: EnumProperty(name="Hold", items=FREEZE_VALUES, default="frame")
    freeze_frame: IntProperty(name="Frame", default=1)
    freeze_rotation: FloatVectorProperty(name="Rotation", size=3, subtype="EULER", unit="ROTATION")
    freeze_order: EnumProperty(name="Order", items=ROTATION_ORDERS, default="XYZ")
    freeze_quaternion: FloatVectorProperty(name="Quaternion", size=4, subtype="QUATERNION",
                                           default=(1.0, 0.0, 0.0, 0.0))
    freeze_space: EnumProperty(name="Space", items=FREEZE_SPACES, default="LOCAL")
    freeze_use_range: BoolProperty(name="Range", default=False, description="Freeze only a frame range")
    freeze_frame_start: IntProperty(name="Start", default=1)
    freeze_frame_end: IntProperty(name="End", default=100)
    freeze_blend: IntProperty(name="Blend", default=0, min=0, description="Blend-in and blend-out frames")
    freeze_offset: BoolProperty(name="Offset", default=False,
                                description="Add a constant offset to the joints' motion instead of holding")
    freeze_children: BoolProperty(name="Children", default=False, description="Also freeze their children")

    splice_upper: PointerProperty(name="Upper Body", type=bpy.types.Action)
    splice_lower: PointerProperty(name="Lower Body", type=bpy.types.Action,
                                  description="Default: the armature's current action")
    splice_root_bone: StringProperty(name="Root Bone", description="Default: the lowest joint above the legs")
    splice_weight: FloatProperty(name="Weight", default=1.0, min=0.0, max=1.0, subtype="FACTOR")
    splice_space: EnumProperty(name="Space", items=SPLICE_SPACES, default="LOCAL")
    splice_timing: EnumProperty(name="Timing", items=SPLICE_TIMINGS, default="hold")
    splice_offset: FloatProperty(name="Offset", default=0.0, description="Start the upper motion this many frames later")


def register():
    bpy.utils.register_class(MotionToolkitSettings)
    bpy.types.Scene.motion_toolkit = PointerProperty(type=MotionToolkitSettings)


def unregister():
    del bpy.types.Scene.motion_toolkit
    bpy.utils.unregister_class(MotionToolkitSettings)
