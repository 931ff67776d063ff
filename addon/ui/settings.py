"""The sidebar's settings: ``scene.motion_toolkit.<edit>``, one property group per edit,
made from the edit's options declaration (the operators have their own properties)."""
from __future__ import annotations

import bpy
from bpy.props import PointerProperty, StringProperty

from ..blender.edits import EDITS, Edit
from . import props


def make_settings(edit: Edit) -> type[bpy.types.PropertyGroup]:
    """The property group class holding ``edit``'s sidebar settings, and what its last run reported
    (the panel shows it under the button: the transition's chosen cut and seam numbers, say)."""
    annotations = props.properties(edit.options, panel=True)
    annotations["last_result"] = StringProperty(name="Last Result", options=set(),
                                                description=f"What the last {edit.label} run did")
    return type(f"MOTION_PG_{edit.name}_settings", (bpy.types.PropertyGroup,), {"__annotations__": annotations})


EDIT_SETTINGS = tuple(make_settings(e) for e in EDITS)

# The tab's one last-result box (``ui.panels``): what the last run of any edit reported, and the action
# it made (the box is hidden once that action is gone; empty for a run that made none, as a cancel).
LAST = {"last_result": StringProperty(name="Last Result", options=set(), description="What the last edit did"),
        "last_action": StringProperty(name="Last Action", options=set(),
                                      description="The action the last edit made"),
        "last_edit": StringProperty(name="Last Edit", options=set(), description="The last edit run")}

MotionToolkitSettings = type("MotionToolkitSettings", (bpy.types.PropertyGroup,), {
    "__annotations__": {**{e.name: PointerProperty(type=cls, name=e.label, options=set())
                           for e, cls in zip(EDITS, EDIT_SETTINGS)}, **LAST}})


def remember_result(scene: bpy.types.Scene, edit: Edit, report: str, action: bpy.types.Action | None) -> None:
    """Keep what an edit's run reported for the tab's last-result box (and the edit's own settings)."""
    getattr(scene.motion_toolkit, edit.name).last_result = report
    mt = scene.motion_toolkit
    mt.last_result, mt.last_action, mt.last_edit = report, action.name if action is not None else "", edit.label

_register_classes, _unregister_classes = bpy.utils.register_classes_factory(EDIT_SETTINGS + (MotionToolkitSettings,))


def register() -> None:
    _register_classes()
    bpy.types.Scene.motion_toolkit = PointerProperty(type=MotionToolkitSettings, options=set())


def unregister() -> None:
    del bpy.types.Scene.motion_toolkit
    _unregister_classes()
