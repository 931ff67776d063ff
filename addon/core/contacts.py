"""Foot contacts: per foot, the frames where it stands on the ground, and the spans they make.

Shared by the quality numbers (foot slide), the transition's cut search (same-phase cuts) and
what needs planted feet next (foot locking, terrain IK). Everything is measured in units of
the body, so a centimetre rig and a metre rig, a 30 fps and a 120 fps take of one motion
give the same contacts.

* Feet: found by topology and pose, not by name: the end effectors lowest in the first pose
  (within ``FOOT_BAND`` of the body's height of the lowest joint), or given.
* Leg length: the mean, over the feet, of the chain's length from the body's root (the
  pelvis, ``body.body_root``) down to the foot, in the first pose. Every threshold is a share
  of it.
* Floor: a low percentile (``FLOOR_PERCENTILE``) of the feet's heights over the clip, so a
  few noisy frames below the floor do not move it.
* Ground velocity: the ground the feet stand on may move. On an in-place cycle (a treadmill
  walk, a game's in-place loop) the body stays put and a planted foot slides backwards at
  walking speed: it is never slow in world terms. The stance feet share that one velocity:
  the median ground-plane velocity of the feet while they are low, refined once over the
  low samples near it. It is taken as the ground's when a planted foot could not move that
  fast on still ground (faster than ``CONTACT_SPEED``) and the body moves relative to the
  stance feet more than it travels in the world (its travel: the body root's mean
  ground-plane velocity); otherwise the ground is still, and a slow common drift of the
  feet is what it is: sliding, which the foot slide reports. (On a treadmill a drift of
  the feet cannot be told from the belt's speed: it is taken as the belt's.)
* Contact: a foot within ``CONTACT_HEIGHT`` leg lengths of the floor and slower than
  ``CONTACT_SPEED`` leg lengths per second relative to the ground, for at least
  ``MIN_SPAN_SECONDS`` in a row.

Positions are (F, J, 3) joint positions in a space where ``up`` is up (the world).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import fk
from .body import body_root
from .skeleton import Skeleton
from .transforms import Vector3

FOOT_BAND = 0.25           # feet: end effectors this low (share of the body's height) in the first pose
FLOOR_PERCENTILE = 5.0     # the floor: this percentile of the feet's heights over the clip
CONTACT_HEIGHT = 0.08      # contact: this close to the floor (leg lengths)
CONTACT_SPEED = 0.4        # contact: slower than this relative to the ground (leg lengths per second)
MIN_SPAN_SECONDS = 0.1     # contact spans shorter than this are dropped (a foot brushing the floor)


@dataclass(frozen=True)
class Contacts:
    """The contacts of one clip: which feet, when, and the numbers they were found with."""
    feet: list[int]                      # joint ids
    mask: np.ndarray                     # (F, len(feet)) bool: foot in contact at each frame
    spans: list[list[tuple[int, int]]]   # per foot: (first, last) frame of each contact, inclusive
    leg_length: float                    # the body's size, in the positions' units
    floor: float                         # the floor's height along up, in the positions' units
    ground_velocity: np.ndarray          # (3,) velocity of the ground the feet stand on (units per second)

    @property
    def ground_speed(self) -> float:
        return float(np.linalg.norm(self.ground_velocity))


def find_feet(skeleton: Skeleton, positions: Vector3, up: Vector3) -> list[int]:
    """Joint ids of the feet: the end effectors lowest in the first pose (see the module docstring)."""
    h = positions[0] @ _unit(up)
    height = max(float(h.max() - h.min()), 1e-9)
    return [j for j in skeleton.end_effectors if h[j] <= h.min() + FOOT_BAND * height]


def leg_length(skeleton: Skeleton, positions: Vector3, up: Vector3, feet: list[int]) -> float:
    """Mean length of the chains from the body's root down to each foot in the first pose (at least
    a tenth of the body's height, so a rig whose feet hang from the root still has a size)."""
    pose = np.asarray(positions[0], float)
    root = body_root(skeleton, pose, up)
    lengths = []
    for foot in feet:
        chain = [foot] + skeleton.ancestors(foot)
        below = chain[:chain.index(root)] if root in chain else chain[:-1]
        lengths.append(sum(float(np.linalg.norm(pose[j] - pose[skeleton.parents[j]])) for j in below))
    h = pose @ _unit(up)
    return max(float(np.mean(lengths)) if lengths else 0.0, 0.1 * float(h.max() - h.min()), 1e-9)


def detect(skeleton: Skeleton, positions: Vector3, fps: float, up: Vector3,
           feet: list[int] | None = None, floor: float | None = None) -> Contacts:
    """The contacts of the clip ``positions`` (F, J, 3) at ``fps`` (feet found when not given; the floor,
    a height along ``up``, found when not given)."""
    up = _unit(up)
    feet = find_feet(skeleton, positions, up) if feet is None else list(feet)
    leg = leg_length(skeleton, positions, up, feet)
    p = np.asarray(positions, float)[:, feet]
    h = p @ up
    if floor is None:
        floor = float(np.percentile(h, FLOOR_PERCENTILE)) if h.size else 0.0
    low = h <= floor + CONTACT_HEIGHT * leg
    v = ground_velocities(p, fps, up)
    ground = ground_velocity(v, low, CONTACT_SPEED * leg, body_travel(skeleton, positions, fps, up))
    slow = np.linalg.norm(v - ground, axis=-1) <= CONTACT_SPEED * leg
    min_frames = max(1, int(np.ceil(MIN_SPAN_SECONDS * fps - 1e-9)))
    spans = [contact_spans(low[:, k] & slow[:, k], min_frames) for k in range(len(feet))]
    return Contacts(feet, spans_mask(spans, len(p), len(feet)), spans, leg, floor, ground)


def motion_contacts(motion, up: Vector3, feet: list[int] | None = None, frames: np.ndarray | None = None,
                    floor: float | None = None) -> Contacts:
    """The contacts of a motion (a ``Motion``, or anything with its ``skeleton``, ``fps``, ``n_frames``
    and ``take``) over ``frames`` (default: all), in its skeleton's space (``up`` given there):
    the mask and spans are full length, False outside ``frames``."""
    frames = np.arange(motion.n_frames) if frames is None else np.asarray(frames, np.int64)
    part = motion.take(frames)
    g = fk.local2global(part.skeleton, part.rotations, part.locations, part.scales)
    found = detect(part.skeleton, fk.joint_positions(g), motion.fps, up, feet, floor)
    mask = np.zeros((motion.n_frames, len(found.feet)), bool)
    mask[frames] = found.mask
    spans = [[(int(frames[a]), int(frames[b])) for a, b in foot] for foot in found.spans]
    return Contacts(found.feet, mask, spans, found.leg_length, found.floor, found.ground_velocity)


def ground_velocities(p: Vector3, fps: float, up: Vector3) -> np.ndarray:
    """(F, K, 3) ground-plane velocities per second of (F, K, 3) points (central differences,
    one-sided at the ends; zero for a single frame)."""
    if len(p) < 2:
        return np.zeros(p.shape)
    v = np.gradient(p, axis=0) * fps
    return v - (v @ up)[..., None] * up


def ground_velocity(v: np.ndarray, low: np.ndarray, speed: float, travel: np.ndarray) -> np.ndarray:
    """(3,) the ground's velocity (see the module docstring): the velocity the stance feet share
    when the feet's velocities ``v`` (F, K, 3) where they are ``low`` (F, K) say the ground moves
    (faster than ``speed``, and the body's ``travel`` velocity (3,) slower than it moves over
    them), else zero."""
    samples = v[low]
    if not len(samples):
        return np.zeros(3)
    estimate = np.median(samples, axis=0)
    near = samples[np.linalg.norm(samples - estimate, axis=-1) <= speed]
    stance = np.median(near, axis=0) if len(near) else estimate
    moving = np.linalg.norm(stance) > speed and np.linalg.norm(travel - stance) > np.linalg.norm(travel)
    return stance if moving else np.zeros(3)


def body_travel(skeleton: Skeleton, positions: Vector3, fps: float, up: Vector3) -> np.ndarray:
    """(3,) the body root's mean ground-plane velocity over the clip (units per second)."""
    if len(positions) < 2:
        return np.zeros(3)
    root = body_root(skeleton, positions[0], up)
    d = (positions[-1, root] - positions[0, root]) * fps / (len(positions) - 1)
    return d - (d @ up) * up


def contact_spans(mask: np.ndarray, min_frames: int = 1) -> list[tuple[int, int]]:
    """(first, last) frames (inclusive) of the runs of True in ``mask`` at least ``min_frames`` long."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    starts, ends = edges[0::2], edges[1::2] - 1
    return [(int(s), int(e)) for s, e in zip(starts, ends) if e - s + 1 >= min_frames]


def spans_mask(spans: list[list[tuple[int, int]]], n_frames: int, n_feet: int) -> np.ndarray:
    """(n_frames, n_feet) bool: True inside each foot's spans."""
    mask = np.zeros((n_frames, n_feet), bool)
    for k, foot_spans in enumerate(spans):
        for first, last in foot_spans:
            mask[first:last + 1, k] = True
    return mask


def _unit(v: Vector3) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)
