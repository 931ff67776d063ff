"""addon/core/motion.py: fixed-rate motions, sampling by time, constant channels.

Oracles: the lecture's sampling example (30 fps, 2 s: t = 0.1 s is segment 3 with
u = 0), a motion whose values are known functions of time (root x = frame number,
every joint turning about Z at a constant rate, so any sample is known in closed
form), and equivalence of constant_channel storage with the same values stored densely.
"""
import math

import numpy as np
import pytest

from addon.core import Motion
from addon.core.motion import constant_channel, is_constant
from tests.core.skeletons import chain_skeleton, humanoid, qz, random_quats


def two_second_motion(fps=30.0):
    """The lecture's 30 fps, 2 s motion on the 3-joint chain: every joint turns about Z from
    0 to 90 deg (angle(t) = (pi/2) t / 2 s), the root's x location is the frame number."""
    sk = chain_skeleton()
    n = int(round(2 * fps)) + 1
    angle = np.linspace(0, math.pi / 2, n)
    rot = np.repeat(qz(angle)[:, None], 3, axis=1)
    loc = np.zeros((n, 3, 3))
    loc[:, 0, 0] = np.arange(n)
    return Motion(sk, fps, rot, loc)


def test_motion_sampling_lecture_numbers():
    m = two_second_motion()
    assert m.n_frames == len(m) == 61 and m.duration == pytest.approx(2.0) and m.dt == pytest.approx(1 / 30)
    # Lecture: t = 0.1 s -> segment floor(0.1 / (1/30)) = 3, u = 0: exactly pose 3.
    seg, u = m.segment(0.1)
    assert (int(seg), float(u)) == (3, 0.0)
    p = m.sample(0.1)
    np.testing.assert_array_equal(p.locations, m.locations[3])
    np.testing.assert_array_equal(p.rotations, m.rotations[3])
    # Half-way between frames 3 and 4: x = 3.5; the angle is (pi/2) (3.5 / 60) about Z.
    p = m.sample(3.5 / 30)
    assert p.locations[0, 0] == pytest.approx(3.5, abs=1e-12)
    np.testing.assert_allclose(p.rotations, np.repeat(qz(math.pi / 2 * 3.5 / 60)[None], 3, 0), atol=1e-12)
    # Any time, in closed form: x = 30 t, angle = (pi/4) t.
    t = np.array([0.0, 0.01, 0.77, 1.234, 1.999])
    p = m.sample(t)
    assert p.rotations.shape == (5, 3, 4) and p.locations.shape == (5, 3, 3)
    np.testing.assert_allclose(p.locations[:, 0, 0], 30 * t, atol=1e-9)
    np.testing.assert_allclose(p.rotations[:, 1], qz(math.pi / 4 * t), atol=1e-12)
    # Exact at the last pose and clamped beyond both ends.
    np.testing.assert_array_equal(m.sample(2.0).rotations, m.rotations[-1])
    np.testing.assert_array_equal(m.sample(5.0).locations, m.locations[-1])
    np.testing.assert_array_equal(m.sample(-1.0).locations, m.locations[0])
    assert [int(x) for x in m.segment(2.0)] == [59, 1]
    # Looping wraps the time: 2.5 s is 0.5 s, frame 15.
    np.testing.assert_allclose(m.sample(2.0 + 0.5, loop=True).locations, m.locations[15], atol=1e-12)
    # A batch of times of any shape.
    assert m.sample(np.zeros((2, 4))).rotations.shape == (2, 4, 3, 4)


def test_start_time_shifts_every_frame():
    m = two_second_motion()
    m2 = Motion(m.skeleton, m.fps, m.rotations, m.locations, start_time=10.0)
    np.testing.assert_allclose(m2.times, 10.0 + np.arange(61) / 30, atol=1e-12)
    np.testing.assert_array_equal(m2.sample(10.1).locations, m.locations[3])
    np.testing.assert_array_equal(m2.sample(0.0).locations, m.locations[0])     # before the start: clamped


@pytest.mark.parametrize("fps", [24, 25, 30, 60, 120, 30000 / 1001])
def test_segment_lookup_exact_at_every_frame_time(fps):
    n = 100_000
    m = Motion(chain_skeleton(), fps, np.tile([1.0, 0, 0, 0], (n + 1, 3, 1)))
    k = np.arange(n)
    seg, u = m.segment(k / fps)
    np.testing.assert_array_equal(seg, k)
    np.testing.assert_array_equal(u, 0.0)
    # Also from a start time that is not zero, and at the very end.
    m.start_time = 12.5
    seg, u = m.segment(12.5 + k / fps)
    np.testing.assert_array_equal(seg, k)
    np.testing.assert_array_equal(u, 0.0)
    seg, u = m.segment(12.5 + n / fps)
    assert (int(seg), float(u)) == (n - 1, 1.0)


def test_single_pose_motion():
    sk = chain_skeleton()
    q = random_quats((1, 3), seed=30)
    m = Motion(sk, 24, q)
    assert m.n_frames == 1 and m.duration == 0.0
    np.testing.assert_array_equal(m.sample(np.array([-1.0, 0.0, 3.0])).rotations, np.repeat(q, 3, 0))


def test_constant_channels_cost_nothing_and_sample_like_dense_ones():
    sk = humanoid()
    n = 50
    rng = np.random.default_rng(31)
    rot = random_quats((n, sk.n_joints), seed=32)
    rest_loc = rng.normal(size=(sk.n_joints, 3))
    m = Motion(sk, 30.0, rot, constant_channel(rest_loc, n))      # scales default to constant ones
    dense = Motion(sk, 30.0, rot, np.repeat(rest_loc[None], n, 0), np.ones((n, sk.n_joints, 3)))
    assert is_constant(m.locations) and is_constant(m.scales) and not is_constant(m.rotations)
    assert m.locations.strides[0] == 0 and not m.locations.flags.writeable
    np.testing.assert_array_equal(m.scales, 1.0)
    t = np.array([0.0, 0.013, 0.5, 1.2, 1.2, 0.7])
    got, want = m.sample(t), dense.sample(t)
    for name in ("rotations", "locations", "scales"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    assert is_constant(got.locations)
    # Times on stored poses, in order: read-only views; in any other order: copies.
    on_frames = m.sample(np.arange(10, 20) / 30.0)
    assert np.shares_memory(on_frames.rotations, m.rotations) and not on_frames.rotations.flags.writeable
    np.testing.assert_array_equal(on_frames.rotations, rot[10:20])
    shuffled = m.sample(np.array([3, 1, 2]) / 30.0)
    assert not np.shares_memory(shuffled.rotations, m.rotations)
    np.testing.assert_array_equal(shuffled.rotations, rot[[3, 1, 2]])
    # copy() is deep and writable, constant channels too; the original is untouched.
    c = m.copy()
    assert c.locations.flags.writeable and not is_constant(c.locations)
    c.locations[:, 0] += 1.0
    c.rotations[0] = 0.0
    np.testing.assert_array_equal(m.locations[:, 0], np.broadcast_to(rest_loc[0], (n, 3)))
    np.testing.assert_array_equal(m.rotations, rot)
    bad = constant_channel(np.where(np.arange(sk.n_joints)[:, None] == 2, np.nan, rest_loc), n)
    with pytest.raises(ValueError, match="locations has a non-finite value at frame 0, joint 'Spine1'"):
        Motion(sk, 30.0, rot, bad)


def test_with_rotations_shares_the_other_channels():
    m = two_second_motion()
    new = np.repeat(qz(np.linspace(0, 1, 61))[:, None], 3, 1)
    m2 = m.with_rotations(new)
    assert m2.locations is m.locations and m2.scales is m.scales
    assert (m2.fps, m2.start_time, m2.skeleton) == (m.fps, m.start_time, m.skeleton)
    np.testing.assert_array_equal(m2.rotations, new)


def test_motion_rejects_bad_input():
    sk = chain_skeleton()
    ident = np.tile([1.0, 0, 0, 0], (2, 3, 1))
    for fps in (0, -30, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="fps must be a positive number"):
            Motion(sk, fps, ident)
    bad = ident.copy()
    bad[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite value at frame 1, joint 'j3'"):
        Motion(sk, 30, bad)
    with pytest.raises(ValueError, match=r"\(frames, 3, 4\)"):
        Motion(sk, 30, np.zeros((2, 2, 4)))
    with pytest.raises(ValueError, match="at least one pose"):
        Motion(sk, 30, np.zeros((0, 3, 4)))
    with pytest.raises(ValueError, match=r"locations must have shape \(2, 3, 3\)"):
        Motion(sk, 30, ident, np.zeros((3, 3, 3)))
