"""Mirror on Blender data: a copy of the action in which every bone plays its partner's motion reflected.

Where a bone and its ancestors have symmetric rests and it shares its partner's rotation mode and
animated components (the common case: Rigify, Mixamo, a symmetrized rig), it is mirrored curve by
curve, as Paste X-Flipped does on channels: the partner's F-curves copied with the components
across the plane negated, keys, handles, interpolation and sub-frame times kept, exact between
frames. Every other bone is read on the keys' grid, mirrored in the core (``core.edits.mirror``)
and rewritten there (``write.rewrite_changed``): keyed in its own rotation mode, whatever its
partner's (the core works on quaternions, so an Euler bone paired with a quaternion one converts
exactly). Every other curve of the copy stays bit-identical.
The bones' other curves (custom properties, B-Bone properties) are copied as they are, not swapped.

Warnings name the bones whose rest is not their partner's mirrored (their motion from the rest is
mirrored instead, so their positions are not the partner's reflected) and the bones whose names
look sided but have no partner (they mirror onto themselves, as centre bones).
"""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import bpy
import numpy as np

from ...core import fk
from ...core.edit import Details
from ...core.edits import mirror as core
from ...core.edits.mirror import MirrorOptions
from ...core.errors import InputError
from ...core.motion import Motion
from ...core.skeleton import Skeleton
from ...core.mirror import Pairing, pair_bones, partner_ids, reflection, rest_asymmetry, symmetric_chains
from .. import compat, quality, read, write
from ..armature import require_armature
from ..channels import rotation_prop
from .base import Edit, EditContext, EditResult, Hint, Steps, new_result

LISTED = 6          # names a warning lists before "and N more"
ERROR_FRAMES = 12   # frames the mirror's own error is measured at (Blender's evaluation, one call per key)


@dataclass(frozen=True)
class MirrorDetails(Details):
    """Mirror's own --json keys."""
    axis: str
    pairs: list[list[str]]          # [left, right] of every pair
    centre: list[str]               # the bones reflected onto themselves
    unpaired: list[str]             # centre bones whose names look sided: no partner found
    asymmetric: dict[str, float]    # bone -> how far its rest is from its partner's mirrored (units and radians)


def mirror_action(obj: bpy.types.Object, options: MirrorOptions, context: EditContext) -> Steps:
    """Mirror the options' action into a copy assigned to ``obj`` (steps: read, core, write)."""
    require_armature(obj)
    pairing = bone_pairing(obj, options)
    src = read.open_action(obj, context.resolve(options.action).action, context.scene)
    pairs = pairing.as_dict()
    sk = src.skeleton
    partners = partner_ids(sk, pairs)
    copied = curve_copies(src, sk, partners, symmetric_chains(sk, partners, options.axis))
    grid = src.grid()
    name = f"{src.action.name}_mirrored"
    solved = len(copied) < sk.n_joints          # some bones are sampled and solved, not copied
    got = src.read(grid) if solved else None
    yield context.mark("read", 0.3)
    out = _keep(core.mirror(got.motion, options, pairs=pairs), got.motion, [sk.index(b) for b in copied]) \
        if got is not None else None            # the copied bones' curves are written curve by curve below
    asymmetric = rest_asymmetry(sk, pairs, options.axis)
    yield context.mark("core", 0.6)
    with write.undo_on_failure(obj):
        new = write.rewrite_changed(obj, got, out, name) if got is not None and out is not None else \
            write.copy_action_for(obj, src.action, name)[0]
        _write_copies(obj, new, copied)
    src.release()
    context.mark("write", 0.9)
    measured = _quality(obj, context.scene, src.action, new, grid, pairs, options.axis)
    context.mark("core", 1.0)
    return _result(obj, new, src, grid, options, pairing, asymmetric, measured)


# What a key holds besides its frame and value, copied as it is (``co`` and the handles carry the value).
KEY_VECTORS = ("co", "handle_left", "handle_right")
KEY_ENUMS = ("interpolation", "handle_left_type", "handle_right_type", "easing", "type")
KEY_FLOATS = ("back", "amplitude", "period")
_INTERPOLATION = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items
BEZIER = _INTERPOLATION["BEZIER"].value      # CONSTANT 0, LINEAR 1, BEZIER 2; the easing types come after
# Paste X-Flipped on a bone's own channels: its basis conjugated by T = diag(-1, 1, 1), per component.
SIGNS = {"location": (-1.0, 1.0, 1.0), "rotation_quaternion": (1.0, 1.0, -1.0, -1.0),
         "rotation_axis_angle": (1.0, 1.0, -1.0, -1.0), "rotation_euler": (1.0, -1.0, -1.0), "scale": (1.0, 1.0, 1.0)}


@dataclass(frozen=True)
class CurveCopy:
    """One F-curve of the result: the partner's source curve, its values (and handles) times ``sign``."""
    source: bpy.types.FCurve
    bone: str
    prop: str
    index: int
    sign: float
    keys: np.ndarray        # (K, 2) float32: the source curve's keys as the read stored them (frame, value)


def curve_copies(src: read.ActionSource, sk: Skeleton, partners: np.ndarray,
                 symmetric: np.ndarray) -> dict[str, list[CurveCopy]]:
    """{bone: its new curves} for the bones mirrored curve by curve: a symmetric chain (``basis_k =
    T basis_j T``), the partner in the same rotation mode, both animating the same channel components,
    without F-curve modifiers. Their keys, handles, interpolation and sub-frame times are the partner's,
    exact between frames too, and no rotation is converted. The other bones are sampled and solved."""
    played: dict[str, dict[tuple[str, int], bpy.types.FCurve]] = {}
    keys: dict[bpy.types.FCurve, np.ndarray] = {}
    for c in src.curves:
        if c.prop in ("location", "scale", rotation_prop(src.modes[c.bone])):
            played.setdefault(c.bone, {})[(c.prop, c.index)] = c.fcurve
            keys[c.fcurve] = c.co
    out = {}
    for k in np.flatnonzero(symmetric):
        bone, other = sk.names[k], sk.names[int(partners[k])]
        mine, theirs = played.get(bone, {}), played.get(other, {})
        if (src.modes[bone] != src.modes[other] or set(mine) != set(theirs)
                or any(len(fc.modifiers) for fc in list(mine.values()) + list(theirs.values()))
                or not _unkeyed_mirror(src.obj, bone, other, src.modes[bone], set(mine))):
            continue
        out[bone] = [CurveCopy(fc, bone, prop, index, SIGNS[prop][index], keys[fc])
                     for (prop, index), fc in theirs.items()]
    return out


def _unkeyed_mirror(obj: bpy.types.Object, bone: str, other: str, mode: str, keyed: set) -> bool:
    """Whether the components without curves hold mirrored values (the pose bones' own, as playback
    reads them): else the bone is solved, which keys them (Paste X-Flipped would swap them too)."""
    a, b = obj.pose.bones[bone], obj.pose.bones[other]
    for prop in ("location", rotation_prop(mode), "scale"):
        mine, theirs = np.array(getattr(a, prop), float), np.array(getattr(b, prop), float)
        for i, sign in enumerate(SIGNS[prop]):
            if (prop, i) not in keyed and abs(mine[i] - sign * theirs[i]) > 1e-6:
                return False
    return True


def _keep(out: Motion, source: Motion, joints: list[int]) -> Motion:
    """``out`` with the source's channels at ``joints`` (so ``rewrite_changed`` leaves their curves)."""
    rotations, locations, scales = np.array(out.rotations), np.array(out.locations), np.array(out.scales)
    rotations[:, joints], locations[:, joints], scales[:, joints] = (source.rotations[:, joints],
                                                                   source.locations[:, joints],
                                                                   source.scales[:, joints])
    return Motion(out.skeleton, out.fps, rotations, locations, scales, out.start_time)


def _write_copies(obj: bpy.types.Object, action: bpy.types.Action, copied: dict[str, list[CurveCopy]]) -> None:
    """Replace each copied bone's curves in ``action`` by its partner's source curves, flipped."""
    container = compat.channels_for(obj, action)
    if container is None:       # the copy of an action with the bones' curves has their slot's channels
        raise InputError(f"action {action.name!r} holds no curves for {obj.name!r}")
    for bone, copies in copied.items():
        paths = {c.prop: obj.pose.bones[bone].path_from_id(c.prop) for c in copies}
        own = [container.fcurves.find(paths[c.prop], index=c.index) for c in copies]
        if all(fc is not None and len(fc.keyframe_points) == len(c.source.keyframe_points) and not len(fc.modifiers)
               for fc, c in zip(own, copies)):
            for fc, c in zip(own, copies):      # as many keys (mocap, a symmetric rig's keying): values in place
                _copy_keys(c, fc, in_place=True)
            continue
        write.remove_channel_curves(container, bone, set(paths))
        for c in copies:
            _copy_curve(container, c, paths[c.prop])


def _copy_curve(container: compat.Container, c: CurveCopy, path: str) -> None:
    fc = compat.new_fcurve(container, path, c.index, c.bone)
    fc.keyframe_points.add(len(c.source.keyframe_points))
    _copy_keys(c, fc)


def _copy_keys(c: CurveCopy, fc: bpy.types.FCurve, in_place: bool = False) -> None:
    """The source curve's keys into ``fc``'s (as many), values and handles times the sign. In place, where
    both curves' keys interpolate alike and not by Bezier or easing (mocap), only the keys are set."""
    src, dst = c.source.keyframe_points, fc.keyframe_points
    n = len(src)
    fc.extrapolation = c.source.extrapolation
    raw = np.empty(n, np.uint8)           # the enums' raw storage (write.KeyWriter does the same)
    src.foreach_get("interpolation", raw)
    bezier, easing = bool((raw == BEZIER).any()), bool((raw > BEZIER).any())
    if in_place and not bezier and not easing and len(c.keys) == n:
        mine = np.empty(n, np.uint8)
        dst.foreach_get("interpolation", mine)
        if np.array_equal(raw, mine):
            co = np.array(c.keys, np.float32).ravel()
            co[1::2] *= c.sign
            dst.foreach_set("co", co)
            return
    # Handles shape only Bezier segments, easing and its amounts only the easing ones (BACK, ELASTIC, ...):
    # a LINEAR mocap curve needs its keys and interpolation alone.
    vectors = KEY_VECTORS if bezier else KEY_VECTORS[:1]
    enums = KEY_ENUMS if easing else KEY_ENUMS[:3] + KEY_ENUMS[4:] if bezier else KEY_ENUMS[:1] + KEY_ENUMS[4:]
    vec = np.empty(2 * n, np.float32)
    for attr in vectors:
        src.foreach_get(attr, vec)
        if c.sign != 1.0:
            vec[1::2] *= c.sign
        dst.foreach_set(attr, vec)
    for attr in enums:
        src.foreach_get(attr, raw)
        dst.foreach_set(attr, raw)
    values = np.empty(n, np.float32)
    for attr in KEY_FLOATS if easing else ():
        src.foreach_get(attr, values)
        dst.foreach_set(attr, values)


def bone_pairing(obj: bpy.types.Object, options: MirrorOptions) -> Pairing:
    """The armature's pairs (by name, and the options' map); an InputError when none is found."""
    pairing = pair_bones([b.name for b in obj.data.bones], options.bone_map)
    if not pairing.pairs:
        raise InputError(f"no left/right bone pairs in {obj.name!r} (names such as Arm.L/Arm.R, hand_l/hand_r, "
                         f"LeftArm/RightArm): give them with --map LEFT:RIGHT,...")
    return pairing


def _quality(obj: bpy.types.Object, scene: bpy.types.Scene, source: bpy.types.Action, new: bpy.types.Action,
             grid: np.ndarray, pairs: dict[str, str], axis: str) -> dict:
    """The common numbers, and ``mirror_error``: at ``ERROR_FRAMES`` frames of the analysis grid, as Blender
    plays both actions (``FCurve.evaluate``), the
    largest distance (armature units) between a joint of the result and its partner's of the source
    reflected, over the joints whose rest and ancestors' rests are symmetric (exactly zero in theory)."""
    at = quality.analysis_frames(float(grid[0]), float(grid[-1]), read.effective_fps(scene))
    report = quality.measure(obj, scene, source, new, at)
    few = at[np.unique(np.linspace(0, len(at) - 1, min(len(at), ERROR_FRAMES)).round().astype(int))]
    a, b = quality.played_motion(obj, source, few), quality.played_motion(obj, new, few)
    sk = a.skeleton
    partners = partner_ids(sk, pairs)
    checked = symmetric_chains(sk, partners, axis)
    pa = fk.local2global(sk, a.rotations, a.locations, a.scales)[..., :3, 3]
    pb = fk.local2global(sk, b.rotations, b.locations, b.scales)[..., :3, 3]
    s = reflection(axis)[:3, :3]
    err = np.linalg.norm(pb[:, checked] - (pa[:, partners] @ s)[:, checked], axis=-1)
    report["mirror_error"] = {"position_max": float(err.max(initial=0.0)), "joints_checked": int(checked.sum()),
                              "size": float(sk.size())}
    return report


def _result(obj: bpy.types.Object, new: bpy.types.Action, src: read.ActionSource, grid: np.ndarray,
            options: MirrorOptions, pairing: Pairing, asymmetric: dict[str, float], measured: dict) -> EditResult:
    message = (f"Mirrored {src.action.name} across {options.axis.upper()} as {new.name}: {len(pairing.pairs)} pairs, "
               f"{len(pairing.centre)} centre bones, {len(grid)} frames")
    warnings = list(src.warnings)
    if asymmetric:
        warnings.append(f"the rest pose is not symmetric across {options.axis.upper()} at {len(asymmetric)} bones "
                        f"({_listed(asymmetric)}): they take their partner's motion from its rest, so they are not "
                        f"where their partner was reflected")
    if pairing.unpaired:
        warnings.append(f"{len(pairing.unpaired)} bones look sided but have no partner ({_listed(pairing.unpaired)}): "
                        f"they mirror onto themselves; pair them with --map LEFT:RIGHT,...")
    details = MirrorDetails(options.axis, [list(p) for p in pairing.pairs], list(pairing.centre),
                            list(pairing.unpaired), {k: round(v, 9) for k, v in asymmetric.items()})
    return new_result(obj, new, [src.action], grid, src.grid_fps(grid), message, details, measured, warnings)


def _listed(names: Iterable[str]) -> str:
    names = list(names)     # a dict gives its keys
    more = f" and {len(names) - LISTED} more" if len(names) > LISTED else ""
    return ", ".join(names[:LISTED]) + more


def preflight(obj: bpy.types.Object, options: MirrorOptions) -> str | None:
    """Why the mirror cannot run: no pairs found, or a map naming bones the armature lacks."""
    if obj is None or obj.type != "ARMATURE":
        return None             # the generic checks name it
    try:
        bone_pairing(obj, options)
    except InputError as exc:
        return str(exc)
    return None


def hints(obj: bpy.types.Object, options: MirrorOptions) -> tuple[Hint, ...]:
    """Under the map: how many pairs and centre bones it gives, and the names with no partner."""
    if obj is None or obj.type != "ARMATURE":
        return ()
    try:
        pairing = bone_pairing(obj, options)
    except InputError as exc:
        return (Hint(str(exc), "bone_map", "ERROR"),)
    out = [Hint(f"{len(pairing.pairs)} pairs, {len(pairing.centre)} centre bones", "bone_map", "MOD_MIRROR")]
    if pairing.unpaired:
        out.append(Hint(f"No partner: {_listed(pairing.unpaired)}", "bone_map", "ERROR"))
    return tuple(out)


EDIT = Edit(core.SPEC, run=mirror_action, preflight=preflight, hints=hints)
