"""A whole motion mirrored left to right: each joint plays its partner's motion reflected.

The reflection ``S`` flips one skeleton axis (``x``: the X = 0 plane, the symmetry plane of
Blender characters, Z-up or Y-up alike). Joint k's partner j (``pairs``; centre joints are
their own partner) gives k its skeleton-space pose

    G'_k = S G_j S @ (S B_j S)^-1 @ B_k

with B the rest transforms, that is ``G'_k B_k^-1 = S (G_j B_j^-1) S``: the partner's motion *from
its rest* reflected onto k's own rest (so the rest pose mirrors to the rest pose whatever the
rest is). ``S M S`` of a rotation is a rotation, so every pose stays proper.

A rest is symmetric when ``B_k = S B_j T``, ``T = diag(-1, 1, 1)`` the bone's own X axis flipped:
the mirrored bone points along the reflected one with its roll negated, as Blender's Symmetrize
makes it (across X, ``T = S``). There ``G'_k = S G_j T``, and where a joint and all its
ancestors have symmetric rests the partner's channels are simply reflected:
``basis_k = T basis_j T`` (the quaternion's y and z negated, the location's x, the scale kept),
whatever the plane, exact under every inheritance option and non-uniform scale, and what
Blender's Paste X-Flipped writes. Elsewhere the channels are solved
joint by joint in parent-first order from the mirrored poses of the parents: rotations through
``orientation.basis_for_world``, locations where the joint has them (not connected) from the
head's mirrored position; scales are the partner's. Mirroring twice gives the motion back.
"""
from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from . import fk
from .errors import InputError
from . import transforms as tf
from .motion import Motion
from .orientation import basis_for_world, rest_rotations, world_rotations_of_poses
from .skeleton import Skeleton
from .transforms import Matrix4

AXES = {"x": 0, "y": 1, "z": 2}


def reflection(axis: str) -> Matrix4:
    """The 4x4 reflection that negates skeleton axis ``axis`` ('x', 'y' or 'z')."""
    s = np.eye(4)
    s[AXES[axis], AXES[axis]] = -1.0
    return s


def partner_ids(skeleton: Skeleton, pairs: Mapping[str, str]) -> np.ndarray:
    """(J,) the joint whose motion each joint takes: ``pairs`` both ways, every other joint itself."""
    out = np.arange(skeleton.n_joints)
    for a, b in pairs.items():
        ia, ib = skeleton.index(a), skeleton.index(b)
        out[ia], out[ib] = ib, ia
    return out


def mirrored_poses(skeleton: Skeleton, poses: Matrix4, partners: np.ndarray, axis: str = "x") -> Matrix4:
    """(F, J, 4, 4) skeleton-space poses reflected onto the partners (the formula of the module docstring)."""
    s = reflection(axis)
    rest = skeleton.rest_global
    mirrored_rest = s @ rest[partners] @ s
    correction = np.linalg.solve(mirrored_rest, rest)            # (S B_j S)^-1 B_k, identity on a symmetric rest
    return s @ poses[:, partners] @ s @ correction


def mirror_motion(motion: Motion, pairs: Mapping[str, str], axis: str = "x") -> Motion:
    """``motion`` mirrored (see the module docstring); ``pairs`` maps left joint names to right ones."""
    sk = motion.skeleton
    partners = partner_ids(sk, pairs)
    symmetric = symmetric_chains(sk, partners, axis)
    # On a symmetric chain basis_k = T basis_j T with T the bones' own X reflection (whatever the
    # plane: a mirrored bone's roll is negated, its X axis flips): y and z of the quaternion, x of the location.
    rotations = motion.rotations[:, partners] * np.array([1.0, 1.0, -1.0, -1.0])
    locations = np.array(motion.locations[:, partners])
    locations[..., 0] *= -1.0
    closed = ~symmetric & _conjugation_applies(sk, partners)
    for k in np.flatnonzero(closed):
        rotations[:, k], locations[:, k] = _conjugated(sk, k, int(partners[k]), motion, axis)
    solved = ~symmetric & ~closed
    if not solved.any():
        return Motion(sk, motion.fps, rotations, locations, np.array(motion.scales[:, partners]), motion.start_time)
    poses = fk.local2global(sk, motion.rotations, motion.locations, motion.scales)
    want = mirrored_poses(sk, poses, partners, axis)
    rest = rest_rotations(sk)
    world = world_rotations_of_poses(want, rest)
    for k in np.flatnonzero(solved):                           # parents first: their poses are final
        parent = int(sk.parents[k])
        parent_pose = want[:, parent] if parent >= 0 else None
        q = basis_for_world(sk, k, parent_pose, world[:, k], rest[k])
        rotations[:, k] = tf.quat_toward(q, motion.rotations[:, partners[k]])
        if not sk.connected[k]:
            locations[:, k] = fk.location_for_head(sk, k, parent_pose, want[:, k, :3, 3])
    return Motion(sk, motion.fps, rotations, locations, np.array(motion.scales[:, partners]), motion.start_time)


def _conjugation_applies(skeleton: Skeleton, partners: np.ndarray) -> np.ndarray:
    """(J,) bool: the joint and its partner inherit by default and hang from partner parents (or are both
    roots), so that its mirrored basis is its partner's conjugated by a constant (``_conjugated``)."""
    default = skeleton.inherit_rotation & skeleton.local_location & np.array(
        [m == "FULL" for m in skeleton.inherit_scale], bool)
    parents = skeleton.parents
    out = np.zeros(skeleton.n_joints, bool)
    for k in range(skeleton.n_joints):
        j, pk = int(partners[k]), int(parents[k])
        pj = int(parents[j])
        out[k] = default[k] and default[j] and ((pk < 0 and pj < 0) or (pk >= 0 and pj >= 0 and partners[pk] == pj))
    return out


def _conjugated(skeleton: Skeleton, k: int, j: int, motion: Motion, axis: str) -> tuple[np.ndarray, np.ndarray]:
    """Joint k's mirrored (rotations (F, 4), locations (F, 3)) from its partner j's channels.

    With default inheritance a joint's motion from its rest, ``M = G B^-1``, is its parent's times
    ``B basis B^-1``; mirrored parents (``M'_p = S M_pj S``) then give ``basis_k = C basis_j C^-1``
    with ``C = B_k^-1 S B_j`` a constant: no FK and no solve. ``C``'s rotation part is improper,
    ``A = R_a T``, so the rotation is the partner's reflected (``T``: y and z negated) and turned by
    ``R_a``; the location is ``A t + c - (A R Sc A^-1) c``, exact with the partner's scale too where
    it is uniform (a non-uniform scale along turned axes has no exact mirror: the partner's is kept).
    A partner without location keeps k at its rest head (zero location): on heads that are not each
    other's mirror this is where the exact mirror would slide the bone by their difference.
    """
    rest = skeleton.rest_global
    c = np.linalg.solve(rest[k], reflection(axis) @ rest[j])
    a, shift = c[:3, :3], c[:3, 3]
    q_a = tf.polar_to_quat(a @ reflection("x")[:3, :3])
    q_j = motion.rotations[:, j]
    q = tf.quat_multiply(tf.quat_multiply(q_a, q_j * np.array([1.0, 1.0, -1.0, -1.0])), tf.quat_conjugate(q_a))
    t_j = motion.locations[:, j]
    if not t_j.any():
        return q, np.zeros_like(t_j)       # an unlocated partner: k stays on its rest head (heads that are not
                                           # mirrored would otherwise make every bone slide by their offset)
    basis = tf.quat_to_matrix(tf.quat_normalize(q_j)) * motion.scales[:, j][:, None, :]      # R Sc
    turned = a @ basis @ np.linalg.inv(a)
    location = t_j @ a.T + shift - turned @ shift
    return q, location              # conjugation keeps the partner's signs: continuous where it is


def symmetric_chains(skeleton: Skeleton, partners: np.ndarray, axis: str = "x") -> np.ndarray:
    """(J,) bool: the joint's rest is its partner's reflected (``B_k = S B_j T``, see ``_rest_mismatch``), and so
    are its ancestors'."""
    own = _rest_mismatch(skeleton, partners, axis) <= _tolerance(skeleton)
    out = own.copy()
    for k in range(skeleton.n_joints):                         # parent-first order
        p = skeleton.parents[k]
        out[k] = own[k] and (p < 0 or out[p])
    return out


def rest_asymmetry(skeleton: Skeleton, pairs: Mapping[str, str], axis: str = "x") -> dict[str, float]:
    """Joints whose rest is not the mirror of their partner's: name -> how far off (the largest
    difference of the 4x4 rest matrices, in the skeleton's length units and radians alike)."""
    off = _rest_mismatch(skeleton, partner_ids(skeleton, pairs), axis)
    return {skeleton.names[k]: float(off[k]) for k in np.flatnonzero(off > _tolerance(skeleton))}


def _rest_mismatch(skeleton: Skeleton, partners: np.ndarray, axis: str) -> np.ndarray:
    """(J,) the largest entry of ``S B_j T - B_k``: how far each joint's rest is from its partner's mirrored,
    ``T`` the bone's own X reflection (a mirrored bone points where the reflected one does, its roll
    negated, as Blender's Symmetrize makes it; ``T = S`` across X)."""
    s = reflection(axis)
    rest = skeleton.rest_global
    return np.abs(s @ rest[partners] @ reflection("x") - rest).max(axis=(-2, -1))


def _tolerance(skeleton: Skeleton) -> float:
    """Rest matrices from importers are off by about 1e-5: a mirror closer than this is symmetric."""
    return max(1e-4 * skeleton.size(), 1e-6)


# Bone names: which bone is whose partner ------------------------------------------------------------

_SEPARATORS = "._- "
_SIDE_TOKENS = {"l": "r", "r": "l", "L": "R", "R": "L", "left": "right", "right": "left", "Left": "Right",
                "Right": "Left", "LEFT": "RIGHT", "RIGHT": "LEFT"}


def blender_flip_name(name: str, strip_digits: bool = False) -> str:
    """``bpy.utils.flip_name`` in pure Python (Blender's ``BLI_string_flip_side_name``, line for line):
    a separator and l/r/L/R at the end or the start (``Arm.L``, ``l_arm``), else Left/Right (any case)
    as the first or the last word (``LeftArm``, ``hand_right``); a ``.001`` number is kept. Names
    shorter than 3 characters (``.L``) and Left/Right alone stay."""
    if len(name) < 3:
        return name
    number = ""
    if name[-1].isdigit():
        dot = name.rfind(".")
        if dot >= 0 and dot + 1 < len(name) and name[dot + 1].isdigit():
            number, name = ("" if strip_digits else name[dot:]), name[:dot]
    n = len(name)
    if n > 1 and name[-2] in _SEPARATORS and name[-1] in "lrLR":
        return name[:-1] + _SIDE_TOKENS[name[-1]] + number
    if n > 1 and name[1] in _SEPARATORS and name[0] in "lrLR":
        return _SIDE_TOKENS[name[0]] + name[1:] + number
    if n > 5:
        for word, other in (("right", "left"), ("left", "right")):
            at = name.lower().find(word)       # the first occurrence, as strcasestr
            if at == 0 or (at >= 0 and at == n - len(word)):
                found = name[at:at + len(word)]
                swap = other if found[0].islower() else other.upper() if found[1].isupper() else other.title()
                return name[:at] + swap + name[at + len(word):] + number
    return name + number


def flip_name(name: str) -> str:
    """The name of ``name``'s partner on the other side (``name`` itself when it names no side).

    Blender's rule (``blender_flip_name``), and two more that real rigs use: a namespace before
    a colon is kept (``mixamorig:LeftArm`` -> ``mixamorig:RightArm``, which Blender's leaves), and
    a side word between separators inside the name (``Bip01_L_Thigh``, ``CC_Base_L_Thigh``,
    ``Hand_L_end``)."""
    space, colon, base = name.rpartition(":")
    flipped = blender_flip_name(base)
    if flipped == base:
        parts = re.split(r"([._\- ])", base)
        for i in range(2, len(parts) - 2, 2):      # inner words only: the first and last are Blender's
            if parts[i] in _SIDE_TOKENS:
                flipped = "".join(parts[:i] + [_SIDE_TOKENS[parts[i]]] + parts[i + 1:])
                break
    return space + colon + flipped


def side_of(name: str) -> str | None:
    """'left', 'right' or None: the side ``name`` names, by the word ``flip_name`` swaps."""
    other = flip_name(name)
    if other == name:
        return None
    at = next(i for i, (a, b) in enumerate(zip(name, other)) if a != b)
    return "left" if name[at] in "lL" else "right"


def looks_sided(name: str) -> bool:
    """Whether ``name`` names a side as a word of its own, not inside a word (``Leftover``,
    ``Bright`` and ``Alright`` flip under Blender's rule but name no side)."""
    if flip_name(name) == name:
        return False
    base = name.rpartition(":")[2]
    base = re.sub(r"\.\d+$", "", base)
    low = base.lower()
    for word in ("left", "right"):
        if low.startswith(word) and len(base) > len(word) and base[len(word)].islower() and base[len(word) - 1].islower():
            return False                                            # Leftover, rightness
        if low.endswith(word) and len(base) > len(word):
            start = len(base) - len(word)
            if base[start].islower() and base[start - 1].isalpha():
                return False                                        # Bright, Alright (ArmLeft is a word)
    return True


@dataclass(frozen=True)
class Pairing:
    """Which bones trade motions: (left, right) pairs, the centre bones (their own partners), and
    the bones whose names look sided but have no partner (they mirror onto themselves too)."""
    pairs: tuple[tuple[str, str], ...]
    centre: tuple[str, ...]
    unpaired: tuple[str, ...]

    def as_dict(self) -> dict[str, str]:
        """{left: right}, as ``mirror_motion`` takes them (a bone paired with itself is centre)."""
        return {a: b for a, b in self.pairs}


def map_parts(text: str, flag: str = "--map") -> tuple[str, ...]:
    """The ``A:B`` parts of a map's text, checked for form (``auto`` or empty: none); InputError else."""
    if text.strip().lower() in ("", "auto"):
        return ()
    parts = tuple(p.strip() for p in text.split(","))
    for p in parts:
        if ":" not in p or p.startswith(":") or p.endswith(":"):
            raise InputError(f"{flag} expects auto or LEFT:RIGHT pairs separated by commas, got {p!r}")
    return parts


def pair_bones(names: Sequence[str], map_text: str = "auto", flag: str = "--map") -> Pairing:
    """Pairs by name (``flip_name``, and ``LHipJoint``/``RHipJoint`` where both exist), extended and overridden by the explicit ``A:B`` pairs of ``map_text``
    (a bone named there loses its automatic partner; ``A:A`` makes A a centre bone)."""
    known = set(names)
    explicit = [_split_pair(p, known, flag) for p in map_parts(map_text, flag)]
    taken: dict[str, str] = {}
    for a, b in explicit:
        for n in {a, b}:
            if n in taken:
                raise InputError(f"{flag}: {n!r} is paired twice ({taken[n]} and {a}:{b})")
            taken[n] = f"{a}:{b}"
    pairs = [(a, b) for a, b in explicit if a != b]
    for n in names:
        for other, side in ((flip_name(n), side_of(n)), _initial_flip(n)):
            if other != n and other in known and n not in taken and other not in taken and side == "left":
                pairs.append((n, other))
                taken[n] = taken[other] = f"{n}:{other}"
    paired = {x for p in pairs for x in p}
    unpaired = tuple(n for n in names if n not in paired and n not in taken and looks_sided(n))
    centre = tuple(n for n in names if n not in paired)
    order = {n: i for i, n in enumerate(names)}
    return Pairing(tuple(sorted(pairs, key=lambda p: order[p[0]])), centre, unpaired)


def _initial_flip(name: str) -> tuple[str, str | None]:
    """(partner, side) by a capital L or R before a capital (CMU's ``LHipJoint``, ``RThumb``): paired
    only when the partner exists, since ``LowerBack`` could be anything; (name, None) otherwise."""
    base = name.rpartition(":")[2]
    head = name[:len(name) - len(base)]
    if len(base) > 2 and base[0] in "LR" and base[1].isupper() and base[2].islower():
        return head + _SIDE_TOKENS[base[0]] + base[1:], "left" if base[0] == "L" else "right"
    return name, None


def _split_pair(part: str, known: set[str], flag: str) -> tuple[str, str]:
    """(A, B) of ``A:B``; a name may hold colons (``mixamorig:LeftArm:mixamorig:RightArm``): the one
    split whose two halves are bones."""
    cuts = [i for i, c in enumerate(part) if c == ":"]
    splits = [(part[:i].strip(), part[i + 1:].strip()) for i in cuts]
    found = [s for s in splits if s[0] in known and s[1] in known]
    if len(found) == 1:
        return found[0]
    if len(found) > 1:
        raise InputError(f"{flag}: {part!r} splits into bone names more than one way")
    a, b = splits[0] if len(splits) == 1 else next((s for s in splits if s[0] in known or s[1] in known), splits[0])
    missing = [n for n in (a, b) if n not in known] or [part]
    raise InputError(f"{flag}: no bone named {', '.join(repr(n) for n in missing)}")
