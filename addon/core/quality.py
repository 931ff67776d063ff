"""What a technical director checks after an edit: the seam, foot skating, quaternion sign flips.

Everything here reads world-space joint positions (frames x joints x 3, in metres:
Blender's unit) and reports centimetres, so numbers from different rigs compare.
Up is a unit vector in the same space (the world's +Z for Blender scenes).

* Seam: the per-frame step of every joint at a frame (how far it moves from the
  frame before) and the step of that step (the velocity change), against the
  largest steps the clip makes on its own nearby.
* Feet: found by topology and pose, not by name: the end effectors that are lowest
  in the first frame (within a quarter of the body's height of the lowest joint).
* Contact: a foot is in contact where it is low (within 4% of the body's height of
  its lowest point in the clip) and slow (under 30% of the body's height per second).
  Foot slide is the mean ground-plane speed of the feet while in contact.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .skeleton import Skeleton
from .transforms import QuatWXYZ, Vector3

CM = 100.0                 # centimetres per metre
_FOOT_BAND = 0.25          # feet: end effectors this low (share of body height) in the first frame
_CONTACT_HEIGHT = 0.04     # contact: this close (share of body height) to the foot's lowest point
_CONTACT_SPEED = 0.3       # contact: slower than this (body heights per second)


def body_height(positions: Vector3, up: Vector3) -> float:
    """Extent of the first frame's joints along ``up`` (at least 1e-9)."""
    h = positions[0] @ np.asarray(up, float)
    return float(max(h.max() - h.min(), 1e-9))


def find_feet(skeleton: Skeleton, positions: Vector3, up: Vector3) -> list:
    """Joint ids of the feet: end effectors lowest in the first frame (see the module docstring)."""
    h = positions[0] @ np.asarray(up, float)
    height = body_height(positions, up)
    ends = skeleton.end_effectors
    return [j for j in ends if h[j] <= h.min() + _FOOT_BAND * height]


def contacts(positions: Vector3, feet: list, fps: float, up: Vector3, height: float) -> np.ndarray:
    """(F, len(feet)) bool: each foot low and slow at each frame."""
    up = np.asarray(up, float)
    p = positions[:, feet]
    h = p @ up
    low = h <= h.min(axis=0, keepdims=True) + _CONTACT_HEIGHT * height
    speed = _ground_speed(p, fps, up)
    return low & (speed <= _CONTACT_SPEED * height)


def _ground_speed(p: Vector3, fps: float, up: Vector3) -> np.ndarray:
    """(F, K) ground-plane speed per second of (F, K, 3) points (central differences, one-sided at ends)."""
    if len(p) < 2:
        return np.zeros(p.shape[:2])
    v = np.gradient(p, axis=0) * fps
    v = v - (v @ up)[..., None] * up
    return np.linalg.norm(v, axis=-1)


def foot_slide(positions: Vector3, feet: list, fps: float, up: Vector3, height: float | None = None) -> float:
    """Mean ground-plane speed (cm/s) of the feet over the frames where they are in contact (0 if never)."""
    if not feet:
        return 0.0
    height = body_height(positions, up) if height is None else height
    c = contacts(positions, feet, fps, up, height)
    if not c.any():
        return 0.0
    speed = _ground_speed(positions[:, feet], fps, np.asarray(up, float))
    return float(speed[c].mean() * CM)


def steps(positions: Vector3) -> np.ndarray:
    """(F, J) distance each joint moves from the frame before (0 for the first frame)."""
    out = np.zeros(positions.shape[:2])
    out[1:] = np.linalg.norm(np.diff(positions, axis=0), axis=-1)
    return out


def velocity_steps(positions: Vector3) -> np.ndarray:
    """(F, J) size of the change of each joint's per-frame displacement at each frame (0 for the first two)."""
    out = np.zeros(positions.shape[:2])
    if len(positions) > 2:
        out[2:] = np.linalg.norm(np.diff(positions, n=2, axis=0), axis=-1)
    return out


@dataclass(frozen=True)
class Seam:
    """Largest per-frame joint step and velocity step at a seam, and the clips' own nearby (cm/frame)."""
    step: float
    velocity_step: float
    own_step_a: float
    own_step_b: float

    def as_dict(self) -> dict:
        return {"step_cm": self.step, "velocity_step_cm": self.velocity_step,
                "a_step_cm": self.own_step_a, "b_step_cm": self.own_step_b}


def seam(out: Vector3, k: int, a: Vector3, ka: int, b: Vector3, kb: int, radius: int) -> Seam:
    """The seam of output positions ``out`` at frame ``k`` (k-1 to k, and the velocity change there),
    against the largest steps of clip ``a`` within ``radius`` frames of its frame ``ka`` and of
    clip ``b`` near ``kb``."""
    s, vs = steps(out), velocity_steps(out)
    window = slice(max(k, 1), min(k + 2, len(out)))
    return Seam(step=float(s[window].max(initial=0.0) * CM),
                velocity_step=float(vs[max(k, 2):min(k + 2, len(out))].max(initial=0.0) * CM),
                own_step_a=_own_step(a, ka, radius), own_step_b=_own_step(b, kb, radius))


def _own_step(p: Vector3, k: int, radius: int) -> float:
    s = steps(p)
    return float(s[max(1, k - radius):k + radius + 1].max(initial=0.0) * CM)


def sign_flips(rotations: QuatWXYZ) -> int:
    """Frame-to-frame sign flips (q_k . q_k+1 < 0) summed over joints of (F, J, 4) quaternions.

    Blender interpolates stored quaternion components one by one, so a flip between
    two keys plays as a spin the long way round between them.
    """
    if len(rotations) < 2:
        return 0
    return int(np.count_nonzero(np.sum(rotations[1:] * rotations[:-1], axis=-1) < 0))
