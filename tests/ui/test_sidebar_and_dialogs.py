"""Issue 12 through bpy.ops and RNA: dialogs prefilled from the sidebar, per-armature sources,
greyed buttons that say why, defaults from the clip, zombie arms in one step, results marking."""
import math

import numpy as np
import pytest

from tests.builders import animate_randomly, edit_armature, humanoid_bones

M = np.diag([-1.0, 1.0, 1.0])


def rig(bpy, name="Hum", action="Walk", frames=30, seed=0):
    ob = edit_armature(bpy, name, humanoid_bones())
    animate_randomly(bpy, ob, np.random.default_rng(seed), frames=np.arange(1, frames + 1), scale_sigma=0.0,
                     action_name=action, with_location=False, modes={b[0]: "QUATERNION" for b in humanoid_bones()})
    bpy.context.view_layer.objects.active = ob
    ob.select_set(True)
    return ob


def other_action(bpy, ob, name, frames, seed=3):
    from addon.blender import compat
    current = ob.animation_data.action
    action = animate_randomly(bpy, ob, np.random.default_rng(seed), frames=np.arange(1, frames + 1), scale_sigma=0.0,
                              action_name=name, with_location=False,
                              modes={pb.name: pb.rotation_mode for pb in ob.pose.bones})
    action.use_fake_user = True
    compat.assign_action(ob, current)
    return action


class StandIn:
    """Stands in for an operator's properties (``invoke`` cannot run headless: no window)."""

    def __init__(self, bpy, edit, **given):
        from addon.ui.props import properties
        for name, definition in properties(edit.options, panel=False).items():
            kw, kind = definition.keywords, definition.function.__name__
            fallback = ("" if "String" in kind else (0.0,) * kw.get("size", 3) if "Vector" in kind else
                        kw["items"][0][0] if "Enum" in kind else 0)
            setattr(self, name, kw.get("default", fallback))
        self.__dict__.update(given)
        self._given = set(given)
        self.properties = self
        self.edit = edit

    def is_property_set(self, name):
        return name in self._given


def prefilled(bpy, edit_name, **given):
    from addon.blender.edits import edit_named
    from addon.ui.operators import MotionOperator
    op = StandIn(bpy, edit_named(edit_name), **given)
    MotionOperator.prefill(op, bpy.context)
    return op


# --------------------------------------------------------------------------- 1. dialogs prefilled

def test_menu_dialog_is_prefilled_from_the_sidebar_and_the_armature(bpy, addon):
    ob = rig(bpy)
    wave = other_action(bpy, ob, "Wave", 12)
    s = bpy.context.scene.motion_toolkit.resample
    s.target, s.factor = "FACTOR", 2.0
    op = prefilled(bpy, "resample")
    assert (op.target, op.factor) == ("FACTOR", 2.0)
    op = prefilled(bpy, "resample", factor=3.0)     # what the caller sets is kept
    assert (op.target, op.factor) == ("FACTOR", 3.0)
    ob.motion_toolkit.splice_upper_action = wave
    op = prefilled(bpy, "splice")
    assert op.upper_action == "Wave" and op.lower_action == ""
    # ... so the dialog's edit succeeds with what it shows.
    assert bpy.ops.motion.splice_upper_body(upper_action=op.upper_action) == {"FINISHED"}


def test_dialog_defaults_follow_the_clip_and_the_selection(bpy, addon):
    from addon.blender import compat
    ob = rig(bpy, frames=67)
    bpy.context.scene.frame_set(12)
    compat.select_pose_bone(ob.pose.bones["LeftArm"])
    op = prefilled(bpy, "freeze")
    assert (op.frame_range_start, op.frame_range_end, op.frame) == (1, 67, 12)
    assert op.bones == "LeftArm"
    s = bpy.context.scene.motion_toolkit.freeze
    s.use_frame_range, s.frame_range_start, s.frame_range_end = True, 5, 20   # the sidebar's own values win
    op = prefilled(bpy, "freeze")
    assert (op.use_frame_range, op.frame_range_start, op.frame_range_end) == (True, 5, 20)


def test_a_do_nothing_resample_is_refused(bpy, addon):
    ob = rig(bpy)                                   # keyed on every frame at the scene's 24 fps
    names = {a.name for a in bpy.data.actions}
    with pytest.raises(RuntimeError, match="Walk is already at 24 fps"):
        bpy.ops.motion.resample(fps=24)
    with pytest.raises(RuntimeError, match="A speed of 1 changes nothing"):
        bpy.ops.motion.resample(target="FACTOR", factor=1.0)
    assert {a.name for a in bpy.data.actions} == names and ob.animation_data.action.name == "Walk"
    assert bpy.ops.motion.resample(fps=30) == {"FINISHED"}


def test_sidebar_button_runs_without_a_dialog_and_menu_entries_invoke(bpy, addon):
    """The sidebar's button invokes the operator with from_panel: it runs the edit with the settings
    it passes (no dialog; without a window, in one call); the menu's entries invoke a dialog."""
    from addon.ui import operators
    ob = rig(bpy)
    walk = ob.animation_data.action
    assert bpy.ops.motion.resample("INVOKE_DEFAULT", from_panel=True, fps=12.0) == {"FINISHED"}
    assert ob.animation_data.action != walk and ob.animation_data.action.name.endswith("12fps")
    assert operators.MOTION_MT_edit.bl_label == "Motion Toolkit"


# --------------------------------------------------------------------------- 2. sources per armature

def test_each_panel_has_its_own_source_remembered_per_armature(bpy, addon):
    from addon.ui import sources
    from addon.ui.panels import panel_state
    from addon.blender.edits import edit_named
    a = rig(bpy, "A")
    wave = other_action(bpy, a, "Wave", 12)
    b = rig(bpy, "B", action="Run", seed=5)
    a.motion_toolkit.resample_action = wave
    assert a.motion_toolkit.freeze_action is None and b.motion_toolkit.resample_action is None
    assert sources.source_action(edit_named("resample"), a) == wave
    assert sources.source_action(edit_named("freeze"), a).name == "Walk"
    bpy.context.view_layer.objects.active = b
    _, view, current, _ = panel_state(edit_named("resample"), bpy.context)
    assert current.action == ""                     # B's own action, not A's pick


def test_a_picked_action_enables_an_armature_without_one(bpy, addon):
    from addon.blender.edits import edit_named
    from addon.ui.panels import panel_state
    ob = rig(bpy)
    walk = ob.animation_data.action
    walk.use_fake_user = True
    bare = edit_armature(bpy, "Bare", humanoid_bones())
    bpy.context.view_layer.objects.active = bare
    assert panel_state(edit_named("resample"), bpy.context)[3] == \
        "Armature 'Bare' has no action to edit: assign one or pick one"
    with pytest.raises(RuntimeError, match="'Bare' has no action to edit"):
        bpy.ops.motion.resample()
    bare.motion_toolkit.resample_action = walk
    assert panel_state(edit_named("resample"), bpy.context)[3] is None
    assert bpy.ops.motion.resample.poll()
    assert bpy.ops.motion.resample(action="Walk", fps=12) == {"FINISHED"}
    assert bare.animation_data.action.name == "Walk_12fps"


def test_pickers_list_only_actions_that_fit(bpy, addon):
    from addon.ui.sources import action_fits
    ob = rig(bpy)
    other = edit_armature(bpy, "Tail", [("Tail", None, (0, 0, 0), (0, 0, 1), 0, False)])
    animate_randomly(bpy, other, np.random.default_rng(1), frames=np.arange(1, 5), scale_sigma=0.0,
                     action_name="Wag", with_location=False)
    assert action_fits(ob, bpy.data.actions["Walk"])
    assert not action_fits(ob, bpy.data.actions["Wag"])


# --------------------------------------------------------------------------- 3. not animatable, greyed with why

def test_sources_and_operator_properties_are_described_and_not_animatable(bpy, addon):
    from addon.blender.edits import EDITS
    assert not bpy.types.Object.bl_rna.properties["motion_toolkit"].is_animatable
    ob = rig(bpy)
    for p in ob.motion_toolkit.bl_rna.properties:
        if p.identifier != "rna_type":
            assert not p.is_animatable and p.description, p.identifier
    for edit in EDITS:
        for p in getattr(bpy.ops.motion, edit.operator).get_rna_type().properties:
            if p.identifier != "rna_type":
                assert p.description, (edit.name, p.identifier)


def tooltip_problems(text):
    return text and (text[0] != text[0].upper() or text.rstrip().endswith("."))


def test_tooltips_are_in_blenders_style(bpy, addon):
    """Capitalised, no trailing period: every property, enum item and button of the add-on's own files."""
    from addon.blender.edits import EDITS
    bad = []
    settings = bpy.context.scene.motion_toolkit
    owners = [getattr(bpy.ops.motion, e.operator).get_rna_type() for e in EDITS]
    owners += [getattr(settings, e.name).bl_rna for e in EDITS]
    for rna in owners:
        for p in rna.properties:
            if p.identifier == "rna_type":
                continue
            texts = [p.description] + [i.description for i in getattr(p, "enum_items", ())]
            bad += [(rna.identifier, p.identifier, t) for t in texts if tooltip_problems(t)]
    for e in EDITS:
        if tooltip_problems(e.description):
            bad.append((e.name, "description", e.description))
    assert bad == []


def test_greyed_buttons_say_why_in_the_panel_and_the_tooltip(bpy, addon):
    from addon.blender.edits import edit_named
    from addon.ui.panels import panel_state
    ob = rig(bpy)
    s = bpy.context.scene.motion_toolkit.freeze
    assert panel_state(edit_named("freeze"), bpy.context)[3] == "Select the bones to freeze"
    from addon.blender import compat
    compat.select_pose_bone(ob.pose.bones["LeftArm"])
    assert panel_state(edit_named("freeze"), bpy.context)[3] is None
    s.value, s.offset = "frame", True
    why = panel_state(edit_named("freeze"), bpy.context)[3]
    assert why.startswith("An offset needs a target") and "--" not in why
    op_type = bpy.types.MOTION_OT_freeze_joints
    props = StandIn(bpy, edit_named("freeze"), offset=True, from_panel=True)
    props.frame = 1
    assert op_type.description(bpy.context, props).endswith("Disabled: " + why)
    props.from_panel = False                        # the menu's entry: the dialog lets you fix it
    assert "Disabled" not in op_type.description(bpy.context, props)
    # The Splice button, with no upper action picked.
    splice = StandIn(bpy, edit_named("splice"), from_panel=True)
    assert bpy.types.MOTION_OT_splice_upper_body.description(bpy.context, splice).endswith(
        "Disabled: Choose the upper-body action")


def test_panels_stay_for_non_armatures_and_edit_mode_with_the_reason(bpy, addon):
    from addon.ui.operators import context_problem
    from addon.ui.panels import PANELS
    assert all(not hasattr(p, "poll") or p.poll(bpy.context) for p in PANELS)
    mesh = bpy.data.objects.new("Cube", bpy.data.meshes.new("Cube"))
    bpy.context.scene.collection.objects.link(mesh)
    bpy.context.view_layer.objects.active = mesh
    assert context_problem(bpy.context) == "Select an armature (the active object is not one)"


def test_resample_button_tooltip_follows_the_target(bpy, addon):
    from addon.blender.edits import edit_named
    op = bpy.types.MOTION_OT_resample
    props = StandIn(bpy, edit_named("resample"), target="FACTOR", factor=2.0, from_panel=True)
    assert op.description(bpy.context, props) == "Play the action 2 times as fast"
    props.target = "FPS"
    assert "keeping its timing" in op.description(bpy.context, props)
    props.from_panel = False                        # the menu: no settings yet, the dialog shows them
    assert op.description(bpy.context, props) == edit_named("resample").description


# --------------------------------------------------------------------------- 4. defaults from the clip

def test_sidebar_defaults_follow_the_clip(bpy, addon):
    ob = rig(bpy, frames=67)
    wave = other_action(bpy, ob, "Wave", 40)
    s = bpy.context.scene.motion_toolkit.freeze
    s.use_frame_range = True                        # switched on: the clip's range, not 1-100
    assert (s.frame_range_start, s.frame_range_end) == (1, 67)
    ob.motion_toolkit.freeze_action = wave          # the source changes: its range
    assert (s.frame_range_start, s.frame_range_end) == (1, 40)
    bpy.context.scene.frame_set(9)
    s.value = "rest"
    s.value = "frame"                               # Frame shown again: the current frame
    assert s.frame == 9
    r = bpy.context.scene.motion_toolkit.resample
    r.target = "DURATION"                           # 66 frames at 24 fps
    assert r.duration == pytest.approx(66 / 24, abs=1e-3)
    r.duration = 1.5
    r.method = "cubic"                              # does not show Duration: the value typed stays
    assert r.duration == 1.5


# --------------------------------------------------------------------------- 5. zombie arms in one step

def pose_rotations(bpy, ob, frame, names):
    bpy.context.scene.frame_set(frame)
    return {n: np.array(ob.pose.bones[n].matrix)[:3, :3] for n in names}


@pytest.mark.parametrize("space", ["WORLD", "LOCAL"])
def test_mirror_freezes_both_arms_forward_in_one_call(bpy, addon, space):
    from addon.blender import compat
    ob = rig(bpy)
    if space == "LOCAL":     # symmetric shoulders, so LOCAL holds are comparable in the world
        for name in ("Hips", "Spine", "Spine1"):
            for fc in compat.channels_for(ob, ob.animation_data.action).fcurves:
                if f'"{name}"' in fc.data_path:
                    for k in fc.keyframe_points:
                        k.co[1] = k.handle_left[1] = k.handle_right[1] = 1.0 if fc.array_index == 0 else 0.0
    compat.select_pose_bone(ob.pose.bones["LeftArm"])
    # Arm forward: the left arm (along +X) turned -90 degrees about Z points to -Y (the character's front).
    assert bpy.ops.motion.freeze_joints(value="custom", rotation_order="XYZ", space=space, mirror=True,
                                        rotation_euler=(0.0, 0.0, math.radians(-90))) == {"FINISHED"}
    new = ob.animation_data.action
    assert new.name == "Walk_frozen"
    for frame in (1, 8, 17, 30):
        r = pose_rotations(bpy, ob, frame, ("LeftArm", "RightArm"))
        np.testing.assert_allclose(r["RightArm"], M @ r["LeftArm"] @ M, atol=1e-5)
        y_axis = r["LeftArm"][:, 1]                 # a bone points along its Y axis
        if space == "WORLD":
            np.testing.assert_allclose(y_axis, [0, -1, 0], atol=1e-5)


def test_hold_the_current_pose_keyed_or_not(bpy, addon):
    from addon.blender import compat
    ob = rig(bpy)
    bpy.context.scene.frame_set(5)
    pb = ob.pose.bones["LeftArm"]
    posed = np.array([math.cos(0.4), 0.0, 0.0, math.sin(0.4)])
    pb.rotation_quaternion = posed                  # posed by hand, not keyed
    compat.select_pose_bone(pb)
    assert bpy.ops.motion.freeze_joints(value="pose", mirror=True) == {"FINISHED"}
    for frame in (1, 15, 30):
        bpy.context.scene.frame_set(frame)
        q = np.array(ob.pose.bones["LeftArm"].rotation_quaternion)
        assert abs(q @ posed) == pytest.approx(1.0, abs=1e-6)
    op = bpy.context.window_manager.operators[-1] if bpy.context.window_manager.operators else None
    if op is not None:
        assert op.properties.bones == "LeftArm"     # the redo panel shows the bones used


def test_mirror_needs_a_counterpart(bpy, addon):
    rig(bpy)
    with pytest.raises(RuntimeError, match="has a mirror counterpart"):
        bpy.ops.motion.freeze_joints(bones="Head", value="rest", mirror=True)


# --------------------------------------------------------------------------- 6. results

def test_chained_results_are_marked_do_not_stack_and_can_be_cleaned_up(bpy, addon):
    from addon.blender import compat
    ob = rig(bpy)
    walk = ob.animation_data.action
    compat.select_pose_bone(ob.pose.bones["LeftArm"])
    assert bpy.ops.motion.freeze_joints(value="rest") == {"FINISHED"}
    first = ob.animation_data.action
    assert first.name == "Walk_frozen" and first["motion_toolkit_result"] == "freeze"
    assert first["motion_toolkit_source"] == "Walk" and walk.use_fake_user
    assert bpy.ops.motion.freeze_joints(value="rest", bones="RightArm") == {"FINISHED"}
    second = ob.animation_data.action
    assert second.name == "Walk_frozen.001" and second["motion_toolkit_source"] == "Walk"
    # The replaced result is kept in a muted NLA stash track (it survives saving), not with a fake user.
    assert not first.use_fake_user and first.users == 1
    (track,) = ob.animation_data.nla_tracks
    assert track.name == "[Action Stash]" and track.mute and [s.action for s in track.strips] == [first]
    assert bpy.ops.motion.resample(fps=12) == {"FINISHED"}
    assert not second.use_fake_user and second.users == 1
    assert [t.name for t in ob.animation_data.nla_tracks] == ["[Action Stash]", "[Action Stash].001"]
    assert bpy.ops.anim.motion_clean_up_results() == {"FINISHED"}
    assert not len(ob.animation_data.nla_tracks)        # the emptied stash tracks went with them
    left = {a.name for a in bpy.data.actions}
    assert "Walk_frozen" not in left and "Walk_frozen.001" not in left and "Walk" in left
    assert ob.animation_data.action.name in left


# --------------------------------------------------------------------------- 8. the splice root shown

def test_the_chosen_splice_root_is_shown_before_the_click(bpy, addon):
    from addon.blender.edits import edit_named
    from addon.ui.operators import field_hints
    from addon.ui.panels import panel_state
    ob = rig(bpy)
    current = panel_state(edit_named("splice"), bpy.context)[2]
    assert field_hints(edit_named("splice"), current, ob) == {"root_bone": "Automatic: Spine1",
                                                              "lower_action": "Using Walk"}


def test_with_mirror_on_the_freeze_panel_names_the_counterparts(bpy, addon):
    """Mirror on with LeftArm selected: the panel says RightArm gets the mirrored hold too."""
    from addon.blender.edits import edit_named
    from addon.core.edits.freeze import FreezeOptions
    from tests.builders import animate_randomly, edit_armature, humanoid_bones
    import numpy as np
    ob = edit_armature(bpy, "Hum", humanoid_bones())
    animate_randomly(bpy, ob, np.random.default_rng(0), frames=np.arange(1, 11), action_name="Walk")
    freeze = edit_named("freeze")
    assert [h.text for h in freeze.hints(ob, FreezeOptions(bones=("LeftArm",), mirror=True))] == \
        ["Mirrored to RightArm"]
    assert freeze.hints(ob, FreezeOptions(bones=("LeftArm",))) == ()
    (hint,) = freeze.hints(ob, FreezeOptions(bones=("Spine",), mirror=True))
    assert hint.icon == "ERROR" and hint.text.startswith("none of Spine has a mirror counterpart")


def test_the_freeze_frame_is_the_current_frame_until_one_is_typed(bpy, addon):
    rig(bpy, frames=67)
    s = bpy.context.scene.motion_toolkit.freeze
    bpy.context.scene.frame_set(12)
    assert s.frame == 12
    bpy.context.scene.frame_set(20)
    assert s.frame == 20                            # follows the playhead
    s.frame = 7
    bpy.context.scene.frame_set(30)
    assert s.frame == 7                             # typed: kept
