"""Blender properties made from an edit's options declaration, and back.

Each field's kind has a Blender half (``ui.kinds``): the RNA properties that hold it
(``prop_names``), how they are defined, drawn and read back. This module puts an edit's
fields together: an operator's or the sidebar settings' properties (``properties``), the
options they describe (``options_from``), and the settings copied into an operator
(``copy_settings``). In the sidebar, switching a Range on or a choice that shows a frame or a
duration fills it from the clip.
"""
from __future__ import annotations

from typing import Any

import bpy

from ..core.errors import InputError
from ..core.options import Field, Options, applies, fields
from .kinds import ui_kind


def prop_names(f: Field) -> tuple[str, ...]:
    """The RNA property names that hold field ``f``."""
    return ui_kind(f).prop_names(f)


def in_owner(f: Field, panel: bool) -> bool:
    """Does an operator (``panel=False``) or the sidebar settings (``panel=True``) hold ``f``?"""
    return f.spec.in_panel if panel else f.spec.in_operator


def properties(options_type: type[Options], panel: bool) -> dict[str, Any]:
    """{property name: bpy.props definition} for an operator (``panel=False``) or the sidebar settings."""
    out: dict[str, Any] = {}
    for f in fields(options_type):
        if in_owner(f, panel):
            out.update(ui_kind(f).properties(f, panel))
    if panel:
        for f in fields(options_type):
            follow = lambda names, choice: _follow_clip(options_type, names, choice)  # noqa: E731
            for name, update in ui_kind(f).updates(f, follow).items():
                if name in out:
                    out[name] = _with_update(out[name], update)
    return out


def _with_update(prop: Any, update: Any) -> Any:
    """A bpy.props definition with an update callback added."""
    return prop.function(**{**prop.keywords, "update": update})


def _follow_clip(options_type: type[Options], names: tuple[str, ...] | None, choice: Field | None = None) -> Any:
    """An update callback: fill the clip-following values just switched on (a range, a frame, a duration).

    ``names``: the properties to fill (a range's start and end, when its switch, ``use_<field>``, is
    turned on); else ``choice`` changed: fill the fields it shows (Hold = Frame shows Frame).
    """
    def update(self: Any, context: bpy.types.Context) -> None:
        from . import sources
        from ..blender.edits import EDITS
        ob = context.object
        if ob is None or ob.type != "ARMATURE":
            return
        edit = next(e for e in EDITS if e.options is options_type)
        if names is None:
            wanted = _shown_by(options_type, self, choice)
            if wanted is None:
                return
        elif not getattr(self, f"use_{names[0][:-len('_start')]}", True):
            return
        else:
            wanted = set(names)
        sources.apply_clip_defaults(edit, self, ob, context.scene, names=wanted)
    return update


def _shown_by(options_type: type[Options], settings: Any, choice: Field | None) -> set[str] | None:
    """The properties of the clip-following fields that ``choice``'s current value shows and another hides."""
    try:
        current = options_from(options_type, settings, panel=True, validate=False)
    except InputError:
        return None
    if choice is None:
        return set()
    wanted: set[str] = set()
    others = [c.id for c in choice.spec.choices if c.id != getattr(current, choice.name)]
    for f in fields(options_type):
        if ui_kind(f).fills_from_choice and applies(current, f) and not all(
                applies(current.replace(**{choice.name: o}), f) for o in others):
            wanted.update(prop_names(f))
    return wanted


def options_from(options_type: type[Options], owner: Any, panel: bool = False, sources: Any = None,
                 validate: bool = True) -> Options:
    """The options an operator's (or the settings') properties describe, validated (unless ``validate=False``).

    ``sources``: a ``ui.sources.SourceView`` holding the action fields (the armature's picks).
    """
    values = {}
    for f in fields(options_type):
        if not in_owner(f, panel):
            continue
        if sources is not None and f.kind.holds_action:
            action = sources.get(f)
            values[f.name] = action.name if action is not None else ""
        else:
            values[f.name] = ui_kind(f).value(f, owner)
    options = options_type(**values)
    return options.validate() if validate else options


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
            if f.kind.holds_action:
                value = sources.get(f) if sources is not None else getattr(settings, name)
                value = value.name if value is not None else ""
            else:
                value = getattr(settings, name)
            setattr(op, name, value)
