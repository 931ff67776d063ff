"""The sidebar's settings: ``scene.motion_toolkit.<edit>``, one property group per edit,
made from the edit's options declaration (the operators have their own properties)."""
from __future__ import annotations

import bpy
from bpy.props import PointerProperty

from ..blender.edits import EDITS, Edit
from . import props


def make_settings(edit: Edit) -> type[bpy.types.PropertyGroup]:
    """The property group class holding ``edit``'s sidebar settings."""
    return type(f"MOTION_PG_{edit.name}_settings", (bpy.types.PropertyGroup,), {
        "__annotations__": props.properties(edit.options, panel=True)})


EDIT_SETTINGS = tuple(make_settings(e) for e in EDITS)

MotionToolkitSettings = type("MotionToolkitSettings", (bpy.types.PropertyGroup,), {
    "__annotations__": {e.name: PointerProperty(type=cls, name=e.label, options=set())
                        for e, cls in zip(EDITS, EDIT_SETTINGS)}})

_register_classes, _unregister_classes = bpy.utils.register_classes_factory(EDIT_SETTINGS + (MotionToolkitSettings,))


def register() -> None:
    _register_classes()
    bpy.types.Scene.motion_toolkit = PointerProperty(type=MotionToolkitSettings, options=set())


def unregister() -> None:
    del bpy.types.Scene.motion_toolkit
    _unregister_classes()
