"""Resample a motion to another frame rate, duration or speed, keeping its timing.

Output sample k is at output time k / fps_out and reads the source at time
``min(k / fps_out * speed, source.duration)``: the first and last poses are the
source's first and last, nothing is extrapolated. ``speed`` is 1 for a pure
frame-rate change, ``D_src / D_out`` for a target duration, and the factor itself
for a speed factor.
"""
from __future__ import annotations

import numpy as np

from .. import transforms as tf
from ..errors import InputError
from ..motion import Motion

METHODS = ("slerp", "cubic")


_NTSC_BASES = (24, 30, 48, 60, 120, 240)


def standard_rate(fps):
    """A typed 23.976, 29.97 or 59.94 means the NTSC rate n * 1000 / 1001; others are kept."""
    fps = float(fps)
    whole = round(fps * 1.001)
    if whole in _NTSC_BASES and abs(fps - whole) > 1e-6 and abs(fps * 1.001 - whole) < 0.005:
        return whole * 1000 / 1001
    return fps


def output_plan(source, fps=None, duration=None, factor=None):
    """(fps_out, speed, n_frames) for a target fps, duration (seconds) or speed factor."""
    fps_out = source.fps if fps is None else float(fps)
    if not np.isfinite(fps_out) or fps_out <= 0:
        raise InputError(f"target frame rate must be positive, got {fps_out:g}")
    if duration is not None and factor is not None:
        raise InputError("give a target duration or a speed factor, not both")
    speed = 1.0
    if duration is not None:
        duration = float(duration)
        if not np.isfinite(duration) or duration <= 0:
            raise InputError(f"target duration must be positive seconds, got {duration:g}")
        if source.duration == 0:
            raise InputError("a single-pose motion has no duration to stretch")
        speed = source.duration / duration
    if factor is not None:
        speed = float(factor)
        if not np.isfinite(speed) or speed <= 0:
            raise InputError(f"speed factor must be positive, got {speed:g}")
    n = int(round(source.duration / speed * fps_out)) + 1
    return fps_out, speed, n


def resample(source, fps=None, duration=None, factor=None, method="slerp", lowpass=False):
    """A new Motion at ``fps`` (default: the source's) retimed by ``duration`` or ``factor``."""
    if method not in METHODS:
        raise InputError(f"resample method must be one of {', '.join(METHODS)}, got {method!r}")
    fps_out, speed, n = output_plan(source, fps, duration, factor)
    times = np.minimum(np.arange(n) / fps_out * speed, source.duration)
    times[-1] = source.duration  # land exactly on the last pose
    src = source
    rate_out = fps_out / speed  # source seconds per output sample, as a rate
    if lowpass and rate_out < source.fps:
        src = _lowpassed(source, source.fps / rate_out)
    if method == "cubic":
        rot, loc, scale = _cubic_sample(src, times)
    else:
        p = src.sample(times)
        rot, loc, scale = p.rotations, p.locations, p.scales
    return Motion(source.skeleton, fps_out, rot, loc, scale)


def retime_frame(frame, frame_start, source_fps, target_fps, speed):
    """Where source frame ``frame`` lands in the output (same start frame)."""
    t = (np.asarray(frame, float) - frame_start) / source_fps
    return frame_start + t / speed * target_fps


def _continuous(q):
    return tf.quat_hemisphere_continuity(q, axis=0)


def _lowpassed(motion, ratio):
    """Gaussian low-pass before decimating by ``ratio`` (sigma = ratio / 2 source frames)."""
    sigma = 0.5 * ratio
    radius = int(np.ceil(3 * sigma))
    kernel = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma) ** 2)
    kernel /= kernel.sum()

    def smooth(a):
        padded = np.concatenate([np.repeat(a[:1], radius, 0), a, np.repeat(a[-1:], radius, 0)], 0)
        out = np.zeros_like(a)
        for i, w in enumerate(kernel):  # loop over taps (a handful), vectorised over frames
            out += w * padded[i:i + len(a)]
        return out

    rot = smooth(_continuous(motion.rotations))
    rot /= np.linalg.norm(rot, axis=-1, keepdims=True)
    return Motion(motion.skeleton, motion.fps, rot, smooth(motion.locations), smooth(motion.scales))


def _cubic_sample(motion, times):
    """Catmull-Rom through the poses (quaternion components kept continuous, then normalised)."""
    n = motion.n_frames
    seg, u = motion.segment(times)
    if n == 1:
        return motion.rotations[seg], motion.locations[seg], motion.scales[seg]
    idx = [np.clip(seg + d, 0, n - 1) for d in (-1, 0, 1, 2)]
    u2, u3 = u * u, u * u * u
    w = [(-u3 + 2 * u2 - u) / 2, (3 * u3 - 5 * u2 + 2) / 2, (-3 * u3 + 4 * u2 + u) / 2, (u3 - u2) / 2]

    def spline(a):
        return sum(wi[:, None, None] * a[i] for wi, i in zip(w, idx))

    rot = spline(_continuous(motion.rotations))
    rot /= np.linalg.norm(rot, axis=-1, keepdims=True)
    return rot, spline(motion.locations), spline(motion.scales)
