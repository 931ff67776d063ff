"""Transition: clip A, then clip B from a cut, as one continuous motion without a pop.

Frames (motion frame indices, both clips at A's rate): output frame k < cut_a is A's
frame k; output frame k >= cut_a shows B at frame cut_b + (k - cut_a). So the output
has cut_a + (n_b - cut_b) frames.

Alignment (``ground``): B is moved rigidly, by a rotation about ``up`` and a
translation in the ground plane, so that at the cut its root stands where A's root is
and faces where A's faces; its height stays its own. Up and forward are given in the
skeleton's space (the adapter derives them from the object's world matrix).

Blending:
* ``inertialize``: B plays unchanged plus an offset that starts as the difference
  between A and B at the cut (per joint rotation as a rotation vector, and location,
  with their velocities) and decays to exactly zero over the blend time along a
  quintic with zero velocity and acceleration at its end (Bollo, "Inertialization",
  GDC 2018). At the cut the output is A's pose; from cut + blend on it is exactly B.
* ``crossfade``: A keeps playing past the cut (its last pose held if it ends) and is
  slerped into B with smoothstep weights over the blend frames.

The cut search compares frames by the joint positions and velocities in root-aligned
space (root on the ground origin, facing forward), each joint weighted by how little it
moves on its own (so that decaying the difference over the blend moves no joint much
faster than it moves anyway), feet weighted more, plus a penalty for feet in contact in
one clip and not the other (contacts relative to the ground the feet stand on: an in-place
cycle's planted foot moves in the world). It is coarse to fine: a grid of at
most ``COARSE`` candidates per window, then refinement around the best pairs at a
quarter of the stride, down to single frames, so its cost is the features' (linear in
the window length) plus a constant number of pair distances per level (logarithmic).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .. import fk, retarget
from .. import transforms as tf
from ..body import chain_length
from ..contacts import motion_contacts
from ..errors import InputError
from ..motion import Motion
from ..edit import EditSpec
from ..options import Choice, Cli, Options, option, parse_frame_range, set_frame_range_option
from ..orientation import FORWARD, UP, heading_quat
from ..skeleton import Skeleton
from ..transforms import Vector3
from .resample import MAX_KEYS

METHOD_CHOICES = (Choice("inertialize", "Inertialize",
                         "Play the To clip unchanged and decay the difference at the cut to zero over the blend"),
                  Choice("crossfade", "Crossfade", "Keep playing the From clip past the cut and fade it into the "
                                                   "To clip"))
ALIGN_CHOICES = (Choice("ground", "Ground", "Move the To clip on the ground so that it starts where the From clip "
                                            "is, facing its way"),
                 Choice("none", "None", "Keep the To clip where it was recorded"))
SCALE_ROOT_CHOICES = (Choice("auto", "Auto", "Scale the To clip's root translation by the ratio of the leg lengths "
                                             "and put its feet on the From clip's floor when the bodies' sizes differ"),
                      Choice("none", "None", "Keep the To clip's root translation as it is"))
DEFAULT_BLEND_SECONDS = 0.2
MAX_BLEND_SECONDS = 1.0  # the longest blend chosen from the offset at the cut
DECAY_PEAK = 15.0 / 8.0  # the quintic decay's peak speed, times x0 / T, when it starts at rest
SIZE_TOLERANCE = 0.03   # bodies whose leg lengths differ by less than this share are one size
MIN_SHARED = 0.5        # B must have at least this share of A's bones, unless allowed
RATE_TOLERANCE = 0.01   # rates closer than this share are one rate
CHANNELS_PER_BONE = 10  # F-curves a bone's transform may take (quaternion, location, scale)
COARSE = 256            # candidates per window on the coarse grid of the cut search
KEEP = 8                # best pairs refined at every level
FOOT_WEIGHT = 2.0       # feet count this much more than other joints in the cut distance
CONTACT_WEIGHT = 10.0   # a foot in contact in one clip and not the other costs this (in floors)


def parse_cut(text: str, flag: str) -> tuple | None:
    """``auto`` or ``A:B`` (source frames of A and B)."""
    if text.strip().lower() == "auto":
        return None
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise InputError(f"{flag} expects auto or A:B (a frame of each clip), got {text!r}") from None
    return a, b


@dataclass(frozen=True)
class TransitionOptions(Options):
    """Transition: clip A up to a cut, then clip B from its cut, aligned and blended."""
    from_action: str = option("", "action", "From", "The clip played up to the cut (default: the armature's "
                              "current action)", cli=Cli(flags=("--from",), metavar="ACTION",
                                                          help="clip A (default: the armature's action)"))
    to_action: str = option("", "action", "To", "The clip played from the cut on",
                            cli=Cli(flags=("--to",), metavar="ACTION|FILE[:ACTION]", required=True,
                                    help="clip B: an action, or a .blend/.bvh file (FILE:ACTION)"))
    cut: tuple | None = option(None, "frame_pair", "Cut", "The frame of the From clip and of the To clip where the "
                               "output switches (off: found automatically)",
                               cli=Cli(metavar="auto|A:B", parse=parse_cut,
                                       help="source frames of the cut in A and in B (default: auto)"))
    window_a: tuple | None = option(None, "frame_range", "From Window", "Frames of the From clip where the cut is "
                                    "searched (default: its last half)", shown=lambda o: o.cut is None, advanced=True,
                                    cli=Cli(flags=("--window-a",), metavar="A0:A1", parse=parse_frame_range))
    window_b: tuple | None = option(None, "frame_range", "To Window", "Frames of the To clip where the cut is "
                                    "searched (default: its first half)", shown=lambda o: o.cut is None, advanced=True,
                                    cli=Cli(flags=("--window-b",), metavar="B0:B1", parse=parse_frame_range))
    blend: float | None = option(None, "frames", "Blend", "Blend length in frames of the From clip (default: "
                                 "about 0.2 s)",
                                 unit="FRAMES", min=0.0, cli=Cli(metavar="FRAMES"))
    fps: float | None = option(None, "float", "Rate", "Frames per second of the result from the cut on "
                               "(default: the higher of the two clips' rates; A keeps its own keys before the cut)",
                               min=0.0, min_exclusive=True, advanced=True,
                               cli=Cli(flags=("--fps",), metavar="FPS",
                                       help="rate of the result (default: the higher of the two clips')"))
    method: str = option("inertialize", "choice", "Method", "How the From clip turns into the To clip", choices=METHOD_CHOICES,
                         advanced=True)
    align: str = option("ground", "choice", "Align", "Where the To clip is placed", choices=ALIGN_CHOICES, advanced=True)
    scale_root: str = option("auto", "choice", "Scale Root", "When the To clip's body is of another size: "
                             "scale its root translation by the leg lengths' ratio, its feet on the From clip's "
                             "floor (auto), or not",
                             choices=SCALE_ROOT_CHOICES, advanced=True)
    allow_few_bones: bool = option(False, "bool", "Allow Few Bones", "Run even when the To clip's armature has "
                                   "fewer than half of the From clip's bones (the others hold their rest pose after the "
                                   "cut)", advanced=True,
                                   cli=Cli(flags=("--allow-few-bones",),
                                           help="run even when B has fewer than half of A's bones"))
    set_scene: bool = set_frame_range_option()

    def check(self) -> None:
        if not self.to_action:
            raise InputError("choose the clip to transition to (--to)")


SPEC = EditSpec(name="transition", options=TransitionOptions, label="Transition",
                description="Join two clips into one continuous motion: the From clip up to a cut, then the To clip, "
                            "aligned and blended",
                operator="transition", icon="IPO_EASE_IN_OUT", button="Transition")


@dataclass(frozen=True)
class Cut:
    """Where the output switches: frame ``a`` of A, frame ``b`` of B (motion frame indices)."""
    a: int
    b: int
    cost: float = 0.0


# --------------------------------------------------------------------------- root frames

def root_ground_frames(motion: Motion, up: Vector3 = UP, forward: Vector3 = FORWARD,
                       joint: int | None = None) -> tuple:
    """(positions (F, 3), headings (F, 4)) of ``joint`` (default: the first root): its skeleton-space
    position and its rotation about ``up`` (from rest facing ``forward``)."""
    sk = motion.skeleton
    j = sk.roots[0] if joint is None else int(joint)
    g = fk.local2global(sk, motion.rotations, motion.locations, motion.scales, joints=[j])[:, 0]
    rest = tf.rotation_to_quat(sk.rest_global[j, :3, :3])
    w = tf.quat_multiply(tf.rotation_to_quat(g[:, :3, :3]), tf.quat_conjugate(rest))
    return g[:, :3, 3].copy(), heading_quat(w, up, forward)


def _on_ground(p: Vector3, up: Vector3) -> Vector3:
    return p - (p @ up)[..., None] * up


def ground_alignment(a: Motion, cut_a: int, b: Motion, cut_b: int, up: Vector3 = UP,
                     forward: Vector3 = FORWARD, joint: int | None = None, lift: float = 0.0) -> np.ndarray:
    """The rigid 4x4 (skeleton space) that puts B's ``joint`` (the body's root; default: the first
    root) at ``cut_b`` on A's at ``cut_a``: same ground position and heading, B's own height raised
    by ``lift`` along ``up`` (what puts B's feet on A's floor)."""
    up = np.asarray(up, float) / np.linalg.norm(up)
    pa, ha = root_ground_frames(Motion(a.skeleton, a.fps, *_frame(a, cut_a)), up, forward, joint)
    pb, hb = root_ground_frames(Motion(b.skeleton, b.fps, *_frame(b, cut_b)), up, forward, joint)
    turn = tf.quat_to_matrix(tf.quat_multiply(ha[0], tf.quat_conjugate(hb[0])))
    m = np.eye(4)
    m[:3, :3] = turn
    m[:3, 3] = _on_ground(pa[0], up) - turn @ _on_ground(pb[0], up) + float(lift) * up
    return m


def _frame(m: Motion, k: int) -> tuple:
    return m.rotations[k:k + 1], m.locations[k:k + 1], m.scales[k:k + 1]


def move_roots(motion: Motion, transform: np.ndarray) -> Motion:
    """``motion`` with every root's skeleton-space transform premultiplied by the rigid ``transform``."""
    for r in motion.skeleton.roots:
        motion = move_body(motion, r, transform)
    return motion


def move_body(motion: Motion, joint: int, transform: np.ndarray, scale: float = 1.0) -> Motion:
    """``motion`` with ``joint``'s skeleton-space transform premultiplied by the rigid ``transform``
    (its position first scaled by ``scale`` about the skeleton's origin), written back through its
    parents, whose channels stay as they are: the joint's subtree (the body) moves rigidly and a
    static reference root above it stays where it is, so blending never has two compensating
    offsets (root and pelvis) to decay."""
    sk = motion.skeleton
    p = int(sk.parents[joint])
    g = fk.local2global(sk, motion.rotations, motion.locations, motion.scales,
                        joints=[joint] if p < 0 else [p, joint])
    parent = None if p < 0 else g[:, 0]
    rot, loc = np.array(motion.rotations), np.array(motion.locations)
    rotscale = tf.polar_rotation(np.asarray(fk.rotscale_from_parent(sk, joint, parent), float)[..., :3, :3])
    turn = np.swapaxes(rotscale, -1, -2) @ transform[:3, :3] @ rotscale
    rot[:, joint] = tf.quat_multiply(tf.rotation_to_quat(np.broadcast_to(turn, (len(rot), 3, 3))), rot[:, joint])
    target = tf.transform_points(transform, float(scale) * g[:, -1, :3, 3])
    frame = np.broadcast_to(fk.location_frame(sk, joint, parent), (len(loc), 4, 4))
    loc[:, joint] = np.linalg.solve(frame[:, :3, :3], (target - frame[:, :3, 3])[..., None])[..., 0]
    return Motion(sk, motion.fps, rot, loc, motion.scales, motion.start_time)


# --------------------------------------------------------------------------- bodies of two sizes

def lowest_end(skeleton: Skeleton, body: int, positions: Vector3, up: Vector3) -> int | None:
    """The end effector below ``body`` (the body's root) lowest in ``positions`` (a pose where ``up`` is
    up): the foot whose leg measures the body, or None when nothing hangs below it."""
    h = np.asarray(positions, float) @ np.asarray(up, float)
    below = [e for e in skeleton.end_effectors if body in skeleton.ancestors(e)]
    return min(below, key=lambda e: h[e]) if below else None


def leg_lengths(a: Skeleton, b: Skeleton, body: int, foot: int | None) -> tuple:
    """(A's, B's) rest lengths of the chain from the body's root down to ``foot`` (ids in A; B's joints of
    the same names): the bodies' sizes, whatever pose their rests or clips are in. 0 where B lacks them."""
    if foot is None:
        return 0.0, 0.0
    names = a.names[body], a.names[foot]
    if not all(n in b for n in names) or b.index(names[0]) not in b.ancestors(b.index(names[1])):
        return chain_length(a, body, foot), 0.0
    return chain_length(a, body, foot), chain_length(b, b.index(names[0]), b.index(names[1]))


def size_ratio(length_a: float, length_b: float) -> float:
    """How much larger A's body is than B's (1 when either has no leg to measure)."""
    return length_a / length_b if length_a > 0 and length_b > 0 else 1.0


def floor_height(motion: Motion, up: Vector3) -> float:
    """The height along ``up`` of the floor the motion stands on: the median over frames of the lowest joint."""
    p = fk.joint_positions(fk.local2global(motion.skeleton, motion.rotations, motion.locations, motion.scales))
    return float(np.median((p @ (np.asarray(up, float) / np.linalg.norm(up))).min(axis=1)))


def shared_bones(a: Skeleton, b: Skeleton, allow_few: bool) -> str | None:
    """A warning naming how many of A's bones B lacks (they hold their rest pose after the cut), or None;
    refused when B has fewer than MIN_SHARED of them, unless ``allow_few``."""
    missing = [name for name in a.names if name not in b]
    shared = a.n_joints - len(missing)
    if not missing:
        return None
    if not shared:
        raise InputError("the two armatures have no bones in common")
    what = (f"clip B's armature has {shared} of A's {a.n_joints} bones: the other {len(missing)} "
            f"({', '.join(missing[:5])}{', ...' if len(missing) > 5 else ''}) hold their rest pose after the cut")
    if shared < MIN_SHARED * a.n_joints and not allow_few:
        raise InputError(what + " (fewer than half: choose clips of one skeleton, or allow it with --allow-few-bones)")
    return what


# --------------------------------------------------------------------------- blending

def quintic_decay(x0: np.ndarray, v0: np.ndarray, n: int, blend: int, fps: float) -> np.ndarray:
    """(n, ...) offsets from ``x0`` with velocity ``v0`` (per second) to exactly 0 at frame ``blend``.

    Bollo's inertialization polynomial: x(T) = x'(T) = x''(T) = 0, x(0) = x0, x'(0) = v0 and
    the initial acceleration that avoids overshoot when v0 points toward zero.
    """
    out = np.zeros((n,) + np.shape(x0))
    if blend <= 0:
        return out
    T = blend / fps
    a0 = (-8.0 * v0 * T - 20.0 * x0) / T ** 2
    A = -(a0 * T ** 2 + 6.0 * v0 * T + 12.0 * x0) / (2.0 * T ** 5)
    B = (3.0 * a0 * T ** 2 + 16.0 * v0 * T + 30.0 * x0) / (2.0 * T ** 4)
    C = -(3.0 * a0 * T ** 2 + 12.0 * v0 * T + 20.0 * x0) / (2.0 * T ** 3)
    k = min(n, blend)
    t = (np.arange(k) / fps).reshape((k,) + (1,) * np.ndim(x0))
    out[:k] = ((((A * t + B) * t + C) * t + a0 / 2.0) * t + v0) * t + x0
    return out


def _velocity(values: np.ndarray, k: int, fps: float, rotation: bool) -> np.ndarray:
    """Per-second velocity arriving at frame k: the backward difference (k-1 to k), or the forward
    one at a clip's first frame. Both clips use the same scheme, so a clip cut into itself at one
    frame has no velocity offset."""
    lo, hi = (k - 1, k) if k > 0 else (k, k + 1)
    if hi >= len(values):
        return np.zeros(values.shape[1:-1] + (3,))
    if rotation:
        return tf.quat_to_rotation_vector(tf.quat_multiply(values[hi], tf.quat_conjugate(values[lo]))) * fps
    return (values[hi] - values[lo]) * fps


def inertialize(a: Motion, cut_a: int, b: Motion, cut_b: int, blend: int) -> tuple:
    """(rotations, locations, scales) of the output from the cut on: B plus decaying offsets."""
    fps = a.fps
    qa, qb = a.rotations, b.rotations[cut_b:]
    offset_q = tf.quat_to_rotation_vector(tf.quat_multiply(qa[cut_a], tf.quat_conjugate(qb[0])))
    vel_q = _velocity(qa, cut_a, fps, True) - _velocity(b.rotations, cut_b, fps, True)
    decay_q = quintic_decay(offset_q, vel_q, len(qb), blend, fps)
    rot = tf.quat_multiply(tf.rotation_vector_to_quat(decay_q), qb)
    rot[blend:] = qb[blend:]                    # exactly B after the blend
    la, lb = a.locations, b.locations[cut_b:]
    offset_l = la[cut_a] - lb[0]
    vel_l = _velocity(la, cut_a, fps, False) - _velocity(b.locations, cut_b, fps, False)
    loc = lb + quintic_decay(offset_l, vel_l, len(lb), blend, fps)
    return rot, loc, np.array(b.scales[cut_b:])


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def crossfade(a: Motion, cut_a: int, b: Motion, cut_b: int, blend: int) -> tuple:
    """(rotations, locations, scales) from the cut on: A (held at its end) faded into B."""
    n = b.n_frames - cut_b
    ka = np.minimum(cut_a + np.arange(n), a.n_frames - 1)
    w = _smoothstep(np.arange(n) / blend) if blend > 0 else np.ones(n)
    rot = tf.quat_slerp(a.rotations[ka], b.rotations[cut_b:], np.broadcast_to(w[:, None], (n, a.skeleton.n_joints)))
    ww = w[:, None, None]
    loc = a.locations[ka] * (1 - ww) + b.locations[cut_b:] * ww
    scale = a.scales[ka] * (1 - ww) + b.scales[cut_b:] * ww
    return rot, loc, scale


def transition(a: Motion, b: Motion, cut: Cut, blend: int, method: str = "inertialize") -> Motion:
    """A's frames before ``cut.a``, then B (already at A's rate, on A's skeleton, aligned) from ``cut.b``."""
    if method not in ("inertialize", "crossfade"):
        raise InputError(f"transition method must be inertialize or crossfade, got {method!r}")
    if b.skeleton.names != a.skeleton.names:
        raise ValueError("transition needs B on A's skeleton (retarget.onto_skeleton)")
    check_cut(a, b, cut, blend)
    tail = (inertialize if method == "inertialize" else crossfade)(a, cut.a, b, cut.b, blend)
    parts = [np.concatenate([np.asarray(x)[:cut.a], y], axis=0)
             for x, y in zip((a.rotations, a.locations, a.scales), tail)]
    return Motion(a.skeleton, a.fps, parts[0], parts[1], parts[2])


def check_cut(a: Motion, b: Motion, cut: Cut, blend: int) -> None:
    """The cut inside both clips, with the blend's frames after it in B."""
    if not 0 <= cut.a < a.n_frames:
        raise InputError(f"the cut in A (frame index {cut.a}) is outside A's {a.n_frames} frames")
    if not 0 <= cut.b < b.n_frames:
        raise InputError(f"the cut in B (frame index {cut.b}) is outside B's {b.n_frames} frames")
    after = b.n_frames - 1 - cut.b
    if blend > after:
        raise InputError(f"the blend ({blend} frames) is longer than what follows the cut in B ({after} frames)")


# --------------------------------------------------------------------------- the cut search

def features(motion: Motion, frames: np.ndarray, feet: list, up: Vector3 = UP, forward: Vector3 = FORWARD,
             floor: float = 1e-3, blend: int = 24, root: int | None = None,
             contact: np.ndarray | None = None) -> tuple:
    """(values, weights), both (len(frames), D): what the cut search compares, and how much each
    dimension counts at each frame.

    Values: joint positions and per-frame displacements in root-aligned space (the ground position
    of ``root``, the body's root, at the origin, its heading turned to the rest's, so two clips compare
    however they are placed), then one 0/1 contact value per foot. Weights: a difference
    in a joint's position costs in proportion to how far it would move the joint per frame
    over the blend against how far the joint moves on its own (1 / (1.5 speed + floor), ``floor``
    in skeleton units), so slow joints (a planted foot, a resting hand) must match closely; feet
    count FOOT_WEIGHT times more. Contacts are ``core.contacts``' (near the floor and slow relative
    to the ground the feet stand on, so an in-place cycle's stance is one): ``contact``, the clip's
    (n_frames, len(feet)) mask, is found over the whole clip when not given; a mismatch costs
    CONTACT_WEIGHT floors, so cuts join stance with stance. Joints outside ``root``'s subtree (a
    static reference above the pelvis) weigh nothing. FK runs only at the frames and the ones before.
    """
    up = np.asarray(up, float) / np.linalg.norm(up)
    frames = np.asarray(frames, np.int64)
    before = np.maximum(frames - 1, 0)
    needed, where = np.unique(np.concatenate([before, frames]), return_inverse=True)
    local, skeleton_p = _root_aligned_positions(motion.take(needed), up, forward, root)
    k = len(frames)
    at, prev = where[k:], where[:k]
    span = np.maximum(frames - before, 1)[:, None]
    displacement = (local[at] - local[prev]) / span[..., None]
    speed = np.linalg.norm(skeleton_p[at] - skeleton_p[prev], axis=-1) / span     # (k, J) units per frame
    w = 1.0 / (1.5 * speed + floor)
    if root is not None:           # joints above the body's root (a static reference) are not the body
        w[:, ~motion.skeleton.subtree_mask(root)] = 0.0
    w[:, feet] *= FOOT_WEIGHT
    w3 = np.repeat(w, 3, axis=1)
    values = [local[at].reshape(k, -1), displacement.reshape(k, -1)]
    weights = [w3, w3 * max(1.0, blend / 4.0)]
    if len(feet):
        contact = motion_contacts(motion, up, feet).mask if contact is None else contact
        values.append(contact[frames].astype(float))
        weights.append(np.full((k, len(feet)), CONTACT_WEIGHT))
    return np.concatenate(values, axis=1), np.concatenate(weights, axis=1)


def _root_aligned_positions(sub: Motion, up: Vector3, forward: Vector3, root: int | None = None) -> tuple:
    """(root-aligned, skeleton-space) (F, J, 3) joint positions of every frame of ``sub``: the first
    with the ground position of ``root`` (the body's root, the pelvis; default: the first root) at the
    origin and its heading removed."""
    p = fk.local2global(sub.skeleton, sub.rotations, sub.locations, sub.scales)[:, :, :3, 3]
    root_p, heading = root_ground_frames(sub, up, forward, root)
    inv = tf.quat_to_matrix(tf.quat_conjugate(heading))
    return np.einsum("fab,fjb->fja", inv, p - _on_ground(root_p, up)[:, None]), p


def pair_costs(a: tuple, b: tuple) -> np.ndarray:
    """Weighted squared distances sum_d w_id^2 (a_id - b_jd)^2 between every frame i of ``a`` and j
    of ``b`` (weights from ``a``'s side), as three matrix products."""
    fa, wa = a
    fb, _ = b
    w2 = wa * wa
    d = (w2 * fa * fa).sum(1)[:, None] + w2 @ (fb * fb).T - 2.0 * (w2 * fa) @ fb.T
    return np.maximum(d, 0.0)


def _symmetric_cost(a: tuple, b: tuple) -> float:
    """The distance of one pair with each dimension weighted by the smaller weight (the faster joint)."""
    (fa, wa), (fb, wb) = a, b
    return float(np.sum((np.minimum(wa, wb) * (fa - fb)) ** 2))


def search_cut(feature_a: Callable[[np.ndarray], tuple], feature_b: Callable[[np.ndarray], tuple],
               window_a: tuple, window_b: tuple) -> Cut:
    """The pair (i, j) of window_a x window_b (inclusive index ranges) whose frames differ least,
    coarse to fine. ``feature_a(frames)`` returns the (values, weights) of A's frames (``features``).

    The grid has at most COARSE frames per window; the KEEP best pairs are refined around at a
    quarter of the stride until the stride is one frame; the final KEEP are ranked by the
    symmetric cost (each dimension weighted for the faster of the two joints).
    """
    a0, a1 = window_a
    b0, b1 = window_b
    stride = max(1, int(np.ceil(max(a1 - a0 + 1, b1 - b0 + 1) / COARSE)))
    ia, ib = np.arange(a0, a1 + 1, stride), np.arange(b0, b1 + 1, stride)
    cache_a, cache_b = _FeatureCache(feature_a), _FeatureCache(feature_b)
    best = _best_pairs(pair_costs(cache_a(ia), cache_b(ib)), ia, ib)
    while stride > 1:
        stride = max(1, stride // 4)
        candidates = []
        for i, j, _c in best:
            ra = np.arange(max(a0, i - 4 * stride), min(a1, i + 4 * stride) + 1, stride)
            rb = np.arange(max(b0, j - 4 * stride), min(b1, j + 4 * stride) + 1, stride)
            candidates += _best_pairs(pair_costs(cache_a(ra), cache_b(rb)), ra, rb)
        best = sorted(dict(((i, j), (i, j, c)) for i, j, c in candidates).values(), key=lambda x: x[2])[:KEEP]
    ranked = sorted((_symmetric_cost(cache_a(np.array([i])), cache_b(np.array([j]))), i, j) for i, j, _c in best)
    cost, i, j = ranked[0]
    return Cut(int(i), int(j), float(cost))


def _best_pairs(costs: np.ndarray, ia: np.ndarray, ib: np.ndarray) -> list:
    flat = np.argsort(costs, axis=None)[:KEEP]
    r, c = np.unravel_index(flat, costs.shape)
    return [(int(ia[x]), int(ib[y]), float(costs[x, y])) for x, y in zip(r, c)]


class _FeatureCache:
    """Features of frames computed once: ``self(frames)`` -> (values, weights) for frame indices."""

    def __init__(self, compute):
        self.compute = compute
        self.rows: dict = {}

    def __call__(self, frames: np.ndarray) -> tuple:
        missing = [int(f) for f in frames if int(f) not in self.rows]
        if missing:
            values, weights = self.compute(np.array(missing))
            for f, v, w in zip(missing, values, weights):
                self.rows[f] = (v, w)
        rows = [self.rows[int(f)] for f in frames]
        return np.stack([r[0] for r in rows]), np.stack([r[1] for r in rows])


def default_windows(n_a: int, n_b: int, blend: int) -> tuple:
    """A's last half (not its first frame) and B's first half (leaving room for the blend)."""
    wa = (min(max(1, (n_a - 1) // 2), n_a - 1), n_a - 1)      # a one-frame A: its only frame
    wb = (0, max(0, min((n_b - 1) // 2, n_b - 1 - blend)))
    return wa, wb


def output_rate(rate_a: float, rate_b: float) -> float:
    """The result's rate: B's when it is more than RATE_TOLERANCE above A's (its detail kept), else A's (two
    takes at 120.00048 and 120.0048 fps stay on A's frames)."""
    return rate_b if rate_b > rate_a * (1.0 + RATE_TOLERANCE) else rate_a


def blend_for_offset(a: Motion, cut_a: int, b: Motion, cut_b: int, floor_speed: float) -> int:
    """The default blend in frames: long enough that decaying the offset at the cut moves no joint
    faster than the clips move it there (Bollo: the blend follows the offset to be decayed), at least
    DEFAULT_BLEND_SECONDS and at most MAX_BLEND_SECONDS.

    The quintic decay of an offset x0 from rest peaks at DECAY_PEAK x0 / T; each joint's own speed is
    the faster of A's arriving at the cut and B's leaving it, at least ``floor_speed`` (units per
    second: idle clips barely move, and a blend cannot hide any offset in no motion)."""
    pa = fk.joint_positions(fk.local2global(a.skeleton, *_frames(a, [max(cut_a - 1, 0), cut_a])))
    pb = fk.joint_positions(fk.local2global(b.skeleton, *_frames(b, [cut_b, min(cut_b + 1, b.n_frames - 1)])))
    offset = np.linalg.norm(pa[1] - pb[0], axis=-1)
    own = np.maximum(np.linalg.norm(pa[1] - pa[0], axis=-1), np.linalg.norm(pb[1] - pb[0], axis=-1)) * a.fps
    seconds = DECAY_PEAK * float(np.max(offset / np.maximum(own, floor_speed)))
    return int(np.clip(round(seconds * a.fps), round(DEFAULT_BLEND_SECONDS * a.fps), round(MAX_BLEND_SECONDS * a.fps)))


def _frames(m: Motion, ks: list) -> tuple:
    return m.rotations[ks], m.locations[ks], m.scales[ks]


def blend_frames(blend: float | None, fps: float) -> int:
    """The blend in whole frames of A: the given number, or about DEFAULT_BLEND_SECONDS."""
    return int(round(DEFAULT_BLEND_SECONDS * fps)) if blend is None else int(round(blend))


def onto(b: Motion, skeleton: Skeleton) -> Motion:
    """B played by A's skeleton (same names, other rests allowed)."""
    return b if b.skeleton is skeleton else retarget.onto_skeleton(b, skeleton)


def check_keys(duration: float, fps: float, n_joints: int, what: str) -> int:
    """The number of frames of a clip lasting ``duration`` s at ``fps``, refused (InputError) when its
    bones' keys would be more than MAX_KEYS."""
    frames = np.floor(duration * fps + 1e-9) + 1
    keys = frames * CHANNELS_PER_BONE * n_joints
    if not np.isfinite(keys) or keys > MAX_KEYS:
        raise InputError(f"{what} lasts {duration:g} s: at {fps:g} fps that is {frames:,.0f} frames of {n_joints} "
                         f"bones, {keys:,.0f} keys: more than the {MAX_KEYS:,} an edit writes")
    return int(frames)


class AtRateOn:
    """Clip B as the transition plays it, sampled by time at ``fps`` (the output's rate) and played by
    ``skeleton`` (A's), made only for the frames asked for (``take``): the cut search needs a few
    hundred frames of B and the output only B's frames from the cut on.

    ``played(seconds)`` gives B's Motion (on its own skeleton) at those times after its first frame
    as its player evaluates it (the adapter: Blender's F-curves); without it, B's frames are
    interpolated (slerp and lerp), which between keys of a curve that is not linear is not B.
    """

    def __init__(self, motion: Motion, fps: float, skeleton: Skeleton,
                 played: Callable[[np.ndarray], Motion] | None = None):
        if not any(name in motion.skeleton for name in skeleton.names):
            raise InputError("the two armatures have no bones in common")
        self.source, self.fps, self.skeleton, self.played = motion, float(fps), skeleton, played
        self.n_frames = (motion.n_frames if self.fps == motion.fps
                         else check_keys(motion.duration, self.fps, skeleton.n_joints, "clip B"))

    def take(self, frames: np.ndarray) -> Motion:
        frames = np.asarray(frames, np.int64)
        if self.fps == self.source.fps:
            m = self.source.take(frames)
        elif self.played is not None:
            m = self.played(np.minimum(frames / self.fps, self.source.duration))
            m = Motion(m.skeleton, self.fps, m.rotations, m.locations, m.scales)
        else:
            p = self.source.sample(frames / self.fps)
            m = Motion(self.source.skeleton, self.fps, p.rotations, p.locations, p.scales)
        return onto(m, self.skeleton)
