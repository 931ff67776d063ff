"""The Blender half of each option kind (``addon.core.kinds``): its RNA properties, how it is
drawn, read back from an operator or the sidebar settings, and filled from the clip.

One field becomes one or more RNA properties (``prop_names``): a frame range is a Range switch
with Start and End, a number that may be left unset a switch and a value, a rotation an order
(or Quaternion), an Euler vector and a quaternion. Operators get string properties for actions
(their redo panel and ``bpy.ops`` take names); the sidebar's action pickers are on the armature
(``ui.sources``). Tool settings are not animatable (``options=set()``), as in Blender's own tools.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import bpy
import numpy as np
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty,
                       PointerProperty, StringProperty)

from ..core import kinds
from ..core import transforms as tf
from ..core.errors import InputError
from ..core.options import MAX_TYPED_NUMBER, Field

EULER_ORDER_ITEMS = [(o, o, f"Euler {o}") for o in tf.EULER_ORDERS]
ROTATION_ORDER_ITEMS = EULER_ORDER_ITEMS + [("QUATERNION", "Quaternion", "A quaternion (W, X, Y, Z)")]
UI_MIN_ABOVE_ZERO = 0.001   # the smallest value a field that must be positive takes in the UI
FLOAT_MAX = float(np.finfo(np.float32).max)   # where Blender clamps a float property (so +-inf is stored there)
NOT_ANIMATABLE: set[str] = set()

# An update callback maker: (the properties to fill, or None for those a choice shows; the choice) -> callback
FollowClip = Callable[[tuple[str, ...] | None, Field | None], Callable[[Any, Any], None]]


def common(f: Field) -> dict[str, Any]:
    return {"name": f.spec.label, "description": f.spec.description, "options": NOT_ANIMATABLE}


def number_limits(f: Field, panel: bool) -> dict[str, Any]:
    """The property's limits: hard in the sidebar (a setting never holds a value out of range), soft for
    operators (bpy.ops passes a script's value as given, and ``validate`` refuses one out of range with
    the CLI's message instead of Blender clamping it silently: fps=-30 is not run at 1e-06 fps)."""
    s = f.spec
    kw: dict[str, Any] = {}
    low = None if s.min is None else (s.min + UI_MIN_ABOVE_ZERO if s.min_exclusive else s.min)
    for key, value, inward in (("min", low, math.inf), ("max", s.max, -math.inf)):
        if value is not None:
            # Blender stores the limit as a float32: rounded inward, a clamped value is still valid.
            limit = np.float32(value)
            if (limit < value) if inward > 0 else (limit > value):
                limit = np.nextafter(limit, np.float32(inward))
            kw[key if panel else f"soft_{key}"] = float(limit)
    for key in ("soft_min", "soft_max", "precision"):
        if getattr(s, key) is not None:
            kw[key] = getattr(s, key)
    return kw


def unclamped(value: float) -> float:
    """A float property's value, with Blender's largest float read back as the infinity it stands for
    (a float property clamps +-inf there), so ``validate`` refuses it as not finite."""
    value = float(value)
    return math.copysign(math.inf, value) if abs(value) >= FLOAT_MAX else value


class UiKind:
    """A field held by one property of its name, drawn as it is, read back as it is."""
    fills_from_choice = False        # filled from the clip when a choice shows it (Hold = Frame shows Frame)

    def prop_names(self, f: Field) -> tuple[str, ...]:
        return (f.name,)

    def properties(self, f: Field, panel: bool) -> dict[str, Any]:
        return {f.name: StringProperty(default=str(f.default or ""), **common(f))}

    def value(self, f: Field, owner: Any) -> Any:
        return getattr(owner, f.name)

    def draw(self, layout: bpy.types.UILayout, owner: Any, f: Field, panel: bool, ob: bpy.types.Object | None) -> None:
        layout.prop(owner, f.name)

    def clip_values(self, f: Field, action: bpy.types.Action, scene: bpy.types.Scene) -> dict[str, Any]:
        """{property name: value} that follow the clip (its range, the current frame, its duration)."""
        return {}

    def updates(self, f: Field, follow: FollowClip) -> dict[str, Callable[[Any, Any], None]]:
        """{property name: update callback} the sidebar settings add (switching on fills from the clip)."""
        return {}


class UiBool(UiKind):
    def properties(self, f: Field, panel: bool) -> dict[str, Any]:
        return {f.name: BoolProperty(default=f.default, **common(f))}


class UiInt(UiKind):
    def properties(self, f: Field, panel: bool) -> dict[str, Any]:
        return {f.name: IntProperty(default=f.default, **common(f), **number_limits(f, panel))}


class UiFloat(UiKind):
    """A float (or a number of frames); one that may be left unset (default None: the edit chooses) is a
    switch and a value."""

    def __init__(self, fills_from_choice: bool = True) -> None:
        self.fills_from_choice = fills_from_choice

    def prop_names(self, f: Field) -> tuple[str, ...]:
        return (f"use_{f.name}", f.name) if f.default is None else (f.name,)

    def properties(self, f: Field, panel: bool) -> dict[str, Any]:
        if f.default is None:
            use, value = self.prop_names(f)
            return {use: BoolProperty(name=f"Set {f.spec.label}", default=False, options=NOT_ANIMATABLE,
                                      description=f"Set the {f.spec.label.lower()} (off: the edit chooses)"),
                    value: FloatProperty(default=0.0, **common(f), **number_limits(f, panel))}
        kw = number_limits(f, panel)
        if f.spec.unit == "SECONDS":
            kw["unit"] = "TIME_ABSOLUTE"
        if f.spec.unit == "FACTOR" and f.spec.max is not None:
            kw["subtype"] = "FACTOR"
        return {f.name: FloatProperty(default=f.default, **common(f), **kw)}

    def value(self, f: Field, owner: Any) -> Any:
        if f.default is None:
            use, value = self.prop_names(f)
            return unclamped(getattr(owner, value)) if getattr(owner, use) else None
        return unclamped(getattr(owner, f.name))

    def draw(self, layout: bpy.types.UILayout, owner: Any, f: Field, panel: bool, ob: bpy.types.Object | None) -> None:
        draw_switched(layout, owner, self.prop_names(f))

    def clip_values(self, f: Field, action: bpy.types.Action, scene: bpy.types.Scene) -> dict[str, Any]:
        if f.spec.unit != "SECONDS" or not self.fills_from_choice:
            return {}
        fps = scene.render.fps / scene.render.fps_base
        seconds = (action.frame_range[1] - action.frame_range[0]) / fps
        return {f.name: round(float(seconds), 3)} if seconds > 0 else {}


# Blender's frame-rate presets (Output Properties > Format > Frame Rate), then Custom.
FPS_PRESETS = (23.976, 24.0, 25.0, 29.97, 30.0, 50.0, 59.94, 60.0, 120.0, 240.0)
CUSTOM = len(FPS_PRESETS)


def _preset_label(fps: float) -> str:
    return f"{fps:g}"


class UiRate(UiFloat):
    """A frame rate: in the sidebar, a menu of Blender's presets and Custom (which shows the number);
    the menu holds nothing of its own (it reads and sets the number), operators keep the number."""

    def properties(self, f: Field, panel: bool) -> dict[str, Any]:
        out = super().properties(f, panel)
        if panel:
            items = [(f"{p:g}", _preset_label(p), f"{p:g} frames per second", i) for i, p in enumerate(FPS_PRESETS)]
            items.append(("CUSTOM", "Custom", "Type the frame rate", CUSTOM))
            out[self.preset(f)] = EnumProperty(name=f.spec.label, description=f.spec.description, items=items,
                                               options=NOT_ANIMATABLE, get=self._getter(f), set=self._setter(f))
        return out

    @staticmethod
    def preset(f: Field) -> str:
        return f"{f.name}_preset"

    @staticmethod
    def _getter(f: Field) -> Callable[[Any], int]:
        def get(self: Any) -> int:
            if self.get(f"_{f.name}_custom"):
                return CUSTOM
            value = float(getattr(self, f.name))
            return next((i for i, p in enumerate(FPS_PRESETS) if abs(p - value) < 5e-4), CUSTOM)
        return get

    @staticmethod
    def _setter(f: Field) -> Callable[[Any, int], None]:
        def set_(self: Any, value: int) -> None:
            self[f"_{f.name}_custom"] = value == CUSTOM      # Custom stays chosen while the number matches a preset
            if value != CUSTOM:
                setattr(self, f.name, FPS_PRESETS[value])
        return set_

    def draw(self, layout: bpy.types.UILayout, owner: Any, f: Field, panel: bool, ob: bpy.types.Object | None) -> None:
        if not panel or not hasattr(owner, self.preset(f)):
            layout.prop(owner, f.name)
            return
        layout.prop(owner, self.preset(f))
        if getattr(owner, self.preset(f)) == "CUSTOM":
            layout.prop(owner, f.name, text="Custom")


class UiFrame(UiKind):
    """A Blender frame: a whole frame in the UI, the current one (inside the clip) by default."""
    fills_from_choice = True

    def properties(self, f: Field, panel: bool) -> dict[str, Any]:
        default = 1 if f.default is None else int(f.default)
        if not panel or f.default is not None:
            return {f.name: IntProperty(default=default, **common(f))}
        # The sidebar's Frame is the scene's current frame until one is typed (stored under its own name,
        # as a plain property stores it, so saved files keep their value).
        key = f.name

        def get(self: Any) -> int:
            stored = self.get(key)
            if stored is not None:
                return int(stored)
            scene = self.id_data
            return int(scene.frame_current) if isinstance(scene, bpy.types.Scene) else default

        def set_(self: Any, value: int) -> None:
            self[key] = int(value)
        return {f.name: IntProperty(default=default, get=get, set=set_, **common(f))}

    def value(self, f: Field, owner: Any) -> Any:
        return float(getattr(owner, f.name))

    def clip_values(self, f: Field, action: bpy.types.Action, scene: bpy.types.Scene) -> dict[str, Any]:
        start, end = (int(round(v)) for v in action.frame_range)
        return {f.name: int(min(max(scene.frame_current, start), end))}


class UiChoice(UiKind):
    def properties(self, f: Field, panel: bool) -> dict[str, Any]:
        items = [(c.id, c.label, c.description) for c in f.spec.choices]
        return {f.name: EnumProperty(items=items, default=f.default, **common(f))}

    def updates(self, f: Field, follow: FollowClip) -> dict[str, Callable[[Any, Any], None]]:
        return {f.name: follow(None, f)}


class UiFramePair(UiKind):
    """Two frames behind a switch (off: automatic)."""
    suffixes = ("a", "b")

    def prop_names(self, f: Field) -> tuple[str, ...]:
        return (f"use_{f.name}",) + tuple(f"{f.name}_{s}" for s in self.suffixes)

    def properties(self, f: Field, panel: bool) -> dict[str, Any]:
        use, first, second = self.prop_names(f)
        return {use: BoolProperty(name=f"Set {f.spec.label}", default=False, options=NOT_ANIMATABLE,
                                  description=f"{f.spec.description}"),
                first: IntProperty(name="From Frame", description="The frame of the first clip", default=1,
                                   options=NOT_ANIMATABLE),
                second: IntProperty(name="To Frame", description="The frame of the second clip", default=1,
                                    options=NOT_ANIMATABLE)}

    def value(self, f: Field, owner: Any) -> Any:
        use, first, second = self.prop_names(f)
        return (float(getattr(owner, first)), float(getattr(owner, second))) if getattr(owner, use) else None

    def draw(self, layout: bpy.types.UILayout, owner: Any, f: Field, panel: bool, ob: bpy.types.Object | None) -> None:
        draw_switched(layout, owner, self.prop_names(f))


class UiFrameRange(UiFramePair):
    """A Range switch with Start and End (off: the whole action); switched on, the clip's range."""
    suffixes = ("start", "end")

    def properties(self, f: Field, panel: bool) -> dict[str, Any]:
        use, start, end = self.prop_names(f)
        return {use: BoolProperty(default=False, **common(f)),
                start: IntProperty(name="Start", description="First frame of the range", default=1,
                                   options=NOT_ANIMATABLE),
                end: IntProperty(name="End", description="Last frame of the range", default=100,
                                 options=NOT_ANIMATABLE)}

    def clip_values(self, f: Field, action: bpy.types.Action, scene: bpy.types.Scene) -> dict[str, Any]:
        _, start, end = self.prop_names(f)
        first, last = (int(round(v)) for v in action.frame_range)
        return {start: first, end: last}

    def updates(self, f: Field, follow: FollowClip) -> dict[str, Callable[[Any, Any], None]]:
        use, start, end = self.prop_names(f)
        return {use: follow((start, end), None)}


class UiRotation(UiKind):
    """An order (or Quaternion), an Euler vector and a quaternion; read back as a unit quaternion."""

    def prop_names(self, f: Field) -> tuple[str, ...]:
        stem = f.name[:-len("_wxyz")] if f.name.endswith("_wxyz") else f.name
        return (f"{stem}_order", f"{stem}_euler", f"{stem}_quaternion")

    def properties(self, f: Field, panel: bool) -> dict[str, Any]:
        order, euler, quaternion = self.prop_names(f)
        return {order: EnumProperty(name="Order", description="How the rotation is entered",
                                    items=ROTATION_ORDER_ITEMS, default="XYZ", options=NOT_ANIMATABLE),
                euler: FloatVectorProperty(size=3, subtype="EULER", unit="ROTATION", **common(f)),
                quaternion: FloatVectorProperty(size=4, subtype="QUATERNION", default=(1.0, 0.0, 0.0, 0.0),
                                                **common(f))}

    def value(self, f: Field, owner: Any) -> Any:
        order, euler, quaternion = self.prop_names(f)
        is_quat = getattr(owner, order) == "QUATERNION"
        values = [unclamped(v) for v in getattr(owner, quaternion if is_quat else euler)]
        what = "the custom quaternion" if is_quat else f"the custom rotation (Euler {getattr(owner, order)})"
        shown = ", ".join(f"{v:g}" for v in values)
        if not all(math.isfinite(v) for v in values):
            raise InputError(f"{what} must be {len(values)} finite numbers, got ({shown})")
        if max(abs(v) for v in values) > MAX_TYPED_NUMBER:
            raise InputError(f"{what}: each number must be at most {MAX_TYPED_NUMBER:g} in size, got ({shown})")
        if not is_quat:
            return tuple(float(v) for v in tf.euler_to_quat(np.array(values), getattr(owner, order)))
        if not any(values):
            raise InputError("the custom quaternion must not be all zeros")
        return tuple(float(v) for v in tf.quat_normalize(np.array(values)))

    def draw(self, layout: bpy.types.UILayout, owner: Any, f: Field, panel: bool, ob: bpy.types.Object | None) -> None:
        order, euler, quaternion = self.prop_names(f)
        layout.prop(owner, order)
        layout.prop(owner, quaternion if getattr(owner, order) == "QUATERNION" else euler)


class UiAction(UiKind):
    """A name for operators (``bpy.ops`` and the redo panel take names), a pointer in the sidebar."""

    def properties(self, f: Field, panel: bool) -> dict[str, Any]:
        if panel:
            return {f.name: PointerProperty(type=bpy.types.Action, **common(f))}
        return super().properties(f, panel)

    def value(self, f: Field, owner: Any) -> Any:
        value = getattr(owner, f.name)
        if isinstance(value, str):
            return value
        return value.name if value is not None else ""

    def draw(self, layout: bpy.types.UILayout, owner: Any, f: Field, panel: bool, ob: bpy.types.Object | None) -> None:
        if panel:
            row = layout.row(align=True)
            row.prop(owner, f.name)
            # An action of another file (the CLI's FILE:ACTION): anim.motion_append_action sets this picker.
            op = row.operator("anim.motion_append_action", text="", icon="FILEBROWSER", emboss=False)
            op.settings, op.field = owner.path_from_id(), f.name
        else:
            layout.prop_search(owner, f.name, bpy.data, "actions")


class UiBone(UiKind):
    def draw(self, layout: bpy.types.UILayout, owner: Any, f: Field, panel: bool, ob: bpy.types.Object | None) -> None:
        if ob is not None:
            layout.prop_search(owner, f.name, ob.data, "bones")
        else:
            layout.prop(owner, f.name)


class UiObject(UiKind):
    """A name in one string property, drawn with the file's objects as suggestions (any text may be typed:
    a field's other spellings, such as a point X,Y,Z, are kept as typed)."""

    def draw(self, layout: bpy.types.UILayout, owner: Any, f: Field, panel: bool, ob: bpy.types.Object | None) -> None:
        layout.prop_search(owner, f.name, bpy.data, "objects", results_are_suggestions=True)


class UiBones(UiKind):
    """Comma-separated names in one string property."""

    def value(self, f: Field, owner: Any) -> Any:
        return tuple(b.strip() for b in getattr(owner, f.name).split(",") if b.strip())


UI_KINDS: dict[type[kinds.Kind], UiKind] = {
    kinds.Kind: UiKind(), kinds.Text: UiKind(), kinds.Bool: UiBool(), kinds.Int: UiInt(),
    kinds.Number: UiFloat(), kinds.Frames: UiFloat(fills_from_choice=False), kinds.Frame: UiFrame(),
    kinds.ChoiceKind: UiChoice(), kinds.FramePair: UiFramePair(), kinds.FrameRange: UiFrameRange(),
    kinds.Rotation: UiRotation(), kinds.ActionKind: UiAction(), kinds.Bone: UiBone(), kinds.Bones: UiBones(),
    kinds.ObjectName: UiObject(),
}


_RATE = UiRate()


def ui_kind(f: Field) -> UiKind:
    """The Blender half of the field's kind (of its nearest kind class that has one); a number in frames
    per second is a rate (presets in the sidebar)."""
    if f.spec.unit == "FPS" and isinstance(f.kind, kinds.Number) and f.default is not None:
        return _RATE
    return next(UI_KINDS[k] for k in type(f.kind).__mro__ if k in UI_KINDS)


def draw_switched(layout: bpy.types.UILayout, owner: Any, names: tuple[str, ...]) -> None:
    """A switch and, when it is on, its values in a column (one property alone: drawn as it is)."""
    if len(names) == 1:
        layout.prop(owner, names[0])
        return
    use, *values = names
    layout.prop(owner, use)
    if getattr(owner, use):
        col = layout.column(align=True)
        for name in values:
            col.prop(owner, name)
