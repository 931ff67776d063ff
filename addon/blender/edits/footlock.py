"""Foot lock on Blender data: a copy of the action with the legs' rotation curves rewritten.

The action is read whole (every bone: the feet, the body's root and the contacts come from the
whole skeleton) on its keys' grid; up comes from the world (``armature_axes``), so a Y-up FBX
armature (Mixamo: rotated 90 degrees about X, scaled 0.01) locks like a Z-up one. The core pins
every contact span (``core.edits.footlock``); the result is the source's copy with only the
channels that changed rewritten (``write.rewrite_changed``): the legs' (hip, knee, ankle)
rotations in each bone's own rotation mode, and the pelvis's location where a pin is out of
reach and it had to drop (reported). Every other curve stays bit-identical.

Units: ``--floor`` is a height in the world; ``--range`` and ``--blend`` are Blender frames. The
spans in the result are Blender frames of the action.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import bpy
import numpy as np

from ...core import fk
from ...core.edit import Details
from ...core.edits import footlock as core
from ...core.edits.footlock import FootlockOptions
from ...core.errors import InputError
from .. import quality, read, write
from ..armature import armature_axes, require_armature, skeleton_from_armature
from .base import Edit, EditContext, Hint, Steps, new_result


@dataclass(frozen=True)
class FootlockDetails(Details):
    """Foot lock's own --json keys."""
    lock: str
    contacts: list              # per foot: {"foot": the pinned bone, "leg": [hip, knee, ankle], "spans": [[first, last], ...]}
    floor_m: float              # the floor's height in the world (the clip's own, or --floor)
    pelvis: str | None          # the bone that drops when a pin is out of reach
    pelvis_drop_m: float        # how far it dropped at most (world units; 0: it did not move)
    dropped_frames: int
    unreached: list             # [[first, last], ...] frames where a pin stays out of reach even so


def _world_scale(obj: bpy.types.Object) -> float:
    """World units per armature unit (the object's mean scale; Mixamo's 0.01 gives 0.01)."""
    return float(np.cbrt(abs(np.linalg.det(np.array(obj.matrix_world)[:3, :3]))))


def _floor_in_armature(obj: bpy.types.Object, height: float) -> float:
    """A world height as a height along the armature-space up (``armature_axes``)."""
    return (height - float(np.array(obj.matrix_world)[2, 3])) / _world_scale(obj)


def _floor_in_world(obj: bpy.types.Object, floor: float) -> float:
    return floor * _world_scale(obj) + float(np.array(obj.matrix_world)[2, 3])


def _feet_ids(obj: bpy.types.Object, names: tuple) -> list[int] | None:
    """Joint ids of the named feet (None: found by topology); an unknown name is an InputError."""
    if not names:
        return None
    bones = [b.name for b in obj.data.bones]
    missing = [n for n in names if n not in bones]
    if missing:
        raise InputError(f"armature {obj.name!r} has no bone named {', '.join(repr(n) for n in missing)} (--feet)")
    return [bones.index(n) for n in names]


def _range_indices(grid: np.ndarray, frame_range: tuple | None) -> tuple[int, int] | None:
    """(first, last) indices of the grid's frames inside the range (None: all); a range outside the
    action's frames or holding none of them is an InputError."""
    if frame_range is None:
        return None
    a, b = float(frame_range[0]), float(frame_range[1])
    first, last = float(grid[0]), float(grid[-1])
    for value, what in ((a, "start"), (b, "end")):
        if not first - 1e-6 <= value <= last + 1e-6:
            raise InputError(f"the range {what} ({value:g}) is outside the action's frames {first:g}..{last:g} (--range)")
    inside = np.flatnonzero((grid >= a - 1e-6) & (grid <= b + 1e-6))
    if not len(inside):
        raise InputError(f"the range {a:g}:{b:g} holds no frame of the action (--range)")
    return int(inside[0]), int(inside[-1])


def _lock(obj: bpy.types.Object, options: FootlockOptions, base: read.ActionRead) -> core.FootlockResult:
    up, _ = armature_axes(obj)
    floor = None if options.floor is None else _floor_in_armature(obj, options.floor)
    blend = None if options.blend is None else float(options.blend) / read.grid_step(base.frames)
    return core.lock_feet(base.motion, options, up=up, feet=_feet_ids(obj, options.feet),
                          frames=_range_indices(base.frames, options.frame_range), floor=floor, blend=blend)


def footlock_action(obj: bpy.types.Object, options: FootlockOptions, context: EditContext) -> Steps:
    """Pin the feet in a copy of the action, assigned to ``obj`` (steps: read, core, write)."""
    require_armature(obj)
    _feet_ids(obj, options.feet)
    src = read.open_action(obj, context.resolve(options.action).action, context.scene)
    base = src.read()
    src.release()
    yield context.mark("read", 0.3)
    locked = _lock(obj, options, base)
    yield context.mark("core", 0.6)
    new = write.rewrite_changed(obj, base, locked.motion, f"{src.action.name}_footlock")
    context.mark("write", 0.9)
    edited = _edited_frames(base.frames, locked)
    at = quality.analysis_frames(float(base.frames[0]), float(base.frames[-1]), src.fps, edited)
    measured = quality.measure(obj, context.scene, src.action, new, at)
    context.mark("write", 1.0)
    details = _details(obj, options, base.frames, locked)
    return new_result(obj, new, [src.action], base.frames, base.motion.fps,
                      _message(src.action.name, new.name, details), details, measured,
                      list(base.warnings) + _warnings(details))


def _edited_frames(frames: np.ndarray, locked: core.FootlockResult) -> tuple[float, float] | None:
    spans = [s for foot in locked.contacts.spans for s in foot]
    if not spans:
        return None
    return float(frames[min(a for a, _ in spans)]), float(frames[max(b for _, b in spans)])


def _details(obj: bpy.types.Object, options: FootlockOptions, frames: np.ndarray,
             locked: core.FootlockResult) -> FootlockDetails:
    names = locked.motion.skeleton.names
    scale = _world_scale(obj)
    contacts = [{"foot": names[leg.lock_joint(options.lock_point)], "leg": [names[j] for j in leg.chain],
                 "spans": [[float(frames[a]), float(frames[b])] for a, b in spans]}
                for leg, spans in zip(locked.legs, locked.contacts.spans)]
    report = locked.report
    return FootlockDetails(options.lock_point, contacts, _floor_in_world(obj, locked.contacts.floor),
                           names[locked.pelvis], report.pelvis_drop * scale, report.dropped_frames,
                           [[float(frames[a]), float(frames[b])] for a, b in report.unreached_spans])


def _message(source: str, new: str, details: FootlockDetails) -> str:
    counts = ", ".join(f"{c['foot']} {len(c['spans'])}" for c in details.contacts)
    spans = sum(len(c["spans"]) for c in details.contacts)
    return f"Locked the feet of {source} as {new}: {spans} contacts pinned ({counts})"


def _warnings(details: FootlockDetails) -> list[str]:
    out = []
    if details.dropped_frames:
        out.append(f"the pelvis ({details.pelvis}) dropped by up to {details.pelvis_drop_m * 100:.1f} cm on "
                   f"{details.dropped_frames} frames so that the legs reach their pins")
    if details.unreached:
        shown = ", ".join(f"{a:g}-{b:g}" for a, b in details.unreached[:5])
        more = f" and {len(details.unreached) - 5} more" if len(details.unreached) > 5 else ""
        out.append(f"a pinned foot stays out of reach on frames {shown}{more}")
    return out


# --------------------------------------------------------------------------- hooks (cheap, cached)

_LEGS: dict[tuple[Any, ...], str] = {}
_CONTACTS: dict[tuple[Any, ...], list | str] = {}


def _current_action(obj: bpy.types.Object, options: FootlockOptions) -> bpy.types.Action | None:
    if options.action:
        return bpy.data.actions.get(options.action)
    ad = obj.animation_data
    return ad.action if ad else None


def preflight(obj: bpy.types.Object, options: FootlockOptions) -> str | None:
    """Why no legs can be locked: an unknown --feet bone, no feet or no hip and knee above one (rest pose)."""
    key = (obj.data.as_pointer(), obj.data.name, len(obj.data.bones), options.feet,
           tuple(np.round(np.array(obj.matrix_world), 6).ravel()))
    if key not in _LEGS:
        _LEGS.clear()
        try:
            ids = _feet_ids(obj, options.feet)
            sk = skeleton_from_armature(obj)
            up, _ = armature_axes(obj)
            rest = fk.joint_positions(sk.rest_global[None])
            core.feet_and_legs(sk, rest, up, ids)
            _LEGS[key] = ""
        except InputError as exc:
            _LEGS[key] = str(exc)
    return _LEGS[key] or None


def _contact_counts(obj: bpy.types.Object, options: FootlockOptions) -> list | str | None:
    """[(foot, spans)] the edit would pin with these options, or why it cannot tell (cached: the panel draws
    often; reading a long take costs a fraction of a second)."""
    action = _current_action(obj, options)
    if action is None or preflight(obj, options):
        return None
    key = (obj.as_pointer(), action.as_pointer(), action.name, tuple(action.frame_range), options.feet,
           options.lock_point, options.floor, options.frame_range,
           tuple(np.round(np.array(obj.matrix_world), 6).ravel()))
    if key not in _CONTACTS:
        _CONTACTS.clear()
        try:
            src = read.open_action(obj, action, bpy.context.scene)
            base = src.read()
            src.release()
            up, _ = armature_axes(obj)
            floor = None if options.floor is None else _floor_in_armature(obj, options.floor)
            planned = core.plan(base.motion, options.lock_point, up=up, feet=_feet_ids(obj, options.feet),
                                frames=_range_indices(base.frames, options.frame_range), floor=floor)
            contacts = planned.contacts
            names = base.motion.skeleton.names
            _CONTACTS[key] = [(names[f], len(s)) for f, s in zip(contacts.feet, contacts.spans)]
        except InputError as exc:
            _CONTACTS[key] = str(exc)
    return _CONTACTS[key]


def unchanged(obj: bpy.types.Object, options: FootlockOptions) -> str | None:
    """Why the lock would change nothing: no contact found (with these feet, floor and range)."""
    counts = _contact_counts(obj, options)
    if isinstance(counts, list) and not any(n for _, n in counts):
        return "no foot contacts found: no foot is slow near the floor for 0.1 s or more (--floor, --range)"
    return None


def hints(obj: bpy.types.Object, options: FootlockOptions) -> tuple[Hint, ...]:
    """The contacts the edit would pin, per foot, before it runs."""
    counts = _contact_counts(obj, options)
    if counts is None:
        return ()
    if isinstance(counts, str):
        return (Hint(counts, None, "ERROR"),)
    return (Hint("Contacts: " + ", ".join(f"{foot} {n}" for foot, n in counts), None, "CON_KINEMATIC"),)


EDIT = Edit(core.SPEC, run=footlock_action, preflight=preflight, unchanged=unchanged, hints=hints)
