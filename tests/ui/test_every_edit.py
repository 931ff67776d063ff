"""The generic checks, run for every edit of the registry (``addon.core.edits.EDIT_NAMES``): a new
edit is covered by them without being named here.

* Its operator (``bpy.ops.motion.<operator>``), sidebar panel, settings group and menu entry exist.
* Bad numbers through ``bpy.ops``: each float field given NaN is refused in one capitalised line
  naming the field, and nothing changes (as ``test_operator_bad_input`` checks by hand).
* The redo panel and the dialog from the menu / F3 (``MotionOperator.draw``) draw, as an operator's
  properties, exactly the fields that apply: the main ones, then the rarer ones in a section.
* The dialog is prefilled: from the sidebar's settings, the clip, and the selected bones for a
  field filled from the selection.
"""
import math

import pytest

from addon.core.edits import specs
from tests.ui.test_operator_bad_input import make_scene, outcome, state

EDIT_NAMES = [s.name for s in specs()]


def _float_fields():
    """(edit name, field) for every float field of every edit's operator (NaN is refused by validate)."""
    from addon.core.options import fields
    return [(s.name, f.name) for s in specs() for f in fields(s.options)
            if f.spec.kind in ("float", "frames") and f.spec.in_operator]


class Recorder:
    """A UILayout that records the properties drawn (headless Blender has no layout to draw in)."""

    def __init__(self, drawn, section=None):
        self.drawn, self.section = drawn, section
        self.use_property_split = self.use_property_decorate = self.enabled = False
        self.alignment, self.scale_y = "EXPAND", 1.0

    def prop(self, owner, name, **_kw):
        self.drawn.append((self.section, name))

    def prop_search(self, owner, name, *_a, **_kw):
        self.drawn.append((self.section, name))

    def column(self, **_kw):
        return self

    def row(self, **_kw):
        return self

    def label(self, **_kw):
        pass

    def panel(self, idname, **_kw):
        return Recorder(self.drawn, None), Recorder(self.drawn, idname)


@pytest.mark.parametrize("name", EDIT_NAMES)
def test_each_edit_has_its_operator_panel_settings_and_menu_entry(bpy, addon, name):
    from addon.blender.edits import edit_named
    from addon.ui import operators, panels
    edit = edit_named(name)
    assert hasattr(bpy.ops.motion, edit.operator)
    assert getattr(bpy.ops.motion, edit.operator).get_rna_type().name == edit.label
    assert hasattr(bpy.types, f"VIEW3D_PT_motion_{name}")
    assert hasattr(bpy.context.scene.motion_toolkit, name)
    assert [op.edit for op in operators.OPERATORS].count(edit) == 1       # the menu lists OPERATORS
    assert [p.edit for p in panels.PANELS].count(edit) == 1
    rare = [f for f in operators.split_fields(edit)[1] if f.spec.in_panel]
    assert hasattr(bpy.types, f"VIEW3D_PT_motion_{name}_options") == bool(rare)


@pytest.mark.parametrize("name, field", _float_fields(), ids=[f"{e}-{f}" for e, f in _float_fields()])
def test_a_nan_number_is_refused_in_one_line_and_changes_nothing(bpy, addon, name, field):
    from addon.blender.edits import edit_named
    from addon.core.options import field as field_of
    from addon.ui.props import prop_names
    edit = edit_named(name)
    f = field_of(edit.options, field)
    names = prop_names(f)
    given = {names[-1]: math.nan}
    if len(names) == 2:                 # an optional number: its switch on
        given[names[0]] = True
    ob, _ = make_scene(bpy)
    before = state(bpy, ob)
    returned, text = outcome(bpy, edit.operator, given)
    assert returned is None and text == f"Error: {f.spec.label} must be a finite number, got nan\n", text
    assert state(bpy, ob) == before


@pytest.mark.parametrize("name", EDIT_NAMES)
def test_the_redo_panel_and_dialog_draw_the_fields_that_apply(bpy, addon, name):
    from addon.blender.edits import edit_named
    from addon.core.options import applies
    from addon.ui.operators import MotionOperator, shown_in_ui, split_fields
    from addon.ui.props import prop_names
    from tests.ui.test_sidebar_and_dialogs import StandIn
    make_scene(bpy)
    edit = edit_named(name)
    op = StandIn(bpy, edit)
    drawn = []
    op.layout = Recorder(drawn)
    MotionOperator.draw(op, bpy.context)
    options = edit.options()
    main, rare = split_fields(edit)
    expected = [(None, n) for f in main if f.spec.in_operator and shown_in_ui(options, f) for n in _drawn_names(f)]
    expected += [(f"MOTION_{name}_options", n) for f in rare if f.spec.in_operator and shown_in_ui(options, f)
                 for n in _drawn_names(f)]
    assert drawn == expected and drawn
    assert all(hasattr(op, n) for _, n in drawn)                           # every one is a property
    assert {n for _, n in drawn} >= {prop_names(f)[0] for f in main if applies(options, f) and f.spec.in_operator}


def _drawn_names(f):
    """The properties the UI draws for a field with its default value (a switch that is off hides its values)."""
    from addon.ui.props import prop_names
    names = prop_names(f)
    if f.spec.kind == "rotation":
        return [names[0], names[1]]                 # the order, then the Euler angles (not a quaternion)
    return names[:1] if len(names) > 1 else names


@pytest.mark.parametrize("name", EDIT_NAMES)
def test_the_dialog_is_prefilled_from_the_sidebar_the_clip_and_the_selection(bpy, addon, name):
    from addon.blender import compat
    from addon.blender.edits import edit_named
    from addon.core.options import fields
    from addon.ui.operators import MotionOperator
    from addon.ui.props import prop_names
    from tests.ui.test_sidebar_and_dialogs import StandIn
    ob, walk = make_scene(bpy)
    edit = edit_named(name)
    compat.select_pose_bone(ob.pose.bones["LeftArm"])
    settings = getattr(bpy.context.scene.motion_toolkit, name)
    shared = [f for f in fields(edit.options) if f.spec.in_panel and f.spec.in_operator and f.spec.kind == "bool"]
    for f in shared:
        setattr(settings, f.name, not f.default)
    op = StandIn(bpy, edit)
    MotionOperator.prefill(op, bpy.context)
    for f in shared:
        assert getattr(op, f.name) == (not f.default), f.name                  # from the sidebar
    for f in fields(edit.options):
        if f.spec.from_selection:
            assert getattr(op, f.name) == "LeftArm"                            # from the selection
        if f.spec.kind == "frame_range" and f.spec.in_operator:
            start, end = prop_names(f)[1:]
            assert (getattr(op, start), getattr(op, end)) == tuple(int(v) for v in walk.frame_range)   # the clip
