"""Reach: a hand (any bone) reaches a target over a frame range, its arm solved by two-bone IK.

The chain is the two segments above the given bone: its grandparent's head (the shoulder),
its parent's head (the elbow) and its own head (the wrist). ``core.ik.two_bone_ik`` keeps both
segment lengths and the elbow pointing where it pointed in the source, and never stretches
the arm past the source's own largest extension (``core.ik.chain_extension``): a target
beyond that is clamped and reported. Only the two upper bones' rotations change; the hand
keeps its own rotation (it turns with the forearm), so the edit keys nothing but those two.

Weight: 1 inside the range, easing to 0 over ``blend`` frames before and after it along a
smootherstep (zero velocity at both ends: no pop); 0 further out, where the source is kept
bit for bit. The end is aimed at ``source + w (target - source)``: during the blends the hand
travels from its own path to the target's, and holds it inside the range.

Frames are motion frame indices, targets (F, 3) in skeleton space (the adapter takes world
points into it and samples a moving target per frame).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import fk
from ..edit import EditSpec
from ..errors import InputError
from ..ik import chain_extension, solve_chain
from ..motion import Motion
from ..options import Choice, Cli, Options, option, parse_frame_range
from ..skeleton import Skeleton
from ..transforms import Vector3

HOLD_CHOICES = (Choice("position", "Position", "Hold where the target is at the range's first frame"),
                Choice("follow", "Follow", "Follow the target object as it moves, frame by frame"))


def target_point(text: str, flag: str = "--target") -> tuple[float, float, float] | None:
    """The point of a target's text ``X,Y,Z`` (three finite numbers), or None for an object's name."""
    text = text.strip()
    if "," not in text:
        return None
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"{flag} expects an object's name or X,Y,Z (three numbers), got {text!r}") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise InputError(f"{flag} expects X,Y,Z as three finite numbers, got {text!r}")
    return values[0], values[1], values[2]


def parse_target(text: str, flag: str) -> str:
    """An object's name or ``X,Y,Z`` in world space, checked, returned as typed (stripped)."""
    if not text.strip():
        raise InputError(f"{flag} needs an object's name or X,Y,Z")
    target_point(text, flag)
    return text.strip()


@dataclass(frozen=True)
class ReachOptions(Options):
    """Reach: the hand reaches a target (an object or a point) over a frame range, the arm by IK."""
    bone: str = option("", "bone", "Hand", "The bone that reaches (its head lands on the target; the two "
                       "bones above it bend)", cli=Cli(metavar="HAND", required=True, help="the bone that reaches"))
    target: str = option("", "object", "Target", "An object's name, or a point X,Y,Z in world space",
                         cli=Cli(metavar="OBJECT|X,Y,Z", parse=parse_target, required=True,
                                 help="an object of the file, or a world point X,Y,Z"))
    action: str = option("", "action", "Action", "Source action (default: the armature's current one)",
                         cli=Cli(flags=("--action",), metavar="X", help="action to read (default: the armature's)"))
    frame_range: tuple | None = option(None, "frame_range", "Range", "The frames the hand is on the target "
                                       "(empty: the whole action)",
                                       cli=Cli(flags=("--range",), metavar="A:B", parse=parse_frame_range,
                                               help="reach over frames A:B (default: all)"))
    blend: float = option(10.0, "frames", "Blend", "Frames over which the reach eases in before the range and "
                          "out after it", unit="FRAMES", min=0.0, cli=Cli(metavar="FRAMES"))
    hold: str = option("position", "choice", "Hold", "Hold the target's first position, or follow it",
                       choices=HOLD_CHOICES)

    def check(self) -> None:
        if not self.bone:
            raise InputError("choose the bone that reaches (--bone)")
        if not self.target.strip():
            raise InputError("choose the target: an object or X,Y,Z (--target)")
        target_point(self.target, "the target")    # the CLI's parse names its flag first


def _summary(o: ReachOptions) -> str:
    where = f"frames {o.frame_range[0]:g}..{o.frame_range[1]:g}" if o.frame_range else "the whole action"
    return f"{o.bone or 'The hand'} reaches {o.target or 'the target'} over {where}"


SPEC = EditSpec(name="reach", options=ReachOptions, label="Reach",
                description="Make a hand reach a target (an object or a point) over a frame range, the arm "
                            "solved by IK and blended in and out",
                operator="reach_target", icon="CON_KINEMATIC", button="Reach", summary=_summary)


@dataclass(frozen=True)
class ReachReport:
    chain: tuple[int, int, int]     # (shoulder, elbow, wrist) joint ids: the wrist is the given bone
    weights: np.ndarray             # (F,) how much of the target each frame aims at
    miss: np.ndarray                # (F,) the wrist's distance from the target where the weight is 1, else 0
    unreached: np.ndarray           # (F,) bool: weight 1 and missed by more than the tolerance
    max_reach: float                # the source's largest shoulder-to-wrist distance (the clamp)

    @property
    def reached(self) -> np.ndarray:
        return (self.weights == 1.0) & ~self.unreached


def arm_chain(skeleton: Skeleton, bone: int) -> tuple[int, int, int]:
    """(grandparent, parent, bone): the two segments above ``bone``."""
    up = skeleton.ancestors(bone)
    if len(up) < 2:
        raise InputError(f"bone {skeleton.names[bone]!r} has no two bones above it to bend (an arm: "
                         "upper arm, forearm, hand)")
    return int(up[1]), int(up[0]), int(bone)


def weights(n_frames: int, first: float, last: float, blend: float) -> np.ndarray:
    """(F,) 1 on frames first..last, easing to 0 over ``blend`` frames on either side (smootherstep)."""
    k = np.arange(n_frames, dtype=float)
    outside = np.maximum(first - k, k - last)           # frames away from the range (<= 0 inside)
    if blend <= 0:
        return (outside <= 0).astype(float)
    x = np.clip(1.0 - outside / blend, 0.0, 1.0)
    return x * x * x * (x * (6 * x - 15) + 10)


def reach(motion: Motion, bone: int, targets: Vector3, w: np.ndarray, tolerance: float
          ) -> tuple[Motion, ReachReport]:
    """The motion with ``bone``'s head on ``targets`` (F, 3) by weight ``w`` (F,); see the module docstring.

    ``tolerance``: a miss larger than this (skeleton units) where w is 1 is reported as unreached.
    """
    chain = arm_chain(motion.skeleton, bone)
    targets = np.broadcast_to(np.asarray(targets, float), (motion.n_frames, 3))
    w = np.asarray(w, float)
    wrist = fk.local2global(motion.skeleton, motion.rotations, motion.locations, motion.scales,
                            joints=[chain[2]])[:, 0, :3, 3]
    goal = wrist + w[:, None] * (targets - wrist)
    limit = chain_extension(motion, chain)
    solved, solution = solve_chain(motion, chain, goal, max_reach=limit, keep_end="local")
    # Frames of weight 0 keep the source's numbers exactly (a solve for the source's own end is only
    # close to it).
    rotations = np.where((w > 0)[:, None, None], solved.rotations, motion.rotations)
    miss = np.where(w == 1.0, np.linalg.norm(solution.end - targets, axis=-1), 0.0)
    report = ReachReport(chain, w, miss, miss > tolerance, limit)
    return motion.with_rotations(rotations), report
