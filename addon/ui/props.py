"""Blender properties made from an edit's options declaration, and back.

One field becomes one or more RNA properties (``prop_names``): a frame range is a
Range switch with Start and End, a rotation is an Euler vector, an order (or
Quaternion) and a quaternion. Operators get string properties for actions (their
redo panel and ``bpy.ops`` take names); the sidebar's action pickers are on the armature
(``ui.sources``: each panel's source, remembered per armature). Tool settings are not
animatable (``options=set()``), as in Blender's own tools. In the sidebar, switching a
Range on or a choice that shows a frame or a duration fills it from the clip.
"""
from __future__ import annotations

import math
from typing import Any

import bpy
import numpy as np
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty,
                       PointerProperty, StringProperty)

from ..core import transforms as tf
from ..core.errors import InputError
from ..core.options import MAX_TYPED_NUMBER, Field, Options, applies, fields

EULER_ORDER_ITEMS = [(o, o, f"Euler {o}") for o in tf.EULER_ORDERS]
ROTATION_ORDER_ITEMS = EULER_ORDER_ITEMS + [("QUATERNION", "Quaternion", "A quaternion (W, X, Y, Z)")]
_UI_MIN_ABOVE_ZERO = 0.001   # the smallest value a field that must be positive takes in the UI
_FLOAT_MAX = float(np.finfo(np.float32).max)   # where Blender clamps a float property (so +-inf is stored there)
_NOT_ANIMATABLE = set()


def _stem(f: Field) -> str:
    return f.name[:-len("_wxyz")] if f.name.endswith("_wxyz") else f.name


def prop_names(f: Field) -> tuple[str, ...]:
    """The RNA property names that hold field ``f``."""
    if f.spec.kind == "frame_range":
        return (f"use_{f.name}", f"{f.name}_start", f"{f.name}_end")
    if f.spec.kind == "frame_pair":
        return (f"use_{f.name}", f"{f.name}_a", f"{f.name}_b")
    if _optional_number(f):
        return (f"use_{f.name}", f.name)
    if f.spec.kind == "rotation":
        s = _stem(f)
        return (f"{s}_order", f"{s}_euler", f"{s}_quaternion")
    return (f.name,)


def _optional_number(f: Field) -> bool:
    """A number that may be left unset (None: the edit chooses): a switch and a value in the UI."""
    return f.spec.kind in ("float", "frames") and f.default is None


def in_owner(f: Field, panel: bool) -> bool:
    """Does an operator (``panel=False``) or the sidebar settings (``panel=True``) hold ``f``?"""
    return f.spec.in_panel if panel else f.spec.in_operator


def properties(options_type: type[Options], panel: bool) -> dict:
    """{property name: bpy.props definition} for an operator (``panel=False``) or the sidebar settings."""
    out = {}
    for f in fields(options_type):
        if in_owner(f, panel):
            out.update(_field_props(f, panel))
    if panel:
        for f in fields(options_type):
            names = prop_names(f)
            if f.spec.kind == "choice" and f.name in out:
                out[f.name] = _with_update(out[f.name], _follow_clip(options_type, None, f))
            elif f.spec.kind == "frame_range" and names[0] in out:
                out[names[0]] = _with_update(out[names[0]], _follow_clip(options_type, names[1:]))
    return out


def _with_update(prop: Any, update: Any) -> Any:
    """A bpy.props definition with an update callback added."""
    return prop.function(**{**prop.keywords, "update": update})


def _follow_clip(options_type: type[Options], names: tuple | None, choice: Field | None = None):
    """An update callback: fill the clip-following values just switched on (a range, a frame, a duration).

    ``names``: the properties to fill (a range's start and end, when its switch is turned on);
    else ``choice`` changed: fill the fields it shows (Hold = Frame shows Frame).
    """
    def update(self: Any, context: bpy.types.Context) -> None:
        from . import sources
        from ..blender.edits import EDITS
        ob = context.object
        if ob is None or ob.type != "ARMATURE":
            return
        edit = next(e for e in EDITS if e.options is options_type)
        wanted = names
        if wanted is None:
            try:
                current = options_from(options_type, self, panel=True, validate=False)
            except InputError:
                return
            wanted = set()
            others = [c.id for c in choice.spec.choices if c.id != getattr(current, choice.name)]
            for f in fields(options_type):
                if f.spec.kind in ("frame", "float") and applies(current, f) and not all(
                        applies(current.replace(**{choice.name: o}), f) for o in others):
                    wanted.update(prop_names(f))
        elif not getattr(self, f"use_{names[0][:-len('_start')]}", True):
            return
        sources.apply_clip_defaults(edit, self, ob, context.scene, names=wanted)
    return update


def _common(f: Field) -> dict:
    return {"name": f.spec.label, "description": f.spec.description, "options": _NOT_ANIMATABLE}


def _number_limits(f: Field, panel: bool) -> dict:
    """The property's limits: hard in the sidebar (a setting never holds a value out of range), soft for
    operators (bpy.ops passes a script's value as given, and ``validate`` refuses one out of range with
    the CLI's message instead of Blender clamping it silently: fps=-30 is not run at 1e-06 fps)."""
    s = f.spec
    kw = {}
    low = None if s.min is None else (s.min + _UI_MIN_ABOVE_ZERO if s.min_exclusive else s.min)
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


def _field_props(f: Field, panel: bool) -> dict:
    """{property name: bpy.props definition} for one field (``prop_names``)."""
    if _optional_number(f) or f.spec.kind in ("frame_range", "frame_pair", "rotation"):
        return _compound_props(f, panel)
    return {f.name: _single_prop(f, panel)}


def _single_prop(f: Field, panel: bool) -> Any:
    """The bpy.props definition of a field held by one property."""
    kind, common = f.spec.kind, _common(f)
    if kind == "bool":
        return BoolProperty(default=f.default, **common)
    if kind == "int":
        return IntProperty(default=f.default, **common, **_number_limits(f, panel))
    if kind in ("float", "frames"):
        kw = _number_limits(f, panel)
        if f.spec.unit == "SECONDS":
            kw["unit"] = "TIME_ABSOLUTE"
        if f.spec.unit == "FACTOR" and f.spec.max is not None:
            kw["subtype"] = "FACTOR"
        return FloatProperty(default=f.default, **common, **kw)
    if kind == "frame":
        return IntProperty(default=1 if f.default is None else int(f.default), **common)
    if kind == "choice":
        items = [(c.id, c.label, c.description) for c in f.spec.choices]
        return EnumProperty(items=items, default=f.default, **common)
    if kind == "action" and panel:
        return PointerProperty(type=bpy.types.Action, **common)
    return StringProperty(default=str(f.default or ""), **common)   # action, bone, bones, str


def _compound_props(f: Field, panel: bool) -> dict:
    """The properties of a field held by several: an optional number, a frame range or pair, a rotation."""
    kind, common = f.spec.kind, _common(f)
    if _optional_number(f):
        use, value = prop_names(f)
        return {use: BoolProperty(name=f"Set {f.spec.label}", default=False, options=_NOT_ANIMATABLE,
                                  description=f"Set the {f.spec.label.lower()} (off: the edit chooses)"),
                value: FloatProperty(default=0.0, **common, **_number_limits(f, panel))}
    if kind == "frame_range":
        use, start, end = prop_names(f)
        return {use: BoolProperty(default=False, **common),
                start: IntProperty(name="Start", description="First frame of the range", default=1,
                                   options=_NOT_ANIMATABLE),
                end: IntProperty(name="End", description="Last frame of the range", default=100,
                                 options=_NOT_ANIMATABLE)}
    if kind == "frame_pair":
        use, first, second = prop_names(f)
        return {use: BoolProperty(name=f"Set {f.spec.label}", default=False, options=_NOT_ANIMATABLE,
                                  description=f"{f.spec.description}"),
                first: IntProperty(name="From Frame", description="The frame of the first clip", default=1,
                                   options=_NOT_ANIMATABLE),
                second: IntProperty(name="To Frame", description="The frame of the second clip", default=1,
                                    options=_NOT_ANIMATABLE)}
    order, euler, quaternion = prop_names(f)      # rotation
    return {order: EnumProperty(name="Order", description="How the rotation is entered",
                                items=ROTATION_ORDER_ITEMS, default="XYZ", options=_NOT_ANIMATABLE),
            euler: FloatVectorProperty(size=3, subtype="EULER", unit="ROTATION", **common),
            quaternion: FloatVectorProperty(size=4, subtype="QUATERNION", default=(1.0, 0.0, 0.0, 0.0),
                                            **common)}


def options_from(options_type: type[Options], owner: Any, panel: bool = False, sources: Any = None,
                 validate: bool = True) -> Options:
    """The options an operator's (or the settings') properties describe, validated (unless ``validate=False``).

    ``sources``: a ``ui.sources.SourceView`` holding the action fields (the armature's picks).
    """
    values = {}
    for f in fields(options_type):
        if not in_owner(f, panel):
            continue
        if sources is not None and f.spec.kind == "action":
            action = sources.get(f)
            values[f.name] = action.name if action is not None else ""
        else:
            values[f.name] = _field_value(f, owner)
    options = options_type(**values)
    return options.validate() if validate else options


def _unclamped(value: float) -> float:
    """A float property's value, with Blender's largest float read back as the infinity it stands for
    (a float property clamps +-inf there), so ``validate`` refuses it as not finite."""
    value = float(value)
    return math.copysign(math.inf, value) if abs(value) >= _FLOAT_MAX else value


def _field_value(f: Field, owner: Any) -> Any:
    kind = f.spec.kind
    if kind in ("frame_range", "frame_pair"):
        use, first, second = prop_names(f)
        return (float(getattr(owner, first)), float(getattr(owner, second))) if getattr(owner, use) else None
    if _optional_number(f):
        use, value = prop_names(f)
        return _unclamped(getattr(owner, value)) if getattr(owner, use) else None
    if kind == "rotation":
        return _rotation(f, owner)
    value = getattr(owner, f.name)
    if kind in ("float", "frames"):
        return _unclamped(value)
    if kind == "frame":
        return float(value)
    if kind == "bones":
        return tuple(b.strip() for b in value.split(",") if b.strip())
    if kind == "action" and not isinstance(value, str):
        return value.name if value is not None else ""
    return value


def _rotation(f: Field, owner: Any) -> tuple[float, float, float, float]:
    """The rotation the properties describe, as a unit quaternion (w, x, y, z)."""
    order, euler, quaternion = prop_names(f)
    is_quat = getattr(owner, order) == "QUATERNION"
    values = [_unclamped(v) for v in getattr(owner, quaternion if is_quat else euler)]
    what = "the custom quaternion" if is_quat else f"the custom rotation (Euler {getattr(owner, order)})"
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"{what} must be {len(values)} finite numbers, got ({', '.join(f'{v:g}' for v in values)})")
    if max(abs(v) for v in values) > MAX_TYPED_NUMBER:
        raise InputError(f"{what}: each number must be at most {MAX_TYPED_NUMBER:g} in size, got "
                         f"({', '.join(f'{v:g}' for v in values)})")
    if not is_quat:
        return tuple(float(v) for v in tf.euler_to_quat(values, getattr(owner, order)))
    if not any(values):
        raise InputError("the custom quaternion must not be all zeros")
    return tuple(float(v) for v in tf.quat_normalize(values))


def copy_settings(settings: Any, op: Any, options_type: type[Options], sources: Any = None,
                  only: Any = None) -> None:
    """Fill an operator's properties from the sidebar settings (actions as names).

    ``sources``: a ``ui.sources.SourceView`` for the action fields (the armature's picks);
    ``only``: the property names to fill (``invoke``: those its caller did not set).
    """
    for f in fields(options_type):
        if not (f.spec.in_panel and f.spec.in_operator):
            continue
        for name in prop_names(f):
            if only is not None and name not in only:
                continue
            if f.spec.kind == "action":
                value = sources.get(f) if sources is not None else getattr(settings, name)
                value = value.name if value is not None else ""
            else:
                value = getattr(settings, name)
            setattr(op, name, value)
