"""Resample a motion to another frame rate, duration or speed, keeping its timing.

Output sample k is at output time k / fps_out and reads the source at time
``min(k / fps_out * speed, source.duration)``: the first and last poses are the
source's first and last, nothing is extrapolated. ``speed`` is 1 for a pure
frame-rate change, ``D_src / D_out`` for a target duration, and the factor itself
for a speed factor. ``plan`` computes this timing once for every caller.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import transforms as tf
from ..edit import EditSpec
from ..errors import InputError
from ..motion import Motion
from ..options import MAX_FRAME, Choice, Cli, Options, option, parse_rate

# What a Blender scene can play and hold (RenderSettings.fps, .fps_base; MAXFRAME).
SCENE_FPS_MAX = 32767           # RenderSettings.fps is a whole number 1..32767
FPS_BASE_MIN, FPS_BASE_MAX = 1e-5, 1e6
FPS_MIN = 1.0 / FPS_BASE_MAX    # 1 fps over the largest base
MAX_KEYS = 100_000_000          # output frames x F-curves an edit may write (about 8 GB of Blender keys)

TARGETS = (Choice("FPS", "Frame Rate", "Same timing at another frame rate"),
           Choice("DURATION", "Duration", "Stretch or squash the action to a duration in seconds"),
           Choice("FACTOR", "Speed", "Play the action faster or slower by a factor"))
METHOD_CHOICES = (Choice("slerp", "Linear", "Blend neighbouring poses in a straight line, rotations along the "
                                             "shortest arc (slerp), as Blender plays linear keys"),
                  Choice("cubic", "Smooth", "Cubic (Catmull-Rom) through the source poses"))
METHODS = tuple(c.id for c in METHOD_CHOICES)


@dataclass(frozen=True)
class ResampleOptions(Options):
    """Resample: rebuild an action at another frame rate, duration or speed."""
    action: str = option("", "action", "Action", "Source action (default: the armature's current one)",
                         cli=Cli(flags=("--action",), metavar="X", help="action to read (default: the armature's)"))
    target: str = option("FPS", "choice", "Target", "What to change: the frame rate, the duration or the speed",
                         choices=TARGETS, cli=None)
    fps: float = option(30.0, "float", "FPS", "Frame rate of the new action (29.97 means 30000/1001)",
                        unit="FPS", min=FPS_MIN, max=float(SCENE_FPS_MAX), soft_min=1.0, soft_max=240.0,
                        precision=3,
                        shown=lambda o: o.target == "FPS",
                        cli=Cli(parse=parse_rate, group="target", required=True, sets={"target": "FPS"},
                                help="target frame rate: 30, 29.97 or 30000/1001"))
    duration: float = option(1.0, "float", "Duration", "Duration of the new action in seconds",
                             unit="SECONDS", min=0.0, min_exclusive=True, shown=lambda o: o.target == "DURATION",
                             cli=Cli(metavar="S", group="target", sets={"target": "DURATION"},
                                     help="target duration in seconds"))
    factor: float = option(1.0, "float", "Speed", "Speed factor (2 plays twice as fast)",
                           unit="FACTOR", min=0.0, min_exclusive=True, soft_max=10.0,
                           shown=lambda o: o.target == "FACTOR",
                           cli=Cli(metavar="K", group="target", sets={"target": "FACTOR"},
                                   help="speed factor (2 = twice as fast)"))
    method: str = option("slerp", "choice", "Method", "How poses between source frames are made",
                         choices=METHOD_CHOICES, advanced=True)
    lowpass: bool = option(False, "bool", "Low-pass", "Filter before downsampling", advanced=True,
                           cli=Cli(help="low-pass filter before downsampling"))
    set_scene: bool = option(True, "bool", "Set Scene FPS",
                             "Set the scene's fps and frame range so timing is unchanged",
                             # drawn with a frame rate only (a duration or speed keeps the rate; the range
                             # follows the same setting)
                             drawn=lambda o: o.target == "FPS",
                             cli=Cli(flags=("--keep-scene-fps",), invert=True,
                                     help="leave the scene's fps and frame range alone"))

    def check(self) -> None:
        if self.target == "FPS":
            scene_rate(self.fps)        # a rate Blender's scene can be set to

    def target_fps(self) -> float | None:
        return self.fps if self.target == "FPS" else None

    def target_duration(self) -> float | None:
        return self.duration if self.target == "DURATION" else None

    def target_factor(self) -> float | None:
        return self.factor if self.target == "FACTOR" else None


def summary(options: ResampleOptions) -> str:
    """What a resample with ``options`` will do (the button's tooltip)."""
    if options.target == "DURATION":
        return f"Stretch or squash the action to {options.duration:g} s"
    if options.target == "FACTOR":
        return f"Play the action {options.factor:g} times as fast"
    return f"Rebuild the action at {options.fps:g} fps, keeping its timing"


SPEC = EditSpec(name="resample", options=ResampleOptions, label="Resample Motion",
                description="Rebuild the action at another frame rate, duration or speed",
                operator="resample", icon="TIME", button="Resample", summary=summary)


@dataclass(frozen=True)
class Plan:
    """The output's timing: ``n`` samples at ``fps``, reading the source at ``source_times``."""
    fps: float
    speed: float
    n: int
    source_duration: float

    @property
    def source_times(self) -> np.ndarray:
        """Source seconds of every output sample; the last is exactly the source's last pose."""
        t = np.minimum(np.arange(self.n) / self.fps * self.speed, self.source_duration)
        t[-1] = self.source_duration
        return t

    @property
    def duration(self) -> float:
        return (self.n - 1) / self.fps

    @property
    def retime_speed(self) -> float:
        """Source seconds per output second actually achieved (rounding to whole frames)."""
        return self.source_duration / self.duration if self.duration > 0 else 1.0


_NTSC_BASES = (24, 30, 48, 60, 120, 240)


def standard_rate(fps: float) -> float:
    """A typed 23.976, 29.97 or 59.94 means the NTSC rate n * 1000 / 1001; others are kept."""
    fps = float(fps)
    whole = round(fps * 1.001)
    if whole in _NTSC_BASES and abs(fps - whole) > 1e-6 and abs(fps * 1.001 - whole) < 0.005:
        return whole * 1000 / 1001
    return fps


def scene_rate(fps: float) -> tuple[int, float]:
    """(fps, fps_base) a Blender scene plays ``fps`` at: a whole fps over a base, e.g. 29.97 -> (30, 1.001).

    A rate no scene can be set to (above SCENE_FPS_MAX, or so slow that the base is
    past FPS_BASE_MAX) is an InputError naming the limit.
    """
    fps = standard_rate(fps)
    if not np.isfinite(fps) or fps <= 0:
        raise InputError(f"the frame rate must be positive, got {fps:g}")
    whole = max(1, int(round(fps)))
    base = whole / fps
    if whole > SCENE_FPS_MAX:
        raise InputError(f"a frame rate of {fps:g} fps is more than Blender's scenes play ({SCENE_FPS_MAX} fps)")
    if not FPS_BASE_MIN <= base <= FPS_BASE_MAX:
        raise InputError(f"a frame rate of {fps:g} fps needs an fps base of {base:g}: Blender's is "
                         f"{FPS_BASE_MIN:g} to {FPS_BASE_MAX:g} (rates from {FPS_MIN:g} fps)")
    return whole, base


def plan(source_duration: float, source_fps: float, fps: float | None = None, duration: float | None = None,
         factor: float | None = None, first_frame: float = 0.0, curves: int = 1) -> Plan:
    """The output timing of a source ``source_duration`` seconds long (from its first pose to its
    last) for a target fps (default: ``source_fps``), duration (seconds) or speed factor.

    The output starts on ``first_frame`` and has ``curves`` F-curves: one that would end past
    Blender's last frame (MAX_FRAME) or hold more than MAX_KEYS keys is an InputError, before
    anything is allocated.
    """
    source_duration = float(source_duration)
    fps_out = source_fps if fps is None else float(fps)
    if not np.isfinite(fps_out) or fps_out <= 0:
        raise InputError(f"target frame rate must be positive, got {fps_out:g}")
    if duration is not None and factor is not None:
        raise InputError("give a target duration or a speed factor, not both")
    speed = 1.0
    if duration is not None:
        duration = float(duration)
        if not np.isfinite(duration) or duration <= 0:
            raise InputError(f"target duration must be positive seconds, got {duration:g}")
        if source_duration == 0:
            raise InputError("a single-pose motion has no duration to stretch")
        speed = source_duration / duration
    if factor is not None:
        speed = float(factor)
        if not np.isfinite(speed) or speed <= 0:
            raise InputError(f"speed factor must be positive, got {speed:g}")
    _check_size(source_duration / speed * fps_out, first_frame, curves)
    n = int(round(source_duration / speed * fps_out)) + 1
    return Plan(fps_out, speed, n, source_duration)


def _check_size(steps: float, first_frame: float, curves: int) -> None:
    """Refuse an output of ``steps`` + 1 frames from ``first_frame`` that Blender cannot hold."""
    first = float(np.round(first_frame))
    last = first + np.round(steps) if np.isfinite(steps) else np.inf
    if not last <= MAX_FRAME:
        raise InputError(f"the result would have {steps + 1:.4g} frames, from frame {first:g} to {last:.6g}: "
                         f"Blender's last frame is {MAX_FRAME}")
    keys = (int(np.round(steps)) + 1) * max(int(curves), 1)
    if keys > MAX_KEYS:
        raise InputError(f"the result would have {int(np.round(steps)) + 1:,} frames x {curves} F-curves = "
                         f"{keys:,} keys: more than the {MAX_KEYS:,} an edit writes")


def resample(source: Motion, options: ResampleOptions, *, timing: Plan | None = None) -> Motion:
    """A new Motion at the options' target: a frame rate, a duration or a speed factor (validated
    ``ResampleOptions``: its choices are checked there, once).

    ``timing``: a Plan made by the caller (the adapter plans on the keys' span, which may end
    before the source's last sampled frame); by default ``plan`` on the whole source.
    """
    if timing is None:
        timing = plan(source.duration, source.fps, options.target_fps(), options.target_duration(),
                      options.target_factor())
    method, lowpass = options.method, options.lowpass
    fps_out, times = timing.fps, timing.source_times
    src = source
    rate_out = fps_out / timing.speed  # source seconds per output sample, as a rate
    if lowpass and rate_out < source.fps:
        src = _lowpassed(source, source.fps / rate_out)
    if method == "cubic":
        rot, loc, scale = _cubic_sample(src, times)
    else:
        p = src.sample(times)
        rot, loc, scale = p.rotations, p.locations, p.scales
    return Motion(source.skeleton, fps_out, rot, loc, scale)


def retime_frame(frame: float | np.ndarray, frame_start: float, source_fps: float, target_fps: float,
                 speed: float) -> float | np.ndarray:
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

    def smooth(a: np.ndarray) -> np.ndarray:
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

    def spline(a: np.ndarray) -> np.ndarray:
        terms = [wi[:, None, None] * a[i] for wi, i in zip(w, idx)]
        return terms[0] + terms[1] + terms[2] + terms[3]

    rot = spline(_continuous(motion.rotations))
    rot /= np.linalg.norm(rot, axis=-1, keepdims=True)
    return rot, spline(motion.locations), spline(motion.scales)
