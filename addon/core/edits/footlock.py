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

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .. import fk
from ..body import body_root
from ..contacts import Contacts
from ..ik import SOFTNESS, chain_extension, solve_chain
from ..motion import Motion
from ..skeleton import Skeleton
from ..transforms import Vector3

LOCKS = ("toe", "ankle")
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
             legs: Sequence[Leg] | None = None) -> tuple[Motion, FootlockReport]:
    """The motion with every contact span of ``contacts`` pinned (see the module docstring).

    ``contacts`` are the motion's own (frames of the motion, positions in skeleton space, ``up``
    given there). Only the legs' chains' rotations change, and the pelvis's location where it
    must drop; every other channel is the source's.
    """
    if lock not in LOCKS:
        raise ValueError(f"lock must be one of {LOCKS}, got {lock!r}")
    if not contacts.feet:
        return motion, FootlockReport(0.0, 0, 0)
    sk = motion.skeleton
    up = np.asarray(up, float) / np.linalg.norm(up)
    g = fk.local2global(sk, motion.rotations, motion.locations, motion.scales)
    p = fk.joint_positions(g)
    legs = list(legs) if legs is not None else [find_leg(sk, p[0], up, f) for f in contacts.feet]
    ankle_targets = []
    for k, leg in enumerate(legs):
        lock_path = p[:, leg.lock_joint(lock)]
        offset = pin_offsets(lock_path, contacts.spans[k], contacts.ground_velocity, motion.fps, blend)
        ankle_targets.append(p[:, leg.chain[2]] + offset)     # the foot keeps its world orientation
    reaches = [chain_extension(motion, leg.chain) for leg in legs]
    drop = _pelvis_drop([p[:, leg.chain[0]] for leg in legs], [p[:, leg.chain[2]] for leg in legs],
                        ankle_targets, reaches, up, blend)
    out = _dropped(motion, body_root(sk, p[0], up), drop, up) if drop.any() else motion
    unreached = np.zeros(motion.n_frames, bool)
    for leg, target, reach in zip(legs, ankle_targets, reaches):
        out, solution = solve_chain(out, leg.chain, target, max_reach=reach, keep_end="world")
        unreached |= solution.miss > MISS * reach
    return out, FootlockReport(float(drop.max(initial=0.0)), int((drop > 0).sum()), int(unreached.sum()))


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


def _dropped(motion: Motion, pelvis: int, drop: np.ndarray, up: Vector3) -> Motion:
    """``motion`` with the pelvis's head moved down by ``drop`` (F,) along ``up`` (its location channel)."""
    sk = motion.skeleton
    if sk.connected[pelvis]:
        raise ValueError(f"the pelvis {sk.names[pelvis]!r} is connected: it cannot drop")
    g = fk.local2global(sk, motion.rotations, motion.locations, motion.scales)
    parent = int(sk.parents[pelvis])
    locations = np.array(motion.locations)
    locations[:, pelvis] = fk.location_for_head(sk, pelvis, g[:, parent] if parent >= 0 else None,
                                                g[:, pelvis, :3, 3] - drop[:, None] * up)
    return Motion(sk, motion.fps, motion.rotations, locations, motion.scales, motion.start_time)
