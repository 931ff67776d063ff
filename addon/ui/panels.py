"""3D Viewport > Sidebar > Motion: one panel per edit, drawn from its options declaration,
with its settings in ``scene.motion_toolkit.<edit>``, its source actions on the armature
(``object.motion_toolkit``, see ``ui.sources``) and a button that runs its operator.

The panels stay visible whatever is selected, greyed with the reason (as Copy Global
Transform's are); a button that cannot run yet is greyed with the reason under it and in
its tooltip. Rarer options are in a collapsed "Options" sub-panel.
"""
from __future__ import annotations

import textwrap
from collections.abc import Collection
from typing import TYPE_CHECKING, Any

import bpy

from ..blender import write
from ..blender.bones import selected_bones
from ..blender.edits import EDITS, Edit, Hint
from ..core.errors import InputError
from ..core.options import Field, Options
from . import props, sources
from .operators import (MOTION_OT_clean_up_results, OPERATORS, context_problem, draw_fields, field_hints,
                        selection_fields, shown_in_ui, split_fields)


# As for the operators' mixin (ui.operators): the Panel's attributes, to the type checker.
_Panel: Any = bpy.types.Panel if TYPE_CHECKING else object


class MotionPanelBase(_Panel):
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Motion"


def panel_state(edit: Edit, context: bpy.types.Context) -> tuple[Any, Any, Options | None, str | None]:
    """(settings, sources view, options or None, why the button is greyed or None)."""
    settings = getattr(context.scene.motion_toolkit, edit.name)
    ob = context.object
    view = sources.SourceView(edit, sources.sources_of(ob))
    why = context_problem(context)
    try:
        current = props.options_from(edit.options, settings, panel=True, sources=view, validate=False)
    except InputError as exc:
        return settings, view, None, why or sources.capitalised(str(exc))
    if why is None:
        try:
            current.validate()
            why = sources.problem(edit, current, ob, context.scene)
        except InputError as exc:
            why = sources.capitalised(str(exc))
    return settings, view, current, why


class MotionPanel(MotionPanelBase):
    edit: Edit
    operator: str

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        settings, view, current, why = panel_state(self.edit, context)
        unusable = context_problem(context)
        ob = context.object
        body = layout.column()
        if unusable is not None:
            body.label(text=unusable, icon="INFO")
            body.enabled = False
        main, _ = split_fields(self.edit)
        self.draw_sources(body, main, view, ob)
        draw_fields(body, settings, [f for f in main if not f.kind.holds_action], current, panel=True,
                    hints=field_hints(self.edit, current, ob if unusable is None else None))
        if unusable is None and current is not None:
            draw_hints(body, self.edit, current, ob)
        if why is not None and unusable is None:
            body.label(text=why, icon="ERROR")
        row = body.row()
        row.enabled = why is None
        # INVOKE (the default): the operator sees from_panel, runs with these settings (no dialog) in steps
        op = row.operator(self.operator, text=self.edit.button or self.edit.label, icon=self.edit.icon)
        props.copy_settings(settings, op, self.edit.options, view)
        op.from_panel = True
        if settings.last_result:
            draw_last_result(body, settings.last_result)

    def draw_sources(self, body: bpy.types.UILayout, main: Collection[Field], view: Any,
                     ob: bpy.types.Object) -> None:
        """The action pickers (remembered per armature); under the first, what an empty one means."""
        first = True
        for f in main:
            if not f.kind.holds_action or not f.spec.in_panel:
                continue
            if view.sources is not None:
                body.prop(view.sources, sources.source_prop(self.edit, f), text=f.spec.label)
                if first and view.get(f) is None:
                    ad = ob.animation_data
                    row = body.row()
                    row.alignment = "RIGHT"
                    row.label(text=f"Using {ad.action.name}" if ad and ad.action else "No action assigned",
                              icon="ACTION")
            first = False


def draw_hints(layout: bpy.types.UILayout, edit: Edit, current: Options, ob: bpy.types.Object) -> None:
    """Under the settings: the selected bones an empty bones field means, and the edit's own hints
    that belong to no field."""
    lines = [h for h in edit.hints(ob, current) if h.field is None]
    if any(not getattr(current, f.name) for f in selection_fields(edit)):
        bones = selected_bones(ob)
        if bones:
            text = ("Bones: " + ", ".join(bones)) if len(bones) <= 3 else f"Bones: {len(bones)} selected"
            lines.insert(0, Hint(text, None, "BONE_DATA"))
    for hint in lines:
        row = layout.row()
        row.alignment = "RIGHT"
        row.label(text=sources.capitalised(hint.text), icon=hint.icon)


def draw_last_result(layout: bpy.types.UILayout, message: str) -> None:
    """The last run's report under the button, one clause a line (what was chosen, the headline numbers)."""
    col = layout.column(align=True)
    col.scale_y = 0.8
    head, _, tail = message.partition(": ")
    clauses = [head + (":" if tail else "")] + [part.strip() for part in tail.split(";") if part.strip()]
    # Wrapped to the sidebar's usual width: Blender elides a label that does not fit.
    lines = [line for clause in clauses for line in textwrap.wrap(clause, LAST_RESULT_WIDTH)]
    for i, line in enumerate(lines):
        col.label(text=line, icon="INFO" if i == 0 else "BLANK1")


LAST_RESULT_WIDTH = 34     # characters a line in a sidebar of the default width


class MotionOptionsPanel(MotionPanelBase):
    """An edit's rarer options, collapsed."""
    bl_label = "Options"
    bl_options = {"DEFAULT_CLOSED"}
    edit: Edit

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        settings, _, current, _ = panel_state(self.edit, context)
        layout.enabled = context_problem(context) is None
        _, rare = split_fields(self.edit)
        shown = [f for f in rare if props.in_owner(f, True) and shown_in_ui(current, f)]
        draw_fields(layout, settings, shown, current, panel=True)
        if not shown:
            layout.label(text="No further options apply")


class VIEW3D_PT_motion_results(MotionPanelBase, bpy.types.Panel):
    bl_idname = "VIEW3D_PT_motion_results"
    bl_label = "Results"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        unused = write.unused_results()
        made = sum(1 for a in bpy.data.actions if write.is_result(a))
        layout.label(text=f"{made} made by the add-on, {len(unused)} unused", icon="ACTION")
        row = layout.row()
        row.enabled = bool(unused)
        row.operator(MOTION_OT_clean_up_results.bl_idname, icon="TRASH")


def make_panel(edit: Edit, operator: type[bpy.types.Operator]) -> type[bpy.types.Panel]:
    """The sidebar panel class of ``edit``, whose button runs ``operator``."""
    return type(f"VIEW3D_PT_motion_{edit.name}", (MotionPanel, bpy.types.Panel), {
        "bl_idname": f"VIEW3D_PT_motion_{edit.name}",
        "bl_label": edit.label.replace(" Motion", ""),
        "edit": edit,
        "operator": operator.bl_idname,
    })


def make_options_panel(edit: Edit) -> type[bpy.types.Panel]:
    return type(f"VIEW3D_PT_motion_{edit.name}_options", (MotionOptionsPanel, bpy.types.Panel), {
        "bl_idname": f"VIEW3D_PT_motion_{edit.name}_options",
        "bl_parent_id": f"VIEW3D_PT_motion_{edit.name}",
        "edit": edit,
    })


PANELS = tuple(make_panel(e, op) for e, op in zip(EDITS, OPERATORS))
OPTIONS_PANELS = tuple(make_options_panel(e) for e in EDITS if split_fields(e)[1])
register, unregister = bpy.utils.register_classes_factory(PANELS + OPTIONS_PANELS + (VIEW3D_PT_motion_results,))
