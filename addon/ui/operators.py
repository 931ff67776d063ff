"""One thin operator per edit of the registry: a cheap poll that says why, then the edit, then a report.

Each operator class is made from its ``Edit`` entry (``addon.blender.edits.EDITS``):
its properties from the options declaration (``ui.props``), its redo panel draws
the options that apply, and ``execute`` runs the same code path as the CLI.
"""
from __future__ import annotations

from collections.abc import Collection
from typing import Any

import bpy

from ..blender.edits import EDITS, Edit, EditContext
from ..core.errors import InputError
from ..core.options import Options, applies, fields
from . import props


def armature_poll(cls: type[bpy.types.Operator], context: bpy.types.Context, need_action: bool = True) -> bool:
    """An armature is active, in Object or Pose mode (with an action if ``need_action``); else says why."""
    ob = context.object
    if ob is None or ob.type != "ARMATURE":
        cls.poll_message_set("Select an armature (the active object is not one)")
        return False
    if context.mode not in ("OBJECT", "POSE"):
        cls.poll_message_set("Switch to Object or Pose mode")
        return False
    if need_action and not (ob.animation_data and ob.animation_data.action):
        cls.poll_message_set(f"Armature {ob.name!r} has no action to edit")
        return False
    return True


class MotionOperator:
    """The behaviour every edit operator shares; ``edit`` is set on each generated class."""
    bl_options = {"REGISTER", "UNDO"}
    edit: Edit

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return armature_poll(cls, context, need_action=cls.edit.needs_action)

    def execute(self, context: bpy.types.Context) -> set[str]:
        wm = context.window_manager
        wm.progress_begin(0.0, 1.0)
        try:
            options = props.options_from(self.edit.options, self)
            result = self.edit(context.object, options, EditContext(scene=context.scene,
                                                                    progress=wm.progress_update))
        except InputError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except Exception as exc:  # noqa: BLE001 - an operator must report, not leave a traceback
            self.report({"ERROR"}, f"{self.bl_label} failed: {type(exc).__name__}: {exc}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        for w in result.warnings:
            self.report({"WARNING"}, w)
        self.report({"INFO"}, result.message)
        return {"FINISHED"}

    def draw(self, context: bpy.types.Context) -> None:
        """The Adjust Last Operation panel: the options that apply, in declaration order."""
        layout = self.layout
        layout.use_property_split = True
        try:
            current = props.options_from(self.edit.options, self)
        except InputError:
            current = None
        draw_fields(layout, self, self.edit.options, current, panel=False)


def draw_fields(layout: bpy.types.UILayout, owner: Any, options_type: type[Options], current: Options | None,
                panel: bool, skip: Collection[str] = ()) -> None:
    """Draw ``owner``'s properties for the fields that apply to ``current`` (all when None).

    ``owner``: an operator (``panel=False``) or an edit's sidebar settings.
    """
    for f in fields(options_type):
        if not props.in_owner(f, panel) or f.name in skip or (current is not None and not applies(current, f)):
            continue
        names = props.prop_names(f)
        if f.spec.kind in ("frame_range", "frame_pair") or len(names) == 2:
            use, *values = names
            layout.prop(owner, use)
            if getattr(owner, use):
                col = layout.column(align=True)
                for name in values:
                    col.prop(owner, name)
        elif f.spec.kind == "rotation":
            order, euler, quaternion = props.prop_names(f)
            layout.prop(owner, order)
            layout.prop(owner, quaternion if getattr(owner, order) == "QUATERNION" else euler)
        elif f.spec.kind == "bone" and context_armature() is not None:
            layout.prop_search(owner, f.name, context_armature().data, "bones")
        else:
            layout.prop(owner, f.name)


def context_armature() -> bpy.types.Object | None:
    """The active object if it is an armature."""
    ob = bpy.context.object
    return ob if ob is not None and ob.type == "ARMATURE" else None


def make_operator(edit: Edit) -> type[bpy.types.Operator]:
    """The operator class of ``edit``: ``bpy.ops.motion.<edit.operator>``."""
    return type(f"MOTION_OT_{edit.operator}", (MotionOperator, bpy.types.Operator), {
        "bl_idname": f"motion.{edit.operator}",
        "bl_label": edit.label,
        "bl_description": edit.description,
        "edit": edit,
        "__annotations__": props.properties(edit.options, panel=False),
    })


OPERATORS = tuple(make_operator(e) for e in EDITS)


class MOTION_MT_edit(bpy.types.Menu):
    bl_idname = "MOTION_MT_edit"
    bl_label = "Motion"

    def draw(self, context: bpy.types.Context) -> None:
        for op in OPERATORS:
            self.layout.operator(op.bl_idname, text=op.bl_label.replace(" Motion", "") + "...")


def _menu_entry(self: bpy.types.Menu, context: bpy.types.Context) -> None:
    self.layout.menu(MOTION_MT_edit.bl_idname)


MENUS = ("VIEW3D_MT_pose", "VIEW3D_MT_object_animation")
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(OPERATORS + (MOTION_MT_edit,))


def register() -> None:
    _register_classes()
    for menu in MENUS:
        getattr(bpy.types, menu).append(_menu_entry)


def unregister() -> None:
    for menu in MENUS:
        getattr(bpy.types, menu).remove(_menu_entry)
    _unregister_classes()
