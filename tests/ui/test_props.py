"""Operator properties and sidebar settings made from the options declarations."""
import pytest


def rna_props(rna):
    return {p.identifier: p for p in rna.properties if p.identifier != "rna_type"}


def test_every_property_has_a_label_and_description(bpy, addon):
    from addon.blender.edits import EDITS
    from addon.ui.props import in_owner, prop_names
    from addon.core.options import fields
    settings = bpy.context.scene.motion_toolkit
    for edit in EDITS:
        op_props = rna_props(getattr(bpy.ops.motion, edit.operator).get_rna_type())
        panel_props = rna_props(getattr(settings, edit.name).bl_rna)
        for f in fields(edit.options):
            for owner_props, panel in ((op_props, False), (panel_props, True)):
                if not in_owner(f, panel):
                    continue
                for name in prop_names(f):
                    p = owner_props[name]
                    assert p.name and p.description, (edit.name, name)


def test_settings_are_not_animatable(bpy, addon):
    from addon.blender.edits import EDITS
    settings = bpy.context.scene.motion_toolkit
    assert not bpy.types.Scene.bl_rna.properties["motion_toolkit"].is_animatable
    for edit in EDITS:
        for name, p in rna_props(getattr(settings, edit.name).bl_rna).items():
            assert not p.is_animatable, (edit.name, name)


def test_panel_settings_and_operator_give_the_same_options(bpy, addon):
    """The button copies the sidebar settings into the operator: both describe one edit."""
    from addon.blender.edits import edit_named
    from addon.ui.props import copy_settings, options_from
    s = bpy.context.scene.motion_toolkit.freeze
    s.value, s.rotation_order, s.rotation_euler, s.space = "custom", "ZYX", (0.1, 0.2, 0.3), "WORLD"
    s.use_frame_range, s.frame_range_start, s.frame_range_end, s.blend = True, 5, 20, 3.0

    class Op:   # stands in for the button's operator properties
        pass
    op = Op()
    for name in ("bones", "action", "value", "frame", "rotation_order", "rotation_euler", "rotation_quaternion",
                 "space", "use_frame_range", "frame_range_start", "frame_range_end", "blend", "offset", "children"):
        setattr(op, name, None)
    op.bones = ""
    copy_settings(s, op, edit_named("freeze").options)
    from_panel = options_from(edit_named("freeze").options, s, panel=True)
    from_op = options_from(edit_named("freeze").options, op)
    assert from_op == from_panel
    assert from_op.frame_range == (5.0, 20.0) and from_op.value == "custom" and from_op.space == "WORLD"


def test_resample_panel_settings_default_to_the_declaration(bpy, addon):
    from addon.core.edits.resample import ResampleOptions
    from addon.ui.props import options_from
    assert options_from(ResampleOptions, bpy.context.scene.motion_toolkit.resample, panel=True) == ResampleOptions()


@pytest.mark.parametrize("edit", ["resample", "freeze", "splice"])
def test_redo_panel_draws_only_what_applies(bpy, addon, edit):
    from addon.blender.edits import edit_named
    from addon.core.options import applies, fields
    options = edit_named(edit).options()
    shown = [f.name for f in fields(type(options)) if applies(options, f)]
    hidden = [f.name for f in fields(type(options)) if not applies(options, f)]
    expected_hidden = {"resample": ["duration", "factor"], "freeze": ["rotation_wxyz"],
                       "splice": []}[edit]
    assert hidden == expected_hidden and shown
