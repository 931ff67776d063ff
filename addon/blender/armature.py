"""Armature objects: the check that one is usable (and that an edit's result on it sticks), its core
Skeleton, the name that tells same-named ones apart, picking one, and the armature an action belongs to."""
from __future__ import annotations

import re
from collections.abc import Iterable

import bpy
import numpy as np

from ..core import Skeleton
from ..core.errors import InputError
from . import compat


def metres_per_unit(obj: bpy.types.Object) -> float:
    """World metres per armature unit (the object's mean scale; Mixamo's 0.01 gives 0.01)."""
    return float(np.cbrt(abs(np.linalg.det(np.array(obj.matrix_world)[:3, :3]))))


def not_an_armature(obj: bpy.types.Object) -> InputError:
    """The error for an object that is not an armature, naming what it is ("it is an empty")."""
    kind = obj.type.lower().replace("_", " ")
    return InputError(f"{obj.name!r} is not an armature (it is {'an' if kind[0] in 'aeiou' else 'a'} {kind})")


def require_armature(obj: bpy.types.Object | None) -> bpy.types.Object:
    """``obj``, checked to be an armature object with bones (else an InputError)."""
    if obj is None:
        raise InputError("no object given: select an armature")
    if obj.type != "ARMATURE":
        raise not_an_armature(obj)
    if len(obj.data.bones) == 0:
        raise InputError(f"armature {obj.name!r} has no bones")
    return obj


def edit_problem(obj: bpy.types.Object) -> str | None:
    """Why a new action assigned to ``obj`` would not be what the saved file plays, or None.

    * Linked from a library: the assignment happens in memory, but the file saves only the link,
      so after reloading the object plays the library's action again (at the new scene rate, if
      the edit changed it). A library override (editable or system) saves its ``animation_data``
      assignment and its slot, so overrides are edited like local objects.
    * NLA tweak mode: ``animation_data.action`` is the tweaked strip's action and read-only.
    """
    if obj.library is not None:
        return (f"armature {obj.name!r} is linked from {obj.library.filepath}: make it local "
                "(Object > Relations > Make Local) or add a library override (Object > Library Override > Make) "
                "first")
    ad = obj.animation_data
    if ad is not None and ad.use_tweak_mode:
        strip = tweaked_strip(obj)
        what = f" (editing strip {strip[1].name!r} of track {strip[0].name!r})" if strip else ""
        return f"armature {obj.name!r} is in NLA tweak mode{what}: exit tweak mode first (Tab in the NLA editor)"
    return None


def require_editable(obj: bpy.types.Object) -> bpy.types.Object:
    """``obj``, checked to be an armature whose new action will stick (``edit_problem``; else an InputError)."""
    require_armature(obj)
    why = edit_problem(obj)
    if why is not None:
        raise InputError(why)
    return obj


def tweaked_strip(obj: bpy.types.Object) -> tuple[bpy.types.NlaTrack, bpy.types.NlaStrip] | None:
    """(track, strip) whose action NLA tweak mode is editing, or None (not in tweak mode, or not found)."""
    ad = obj.animation_data
    if ad is None or not ad.use_tweak_mode or ad.action is None:
        return None
    active = ad.nla_tracks.active
    for track in sorted(ad.nla_tracks, key=lambda t: t != active):     # the active track first
        for strip in track.strips:
            if strip.action == ad.action and (strip.active or strip.select or track == active):
                return track, strip
    return None


def nla_actions(obj: bpy.types.Object) -> list[bpy.types.Action]:
    """The actions of the object's unmuted NLA strips, each once, in track order."""
    ad = obj.animation_data
    out = []
    for track in (ad.nla_tracks if ad is not None else ()):
        if track.mute:
            continue
        for strip in track.strips:
            if not strip.mute and strip.action is not None and strip.action not in out:
                out.append(strip.action)
    return out


def no_action_message(obj: bpy.types.Object) -> str:
    """The error for an armature without an active action; when its motion is in NLA strips, says so."""
    in_strips = nla_actions(obj)
    if in_strips:
        names = ", ".join(a.name_full for a in in_strips[:5]) + (", ..." if len(in_strips) > 5 else "")
        return (f"armature {obj.name!r} has no active action: its motion is in NLA strips ({names}); choose "
                "one of their actions, or bake the NLA into one action first (Pose > Animation > Bake Action)")
    return f"armature {obj.name!r} has no action: assign one or choose one"


def origin(idb: bpy.types.ID) -> str | None:
    """Where a linked or overridden ID comes from ("linked from //lib.blend", "library override from
    //lib.blend"), or None for a local one."""
    if idb.library is not None:
        return f"linked from {idb.library.filepath}"
    override = idb.override_library
    if override is not None:
        ref = override.reference
        lib = ref.library if ref is not None else None
        return f"library override from {lib.filepath}" if lib is not None else "library override"
    return None


def label(idb: bpy.types.ID) -> str:
    """A name that tells same-named IDs apart: ``Hero``, ``Hero [lib.blend] (linked from //lib.blend)``,
    ``Hero (library override from //lib.blend)``; the part before " (" is what ``find_object`` takes."""
    note = origin(idb)
    return idb.name_full + (f" ({note})" if note else "")


def find_object(name: str) -> bpy.types.Object | None:
    """The object called ``name``: a local one (or override) first, else a linked one by its full name
    (``Hero [lib.blend]``, as ``label`` shows it)."""
    ob = bpy.data.objects.get(name)
    if ob is not None:
        return ob
    return next((o for o in bpy.data.objects if o.name_full == name), None)


def pick_armature(name: str | None, armatures: Iterable[bpy.types.Object]) -> bpy.types.Object:
    """The armature object ``name``, or the only one of ``armatures`` (else an InputError).

    A linked armature that a library override in the file stands in for is not a candidate for
    the automatic choice (it cannot be edited, and the override is what the scene shows).
    """
    if name is not None:
        ob = find_object(name)
        if ob is None:
            raise InputError(f"no object named {name!r}")
        if ob.type != "ARMATURE":
            raise not_an_armature(ob)
        return ob
    arms = list(armatures)
    if not arms:
        raise InputError("the file has no armature")
    replaced = overridden_references(arms)
    candidates = [o for o in arms if o not in replaced]
    if len(candidates) == 1:
        return candidates[0]
    listed = ", ".join(label(o) for o in arms)
    linked = " (a linked one as 'NAME [LIBRARY]')" if any(o.library is not None for o in arms) else ""
    raise InputError(f"the file has {len(arms)} armatures ({listed}): choose one with --armature{linked}")


def overridden_references(objects: Iterable[bpy.types.Object]) -> set[bpy.types.Object]:
    """The linked objects that library overrides among ``objects`` stand in for."""
    return {o.override_library.reference for o in objects
            if o.override_library is not None and o.override_library.reference is not None}


def skeleton_from_armature(obj: bpy.types.Object) -> Skeleton:
    """The armature's rest skeleton in armature space (bones' ``matrix_local``)."""
    require_armature(obj)
    bones = list(obj.data.bones)
    names = [b.name for b in bones]
    parents = [b.parent.name if b.parent else None for b in bones]
    rest = np.array([np.array(b.matrix_local) for b in bones], dtype=np.float64)
    return Skeleton.from_rest_global(
        names, parents, rest,
        inherit_rotation=[b.use_inherit_rotation for b in bones],
        inherit_scale=[b.inherit_scale for b in bones],
        local_location=[b.use_local_location for b in bones],
        connected=[b.use_connect for b in bones],
    )


def owner_armature(action: bpy.types.Action, default: bpy.types.Object | None,
                   candidates: Iterable[bpy.types.Object] | None = None) -> bpy.types.Object | None:
    """The armature an action belongs to (its rest pose defines the rotations).

    An armature playing it; else (4.4+) the armature its object slot is named after, looked
    for among ``candidates`` (e.g. the objects just appended with it, which Blender may have
    renamed ``Name.001``) or, without candidates, the file's objects; else ``default``.
    """
    pool = list(bpy.data.objects) if candidates is None else list(candidates)
    replaced = overridden_references(pool)      # an override's linked original: the override stands in
    users = [o for o in pool if o.type == "ARMATURE" and o.animation_data and o.animation_data.action == action]
    if users:
        return default if default in users else ([o for o in users if o not in replaced] or users)[0]
    if compat.HAS_SLOTS:
        for slot in action.slots:
            if not slot.identifier.startswith("OB") or slot.identifier == "OBSlot":
                continue
            named = [o for o in pool if o.type == "ARMATURE" and o != default and o not in replaced
                     and _DUPLICATE_SUFFIX.sub("", o.name) == slot.identifier[2:]]
            if named:
                return named[0]
    return default


_DUPLICATE_SUFFIX = re.compile(r"\.\d{3}$")    # Blender's "Name.001" for a second ID of one name


WORLD_UP = np.array([0.0, 0.0, 1.0])
WORLD_FORWARD = np.array([0.0, -1.0, 0.0])   # Blender characters face -Y


def require_not_flat(obj: bpy.types.Object) -> bpy.types.Object:
    """``obj``, checked to have a world matrix that keeps three dimensions (else an InputError): an
    armature scaled to zero on an axis has no up or forward in its space, nor a height to find legs by."""
    m = np.array(obj.matrix_world)[:3, :3]
    lengths = np.linalg.norm(m, axis=0)
    if not np.all(np.isfinite(m)) or abs(np.linalg.det(m)) <= 1e-12 * max(float(lengths.max()), 1e-30) ** 3:
        scale = ", ".join(f"{x:g}" for x in obj.matrix_world.to_scale())
        raise InputError(f"armature {obj.name!r} is flattened: its world matrix scales an axis to zero "
                         f"(scale {scale}); give it a scale that is not zero on any axis")
    return obj


def armature_axes(obj: bpy.types.Object) -> tuple:
    """(up, forward) unit vectors in the armature's space: the world's +Z and -Y through the object's
    matrix, so a Y-up (FBX, Mixamo) armature's up is its +Y."""
    require_not_flat(obj)
    inv = np.linalg.inv(np.array(obj.matrix_world)[:3, :3])
    up = inv @ WORLD_UP
    forward = inv @ WORLD_FORWARD
    up /= np.linalg.norm(up)
    forward = forward - (forward @ up) * up
    return up, forward / np.linalg.norm(forward)
