"""Every difference between Blender 4.2, 4.4/4.5 and 5.0 that the add-on touches.

Detected by feature, not by version number, except that 4.3's experimental slots
are treated as legacy (its F-curves still live on ``Action.fcurves``).

* 4.2/4.3: an action's F-curves are ``action.fcurves``.
* 4.4+:    actions are layered; an object reads the channelbag of its assigned slot
           (``animation_data.action_slot``) in the action's keyframe strip.
* 5.0:     ``Action.fcurves`` is gone; ``channelbag.fcurves.new`` takes ``group_name``.
* 5.0:     selection moved from ``Bone.select`` to ``PoseBone.select``.
* 5.0:     setting an attribute Cycles' light settings do not have raises, and the FBX
           importer sets one (``fbx_importer_lights``).

Where Blender ships a helper for slotted actions (``bpy_extras.anim_utils``:
``action_get_channelbag_for_slot`` from 4.5, ``action_ensure_channelbag_for_slot``
from 5.0) it is used; the fallbacks here do the same for 4.4 and for 4.2/4.3.
"""
from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any, TypeAlias

import bpy
from bpy_extras import anim_utils

# What holds an object's F-curves in an action: an ActionChannelbag (4.4+) or the
# Action itself (4.2/4.3). Either way it has ``.fcurves`` and ``.groups``.
Container: TypeAlias = Any
# An ActionSlot (4.4+; bpy.types has no such type before).
Slot: TypeAlias = Any

HAS_SLOTS = bpy.app.version >= (4, 4, 0) and hasattr(bpy.types, "ActionSlot")
POSE_BONE_HAS_SELECT = "select" in bpy.types.PoseBone.bl_rna.properties
_SLOT_TYPES = ("OBJECT", "UNSPECIFIED")


def slot_for(obj: bpy.types.Object, action: bpy.types.Action) -> Slot | None:
    """The slot of ``action`` that animates ``obj`` (4.4+), or None.

    The assigned slot when ``action`` is the object's action; otherwise the slot
    Blender would pick on assignment (``OB<name>`` or the last used identifier), or
    the action's only object slot.
    """
    ad = obj.animation_data
    if ad is not None and ad.action == action:
        return ad.action_slot
    wanted = {"OB" + obj.name}
    if ad is not None and ad.last_slot_identifier:
        wanted.add(ad.last_slot_identifier)
    candidates = [s for s in action.slots if s.target_id_type in _SLOT_TYPES]
    for s in candidates:
        if s.identifier in wanted:
            return s
    return candidates[0] if len(candidates) == 1 else None


def channels_for(obj: bpy.types.Object, action: bpy.types.Action) -> Container | None:
    """The container (with ``.fcurves`` and ``.groups``) holding obj's curves in action, or None."""
    if not HAS_SLOTS:
        return action
    slot = slot_for(obj, action)
    if slot is None:
        return None
    return _get_channelbag(action, slot)


def _channelbag_for_slot(action: bpy.types.Action, slot: Slot) -> Container | None:
    """The first channelbag of ``slot`` in any layer and strip (4.4's missing helper)."""
    for layer in action.layers:
        for strip in layer.strips:
            bag = strip.channelbag(slot)
            if bag is not None:
                return bag
    return None


def _ensure_channelbag_for_slot(action: bpy.types.Action, slot: Slot) -> Container:
    """A layer, a keyframe strip and ``slot``'s channelbag in it (4.4/4.5's missing helper)."""
    layer = action.layers[0] if len(action.layers) else action.layers.new("Layer")
    strip = layer.strips[0] if len(layer.strips) else layer.strips.new(type="KEYFRAME")
    return strip.channelbag(slot, ensure=True)


_get_channelbag = getattr(anim_utils, "action_get_channelbag_for_slot", _channelbag_for_slot)
_ensure_channelbag = getattr(anim_utils, "action_ensure_channelbag_for_slot", _ensure_channelbag_for_slot)


def assign_action(obj: bpy.types.Object, action: bpy.types.Action, slot_identifier: str | None = None) -> None:
    """Assign ``action`` to ``obj``, with a slot where the version has slots."""
    ad = obj.animation_data_create()
    ad.action = action
    if HAS_SLOTS and len(action.slots):
        slot = next((s for s in action.slots if s.identifier == slot_identifier), None)
        if slot is not None:
            ad.action_slot = slot
        elif ad.action_slot is None:
            ad.action_slot = slot_for(obj, action) or action.slots[0]


def new_action_for(obj: bpy.types.Object, name: str) -> tuple[bpy.types.Action, Container]:
    """Create an empty action, assign it to ``obj`` and return (action, container)."""
    action = bpy.data.actions.new(name)
    ad = obj.animation_data_create()
    ad.action = action
    if not HAS_SLOTS:
        return action, action
    if ad.action_slot is None:
        ad.action_slot = action.slots.new(id_type="OBJECT", name=obj.name)
    return action, _ensure_channelbag(action, ad.action_slot)


def new_fcurve(container: Container, data_path: str, index: int, group: str) -> bpy.types.FCurve:
    fcurves = container.fcurves
    params = fcurves.rna_type.functions["new"].parameters
    if "group_name" in params:
        return fcurves.new(data_path, index=index, group_name=group)
    if "action_group" in params:
        return fcurves.new(data_path, index=index, action_group=group)
    fc = fcurves.new(data_path, index=index)
    if group:       # "" is no group, as for the other versions' ``new``
        fc.group = container.groups.get(group) or container.groups.new(group)
    return fc


def slot_identifier(obj: bpy.types.Object) -> str | None:
    ad = obj.animation_data
    if HAS_SLOTS and ad is not None and ad.action_slot is not None:
        return ad.action_slot.identifier
    return None


def select_pose_bone(pose_bone: bpy.types.PoseBone, state: bool = True) -> None:
    if POSE_BONE_HAS_SELECT:
        pose_bone.select = state
    else:
        pose_bone.bone.select = state


def is_pose_bone_selected(pose_bone: bpy.types.PoseBone) -> bool:
    return pose_bone.select if POSE_BONE_HAS_SELECT else pose_bone.bone.select


def all_fcurves(action: bpy.types.Action) -> list[bpy.types.FCurve]:
    """Every F-curve of an action, across all slots (for summaries, not for evaluation)."""
    if not HAS_SLOTS:
        return list(action.fcurves)
    out = []
    for layer in action.layers:
        for strip in layer.strips:
            for bag in strip.channelbags:
                out.extend(bag.fcurves)
    return out


def slot_names(action: bpy.types.Action) -> list[str]:
    return [s.identifier for s in action.slots] if HAS_SLOTS else []


@contextlib.contextmanager
def fbx_importer_lights() -> Iterator[None]:
    """Let Blender 5.0's FBX importer read files with lights.

    The importer sets ``light.cycles.cast_shadow``, which Cycles' light settings do not have (a
    light's shadow is ``Light.use_shadow``, which the importer sets too). 4.2 let the assignment
    pass; 5.0 raises AttributeError, so every FBX holding a light failed to import. While the
    importer runs, the settings get a throwaway ``cast_shadow``; afterwards it is removed again,
    with what the importer stored in it.
    """
    settings = _cycles_light_settings()
    if settings is None or "cast_shadow" in settings.bl_rna.properties:
        yield
        return
    settings.cast_shadow = bpy.props.BoolProperty(options=set())
    try:
        yield
    finally:
        del settings.cast_shadow
        for light in bpy.data.lights:
            if "cast_shadow" in light.cycles:
                del light.cycles["cast_shadow"]


def _cycles_light_settings() -> type | None:
    """Cycles' light settings class (``Light.cycles``), or None without Cycles."""
    try:
        from cycles import properties
    except ImportError:
        return None
    return getattr(properties, "CyclesLightSettings", None)
