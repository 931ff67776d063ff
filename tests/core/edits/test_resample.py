"""addon/core/edits/resample.py: frame-rate changes, retiming by duration or factor, the
cubic method and the low-pass filter.

Oracles:
* closed form: a rig whose every channel is a known function of time (joints turning
  about fixed axes at constant angular speeds, a root moving at constant velocity, a
  scale growing linearly). Slerp and lerp reproduce such channels exactly, so the
  resampled value at any output time is known: frame k of an output at ``fps`` shows
  source time ``k / fps * speed``, and the last output frame shows the source's end.
  Frame counts are worked out by hand (``round(duration * fps) + 1``, README).
* properties that do not reuse the implementation: resampling to the same rate gives
  bit-identical poses; factor 2 then 0.5 gives back every second source pose bit for
  bit; the first and last output poses are the source's; Catmull-Rom reproduces a
  quadratic and passes through the source poses; a symmetric low-pass keeps a linear
  channel and a constant-speed rotation in the interior and damps white noise.
"""
import math

import numpy as np
import pytest

from addon.core import Motion
from addon.core import transforms as tf
from addon.core.edits import resample as rs
from addon.core.errors import InputError
from addon.core.motion import constant_channel
from tests.core.skeletons import humanoid, qx, qz, smooth_motion, two_joints

W_A, W_B = 2.0, -1.5                       # rad/s: A about Z, B about X
VELOCITY = np.array([1.0, -2.0, 0.5])      # m/s of A's location


def resample(src, **kw):
    """The core resample with the options the loose keywords describe (a duration or a factor is the
    target when given, else the frame rate, by default the source's), validated."""
    target = "FACTOR" if "factor" in kw else "DURATION" if "duration" in kw else "FPS"
    if target == "FPS":
        kw.setdefault("fps", src.fps)
    return rs.resample(src, rs.ResampleOptions(target=target, **kw).validate())


def analytic(t):
    """(rotations, locations, scales) at times t (s), (len(t), 2, ...)."""
    t = np.asarray(t, float)
    rot = np.stack([qz(W_A * t), qx(W_B * t)], 1)
    loc = np.zeros((len(t), 2, 3))
    loc[:, 0] = t[:, None] * VELOCITY
    scale = np.ones((len(t), 2, 3))
    scale[:, 1, 0] = 1 + 0.5 * t
    return rot, loc, scale


def analytic_motion(n=121, fps=120.0):
    """1 s at 120 fps by default (angles stay below pi, so quaternions stay in one hemisphere)."""
    return Motion(two_joints(), fps, *analytic(np.arange(n) / fps))


def assert_shows_times(out, t, atol=1e-12):
    rot, loc, scale = analytic(t)
    assert out.n_frames == len(t)
    np.testing.assert_allclose(out.rotations, rot, atol=atol, rtol=0)
    np.testing.assert_allclose(out.locations, loc, atol=atol, rtol=0)
    np.testing.assert_allclose(out.scales, scale, atol=atol, rtol=0)


# --------------------------------------------------------------------------- frame rate

@pytest.mark.parametrize("fps, n", [(30, 31), (24, 25), (240, 241), (50, 51), (7, 8)])
def test_frame_rate_change_keeps_timing(fps, n):
    # 1 s of source: n = fps + 1 output frames, frame k at k / fps seconds.
    out = resample(analytic_motion(), fps=fps)
    assert out.fps == fps and out.start_time == 0.0
    assert_shows_times(out, np.arange(n) / fps)


@pytest.mark.parametrize("fps", [30000 / 1001, 29.6])
def test_frame_rate_whose_grid_overshoots_the_end(fps):
    # 1 s * 29.97 (or 29.6) rounds to 30 intervals, 31 frames; frames 0..29 at k / fps, and
    # frame 30 (whose grid time 30 / fps is past the end) shows the source's last pose.
    out = resample(analytic_motion(), fps=fps)
    assert_shows_times(out, np.r_[np.arange(30) / fps, 1.0])


@pytest.mark.parametrize("fps, n", [(30, 132), (24, 106), (30000 / 1001, 132), (240, 1047), (120, 524)])
def test_frame_counts_first_and_last_pose(fps, n):
    # 524 frames at 120 fps last 523/120 = 4.3583 s: x 30 = 130.75 -> 131 intervals; x 24 = 104.6
    # -> 105; x 29.97 = 130.62 -> 131; x 240 = 1046 (README: "524 frames at 120 fps to 132 at 30").
    src = smooth_motion(humanoid(), n=524)
    before = src.rotations.copy()
    out = resample(src, fps=fps)
    assert out.n_frames == n and out.fps == fps
    assert out.duration == pytest.approx((n - 1) / fps)
    for name in ("rotations", "locations", "scales"):
        np.testing.assert_array_equal(getattr(out, name)[0], getattr(src, name)[0], err_msg=name)
        np.testing.assert_array_equal(getattr(out, name)[-1], getattr(src, name)[-1], err_msg=name)
    np.testing.assert_array_equal(src.rotations, before)               # the source is not modified


def test_same_rate_is_bit_identical():
    src = smooth_motion(humanoid(), n=97, fps=30.0, seed=3)
    for out in (resample(src), resample(src, fps=30.0, lowpass=True)):   # no decimation: no filter
        assert out.n_frames == 97 and out.fps == 30.0
        for name in ("rotations", "locations", "scales"):
            np.testing.assert_array_equal(getattr(out, name), getattr(src, name), err_msg=name)
    # Cubic through the same poses: equal up to the normalisation's rounding.
    out = resample(src, method="cubic")
    assert tf.quat_angle(out.rotations, src.rotations).max() < 1e-12
    np.testing.assert_allclose(out.locations, src.locations, rtol=0, atol=1e-15)


def test_factor_two_then_half_gives_back_the_on_grid_poses():
    src = smooth_motion(humanoid(), n=121, fps=120.0, seed=4)
    fast = resample(src, factor=2.0)          # 61 frames: source frames 0, 2, 4, ...
    assert fast.n_frames == 61
    back = resample(fast, factor=0.5)         # 121 frames: even ones are fast's frames
    assert back.n_frames == 121 and back.fps == 120.0
    for name in ("rotations", "locations", "scales"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(src, name)[::2], err_msg=name)
        np.testing.assert_array_equal(getattr(back, name)[::2], getattr(src, name)[::2], err_msg=name)
    # The odd ones are half-way slerps of their neighbours: close to the source on smooth motion.
    assert tf.quat_angle(back.rotations[1::2], src.rotations[1::2]).max() < math.radians(0.5)


# --------------------------------------------------------------------------- duration and factor

@pytest.mark.parametrize("kw, n, source_time_per_frame", [
    ({"factor": 0.5}, 241, 1 / 240),              # half speed at 120 fps: frame k shows k / 240 s
    ({"factor": 2.0}, 61, 1 / 60),                # double speed
    ({"factor": 3.0}, 41, 1 / 40),
    ({"duration": 2.0}, 241, 1 / 240),            # 1 s stretched to 2 s at 120 fps: k / 120 s shows k / 240 s
    ({"duration": 0.25}, 31, 1 / 30),             # squashed 4x at 120 fps
])
def test_duration_and_factor(kw, n, source_time_per_frame):
    out = resample(analytic_motion(), **kw)
    assert out.fps == kw.get("fps", 120.0)
    assert_shows_times(out, np.arange(n) * source_time_per_frame)
    if "duration" in kw:
        assert out.duration == pytest.approx(kw["duration"])


def test_factor_whose_last_frame_is_snapped_to_the_end():
    # Factor 7 at 120 fps: 120 / 7 = 17.14 -> 17 intervals; frame k shows 7k / 120 s, except the
    # last (7 * 17 / 120 = 0.9917 s), which shows the source's last pose (1 s).
    out = resample(analytic_motion(), factor=7.0)
    assert_shows_times(out, np.r_[7 * np.arange(17) / 120, 1.0])


def test_single_pose_motion_stays_one_pose():
    one = Motion(two_joints(), 24, *analytic([0.3]))
    for kw in ({}, {"fps": 60}, {"factor": 2.0}, {"method": "cubic"}, {"fps": 10, "lowpass": True}):
        out = resample(one, **kw)
        assert out.n_frames == 1
        np.testing.assert_allclose(out.rotations, one.rotations, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(out.locations, one.locations)


# --------------------------------------------------------------------------- cubic and low-pass

def test_cubic_reproduces_a_quadratic_and_passes_through_the_poses():
    # Catmull-Rom has quadratic precision: x(t) = t^2 comes out exact at off-grid times
    # (120 -> 50 fps: every output time but the two ends falls strictly inside a segment).
    t = np.arange(121) / 120
    loc = np.zeros((121, 2, 3))
    loc[:, 0, 0] = t * t
    src = Motion(two_joints(), 120, analytic(t)[0], loc)
    cub = resample(src, fps=50, method="cubic")
    t_out = np.arange(51) / 50
    np.testing.assert_allclose(cub.locations[:, 0, 0], t_out * t_out, rtol=0, atol=1e-14)
    lin = resample(src, fps=50)
    assert np.abs(lin.locations[:, 0, 0] - t_out * t_out).max() > 1e-6   # slerp/lerp cannot: the test discriminates
    # Constant-speed rotations: close to exact (normalised Catmull-Rom on quaternion components).
    rot = analytic(t_out)[0]
    assert tf.quat_angle(cub.rotations, rot).max() < 1e-7
    # On the source grid (120 -> 30 fps) it passes through the source poses.
    on_grid = resample(src, fps=30, method="cubic")
    assert tf.quat_angle(on_grid.rotations, src.rotations[::4]).max() < 1e-12
    np.testing.assert_allclose(on_grid.locations, src.locations[::4], rtol=0, atol=1e-15)


def test_cubic_and_lowpass_stay_close_on_smooth_motion():
    src = smooth_motion(humanoid(), n=241)
    lin = resample(src, fps=50)                        # off the source grid
    cub = resample(src, fps=50, method="cubic")
    between = tf.quat_angle(cub.rotations, lin.rotations)
    assert between.max() < math.radians(0.1)
    assert between.max() > math.radians(1e-4)             # it is another interpolant, not slerp
    low = resample(src, fps=30, lowpass=True)
    assert tf.quat_angle(low.rotations, resample(src, fps=30).rotations).max() < math.radians(3)


def test_lowpass_keeps_linear_channels_and_constant_speed_rotation_inside():
    # 120 -> 30 fps filters with sigma = 2 source frames over +-6 frames; output frame k reads
    # source frame 4k, so frames 2..28 see no padding. A symmetric normalised kernel keeps a
    # linear channel, and scales (cos, sin) of a constant-speed rotation by one factor (removed
    # by normalising): both are exact there.
    out = resample(analytic_motion(), fps=30, lowpass=True)
    rot, loc, scale = analytic(np.arange(31) / 30)
    inside = slice(2, 29)
    np.testing.assert_allclose(out.locations[inside], loc[inside], rtol=0, atol=1e-12)
    np.testing.assert_allclose(out.scales[inside], scale[inside], rtol=0, atol=1e-12)
    np.testing.assert_allclose(out.rotations[inside], rot[inside], rtol=0, atol=1e-12)
    assert tf.quat_angle(out.rotations[0], rot[0]).max() > 1e-3      # the ends are filtered with padding


def test_lowpass_damps_noise_that_decimation_would_alias():
    src = smooth_motion(humanoid(), n=241)
    noisy = src.copy()
    noisy.locations[:, 0, 2] += 0.01 * np.random.default_rng(60).normal(size=src.n_frames)

    def jitter(m):
        return np.abs(np.diff(m.locations[:, 0, 2], 2)).mean()

    # White noise through a Gaussian of sigma = 2 frames: about 0.38x.
    assert jitter(resample(noisy, fps=30, lowpass=True)) < 0.5 * jitter(resample(noisy, fps=30))


def test_constant_channels_resample_like_dense_ones():
    src = analytic_motion()
    compact = Motion(src.skeleton, src.fps, src.rotations, constant_channel(src.locations[0], src.n_frames))
    dense = Motion(src.skeleton, src.fps, src.rotations, np.repeat(src.locations[:1], src.n_frames, 0),
                   np.ones_like(src.scales))
    for kw in ({"fps": 50}, {"fps": 50, "method": "cubic"}, {"fps": 30, "lowpass": True}):
        a, b = resample(dense, **kw), resample(compact, **kw)
        for name in ("rotations", "locations", "scales"):
            np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=1e-15, err_msg=name)


# --------------------------------------------------------------------------- errors and helpers

def test_resample_rejects_bad_targets():
    src = smooth_motion(humanoid(), n=10)
    # The options (validated once) refuse bad targets; they hold one target, never two.
    with pytest.raises(InputError, match="FPS must be between 1e-06 and 32767, got 0"):
        resample(src, fps=0)
    with pytest.raises(InputError, match="Speed must be positive, got -1"):
        resample(src, factor=-1)
    with pytest.raises(InputError, match="Duration must be positive, got 0"):
        resample(src, duration=0)
    with pytest.raises(InputError, match="not both"):
        rs.plan(1.0, 30.0, duration=1, factor=2)
    with pytest.raises(InputError, match="Method must be one of slerp, cubic, got 'linear'"):
        resample(src, method="linear")
    with pytest.raises(InputError, match="single-pose motion has no duration"):
        resample(Motion(src.skeleton, 30, src.rotations[:1]), duration=2.0)


def test_standard_rates():
    assert rs.standard_rate(29.97) == 30000 / 1001
    assert rs.standard_rate(23.976) == 24000 / 1001
    assert rs.standard_rate(59.94) == 60000 / 1001
    assert rs.standard_rate(30000 / 1001) == 30000 / 1001
    assert rs.standard_rate(30) == 30 and rs.standard_rate(29.5) == 29.5 and rs.standard_rate(25) == 25


def test_retime_frame_by_hand():
    # Source frame 10 of an action starting at frame 1, 120 -> 30 fps: (10 - 1) / 120 s = 0.075 s,
    # which is output frame 1 + 0.075 * 30 = 3.25; at double speed 1 + 1.125.
    assert rs.retime_frame(10, 1, 120, 30, 1.0) == pytest.approx(3.25)
    assert rs.retime_frame(10, 1, 120, 30, 2.0) == pytest.approx(2.125)
    np.testing.assert_allclose(rs.retime_frame(np.array([1, 121]), 1, 120, 24, 0.5), [1, 49])
