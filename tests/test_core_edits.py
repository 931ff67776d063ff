"""The three edits on core Motions (no bpy): timing, guarantees, errors."""
import math

import numpy as np
import pytest

from addon.core import Motion, Skeleton, edits, fk
from addon.core import transforms as tf
from addon.core.orientation import world_rotations
from addon.core.errors import InputError
from tests.test_core_motion_fk import humanoid

RNG = np.random.default_rng(21)


def smooth_motion(sk, n=121, fps=120.0, seed=0):
    """Smoothly varying rotations (random axes, sinusoidal angles) and a moving root."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fps
    axes = rng.normal(size=(sk.n_joints, 3))
    freq = rng.uniform(0.3, 1.5, sk.n_joints)
    amp = rng.uniform(0.2, 1.2, sk.n_joints)
    angle = amp * np.sin(2 * np.pi * freq * t[:, None] + rng.uniform(0, 6, sk.n_joints))
    aa = np.concatenate([angle[..., None], np.broadcast_to(axes, (n, sk.n_joints, 3))], -1)
    loc = np.zeros((n, sk.n_joints, 3))
    loc[:, 0] = np.stack([np.sin(t), -t, 0.05 * np.cos(5 * t)], -1)
    return Motion(sk, fps, tf.axis_angle_to_quat(aa), loc)


# --------------------------------------------------------------------------- resample

@pytest.mark.parametrize("fps", [30, 24, 30000 / 1001, 240])
def test_resample_counts_timing_and_last_pose(fps):
    src = smooth_motion(humanoid(), n=524)
    out = edits.resample.resample(src, fps=fps)
    assert out.n_frames == round(src.duration * fps) + 1
    assert out.fps == fps
    np.testing.assert_array_equal(out.rotations[0], src.rotations[0])
    np.testing.assert_array_equal(out.rotations[-1], src.rotations[-1])
    np.testing.assert_array_equal(out.locations[-1], src.locations[-1])
    # Every output frame equals the source sampled at the same time.
    t = np.minimum(np.arange(out.n_frames) / fps, src.duration)
    want = src.sample(t)
    assert tf.quat_angle(out.rotations, want.rotations).max() < 1e-9
    np.testing.assert_allclose(out.locations, want.locations, atol=1e-12)


def test_resample_by_duration_and_factor():
    src = smooth_motion(humanoid(), n=121, fps=120)  # 1 s
    slow = edits.resample.resample(src, factor=0.5)
    assert slow.fps == 120 and slow.n_frames == 241
    np.testing.assert_allclose(slow.locations[2], src.locations[1], atol=1e-12)
    two = edits.resample.resample(src, duration=2.0, fps=30)
    assert two.n_frames == 61 and two.duration == pytest.approx(2.0)
    np.testing.assert_allclose(two.locations[30], src.sample(0.5).locations, atol=1e-12)


def test_resample_cubic_and_lowpass_stay_close_on_smooth_motion():
    src = smooth_motion(humanoid(), n=241)
    lin = edits.resample.resample(src, fps=30)
    cub = edits.resample.resample(src, fps=30, method="cubic")
    low = edits.resample.resample(src, fps=30, lowpass=True)
    assert tf.quat_angle(cub.rotations, lin.rotations).max() < math.radians(0.5)
    assert tf.quat_angle(low.rotations, lin.rotations).max() < math.radians(3)
    # Low-pass removes high-frequency jitter that decimation would alias.
    noisy = src.copy()
    noisy.locations[:, 0, 2] += 0.01 * RNG.normal(size=src.n_frames)
    jitter = lambda m: np.abs(np.diff(m.locations[:, 0, 2], 2)).mean()  # noqa: E731
    assert jitter(edits.resample.resample(noisy, fps=30, lowpass=True)) < 0.5 * jitter(edits.resample.resample(noisy, fps=30))  # white noise: about 0.38x for sigma = 2 frames


def test_resample_rejects_bad_targets():
    src = smooth_motion(humanoid(), n=10)
    with pytest.raises(InputError, match="target frame rate must be positive"):
        edits.resample.resample(src, fps=0)
    with pytest.raises(InputError, match="speed factor must be positive"):
        edits.resample.resample(src, factor=-1)
    with pytest.raises(InputError, match="not both"):
        edits.resample.resample(src, duration=1, factor=2)


def test_standard_rates():
    assert edits.resample.standard_rate(29.97) == 30000 / 1001
    assert edits.resample.standard_rate(23.976) == 24000 / 1001
    assert edits.resample.standard_rate(30) == 30 and edits.resample.standard_rate(29.5) == 29.5


# --------------------------------------------------------------------------- freeze

def _untouched(src, out, joints):
    others = [j for j in range(src.skeleton.n_joints) if j not in joints]
    np.testing.assert_array_equal(out.rotations[:, others], src.rotations[:, others])
    np.testing.assert_array_equal(out.locations, src.locations)
    np.testing.assert_array_equal(out.scales, src.scales)


def test_freeze_local_frame_rest_mean_custom():
    sk = humanoid()
    src = smooth_motion(sk)
    arms = [sk.index("LeftArm"), sk.index("RightArm")]
    for value, kw in [("frame", {"frame": 10}), ("rest", {}), ("mean", {}),
                      ("custom", {"rotation": tf.euler_to_quat(np.radians([0, 0, 90]), "XYZ")})]:
        out = edits.freeze.freeze(src, ["LeftArm", "RightArm"], value=value, **kw)
        for j in arms:
            assert tf.quat_angle(out.rotations[:, j], out.rotations[0, j]).max() < 1e-6
        _untouched(src, out, arms)
    out = edits.freeze.freeze(src, ["LeftArm"], value="frame", frame=10)
    np.testing.assert_array_equal(out.rotations[:, arms[0]], np.broadcast_to(src.rotations[10, arms[0]], (121, 4)))
    rest = edits.freeze.freeze(src, ["LeftArm"], value="rest")
    np.testing.assert_array_equal(rest.rotations[:, arms[0]], np.tile([1.0, 0, 0, 0], (121, 1)))


def test_freeze_world_holds_orientation_while_parent_moves():
    sk = humanoid()
    src = smooth_motion(sk)
    j, child = sk.index("LeftArm"), sk.index("LeftHand")
    out = edits.freeze.freeze(src, ["LeftArm", "LeftHand"], value="frame", frame=5, space="WORLD")
    w = world_rotations(out)
    w_src = world_rotations(src)
    for k in (j, child):
        assert tf.quat_angle(w[:, k], w_src[5, k]).max() < 1e-6
    # The parent does move, so the local rotation had to change.
    assert tf.quat_angle(out.rotations[:, j], out.rotations[0, j]).max() > 0.05
    _untouched(src, out, [j, child])
    rest = edits.freeze.freeze(src, ["LeftArm"], value="rest", space="WORLD")
    assert tf.quat_angle(world_rotations(rest)[:, j], np.array([1.0, 0, 0, 0])).max() < 1e-6


def test_freeze_range_with_blends_has_no_pop():
    sk = humanoid()
    src = smooth_motion(sk)
    j = sk.index("Head")
    out = edits.freeze.freeze(src, ["Head"], value="rest", frame_range=(40, 80), blend_in=10, blend_out=10)
    q = out.rotations[:, j]
    np.testing.assert_array_equal(q[40:81], np.tile([1.0, 0, 0, 0], (41, 1)))
    np.testing.assert_array_equal(q[:30], src.rotations[:30, j])
    np.testing.assert_array_equal(q[91:], src.rotations[91:, j])
    step = tf.quat_angle(q[1:], q[:-1])
    assert step.max() < 3 * tf.quat_angle(src.rotations[1:, j], src.rotations[:-1, j]).max() + 0.05
    w = edits.freeze.blend_weights(121, 40, 80, 10, 10)
    assert w[35] == pytest.approx(0.5) and w[85] == pytest.approx(0.5)


def test_freeze_offset_is_target_times_inverse_reference():
    sk = humanoid()
    src = smooth_motion(sk)
    j = sk.index("RightArm")
    target = tf.euler_to_quat(np.radians([0, 45, 0]), "XYZ")
    out = edits.freeze.freeze(src, ["RightArm"], value="custom", rotation=target, frame=20, offset=True)
    offset = tf.quat_multiply(target, tf.quat_inverse(src.rotations[20, j]))
    want = tf.quat_multiply(np.broadcast_to(offset, (121, 4)), src.rotations[:, j])
    assert tf.quat_angle(out.rotations[:, j], want).max() < 1e-6
    assert tf.quat_angle(out.rotations[20, j], target) < 1e-6


def test_freeze_errors():
    src = smooth_motion(humanoid())
    with pytest.raises(KeyError, match="no joint named 'Tail'"):
        edits.freeze.freeze(src, ["Tail"])
    with pytest.raises(InputError, match="outside the motion's frames"):
        edits.freeze.freeze(src, ["Head"], frame_range=(100, 500))
    with pytest.raises(InputError, match="needs a rotation"):
        edits.freeze.freeze(src, ["Head"], value="custom")


# --------------------------------------------------------------------------- splice

def other_rest(sk, seed):
    """The same joint names with different rest orientations (and a different order)."""
    rng = np.random.default_rng(seed)
    rest = sk.rest_global.copy()
    rest[:, :3, :3] = tf.quat_to_matrix(tf.quat_normalize(rng.normal(size=(sk.n_joints, 4))))
    rest[:, :3, 3] *= 1.1
    return Skeleton.from_rest_global(sk.names, [None if p < 0 else sk.names[p] for p in sk.parents], rest)


def parent_relative_world(motion):
    """L_j = W_parent^-1 W_j for every joint (roots: W_j)."""
    w = world_rotations(motion)
    out = w.copy()
    for j, p in enumerate(motion.skeleton.parents):
        if p >= 0:
            out[:, j] = tf.quat_multiply(tf.quat_conjugate(w[:, p]), w[:, j])
    return out


def test_default_splice_root_is_spine1():
    assert edits.splice.default_splice_root(humanoid()) == "Spine1"


def test_splice_between_skeletons_preserves_parent_relative_rotations():
    sk_l = humanoid()
    sk_u = other_rest(sk_l, 4)
    lower = smooth_motion(sk_l, seed=1)
    upper = smooth_motion(sk_u, n=200, seed=2)
    out = edits.splice.splice(lower, upper, weight=1.0, space="LOCAL")
    sub = sk_l.subtree("Spine1")
    up_ids = [sk_u.index(sk_l.names[j]) for j in sub]
    l_out, l_up = parent_relative_world(out), parent_relative_world(upper)
    assert tf.quat_angle(l_out[:, sub], l_up[:121, up_ids]).max() < 1e-6
    outside = [j for j in range(sk_l.n_joints) if j not in sub]
    np.testing.assert_array_equal(out.rotations[:, outside], lower.rotations[:, outside])
    np.testing.assert_array_equal(out.locations[:, outside], lower.locations[:, outside])
    g_out = fk.local2global(sk_l, out.rotations, out.locations, out.scales)
    g_low = fk.local2global(sk_l, lower.rotations, lower.locations, lower.scales)
    np.testing.assert_array_equal(g_out[:, outside], g_low[:, outside])


def test_splice_with_itself_changes_nothing():
    m = smooth_motion(humanoid())
    out = edits.splice.splice(m, m)
    np.testing.assert_array_equal(out.rotations, m.rotations)
    np.testing.assert_array_equal(out.locations, m.locations)


def test_splice_world_and_heading_spaces():
    sk = humanoid()
    lower, upper = smooth_motion(sk, seed=3), smooth_motion(sk, seed=4)
    r = sk.index("Spine1")
    world = edits.splice.splice(lower, upper, space="WORLD")
    assert tf.quat_angle(world_rotations(world)[:, r], world_rotations(upper)[:, r]).max() < 1e-6
    heading = edits.splice.splice(lower, upper, space="HEADING")
    from addon.core.orientation import heading_quat
    w_h, w_u, w_l = world_rotations(heading), world_rotations(upper), world_rotations(lower)
    rel_out = tf.quat_multiply(tf.quat_conjugate(heading_quat(w_l[:, 0])), w_h[:, r])
    rel_up = tf.quat_multiply(tf.quat_conjugate(heading_quat(w_u[:, 0])), w_u[:, r])
    assert tf.quat_angle(rel_out, rel_up).max() < 1e-6


def test_splice_weight_and_timing():
    sk = humanoid()
    lower, upper = smooth_motion(sk, seed=5), smooth_motion(sk, n=61, seed=6)
    r = sk.index("Head")
    half = edits.splice.splice(lower, upper, weight=0.5)
    full = edits.splice.splice(lower, upper, weight=1.0)
    a = tf.quat_angle(lower.rotations[:, r], half.rotations[:, r])
    b = tf.quat_angle(lower.rotations[:, r], full.rotations[:, r])
    np.testing.assert_allclose(a, b / 2, atol=1e-9)
    held = edits.splice.splice(lower, upper, timing="hold")
    np.testing.assert_array_equal(held.rotations[70:, r], np.broadcast_to(upper.rotations[-1, r], (51, 4)))
    looped = edits.splice.splice(lower, upper, timing="loop")
    assert tf.quat_angle(looped.rotations[70, r], upper.rotations[10, r]) < 1e-9
    fitted = edits.splice.splice(lower, upper, timing="fit")
    assert tf.quat_angle(fitted.rotations[-1, r], upper.rotations[-1, r]) < 1e-12
    assert tf.quat_angle(fitted.rotations[60, r], upper.rotations[30, r]) < 1e-9
    late = edits.splice.splice(lower, upper, offset=20)
    assert tf.quat_angle(late.rotations[30, r], upper.rotations[10, r]) < 1e-9


def test_splice_errors_name_the_bone():
    sk = humanoid()
    names = [n if n != "LeftHand" else "LHand" for n in sk.names]
    sk_u = Skeleton(names, sk.parents, sk.rest_local2parent)
    with pytest.raises(InputError, match="bone 'LeftHand' is missing from the upper"):
        edits.splice.splice(smooth_motion(sk), smooth_motion(sk_u))
    with pytest.raises(InputError, match="'Tail' is not in the lower"):
        edits.splice.splice(smooth_motion(sk), smooth_motion(sk), root="Tail")
    with pytest.raises(InputError, match="between 0 and 1"):
        edits.splice.splice(smooth_motion(sk), smooth_motion(sk), weight=2)


# --------------------------------------------------------------------------- constant channels

def _with_constant_channels(m):
    """The same motion with its unanimated channels stored as constant_channel views."""
    from addon.core.motion import constant_channel
    loc = np.array(m.locations)
    loc[:, 1:] = loc[0, 1:]          # only the root moves
    return (Motion(m.skeleton, m.fps, m.rotations, loc, np.ones_like(loc)),
            Motion(m.skeleton, m.fps, m.rotations, loc, constant_channel(np.ones(loc.shape[1:]), len(loc))))


@pytest.mark.parametrize("edit", ["freeze_local", "freeze_world", "splice_local", "splice_world"])
def test_edits_on_constant_channels_equal_dense_ones(edit):
    from addon.core.motion import constant_channel, is_constant
    sk = humanoid()
    dense, compact = _with_constant_channels(smooth_motion(sk, seed=5))
    if edit.startswith("freeze"):
        space = edit.split("_")[1].upper()
        a = edits.freeze.freeze(dense, ["LeftArm", "Head"], value="rest", space=space)
        b = edits.freeze.freeze(compact, ["LeftArm", "Head"], value="rest", space=space)
        assert b.scales is compact.scales          # only rotations change: the rest is shared
    else:
        sk_u = other_rest(sk, 6)
        up = smooth_motion(sk_u, n=90, seed=7)
        up_dense = Motion(sk_u, up.fps, up.rotations, np.repeat(up.locations[:1], 90, 0), np.ones((90, sk.n_joints, 3)))
        up_compact = Motion(sk_u, up.fps, up.rotations, constant_channel(up.locations[0], 90))
        space = edit.split("_")[1].upper()
        a = edits.splice.splice(dense, up_dense, space=space, weight=0.7)
        b = edits.splice.splice(compact, up_compact, space=space, weight=0.7)
        assert is_constant(b.scales)
    for name in ("rotations", "locations", "scales"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
