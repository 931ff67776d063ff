"""A .blend saved with the settings of commit 3f4015f opens with them: the sidebar's settings, the
sources picked per armature and the operators' properties keep their RNA identifiers.

The identifiers are written out by hand (as 3f4015f registered them), and a file is made the way
one saved then stores them: ID properties under those names, set without the RNA definitions,
then saved, reopened and read through RNA.
"""
import numpy as np

from tests.builders import animate_randomly, edit_armature, humanoid_bones

SETTINGS = {
    "resample": ["action", "duration", "factor", "fps", "last_result", "lowpass", "method", "name", "set_scene",
                 "target"],
    "freeze": ["action", "blend", "children", "frame", "frame_range_end", "frame_range_start", "last_result",
               "mirror", "name", "offset", "rotation_euler", "rotation_order", "rotation_quaternion", "space",
               "use_frame_range", "value"],
    "splice": ["last_result", "lower_action", "name", "offset", "root_bone", "space", "timing", "upper_action",
               "weight"],
    "transition": ["align", "blend", "cut_a", "cut_b", "from_action", "last_result", "method", "name", "set_scene",
                   "to_action", "use_blend", "use_cut", "use_window_a", "use_window_b", "window_a_end",
                   "window_a_start", "window_b_end", "window_b_start"],
}
OPERATORS = {
    "resample": ["action", "duration", "factor", "fps", "from_panel", "lowpass", "method", "set_scene", "target"],
    "freeze_joints": ["action", "blend", "bones", "children", "frame", "frame_range_end", "frame_range_start",
                      "from_panel", "mirror", "offset", "rotation_euler", "rotation_order", "rotation_quaternion",
                      "space", "use_frame_range", "value"],
    "splice_upper_body": ["from_panel", "lower_action", "offset", "root_bone", "space", "timing", "upper_action",
                          "weight"],
    "transition": ["align", "blend", "cut_a", "cut_b", "from_action", "from_panel", "method", "set_scene",
                   "to_action", "use_blend", "use_cut", "use_window_a", "use_window_b", "window_a_end",
                   "window_a_start", "window_b_end", "window_b_start"],
}
SOURCES = ["freeze_action", "name", "resample_action", "splice_lower_action", "splice_upper_action",
           "transition_from_action", "transition_to_action"]


def stored(id_data):
    """Where a file keeps an ID's registered properties: its system properties (Blender 5.0 on), else its
    ID properties."""
    getter = getattr(id_data, "bl_system_properties_get", None)
    return getter(do_create=True) if getter is not None else id_data


def identifiers(rna):
    return sorted(p.identifier for p in rna.properties if p.identifier != "rna_type")


def test_the_rna_identifiers_are_those_of_3f4015f(bpy, addon):
    """Every identifier 3f4015f registered is still there (options added since add their own)."""
    settings = bpy.context.scene.motion_toolkit
    for name, expected in SETTINGS.items():
        assert set(expected) <= set(identifiers(getattr(settings, name).bl_rna)), name
    for name, expected in OPERATORS.items():
        assert set(expected) <= set(identifiers(getattr(bpy.ops.motion, name).get_rna_type())), name
    # Each edit added since has its own source properties besides these.
    assert set(SOURCES) <= set(identifiers(bpy.types.Object.bl_rna.properties["motion_toolkit"].fixed_type))


def test_settings_stored_under_the_old_names_open_with_their_values(bpy, addon, tmp_path):
    ob = edit_armature(bpy, "Hum", humanoid_bones())
    wave = animate_randomly(bpy, ob, np.random.default_rng(0), frames=np.arange(1, 11), action_name="Wave")
    wave.use_fake_user = True
    scene = bpy.context.scene
    # As a file saved by 3f4015f stores them: ID properties by name (enums as their item's index).
    stored(scene)["motion_toolkit"] = {"resample": {"fps": 48.0, "target": 2, "factor": 1.5, "lowpass": True},
                               "freeze": {"use_frame_range": True, "frame_range_start": 4, "frame_range_end": 9,
                                          "space": 1, "rotation_order": 3},
                               "splice": {"root_bone": "Spine", "weight": 0.25, "timing": 2},
                               "transition": {"use_cut": True, "cut_a": 7, "cut_b": 3, "method": 1}}
    stored(ob)["motion_toolkit"] = {"splice_upper_action": wave}
    path = str(tmp_path / "old_settings.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False)
    s = bpy.context.scene.motion_toolkit
    assert (s.resample.fps, s.resample.target, s.resample.factor, s.resample.lowpass) == (48.0, "FACTOR", 1.5, True)
    assert (s.freeze.use_frame_range, s.freeze.frame_range_start, s.freeze.frame_range_end) == (True, 4, 9)
    assert (s.freeze.space, s.freeze.rotation_order) == ("WORLD", "YZX")
    assert (s.splice.root_bone, s.splice.weight, s.splice.timing) == ("Spine", 0.25, "fit")
    assert (s.transition.use_cut, s.transition.cut_a, s.transition.cut_b, s.transition.method) == \
        (True, 7, 3, "crossfade")
    assert bpy.data.objects["Hum"].motion_toolkit.splice_upper_action.name == "Wave"
