"""What the panels and operators know about the armature before an edit runs.

* Sources per armature: ``object.motion_toolkit.<edit>_<field>``, one action pointer per
  action field of every edit (Resample's and Freeze's sources are separate, and each
  armature remembers its own). The pickers list only actions that fit the armature.
* Defaults from the clip: the freeze range is the action's range, Frame the current
  frame, Duration the clip's duration (``clip_defaults``).
* Why an edit cannot run yet (``problem``): what the panel shows under its greyed
  button and the button's tooltip gives; the operator refuses the same in ``execute``.
"""
from __future__ import annotations

import re
from typing import Any

import bpy
from bpy.props import PointerProperty

from ..blender import compat
from ..blender.armature import nla_actions, no_action_message
from ..blender.channels import bone_name_from_path
from ..blender.edits import EDITS, Edit
from ..core.options import Field, Options, fields
from .kinds import ui_kind


# --------------------------------------------------------------------------- sources per armature

def action_fields(options_type: type[Options]) -> tuple[Field, ...]:
    return tuple(f for f in fields(options_type) if f.kind.holds_action)


def source_prop(edit: Edit, f: Field) -> str:
    """The Object-level property holding ``edit``'s action field ``f``."""
    return f"{edit.name}_{f.name}"


def action_fits(ob: bpy.types.Object | None, action: bpy.types.Action) -> bool:
    """Whether ``action`` can play on armature ``ob``: a slot for it (4.4+) and curves of its bones."""
    if ob is None or ob.type != "ARMATURE":
        return True
    try:
        container = compat.channels_for(ob, action)
    except (AttributeError, RuntimeError):
        return False
    if container is None:
        return False
    bones = ob.pose.bones
    for fc in container.fcurves:
        bone, _ = bone_name_from_path(fc.data_path)
        if bone is not None and bone in bones:
            return True
    return False


def _poll_action(self: Any, action: bpy.types.Action) -> bool:
    return action_fits(self.id_data, action)


def _source_changed(edit: Edit):
    def update(self: Any, context: bpy.types.Context) -> None:
        ob = self.id_data
        settings = getattr(context.scene.motion_toolkit, edit.name, None)
        if settings is not None and ob is not None:
            apply_clip_defaults(edit, settings, ob, context.scene)
    return update


def make_sources() -> type[bpy.types.PropertyGroup]:
    annotations = {}
    for edit in EDITS:
        for f in action_fields(edit.options):
            if not f.spec.in_panel:
                continue
            annotations[source_prop(edit, f)] = PointerProperty(
                type=bpy.types.Action, name=f.spec.label, description=f.spec.description, options=set(),
                poll=_poll_action, update=_source_changed(edit))
    return type("MotionToolkitSources", (bpy.types.PropertyGroup,), {
        "__doc__": "The actions each panel of Motion Toolkit edits, remembered per armature",
        "__annotations__": annotations})


MotionToolkitSources = make_sources()


def sources_of(ob: bpy.types.Object | None) -> Any:
    """The armature's remembered sources, or None for no armature."""
    if ob is None or ob.type != "ARMATURE":
        return None
    return getattr(ob, "motion_toolkit", None)


class SourceView:
    """An edit's action fields read from an armature's sources (``props.options_from(sources=...)``)."""

    def __init__(self, edit: Edit, sources: Any) -> None:
        self.edit, self.sources = edit, sources

    def get(self, f: Field) -> bpy.types.Action | None:
        if self.sources is None:
            return None
        return getattr(self.sources, source_prop(self.edit, f), None)


def source_action(edit: Edit, ob: bpy.types.Object | None, f: Field | None = None) -> bpy.types.Action | None:
    """The action an edit reads as its source: the one picked for ``f`` (default: the first
    action field), else the armature's own."""
    fs = action_fields(edit.options)
    f = f or (fs[0] if fs else None)
    picked = SourceView(edit, sources_of(ob)).get(f) if f is not None else None
    if picked is not None:
        return picked
    ad = ob.animation_data if ob is not None else None
    return ad.action if ad else None


# --------------------------------------------------------------------------- defaults from the clip

def clip_defaults(edit: Edit, action: bpy.types.Action | None, scene: bpy.types.Scene) -> dict[str, Any]:
    """{property name: value} that follow the clip: a frame range, a Frame, a Duration."""
    if action is None:
        return {}
    out: dict[str, Any] = {}
    for f in fields(edit.options):
        out.update(ui_kind(f).clip_values(f, action, scene))
    out.update(edit.clip_defaults(action, scene))     # the edit's own (a bool field's property is its name)
    return out


def apply_clip_defaults(edit: Edit, owner: Any, ob: bpy.types.Object, scene: bpy.types.Scene,
                        only_unset: bool = False, names: Any = None) -> None:
    """Set ``owner``'s clip-following properties from the edit's source on ``ob``."""
    for name, value in clip_defaults(edit, source_action(edit, ob), scene).items():
        if names is not None and name not in names:
            continue
        if only_unset and owner.is_property_set(name):
            continue
        if hasattr(owner, name):
            setattr(owner, name, value)


# --------------------------------------------------------------------------- why an edit cannot run yet

def problem(edit: Edit, options: Options, ob: bpy.types.Object, scene: bpy.types.Scene) -> str | None:
    """Why valid ``options`` cannot run on ``ob`` yet (what greys the panel's button), or None.

    An empty source action field means the armature's own action, which it must have; then
    the edit's own reasons (``Edit.problem``: bones to select, its ``preflight``) and why it
    would change nothing (``Edit.unchanged``); the operator refuses the same in ``execute``.
    """
    ad = ob.animation_data
    for f in action_fields(edit.options):
        if not getattr(options, f.name) and not (ad and ad.action):
            if nla_actions(ob):     # its motion is in NLA strips: say so, and what to do
                return capitalised(no_action_message(ob))
            return f"Armature {ob.name!r} has no action to edit: assign one or pick one"
    why = edit.problem(ob, options) or edit.unchanged(ob, options)
    return capitalised(why) if why is not None else None


_CLI_HINT = re.compile(r"\s*\((?:--|see motion )[^)]*\)")


def capitalised(message: str) -> str:
    """A message as Blender's UI shows one: first letter capitalised, without the command line's
    flag hints ("(--to)", "(--rest, --mean ...)")."""
    message = _CLI_HINT.sub("", message)
    if _FILE_FIRST.match(message):          # a file's name keeps its spelling (greeting.blend has no ...)
        return message
    return message[:1].upper() + message[1:]


_FILE_FIRST = re.compile(r"^\S+\.(?:blend|bvh|fbx|glb|gltf)\b", re.IGNORECASE)


_register_classes, _unregister_classes = bpy.utils.register_classes_factory((MotionToolkitSources,))


def register() -> None:
    _register_classes()
    bpy.types.Object.motion_toolkit = PointerProperty(type=MotionToolkitSources, options=set(),
                                                      name="Motion Toolkit",
                                                      description="The actions Motion Toolkit's panels edit")


def unregister() -> None:
    del bpy.types.Object.motion_toolkit
    _unregister_classes()
