"""Bad input to every edit operator through bpy.ops, table-driven: the CLI's cases that an operator can be
given (issue 9).

Headless, an operator that reports an ERROR and returns CANCELLED makes bpy.ops raise RuntimeError
with the report's text ("Error: <message>\\n"); one that returns CANCELLED without an error report
returns {'CANCELLED'}. Each case must do one of those with one line, capitalised as Blender's UI
writes it, naming the problem (never "... failed: ValueError" or a traceback), and change nothing:
no new action, the armature's action and every action's fake user as they were, the scene's fps and
frame range unchanged.

Operator properties are not clamped to the options' limits (those are soft limits, for dragging),
so a script's out-of-range value is refused with the CLI's message instead of silently clamped; a
float property holds at most Blender's largest float, which an operator reads back as infinity.
"""
import math

import numpy as np
import pytest

from tests.builders import animate_randomly, edit_armature, humanoid_bones

NAN, INF = math.nan, math.inf
FPS = 24

# (operator, properties, what the message says). The rig: 'Hum' playing 'Walk' (frames 1..30 at 24 fps),
# 'Wave' (1..10) for the upper body and clip B, 'Pose' (one key at frame 5), 'Empty' (no keys).
CASES = [
    # resample: rates, speeds and durations (the CLI's --fps / --factor / --duration cases)
    ("resample", dict(fps=NAN), "FPS must be a finite number, got nan"),
    ("resample", dict(fps=INF), "FPS must be a finite number, got inf"),
    ("resample", dict(fps=-INF), "FPS must be a finite number, got -inf"),
    ("resample", dict(fps=1e9), "FPS must be between 1e-06 and 32767, got 1e+09"),
    ("resample", dict(fps=60000.0), "FPS must be between 1e-06 and 32767, got 60000"),
    ("resample", dict(fps=32767.6), "FPS must be between 1e-06 and 32767, got 32767.6"),
    ("resample", dict(fps=-30.0), "FPS must be between 1e-06 and 32767, got -30"),
    ("resample", dict(fps=0.0), "FPS must be between 1e-06 and 32767, got 0"),
    ("resample", dict(fps=1e-7), "FPS must be between 1e-06 and 32767, got 1e-07"),
    ("resample", dict(target="FACTOR", factor=1e-9), "Blender's last frame is 1048574"),
    ("resample", dict(target="FACTOR", factor=1e-30), "Blender's last frame is 1048574"),
    ("resample", dict(target="FACTOR", factor=0.0), "Speed must be positive, got 0"),
    ("resample", dict(target="FACTOR", factor=-2.0), "Speed must be positive, got -2"),
    ("resample", dict(target="FACTOR", factor=NAN), "Speed must be a finite number, got nan"),
    ("resample", dict(target="FACTOR", factor=INF), "Speed must be a finite number, got inf"),
    ("resample", dict(target="DURATION", duration=1e6), "Blender's last frame is 1048574"),
    ("resample", dict(target="DURATION", duration=1e30), "Blender's last frame is 1048574"),
    ("resample", dict(target="DURATION", duration=0.0), "Duration must be positive, got 0"),
    ("resample", dict(target="DURATION", duration=-2.0), "Duration must be positive, got -2"),
    ("resample", dict(target="DURATION", duration=NAN), "Duration must be a finite number, got nan"),
    ("resample", dict(target="DURATION", duration=2.0, action="Pose"), "A single-pose motion has no duration"),
    # resample: an edit that would change nothing, and sources it cannot read
    ("resample", dict(fps=24.0), "Walk is already at 24 fps"),
    ("resample", dict(target="FACTOR", factor=1.0), "A speed of 1 changes nothing"),
    ("resample", dict(target="DURATION", duration=29 / 24), "Walk already lasts 1.20833 s"),
    ("resample", dict(fps=30.0, action="Nope"), "No action named 'Nope'"),
    ("resample", dict(fps=30.0, action="Empty"), "Action 'Empty' is empty: it has no F-curves (no keys) to read"),
    # freeze: bones, frames, ranges, rotations, blends (the CLI's freeze cases)
    ("freeze_joints", dict(), "Select the bones to freeze"),
    ("freeze_joints", dict(bones="Tail", value="rest"), "has no bone named 'Tail'"),
    ("freeze_joints", dict(bones=" , ", value="rest"), "Select the bones to freeze"),
    ("freeze_joints", dict(bones="LeftArm", frame=500), "Frame 500 is outside the action"),
    ("freeze_joints", dict(bones="LeftArm", frame=5_000_000), "Frame 5e+06 is past what Blender can hold"),
    ("freeze_joints", dict(bones="LeftArm", offset=True), "An offset needs a target other than the frame"),
    ("freeze_joints", dict(bones="LeftArm", value="custom", rotation_order="QUATERNION",
                           rotation_quaternion=(NAN, 0.0, 0.0, 0.0)),
     "The custom quaternion must be 4 finite numbers, got (nan, 0, 0, 0)"),
    ("freeze_joints", dict(bones="LeftArm", value="custom", rotation_order="QUATERNION",
                           rotation_quaternion=(1.0, INF, 0.0, 0.0)),
     "The custom quaternion must be 4 finite numbers, got (1, inf, 0, 0)"),
    ("freeze_joints", dict(bones="LeftArm", value="custom", rotation_order="QUATERNION",
                           rotation_quaternion=(0.0, 0.0, 0.0, 0.0)), "The custom quaternion must not be all zeros"),
    ("freeze_joints", dict(bones="LeftArm", value="custom", rotation_euler=(NAN, 0.0, 0.0)),
     "The custom rotation (Euler XYZ) must be 3 finite numbers, got (nan, 0, 0)"),
    ("freeze_joints", dict(bones="LeftArm", value="custom", rotation_euler=(0.0, -INF, 0.0)),
     "The custom rotation (Euler XYZ) must be 3 finite numbers, got (0, -inf, 0)"),
    ("freeze_joints", dict(bones="LeftArm", value="custom", rotation_order="ZYX", rotation_euler=(1e20, 0.0, 0.0)),
     "The custom rotation (Euler ZYX): each number must be at most 1e+09 in size"),
    ("freeze_joints", dict(bones="LeftArm", value="rest", use_frame_range=True, frame_range_start=10,
                           frame_range_end=5), "Range 10..5: the end is before the start"),
    ("freeze_joints", dict(bones="LeftArm", value="rest", use_frame_range=True, frame_range_start=-15,
                           frame_range_end=-5), "Range start -15 is outside the action's frames 1..30"),
    ("freeze_joints", dict(bones="LeftArm", value="rest", use_frame_range=True, frame_range_start=900,
                           frame_range_end=950), "outside the action"),
    ("freeze_joints", dict(bones="LeftArm", value="rest", use_frame_range=True, frame_range_start=1,
                           frame_range_end=2_000_000), "Range 2e+06 is past what Blender can hold"),
    ("freeze_joints", dict(bones="LeftArm", value="rest", blend=NAN), "Blend must be a finite number, got nan"),
    ("freeze_joints", dict(bones="LeftArm", value="rest", blend=INF), "Blend must be a finite number, got inf"),
    ("freeze_joints", dict(bones="LeftArm", value="rest", blend=-3.0), "Blend must be at least 0, got -3"),
    ("freeze_joints", dict(bones="LeftArm", value="rest", blend=1e30), "Blend 1e+30 is past what Blender can hold"),
    ("freeze_joints", dict(bones="LeftArm", value="rest", action="Nope"), "No action named 'Nope'"),
    ("freeze_joints", dict(bones="LeftArm", value="rest", action="Empty"), "Action 'Empty' is empty"),
    # splice: the upper action, weight, offset, root, timing
    ("splice_upper_body", dict(), "Choose the upper-body action"),
    ("splice_upper_body", dict(upper_action="Nope"), "No action named 'Nope'"),
    ("splice_upper_body", dict(upper_action="Wave", lower_action="Nope"), "No action named 'Nope'"),
    ("splice_upper_body", dict(upper_action="Empty"), "Action 'Empty' is empty"),
    ("splice_upper_body", dict(upper_action="Wave", weight=NAN), "Weight must be a finite number, got nan"),
    ("splice_upper_body", dict(upper_action="Wave", weight=3.0), "Weight must be between 0 and 1, got 3"),
    ("splice_upper_body", dict(upper_action="Wave", weight=-0.5), "Weight must be between 0 and 1, got -0.5"),
    ("splice_upper_body", dict(upper_action="Wave", offset=NAN), "Offset must be a finite number, got nan"),
    ("splice_upper_body", dict(upper_action="Wave", offset=-INF), "Offset must be a finite number, got -inf"),
    ("splice_upper_body", dict(upper_action="Wave", offset=1e30), "Offset 1e+30 is past what Blender can hold"),
    ("splice_upper_body", dict(upper_action="Wave", root_bone="Tail"), "has no bone named 'Tail'"),
    ("splice_upper_body", dict(upper_action="Wave", lower_action="Pose", timing="fit"),
     "Fit timing needs a lower action longer than one frame; 'Pose' has one key at frame 5"),
    ("splice_upper_body", dict(upper_action="Wave", timing="fit", offset=40.0),
     "The offset (40 frames) leaves no time for the upper motion: 'Walk' lasts 29 frames (1..30)"),
    # transition: clip B, the cut, the windows, the blend
    ("transition", dict(), "Choose the clip to transition to"),
    ("transition", dict(to_action="Nope"), "No action named 'Nope'"),
    ("transition", dict(to_action="Wave", from_action="Nope"), "No action named 'Nope'"),
    ("transition", dict(to_action="Empty"), "Action 'Empty' is empty"),
    ("transition", dict(to_action="Wave", use_cut=True, cut_a=900, cut_b=5), "The cut in A (900) is outside"),
    ("transition", dict(to_action="Wave", use_cut=True, cut_a=10, cut_b=-40), "The cut in B (-40) is outside"),
    ("transition", dict(to_action="Wave", use_window_b=True, window_b_start=1, window_b_end=9000),
     "Window B's end (9000) is outside"),
    ("transition", dict(to_action="Wave", use_window_a=True, window_a_start=20, window_a_end=10),
     "From Window 20..10: the end is before the start"),
    ("transition", dict(to_action="Wave", use_blend=True, blend=NAN), "Blend must be a finite number, got nan"),
    ("transition", dict(to_action="Wave", use_blend=True, blend=INF), "Blend must be a finite number, got inf"),
    ("transition", dict(to_action="Wave", use_blend=True, blend=-1.0), "Blend must be at least 0, got -1"),
    # reach: the hand, the target, the range
    ("reach_target", dict(), "Choose the bone that reaches"),
    ("reach_target", dict(bone="LeftHand"), "Choose the target"),
    ("reach_target", dict(bone="Tail", target="0,0,1"), "has no bone named 'Tail'"),
    ("reach_target", dict(bone="Hips", target="0,0,1"), "has no two bones above it"),
    ("reach_target", dict(bone="LeftHand", target="Nope"), "No object named 'Nope' to reach"),
    ("reach_target", dict(bone="LeftHand", target="nan,0,1"), "X,Y,Z as three finite numbers"),
    ("reach_target", dict(bone="LeftHand", target="0,0,1", use_frame_range=True, frame_range_start=500,
                          frame_range_end=600), "outside the motion's frames"),
    ("reach_target", dict(bone="LeftHand", target="0,0,1", blend=NAN), "Blend must be a finite number, got nan"),
    # terrain: the ground
    ("walk_on_terrain", dict(), "Choose the ground mesh"),
    ("walk_on_terrain", dict(ground="Hum"), "The ground 'Hum' is not a mesh (it is an armature)"),
    ("walk_on_terrain", dict(ground="Nope"), "No object named 'Nope' to walk on"),
    ("walk_on_terrain", dict(ground="/nowhere/stairs.blend:Stairs"), "Ground file not found"),
    # blend: clip B, the weight and its curve, the additive base, the mask (Wave is a third of Walk's
    # length, so the rows that must get past reading set timewarp none)
    ("blend", dict(), "Choose the clip to blend with"),
    ("blend", dict(with_action="Nope"), "No action named 'Nope'"),
    ("blend", dict(with_action="Wave", action="Nope"), "No action named 'Nope'"),
    ("blend", dict(with_action="Empty"), "Action 'Empty' is empty"),
    ("blend", dict(with_action="Wave", weight=NAN), "Weight must be a finite number, got nan"),
    ("blend", dict(with_action="Wave", weight=INF), "Weight must be a finite number, got inf"),
    ("blend", dict(with_action="Wave", weight=1.5), "Weight must be between 0 and 1, got 1.5"),
    ("blend", dict(with_action="Wave", weight=-0.5), "Weight must be between 0 and 1, got -0.5"),
    ("blend", dict(with_action="Wave", timewarp="none", weight_curve="1:0,900:1"),
     "The weight curve's frame (900) is outside Walk's frames 1..30"),
    ("blend", dict(with_action="Wave", timewarp="none", weight_curve="-5:0,10:1"),
     "The weight curve's frame (-5) is outside Walk's frames 1..30"),
    ("blend", dict(with_action="Wave", weight_curve="abc"), "The weight curve expects F:W,F:W,... (frames and "
                                                            "weights), got 'abc'"),
    ("blend", dict(with_action="Wave", weight_curve="1:2"), "The weight curve: the weight at frame 1 must be "
                                                            "between 0 and 1, got 2"),
    ("blend", dict(with_action="Wave", weight_curve="1:nan"), "'1:nan' is not a frame Blender can hold"),
    ("blend", dict(with_action="Wave", weight_curve="10:0,5:1"), "The weight curve: the frames must increase"),
    ("blend", dict(with_action="Wave", mode="add"), "Add mode needs a base to measure B from"),
    ("blend", dict(with_action="Wave", mode="add", base_action="Nope"), "No action named 'Nope'"),
    ("blend", dict(with_action="Wave", timewarp="none", mode="add", base_action="Walk",
                   base_frame=900), "The base frame (900) is outside Walk's frames 1..30"),
    ("blend", dict(with_action="Wave", timewarp="none", root_bone="Tail"), "has no bone named 'Tail'"),
    ("blend", dict(with_action="Wave", timewarp="none", mask_bones="Tail"), "has no bone named 'Tail'"),
    ("blend", dict(with_action="Wave"), "The clips' lengths differ more than 3 times (30 and 10 samples): the time "
                                         "warp's slope is limited to 1/3..3: blend them frame by frame"),
]


def make_scene(bpy):
    """'Hum' playing 'Walk', with 'Wave', 'Pose' and 'Empty' kept by a fake user; active and selected."""
    from addon.blender import compat
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = FPS, 1.0
    scene.frame_start, scene.frame_end = 1, 30
    ob = edit_armature(bpy, "Hum", humanoid_bones())
    modes = {pb.name: "QUATERNION" for pb in ob.pose.bones}
    wave = animate_randomly(bpy, ob, np.random.default_rng(3), frames=np.arange(1, 11), scale_sigma=0.0,
                            action_name="Wave", with_location=False, modes=modes)
    pose, bag = compat.new_action_for(ob, "Pose")
    for pb in ob.pose.bones:
        for i, v in enumerate((1.0, 0.0, 0.0, 0.0)):
            fc = compat.new_fcurve(bag, pb.path_from_id("rotation_quaternion"), i, pb.name)
            fc.keyframe_points.add(1)
            fc.keyframe_points.foreach_set("co", [5.0, v])
            fc.update()
    empty = bpy.data.actions.new("Empty")
    if compat.HAS_SLOTS:
        empty.slots.new(id_type="OBJECT", name=ob.name)
    walk = animate_randomly(bpy, ob, np.random.default_rng(0), frames=np.arange(1, 31), scale_sigma=0.0,
                            action_name="Walk", with_location=False, modes=modes)
    for action in (wave, pose, empty):
        action.use_fake_user = True
    bpy.context.view_layer.objects.active = ob
    ob.select_set(True)
    return ob, walk


def state(bpy, ob):
    scene = bpy.context.scene
    return {"actions": sorted((a.name, a.use_fake_user) for a in bpy.data.actions),
            "assigned": ob.animation_data.action.name,
            "scene": (scene.render.fps, scene.render.fps_base, scene.frame_start, scene.frame_end)}


def outcome(bpy, operator, props):
    """(returned set or None, the report's text or None) of ``bpy.ops.motion.<operator>(**props)``."""
    try:
        return getattr(bpy.ops.motion, operator)(**props), None
    except RuntimeError as exc:
        return None, str(exc)


@pytest.fixture
def scene(bpy, addon):
    return make_scene(bpy)


def test_the_table_names_registered_operators():
    """Hand-written cases for the edits' own rules; the generic ones (every number field of every
    registered edit) are generated from the registry in test_every_edit."""
    from addon.core.edits import specs
    assert len(CASES) >= 30
    assert {op for op, _, _ in CASES} <= {s.operator for s in specs()}


@pytest.mark.parametrize("operator, props, message", CASES,
                         ids=[f"{i}-{op}" for i, (op, _, _) in enumerate(CASES)])
def test_bad_input_is_one_line_naming_the_problem_and_changes_nothing(bpy, scene, operator, props, message):
    ob, _ = scene
    before = state(bpy, ob)
    returned, text = outcome(bpy, operator, props)
    assert returned in (None, {"CANCELLED"}), f"ran: {returned}"
    assert text is not None, "cancelled without a report"
    assert text.startswith("Error: ") and text.endswith("\n"), repr(text)
    lines = text[len("Error: "):].rstrip("\n").split("\n")
    assert len(lines) == 1, text
    line = lines[0]
    assert line[:1].isupper(), line
    assert message in line, line
    assert "Traceback" not in line and "failed:" not in line and "Error:" not in line, line
    assert "--" not in line, line         # the command line's flags are for the CLI's messages
    assert state(bpy, ob) == before


def test_blend_with_a_clip_of_an_armature_sharing_no_bone_is_refused_and_changes_nothing(bpy, scene):
    """Clip B keyed on another armature whose bones have other names: one report line, nothing changed
    (the CLI's "no bones in common" row, with an action of this file)."""
    from addon.blender import compat
    ob, walk = scene
    other = edit_armature(bpy, "Other", [("Tail", None, (0, 0, 0), (0, 0, 1), 0.0, False),
                                         ("Tip", "Tail", (0, 0, 1), (0, 0, 2), 0.0, True)])
    elsewhere = animate_randomly(bpy, other, np.random.default_rng(5), frames=np.arange(1, 31), scale_sigma=0.0,
                                 action_name="Elsewhere", with_location=False)
    elsewhere.use_fake_user = True
    bpy.context.view_layer.objects.active = ob
    ob.select_set(True)

    def keys():
        return [tuple(k.co) for fc in compat.channels_for(other, elsewhere).fcurves for k in fc.keyframe_points]
    before, before_keys = state(bpy, ob), keys()
    returned, text = outcome(bpy, "blend", dict(with_action="Elsewhere"))
    assert returned is None and text == "Error: The two armatures have no bones in common\n", (returned, text)
    assert state(bpy, ob) == before and ob.animation_data.action == walk
    assert other.animation_data.action == elsewhere and keys() == before_keys
