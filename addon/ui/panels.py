"""3D Viewport > Sidebar > Motion: one panel per edit, drawn from its options declaration,
with its settings in ``scene.motion_toolkit.<edit>``, its source actions on the armature
(``object.motion_toolkit``, see ``ui.sources``) and a button that runs its operator.

The panels stay visible whatever is selected, greyed with the reason (as Copy Global
Transform's are); a button that cannot run yet is greyed with the reason under it and in
its tooltip. Reasons and hints are wrapped to the sidebar's width. Rarer options are in a
collapsed "Options" sub-panel. What the last run did is in one "Last Result" box under the
panels, hidden once the action it made is gone; a long list of bone names is summarised there.
"""
from __future__ import annotations

import re
import textwrap
from collections.abc import Collection, Sequence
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
            draw_wrapped(body, unusable, "INFO", context)
            body.enabled = False
        main, _ = split_fields(self.edit)
        self.draw_sources(body, main, view, ob)
        draw_fields(body, settings, [f for f in main if not f.kind.holds_action], current, panel=True,
                    hints=field_hints(self.edit, current, ob if unusable is None else None))
        if unusable is None and current is not None:
            draw_hints(body, self.edit, current, ob, context)
        if why is not None and unusable is None:
            draw_wrapped(body, why, "ERROR", context)
        row = body.row()
        row.enabled = why is None
        # INVOKE (the default): the operator sees from_panel, runs with these settings (no dialog) in steps
        op = row.operator(self.operator, text=self.edit.button or self.edit.label, icon=self.edit.icon)
        props.copy_settings(settings, op, self.edit.options, view)
        op.from_panel = True

    def draw_sources(self, body: bpy.types.UILayout, main: Collection[Field], view: Any,
                     ob: bpy.types.Object) -> None:
        """The action pickers (remembered per armature); under the first, what an empty one means."""
        first = True
        for f in main:
            if not f.kind.holds_action or not f.spec.in_panel:
                continue
            if view.sources is not None:
                row = body.row(align=True)
                prop = sources.source_prop(self.edit, f)
                row.prop(view.sources, prop, text=f.spec.label)
                # A clip of another file (the command line's FILE:ACTION), brought in and set in this picker.
                op = row.operator("anim.motion_append_action", text="", icon="FILEBROWSER", emboss=False)
                op.object, op.settings, op.field = ob.name, view.sources.path_from_id(), prop
                if first and view.get(f) is None:
                    ad = ob.animation_data
                    row = body.row()
                    row.alignment = "RIGHT"
                    row.label(text=f"Using {ad.action.name}" if ad and ad.action else "No action assigned",
                              icon="ACTION")
            first = False


def draw_hints(layout: bpy.types.UILayout, edit: Edit, current: Options, ob: bpy.types.Object,
               context: bpy.types.Context | None = None) -> None:
    """Under the settings: the selected bones an empty bones field means, and the edit's own hints
    that belong to no field (wrapped to the sidebar's width)."""
    lines = [h for h in edit.hints(ob, current) if h.field is None]
    if any(not getattr(current, f.name) for f in selection_fields(edit)):
        bones = selected_bones(ob)
        if bones:
            lines.insert(0, Hint("Bones: " + names_summary(bones), None, "BONE_DATA"))
    for hint in lines:
        draw_wrapped(layout, sources.capitalised(hint.text), hint.icon, context)


def names_summary(names: Sequence[str], shown: int = 3) -> str:
    """'Hips, Spine, Chest' or 'Hips, Spine and 29 more' (31 bone names do not fit a sidebar)."""
    if len(names) <= shown:
        return ", ".join(names)
    return f"{', '.join(names[:shown - 1])} and {len(names) - shown + 1} more"


_NAME_LIST = re.compile(r"[^\s,()]+(?:, [^\s,()]+){4,}")


def summarised(text: str) -> str:
    """``text`` with each list of five or more comma-separated names (a freeze's bones) cut to its first
    two and how many more: the report and the JSON keep them all."""
    return _NAME_LIST.sub(lambda m: names_summary(m.group(0).split(", ")), text)


def text_width(context: bpy.types.Context | None) -> int:
    """Characters a label holds in the context's region (the sidebar's width; LAST_RESULT_WIDTH when
    unknown, as in a script)."""
    region = getattr(context, "region", None) if context is not None else None
    width = getattr(region, "width", 0) if region is not None else 0
    if not width:
        return LAST_RESULT_WIDTH
    scale = bpy.context.preferences.system.ui_scale if bpy.context.preferences else 1.0
    return max(16, int(width / (CHAR_PIXELS * scale)) - 4)      # less the icon and the margins


def draw_wrapped(layout: bpy.types.UILayout, text: str, icon: str, context: bpy.types.Context | None = None,
                 width: int | None = None) -> None:
    """``text`` in lines that fit the sidebar (Blender elides a label that does not fit), the icon on the
    first, the others indented under it."""
    col = layout.column(align=True)
    lines = textwrap.wrap(text, width or text_width(context)) or [""]
    for i, line in enumerate(lines):
        col.label(text=line, icon=icon if i == 0 else "BLANK1")


def draw_last_result(layout: bpy.types.UILayout, message: str, width: int | None = None) -> None:
    """A run's report, one clause a line (what was chosen, the headline numbers), wrapped, long lists of
    names summarised."""
    col = layout.column(align=True)
    col.scale_y = 0.8
    head, _, tail = summarised(message).partition(": ")
    clauses = [head + (":" if tail else "")] + [part.strip() for part in tail.split(";") if part.strip()]
    # Wrapped to the sidebar's width: Blender elides a label that does not fit.
    lines = [line for clause in clauses for line in textwrap.wrap(clause, width or LAST_RESULT_WIDTH)]
    for i, line in enumerate(lines):
        col.label(text=line, icon="INFO" if i == 0 else "BLANK1")


LAST_RESULT_WIDTH = 34     # characters a line in a sidebar of the default width
CHAR_PIXELS = 7.5          # pixels a character of the UI font takes at scale 1, rounded up (capitals, ">")


def last_result_shown(scene: bpy.types.Scene) -> bool:
    """Whether the tab's last-result box has something to show: a report whose action still exists (or
    a run that made none, as a cancel)."""
    mt = getattr(scene, "motion_toolkit", None)
    if mt is None or not mt.last_result:
        return False
    return not mt.last_action or bpy.data.actions.get(mt.last_action) is not None


class VIEW3D_PT_motion_last_result(MotionPanelBase, bpy.types.Panel):
    """The tab's one last-result box: what the last edit did, until its action is gone."""
    bl_idname = "VIEW3D_PT_motion_last_result"
    bl_label = "Last Result"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return context.scene is not None and last_result_shown(context.scene)

    def draw(self, context: bpy.types.Context) -> None:
        draw_last_result(self.layout, context.scene.motion_toolkit.last_result, text_width(context))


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
# The last-result box under the edits' panels (above, it would move the button just clicked).
register, unregister = bpy.utils.register_classes_factory(PANELS + OPTIONS_PANELS + (VIEW3D_PT_motion_last_result,
                                                                                     VIEW3D_PT_motion_results))
