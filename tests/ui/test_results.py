"""Results through the operators: every result the user has not deleted survives saving, and
Clean Up Results deletes only results nobody uses and the user did not protect, as listed."""
import json

import numpy as np
import pytest

from tests.conftest import REPO

WALK_WAVE = REPO / "sample_blends" / "humanoid_walk_wave.blend"


def open_sample(bpy):
    if not WALK_WAVE.is_file():
        pytest.skip(f"{WALK_WAVE.name} missing (run scripts/make_samples.py)")
    bpy.ops.wm.open_mainfile(filepath=str(WALK_WAVE), load_ui=False)
    ob = bpy.data.objects["Humanoid"]
    bpy.context.view_layer.objects.active = ob
    ob.select_set(True)
    return ob


def keys(action):
    from addon.blender import compat
    out = {}
    for fc in compat.all_fcurves(action):
        co = np.empty(2 * len(fc.keyframe_points), np.float32)
        fc.keyframe_points.foreach_get("co", co)
        out[(fc.data_path, fc.array_index)] = co
    return out


def test_splice_then_transition_then_save_and_reopen_keeps_every_result(bpy, addon, tmp_path, capfd):
    ob = open_sample(bpy)
    assert bpy.ops.motion.splice_upper_body(upper_action="Wave") == {"FINISHED"}
    spliced = ob.animation_data.action
    assert spliced.name == "Walk+Wave"
    capfd.readouterr()
    assert bpy.ops.motion.transition(from_action="Walk", to_action="Wave") == {"FINISHED"}
    said = capfd.readouterr()
    # The report line says where the replaced result went.
    assert "; Walk+Wave kept in the NLA track '[Action Stash]' of Humanoid" in said.out + said.err
    assert ob.animation_data.action.name == "Walk>Wave"
    before = {a.name: keys(a) for a in bpy.data.actions}
    path = tmp_path / "edited.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))            # what Ctrl+S does
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    after = {a.name: keys(a) for a in bpy.data.actions}
    assert sorted(after) == ["Walk", "Walk+Wave", "Walk>Wave", "Wave"]
    for name, curves in before.items():
        assert sorted(after[name]) == sorted(curves), name
        for path_index, co in curves.items():
            np.testing.assert_array_equal(after[name][path_index], co, err_msg=f"{name} {path_index}")
    assert bpy.data.objects["Humanoid"].animation_data.action.name == "Walk>Wave"


def chain(bpy):
    """Splice, Speed x2, freeze, transition on the sample: four results, the last one assigned."""
    ob = open_sample(bpy)
    made = []
    for run in (lambda: bpy.ops.motion.splice_upper_body(upper_action="Wave"),
                lambda: bpy.ops.motion.resample(target="FACTOR", factor=2.0),
                lambda: bpy.ops.motion.freeze_joints(bones="LeftArm", value="rest"),
                lambda: bpy.ops.motion.transition(from_action="Walk", to_action="Wave")):
        assert run() == {"FINISHED"}
        made.append(ob.animation_data.action)
    return ob, made


class Layout:
    """Records the labels an operator's ``draw`` puts in its dialog (headless: no window to draw in)."""

    def __init__(self, lines):
        self.lines = lines

    def column(self, **_kw):
        return self

    def label(self, text="", **_kw):
        self.lines.append(text)


def dialog_lines(bpy, many=None):
    """The lines of Clean Up Results' confirmation, as its invoke lists and its draw shows them."""
    from addon.blender import write
    from addon.ui.operators import MOTION_OT_clean_up_results as Op

    class StandIn:
        LISTED_MAX = Op.LISTED_MAX
        listed = json.dumps(many if many is not None else [a.name for a in write.unused_results()])
        layout = Layout([])
    Op.draw(StandIn, bpy.context)
    return StandIn.layout.lines


def test_the_confirmation_lists_at_most_twenty_names_and_counts_the_rest(bpy, addon):
    lines = dialog_lines(bpy, [f"Walk_{k}" for k in range(23)])
    assert lines[:20] == [f"Walk_{k}" for k in range(20)] and lines[20] == "... and 3 more"
    assert lines[21] == "Kept: results in use, with a fake user, or copied or renamed by you"


def test_clean_up_keeps_results_in_use_with_a_fake_user_or_copied_and_removes_what_it_listed(bpy, addon, capfd):
    from addon.blender import write
    ob, (spliced, faster, frozen, transition) = chain(bpy)
    names = [a.name for a in (spliced, faster, frozen, transition)]
    assert names == ["Walk+Wave", "Walk+Wave_x2", "Walk+Wave_frozen", "Walk>Wave"]
    assert len(ob.animation_data.nla_tracks) == 3          # the three replaced results, stashed
    faster.use_fake_user = True                             # the user protects this one
    copy = spliced.copy()                                   # ... and duplicates this one (0 users)
    copy_name = copy.name
    listed = dialog_lines(bpy)
    assert listed[:2] == ["Walk+Wave", "Walk+Wave_frozen"] and len(listed) == 3      # + what it keeps
    capfd.readouterr()
    assert bpy.ops.anim.motion_clean_up_results("INVOKE_DEFAULT") == {"FINISHED"}   # headless: runs at once
    said = capfd.readouterr()
    assert f"Removed 2 unused results: {', '.join(listed[:2])}" in said.out + said.err
    left = sorted(a.name for a in bpy.data.actions)
    assert left == sorted(["Walk", "Wave", "Walk+Wave_x2", "Walk>Wave", copy_name])   # listed == removed
    # The stash track of the removed results went with them; the protected one keeps its own.
    stashed = [[s.action.name for s in t.strips] for t in ob.animation_data.nla_tracks]
    assert stashed == [["Walk+Wave_x2"]] and bpy.data.actions["Walk+Wave_x2"].use_fake_user
    assert ob.animation_data.action.name == "Walk>Wave"
    assert write.unused_results() == [] and dialog_lines(bpy) == [dialog_lines(bpy)[-1]]   # nothing to list


def test_clean_up_removes_only_what_its_dialog_listed(bpy, addon):
    ob, (spliced, faster, frozen, transition) = chain(bpy)
    # Listed: the first result only. Another unused one is not removed behind the user's back.
    assert bpy.ops.anim.motion_clean_up_results(listed=json.dumps(["Walk+Wave", "Walk>Wave"])) == {"FINISHED"}
    left = {a.name for a in bpy.data.actions}
    assert "Walk+Wave" not in left and {"Walk+Wave_x2", "Walk+Wave_frozen", "Walk>Wave"} <= left
    # From a script, without a list: every unused result at once.
    assert bpy.ops.anim.motion_clean_up_results() == {"FINISHED"}
    assert sorted(a.name for a in bpy.data.actions) == ["Walk", "Walk>Wave", "Wave"]
    assert not len(ob.animation_data.nla_tracks)
