"""3D Viewport > Sidebar > Motion: one panel per edit, drawn from its options declaration,
with its settings in ``scene.motion_toolkit.<edit>`` and a button that runs its operator."""
from __future__ import annotations

import bpy

from ..blender.edits import EDITS, Edit
from ..core.errors import InputError
from ..core.options import Field, Options, fields
from . import props
from .operators import OPERATORS, draw_fields


class MotionPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Motion"
    edit: Edit
    operator: str

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        ob = context.object
        return ob is not None and ob.type == "ARMATURE" and context.mode in ("OBJECT", "POSE")

    def draw(self, context: bpy.types.Context) -> None:
        settings = getattr(context.scene.motion_toolkit, self.edit.name)
        layout = self.layout
        layout.use_property_split = True
        try:
            current, problem = props.options_from(self.edit.options, settings, panel=True), None
        except InputError as exc:
            current, problem = None, str(exc)
        source = _source_field(self.edit.options)
        if source is not None:
            layout.prop(settings, source.name)
            if getattr(settings, source.name) is None:
                ad = context.object.animation_data
                layout.label(text=f"Using {ad.action.name}" if ad and ad.action else "No action assigned",
                             icon="ACTION")
        draw_fields(layout, settings, self.edit.options, current, panel=True,
                    skip=(source.name,) if source is not None else ())
        row = layout.row()
        row.enabled = problem is None
        op = row.operator(self.operator, text=self.edit.button or self.edit.label, icon=self.edit.icon)
        props.copy_settings(settings, op, self.edit.options)


def _source_field(options_type: type[Options]) -> Field | None:
    """The field named ``action`` (the edit's source), drawn first with what it defaults to."""
    return next((f for f in fields(options_type) if f.name == "action" and f.spec.in_panel), None)


def make_panel(edit: Edit, operator: type[bpy.types.Operator]) -> type[bpy.types.Panel]:
    """The sidebar panel class of ``edit``, whose button runs ``operator``."""
    return type(f"VIEW3D_PT_motion_{edit.name}", (MotionPanel, bpy.types.Panel), {
        "bl_idname": f"VIEW3D_PT_motion_{edit.name}",
        "bl_label": edit.label.replace(" Motion", ""),
        "edit": edit,
        "operator": operator.bl_idname,
    })


PANELS = tuple(make_panel(e, op) for e, op in zip(EDITS, OPERATORS))
register, unregister = bpy.utils.register_classes_factory(PANELS)
