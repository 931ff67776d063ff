"""What a technical director checks after an edit: the seam, foot sliding, rotation-curve jumps.

Everything here reads joint positions (frames x joints x 3) in a space where ``up`` is up
and reports in the positions' own units; the adapter gives world positions in metres of
the scene and also divides by the body's size (``contacts.Contacts.leg_length``), so the
numbers of a centimetre rig and a metre rig compare.

* Seam: the per-frame step of every joint at a frame (how far it moves from the
  frame before) and the step of that step (the velocity change), against the
  largest steps the clip makes on its own nearby.
* Foot slide: the mean ground-plane speed of the feet relative to the ground they stand
  on (``contacts``: on an in-place cycle the ground moves) over the frames where they are
  in contact. It depends on the rate the positions are sampled at (finite differences of
  noisy capture grow with the rate): compare only numbers measured on one time grid.
* Sign flips (quaternion curves) and Euler jumps (Euler curves): what makes Blender spin
  the long way round between two keys.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .arrays import Floats
from .contacts import Contacts, contact_spans, ground_velocities
from .transforms import QuatWXYZ, Vector3

CM = 100.0                 # centimetres per metre (the seam's numbers)
TIGHT = 0.95               # a slide's frames: the shortest pair of frames at least this share of the farthest


def body_height(positions: Vector3, up: Vector3) -> float:
    """Extent of the first frame's joints along ``up`` (at least 1e-9)."""
    h = positions[0] @ np.asarray(up, float)
    return float(max(h.max() - h.min(), 1e-9))


def foot_slide(positions: Vector3, fps: float, up: Vector3, contacts: Contacts) -> float:
    """Mean ground-plane speed (the positions' units per second) of the feet relative to the ground
    (``contacts.ground_velocity``) over the frames where they are in contact (0 if never)."""
    if not contacts.feet or not contacts.mask.any():
        return 0.0
    up = np.asarray(up, float) / np.linalg.norm(up)
    v = ground_velocities(np.asarray(positions, float)[:, contacts.feet], fps, up) - contacts.ground_velocity
    return float(np.linalg.norm(v, axis=-1)[contacts.mask].mean())


@dataclass(frozen=True)
class Slide:
    """How far a planted foot slid: the largest distance over the ground between two of its frames
    in one planted span, and those frames."""
    foot: int                  # joint id
    distance: float            # the positions' units, relative to the ground
    first: int                 # the two frames (first < last)
    last: int


def worst_slide(positions: Vector3, fps: float, up: Vector3, feet: list[int], planted: np.ndarray,
                ground: np.ndarray) -> Slide | None:
    """The largest slide of a planted foot, or None (no span of two frames or more).

    ``planted`` (F, len(feet)): where each foot should stay put (the clip it comes from plants it
    there); ``ground`` (F, 3) or (3,): the ground's velocity per second (an in-place cycle's belt).
    In each planted span the foot's ground-plane position relative to the ground is compared at
    every pair of frames: the farthest pair is the slide ("27 cm over frames 229-244"; of the pairs
    within TIGHT of it, the shortest), so a foot that skates and then stands reports the skate, not
    its capture jitter over the whole span.
    """
    if not feet or len(positions) < 2:
        return None
    up = np.asarray(up, float) / np.linalg.norm(up)
    p = np.asarray(positions, float)[:, feet]                                  # (F, K, 3)
    g = np.broadcast_to(np.asarray(ground, float), (len(p), 3))
    # Where the ground carried a point standing on it: its velocity integrated frame to frame.
    carried = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (g[1:] + g[:-1]) / fps, axis=0)])
    rel = p - carried[:, None, :]
    rel -= (rel @ up)[..., None] * up
    worst: Slide | None = None
    for k, foot in enumerate(feet):
        for first, last in contact_spans(planted[:, k], 2):
            q = rel[first:last + 1, k]
            d = np.linalg.norm(q[:, None, :] - q[None, :, :], axis=-1)       # spans are short (the seam's window)
            # The shortest pair within TIGHT of the farthest: the frames the slide happens over, not the
            # still frames around it.
            i, j = np.nonzero(np.triu(d >= TIGHT * d.max()) & (d > 0)) if d.max() > 0 else (np.zeros(1, int),) * 2
            shortest = int(np.argmin(j - i))
            i, j = int(i[shortest]), int(j[shortest])
            if worst is None or d[i, j] > worst.distance:
                worst = Slide(int(foot), float(d[i, j]), first + int(i), first + int(j))
    return worst


def steps(positions: Vector3) -> Floats:
    """(F, J) distance each joint moves from the frame before (0 for the first frame)."""
    out = np.zeros(positions.shape[:2])
    out[1:] = np.linalg.norm(np.diff(positions, axis=0), axis=-1)
    return out


def velocity_steps(positions: Vector3) -> Floats:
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


def euler_jumps(angles: Floats) -> int:
    """Jumps of more than 180 degrees (pi) between consecutive keys of Euler angle curves, (N, k)
    radians summed over the k curves: Blender plays such a jump as a turn of more than half a
    revolution between two keys, where the same pose was one whole turn nearer."""
    a = np.asarray(angles, float)
    if len(a) < 2:
        return 0
    return int(np.count_nonzero(np.abs(np.diff(a, axis=0)) > np.pi))
