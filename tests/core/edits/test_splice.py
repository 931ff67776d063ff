"""addon/core/edits/splice.py: the upper body of one motion on the lower body of another.

Oracles:
* a hand-built Hips / Spine / Leg rig (rests identity) for the root spaces. The lower
  hips turn Rz(psi_k) Rx(-10 deg) with the yaw psi going 0 -> 90 deg, the upper hips
  Rz(phi_k) with phi going 30 -> 90 deg, the upper spine Rx(20 deg) on them. Then, by
  hand: LOCAL copies Rx(20); HEADING keeps the spine's rotation relative to the hips'
  heading, so the spine's world rotation is Rz(psi_k) Rx(20) and its basis
  (Rz(psi) Rx(-10))^-1 Rz(psi) Rx(20) = Rx(30) on every frame; WORLD keeps the upper
  world rotation Rz(phi_k) Rx(20). Rz(a) Rx(b) as a quaternion is
  (cos a/2 cos b/2, cos a/2 sin b/2, sin a/2 sin b/2, sin a/2 cos b/2).
* a rest change by hand: a bone whose upper rest is turned Rz(90) has its local X along
  the skeleton's +Y, so turning it about X is turning the lower bone (rest identity)
  about Y, and its location (1, 0, 0) is the lower bone's (0, 1, 0).
* timing by hand (frame k of a 120 fps lower motion reads the upper at k / 120 s,
  later by the offset, wrapped, or stretched); properties on the humanoid: joints
  outside the subtree bit-identical, parent-relative rotations in skeleton axes
  preserved between skeletons with different rests, splicing a motion with itself
  changes nothing, weights interpolate the angle linearly.
"""
import numpy as np
import pytest

from addon.core import Motion, Skeleton, fk
from addon.core import transforms as tf
from addon.core.edits import splice as sp
from addon.core.errors import InputError
from addon.core.motion import constant_channel, is_constant
from addon.core.orientation import world_rotations
from tests.core.skeletons import (deg, humanoid, other_rest, qx, qy, qz, rz, smooth_motion, two_joints,
                                  with_constant_channels)


def zx(a, b):
    """Rz(a) Rx(b) as quaternions, by hand (see the module docstring)."""
    a, b = np.broadcast_arrays(np.asarray(a, float) / 2, np.asarray(b, float) / 2)
    return np.stack([np.cos(a) * np.cos(b), np.cos(a) * np.sin(b), np.sin(a) * np.sin(b), np.sin(a) * np.cos(b)], -1)


N = 11
PSI = np.linspace(0, deg(90), N)              # lower hips yaw
PHI = np.linspace(deg(30), deg(90), N)        # upper hips yaw


def hips_spine_leg():
    rest = np.tile(np.eye(4), (3, 1, 1))
    rest[:, :3, 3] = [[0, 0, 1], [0, 0, 0.1], [0.1, 0, -0.5]]         # Spine and Leg relative to Hips
    return Skeleton(["Hips", "Spine", "Leg"], [-1, 0, 0], rest)


def lower_and_upper():
    sk = hips_spine_leg()
    lower_rot = np.stack([tf.quat_multiply(qz(PSI), qx(deg(-10))), np.tile(qx(deg(5)), (N, 1)),
                          np.tile(qy(deg(7)), (N, 1))], 1)
    lower_loc = np.zeros((N, 3, 3))
    lower_loc[:, 0, 0] = np.linspace(0, 1, N)
    upper_rot = np.stack([qz(PHI), np.tile(qx(deg(20)), (N, 1)), np.tile(qx(deg(-40)), (N, 1))], 1)
    return Motion(sk, 30.0, lower_rot, lower_loc), Motion(sk, 30.0, upper_rot)


def _outside_untouched(lower, out, inside):
    outside = [j for j in range(lower.skeleton.n_joints) if j not in inside]
    for name in ("rotations", "locations", "scales"):
        np.testing.assert_array_equal(getattr(out, name)[:, outside], getattr(lower, name)[:, outside], err_msg=name)


# --------------------------------------------------------------------------- root spaces, by hand

def test_local_space_copies_the_rotation():
    lower, upper = lower_and_upper()
    out = sp.splice(lower, upper, root="Spine", space="LOCAL")
    np.testing.assert_array_equal(out.rotations[:, 1], upper.rotations[:, 1])
    _outside_untouched(lower, out, [1])


def test_heading_space_by_hand():
    lower, upper = lower_and_upper()
    out = sp.splice(lower, upper, root="Spine", space="HEADING")
    np.testing.assert_allclose(out.rotations[:, 1], np.tile(qx(deg(30)), (N, 1)), atol=1e-12)
    np.testing.assert_allclose(world_rotations(out)[:, 1], zx(PSI, deg(20)), atol=1e-12)
    # The last frame, where the lower hips have yawed 90 deg: Rz(90) Rx(20).
    c45, s45, c10, s10 = np.cos(deg(45)), np.sin(deg(45)), np.cos(deg(10)), np.sin(deg(10))
    np.testing.assert_allclose(world_rotations(out)[-1, 1], [c45 * c10, c45 * s10, s45 * s10, s45 * c10], atol=1e-12)
    _outside_untouched(lower, out, [1])


def test_world_space_by_hand():
    lower, upper = lower_and_upper()
    out = sp.splice(lower, upper, root="Spine", space="WORLD")
    np.testing.assert_allclose(world_rotations(out)[:, 1], zx(PHI, deg(20)), atol=1e-12)
    # On the last frame both hips have yawed 90 deg: the basis is Rx(10) Rx(20) = Rx(30).
    np.testing.assert_allclose(out.rotations[-1, 1], qx(deg(30)), atol=1e-12)
    _outside_untouched(lower, out, [1])


def test_rest_change_between_skeletons_by_hand():
    # Lower: rests identity. Upper: B's rest turned Rz(90). Upper B turns Rx(theta_k) and sits at
    # location (1, 0, 0) in its rest axes: on the lower skeleton Ry(theta_k) and (0, 1, 0).
    theta = np.linspace(0, deg(60), 5)
    lower = Motion(two_joints(), 30, np.tile([1.0, 0, 0, 0], (5, 2, 1)))
    loc = np.zeros((5, 2, 3))
    loc[:, 1] = [1, 0, 0]
    upper = Motion(two_joints(rest_b=rz(deg(90))), 30, np.stack([qz(0.2 * theta), qx(theta)], 1), loc)
    out = sp.splice(lower, upper, root="A")
    np.testing.assert_allclose(out.rotations[:, 0], qz(0.2 * theta), atol=1e-12)       # same rests: copied
    np.testing.assert_allclose(out.rotations[:, 1], qy(theta), atol=1e-12)
    np.testing.assert_allclose(out.locations[:, 1], np.tile([0, 1, 0], (5, 1)), atol=1e-12)
    # And the bones end up in the same place in skeleton space as the upper ones.
    g_out = fk.local2global(lower.skeleton, out.rotations, out.locations)
    g_up = fk.local2global(upper.skeleton, upper.rotations, upper.locations)
    np.testing.assert_allclose(g_out[..., :3, 3], g_up[..., :3, 3], atol=1e-12)


# --------------------------------------------------------------------------- properties on the humanoid

def parent_relative_world(motion):
    """L_j = W_parent^-1 W_j for every joint (roots: W_j)."""
    w = world_rotations(motion)
    out = w.copy()
    for j, p in enumerate(motion.skeleton.parents):
        if p >= 0:
            out[:, j] = tf.quat_multiply(tf.quat_conjugate(w[:, p]), w[:, j])
    return out


def test_default_splice_root_is_spine1():
    # Legs: the hips' subtrees (not the head's) that end in the lowest quarter of the body, a
    # quarter of it below the hips. The root: the deepest joint holding every other end effector.
    assert sp.default_splice_root(humanoid()) == "Spine1"
    assert sp.default_splice_root(hips_spine_leg()) == "Spine"
    # Upside down (up = -Z) nothing hangs below the hips: no legs, so it cannot tell.
    with pytest.raises(InputError, match=r"no legs found below 'Hips'.*candidates: Hips, Leg"):
        sp.default_splice_root(hips_spine_leg(), up=[0, 0, -1])
    with pytest.raises(InputError, match="no legs found"):
        sp.default_splice_root(two_joints(head_a=(0, 0, 1), head_b=(0, 0, 0.5)))
    # Head hangs off Hips; Arm (above the hips) and Leg (below) off Spine: the leg's subtree
    # holds an arm, so no joint separates them.
    rest = np.tile(np.eye(4), (5, 1, 1))
    rest[:, :3, 3] = [[0, 0, 1], [0, 0, 0.2], [0, 0, 0.5], [0.3, 0, 0.2], [0.1, 0, -0.6]]
    tangled = Skeleton(["Hips", "Spine", "Head", "Arm", "Leg"], [-1, 0, 0, 1, 1], rest)
    with pytest.raises(InputError, match=r"no joint separates the upper body from the legs \(Arm hang"):
        sp.default_splice_root(tangled)


def test_default_splice_root_reads_the_pose_not_the_rest():
    """The humanoid's rest lying along +X (another studio's export), or hanging fingers below the
    hips: the first frame's pose, given with its up, decides."""
    sk = humanoid()
    p = sk.rest_global[:, :3, 3]
    lying = p[:, [2, 1, 0]] * [1, 1, -1]           # z -> x: the rest pose lies along X
    assert sp.default_splice_root(sk, up=[1, 0, 0], positions=lying) == "Spine1"
    # Fingers below the hips (arms hanging): still the arms' common joint, not the head.
    hanging = p.copy()
    for name in ("LeftHand", "RightHand"):
        hanging[sk.index(name), 2] = 0.9
    assert sp.default_splice_root(sk, positions=hanging) == "Spine1"
    # A torso with no legs: refused, naming where the splice could start.
    torso = Skeleton.from_rest_global(
        ["Hips", "Spine", "Head", "Arm"], [None, "Hips", "Spine", "Spine"],
        np.array([_at(0, 0, 1), _at(0, 0, 1.2), _at(0, 0, 1.6), _at(0.3, 0, 1.0)]))
    with pytest.raises(InputError, match="no legs found"):
        sp.default_splice_root(torso)


def _at(x, y, z):
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def test_splice_between_skeletons_preserves_parent_relative_rotations():
    sk_l = humanoid()
    sk_u = other_rest(sk_l, 4)
    lower = smooth_motion(sk_l, seed=1)
    upper = smooth_motion(sk_u, n=200, seed=2)
    out = sp.splice(lower, upper, weight=1.0, space="LOCAL")
    sub = sk_l.subtree("Spine1")
    up_ids = [sk_u.index(sk_l.names[j]) for j in sub]
    l_out, l_up = parent_relative_world(out), parent_relative_world(upper)
    assert tf.quat_angle(l_out[:, sub], l_up[:121, up_ids]).max() < 1e-9
    assert tf.quat_angle(out.rotations[:, sub], upper.rotations[:121, up_ids]).max() > 0.1   # the rests differ
    _outside_untouched(lower, out, sub)
    g_out = fk.local2global(sk_l, out.rotations, out.locations, out.scales)
    g_low = fk.local2global(sk_l, lower.rotations, lower.locations, lower.scales)
    outside = [j for j in range(sk_l.n_joints) if j not in sub]
    np.testing.assert_array_equal(g_out[:, outside], g_low[:, outside])


def test_splice_with_itself_changes_nothing():
    m = smooth_motion(humanoid())
    for space in ("LOCAL", "WORLD", "HEADING"):
        out = sp.splice(m, m, space=space)
        if space == "LOCAL":
            np.testing.assert_array_equal(out.rotations, m.rotations)
        else:
            assert tf.quat_angle(out.rotations, m.rotations).max() < 1e-9, space
        np.testing.assert_array_equal(out.locations, m.locations)
        np.testing.assert_array_equal(out.scales, m.scales)


def test_world_space_keeps_the_upper_orientation_on_the_humanoid():
    sk = humanoid()
    lower, upper = smooth_motion(sk, seed=3), smooth_motion(sk, seed=4)
    r = sk.index("Spine1")
    world = sp.splice(lower, upper, space="WORLD")
    assert tf.quat_angle(world_rotations(world)[:, r], world_rotations(upper)[:, r]).max() < 1e-9
    assert tf.quat_angle(world_rotations(lower)[:, r], world_rotations(upper)[:, r]).max() > 0.1
    _outside_untouched(lower, world, sk.subtree("Spine1"))


def test_splice_weight_and_timing():
    sk = humanoid()
    lower, upper = smooth_motion(sk, seed=5), smooth_motion(sk, n=61, seed=6)   # 1 s and 0.5 s at 120 fps
    r = sk.index("Head")
    half = sp.splice(lower, upper, weight=0.5)
    full = sp.splice(lower, upper, weight=1.0)
    a = tf.quat_angle(lower.rotations[:, r], half.rotations[:, r])
    b = tf.quat_angle(lower.rotations[:, r], full.rotations[:, r])
    assert b.min() > 1e-3                                  # the two motions differ on every frame
    np.testing.assert_allclose(a, b / 2, atol=1e-9)
    np.testing.assert_array_equal(sp.splice(lower, upper, weight=0.0).rotations, lower.rotations)
    # hold: frame k reads upper frame k until its last (60), then holds it.
    held = sp.splice(lower, upper, timing="hold")
    np.testing.assert_array_equal(held.rotations[:61, r], upper.rotations[:, r])
    np.testing.assert_array_equal(held.rotations[70:, r], np.broadcast_to(upper.rotations[-1, r], (51, 4)))
    # loop: frame 70 is 70/120 s = 0.5 s + 10/120 s: upper frame 10.
    looped = sp.splice(lower, upper, timing="loop")
    assert tf.quat_angle(looped.rotations[70, r], upper.rotations[10, r]) < 1e-9
    # fit: the 0.5 s upper clip stretched over 1 s: frame k reads upper frame k / 2.
    fitted = sp.splice(lower, upper, timing="fit")
    assert tf.quat_angle(fitted.rotations[-1, r], upper.rotations[-1, r]) < 1e-12
    assert tf.quat_angle(fitted.rotations[60, r], upper.rotations[30, r]) < 1e-9
    # offset 20 frames: frame 30 reads upper frame 10; before frame 20, upper frame 0.
    late = sp.splice(lower, upper, offset=20)
    assert tf.quat_angle(late.rotations[30, r], upper.rotations[10, r]) < 1e-9
    np.testing.assert_array_equal(late.rotations[:21, r], np.broadcast_to(upper.rotations[0, r], (21, 4)))


def test_upper_times_by_hand():
    sk = humanoid()
    lower, upper = smooth_motion(sk, n=121), smooth_motion(sk, n=61)
    k = np.arange(121)
    np.testing.assert_allclose(sp.upper_times(lower, upper, "hold", 0), k / 120, atol=1e-15)
    np.testing.assert_allclose(sp.upper_times(lower, upper, "loop", 20), (k - 20) / 120, atol=1e-15)
    np.testing.assert_allclose(sp.upper_times(lower, upper, "fit", 0), k / 240, atol=1e-15)
    # fit after an offset of 20: the upper 0.5 s spans the last 100 frames.
    np.testing.assert_allclose(sp.upper_times(lower, upper, "fit", 20), np.clip(k - 20, 0, None) / 200, atol=1e-15)


def test_upper_motion_at_another_frame_rate():
    # A 30 fps lower motion reads a 120 fps upper one at k / 30 s: upper frame 4k, exactly.
    sk = humanoid()
    lower, upper = smooth_motion(sk, n=31, fps=30.0, seed=7), smooth_motion(sk, n=121, fps=120.0, seed=8)
    out = sp.splice(lower, upper)
    sub = sk.subtree("Spine1")
    np.testing.assert_array_equal(out.rotations[:, sub], upper.rotations[::4][:, sub])
    assert out.fps == 30.0


def test_splice_does_not_modify_its_inputs():
    sk = humanoid()
    lower, upper = smooth_motion(sk, seed=9), smooth_motion(other_rest(sk, 5), seed=10)
    copies = [np.array(a) for m in (lower, upper) for a in (m.rotations, m.locations, m.scales)]
    for space in ("LOCAL", "WORLD", "HEADING"):
        sp.splice(lower, upper, space=space, weight=0.6)
    now = [a for m in (lower, upper) for a in (m.rotations, m.locations, m.scales)]
    for a, b in zip(copies, now):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("space", ["LOCAL", "WORLD"])
def test_splice_on_constant_channels_equals_dense(space):
    sk = humanoid()
    dense, compact = with_constant_channels(smooth_motion(sk, seed=5))
    sk_u = other_rest(sk, 6)
    up = smooth_motion(sk_u, n=90, seed=7)
    up_dense = Motion(sk_u, up.fps, up.rotations, np.repeat(up.locations[:1], 90, 0), np.ones((90, sk.n_joints, 3)))
    up_compact = Motion(sk_u, up.fps, up.rotations, constant_channel(up.locations[0], 90))
    a = sp.splice(dense, up_dense, space=space, weight=0.7)
    b = sp.splice(compact, up_compact, space=space, weight=0.7)
    assert is_constant(b.scales)
    for name in ("rotations", "locations", "scales"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_splice_errors_name_the_bone():
    sk = humanoid()
    names = [n if n != "LeftHand" else "LHand" for n in sk.names]
    sk_u = Skeleton(names, sk.parents, sk.rest_local2parent)
    m = smooth_motion(sk)
    with pytest.raises(InputError, match="bone 'LeftHand' is missing from the upper"):
        sp.splice(m, smooth_motion(sk_u))
    with pytest.raises(InputError, match="'Tail' is not in the lower"):
        sp.splice(m, m, root="Tail")
    with pytest.raises(InputError, match="between 0 and 1"):
        sp.splice(m, m, weight=2)
    with pytest.raises(InputError, match="splice space must be one of"):
        sp.splice(m, m, space="PARENT")
    with pytest.raises(InputError, match="splice timing must be one of"):
        sp.splice(m, m, timing="bounce")
    with pytest.raises(InputError, match="leaves no time"):
        sp.splice(m, m, timing="fit", offset=120)
