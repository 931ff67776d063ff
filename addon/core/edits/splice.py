"""Splice the upper body of one motion onto the lower body of another.

Joints in the splice root's subtree take the upper motion's rotations; every other
joint keeps the lower motion's channels untouched. The two motions may belong to
skeletons with the same joint names but different rest orientations: rotations are
transferred so that each joint's rotation relative to its parent *in skeleton
axes* is preserved (``core.retarget``).

Root space:
* LOCAL: the splice root's L is copied (the torso rides on the lower pelvis).
* WORLD: the root keeps the upper motion's skeleton-space orientation W.
* HEADING: the upper root orientation relative to its own heading (yaw of the
  body's root, the pelvis, about ``up``; a static top joint above it has none) is
  applied on the lower motion's heading. ``up`` and ``forward`` are in skeleton space:
  the adapter takes them from the world (a Y-up FBX armature's up is its +Y).

Timing: output frame k (time t = k / fps of the lower motion) reads the upper motion
at ``t - offset`` ('hold' clamps, 'loop' wraps) or, with 'fit', at the time stretched
so the upper clip spans the rest of the lower one.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import fk, retarget
from .. import transforms as tf
from ..body import body_root, common_ancestor
from ..errors import InputError
from ..motion import Motion, constant_channel, is_constant
from ..edit import EditSpec
from ..options import Choice, Cli, Options, option
from ..orientation import FORWARD, UP, basis_for_world, heading_quat, rest_rotations, world_rotations
from ..skeleton import Skeleton
from ..transforms import Vector3

SPACE_CHOICES = (Choice("LOCAL", "Local", "Copy the splice root's rotation relative to its parent"),
                 Choice("HEADING", "Heading", "Keep the upper torso's orientation relative to its root's heading"),
                 Choice("WORLD", "World", "Keep the upper torso's armature-space orientation"))
TIMING_CHOICES = (Choice("hold", "Hold", "Hold the upper motion's last pose"),
                  Choice("loop", "Loop", "Loop the upper motion"),
                  Choice("fit", "Fit", "Stretch the upper motion to the lower one's length"))
SPACES = tuple(c.id for c in SPACE_CHOICES)
TIMINGS = tuple(c.id for c in TIMING_CHOICES)


@dataclass(frozen=True)
class SpliceOptions(Options):
    """Splice: the upper body of one action onto the lower body of another."""
    lower_action: str = option("", "action", "Lower Body", "Default: the armature's current action",
                               cli=Cli(flags=("--lower",), metavar="ACTION",
                                       help="lower-body action (default: the armature's)"))
    upper_action: str = option("", "action", "Upper Body", "Action for the splice root's subtree",
                               cli=Cli(flags=("--upper",), metavar="ACTION|FILE[:ACTION]", required=True,
                                       help="upper-body action"))
    root_bone: str = option("", "bone", "Root Bone", "Default: the lowest joint above the legs",
                            cli=Cli(metavar="B", help="splice root (default: the lowest joint above the legs)"))
    weight: float = option(1.0, "float", "Weight", "Blend weight of the upper motion", unit="FACTOR",
                           min=0.0, max=1.0, cli=Cli(metavar="W", help="blend weight 0..1 (default 1)"))
    space: str = option("LOCAL", "choice", "Space", "How the upper torso is oriented", choices=SPACE_CHOICES,
                        advanced=True)
    timing: str = option("hold", "choice", "Timing", "What the upper motion does when it is shorter",
                         choices=TIMING_CHOICES, advanced=True, cli=Cli(flags=("--time",)))
    offset: float = option(0.0, "frames", "Offset", "Start the upper motion this many frames later",
                           unit="FRAMES", advanced=True, cli=Cli(metavar="FRAMES", help="start the upper motion later"))

    def check(self) -> None:
        if not self.upper_action:
            raise InputError("choose the upper-body action")


SPEC = EditSpec(name="splice", options=SpliceOptions, label="Splice Upper Body",
                description="Splice the upper body of one action onto the lower body of another",
                operator="splice_upper_body", icon="MOD_ARMATURE", button="Splice")


LEG_BAND = 0.25   # legs end in the lowest quarter of the body's height,
LEG_DROP = 0.4    # and this much of it below the pelvis (a standing human's: about 0.55)


def default_splice_root(skeleton: Skeleton, up: Vector3 = UP, positions: Vector3 | None = None) -> str:
    """The splice root: the lowest joint whose subtree holds the head and both arms and no leg.

    Found from the pose and the topology, not from names: ``positions`` (J, 3) are the joints'
    positions in a space where ``up`` is up (the first frame in world space, as the adapter gives
    them; default: the rest pose in skeleton space). The pelvis is where the chain to the head
    and the chain to the lowest end effector part. Legs are the pelvis's subtrees that do not
    hold the head and end in the lowest LEG_BAND of the body, at least LEG_DROP of it below the
    pelvis (so hanging hands are not legs; a static top joint on the floor does not count). The
    upper body is the end effectors of the pelvis's subtree that holds the head; their deepest
    common joint is the root. Refused, naming the candidates, when no leg
    is found, or a leg's subtree also holds an end effector above the root (an arm hanging
    with a leg), or nothing separates the upper body from the legs.
    """
    up = np.asarray(up, float) / np.linalg.norm(up)
    p = skeleton.rest_global[:, :3, 3] if positions is None else np.asarray(positions, float)
    h = p @ up
    ends = skeleton.end_effectors
    body = float(h.max() - h.min()) or 1.0
    head = max(ends, key=lambda e: h[e])
    pelvis = common_ancestor(skeleton, [head, min(ends, key=lambda e: h[e])])
    head_side = _child_towards(skeleton, pelvis, head)
    legs = [c for c in skeleton.children(pelvis) if c != head_side and _is_leg(skeleton, c, h, body, pelvis)]
    leg_ends = {e for c in legs for e in skeleton.subtree(c) if e in ends}
    # The upper body is the pelvis's subtree that holds the head (stubs beside the legs, such as
    # hip bones that end at the pelvis, belong to neither).
    upper_side = set(skeleton.subtree(head_side)) if head_side is not None else set(ends)
    upper = [e for e in ends if e not in leg_ends and e in upper_side]
    root = common_ancestor(skeleton, upper)
    candidates = ", ".join(skeleton.names[j] for j in [pelvis] + _path_down(skeleton, pelvis, head)[:4])
    if not legs:
        raise InputError(f"no legs found below {skeleton.names[pelvis]!r} in the first frame: "
                         f"choose the splice root bone (candidates: {candidates})")
    tangled = [skeleton.names[e] for e in leg_ends if h[e] > h[pelvis]]
    if tangled or skeleton.subtree_mask(root)[list(leg_ends)].any():
        raise InputError("no joint separates the upper body from the legs"
                         + (f" ({', '.join(sorted(tangled))} hang(s) with a leg)" if tangled else "")
                         + f": choose the splice root bone (candidates: {candidates})")
    return skeleton.names[root]


def _child_towards(skeleton: Skeleton, joint: int, descendant: int) -> int | None:
    """The child of ``joint`` on the way to ``descendant`` (None if it is ``joint`` itself)."""
    path = _path_down(skeleton, joint, descendant)
    return path[0] if path else None


def _path_down(skeleton: Skeleton, joint: int, descendant: int) -> list:
    """Joints from ``joint``'s child down to ``descendant`` (empty when they are the same)."""
    chain = [descendant] + skeleton.ancestors(descendant)
    return list(reversed(chain[:chain.index(joint)])) if joint in chain else []


def _is_leg(skeleton: Skeleton, child: int, h: np.ndarray, body: float, pelvis: int) -> bool:
    """Whether ``child``'s subtree ends low (in the lowest LEG_BAND of the body) and LEG_DROP of the body
    below the pelvis (measured from the pelvis, not from a static top joint on the floor)."""
    lowest = h[skeleton.subtree(child)].min()
    return bool(lowest <= h.min() + LEG_BAND * body and lowest <= h[pelvis] - LEG_DROP * body)


def upper_times(lower: Motion, upper: Motion, timing: str, offset_frames: float) -> np.ndarray:
    """Upper-motion times (seconds) for every lower-motion frame."""
    if timing not in TIMINGS:
        raise InputError(f"splice timing must be one of {', '.join(TIMINGS)}, got {timing!r}")
    t = np.arange(lower.n_frames) / lower.fps - float(offset_frames) / lower.fps
    if timing == "fit":
        span = lower.duration - float(offset_frames) / lower.fps
        if span <= 0:
            raise InputError("the offset leaves no time for the upper motion")
        t = np.clip(t, 0.0, None) * (upper.duration / span)
    return t


def splice(lower: Motion, upper: Motion, root: str | None = None, weight: float = 1.0, space: str = "LOCAL",
           timing: str = "hold", offset: float = 0.0, up: Vector3 = UP, forward: Vector3 = FORWARD,
           body: str | None = None) -> Motion:
    """A new Motion: ``lower`` with ``upper``'s subtree of ``root`` spliced in, blended by ``weight``;
    HEADING turns about the heading of ``body`` (default: the pelvis in lower's first frame)."""
    space = space.upper()
    if space not in SPACES:
        raise InputError(f"splice space must be one of {', '.join(SPACES)}, got {space!r}")
    weight = float(weight)
    if not 0.0 <= weight <= 1.0:
        raise InputError(f"splice weight must be between 0 and 1, got {weight:g}")
    sk_l, sk_u = lower.skeleton, upper.skeleton
    root = default_splice_root(sk_l, up) if root is None else root
    if root not in sk_l:
        raise InputError(f"splice root bone {root!r} is not in the lower motion's armature")
    subtree = sk_l.subtree(root)
    missing = [sk_l.names[j] for j in subtree if sk_l.names[j] not in sk_u]
    if missing:
        raise InputError(f"bone {missing[0]!r} is missing from the upper motion's armature"
                         + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""))
    up_ids = [sk_u.index(sk_l.names[j]) for j in subtree]
    t = upper_times(lower, upper, timing, offset)
    src = upper.sample(t, loop=(timing == "loop"))   # may be read-only views of upper's arrays
    rot_u, loc_u, scale_u = (_columns(a, up_ids) for a in (src.rotations, src.locations, src.scales))
    del src
    rot_u, loc_u = retarget.convert(rot_u, loc_u, retarget.rest_change(sk_l, subtree, sk_u, up_ids))
    rid = sk_l.index(root)
    if space != "LOCAL":
        rot_u, unit_up = np.array(rot_u), np.asarray(up, float) / np.linalg.norm(up)
        ids = (rid, sk_u.index(root)) + _body_ids(lower, upper, body, unit_up)
        rot_u[:, 0] = _root_in_space(lower, upper, t, timing, ids, rot_u[:, 0], space, unit_up, forward)
    rot = _blend_rotations(_columns(lower.rotations, subtree), rot_u, weight)
    loc = _lerp(_columns(lower.locations, subtree), loc_u, weight)
    scale = _lerp(_columns(lower.scales, subtree), scale_u, weight)
    if len(subtree) == sk_l.n_joints:  # the lower motion holds only the subtree: nothing else to keep
        return Motion(sk_l, lower.fps, rot, loc, scale)
    return Motion(sk_l, lower.fps, _with_columns(lower.rotations, subtree, rot),
                  _with_columns(lower.locations, subtree, loc), _with_columns(lower.scales, subtree, scale))


def _columns(a, ids):
    """a[:, ids] (joints on axis 1), without a copy when ids are all of a's joints in order."""
    if list(ids) == list(range(a.shape[1])):
        return a
    return constant_channel(a[0, ids], len(a)) if is_constant(a) else a[:, ids]


def _with_columns(a, ids, values):
    """A new array: ``a`` with joints ``ids`` (axis 1) replaced by ``values``."""
    if is_constant(a) and is_constant(values):
        row = np.array(a[0])
        row[ids] = values[0]
        return constant_channel(row, len(a))
    out = np.array(a)
    out[:, ids] = values
    return out


def _lerp(a, b, w):
    """Blend the lower (a) and sampled upper (b) values; may return a or b themselves."""
    if w == 1.0:
        return b
    if w == 0.0:
        return a
    if is_constant(a) and is_constant(b):
        return constant_channel(a[0] + (b[0] - a[0]) * w, len(a))
    return a + (b - a) * w


def _blend_rotations(a, b, w):
    if w == 1.0:
        return b
    if w == 0.0:
        return a.copy()
    return tf.quat_slerp(a, b, np.full(a.shape[:-1], w))


def _body_ids(lower: Motion, upper: Motion, body: str | None, up: Vector3) -> tuple:
    """(lower's, upper's) ids of the body's root: ``body``, or the lower motion's pelvis in its first
    frame; the upper motion's joint of that name, or its own pelvis."""
    if body is None:
        first = fk.local2global(lower.skeleton, *(np.asarray(a[:1]) for a in (lower.rotations, lower.locations,
                                                                              lower.scales)))[0]
        body = lower.skeleton.names[body_root(lower.skeleton, fk.joint_positions(first), up)]
    if body not in upper.skeleton:
        first = fk.local2global(upper.skeleton, *(np.asarray(a[:1]) for a in (upper.rotations, upper.locations,
                                                                              upper.scales)))[0]
        return lower.skeleton.index(body), body_root(upper.skeleton, fk.joint_positions(first), up)
    return lower.skeleton.index(body), upper.skeleton.index(body)


def _root_in_space(lower, upper, t, timing, ids, fallback, space, up, forward):
    """Basis rotation of the splice root that gives it the WORLD/HEADING orientation; ``ids``: the splice
    root's and the body's root's ids (lower, upper, lower, upper)."""
    sk_l = lower.skeleton
    rid_l, rid_u, body_l, body_u = ids
    w_up = world_rotations(upper, [rid_u, body_u])  # (F_u, 2, 4)
    w_up_t = _sample_quats(upper, w_up[:, 0], t, timing == "loop")
    if space == "HEADING":
        h_u = heading_quat(_sample_quats(upper, w_up[:, 1], t, timing == "loop"), up, forward)
        h_l = heading_quat(world_rotations(lower, [body_l])[:, 0], up, forward)
        w_up_t = tf.quat_multiply(tf.quat_multiply(h_l, tf.quat_conjugate(h_u)), w_up_t)
    p = sk_l.parents[rid_l]
    parent_pose = None if p < 0 else fk.local2global(sk_l, lower.rotations, lower.locations, lower.scales,
                                                     joints=[p])[:, 0]
    q = basis_for_world(sk_l, rid_l, parent_pose, w_up_t, rest_rotations(sk_l)[rid_l])
    return tf.quat_toward(q, fallback)


def _sample_quats(motion, q, t, loop):
    seg, u = motion.segment(t, loop)
    if motion.n_frames == 1:
        return q[seg]
    return tf.quat_slerp(q[seg], q[seg + 1], u)
