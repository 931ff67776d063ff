"""The Transition operator and panel, made from the registry like every edit."""
import numpy as np
import pytest

from tests.builders import animate_randomly, edit_armature, humanoid_bones


def rig_with_two_actions(bpy):
    ob = edit_armature(bpy, "Hum", humanoid_bones())
    modes = {pb.name: "QUATERNION" for pb in ob.pose.bones}
    b = animate_randomly(bpy, ob, np.random.default_rng(4), frames=np.arange(1, 41), scale_sigma=0.0,
                         action_name="Run", with_location=False, modes=modes)
    b.use_fake_user = True
    a = animate_randomly(bpy, ob, np.random.default_rng(5), frames=np.arange(1, 61), scale_sigma=0.0,
                         action_name="Walk", with_location=False, modes=modes)
    bpy.context.view_layer.objects.active = ob
    return ob, a, b


def test_transition_operator_runs_with_a_manual_cut(bpy, addon, capfd):
    ob, walk, run = rig_with_two_actions(bpy)
    capfd.readouterr()
    assert bpy.ops.motion.transition(to_action="Run", use_cut=True, cut_a=30, cut_b=5, use_blend=True,
                                     blend=6.0) == {"FINISHED"}
    new = ob.animation_data.action
    assert new.name == "Walk>Run" and new.frame_range[:] == (1.0, 30.0 + (40 - 5))
    out = capfd.readouterr()
    assert "Info: Transition Walk to Run as Walk>Run: cut at frame 30 of Walk, frame 5 of Run; blended over 6 frames" in out.out + out.err
    # Before the cut the pose is Walk's, as Blender plays it.
    bpy.context.scene.frame_set(12)
    got = [tuple(pb.rotation_quaternion) for pb in ob.pose.bones]
    ob.animation_data.action = walk
    bpy.context.scene.frame_set(12)
    want = [tuple(pb.rotation_quaternion) for pb in ob.pose.bones]
    unit = lambda q: np.array(q) / np.linalg.norm(q, axis=-1, keepdims=True)   # the builder's keys are not unit
    np.testing.assert_allclose(np.abs(np.sum(unit(got) * unit(want), -1)), 1.0, atol=1e-6)


def test_transition_operator_errors_are_reports(bpy, addon):
    rig_with_two_actions(bpy)
    with pytest.raises(RuntimeError, match="Choose the clip to transition to"):
        bpy.ops.motion.transition()
    with pytest.raises(RuntimeError, match="No action named 'Nope'"):
        bpy.ops.motion.transition(to_action="Nope")
    with pytest.raises(RuntimeError, match="The cut in A"):
        bpy.ops.motion.transition(to_action="Run", use_cut=True, cut_a=500, cut_b=5)


def test_transition_panel_settings(bpy, addon):
    from addon.core.edits.transition import TransitionOptions
    from addon.core.errors import InputError
    from addon.ui.props import options_from
    _, _, run = rig_with_two_actions(bpy)
    s = bpy.context.scene.motion_toolkit.transition
    with pytest.raises(InputError, match="choose the clip to transition to"):   # the panel greys its button
        options_from(TransitionOptions, s, panel=True)
    s.to_action = run
    assert options_from(TransitionOptions, s, panel=True) == TransitionOptions(to_action="Run")
    s.use_cut, s.cut_a, s.cut_b, s.method, s.use_blend, s.blend = True, 20, 3, "crossfade", True, 5.0
    assert options_from(TransitionOptions, s, panel=True) == TransitionOptions(
        to_action="Run", cut=(20.0, 3.0), method="crossfade", blend=5.0)


def test_the_panel_shows_the_chosen_cut_and_seam_after_a_run(bpy, addon):
    """The last run's report is kept with the panel's settings (its panel draws it under the button)."""
    ob, walk, run = rig_with_two_actions(bpy)
    settings = bpy.context.scene.motion_toolkit.transition
    assert settings.last_result == ""
    assert bpy.ops.motion.transition(to_action="Run", use_cut=True, cut_a=30, cut_b=5) == {"FINISHED"}
    # The default blend: 0.2 s at 24 fps, 4.8 frames, rounded.
    assert settings.last_result.startswith("Transition Walk to Run as Walk>Run: cut at frame 30 of Walk, frame 5 of "
                                           "Run; blended over 5 frames (inertialize); ")
    assert "join" in settings.last_result
    from addon.ui.panels import draw_last_result

    class Layout:        # records what draw_last_result draws
        def __init__(self):
            self.lines, self.scale_y = [], 1.0

        def column(self, align=False):
            return self

        def label(self, text, icon="NONE"):
            self.lines.append(text)
    layout = Layout()
    draw_last_result(layout, settings.last_result)
    assert layout.lines[:2] == ["Transition Walk to Run as", "Walk>Run:"]     # wrapped to the sidebar's width
    assert max(len(line) for line in layout.lines) <= 34
    assert " ".join(layout.lines).startswith(settings.last_result.partition(": ")[0])
    assert "cut at frame 30 of Walk, frame 5" in layout.lines
    assert "smooth join (at most 96.0 cm a" in layout.lines      # a random rig: the clips' own steps are big
    tab = bpy.context.scene.motion_toolkit            # the tab's one box: this run's, until its action goes
    assert (tab.last_result, tab.last_action) == (settings.last_result, ob.animation_data.action.name)
    from addon.ui.panels import last_result_shown
    assert last_result_shown(bpy.context.scene)
    bpy.data.actions.remove(ob.animation_data.action)
    assert not last_result_shown(bpy.context.scene)


def test_a_long_list_of_bones_is_summarised_in_the_last_result_box():
    from addon.ui.panels import names_summary, summarised
    bones = [f"Bone{i}" for i in range(31)]
    message = f"Froze {', '.join(bones)} in Walk (WORLD, the rest pose) as Walk_frozen"
    assert summarised(message) == "Froze Bone0, Bone1 and 29 more in Walk (WORLD, the rest pose) as Walk_frozen"
    assert summarised("Froze Hips, Spine in Walk (LOCAL, the mean pose)") == \
        "Froze Hips, Spine in Walk (LOCAL, the mean pose)"
    assert names_summary(["LeftArm", "RightArm", "Head"]) == "LeftArm, RightArm, Head"


def test_undo_takes_the_cut_markers_back_with_the_edit(bpy, addon):
    """The run places "Cut" and "Blend end"; undo restores the timeline as it was (the user's own marker),
    and the next run replaces the markers of the one before, never the user's."""
    ob, walk, run = rig_with_two_actions(bpy)
    scene = bpy.context.scene
    scene.timeline_markers.new("Cut", frame=2)                 # the user's
    bpy.ops.ed.undo_push(message="before")

    def marks():
        return sorted((m.name, m.frame) for m in bpy.context.scene.timeline_markers)
    assert bpy.ops.motion.transition(to_action="Run", use_cut=True, cut_a=30, cut_b=5, use_blend=True,
                                     blend=6.0) == {"FINISHED"}
    assert marks() == [("Blend end", 36), ("Cut", 2), ("Cut", 30)]
    bpy.ops.ed.undo_push(message="after")     # as the operator's own step in a window (background pushes none)
    bpy.ops.ed.undo()
    assert marks() == [("Cut", 2)]
    assert bpy.context.object.animation_data.action.name == "Walk"
    assert bpy.ops.motion.transition(to_action="Run", use_cut=True, cut_a=20, cut_b=5, use_blend=True,
                                     blend=6.0) == {"FINISHED"}
    assert bpy.ops.motion.transition(to_action="Run", use_cut=True, cut_a=25, cut_b=5, use_blend=True,
                                     blend=6.0) == {"FINISHED"}
    assert marks() == [("Blend end", 31), ("Cut", 2), ("Cut", 25)]
