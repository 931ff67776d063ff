"""Terrain: a walk recorded on flat ground made to walk over uneven ground (stairs, slopes, bumps).

Two steps around the adapter's ray casts. ``plan`` finds the feet's contacts (``core.contacts``:
the recorded floor is a low percentile of the feet's heights) and the legs (``footlock.find_leg``);
the adapter casts rays down at ``probe_points`` (each foot's lock point, its end joint, on every
frame) and hands back the ground's heights there along ``up``. ``terrain`` then moves each foot
along up by an offset from the recorded floor to the ground:

* in a contact span, the ground's height under the foot at each frame (the foot stands on the
  surface as it stood on the floor: its lock point as high above the ground as it was above the
  floor);
* in a swing, from the offset where it took off to the one where it lands, along a smootherstep
  that reaches the higher of the two by the middle of the swing (a foot climbs a step early and
  steps down late), lifted by a smooth bump where the ground under it still rises above that
  path (``lift``), so it clears the ground by its original clearance; frames where it does not
  (a bump too close to a take-off or landing) are reported;
* before the first and after the last span, a swing to (from) the ground under the foot at the clip's
  last (first) frame; where the rays found no ground (off the mesh), the recorded floor.

The pelvis (``body.body_root``) follows: it moves along up by the lower of the feet's offsets,
smoothed over ``SMOOTH_SECONDS`` (three moving means), and lower where a leg would otherwise not
reach its target (within the IK's exact reach), smoothed the same way and never less than needed.
Legs are solved by two-bone IK (knees bend the source's way, the foot keeps its world orientation,
never straighter than the source's own largest extension); frames where a foot still misses by
more than ``MISS`` of the leg's reach are reported. Only the legs' rotations and the pelvis's
location change. On flat ground at the recorded floor every offset is zero and nothing moves.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .. import fk
from ..body import body_root
from ..contacts import Contacts, detect
from ..edit import EditSpec
from ..errors import InputError
from ..ik import SOFTNESS, chain_extension, solve_chain
from ..motion import Motion
from ..options import Cli, Options, option, parse_names
from ..transforms import Vector3
from .footlock import Leg, find_leg

SMOOTH_SECONDS = 0.15   # the pelvis's path is smoothed by three moving means this wide (each side)
MISS = 1e-3             # a foot missing its target by more than this share of the leg's reach is reported
FLAT = 1e-5            # ground this close to the recorded floor (share of the leg's length) is the floor
EARLY = 0.5             # a swinging foot reaches the higher of its two levels by this share of the swing


def parse_ground(text: str, flag: str) -> str:
    if not text.strip():
        raise InputError(f"{flag} needs a mesh object's name or FILE.blend[:OBJECT]")
    return text.strip()


def parse_feet(text: str, flag: str) -> tuple:
    """``auto`` (found by topology: ()) or the feet's bones, comma-separated."""
    return () if text.strip().lower() == "auto" else parse_names(text, flag)


@dataclass(frozen=True)
class TerrainOptions(Options):
    """Terrain: a walk on flat ground made to walk over a mesh (stairs, slopes), the legs by IK."""
    ground: str = option("", "object", "Ground", "The mesh to walk on: an object's name, or FILE.blend[:OBJECT]",
                         cli=Cli(metavar="OBJECT|FILE[:OBJECT]", parse=parse_ground, required=True,
                                 help="the ground mesh: an object of the file, or FILE.blend[:OBJECT]"))
    feet: tuple = option((), "bones", "Feet", "The feet's end bones (empty: found automatically)", in_panel=False,
                         cli=Cli(flags=("--feet",), metavar="auto|B,B", parse=parse_feet,
                                 help="the feet's end bones (toes), comma-separated (default: auto)"))
    action: str = option("", "action", "Action", "Source action (default: the armature's current one)",
                         cli=Cli(flags=("--action",), metavar="X", help="action to read (default: the armature's)"))

    def check(self) -> None:
        if not self.ground.strip():
            raise InputError("choose the ground mesh to walk on (--ground)")


SPEC = EditSpec(name="terrain", options=TerrainOptions, label="Terrain",
                description="Make a walk recorded on flat ground walk over a mesh (stairs, slopes, bumps): feet "
                            "on the surface, the pelvis following, the legs by IK",
                operator="walk_on_terrain", icon="MOD_DISPLACE", button="Walk on Ground")


@dataclass(frozen=True)
class TerrainPlan:
    motion: Motion
    up: np.ndarray                  # (3,) unit, skeleton space
    positions: np.ndarray           # (F, J, 3) the source's joint heads
    contacts: Contacts
    legs: list[Leg]
    pelvis: int

    def probe_points(self) -> np.ndarray:
        """(F, K, 3) where the ground's height is needed: each foot's end joint on every frame."""
        return self.positions[:, self.contacts.feet]


@dataclass(frozen=True)
class TerrainReport:
    offsets: np.ndarray             # (F, K) each foot's move along up
    pelvis: np.ndarray              # (F,) the pelvis's move along up
    unreached: np.ndarray           # (F,) bool: a foot off its target (out of the leg's reach)
    low_swing: np.ndarray           # (F,) bool: a swinging foot closer to the ground than its clearance
    off_ground: np.ndarray          # (F,) bool: a foot over no ground (the recorded floor used)


def plan(motion: Motion, up: Vector3, feet: Sequence[int] | None = None) -> TerrainPlan:
    """The contacts and legs of ``motion`` (see the module docstring)."""
    up = np.asarray(up, float) / np.linalg.norm(up)
    sk = motion.skeleton
    p = fk.joint_positions(fk.local2global(sk, motion.rotations, motion.locations, motion.scales))
    c = detect(sk, p, motion.fps, up, None if not feet else list(feet))
    if not c.feet:
        raise InputError("found no feet (end bones near the floor in the first pose): name them (--feet)")
    legs = []
    for f in c.feet:
        try:
            legs.append(find_leg(sk, p[0], up, f))
        except ValueError as e:
            raise InputError(str(e)) from None
    pelvis = body_root(sk, p[0], up)
    if sk.connected[pelvis]:
        raise InputError(f"the pelvis {sk.names[pelvis]!r} is connected to its parent: it cannot move")
    return TerrainPlan(motion, up, p, c, legs, pelvis)


def terrain(p: TerrainPlan, ground: np.ndarray) -> tuple[Motion, TerrainReport]:
    """The motion walking on ``ground`` (F, K): the ground's height along up under each probe point
    (NaN: no ground there). See the module docstring."""
    ground = np.asarray(ground, float)
    off_ground = ~np.isfinite(ground)
    below = np.where(off_ground, 0.0, ground - p.contacts.floor)     # the ground's height over the floor
    # Within FLAT of the floor is the floor (a mesh's float32 heights): near a straight knee a rise of
    # 1e-8 would move the knee by sqrt(2 l 1e-8), a tenth of a millimetre.
    below[np.abs(below) < FLAT * p.contacts.leg_length] = 0.0
    offsets = np.empty_like(below)
    low = np.zeros(len(below), bool)
    for k, spans in enumerate(p.contacts.spans):
        offsets[:, k] = foot_offsets(below[:, k], spans)
        # Off contact, the foot's height over the ground under it is its height over the floor less
        # (the ground's rise - its own offset): short of its clearance where the offset is below the rise.
        low |= ~p.contacts.mask[:, k] & (offsets[:, k] < below[:, k] - MISS * p.contacts.leg_length)
    if not np.any(offsets):
        none = np.zeros(len(offsets))
        return p.motion, TerrainReport(offsets, none, none > 0, low, off_ground.any(1))
    return _solved(p, offsets, low, off_ground.any(1))


def foot_offsets(below: np.ndarray, spans: Sequence[tuple[int, int]]) -> np.ndarray:
    """(F,) one foot's move along up: the ground under it in its spans, a smooth path between (swings)."""
    n = len(below)
    if not spans:
        return np.array(below)
    out = np.empty(n)
    first, last = spans[0][0], spans[-1][1]
    # Before the first span and after the last the foot swings from or to the clip's ends (the ground under
    # it there), as between two spans.
    out[:first] = swing(below[first], below[0], below[:first][::-1])[::-1]
    out[last + 1:] = swing(below[last], below[-1], below[last + 1:])
    for (a0, a1), (b0, _b1) in zip(spans, spans[1:]):
        out[a0:a1 + 1] = below[a0:a1 + 1]
        out[a1 + 1:b0] = swing(below[a1], below[b0], below[a1 + 1:b0])
    out[spans[-1][0]:last + 1] = below[spans[-1][0]:last + 1]
    return out


def swing(start: float, end: float, ground: np.ndarray) -> np.ndarray:
    """A swing's offsets from ``start`` to ``end``: at the higher level by EARLY of the way (climbing
    early, stepping down late), lifted smoothly where ``ground`` still rises above that path."""
    n = len(ground)
    if n == 0:
        return np.empty(0)
    u = np.arange(1, n + 1) / (n + 1)
    x = u / EARLY if end > start else (u - (1 - EARLY)) / EARLY
    path = start + (end - start) * _smootherstep(np.clip(x, 0.0, 1.0))
    need = np.maximum(ground - path, 0.0)
    if not need.any():
        return path
    # The lift: a smooth cover of the need (moving maximum, then means: never below it), faded to
    # zero at take-off and landing (full over the middle half).
    width = max(1, n // 12)
    ramp = _smootherstep(np.clip(np.minimum(u, 1 - u) / 0.25, 0.0, 1.0))
    return path + ramp * _smooth(_moving_max(need, 3 * width), width)


def _solved(p: TerrainPlan, offsets: np.ndarray, low: np.ndarray, off_ground: np.ndarray
            ) -> tuple[Motion, TerrainReport]:
    m = p.motion
    ankles = [p.positions[:, leg.chain[2]] + offsets[:, [k]] * p.up for k, leg in enumerate(p.legs)]
    reaches = [chain_extension(m, leg.chain) for leg in p.legs]
    width = max(1, int(round(SMOOTH_SECONDS * m.fps)))
    shift = _smooth(offsets.min(axis=1), width)
    shift -= _drop(p, ankles, reaches, shift, width)
    out = _moved(m, p.pelvis, shift, p.up)
    unreached = np.zeros(m.n_frames, bool)
    for leg, target, reach in zip(p.legs, ankles, reaches):
        out, solution = solve_chain(out, leg.chain, target, max_reach=reach, keep_end="world")
        unreached |= solution.miss > MISS * reach
    return out, TerrainReport(offsets, shift, unreached, low, off_ground)


def _drop(p: TerrainPlan, ankles: list, reaches: list, shift: np.ndarray, width: int) -> np.ndarray:
    """(F,) how much lower than ``shift`` the pelvis must be for every ankle target to be within the IK's
    exact reach (the source's own at that frame, or the limit less its soft band), smoothed (never less)."""
    need = np.zeros(len(shift))
    for leg, target, full in zip(p.legs, ankles, reaches):
        hip = p.positions[:, leg.chain[0]] + shift[:, None] * p.up
        reach = np.maximum(np.linalg.norm(p.positions[:, leg.chain[2]] - p.positions[:, leg.chain[0]], axis=-1),
                           (1.0 - SOFTNESS) * full)
        v = target - hip
        along = v @ p.up
        # |v + s up| = reach for the smallest s >= 0 (the hip lowered by s): too far along the ground
        # for any drop, the drop that brings the hip level with the target.
        disc = along ** 2 - np.sum(v * v, axis=-1) + reach ** 2
        s = np.where(disc >= 0, -along - np.sqrt(np.maximum(disc, 0.0)), -along)
        need = np.maximum(need, np.where(np.sum(v * v, axis=-1) > reach ** 2, np.maximum(s, 0.0), 0.0))
    if not need.any():
        return need
    return _smooth(_moving_max(need, 3 * width), width)


def _smooth(x: np.ndarray, width: int) -> np.ndarray:
    """Three moving means of 2 width + 1 frames (a smooth bump, like a cubic B-spline), ends held."""
    for _ in range(3):
        padded = np.pad(x, width, mode="edge")
        x = np.convolve(padded, np.full(2 * width + 1, 1.0 / (2 * width + 1)), mode="valid")
    return x


def _moving_max(x: np.ndarray, width: int) -> np.ndarray:
    padded = np.pad(x, width, mode="edge")
    return np.lib.stride_tricks.sliding_window_view(padded, 2 * width + 1).max(axis=-1)


def _moved(motion: Motion, pelvis: int, shift: np.ndarray, up: np.ndarray) -> Motion:
    """``motion`` with the pelvis's head moved by ``shift`` (F,) along ``up`` (its location channel)."""
    sk = motion.skeleton
    g = fk.local2global(sk, motion.rotations, motion.locations, motion.scales)
    parent = int(sk.parents[pelvis])
    locations = np.array(motion.locations)
    locations[:, pelvis] = fk.location_for_head(sk, pelvis, g[:, parent] if parent >= 0 else None,
                                                g[:, pelvis, :3, 3] + shift[:, None] * up)
    return Motion(sk, motion.fps, motion.rotations, locations, motion.scales, motion.start_time)


def _smootherstep(x: np.ndarray) -> np.ndarray:
    return x * x * x * (x * (6 * x - 15) + 10)
