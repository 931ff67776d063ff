"""addon/core/edits/freeze.py: hold joints at a rotation, or offset them, in LOCAL or WORLD
space, over a frame range with smoothstep blends.

Oracles:
* closed form on the two-joint rig of tests/core/skeletons.py: A (root, rest identity)
  turns about Z by alpha_k; B (head (0, 1, 0), rest Rx(90)) turns about its local Y by
  beta_k. B's rest takes local Y to the skeleton's Z, so B's world rotation is
  W_B = Rz(alpha_k) Rx(90) Ry(beta_k) Rx(90)^-1 = Rz(alpha_k + beta_k), and holding
  W_B = Rz(c) needs B's basis Ry(c - alpha_k) (Rx(90)^-1 Rz(x) Rx(90) = Ry(x)). Every
  expected rotation below is such a formula, written down per case.
* LOCAL values by hand: the pose at a frame (bit for bit), rest = identity, a typed
  quaternion, the mean of angles symmetric about their middle.
* blend weights written out as numbers (smoothstep(x) = 3x^2 - 2x^3 at x = 0.1, 0.2, ...);
  with a joint turning at constant speed about Z, holding rest with weight w leaves the
  angle (1 - w) theta.
* properties on the 13-joint humanoid: other joints and channels bit-identical, the held
  world orientation constant (measured with orientation.world_rotations, itself checked
  by hand in test_orientation), inputs not modified.
"""
import numpy as np
import pytest

from addon.core import Motion, fk
from addon.core import transforms as tf
from addon.core.edits import freeze as fz
from addon.core.errors import InputError
from addon.core.orientation import world_rotations
from tests.core.skeletons import (S2, deg, humanoid, qx, qy, qz, rx, smooth_motion, two_joints,
                                  with_constant_channels)


_CORE_ARGUMENTS = ("times", "pose", "reference", "mirror")


def _split(joints, kw):
    """(FreezeOptions validated, the core's keyword arguments) of the old loose arguments: the joints as
    bones (and passed as given: names or ids), one blend for both sides, the reference frame 0 by default."""
    core = {k: kw.pop(k) for k in _CORE_ARGUMENTS if k in kw}
    blend_in, blend_out = kw.pop("blend_in", 0.0), kw.pop("blend_out", 0.0)
    blend = blend_in or blend_out
    kw.setdefault("frame", 0.0)
    bones = tuple(j for j in joints if isinstance(j, str))
    return fz.FreezeOptions(bones=bones, blend=blend, **kw).validate(), dict(core, joints=list(joints))


def freeze(src, joints, **kw):
    options, core = _split(joints, kw)
    return fz.freeze(src, options, **core)


def hold(src, joints, **kw):
    options, core = _split(joints, kw)
    return fz.hold(src, options, **core)

N = 21
ALPHA = np.linspace(0.0, deg(90), N)                    # A about Z, 0 -> 90 deg
BETA = deg(30) * np.sin(np.arange(N) / 3.0)             # B about its local Y


def rig():
    """The two-joint rig: A turning Rz(alpha_k), B (rest Rx(90)) turning Ry(beta_k)."""
    sk = two_joints(rest_b=rx(deg(90)))
    return Motion(sk, 30.0, np.stack([qz(ALPHA), qy(BETA)], 1))


def _untouched(src, out, joints):
    others = [j for j in range(src.skeleton.n_joints) if j not in joints]
    np.testing.assert_array_equal(out.rotations[:, others], src.rotations[:, others])
    np.testing.assert_array_equal(out.locations, src.locations)
    np.testing.assert_array_equal(out.scales, src.scales)


def test_rig_world_rotation_is_the_sum_of_the_angles():
    # Checks the oracle itself: W_B = Rz(alpha + beta).
    w = world_rotations(rig())
    np.testing.assert_allclose(w[:, 0], qz(ALPHA), atol=1e-12)
    np.testing.assert_allclose(w[:, 1], qz(ALPHA + BETA), atol=1e-12)


# --------------------------------------------------------------------------- LOCAL

def test_freeze_local_values_by_hand():
    src = rig()
    before = src.rotations.copy()
    out = freeze(src, ["B"], value="frame", frame=10)
    np.testing.assert_array_equal(out.rotations[:, 1], np.broadcast_to(src.rotations[10, 1], (N, 4)))
    _untouched(src, out, [1])
    out = freeze(src, ["B"], value="rest")
    np.testing.assert_array_equal(out.rotations[:, 1], np.tile([1.0, 0, 0, 0], (N, 1)))
    out = freeze(src, ["A"], value="custom", rotation_wxyz=(2.0, 0, 0, 2.0))      # normalised: Rz(90)
    np.testing.assert_allclose(out.rotations[:, 0], np.tile([S2, 0, 0, S2], (N, 1)), atol=1e-15)
    # alpha is linear in k, so symmetric about its middle: the mean over frames 0..20 is
    # Rz(alpha_10) = Rz(45), over 4..8 it is Rz(alpha_6).
    out = freeze(src, ["A"], value="mean")
    np.testing.assert_allclose(out.rotations[:, 0], np.tile(qz(deg(45)), (N, 1)), atol=1e-12)
    out = freeze(src, ["A"], value="mean", frame_range=(4, 8))
    np.testing.assert_allclose(out.rotations[4:9, 0], np.tile(qz(ALPHA[6]), (5, 1)), atol=1e-12)
    np.testing.assert_array_equal(out.rotations[:4, 0], src.rotations[:4, 0])
    np.testing.assert_array_equal(out.rotations[9:, 0], src.rotations[9:, 0])
    np.testing.assert_array_equal(src.rotations, before)                       # input not modified


def test_freeze_local_on_the_humanoid_holds_and_touches_nothing_else():
    sk = humanoid()
    src = smooth_motion(sk)
    arms = [sk.index("LeftArm"), sk.index("RightArm")]
    custom = tf.euler_to_quat(np.radians([0, 0, 90]), "XYZ")
    for value, kw, want in [("frame", {"frame": 10}, lambda j: src.rotations[10, j]),
                            ("rest", {}, lambda j: [1.0, 0, 0, 0]),
                            ("mean", {}, None),
                            ("custom", {"rotation_wxyz": custom}, lambda j: [S2, 0, 0, S2])]:
        out = freeze(src, ["LeftArm", "RightArm"], value=value, **kw)
        for j in arms:
            assert tf.quat_angle(out.rotations[:, j], out.rotations[0, j]).max() < 1e-12, value
            if want is not None:
                assert tf.quat_angle(out.rotations[0, j], np.asarray(want(j), float)) < 1e-12, value
        _untouched(src, out, arms)


def test_freeze_local_offset_by_hand():
    src = rig()
    # Commuting case: A is Rz(alpha_k); target Rz(45) at reference frame 12 shifts every
    # frame by 45 deg - alpha_12.
    out = freeze(src, ["A"], value="custom", rotation_wxyz=qz(deg(45)), frame=12, offset=True)
    np.testing.assert_allclose(out.rotations[:, 0], qz(ALPHA + deg(45) - ALPHA[12]), atol=1e-12)
    np.testing.assert_allclose(out.rotations[12, 0], qz(deg(45)), atol=1e-15)
    # The offset is applied on the parent's side: B is Ry(beta_k) with beta_0 = 0, so target Rz(90)
    # at frame 0 gives Rz(90) Ry(beta_k) = (c S2, -s S2, s S2, c S2) with c, s = cos, sin(beta_k / 2).
    out = freeze(src, ["B"], value="custom", rotation_wxyz=qz(deg(90)), frame=0, offset=True)
    c, s = np.cos(BETA / 2), np.sin(BETA / 2)
    np.testing.assert_allclose(out.rotations[:, 1], S2 * np.stack([c, -s, s, c], -1), atol=1e-12)
    _untouched(src, out, [1])
    # Rest as the target: identity at the reference, the rest of the motion shifted with it.
    out = freeze(src, ["A"], value="rest", frame=20, offset=True)
    np.testing.assert_allclose(out.rotations[:, 0], qz(ALPHA - deg(90)), atol=1e-12)


def test_freeze_range_with_blends_by_hand():
    # A turns 0.02 rad per frame about Z (below pi throughout); hold rest on frames 40..80,
    # blending in over 10 frames before and out over 10 after.
    sk = two_joints()
    theta = 0.02 * np.arange(121)
    src = Motion(sk, 30.0, np.stack([qz(theta), qx(theta)], 1))
    w = fz.blend_weights(121, 40, 80, 10, 10)
    want_w = {29: 0, 30: 0, 31: 0.028, 32: 0.104, 35: 0.5, 38: 0.896, 39: 0.972, 40: 1, 60: 1, 80: 1,
              81: 0.972, 82: 0.896, 85: 0.5, 89: 0.028, 90: 0, 91: 0}
    np.testing.assert_allclose(w[list(want_w)], list(want_w.values()), atol=1e-15)
    out = freeze(src, ["A"], value="rest", frame_range=(40, 80), blend_in=10, blend_out=10)
    q = out.rotations[:, 0]
    np.testing.assert_array_equal(q[40:81], np.tile([1.0, 0, 0, 0], (41, 1)))     # exact inside the range
    np.testing.assert_array_equal(q[:31], src.rotations[:31, 0])                   # untouched outside the ramps
    np.testing.assert_array_equal(q[90:], src.rotations[90:, 0])
    frames = np.array(list(want_w))
    np.testing.assert_allclose(q[frames], qz((1 - np.array(list(want_w.values()))) * theta[frames]), atol=1e-12)
    _untouched(src, out, [0])


def test_blend_weights_edges():
    np.testing.assert_array_equal(fz.blend_weights(5, 0, 4, 0, 0), np.ones(5))
    np.testing.assert_array_equal(fz.blend_weights(6, 2, 3, 0, 0), [0, 0, 1, 1, 0, 0])
    # A ramp longer than the frames before the range is cut off by the motion's start:
    # x = 0.5 and 0.75 at frames 0 and 1, smoothstep 0.5 and 0.84375.
    np.testing.assert_allclose(fz.blend_weights(4, 2, 3, 4, 0), [0.5, 0.84375, 1, 1], atol=1e-15)
    with pytest.raises(InputError, match="blend frames must be zero or more"):
        fz.blend_weights(5, 1, 2, -1, 0)


# --------------------------------------------------------------------------- WORLD

def test_freeze_world_by_hand():
    src = rig()
    c = ALPHA[5] + BETA[5]
    # Hold B's world rotation of frame 5, Rz(c): B's basis must be Ry(c - alpha_k).
    out = freeze(src, ["B"], value="frame", frame=5, space="WORLD")
    np.testing.assert_allclose(out.rotations[:, 1], qy(c - ALPHA), atol=1e-12)
    np.testing.assert_array_equal(out.rotations[:, 0], src.rotations[:, 0])
    # Rest: W = identity, basis Ry(-alpha_k).
    out = freeze(src, ["B"], value="rest", space="WORLD")
    np.testing.assert_allclose(out.rotations[:, 1], qy(-ALPHA), atol=1e-12)
    # Custom Rz(45): basis Ry(45 deg - alpha_k).
    out = freeze(src, ["B"], value="custom", rotation_wxyz=qz(deg(45)), space="WORLD")
    np.testing.assert_allclose(out.rotations[:, 1], qy(deg(45) - ALPHA), atol=1e-12)
    # Custom Rx(90), which does not commute with the parent's turn: basis
    # Rx(90)^-1 Rz(-alpha) Rx(90) Rx(90) = Ry(-alpha) Rx(90) = S2 (c, c, -s, s), c, s of alpha / 2.
    out = freeze(src, ["B"], value="custom", rotation_wxyz=qx(deg(90)), space="WORLD")
    ca, sa = np.cos(ALPHA / 2), np.sin(ALPHA / 2)
    np.testing.assert_allclose(out.rotations[:, 1], S2 * np.stack([ca, ca, -sa, sa], -1), atol=1e-12)


def test_freeze_world_offset_by_hand():
    # Offset to rest at reference frame 8: W_B becomes Rz(alpha_k + beta_k - alpha_8 - beta_8),
    # so B's basis is Ry(beta_k - alpha_8 - beta_8).
    src = rig()
    out = freeze(src, ["B"], value="rest", frame=8, space="WORLD", offset=True)
    np.testing.assert_allclose(out.rotations[:, 1], qy(BETA - ALPHA[8] - BETA[8]), atol=1e-12)


def test_freeze_world_parent_and_child_solves_parent_first():
    # Both at rest in WORLD: A (a root, rest identity) gets identity, and then B, under an
    # unposed A, needs identity too (solving B against A's original motion would give Ry(-alpha)).
    src = rig()
    out = freeze(src, ["B", "A"], value="rest", space="WORLD")
    np.testing.assert_allclose(out.rotations, np.tile([1.0, 0, 0, 0], (N, 2, 1)), atol=1e-12)


def test_freeze_world_holds_orientation_while_parent_moves():
    sk = humanoid()
    src = smooth_motion(sk)
    j, child = sk.index("LeftArm"), sk.index("LeftHand")
    out = freeze(src, ["LeftArm", "LeftHand"], value="frame", frame=5, space="WORLD")
    w, w_src = world_rotations(out), world_rotations(src)
    for k in (j, child):
        assert tf.quat_angle(w[:, k], w_src[5, k]).max() < 1e-9
    # The parent does move, so the local rotation had to change.
    assert tf.quat_angle(w_src[:, j], w_src[0, j]).max() > 0.05
    assert tf.quat_angle(out.rotations[:, j], out.rotations[0, j]).max() > 0.05
    _untouched(src, out, [j, child])
    rest = freeze(src, ["LeftArm"], value="rest", space="WORLD")
    assert tf.quat_angle(world_rotations(rest)[:, j], np.array([1.0, 0, 0, 0])).max() < 1e-9
    # Its descendants keep their local rotations (and so turn with it).
    np.testing.assert_array_equal(rest.rotations[:, child], src.rotations[:, child])


def test_freeze_world_range_and_blend_keep_the_outside():
    sk = humanoid()
    src = smooth_motion(sk)
    j = sk.index("Head")
    out = freeze(src, ["Head"], value="mean", space="WORLD", frame_range=(40, 80), blend_in=5, blend_out=5)
    w = world_rotations(out)[:, j]
    assert tf.quat_angle(w[40:81], w[40]).max() < 1e-9
    np.testing.assert_array_equal(out.rotations[:36, j], src.rotations[:36, j])
    np.testing.assert_array_equal(out.rotations[85:, j], src.rotations[85:, j])


# --------------------------------------------------------------------------- storage and errors

@pytest.mark.parametrize("space", ["LOCAL", "WORLD"])
def test_freeze_on_constant_channels_equals_dense(space):
    dense, compact = with_constant_channels(smooth_motion(humanoid(), seed=5))
    a = freeze(dense, ["LeftArm", "Head"], value="rest", space=space)
    b = freeze(compact, ["LeftArm", "Head"], value="rest", space=space)
    assert b.scales is compact.scales          # only rotations change: the rest is shared
    for name in ("rotations", "locations", "scales"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_freeze_errors():
    src = smooth_motion(humanoid())
    with pytest.raises(KeyError, match="no joint named 'Tail'"):
        freeze(src, ["Tail"])
    with pytest.raises(InputError, match="at least one joint"):
        freeze(src, [])
    with pytest.raises(InputError, match="outside the motion's frames"):
        freeze(src, ["Head"], frame_range=(100, 500))
    with pytest.raises(InputError, match="Range 50..40: the end is before the start"):     # by validate
        freeze(src, ["Head"], frame_range=(50, 40))
    with pytest.raises(InputError, match="reference frame 121 is outside"):
        freeze(src, ["Head"], frame=121)
    with pytest.raises(InputError, match="needs a rotation"):
        freeze(src, ["Head"], value="custom")
    with pytest.raises(InputError, match="Hold must be one of frame, rest"):
        freeze(src, ["Head"], value="median")
    with pytest.raises(InputError, match="Space must be one of LOCAL, WORLD"):
        freeze(src, ["Head"], space="PARENT")
    with pytest.raises(InputError, match="an offset needs a target"):
        freeze(src, ["Head"], value="frame", offset=True)
    with pytest.raises(InputError, match="Blend must be at least 0"):
        freeze(src, ["Head"], blend_in=-2)


# --------------------------------------------------------------------------- times between frames (issue 9)

def test_covered_range_holds_the_frames_inside_it():
    t = np.arange(21.0)
    assert fz.covered_range(t, (3.5, 8.5)) == (4.0, 8.0)
    assert fz.covered_range(t, (3.0, 8.0)) == (3.0, 8.0)
    assert fz.covered_range(t, None) == (0.0, 20.0)
    assert fz.covered_range(1 + 0.5 * np.arange(9), (3.2, 3.8)) == (3.5, 3.5)       # keys on half frames
    with pytest.raises(InputError, match=r"frame range 3.2..3.8 holds no frame \(the frames on either side are 3 "
                                         r"and 4\): a range freezes the frames inside it"):
        fz.covered_range(t, (3.2, 3.8))
    with pytest.raises(InputError, match=r"frame range -1..5 is outside the motion's frames 0..20"):
        fz.covered_range(t, (-1, 5))


def test_weights_between_frames_by_hand():
    # Range 4..8, blend-in 2: x = (t - 2) / 2, smoothstep 3x^2 - 2x^3 at x = 0.25, 0.5, 0.75.
    w = fz.weights_at(np.array([2.0, 2.5, 3.0, 3.5, 4.0, 6.25, 8.0, 8.5]), 4.0, 8.0, 2.0, 0.0)
    np.testing.assert_allclose(w, [0, 0.15625, 0.5, 0.84375, 1, 1, 1, 0], atol=1e-15)
    np.testing.assert_array_equal(fz.blend_weights(6, 2, 3, 0, 0), fz.weights_at(np.arange(6.0), 2, 3, 0, 0))


def _rig_at(times, beta):
    """The rig at any times: A is Rz(alpha(t)) with alpha linear in t (ALPHA's 4.5 degrees per frame)."""
    alpha = deg(90) * np.asarray(times, float) / (N - 1)
    return Motion(two_joints(rest_b=rx(deg(90))), 30.0, np.stack([qz(alpha), qy(beta)], 1)), alpha


def test_hold_applies_between_frames_by_hand():
    # Held from the frames (W_B of frame 5 = Rz(c)), applied at times between them, where A is at
    # alpha(t): B's basis is Ry(c - alpha(t)) there too.
    src = rig()
    c = ALPHA[5] + BETA[5]
    held = hold(src, ["B"], value="frame", frame=5, space="WORLD")
    mid, alpha = _rig_at([2.5, 7.25, 19.9], np.array([0.3, -0.2, 0.1]))
    out = fz.apply_hold(mid, held, np.ones(3))
    np.testing.assert_allclose(out.rotations[:, 1], qy(c - alpha), atol=1e-12)
    np.testing.assert_array_equal(out.rotations[:, 0], mid.rotations[:, 0])


def test_reference_pose_between_frames_by_hand():
    # The pose at t = 2.5 (given as a one-frame motion: what Blender plays there): LOCAL holds B's
    # basis Ry(0.4); WORLD holds W_B = Rz(alpha(2.5) + 0.4), so B's basis is Ry(alpha(2.5) + 0.4 - alpha_k).
    src = rig()
    at, alpha = _rig_at([2.5], np.array([0.4]))
    out = freeze(src, ["B"], value="frame", reference=at)
    np.testing.assert_allclose(out.rotations[:, 1], np.broadcast_to(qy(0.4), (N, 4)), atol=1e-15)
    out = freeze(src, ["B"], value="frame", reference=at, space="WORLD")
    np.testing.assert_allclose(out.rotations[:, 1], qy(alpha[0] + 0.4 - ALPHA), atol=1e-12)


def test_frames_are_times_and_the_reference_is_checked_only_when_used():
    # Samples at Blender frames 50..70: the range and the reference frame are frames, and Rest
    # never looks at the reference frame (an operator leaves it at 1).
    src = rig()
    times = 50.0 + np.arange(N)
    out = freeze(src, ["A"], value="rest", frame=1, frame_range=(55.5, 60.5), times=times)
    np.testing.assert_array_equal(out.rotations[6:11, 0], np.tile([1.0, 0, 0, 0], (5, 1)))      # frames 56..60
    np.testing.assert_array_equal(out.rotations[[5, 11], 0], src.rotations[[5, 11], 0])
    out = freeze(src, ["A"], value="frame", frame=60, times=times)
    np.testing.assert_array_equal(out.rotations[:, 0], np.broadcast_to(src.rotations[10, 0], (N, 4)))
    with pytest.raises(InputError, match="reference frame 1 is outside the motion's frames 50..70"):
        freeze(src, ["A"], value="frame", frame=1, times=times)
    with pytest.raises(InputError, match="reference frame 55.5 is not one of the motion's frames"):
        freeze(src, ["A"], value="frame", frame=55.5, times=times)


def test_world_freeze_under_uniform_scale_by_hand_and_uneven_scale_refused():
    # A uniform scale on A changes no rotation: B's basis is still Ry(c - alpha_k). An uneven one shears B.
    src = rig()
    c = ALPHA[5] + BETA[5]
    scales = np.ones((N, 2, 3))
    scales[:, 0] = np.linspace(0.5, 3.0, N)[:, None]
    uniform = Motion(src.skeleton, 30.0, src.rotations, scales=scales)
    out = freeze(uniform, ["B"], value="frame", frame=5, space="WORLD")
    np.testing.assert_allclose(out.rotations[:, 1], qy(c - ALPHA), atol=1e-12)
    scales[3, 0] = (1.0, 2.0, 1.0)
    uneven = Motion(src.skeleton, 30.0, src.rotations, scales=scales)
    with pytest.raises(InputError, match=r"cannot hold 'B' in WORLD space: its ancestor 'A' is scaled unevenly "
                                         r"\(scale 1, 2, 1 at frame 3\)"):
        freeze(uneven, ["B"], value="frame", frame=5, space="WORLD")
    # ... where the freeze acts only: outside the range and its blends the shear is not held, not refused.
    freeze(uneven, ["B"], value="rest", space="WORLD", frame_range=(10, 20), blend_in=5)
    freeze(uneven, ["B"], value="rest", space="LOCAL")


def test_world_freeze_holds_the_polar_orientation_under_a_rest_off_orthonormal():
    # B's rest (skeleton space) is Rx(90) times a symmetric stretch of 2e-5, as importers leave some:
    # B's orientation, the rotation nearest its pose matrix (numpy's SVD), is held to 1e-12.
    stretch = np.array([[1.0, 2e-5, -1e-5], [2e-5, 1.0 + 3e-5, 1.5e-5], [-1e-5, 1.5e-5, 1.0 - 1e-5]])
    sk = two_joints(rest_b=rx(deg(90)) @ stretch)
    src = Motion(sk, 30.0, np.stack([tf.euler_to_quat(np.stack([ALPHA, BETA, ALPHA / 2], -1), "XYZ"),
                                     qy(BETA)], 1))
    out = freeze(src, ["B"], value="frame", frame=5, space="WORLD")
    g = fk.local2global(sk, out.rotations)[:, 1, :3, :3]
    u, _, vt = np.linalg.svd(g)
    held = u @ vt
    assert np.abs(held - held[5]).max() < 1e-12
