"""The file button beside the sidebar's action pickers (issue 22 item 7): an action of another file
(.blend, .bvh) brought in with the armature it plays on and set in that picker; bad files refused with
one message and nothing brought in."""
import pytest

from tests.ui.test_results import open_sample


def other_file(bpy, tmp_path):
    """The sample saved again with its Wave renamed Greeting and its armature Greeter (another file's clip)."""
    open_sample(bpy)
    bpy.data.actions["Wave"].name = "Greeting"
    bpy.data.objects["Humanoid"].name = "Greeter"
    path = tmp_path / "greeting.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


def test_an_action_of_another_blend_is_brought_in_and_picked(bpy, addon, tmp_path):
    path = other_file(bpy, tmp_path)
    open_sample(bpy)
    scenes, objects = len(bpy.data.scenes), set(bpy.data.objects)
    assert bpy.ops.anim.motion_append_action(filepath=str(path), action_name="Greeting",
                                             settings="motion_toolkit.transition", field="to_action") == {"FINISHED"}
    picked = bpy.context.scene.motion_toolkit.transition.to_action
    assert picked is not None and picked.name == "Greeting" and picked.use_fake_user
    new = set(bpy.data.objects) - objects
    assert [o.type for o in new] == ["ARMATURE"] and next(iter(new)).name.startswith("Greeter")
    assert next(iter(new)).name in bpy.context.scene.objects and len(bpy.data.scenes) == scenes
    # The picked clip runs: a transition from the Walk to the other file's Greeting.
    assert bpy.ops.motion.transition(from_action="Walk", to_action="Greeting") == {"FINISHED"}
    assert bpy.data.objects["Humanoid"].animation_data.action.name == "Walk>Greeting"


def test_the_sidebar_picker_of_the_armature_is_set(bpy, addon, tmp_path):
    """The panel's pickers are remembered per armature (object.motion_toolkit.<edit>_<field>): the button
    beside one sets that one."""
    path = other_file(bpy, tmp_path)
    ob = open_sample(bpy)
    assert bpy.ops.anim.motion_append_action(filepath=str(path), action_name="Greeting", object=ob.name,
                                             settings="motion_toolkit", field="blend_with_action") == {"FINISHED"}
    assert ob.motion_toolkit.blend_with_action.name == "Greeting"


def test_a_bvh_is_imported_and_picked(bpy, addon, mocap_dir):
    open_sample(bpy)
    assert bpy.ops.anim.motion_append_action(filepath=str(mocap_dir / "02_01.bvh"), settings="motion_toolkit.blend",
                                             field="with_action") == {"FINISHED"}
    picked = bpy.context.scene.motion_toolkit.blend.with_action
    assert picked is not None and picked.name == "02_01"
    assert "02_01" in bpy.data.objects and bpy.data.objects["02_01"].animation_data.action == picked


@pytest.mark.parametrize("name, action, message", [
    ("missing.blend", "", "File not found"),
    ("greeting.blend", "Nope", "greeting.blend has no action named 'Nope'"),
    ("garbage.bvh", "", "not a BVH file"),
])
def test_bad_files_are_refused_and_nothing_is_brought_in(bpy, addon, tmp_path, capfd, name, action, message):
    other_file(bpy, tmp_path)
    (tmp_path / "garbage.bvh").write_text("not a bvh\n")
    open_sample(bpy)
    before = (set(bpy.data.actions), set(bpy.data.objects), set(bpy.data.scenes))
    capfd.readouterr()
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.anim.motion_append_action(filepath=str(tmp_path / name), action_name=action,
                                          settings="motion_toolkit.transition", field="to_action")
    assert (set(bpy.data.actions), set(bpy.data.objects), set(bpy.data.scenes)) == before
    assert bpy.context.scene.motion_toolkit.transition.to_action is None
