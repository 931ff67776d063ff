"""Loop: a clip made to cycle without a hitch, the frame after its last being its first.

The clip is the motion's n frames; the result has n + 1, the last a copy of the first (the
root moved on by one cycle's travel with ``travel``), so a cyclic F-curve (Blender's Cycles
modifier, or an action's cyclic manual range) plays the wrap as the clip plays any frame.

Per channel (a location component, or a joint's local rotation as rotation vectors applied
on the left, ``exp(o) q``) the wrap has a value gap ``D``, the first frame minus where the
last frame was heading (the last frame plus its own step), and a step change ``V``, the first
step minus the last. Two repairs close them:

* ``spread``: an offset over the whole clip, ``o(s) = D s + V n (s^2 - s) / 2`` with
  ``s = i / n``: it adds ``D`` by the closing frame and changes the step by ``V`` across the
  wrap, a little on every frame.
* ``inertialize``: half the gap taken up at each end, decaying to exactly zero over ``blend``
  frames along Bollo's quintic (as the transition's seam): the clip is unchanged in the middle.
* ``auto``: of those whose wrap keeps every joint's step and velocity change within WRAP_RATIO times
  the clip's own near its ends (``wrap_ratio``), the one whose joints move least from the source (in
  positions, through FK); when neither does, the one closest to it.

Root (the body's root, ``body.body_root``, whatever static joints sit above it): with
``travel`` its ground-plane path keeps its forward motion, so the closing frame stands one
cycle's travel ahead (the Cycles modifier's "repeat with offset" then continues the path);
with ``inplace`` the mean ground velocity is removed first, and the path closes on itself.
Heights and every rotation close on themselves either way.

Range: ``A:B`` in the clip's frames, B the frame that is A again one cycle on (the loop's period is
B - A frames, the result's frame B is A's twin). ``auto`` (``find_range``): the pair of frames at
least MIN_SECONDS apart whose root-aligned poses, velocities and foot contacts differ least, by the
transition's cut-search features (``transition.features``, ``transition.pair_costs``); both frames
of a walk then stand at the same phase of the same foot, so the loop holds whole gait cycles.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import fk
from .. import transforms as tf
from ..body import body_root
from ..contacts import find_feet, motion_contacts
from ..edit import EditSpec
from ..errors import InputError
from ..motion import Motion
from ..options import Choice, Cli, Options, option, parse_frame_range, set_frame_range_option
from ..orientation import FORWARD, UP
from ..transforms import QuatWXYZ, Vector3
from .transition import features, pair_costs, quintic_decay

REPAIRS = ("auto", "spread", "inertialize")
ROOTS = ("travel", "inplace")
MIN_SECONDS = 0.5        # the automatic range spans at least this long
SEARCH_FRAMES = 400      # the automatic range's coarse grid has at most this many frames (then refined)
DEFAULT_BLEND_SECONDS = 0.2
WRAP_RATIO = 1.5         # the wrap's steps and velocity changes stay within this many times the clip's own
NEAR_FRAMES = 10         # ... within this many frames of either end of the cycle

REPAIR_CHOICES = (Choice("auto", "Auto", "The repair that keeps the clip closest to its source"),
                  Choice("spread", "Spread", "A linear offset distributed over the whole loop"),
                  Choice("inertialize", "Inertialize", "The offset taken up near both ends, decaying inwards"))
ROOT_CHOICES = (Choice("travel", "Travel", "Keep the forward motion: each cycle starts one cycle's travel on"),
                Choice("inplace", "In Place", "Remove the average ground velocity: the loop stays in place"))


def parse_loop_range(text: str, flag: str) -> tuple | None:
    """``auto`` (None: found) or ``A:B``."""
    return None if text.strip().lower() == "auto" else parse_frame_range(text, flag)


def _cyclic_on(_raw: object, _flag: str) -> bool:
    return True


@dataclass(frozen=True)
class LoopOptions(Options):
    """Loop: a range of a clip made to cycle without a hitch."""
    action: str = option("", "action", "Action", "The clip to loop (default: the armature's current action)",
                         cli=Cli(flags=("--action",), metavar="ACTION", help="the clip (default: the armature's)"))
    frame_range: tuple | None = option(None, "frame_range", "Range", "The loop's frames, A to B, B being A one "
                                       "cycle on (off: found automatically)",
                                       cli=Cli(flags=("--range",), metavar="A:B|auto", parse=parse_loop_range,
                                               help="the loop's frames, B being A one cycle on (default: auto, "
                                                    "the closest pair at least 0.5 s apart)"))
    blend: float | None = option(None, "frames", "Blend", "Frames over which the inertialized repair decays "
                                 "(default: about 0.2 s)", unit="FRAMES", min=0.0, advanced=True,
                                 cli=Cli(metavar="FRAMES"))
    repair: str = option("auto", "choice", "Repair", "How the offset at the wrap is spread", choices=REPAIR_CHOICES,
                         advanced=True)
    root_motion: str = option("travel", "choice", "Root", "Whether the loop travels or stays in place",
                              choices=ROOT_CHOICES, cli=Cli(flags=("--root",)))
    cyclic: bool = option(True, "bool", "Cyclic", "Make the result play as a loop in Blender (Cycles modifiers, "
                          "a cyclic manual frame range)",
                          cli=Cli(flags=("--no-cyclic",), invert=True, group="cyclic",
                                  help="write the keys only: no Cycles modifiers, no cyclic frame range",
                                  extra=(("--cyclic", None, "play as a loop in Blender (the default)", _cyclic_on),)))
    set_scene: bool = set_frame_range_option()

    def check(self) -> None:
        if self.frame_range is not None and self.frame_range[1] - self.frame_range[0] < 2:
            raise InputError(short_range(self.frame_range))


def short_range(rng: tuple) -> str:
    return f"the range {rng[0]:g}:{rng[1]:g} is shorter than 2 frames: a loop needs at least 2"


def _summary(o: LoopOptions) -> str:
    rng = "the best range" if o.frame_range is None else f"frames {o.frame_range[0]:g}..{o.frame_range[1]:g}"
    return f"Loop {rng} ({'travelling' if o.root_motion == 'travel' else 'in place'})"


SPEC = EditSpec(name="loop", options=LoopOptions, label="Loop",
                description="Make a range of a clip cycle without a hitch: the wrap repaired, the root travelling "
                            "or in place, playing as a loop in Blender",
                operator="loop", icon="FILE_REFRESH", button="Loop", summary=_summary)


@dataclass(frozen=True)
class Range:
    start: int           # motion frame indices: the loop is frames start..end - 1, end is start one cycle on
    end: int
    cost: float          # the seam's cost (the cut search's weighted distance of the two frames)


def seam_cost(motion: Motion, start: int, end: int, up: Vector3 = UP, forward: Vector3 = FORWARD) -> float:
    """The cut search's distance between frames ``start`` and ``end`` (poses, velocities, contacts)."""
    f = _range_features(motion, up, forward)
    return float(pair_costs(f(np.array([start])), f(np.array([end])))[0, 0])


def find_range(motion: Motion, up: Vector3 = UP, forward: Vector3 = FORWARD,
               min_seconds: float = MIN_SECONDS) -> Range:
    """The pair (i, j), j - i at least ``min_seconds``, whose frames differ least: on a coarse grid of at most
    SEARCH_FRAMES frames, then refined around the best pairs frame by frame."""
    n = motion.n_frames
    gap = max(2, int(np.ceil(min_seconds * motion.fps - 1e-9)))
    if n - 1 < gap:
        raise InputError(f"the clip is {n} frames long: an automatic range needs frames at least "
                         f"{min_seconds:g} s ({gap} frames) apart")
    f = _range_features(motion, up, forward)
    stride = max(1, int(np.ceil(n / SEARCH_FRAMES)))
    grid = np.arange(0, n, stride)
    best = _allowed_best(f, grid, grid, gap, 8)
    while stride > 1:
        stride = max(1, stride // 4)
        found = []
        for i, j, _c in best:
            ri = np.arange(max(0, i - 4 * stride), min(n - 1, i + 4 * stride) + 1, stride)
            rj = np.arange(max(0, j - 4 * stride), min(n - 1, j + 4 * stride) + 1, stride)
            found += _allowed_best(f, ri, rj, gap, 8)
        best = sorted(set(found), key=lambda x: x[2])[:8]
    i, j, cost = best[0]
    return Range(i, j, cost)


def _allowed_best(f, ia: np.ndarray, ib: np.ndarray, gap: int, keep: int) -> list:
    """The ``keep`` cheapest pairs of ia x ib with j - i >= gap."""
    costs = pair_costs(f(ia), f(ib))
    costs[ib[None, :] - ia[:, None] < gap] = np.inf
    flat = np.argsort(costs, axis=None)[:keep]
    r, c = np.unravel_index(flat, costs.shape)
    return [(int(ia[x]), int(ib[y]), float(costs[x, y])) for x, y in zip(r, c) if np.isfinite(costs[x, y])]


def _range_features(motion: Motion, up: Vector3, forward: Vector3):
    """frames -> the cut search's (values, weights), the feet's contacts found once over the whole take."""
    sk = motion.skeleton
    first = fk.joint_positions(fk.local2global(sk, motion.rotations[:1], motion.locations[:1], motion.scales[:1]))
    feet = find_feet(sk, first, up)
    root = body_root(sk, first[0], up)
    contact = motion_contacts(motion, up, feet).mask if feet else None
    floor = 1e-3 * _size(first[0])
    cache: dict = {}

    def compute(frames: np.ndarray) -> tuple:
        missing = np.array([k for k in dict.fromkeys(int(x) for x in frames) if k not in cache], np.int64)
        if len(missing):
            values, weights = features(motion, missing, feet, up, forward, floor, root=root, contact=contact)
            cache.update({int(k): (v, w) for k, v, w in zip(missing, values, weights)})
        return (np.stack([cache[int(k)][0] for k in frames]), np.stack([cache[int(k)][1] for k in frames]))
    return compute


def _size(pose: Vector3) -> float:
    return max(float(np.ptp(pose, axis=0).max()), 1e-9)


def loop_frames(n_frames: int, rng: Range) -> tuple[np.ndarray, int]:
    """(the take's frames the core reads: the cycle and up to two after it, how many follow it)."""
    following = min(2, n_frames - rng.end)
    return np.arange(rng.start, rng.end + following), following


def blend_frames(blend: float | None, fps: float) -> int:
    return max(1, int(round(DEFAULT_BLEND_SECONDS * fps if blend is None else blend)))


@dataclass(frozen=True)
class LoopReport:
    repair: str           # the repair used ('spread' or 'inertialize')
    largest_offset: float  # the largest joint displacement from the source, in the skeleton's units
    travel: Vector3       # (3,) the root's ground-plane travel per cycle (zero with 'inplace')


def wrap_gaps(values: np.ndarray, closing: np.ndarray, after: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """(D, V) of linear channels (n, ...) whose cycle closes on ``closing`` (the next cycle's first frame).

    D: ``closing`` minus the frame after the last; V: the cycle's step out of its first frame minus the
    take's step out of that frame. ``after`` holds the take's own frames after the cycle (one or two:
    exact, so a seamless cycle has no gap); missing ones are extrapolated at the last step.
    """
    after = np.zeros((0,) + values.shape[1:]) if after is None else np.asarray(after)
    ahead = after[0] if len(after) > 0 else values[-1] + (values[-1] - values[-2])
    beyond = after[1] if len(after) > 1 else ahead + (ahead - values[-1])
    return closing - ahead, (values[1] - values[0]) - (beyond - ahead)


def rotation_wrap_gaps(q: QuatWXYZ, after: QuatWXYZ | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(D, V) of rotation channels (n, J, 4) closing on their first frame, each (J, 3): rotation vectors
    applied on the left; ``after`` as for ``wrap_gaps``."""
    def step(a: QuatWXYZ, b: QuatWXYZ) -> np.ndarray:      # the rotation vector taking a to b
        return tf.quat_to_rotation_vector(tf.quat_multiply(b, tf.quat_conjugate(a)))
    def on(a: QuatWXYZ, b: QuatWXYZ) -> QuatWXYZ:          # b carried on by the step from a to b
        return tf.quat_multiply(tf.rotation_vector_to_quat(step(a, b)), b)
    after = q[:0] if after is None else np.asarray(after)
    ahead = after[0] if len(after) > 0 else on(q[-2], q[-1])
    beyond = after[1] if len(after) > 1 else on(q[-1], ahead)
    return step(ahead, q[0]), step(q[0], q[1]) - step(ahead, beyond)


def spread_offsets(gap: np.ndarray, step: np.ndarray, n: int) -> np.ndarray:
    """(n + 1, ...) offsets ``D s + V n (s^2 - s) / 2`` for frames 0..n (``s = i / n``)."""
    s = (np.arange(n + 1) / n).reshape((n + 1,) + (1,) * np.ndim(gap))
    return gap * s + step * n * (s * s - s) / 2.0


def inertialized_offsets(gap: np.ndarray, step: np.ndarray, n: int, blend: int) -> np.ndarray:
    """(n + 1, ...) offsets: -D/2 at frame 0 decaying forwards, +D/2 at frame n decaying backwards,
    each over ``blend`` frames (at most half the clip), with the step change split between them."""
    blend = max(1, min(int(blend), n // 2))
    # quintic_decay works per second: fps 1 makes its time unit the frame.
    start = quintic_decay(-gap / 2.0, -step / 2.0, n + 1, blend, 1.0)
    end = quintic_decay(gap / 2.0, -step / 2.0, n + 1, blend, 1.0)[::-1]
    return start + end


def loop(motion: Motion, up: Vector3, repair: str = "auto", root: str = "travel", blend: float = 12.0,
         following: int = 0) -> tuple[Motion, LoopReport]:
    """``motion`` (its first frames the cycle) made cyclic: the cycle's n frames and one more, the first's twin.

    ``following`` (0, 1 or 2): the motion's last frames are not part of the cycle but the take's frames
    after it, against which the wrap is measured exactly (so a cycle that is already seamless stays as
    it is); without them the last step is extrapolated.
    """
    if repair not in REPAIRS:
        raise ValueError(f"repair must be one of {REPAIRS}, got {repair!r}")
    if root not in ROOTS:
        raise ValueError(f"root must be one of {ROOTS}, got {root!r}")
    if following not in (0, 1, 2):
        raise ValueError(f"following must be 0, 1 or 2, got {following!r}")
    if motion.n_frames - following < (2 if following else 3):
        raise ValueError(f"a loop needs at least {2 if following else 3} frames, got {motion.n_frames - following}")
    sk = motion.skeleton
    up = np.asarray(up, float) / np.linalg.norm(up)
    source = fk.joint_positions(fk.local2global(sk, motion.rotations, motion.locations, motion.scales))
    pelvis = body_root(sk, source[0], up)
    locations, travel = _root_path(motion, pelvis, source[:, pelvis], up, root, following)
    tries = [repair] if repair != "auto" else ["spread", "inertialize"]
    shift = np.where(sk.subtree_mask(pelvis)[:, None], travel, 0.0)     # what moves one cycle on
    candidates = []
    for name in tries:
        out = _repaired(motion, locations, travel, pelvis, name, int(round(blend)), following)
        p = fk.joint_positions(fk.local2global(sk, out.rotations[:-1], out.locations[:-1], out.scales[:-1]))
        moved = float(np.linalg.norm(p - source[:out.n_frames - 1], axis=-1).max())
        ratio = wrap_ratio(p, source, shift, motion.n_frames - following)
        # Within the guarantee first (the wrap's steps like the clip's own), then the least moved; ties: the
        # first tried. A large gap can only be spread over the whole loop without kinking the wrap.
        candidates.append((ratio > WRAP_RATIO, moved if ratio <= WRAP_RATIO else ratio, tries.index(name),
                           out, name, moved))
    *_, out, name, moved = min(candidates, key=lambda c: c[:3])
    return out, LoopReport(name, moved, travel)


def wrap_ratio(looped: Vector3, source: Vector3, shift: Vector3, n: int) -> float:
    """The largest, over joints, of the loop's step and velocity change across the wrap (``looped``: its n
    frames' positions, the next cycle being them plus ``shift``) over the source's own largest within
    NEAR_FRAMES of either end of the cycle (``source``: its frames, and the take's after it)."""
    wrap = np.concatenate([looped[-3:], looped[:4] + shift])
    near = max(2, min(NEAR_FRAMES, n // 2))
    ends = (source[:near + 1], source[n - near:n + 1] if len(source) > n else source[n - near:n])
    size = _size(source[0])
    ratios = []
    for measure in (_steps, _velocity_changes):
        typical = np.maximum(*(measure(e).max(axis=0) for e in ends))
        ratios.append(measure(wrap).max(axis=0) / np.maximum(typical, 1e-6 * size))
    return float(np.max(ratios))


def _steps(p: Vector3) -> np.ndarray:
    return np.linalg.norm(np.diff(p, axis=0), axis=-1)


def _velocity_changes(p: Vector3) -> np.ndarray:
    return np.linalg.norm(p[2:] - 2.0 * p[1:-1] + p[:-2], axis=-1)


def _root_path(motion: Motion, pelvis: int, path: Vector3, up: Vector3, root: str,
               following: int) -> tuple[Vector3, Vector3]:
    """The motion's locations (the pelvis's ground travel removed with 'inplace') and one cycle's travel."""
    n = motion.n_frames - following
    if following:
        travel = path[n] - path[0]          # where the take's next cycle starts
    else:
        travel = path[-1] + (path[-1] - path[-2] + path[1] - path[0]) / 2.0 - path[0]
    travel = travel - (travel @ up) * up
    locations = np.array(motion.locations)
    if root == "inplace":
        ramp = np.arange(motion.n_frames)[:, None] / n * travel
        head = path - ramp
        parent = int(motion.skeleton.parents[pelvis])
        parent_pose = None
        if parent >= 0:
            parent_pose = fk.local2global(motion.skeleton, motion.rotations, motion.locations, motion.scales,
                                          joints=[parent])[:, 0]
        locations[:, pelvis] = fk.location_for_head(motion.skeleton, pelvis, parent_pose, head)
        travel = np.zeros(3)
    return locations, travel


def _repaired(motion: Motion, locations: Vector3, travel: Vector3, pelvis: int, repair: str,
              blend: int, following: int) -> Motion:
    """n + 1 frames with the wrap closed by ``repair``; the pelvis's closing frame one ``travel`` on."""
    n = motion.n_frames - following
    def offsets(gap: np.ndarray, step: np.ndarray) -> np.ndarray:
        return (spread_offsets(gap, step, n) if repair == "spread" else inertialized_offsets(gap, step, n, blend))[:n]
    shift = np.zeros_like(locations[0])
    if travel.any():
        shift[pelvis] = _location_shift(motion, pelvis, travel)
    loc, rot = locations[:n], motion.rotations[:n]
    loc = loc + offsets(*wrap_gaps(loc, loc[0] + shift, locations[n:]))
    q = tf.quat_multiply(tf.rotation_vector_to_quat(offsets(*rotation_wrap_gaps(rot, motion.rotations[n:]))), rot)
    # The closing frame is the first one's twin (the pelvis one cycle on), bit for bit.
    return Motion(motion.skeleton, motion.fps, np.concatenate([q, q[:1]]),
                  np.concatenate([loc, loc[:1] + shift[None]]),
                  np.concatenate([motion.scales[:n], motion.scales[:1]]), motion.start_time)


def _location_shift(motion: Motion, pelvis: int, travel: Vector3) -> np.ndarray:
    """The change of the pelvis's location channel that moves its head by ``travel`` (its parents static
    over the cycle's wrap: their first frame's pose is used)."""
    sk = motion.skeleton
    parent = int(sk.parents[pelvis])
    pose = None
    if parent >= 0:
        pose = fk.local2global(sk, motion.rotations[:1], motion.locations[:1], motion.scales[:1],
                               joints=[parent])[:, 0]
    frame = np.reshape(fk.location_frame(sk, pelvis, pose), (-1, 4, 4))[0]
    return np.linalg.solve(frame[:3, :3], travel)
