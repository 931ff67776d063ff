"""Blend: two clips played together ("greeting + sad = sad greeting"), time-warped, or as an additive layer.

Frames are motion frame indices; B (and the base) are at A's rate on A's skeleton (the
adapter samples them so, as the transition does).

Time (``timewarp``): ``auto`` registers B to A before blending, so that the same phases meet
(foot plants with foot plants): a monotone map from A's frames to B's found by dynamic time
warping (``core.timewarp``) over the transition's cut-search features (root-aligned joint
positions, slow joints and feet weighted most, foot contacts; not its per-frame
displacements, which scale with each clip's pace), on every few frames (about WARP_FPS a
second), coarse to fine from WARP_LEVELS halvings, the coarsest path kept within
WARP_BAND_SECONDS of the clips' mean pace on long clips. The map starts on both clips' first
frames and ends on both last frames, and its slope stays within 1/3..3. ``none``: B at A's
frame (held on its last pose past its end).

Timing: ``a`` plays the result on A's timeline (output frame k shows A's frame k). ``blend``
blends the timing too: the result advances (1 - w) + w * slope of A's frames per output
frame, so at a constant w its duration is (1 - w) dur A + w dur B and a 1.0 s stride blended
with a 1.4 s stride at w = 0.5 is a 1.2 s stride. A mask keeps A's timeline (the joints
outside it are A's own keys), and so does an additive layer (it is registered onto A).

Mix: per joint, rotations slerped along the shorter arc (q and -q are the same rotation),
locations and scales lerped. With ``align`` ``ground``, B is first moved rigidly on the
ground (the transition's ``ground_alignment``) so that at the first output frame its root
stands where A's is and faces A's way. The body's travel on the ground is then blended as
travel: the pelvis (``body.body_root``) moves by the weighted blend of A's and B's per-frame
ground displacements. At a constant weight that is the lerp of the two paths; where the
weight changes it does not jump across the gap between them (lerping positions would add
dw * (B - A) per frame: a foot planted in both clips would slide), and once the weight has
changed the result walks on from where the blended travel took it.

Add: the layer is B relative to its base per joint in local space (base^-1 B for rotations,
B - base for locations, B / base for scales), the base sampled at B's frame or held at one
frame; it is applied on A's local channels (A delta^w), so a constant offset O rotates each
joint by O in its own space. The roots' locations stay A's: a layer is a pose, not a path.

Weight: a number, or a curve of points (A frame, weight) with smoothstep between them (flat
at each point, so the weight has no kink) and held beyond the first and last. A weight of 0
throughout gives A bit for bit, and every joint's local channels are A's exactly where the
weight is 0 and B's where it is 1 (the root's ground position follows the blended travel).

Mask: only the listed joints blend; the others are A's channels, bit for bit.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import contacts, fk, timewarp
from .. import transforms as tf
from ..body import body_root, moving_joints, placement_joint
from ..edit import EditSpec
from ..errors import InputError
from ..motion import Motion, Pose, constant_channel, is_constant
from ..options import MAX_FRAME, Choice, Cli, Options, option, parse_names, set_frame_range_option
from ..orientation import FORWARD, UP
from ..transforms import Vector3
from .splice import _columns, _with_columns
from .transition import ALIGN_CHOICES, pair_costs, features, ground_alignment, move_body

MODE_CHOICES = (Choice("mix", "Mix", "Play A and B together, weighted"),
                Choice("add", "Add", "Add B's difference from a base onto A (an additive layer)"))
TIMEWARP_CHOICES = (Choice("auto", "Auto", "Register B to A first, so that the same phases meet"),
                    Choice("none", "None", "Blend frame by frame"))
TIMING_CHOICES = (Choice("blend", "Blend", "Blend the timing too: the result's pace is between A's and B's"),
                  Choice("a", "A", "Play the result on A's timeline"))
WARP_FPS = 20.0         # samples per second of the time warp's grid (about: a whole number of frames apart)
WARP_LEVELS = 1         # halvings of the grid on the way to the coarsest level (10 samples per second)
WARP_BAND_SECONDS = 5.0  # on long clips the coarsest path stays this close to the clips' mean pace
FEATURE_BLEND = 4       # frames: weighs displacements like positions in the cut-search features


def parse_weight_curve(text: str, flag: str) -> str:
    """``F:W,F:W,...`` (Blender frames, weights 0..1, frames increasing), returned as typed."""
    weight_points(text, flag)
    return text.strip()


def weight_points(text: str, flag: str = "--weight-curve") -> tuple:
    """((frame, weight), ...) of a weight curve's text, checked."""
    points = []
    for part in (p for p in text.split(",") if p.strip()):
        try:
            f, w = (float(x) for x in part.split(":"))
        except ValueError:
            raise InputError(f"{flag} expects F:W,F:W,... (frames and weights), got {part.strip()!r}") from None
        if not (np.isfinite(f) and np.isfinite(w)) or abs(f) > MAX_FRAME:
            raise InputError(f"{flag}: {part.strip()!r} is not a frame Blender can hold and a finite weight")
        if not 0.0 <= w <= 1.0:
            raise InputError(f"{flag}: the weight at frame {f:g} must be between 0 and 1, got {w:g}")
        points.append((f, w))
    if not points:
        raise InputError(f"{flag} needs at least one F:W point")
    if any(b[0] <= a[0] for a, b in zip(points, points[1:])):
        raise InputError(f"{flag}: the frames must increase, got {text.strip()!r}")
    return tuple(points)


@dataclass(frozen=True)
class BlendOptions(Options):
    """Blend: A and B played together with a weight, time-warped, or B's difference from a base added onto A."""
    with_action: str = option("", "action", "With", "Clip B, blended with A",
                              cli=Cli(flags=("--with",), metavar="ACTION|FILE[:ACTION]", required=True,
                                      help="clip B: an action, or a .blend/.bvh/.fbx file (FILE:ACTION)"))
    action: str = option("", "action", "Action", "Clip A (default: the armature's current action)",
                         cli=Cli(flags=("--action",), metavar="ACTION", help="clip A (default: the armature's)"))
    weight: float = option(0.5, "float", "Weight", "How much of B (0: A, 1: B)", unit="FACTOR", min=0.0, max=1.0,
                           shown=lambda o: not o.weight_curve, cli=Cli(metavar="W", group="weight"))
    weight_curve: str = option("", "str", "Weight Curve", "The weight over A's frames, F:W,F:W,... (smooth "
                               "between the points; empty: the constant weight)",
                               cli=Cli(flags=("--weight-curve",), metavar="F:W,...", parse=parse_weight_curve,
                                       group="weight"))
    mode: str = option("mix", "choice", "Mode", "Mix the clips, or add B's difference from a base onto A",
                       choices=MODE_CHOICES)
    base_action: str = option("", "action", "Base", "What B is measured from in Add mode (e.g. a neutral walk)",
                              shown=lambda o: o.mode == "add",
                              cli=Cli(flags=("--base",), metavar="ACTION|FILE[:ACTION]",
                                      help="add mode: B's base (an action or FILE[:ACTION])"))
    base_frame: float | None = option(None, "frame", "Base Frame", "Hold the base at this frame of its own "
                                      "(off: the base at B's frame)", shown=lambda o: o.mode == "add",
                                      cli=Cli(metavar="F", help="add mode: the base's frame to subtract"))
    timewarp: str = option("auto", "choice", "Time Warp", "Register B to A before blending",
                           choices=TIMEWARP_CHOICES, advanced=True)
    timing: str = option("blend", "choice", "Timing", "Whose timing the result has", choices=TIMING_CHOICES,
                         advanced=True)
    mask_bones: tuple = option((), "bones", "Bones", "Only these bones blend (empty: all)", in_panel=False,
                               cli=Cli(flags=("--bones",), metavar="B1,B2", parse=parse_names, group="mask",
                                       help="only these bones blend, comma-separated"))
    root_bone: str = option("", "bone", "Root Bone", "Only this bone's subtree blends (empty: all)",
                            cli=Cli(metavar="B", group="mask", help="only this bone's subtree blends"))
    align: str = option("ground", "choice", "Align", "Where B is placed", choices=ALIGN_CHOICES, advanced=True)
    set_scene: bool = set_frame_range_option()

    def check(self) -> None:
        if not self.with_action:
            raise InputError("choose the clip to blend with (--with)")
        if self.mode == "add" and not self.base_action:
            raise InputError("add mode needs a base to measure B from (--base ACTION|FILE[:ACTION])")
        if self.weight_curve:       # the CLI checked its flag's text already: these words are the dialog's
            weight_points(self.weight_curve, "the weight curve")
        if self.mask_bones and self.root_bone:
            raise InputError("give the mask as bones or as a root bone, not both")


SPEC = EditSpec(name="blend", options=BlendOptions, label="Blend",
                description="Play two clips together with a weight, time-warped so their phases meet, or add one "
                            "clip's difference from a base onto another",
                operator="blend", icon="MOD_VERTEX_WEIGHT", button="Blend")


# --------------------------------------------------------------------------- weights

@dataclass(frozen=True)
class Weight:
    """The weight of B over A's frames: points (A frame index, weight), smoothstep between them."""
    points: tuple

    @staticmethod
    def constant(w: float) -> Weight:
        return Weight(((0.0, float(w)),))

    def at(self, frames: np.ndarray) -> np.ndarray:
        """Weights at (fractional) A frames."""
        f = np.asarray(frames, float)
        x = np.array([p[0] for p in self.points])
        w = np.array([p[1] for p in self.points])
        if len(x) == 1:
            return np.full(f.shape, w[0])
        k = np.clip(np.searchsorted(x, f, side="right") - 1, 0, len(x) - 2)
        u = np.clip((f - x[k]) / (x[k + 1] - x[k]), 0.0, 1.0)
        return w[k] + (w[k + 1] - w[k]) * (u * u * (3.0 - 2.0 * u))

    def check(self, n_frames: int) -> None:
        for f, _w in self.points:
            if not -1e-6 <= f <= n_frames - 1 + 1e-6:
                raise InputError(f"the weight curve's frame index {f:g} is outside A's {n_frames} frames")


# --------------------------------------------------------------------------- time

@dataclass(frozen=True)
class TimeMap:
    """B's (fractional) frame for every frame of A, and whether it was found by time warping."""
    b_of_a: np.ndarray
    warped: bool

    def slope_range(self) -> tuple:
        """(smallest, largest) B frames per A frame."""
        d = np.diff(self.b_of_a)
        return (float(d.min()), float(d.max())) if len(d) else (1.0, 1.0)

    def pairs(self, count: int = 5) -> list:
        """``count`` (A frame index, B frame index) pairs, evenly spaced over A."""
        ks = np.unique(np.round(np.linspace(0, len(self.b_of_a) - 1, count)).astype(int))
        return [(int(k), float(self.b_of_a[k])) for k in ks]


def identity_map(n_a: int) -> TimeMap:
    """B at A's frame (B's sampling holds its last pose past its end)."""
    return TimeMap(np.arange(n_a, dtype=float), False)


WARP_CONTACT_SPEED = 0.3    # skeleton sizes per second: a foot slower than this is planted, for the time warp


def time_map(a: Motion, b: Motion, up: Vector3 = UP, forward: Vector3 = FORWARD, floor: float = 1e-3) -> TimeMap:
    """B registered to A by dynamic time warping on a grid of about WARP_FPS samples per second."""
    if b.n_frames < 2 or a.n_frames < 2:        # a single pose: nothing to register
        return TimeMap(np.zeros(a.n_frames), False)
    stride = max(1, int(round(a.fps / WARP_FPS)))
    grid_a, grid_b = grid_frames(a.n_frames, stride), grid_frames(b.n_frames, stride)
    feet = contacts.find_feet(a.skeleton, _positions_of(a.skeleton, a, 1), up)
    fa = _grid_features(a, grid_a, feet, up, forward, floor, stride)
    fb = _grid_features(b, grid_b, feet, up, forward, floor, stride)
    band = int(np.ceil(WARP_BAND_SECONDS * a.fps / stride / 2 ** WARP_LEVELS))
    path = timewarp.warp_path(fa, fb, _distances, WARP_LEVELS, band)
    return TimeMap(timewarp.frame_map(path, grid_a, grid_b, a.n_frames, b.n_frames, 2 * stride), True)


def grid_frames(n_frames: int, stride: int) -> np.ndarray:
    """Every ``stride``-th frame from the first, and the last (the poses are then the clip's own)."""
    grid = np.arange(0, n_frames, stride)
    return grid if grid[-1] == n_frames - 1 else np.append(grid, n_frames - 1)


def _grid_features(m: Motion, grid: np.ndarray, feet: list, up: Vector3, forward: Vector3, floor: float,
                   stride: int) -> tuple:
    """The cut search's (values, weights) at the grid's frames, as a motion at the grid's rate
    (speeds are then per grid step, the same on both clips' grids)."""
    taken = m.take(grid)
    on_grid = Motion(m.skeleton, m.fps / stride, taken.rotations, taken.locations, taken.scales)
    values, weights = features(on_grid, np.arange(len(grid)), feet, up, forward, floor, FEATURE_BLEND,
                               contact=_slow_feet(on_grid, feet))
    # Displacements (values 3J..6J) scale with each clip's pace: two paces of one motion must match.
    n = 3 * m.skeleton.n_joints
    weights[:, n:2 * n] = 0.0
    return values, weights


def _slow_feet(m: Motion, feet: list) -> np.ndarray:
    """(F, len(feet)) the feet slower than WARP_CONTACT_SPEED skeleton sizes per second in the world.

    The time warp registers two takes of one kind of motion, which travel alike, so world speed tells
    their plants apart well enough; ``core.contacts`` (height and speed relative to a moving ground)
    registered the CMU walk with its 0.8 retime less closely (1.09 against 0.69 degrees off its poses).
    """
    p = fk.local2global(m.skeleton, m.rotations, m.locations, m.scales, joints=feet)[..., :3, 3]   # the feet's chains only
    speed = np.linalg.norm(np.gradient(p, axis=0), axis=-1) * m.fps if len(p) > 1 else np.zeros(p.shape[:2])
    return speed < WARP_CONTACT_SPEED * m.skeleton.size()


def _distances(values_a: np.ndarray, weights_a: np.ndarray, values_b: np.ndarray) -> np.ndarray:
    return pair_costs((values_a, weights_a), (values_b, None))


def output_times(tmap: TimeMap, weight: Weight, timing: str) -> tuple:
    """(A frames, B frames), fractional, of every output frame.

    ``a``: A's frames. ``blend``: the output advances (1 - w) + w * slope A frames per frame, so its
    timing is the weighted blend of both clips' (a warp-free map has slope 1: A's frames)."""
    n_a = len(tmap.b_of_a)
    frames = np.arange(n_a, dtype=float)
    if timing == "a" or not tmap.warped or n_a < 2:
        t_a = frames
    else:
        w = weight.at(frames)
        pace = 1.0 + 0.5 * (w[1:] + w[:-1]) * (np.diff(tmap.b_of_a) - 1.0)
        s = np.concatenate([[0.0], np.cumsum(pace)])
        t_a = np.interp(np.arange(int(np.floor(s[-1] + 1e-9)) + 1, dtype=float), s, frames)
    return t_a, np.interp(t_a, frames, tmap.b_of_a)


# --------------------------------------------------------------------------- poses

def _lerp(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """a + (b - a) w, exactly a where w is 0 and b where it is 1; one pose repeated (a constant channel)
    when a, b and w all are."""
    if len(a) > 1 and is_constant(a) and is_constant(b) and np.all(w == w[:1]):
        return constant_channel(_blend_values(a[0], b[0], w[0]), len(a))
    return _blend_values(a, b, w)


def _blend_values(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    out = b - a
    out *= w
    out += a
    _exact_at_ends(out, a, b, w)
    return out


def _exact_at_ends(out: np.ndarray, a: np.ndarray, b: np.ndarray, w: np.ndarray) -> None:
    """``out`` set to ``a`` where the weight is 0 and to ``b`` where it is 1 (frames on axis 0), so a
    weight of 0 or 1 gives an input bit for bit."""
    wf = np.broadcast_to(w, out.shape[:w.ndim] if w.ndim <= out.ndim else w.shape)
    for value, src in ((0.0, a), (1.0, b)):
        hit = np.all(wf.reshape(len(wf), -1) == value, axis=1) if wf.ndim > 1 else wf == value
        if hit.any():
            out[hit] = np.broadcast_to(src, out.shape)[hit]


def _replace(a: np.ndarray, joints: list, values: np.ndarray) -> np.ndarray:
    """``a`` (frames x joints x ...) with ``joints`` replaced by ``values`` (a new array, or ``values``
    itself when it replaces every joint)."""
    return values if len(joints) == a.shape[1] else _with_columns(a, joints, values)


def mix(pa, pb, w: np.ndarray, joints: list) -> tuple:
    """(rotations, locations, scales): poses ``pa`` and ``pb`` blended by w (per frame) on ``joints``."""
    wj = np.broadcast_to(w[:, None], (len(w), len(joints)))
    rot = tf.quat_slerp(_columns(pa.rotations, joints), _columns(pb.rotations, joints), wj)
    loc = _lerp(_columns(pa.locations, joints), _columns(pb.locations, joints), wj[..., None])
    scale = _lerp(_columns(pa.scales, joints), _columns(pb.scales, joints), wj[..., None])
    return (_replace(pa.rotations, joints, rot), _replace(pa.locations, joints, loc),
            _replace(pa.scales, joints, scale))


def add_layer(pa, pb, pbase, w: np.ndarray, joints: list, roots: list) -> tuple:
    """(rotations, locations, scales): A with B's difference from the base added on ``joints``, by w.

    Rotations: A (base^-1 B)^w, locations: A + w (B - base) (roots' kept), scales: A (1 + w (B / base - 1))."""
    wj = np.broadcast_to(w[:, None], (len(w), len(joints)))
    qa = pa.rotations[:, joints]
    delta = tf.quat_multiply(tf.quat_conjugate(pbase.rotations[:, joints]), pb.rotations[:, joints])
    layer = tf.quat_slerp(np.broadcast_to(tf.quat_identity(), delta.shape), delta, wj)
    rot = np.where((wj == 0.0)[..., None], qa, tf.quat_multiply(qa, layer))
    moved = np.array([j not in roots for j in joints], float)[:, None]
    la = pa.locations[:, joints]
    loc = np.where((wj == 0.0)[..., None], la, la + wj[..., None] * moved * (pb.locations[:, joints]
                                                                            - pbase.locations[:, joints]))
    sa, sbase = pa.scales[:, joints], pbase.scales[:, joints]
    ratio = np.divide(pb.scales[:, joints], sbase, out=np.ones(sa.shape), where=sbase != 0)
    scale = np.where((wj == 0.0)[..., None], sa, sa * (1.0 + wj[..., None] * (ratio - 1.0)))
    return (_replace(pa.rotations, joints, rot), _replace(pa.locations, joints, loc),
            _replace(pa.scales, joints, scale))


def _blend_travel(sk, channels: tuple, pa, pb, w: np.ndarray, up: Vector3, placed: int) -> tuple:
    """``channels`` with the body moved on the ground (through ``placed``, the joint that places it) so
    that the pelvis travels by the blended per-frame displacements instead of lerping between the paths.

    With D = B - A (the pelvis's ground positions) the lerp is A + w D; summing the lerped steps
    instead gives A + w D - sum_{i <= k} (w_i - w_{i-1}) D_{i-1} (summation by parts): the offset
    is zero while the weight is constant."""
    if len(w) < 2 or np.all(w == w[0]):
        return channels
    up = np.asarray(up, float) / np.linalg.norm(up)
    pelvis = body_root(sk, _positions_of(sk, pa, 1)[0], up)
    gap = _pelvis(sk, pb, pelvis) - _pelvis(sk, pa, pelvis)
    gap -= (gap @ up)[:, None] * up
    offset = np.zeros_like(gap)
    offset[1:] = -np.cumsum(np.diff(w)[:, None] * gap[:-1], axis=0)
    rot, loc, scale = channels
    g = fk.local2global(sk, rot, loc, scale)
    parent = int(sk.parents[placed])
    loc = np.array(loc)
    loc[:, placed] = fk.location_for_head(sk, placed, g[:, parent] if parent >= 0 else None,
                                          g[:, placed, :3, 3] + offset)
    return rot, loc, scale


def _positions_of(sk, pose, count: int | None = None) -> np.ndarray:
    """(F, J, 3) skeleton-space joint positions of a Pose or Motion (its first ``count`` frames)."""
    k = slice(None) if count is None else slice(0, count)
    return fk.joint_positions(fk.local2global(sk, pose.rotations[k], pose.locations[k], pose.scales[k]))


def _pelvis(sk, pose, pelvis: int) -> np.ndarray:
    return fk.local2global(sk, pose.rotations, pose.locations, pose.scales, joints=[pelvis])[:, 0, :3, 3]


# --------------------------------------------------------------------------- the edit

@dataclass(frozen=True)
class Layer:
    """How B is applied: ``mix``, or ``add`` measured from ``base`` (held at ``base_frame`` if given)."""
    mode: str = "mix"
    base: Motion | None = None
    base_frame: float | None = None


@dataclass(frozen=True)
class BlendResult:
    motion: Motion
    time_map: TimeMap
    a_frames: np.ndarray        # A's (fractional) frame of every output frame
    b: Motion                   # B as it was blended (aligned on the ground in a mix)
    b_frames: np.ndarray        # B's (fractional) frame of every output frame
    weights: np.ndarray         # the weight of every output frame
    timing: str                 # the timing used ('a' when a mask keeps A's timeline)
    placed: int                 # the joint through which B's body was moved on the ground (``body.placement_joint``)


def blend(a: Motion, b: Motion, weight: Weight, layer: Layer = Layer(), warp: str = "auto",
          timing: str = "blend", joints: list | None = None, align: str = "ground", up: Vector3 = UP,
          forward: Vector3 = FORWARD, floor: float = 1e-3) -> BlendResult:
    """A blended with B (both at A's rate, on A's skeleton): see the module's docstring."""
    _check_inputs(a, b, layer, warp, timing, align)
    weight.check(a.n_frames)
    everyone = list(range(a.skeleton.n_joints))
    joints = everyone if joints is None else sorted(set(joints))
    if not joints:
        raise InputError("the mask holds no bone")
    timing = timing if joints == everyone and layer.mode == "mix" else "a"
    tmap = time_map(a, b, up, forward, floor) if warp == "auto" else identity_map(a.n_frames)
    t_a, t_b = output_times(tmap, weight, timing)
    w = weight.at(t_a)
    pa = played(a, t_a)
    body = body_root(a.skeleton, _positions_of(a.skeleton, a, 1)[0], up)
    placed = placement_joint(a.skeleton, body, moving_joints(a.rotations, a.locations)
                             | moving_joints(b.rotations, b.locations))
    if layer.mode == "mix":
        if align == "ground":      # B's pelvis onto A's, moved through the joint that places the body
            b = move_body(b, placed, ground_alignment(a, int(round(t_a[0])), b, int(round(t_b[0])), up, forward,
                                                      body))
        pb = played(b, t_b)
        channels = mix(pa, pb, w, joints)
        if placed in joints:
            channels = _blend_travel(a.skeleton, channels, pa, pb, w, up, placed)
    else:
        base = layer.base
        if base is None:
            raise InputError("add mode needs a base to measure B from (--base ACTION|FILE[:ACTION])")
        t_base = t_b if layer.base_frame is None else np.full(len(t_b), float(layer.base_frame))
        channels = add_layer(pa, played(b, t_b), played(base, t_base),
                             w, joints, list(a.skeleton.roots))
    return BlendResult(Motion(a.skeleton, a.fps, *channels), tmap, t_a, b, t_b, w, timing, placed)


def played(m: Motion, frames: np.ndarray) -> Pose:
    """Poses at fractional ``frames``, rotations normalised-lerped between neighbouring frames (the
    stored poses exactly on whole frames). Between two mocap frames a rotation turns a few degrees,
    where nlerp and slerp differ by under 1e-4 degrees (and Blender itself lerps Euler angles there),
    at a quarter of slerp's cost: sampling both clips at a blend's times is most of its work."""
    seg, u = m.segment(m.start_time + np.asarray(frames, float) / m.fps)
    if m.n_frames == 1 or not np.any(u):
        return m.pose(seg)
    return Pose(_nlerped(m.rotations, seg, u), _lerped(m.locations, seg, u), _lerped(m.scales, seg, u))


PLAY_BLOCK = 2048       # output frames sampled at once: the temporaries stay in cache, not whole-take arrays


def _nlerped(rotations: np.ndarray, seg: np.ndarray, u: np.ndarray) -> np.ndarray:
    """(len(seg), J, 4) rotations between frames seg and seg + 1 at u: q0 + u (q1' - q0), normalised,
    q1' the sign of q1 nearer q0; exactly q0 where u is 0 and q1 where it is 1. Block by block of
    frames into one output array (the same numbers as whole-take arrays, without their memory)."""
    out = np.empty((len(seg),) + rotations.shape[1:])
    for b0 in range(0, len(seg), PLAY_BLOCK):
        k, ub = seg[b0:b0 + PLAY_BLOCK], u[b0:b0 + PLAY_BLOCK]
        q0, q1 = rotations[k], rotations[k + 1]
        q = out[b0:b0 + len(k)]
        np.copyto(q, q1)
        np.negative(q1, out=q, where=np.einsum("fjc,fjc->fj", q0, q1)[..., None] < 0)
        q -= q0
        q *= ub[:, None, None]
        q += q0
        q /= np.sqrt(np.einsum("fjc,fjc->fj", q, q))[..., None]
        _exact_at_ends(q, q0, q1, ub)
    return out


def _lerped(channel: np.ndarray, seg: np.ndarray, u: np.ndarray) -> np.ndarray:
    """(len(seg), J, 3) a location or scale channel lerped between frames seg and seg + 1 at u, exactly
    the stored values at u = 0 and 1; a constant channel stays the same constant view."""
    if is_constant(channel):
        return constant_channel(channel[0], len(seg))
    out = np.empty((len(seg),) + channel.shape[1:])
    for b0 in range(0, len(seg), PLAY_BLOCK):
        k, ub = seg[b0:b0 + PLAY_BLOCK], u[b0:b0 + PLAY_BLOCK]
        a, b = channel[k], channel[k + 1]
        v = out[b0:b0 + len(k)]
        np.subtract(b, a, out=v)
        v *= ub[:, None, None]
        v += a
        _exact_at_ends(v, a, b, ub)
    return out


def _check_inputs(a: Motion, b: Motion, layer: Layer, warp: str, timing: str, align: str) -> None:
    for name, value, choices in (("mode", layer.mode, MODE_CHOICES), ("time warp", warp, TIMEWARP_CHOICES),
                                 ("timing", timing, TIMING_CHOICES), ("align", align, ALIGN_CHOICES)):
        ids = [c.id for c in choices]
        if value not in ids:
            raise InputError(f"blend {name} must be one of {', '.join(ids)}, got {value!r}")
    others = (b,) if layer.base is None else (b, layer.base)
    if any(m.skeleton.names != a.skeleton.names or m.fps != a.fps for m in others):
        raise ValueError("blend needs B (and the base) on A's skeleton at A's rate (transition.AtRateOn)")
    if layer.mode == "add" and layer.base is None:
        raise InputError("add mode needs a base to measure B from (--base ACTION|FILE[:ACTION])")
