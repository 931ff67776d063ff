"""Foot locking: each contact span pins the foot where it lands, the legs solved by two-bone IK.

Legs are found by topology: from the body's root (``body.body_root``) down to each foot (an
end effector found by ``contacts``), the thigh and the shin are the two consecutive segments
of the path with the largest length together, so hip stubs (CMU's LHipJoint), ankles and toe
ends around them do not matter; the chain is (hip, knee, ankle).

Targets. The lock point is the foot's end joint's head (``toe``: the ball of the foot) or the
ankle's head (``ankle``). Inside a contact span it stays where it was at the span's first
frame, moving only with the ground the feet stand on (still ground: not at all; an in-place
cycle: the belt's velocity, ``contacts.ground_velocity``). After a span the offset between the
pin and the source decays to zero over ``blend`` frames along a smootherstep (zero velocity at
both ends; cut short, still smooth, when the next span of the foot starts sooner). Before a span
nothing is needed: the pin is where the source lands, so the offset starts at zero.

The ankle's target follows: with ``toe`` the ankle keeps the source's ankle-to-toe vector (the
foot keeps its world orientation: the IK writes it so), so the toe lands on its pin. IK keeps
the knee bending the source's way and never reaches past the leg's own largest extension in the
source. Where a pin is out of that reach the pelvis drops along up, as little as needed (at most
``MAX_DROP`` of the leg's reach) and smoothed over the blend (never less than needed), and the
drop is reported, like the frames where a pin stays out of reach even so; nothing else of the
body moves.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .. import fk
from ..body import body_root
from ..contacts import CONTACT_HEIGHT, Contacts, contact_spans, detect, find_feet, spans_mask
from ..edit import EditSpec
from ..errors import InputError
from ..ik import SOFTNESS, solve_chain
from ..motion import Motion
from ..options import Choice, Cli, Options, option, parse_frame_range, parse_names
from ..skeleton import Skeleton
from ..transforms import Vector3

LOCKS = ("toe", "ankle")
LOCK_CHOICES = (Choice("toe", "Toe", "Pin the ball of the foot (the foot's end bone's head)"),
                Choice("ankle", "Ankle", "Pin the ankle (the shin's end)"))
DEFAULT_BLEND_SECONDS = 0.15   # the default release blend (--blend), in seconds of the clip
GROW_START = 2.0 / 30.0        # spans start this much earlier while the foot is low (see ``grown``)
GROW_END = 1.0 / 30.0          # and end this much later
MAX_DROP = 0.15     # the pelvis drops at most this share of the leg's reach (further, a pin is left unreached)
MISS = 1e-3         # a pin missed by more than this share of the leg's reach is reported (1 mm on a 1 m leg)


@dataclass(frozen=True)
class Leg:
    foot: int                    # the foot's end joint (what contacts found)
    chain: tuple[int, int, int]  # (hip, knee, ankle)

    def lock_joint(self, lock: str) -> int:
        return self.foot if lock == "toe" else self.chain[2]


@dataclass(frozen=True)
class FootlockReport:
    pelvis_drop: float            # the largest drop of the pelvis along up, in the skeleton's units
    dropped_frames: int           # frames where the pelvis dropped
    unreached_frames: int         # frames where a pinned foot stays off its pin (out of reach even so)
    unreached_spans: tuple = ()   # (first, last) motion frames of each run of those frames


def find_leg(skeleton: Skeleton, positions: Vector3, up: Vector3, foot: int) -> Leg:
    """The leg of ``foot``: (hip, knee, ankle) on the path from the body's root (see the module docstring)."""
    root = body_root(skeleton, positions, up)
    path = list(reversed([foot] + skeleton.ancestors(foot)))
    path = path[path.index(root):] if root in path else path
    if len(path) < 3:
        raise ValueError(f"the foot {skeleton.names[foot]!r} has no hip and knee above it")
    p = np.asarray(positions, float)[path]
    seg = np.linalg.norm(np.diff(p, axis=0), axis=-1)
    i = int(np.argmax(seg[:-1] + seg[1:]))
    return Leg(foot, (path[i], path[i + 1], path[i + 2]))


def pin_offsets(lock_path: Vector3, spans: Sequence[tuple[int, int]], ground_velocity: Vector3,
                fps: float, blend: float) -> np.ndarray:
    """(F, 3) what to add to the lock point's source path: pinned in spans, decaying after them."""
    n = len(lock_path)
    offset = np.zeros((n, 3))
    starts = [s for s, _ in spans] + [n]
    for (first, last), following in zip(spans, starts[1:]):
        t = (np.arange(first, last + 1) - first) / fps
        pin = lock_path[first] + t[:, None] * np.asarray(ground_velocity, float)
        offset[first:last + 1] = pin - lock_path[first:last + 1]
        gap = min(following - last - 1, int(np.ceil(blend)))
        if gap > 0:
            x = np.arange(1, gap + 1) / (gap + 1)
            offset[last + 1:last + 1 + gap] = offset[last] * (1.0 - _smootherstep(x))[:, None]
    return offset


def _smootherstep(x: np.ndarray) -> np.ndarray:
    return x * x * x * (x * (6 * x - 15) + 10)


def footlock(motion: Motion, contacts: Contacts, up: Vector3, lock: str = "toe", blend: float = 6.0,
             legs: Sequence[Leg] | None = None, *, transforms: np.ndarray | None = None
             ) -> tuple[Motion, FootlockReport]:
    """The motion with every contact span of ``contacts`` pinned (see the module docstring).

    ``contacts`` are the motion's own (frames of the motion, positions in skeleton space, ``up``
    given there). Only the legs' chains' rotations change, and the pelvis's location where it
    must drop; every other channel is the source's. ``transforms`` (F, J, 4, 4): the motion's
    skeleton-space transforms (``fk.local2global``) when the caller has them (one FK pass fewer).
    """
    if lock not in LOCKS:
        raise ValueError(f"lock must be one of {LOCKS}, got {lock!r}")
    if not contacts.feet:
        return motion, FootlockReport(0.0, 0, 0)
    sk = motion.skeleton
    up = np.asarray(up, float) / np.linalg.norm(up)
    g = fk.local2global(sk, motion.rotations, motion.locations, motion.scales) if transforms is None else transforms
    p = fk.joint_positions(g)
    legs = list(legs) if legs is not None else [find_leg(sk, p[0], up, f) for f in contacts.feet]
    ankle_targets = []
    for k, leg in enumerate(legs):
        lock_path = p[:, leg.lock_joint(lock)]
        offset = pin_offsets(lock_path, contacts.spans[k], contacts.ground_velocity, motion.fps, blend)
        ankle_targets.append(p[:, leg.chain[2]] + offset)     # the foot keeps its world orientation
    # ``chain_extension``'s reach, from the positions at hand (one FK pass fewer per leg).
    reaches = [float(np.linalg.norm(p[:, leg.chain[2]] - p[:, leg.chain[0]], axis=-1).max()) for leg in legs]
    drop = _pelvis_drop([p[:, leg.chain[0]] for leg in legs], [p[:, leg.chain[2]] for leg in legs],
                        ankle_targets, reaches, up, blend)
    out, shift = motion, None
    if drop.any():
        pelvis = body_root(sk, p[0], up)
        out = _dropped(motion, pelvis, drop, up, g)
        shift = (pelvis, -drop[:, None] * up)
    out, unreached = _solved_legs(out, legs, ankle_targets, reaches, g, shift)
    return out, FootlockReport(float(drop.max(initial=0.0)), int((drop > 0).sum()), int(unreached.sum()),
                               tuple(contact_spans(unreached, 1)))


def _translate(sk: Skeleton, g: np.ndarray, joint: int, shift: Vector3) -> None:
    """Move ``joint`` and its descendants in ``g`` (F, J, 4, 4, in place) by ``shift`` (F, 3): the FK of
    a motion whose ``joint`` only changed location that way (a location moves its whole subtree rigidly)."""
    for j in range(sk.n_joints):
        if j == joint or joint in sk.ancestors(j):
            g[:, j, :3, 3] += shift


def _solved_legs(motion: Motion, legs: Sequence[Leg], targets: Sequence[Vector3], reaches: Sequence[float],
                 transforms: np.ndarray | None = None, shift: tuple[int, Vector3] | None = None
                 ) -> tuple[Motion, np.ndarray]:
    """(the motion with each leg's ankle on its target, (F,) frames where a target stays out of reach).
    Each leg is solved on its own joints (the chain and its ancestors): FK costs per joint, and the
    legs share no joint that a solve changes. ``transforms``: the motion's FK, when at hand, before the
    pelvis dropped by ``shift`` (its id and (F, 3) move), if it did."""
    unreached = np.zeros(motion.n_frames, bool)
    rotations = motion.rotations.copy()
    for leg, target, reach in zip(legs, targets, reaches):
        leg_motion, ids = sub_motion(motion, leg.chain)
        local = [ids.index(j) for j in leg.chain]
        leg_g = None if transforms is None else transforms[:, ids]     # a copy: shifted in place
        if leg_g is not None and shift is not None and shift[0] in ids:     # else the drop does not move it
            _translate(leg_motion.skeleton, leg_g, ids.index(shift[0]), shift[1])
        solved, solution = solve_chain(leg_motion, local, target, max_reach=reach, keep_end="world",
                                       transforms=leg_g)
        for j, k in zip(leg.chain, local):
            rotations[:, j] = solved.rotations[:, k]
        unreached |= solution.miss > MISS * reach
    return motion.with_rotations(rotations), unreached


def _pelvis_drop(hips: list[Vector3], ankles: list[Vector3], targets: list[Vector3], reaches: list[float],
                 up: Vector3, blend: float) -> np.ndarray:
    """(F,) how far the pelvis must drop along up for every ankle target to be within its leg's reach,
    smoothed over ``blend`` frames: three moving means of ``blend`` frames (a smooth bump, like a cubic
    B-spline) over the moving maximum of three times that, so never below what is needed."""
    need = np.zeros(len(hips[0]))
    for hip, ankle, target, full_reach in zip(hips, ankles, targets, reaches):
        # The IK is exact up to the source's own reach at the frame, or the limit less its soft band.
        reach = np.maximum(np.linalg.norm(ankle - hip, axis=-1), (1.0 - SOFTNESS) * full_reach)
        v = target - hip
        along = v @ up
        # |v + s up| = reach for the smallest s >= 0: s = -along - sqrt(along^2 - |v|^2 + reach^2); too far
        # along the ground for any drop: the drop that comes closest (the hip level with the target), capped.
        disc = along ** 2 - np.sum(v * v, axis=-1) + reach ** 2
        s = np.where(disc >= 0, -along - np.sqrt(np.maximum(disc, 0.0)), -along)
        s = np.clip(s, 0.0, MAX_DROP * full_reach)
        need = np.maximum(need, np.where(np.sum(v * v, axis=-1) > reach ** 2, s, 0.0))
    if not need.any():
        return need
    width = max(1, int(np.ceil(blend)))
    smooth = _moving_max(need, 3 * width)
    for _ in range(3):
        smooth = _moving_mean(smooth, width)
    return smooth


def _moving_max(x: np.ndarray, width: int) -> np.ndarray:
    padded = np.pad(x, width, mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * width + 1)
    return windows.max(axis=-1)


def _moving_mean(x: np.ndarray, width: int) -> np.ndarray:
    padded = np.pad(x, width, mode="edge")
    kernel = np.full(2 * width + 1, 1.0 / (2 * width + 1))
    return np.convolve(padded, kernel, mode="valid")


def _dropped(motion: Motion, pelvis: int, drop: np.ndarray, up: Vector3, g: np.ndarray | None = None) -> Motion:
    """``motion`` with the pelvis's head moved down by ``drop`` (F,) along ``up`` (its location channel);
    ``g``: the motion's skeleton-space transforms when at hand."""
    sk = motion.skeleton
    if sk.connected[pelvis]:
        raise ValueError(f"the pelvis {sk.names[pelvis]!r} is connected: it cannot drop")
    if g is None:
        g = fk.local2global(sk, motion.rotations, motion.locations, motion.scales)
    parent = int(sk.parents[pelvis])
    locations = np.array(motion.locations)
    locations[:, pelvis] = fk.location_for_head(sk, pelvis, g[:, parent] if parent >= 0 else None,
                                                g[:, pelvis, :3, 3] - drop[:, None] * up)
    return Motion(sk, motion.fps, motion.rotations, locations, motion.scales, motion.start_time)


# --------------------------------------------------------------------------- the edit's declaration

def parse_feet(text: str, flag: str) -> tuple[str, ...]:
    """``auto`` (found by topology: empty) or comma-separated bone names."""
    return () if text.strip().lower() == "auto" else parse_names(text, flag)


def parse_floor(text: str, flag: str) -> float | None:
    """``auto`` (the clip's own floor: None) or a finite height in the world's units."""
    if text.strip().lower() == "auto":
        return None
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{flag} expects auto or a height (a number), got {text!r}") from None
    if not math.isfinite(value):
        raise InputError(f"{flag} expects auto or a finite height, got {text!r}")
    return value


@dataclass(frozen=True)
class FootlockOptions(Options):
    """Foot lock: every contact span pins the foot where it lands, the legs solved by IK."""
    action: str = option("", "action", "Action", "The clip to lock the feet of (default: the armature's "
                         "current action)", cli=Cli(flags=("--action",), metavar="ACTION",
                                                    help="the clip (default: the armature's action)"))
    feet: tuple = option((), "bones", "Feet", "The feet's end bones, whose heads touch the ground (empty: "
                         "found from the skeleton, the lowest end bones)", in_panel=False,
                         cli=Cli(flags=("--feet",), metavar="auto|B,B", parse=parse_feet,
                                 help="the feet's end bones (default: auto, found from the skeleton)"))
    lock_point: str = option("toe", "choice", "Lock", "Which point of the foot is pinned", choices=LOCK_CHOICES,
                             cli=Cli(flags=("--lock",), help="the point pinned: toe (the ball of the foot) or ankle"))
    frame_range: tuple | None = option(None, "frame_range", "Range", "Lock only the contacts inside this "
                                       "frame range (off: the whole action)", advanced=True,
                                       cli=Cli(flags=("--range",), metavar="A:B", parse=parse_frame_range,
                                               help="lock only the contacts inside frames A..B"))
    blend: float | None = option(None, "frames", "Blend", "Frames over which a released pin returns to the "
                                 "source (default: about 0.15 s)", unit="FRAMES", min=0.0,
                                 cli=Cli(metavar="FRAMES", help="release blend in frames (default: about 0.15 s)"))
    floor: float | None = option(None, "float", "Floor", "The floor's height in the world (off: the clip's "
                                 "own, a low percentile of the feet's heights)", advanced=True,
                                 cli=Cli(flags=("--floor",), metavar="auto|H", parse=parse_floor,
                                         help="the floor's world height (default: auto, the clip's own)"))

    def check(self) -> None:
        if self.blend is not None and not (math.isfinite(self.blend) and self.blend >= 0):
            raise InputError(f"--blend must be zero or more frames, got {self.blend:g}")
        if self.floor is not None and not math.isfinite(self.floor):
            raise InputError(f"--floor must be a finite height, got {self.floor:g}")
        if len(set(self.feet)) != len(self.feet):
            raise InputError(f"--feet names a bone twice: {', '.join(self.feet)}")


def _summary(options: FootlockOptions) -> str:
    where = (f"frames {options.frame_range[0]:g} to {options.frame_range[1]:g}" if options.frame_range
             else "the whole action")
    return f"Pin the feet ({options.lock_point}) during their ground contacts over {where}, legs solved by IK"


SPEC = EditSpec(name="footlock", options=FootlockOptions, label="Foot Lock",
                description="Pin each foot where it lands during its ground contacts, the legs solved by IK",
                operator="foot_lock", icon="CON_KINEMATIC", button="Lock Feet", summary=_summary)


# --------------------------------------------------------------------------- the edit on a Motion

@dataclass(frozen=True)
class FootlockResult:
    motion: Motion
    contacts: Contacts            # the spans pinned (inside the range)
    legs: list[Leg]
    report: FootlockReport
    pelvis: int                   # the joint that drops, if any does


def feet_and_legs(skeleton: Skeleton, positions: Vector3, up: Vector3, feet: Sequence[int] | None = None
                  ) -> tuple[list[int], list[Leg]]:
    """The feet (found in ``positions``' first pose when not given) and their legs; InputError when
    there are none or one has no hip and knee above it."""
    found = find_feet(skeleton, positions, up) if feet is None else list(feet)
    if not found:
        raise InputError("no feet found: the skeleton has no end bones near the bottom of the body (--feet)")
    legs = []
    for foot in found:
        try:
            legs.append(find_leg(skeleton, positions[0], up, foot))
        except ValueError as exc:
            raise InputError(f"{exc} (--feet)") from None
    return found, legs


def contacts_in(contacts: Contacts, first: int, last: int) -> Contacts:
    """``contacts`` with every span cut to the motion frames first..last (spans outside dropped)."""
    spans = [[(max(a, first), min(b, last)) for a, b in foot if b >= first and a <= last]
             for foot in contacts.spans]
    n = len(contacts.mask)
    return Contacts(contacts.feet, spans_mask(spans, n, len(contacts.feet)), spans, contacts.leg_length,
                    contacts.floor, contacts.ground_velocity)


def grown(contacts: Contacts, feet: Vector3, fps: float, up: Vector3) -> Contacts:
    """``contacts`` with each span started ``GROW_START`` earlier and ended ``GROW_END`` later, as far as the
    foot (``feet``: (F, K, 3) the contacts' feet's positions) stays within ``CONTACT_HEIGHT`` of the floor
    (spans that meet merge). Why: the contacts' speeds are central differences one frame apart, so a
    high-rate take's span starts on the frame the foot is slow; over the frames around it the foot still
    glides at nearly the contact speed, which is sliding as a person (or the quality numbers, at 30 a
    second) sees it. The two lengths were chosen on the shared CMU walks (12_01, 02_01, 131_01: the
    quality foot slide drops 83 to 93 %; with 1/30 s at both ends 02_01 drops 77 %)."""
    g_start, g_end = int(round(GROW_START * fps)), int(round(GROW_END * fps))
    if not contacts.feet:
        return contacts
    n = len(feet)
    low = feet @ (np.asarray(up, float) / np.linalg.norm(up)) <= contacts.floor + CONTACT_HEIGHT * contacts.leg_length
    mask = contacts.mask.copy()
    for k, foot_spans in enumerate(contacts.spans):
        for first, last in foot_spans:
            lo = first
            while lo > 0 and first - lo < g_start and low[lo - 1, k]:
                lo -= 1
            hi = last
            while hi < n - 1 and hi - last < g_end and low[hi + 1, k]:
                hi += 1
            mask[lo:hi + 1, k] = True
    spans = [contact_spans(mask[:, k]) for k in range(len(contacts.feet))]
    return Contacts(contacts.feet, mask, spans, contacts.leg_length, contacts.floor, contacts.ground_velocity)


@dataclass(frozen=True)
class Plan:
    """What the lock works on: the legs, the pelvis, and the contacts of the pinned points (joint ids of
    the whole skeleton), with the legs' sub-motion the solve runs on (``ids``: its joints' ids)."""
    legs: list[Leg]
    pelvis: int
    contacts: Contacts
    sub: Motion
    ids: list[int]
    sub_transforms: np.ndarray | None = None   # (F, len(ids), 4, 4) the sub-motion's FK (reused by the solve)


def sub_motion(motion: Motion, joints: Sequence[int]) -> tuple[Motion, list[int]]:
    """The motion of ``joints`` and all their ancestors (so FK on it is exact), and their ids, parent-first.
    FK costs per joint: the legs' solve on their own joints instead of the whole body's."""
    sk = motion.skeleton
    keep = set()
    for j in joints:
        keep.update([int(j)] + [int(a) for a in sk.ancestors(int(j))])
    ids = sorted(keep)
    new_id = {j: k for k, j in enumerate(ids)}
    parents = np.array([new_id[int(sk.parents[j])] if sk.parents[j] >= 0 else -1 for j in ids])
    sub_sk = Skeleton(tuple(sk.names[j] for j in ids), parents, sk.rest_local2parent[ids],
                      inherit_rotation=sk.inherit_rotation[ids], inherit_scale=tuple(sk.inherit_scale[j] for j in ids),
                      local_location=sk.local_location[ids], connected=sk.connected[ids])
    return Motion(sub_sk, motion.fps, motion.rotations[:, ids], motion.locations[:, ids], motion.scales[:, ids],
                  motion.start_time), ids


def plan(motion: Motion, lock: str, *, up: Vector3, feet: Sequence[int] | None = None,
         frames: tuple[int, int] | None = None, floor: float | None = None) -> Plan:
    """The legs and the contacts the lock pins (see ``lock_feet``): the pinned point's own contacts (an
    ankle lock waits for the heel to be down, not the toe), found over the whole clip (a range does not
    move the floor), grown (``grown``), kept inside ``frames``."""
    up = np.asarray(up, float) / np.linalg.norm(up)
    sk = motion.skeleton
    first_pose = fk.joint_positions(fk.local2global(sk, motion.rotations[:1], motion.locations[:1],
                                                    motion.scales[:1]))
    _found, legs = feet_and_legs(sk, first_pose, up, feet)
    pelvis = body_root(sk, first_pose[0], up)
    pinned = [leg.lock_joint(lock) for leg in legs]
    sub, ids = sub_motion(motion, [j for leg in legs for j in (*leg.chain, leg.foot)] + [pelvis])
    g_sub = fk.local2global(sub.skeleton, sub.rotations, sub.locations, sub.scales)
    p_sub = fk.joint_positions(g_sub)
    # ``detect`` reads the whole body in the first pose only (its root and size) and the root and the
    # pinned points over the clip: those are all in the sub-motion.
    positions = np.zeros((motion.n_frames, sk.n_joints, 3))
    positions[:, ids] = p_sub
    positions[0] = first_pose[0]
    found = detect(sk, positions, motion.fps, up, pinned, floor)
    contacts = grown(found, positions[:, pinned], motion.fps, up)
    if frames is not None:
        contacts = contacts_in(contacts, int(frames[0]), int(frames[1]))
    return Plan(legs, pelvis, contacts, sub, ids, g_sub)


def lock_feet(motion: Motion, options: FootlockOptions, *, up: Vector3, feet: Sequence[int] | None = None,
              frames: tuple[int, int] | None = None, floor: float | None = None,
              blend: float | None = None) -> FootlockResult:
    """The edit on a Motion: the contacts of ``plan`` pinned by ``footlock``, solved on the legs' sub-motion.
    ``frames`` (first, last motion frames; default all) limits the spans; ``floor`` (a height along ``up``,
    in the skeleton's units) and ``blend`` (motion frames) default to the clip's own floor and about
    ``DEFAULT_BLEND_SECONDS``. Only the chains' rotations (and the pelvis's location, when it drops) are
    copied back: every other joint's channels are the source's arrays."""
    up = np.asarray(up, float) / np.linalg.norm(up)
    p = plan(motion, options.lock_point, up=up, feet=feet, frames=frames, floor=floor)
    blend = round(DEFAULT_BLEND_SECONDS * motion.fps) if blend is None else float(blend)
    local = {j: k for k, j in enumerate(p.ids)}
    sub_legs = [Leg(local[leg.foot], (local[leg.chain[0]], local[leg.chain[1]], local[leg.chain[2]]))
                for leg in p.legs]
    sub_contacts = Contacts([local[j] for j in p.contacts.feet], p.contacts.mask, p.contacts.spans,
                            p.contacts.leg_length, p.contacts.floor, p.contacts.ground_velocity)
    out_sub, report = footlock(p.sub, sub_contacts, up, options.lock_point, blend, sub_legs,
                               transforms=p.sub_transforms)
    rotations, locations = motion.rotations, motion.locations
    if out_sub is not p.sub:
        rotations = motion.rotations.copy()
        for leg in p.legs:
            for j in leg.chain:
                rotations[:, j] = out_sub.rotations[:, local[j]]
        if report.dropped_frames:
            locations = motion.locations.copy()
            locations[:, p.pelvis] = out_sub.locations[:, local[p.pelvis]]
    out = Motion(motion.skeleton, motion.fps, rotations, locations, motion.scales, motion.start_time)
    return FootlockResult(out, p.contacts, p.legs, report, p.pelvis)
