"""Poses and motions: every degree of freedom of a skeleton, over time.

A pose holds, per joint, a local rotation (w-first quaternion), a location (the
root's translation, and any other joint's offset channel) and a scale, all in the
joint's local space (Blender's ``matrix_basis`` channels). A ``Motion`` stores poses
sampled at a fixed rate as dense arrays (frames x joints x ...) and is sampled by time
with ``sample(t)``: find the segment, the normalised time ``u`` within it, then slerp
rotations and lerp locations and scales.

Times are seconds; ``Motion`` frame k is at ``start_time + k / fps``.

A channel that does not move (a bone's unkeyed location or scale, most of a mocap
skeleton's) may be stored as one pose repeated: a read-only ``constant_channel``
view that costs no memory however long the motion. Everything that reads channels
accepts it; sampling keeps it constant. Sampled poses may also be read-only views
of the stored arrays (when every time falls on a stored pose, in order): copy an
array before writing into it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from . import transforms as tf
from .arrays import Floats, Ints
from .skeleton import Skeleton
from .transforms import QuatWXYZ, Vector3

# t * fps within this relative distance of an integer is that integer, so every
# k / fps maps back to frame k exactly despite rounding (e.g. fps = 30000/1001).
_SNAP = 1e-9


def constant_channel(values: npt.ArrayLike, n_frames: int) -> Floats:
    """(n_frames, ...) read-only view of ``values`` (one pose's channel) on every frame."""
    values = np.asarray(values, dtype=np.float64)
    return np.broadcast_to(values, (int(n_frames),) + values.shape)


def is_constant(a: Floats) -> bool:
    """True for a channel array that holds one pose on every frame (``constant_channel``)."""
    return a.ndim > 0 and (a.shape[0] <= 1 or a.strides[0] == 0)


def _take(a: Floats, index: npt.ArrayLike) -> Floats:
    """``a[index]`` for frame indices, as a view where no copy is needed.

    A constant channel stays constant; an increasing run of consecutive frames is a
    read-only slice; any other index gathers (a copy).
    """
    index = np.asarray(index)
    if is_constant(a):
        return np.broadcast_to(a[0], index.shape + a.shape[1:])
    if index.ndim == 1 and index.size > 1 and index[-1] - index[0] == index.size - 1 \
            and np.all(np.diff(index) == 1):
        view = a[index[0]:index[-1] + 1]
        view.flags.writeable = False
        return view
    return a[index]


@dataclass(eq=False)
class Pose:
    """Arrays with a leading batch shape: rotations (..., J, 4), locations and scales (..., J, 3)."""
    rotations: QuatWXYZ     # (..., J, 4)
    locations: Vector3      # (..., J, 3)
    scales: Vector3         # (..., J, 3)


def _channels(skeleton: Skeleton, rotations: QuatWXYZ, locations: Vector3 | None,
              scales: Vector3 | None) -> tuple[QuatWXYZ, Vector3, Vector3]:
    """The channels as float64 arrays (absent ones constant: zero locations, unit scales), checked."""
    n = skeleton.n_joints
    rotations = np.asarray(rotations, dtype=np.float64)
    if rotations.ndim != 3 or rotations.shape[1:] != (n, 4):
        raise ValueError(f"rotations must have shape (frames, {n}, 4), got {rotations.shape}")
    f = rotations.shape[0]
    if f < 1:
        raise ValueError("a motion needs at least one pose")
    locations = constant_channel(np.zeros((n, 3)), f) if locations is None else np.asarray(locations, np.float64)
    scales = constant_channel(np.ones((n, 3)), f) if scales is None else np.asarray(scales, np.float64)
    for name, arr in (("locations", locations), ("scales", scales)):
        if arr.shape != (f, n, 3):
            raise ValueError(f"{name} must have shape ({f}, {n}, 3), got {arr.shape}")
    for name, arr in (("rotations", rotations), ("locations", locations), ("scales", scales)):
        stored = arr[:1] if is_constant(arr) else arr
        if not np.isfinite(stored).all():
            bad = np.argwhere(~np.isfinite(stored))[0]
            raise ValueError(f"{name} has a non-finite value at frame {bad[0]}, joint {skeleton.names[bad[1]]!r}")
    return rotations, locations, scales


def _sample_segments(motion: Motion, seg: Ints, u: Floats) -> Pose:
    """Poses between pose(seg) and pose(seg + 1) at u; only one gather when every u is 0."""
    if not np.any(u):  # every time falls on a stored pose (e.g. same-rate sampling)
        return motion.pose(seg)
    a, b = motion.pose(seg), motion.pose(seg + 1)
    uu = u[..., None, None]
    return Pose(tf.quat_slerp(a.rotations, b.rotations, u[..., None]),
                _lerp(motion.locations, a.locations, b.locations, uu),
                _lerp(motion.scales, a.scales, b.scales, uu))


def _lerp(stored: Floats, a: Floats, b: Floats, u: Floats) -> Floats:
    """a + (b - a) u for samples a, b of the channel ``stored`` (a itself if it never moves)."""
    return a if is_constant(stored) else a + (b - a) * u


class Motion:
    """Poses at a fixed frame rate: ``fps`` poses per second, ``n_frames`` in all."""

    skeleton: Skeleton
    fps: float
    start_time: float       # seconds, the time of frame 0
    rotations: QuatWXYZ     # (F, J, 4)
    locations: Vector3      # (F, J, 3)
    scales: Vector3         # (F, J, 3)

    def __init__(self, skeleton: Skeleton, fps: float, rotations: QuatWXYZ, locations: Vector3 | None = None,
                 scales: Vector3 | None = None, start_time: float = 0.0) -> None:
        fps = float(fps)
        if not np.isfinite(fps) or fps <= 0:
            raise ValueError(f"fps must be a positive number, got {fps}")
        self.skeleton = skeleton
        self.fps = fps
        self.start_time = float(start_time)
        self.rotations, self.locations, self.scales = _channels(skeleton, rotations, locations, scales)

    @property
    def n_frames(self) -> int:
        return self.rotations.shape[0]

    def __len__(self) -> int:
        return self.n_frames

    @property
    def dt(self) -> float:
        return 1.0 / self.fps

    @property
    def duration(self) -> float:
        """(N - 1) * dt: the time from the first pose to the last."""
        return (self.n_frames - 1) / self.fps

    @property
    def times(self) -> Floats:
        """(N,) the time of every frame, seconds."""
        return self.start_time + np.arange(self.n_frames) / self.fps

    def pose(self, frame: npt.ArrayLike) -> Pose:
        """The stored poses at frame indices ``frame`` (any shape), views where possible (see _take)."""
        return Pose(_take(self.rotations, frame), _take(self.locations, frame), _take(self.scales, frame))

    def take(self, frames: npt.ArrayLike) -> Motion:
        """A Motion of the stored poses at the (1-D) frame indices ``frames``, at this rate."""
        p = self.pose(np.asarray(frames, np.int64))
        return Motion(self.skeleton, self.fps, p.rotations, p.locations, p.scales)

    def segment(self, t: npt.ArrayLike, loop: bool = False) -> tuple[Ints, Floats]:
        """Segment index floor((t - start) / dt) and normalised time u in [0, 1] for times t.

        Times outside the motion clamp to its ends (or wrap when ``loop``). The last
        pose is reached as segment N-2 with u = 1, so it is reproduced exactly.
        """
        f = (np.asarray(t, dtype=np.float64) - self.start_time) * self.fps
        return _segment_from_frame(f, self.n_frames, loop)

    def sample(self, t: npt.ArrayLike, loop: bool = False) -> Pose:
        """Poses at times t (any shape): Pose with arrays of shape t.shape + (J, ...)."""
        seg, u = self.segment(t, loop)
        if self.n_frames == 1:
            return self.pose(np.zeros_like(seg))
        return _sample_segments(self, seg, u)

    def with_rotations(self, rotations: QuatWXYZ) -> Motion:
        """A Motion with new ``rotations`` and this one's locations and scales (shared, not copied)."""
        return Motion(self.skeleton, self.fps, rotations, self.locations, self.scales, self.start_time)

    def copy(self) -> Motion:
        """A deep copy: every channel a new writable array (constant ones too)."""
        return Motion(self.skeleton, self.fps, self.rotations.copy(), self.locations.copy(),
                      self.scales.copy(), self.start_time)


def _segment_from_frame(f: Floats, n_frames: int, loop: bool) -> tuple[Ints, Floats]:
    """Segment and u for fractional frame positions f (0 = first pose)."""
    last = n_frames - 1
    nearest = np.round(f)
    f = np.where(np.abs(f - nearest) <= _SNAP * np.maximum(1.0, np.abs(nearest)), nearest, f)
    if loop and last > 0:
        f = np.mod(f, last)
    f = np.clip(f, 0.0, float(last))
    if last == 0:
        return np.zeros(f.shape, np.int64), np.zeros(f.shape)
    seg = np.minimum(np.floor(f), last - 1).astype(np.int64)
    return seg, f - seg
