"""Poses and motions: every degree of freedom of a skeleton, over time.

A pose holds, per joint, a local rotation (w-first quaternion), a location (the
root's translation, and any other joint's offset channel) and a scale, all in the
joint's local space (Blender's ``matrix_basis`` channels). A ``Motion`` stores poses
sampled at a fixed rate as dense arrays (frames x joints x ...); a ``KeyframedMotion``
stores poses at arbitrary increasing times. Both are sampled by time with
``sample(t)``: find the segment, the normalised time ``u`` within it, then slerp
rotations and lerp locations and scales.

Times are seconds; ``Motion`` frame k is at ``start_time + k / fps``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import transforms as tf

# t * fps within this relative distance of an integer is that integer, so every
# k / fps maps back to frame k exactly despite rounding (e.g. fps = 30000/1001).
_SNAP = 1e-9


@dataclass(eq=False)
class Pose:
    """Arrays with a leading batch shape: rotations (..., J, 4), locations and scales (..., J, 3)."""
    rotations: np.ndarray
    locations: np.ndarray
    scales: np.ndarray


def _channels(skeleton, frames, rotations, locations, scales):
    n = skeleton.n_joints
    rotations = np.asarray(rotations, dtype=np.float64)
    if rotations.ndim != 3 or rotations.shape[1:] != (n, 4):
        raise ValueError(f"rotations must have shape (frames, {n}, 4), got {rotations.shape}")
    f = rotations.shape[0]
    if frames is not None and f != frames:
        raise ValueError(f"expected {frames} poses, got {f}")
    if f < 1:
        raise ValueError("a motion needs at least one pose")
    locations = np.zeros((f, n, 3)) if locations is None else np.asarray(locations, dtype=np.float64)
    scales = np.ones((f, n, 3)) if scales is None else np.asarray(scales, dtype=np.float64)
    for name, arr in (("locations", locations), ("scales", scales)):
        if arr.shape != (f, n, 3):
            raise ValueError(f"{name} must have shape ({f}, {n}, 3), got {arr.shape}")
    for name, arr in (("rotations", rotations), ("locations", locations), ("scales", scales)):
        if not np.isfinite(arr).all():
            bad = np.argwhere(~np.isfinite(arr))[0]
            raise ValueError(f"{name} has a non-finite value at frame {bad[0]}, joint {skeleton.names[bad[1]]!r}")
    return rotations, locations, scales


def _sample_segments(pose, seg, u):
    """Poses between pose(seg) and pose(seg + 1) at u; only one gather when every u is 0."""
    if not np.any(u):  # every time falls on a stored pose (e.g. same-rate sampling)
        return pose(seg)
    return _interpolate(pose(seg), pose(seg + 1), u)


def _interpolate(a, b, u):
    """Interpolate poses a and b (same batch shape) at u (batch shape)."""
    uu = u[..., None, None]
    return Pose(tf.quat_slerp(a.rotations, b.rotations, u[..., None]),
                a.locations + (b.locations - a.locations) * uu,
                a.scales + (b.scales - a.scales) * uu)


class Motion:
    """Poses at a fixed frame rate: ``fps`` poses per second, ``n_frames`` in all."""

    def __init__(self, skeleton, fps, rotations, locations=None, scales=None, start_time=0.0):
        fps = float(fps)
        if not np.isfinite(fps) or fps <= 0:
            raise ValueError(f"fps must be a positive number, got {fps}")
        self.skeleton = skeleton
        self.fps = fps
        self.start_time = float(start_time)
        self.rotations, self.locations, self.scales = _channels(skeleton, None, rotations, locations, scales)

    @property
    def n_frames(self):
        return self.rotations.shape[0]

    def __len__(self):
        return self.n_frames

    @property
    def dt(self):
        return 1.0 / self.fps

    @property
    def duration(self):
        """(N - 1) * dt: the time from the first pose to the last."""
        return (self.n_frames - 1) / self.fps

    @property
    def times(self):
        return self.start_time + np.arange(self.n_frames) / self.fps

    def pose(self, frame):
        return Pose(self.rotations[frame], self.locations[frame], self.scales[frame])

    def segment(self, t, loop=False):
        """Segment index floor((t - start) / dt) and normalised time u in [0, 1] for times t.

        Times outside the motion clamp to its ends (or wrap when ``loop``). The last
        pose is reached as segment N-2 with u = 1, so it is reproduced exactly.
        """
        f = (np.asarray(t, dtype=np.float64) - self.start_time) * self.fps
        return _segment_from_frame(f, self.n_frames, loop)

    def sample(self, t, loop=False):
        """Poses at times t (any shape): Pose with arrays of shape t.shape + (J, ...)."""
        seg, u = self.segment(t, loop)
        if self.n_frames == 1:
            return self.pose(np.zeros_like(seg))
        return _sample_segments(self.pose, seg, u)

    def copy(self):
        return Motion(self.skeleton, self.fps, self.rotations.copy(), self.locations.copy(),
                      self.scales.copy(), self.start_time)


class KeyframedMotion:
    """Poses at increasing, not necessarily uniform, times ``times`` (seconds)."""

    def __init__(self, skeleton, times, rotations, locations=None, scales=None):
        times = np.asarray(times, dtype=np.float64).reshape(-1)
        if times.size < 1 or not np.isfinite(times).all():
            raise ValueError("key times must be finite and at least one")
        if np.any(np.diff(times) <= 0):
            raise ValueError("key times must be strictly increasing")
        self.skeleton = skeleton
        self.times = times
        self.rotations, self.locations, self.scales = _channels(skeleton, times.size, rotations, locations, scales)

    @property
    def n_keys(self):
        return self.times.size

    @property
    def duration(self):
        return float(self.times[-1] - self.times[0])

    def pose(self, key):
        return Pose(self.rotations[key], self.locations[key], self.scales[key])

    def segment(self, t, loop=False):
        t = np.asarray(t, dtype=np.float64)
        t0, t1 = self.times[0], self.times[-1]
        if loop and t1 > t0:
            t = t0 + np.mod(t - t0, t1 - t0)
        t = np.clip(t, t0, t1)
        n = self.times.size
        if n == 1:
            return np.zeros(t.shape, np.int64), np.zeros(t.shape)
        # A time a rounding error away from a key is that key, so keys are exact.
        near = np.clip(np.searchsorted(self.times, t), 1, n - 1)
        near = np.where(np.abs(self.times[near - 1] - t) < np.abs(self.times[near] - t), near - 1, near)
        key_t = self.times[near]
        t = np.where(np.abs(t - key_t) <= _SNAP * np.maximum(1.0, np.abs(key_t)), key_t, t)
        seg = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, n - 2)
        u = (t - self.times[seg]) / (self.times[seg + 1] - self.times[seg])
        return seg, u

    def sample(self, t, loop=False):
        seg, u = self.segment(t, loop)
        if self.n_keys == 1:
            return self.pose(seg)
        return _sample_segments(self.pose, seg, u)

    def resampled(self, fps):
        """The fixed-rate Motion through these keys, starting at the first key."""
        n = int(np.floor(self.duration * fps + _SNAP)) + 1
        t = self.times[0] + np.arange(n) / fps
        p = self.sample(t)
        return Motion(self.skeleton, fps, p.rotations, p.locations, p.scales, start_time=self.times[0])


def _segment_from_frame(f, n_frames, loop):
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
