"""Mirror on Blender data: a copy of the action in which every bone plays its partner's motion reflected.

The action is read on its keys' grid, mirrored in the core (``core.edits.mirror``) and written as a
copy of the source with only the channels that changed rewritten (``write.rewrite_changed``): each
bone keyed in its own rotation mode, whatever its partner's (the core works on quaternions, so a
pair with an Euler bone and a quaternion bone converts exactly), every other curve bit-identical.
The bones' other curves (custom properties, B-Bone properties) are copied as they are, not swapped.

Warnings name the bones whose rest is not their partner's mirrored (their motion from the rest is
mirrored instead, so their positions are not the partner's reflected) and the bones whose names
look sided but have no partner (they mirror onto themselves, as centre bones).
"""
from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from ...core import fk
from ...core.edit import Details
from ...core.edits import mirror as core
from ...core.edits.mirror import MirrorOptions
from ...core.errors import InputError
from ...core.mirror import Pairing, pair_bones, partner_ids, reflection, rest_asymmetry, symmetric_chains
from .. import quality, read, write
from ..armature import require_armature
from .base import Edit, EditContext, EditResult, Hint, Steps, new_result

LISTED = 6          # names a warning lists before "and N more"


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
    got = src.read()
    src.release()
    yield context.mark("read", 0.3)
    pairs = pairing.as_dict()
    out = core.mirror(got.motion, options, pairs=pairs)
    asymmetric = rest_asymmetry(got.motion.skeleton, pairs, options.axis)
    yield context.mark("core", 0.6)
    new = write.rewrite_changed(obj, got, out, f"{src.action.name}_mirrored")
    context.mark("write", 0.9)
    measured = _quality(obj, context.scene, src.action, new, got, pairs, options.axis)
    context.mark("core", 1.0)
    return _result(obj, new, got, options, pairing, asymmetric, measured, list(src.warnings))


def bone_pairing(obj: bpy.types.Object, options: MirrorOptions) -> Pairing:
    """The armature's pairs (by name, and the options' map); an InputError when none is found."""
    pairing = pair_bones([b.name for b in obj.data.bones], options.bone_map)
    if not pairing.pairs:
        raise InputError(f"no left/right bone pairs in {obj.name!r} (names such as Arm.L/Arm.R, hand_l/hand_r, "
                         f"LeftArm/RightArm): give them with --map LEFT:RIGHT,...")
    return pairing


def _quality(obj: bpy.types.Object, scene: bpy.types.Scene, source: bpy.types.Action, new: bpy.types.Action,
             got: read.ActionRead, pairs: dict[str, str], axis: str) -> dict:
    """The common numbers, and ``mirror_error``: on the analysis grid, as Blender plays both actions, the
    largest distance (armature units) between a joint of the result and its partner's of the source
    reflected, over the joints whose rest and ancestors' rests are symmetric (exactly zero in theory)."""
    at = quality.analysis_frames(got.frame_start, got.frame_end, read.effective_fps(scene))
    report = quality.measure(obj, scene, source, new, at)
    a, b = quality.played_motion(obj, source, at), quality.played_motion(obj, new, at)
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


def _result(obj: bpy.types.Object, new: bpy.types.Action, got: read.ActionRead, options: MirrorOptions,
            pairing: Pairing, asymmetric: dict[str, float], measured: dict, warnings: list[str]) -> EditResult:
    message = (f"Mirrored {got.action.name} across {options.axis.upper()} as {new.name}: {len(pairing.pairs)} pairs, "
               f"{len(pairing.centre)} centre bones, {len(got.frames)} frames")
    if asymmetric:
        warnings.append(f"the rest pose is not symmetric across {options.axis.upper()} at {len(asymmetric)} bones "
                        f"({_listed(asymmetric)}): they take their partner's motion from its rest, so they are not "
                        f"where their partner was reflected")
    if pairing.unpaired:
        warnings.append(f"{len(pairing.unpaired)} bones look sided but have no partner ({_listed(pairing.unpaired)}): "
                        f"they mirror onto themselves; pair them with --map LEFT:RIGHT,...")
    details = MirrorDetails(options.axis, [list(p) for p in pairing.pairs], list(pairing.centre),
                            list(pairing.unpaired), {k: round(v, 9) for k, v in asymmetric.items()})
    return new_result(obj, new, [got.action], got.frames, got.motion.fps, message, details, measured, warnings)


def _listed(names: object) -> str:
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
