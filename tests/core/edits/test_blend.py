"""Blend on core Motions: weights, the time warp, timing, mix, add and masks.

Oracles: a generated walk whose every pose is a known function of its phase (legs, knees
and arms swing with the phase, the root walks a straight line at a known speed), so "a
pose of the clip" and "the stride" are known in closed form; hand-computed weights, time
maps and rotations.
"""
import math

import numpy as np
import pytest

from addon.core import Motion, Skeleton
from addon.core import fk, timewarp
from addon.core import transforms as tf
from addon.core.edits import blend as bl
from addon.core.edits.resample import ResampleOptions
from addon.core.edits.resample import resample as resample_core
from addon.core.errors import InputError
from tests.core.skeletons import IDENTITY_Q, qx, qy, qz, rz

FPS = 60.0
WALK_JOINTS = ["Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "RightUpLeg", "RightLeg", "RightFoot",
               "Spine", "Head", "LeftArm", "LeftHand", "RightArm", "RightHand"]
WALK_PARENTS = [None, "Hips", "LeftUpLeg", "LeftLeg", "Hips", "RightUpLeg", "RightLeg",
                "Hips", "Spine", "Spine", "LeftArm", "Spine", "RightArm"]
WALK_HEADS = [(0, 0, 1.0), (0.1, 0, 0.95), (0.1, 0, 0.5), (0.1, 0, 0.05), (-0.1, 0, 0.95), (-0.1, 0, 0.5),
              (-0.1, 0, 0.05), (0, 0, 1.2), (0, 0, 1.6), (0.2, 0, 1.45), (0.2, 0, 1.0), (-0.2, 0, 1.45),
              (-0.2, 0, 1.0)]


def walk_skeleton():
    rest = np.tile(np.eye(4), (len(WALK_JOINTS), 1, 1))
    rest[:, :3, 3] = WALK_HEADS
    return Skeleton.from_rest_global(WALK_JOINTS, WALK_PARENTS, rest)


def walk_pose(phase, arm=0.35):
    """(len(phase), J, 4) local rotations of the walk at ``phase`` (radians, one stride per 2 pi)."""
    phase = np.asarray(phase, float)
    rot = np.tile(IDENTITY_Q, phase.shape + (len(WALK_JOINTS), 1))
    for side, shift in ((1, 0.0), (4, math.pi)):
        p = phase + shift
        rot[..., side, :] = qx(0.45 * np.sin(p))                           # hip swing
        rot[..., side + 1, :] = qx(-0.6 * (0.5 - 0.5 * np.cos(p)))         # knee bend
        rot[..., side + 2, :] = qx(0.2 * np.sin(p + 0.7))                  # ankle
    rot[..., 7, :] = qy(0.08 * np.sin(phase))                              # spine sway
    rot[..., 9, :] = qx(-arm * np.sin(phase))                              # arms against the legs
    rot[..., 11, :] = qx(arm * np.sin(phase))
    rot[..., 10, :] = qx(-0.3 - 0.1 * np.cos(phase))
    return rot


def walk(seconds=4.0, period=1.0, speed=1.2, heading=0.0, start=(0.0, 0.0), arm=0.35, fps=FPS):
    """A walk of ``seconds``: one stride per ``period`` seconds, the root ``speed`` m/s along its heading
    (0: facing -Y), bobbing 2 cm twice a stride."""
    n = int(round(seconds * fps)) + 1
    t = np.arange(n) / fps
    phase = 2 * math.pi * t / period
    rot = walk_pose(phase, arm)
    rot[:, 0] = qz(heading)
    loc = np.zeros((n, len(WALK_JOINTS), 3))
    direction = np.array([math.sin(heading), -math.cos(heading), 0.0])
    loc[:, 0] = np.array([start[0], start[1], 0.0]) + (speed * t)[:, None] * direction
    loc[:, 0, 2] = 0.02 * np.cos(2 * phase)
    return Motion(walk_skeleton(), fps, rot, loc)


def nearest_pose_degrees(motion, joints=range(1, len(WALK_JOINTS)), samples=4000):
    """(F,) for every frame of ``motion``: the largest joint angle (degrees) to the closest pose of the
    walk, searched over ``samples`` phases of one stride."""
    phases = np.linspace(0, 2 * math.pi, samples, endpoint=False)
    clip = walk_pose(phases)[:, list(joints)]                              # (S, K, 4)
    out = np.empty(motion.n_frames)
    for k in range(motion.n_frames):
        dots = np.abs(np.einsum("skc,kc->sk", clip, motion.rotations[k, list(joints)]))
        out[k] = np.degrees(2 * np.arccos(np.clip(dots, -1, 1))).max(axis=1).min()
    return out


def positions(m):
    return fk.joint_positions(fk.local2global(m.skeleton, m.rotations, m.locations, m.scales))


def half(w):
    return bl.Weight.constant(w)


# --------------------------------------------------------------------------- weights and options

def test_weight_curve_is_smoothstep_between_points_and_held_beyond():
    w = bl.Weight(((10.0, 0.0), (20.0, 1.0), (30.0, 0.5)))
    got = w.at(np.array([0.0, 10.0, 12.5, 15.0, 20.0, 25.0, 30.0, 40.0]))
    # smoothstep(0.25) = 0.25^2 (3 - 0.5) = 0.15625; halfway 0.5; 20 -> 30: 1 - 0.5 * 0.5 = 0.75 at 25
    np.testing.assert_allclose(got, [0.0, 0.0, 0.15625, 0.5, 1.0, 0.75, 0.5, 0.5], atol=1e-12)


def test_weight_curve_text_is_checked():
    assert bl.weight_points("1:0, 50:1,100:0.25") == ((1.0, 0.0), (50.0, 1.0), (100.0, 0.25))
    for text, words in (("1:0,50:1.5", "between 0 and 1"), ("10:0,5:1", "must increase"),
                        ("1-0", "F:W"), ("", "at least one"), ("nan:1", "finite")):
        with pytest.raises(InputError, match=words):
            bl.weight_points(text)
    with pytest.raises(InputError, match="outside A's 10 frames"):
        bl.Weight(((0.0, 0.0), (12.0, 1.0))).check(10)


def test_options_need_b_a_base_for_add_and_one_mask():
    with pytest.raises(InputError, match="--with"):
        bl.BlendOptions().validate()
    with pytest.raises(InputError, match="base"):
        bl.BlendOptions(with_action="B", mode="add").validate()
    with pytest.raises(InputError, match="not both"):
        bl.BlendOptions(with_action="B", mask_bones=("Head",), root_bone="Spine").validate()
    with pytest.raises(InputError, match="between 0 and 1"):
        bl.BlendOptions(with_action="B", weight=1.5).validate()
    bl.BlendOptions(with_action="B", mode="add", base_action="N", weight_curve="1:0,9:1").validate()


# --------------------------------------------------------------------------- the time warp

def test_limit_slopes_clips_steps_and_keeps_both_ends():
    x = np.array([0.0, 0.0, 0.0, 6.0, 7.0])          # steps 0, 0, 6, 1: two too flat, one too steep
    y = timewarp.limit_slopes(x)
    d = np.diff(y)
    assert d.min() >= 1 / 3 - 1e-9 and d.max() <= 3 + 1e-9
    assert y[0] == 0.0 and y[-1] == pytest.approx(7.0, abs=1e-9)
    # 0 + s, 0 + s, clip(6 + s) = 3, 1 + s with 3 s + 4 = 7: s = 1 (by hand)
    np.testing.assert_allclose(d, [1.0, 1.0, 3.0, 2.0], atol=1e-9)


def scalar_sequence(values):
    v = np.asarray(values, float)[:, None]
    return v, np.ones_like(v)


def squared(values_a, weights_a, values_b):
    return ((weights_a[:, None, :] * (values_a[:, None, :] - values_b[None, :, :])) ** 2).sum(-1)


def test_warp_path_registers_a_ramp_with_a_ramp_twice_as_slow():
    # a(i) = i, b(j) = j / 2 on 600 and 1199 samples: a(i) meets b(2 i), through every level of the pyramid.
    path = timewarp.warp_path(scalar_sequence(np.arange(600)), scalar_sequence(np.arange(1199) / 2), squared)
    i, j = path
    assert i[0] == 0 and j[0] == 0 and i[-1] == 599 and j[-1] == 1198
    steps = np.stack([np.diff(i), np.diff(j)], 1)
    assert {tuple(s) for s in steps} <= {(1, 1), (1, 2), (2, 1), (1, 3), (3, 1)}
    assert np.abs(j - 2 * i).max() <= 1


def test_warp_path_follows_a_speed_change_within_its_slope_limits():
    # B plays A's ramp at 1/2.5 the speed for its first half and 2.5 times faster after: the map's
    # slope is 2.5 then 0.4, both inside 1/3..3.
    a = np.linspace(0.0, 1.0, 401)
    j_of_i = np.where(np.arange(401) <= 200, 2.5 * np.arange(401), 500 + 0.4 * (np.arange(401) - 200))
    b = np.interp(np.arange(581), j_of_i, a)
    i, j = timewarp.warp_path(scalar_sequence(a), scalar_sequence(b), squared)
    assert np.abs(j - np.interp(i, np.arange(401), j_of_i)).max() <= 3


def test_a_single_pose_b_is_held_on_a_s_timeline():
    a, pose = walk(2.0), walk(0.0, arm=0.8)
    r = bl.blend(a, pose, half(0.5))
    assert r.motion.n_frames == a.n_frames and not r.time_map.warped
    np.testing.assert_array_equal(r.b_frames, 0.0)


def test_unreachable_lengths_are_refused():
    with pytest.raises(InputError, match="1/3..3"):
        timewarp.warp_path(scalar_sequence(np.arange(10)), scalar_sequence(np.arange(40)), squared)
    with pytest.raises(InputError, match="--timewarp none"):
        bl.blend(walk(1.0), walk(4.0), half(0.5))


def resample(m, factor):
    """The core's resample at a speed factor (the edit's own options, validated)."""
    return resample_core(m, ResampleOptions(target="FACTOR", factor=factor).validate())


def test_time_map_of_a_clip_and_its_retimed_copy_is_the_retiming():
    a = walk(6.0)
    b = resample(a, factor=0.8)                         # 0.8 times the speed: B frame = 1.25 A frame
    tmap = bl.time_map(a, b)
    assert tmap.b_of_a[0] == 0.0 and tmap.b_of_a[-1] == b.n_frames - 1
    np.testing.assert_allclose(tmap.b_of_a, 1.25 * np.arange(a.n_frames), atol=1.5)
    low, high = tmap.slope_range()
    assert 1 / 3 <= low and high <= 3


def test_timing_blend_blends_the_pace_by_the_weight():
    # Hand-computed: B frame = 1.4 A frame, w = 0.5: the output advances 1 + 0.5 (1.4 - 1) = 1.2 B... A
    # frames per frame... i.e. A frame = k / 1.2 at output frame k, B frame = 1.4 k / 1.2.
    tmap = bl.TimeMap(1.4 * np.arange(121.0), True)
    t_a, t_b = bl.output_times(tmap, half(0.5), "blend")
    assert len(t_a) == 145                              # floor(1.2 * 120) + 1
    np.testing.assert_allclose(t_a, np.arange(145) / 1.2 * 1.0, atol=1e-9)
    np.testing.assert_allclose(t_b, 1.4 * np.arange(145) / 1.2, atol=1e-9)
    t_a, t_b = bl.output_times(tmap, half(0.5), "a")
    np.testing.assert_array_equal(t_a, np.arange(121.0))


def stride_seconds(m, fps=FPS):
    """Mean time between the left hip's upward zero crossings (its swing angle about X)."""
    q = m.rotations[:, 1]
    angle = 2 * np.arctan2(q[:, 1], q[:, 0])
    up = np.flatnonzero((angle[:-1] < 0) & (angle[1:] >= 0))
    exact = up + (-angle[up]) / (angle[up + 1] - angle[up])
    return float(np.diff(exact).mean() / fps)


def test_a_one_second_and_a_1_4_second_stride_blend_into_a_1_2_second_stride():
    a, b = walk(7.0, period=1.0), walk(9.8, period=1.4, speed=1.2 / 1.4)
    out = bl.blend(a, b, half(0.5)).motion
    assert stride_seconds(a) == pytest.approx(1.0, abs=1e-3)
    assert stride_seconds(b) == pytest.approx(1.4, abs=1e-3)
    assert stride_seconds(out) == pytest.approx(1.2, abs=0.01)
    assert out.duration == pytest.approx(0.5 * (a.duration + b.duration), abs=1.0 / FPS)
    assert stride_seconds(bl.blend(a, b, half(0.5), timing="a").motion) == pytest.approx(1.0, abs=0.01)


# --------------------------------------------------------------------------- the guarantees

def test_weight_zero_is_a_bit_for_bit():
    a, b = walk(3.0), walk(3.6, period=1.2, heading=0.5, start=(2.0, 1.0), arm=0.6)
    for warp in ("auto", "none"):
        out = bl.blend(a, b, half(0.0), warp=warp).motion
        assert out.n_frames == a.n_frames
        for x, y in ((out.rotations, a.rotations), (out.locations, a.locations), (out.scales, a.scales)):
            np.testing.assert_array_equal(x, y)


def test_weight_one_without_warp_is_b_on_the_ground_where_a_starts():
    a = walk(2.0, heading=0.0, start=(0.0, 0.0))
    b = walk(2.0, period=1.3, heading=math.radians(30), start=(3.0, -2.0), arm=0.7)
    out = bl.blend(a, b, half(1.0), warp="none").motion
    for j in range(1, len(WALK_JOINTS)):
        np.testing.assert_allclose(tf.quat_angle(out.rotations[:, j], b.rotations[:, j]), 0.0, atol=1e-6)
    # B's root path turned by -30 degrees about its start and moved onto A's start (heights its own).
    pb = positions(b)[:, 0]
    start_b = pb[0] * [1, 1, 0]
    want = (rz(math.radians(-30)) @ (pb - start_b).T).T + positions(a)[0, 0] * [1, 1, 0]
    np.testing.assert_allclose(positions(out)[:, 0], want, atol=1e-9)


def test_a_clip_blended_with_its_retimed_copy_plays_poses_of_the_clip_only_with_the_warp():
    a = walk(6.0)
    b = resample(a, factor=0.8)
    for w in (0.25, 0.5, 0.8):
        r = bl.blend(a, b, half(w))
        assert nearest_pose_degrees(r.motion).max() <= 1.0
        assert a.duration <= r.motion.duration <= b.duration
    # Frame by frame the clips drift out of phase: the blend of two phases is no pose of the walk.
    assert nearest_pose_degrees(bl.blend(a, b, half(0.5), warp="none").motion).max() > 5.0


def test_no_pop_steps_stay_within_the_inputs_at_matching_times():
    a = walk(5.0)
    b = walk(6.5, period=1.3, speed=1.0, heading=0.4, start=(1.0, 2.0), arm=0.8)
    weight = bl.Weight(((30.0, 0.0), (150.0, 1.0), (240.0, 0.3)))
    r = bl.blend(a, b, weight)
    aligned = r.b                                   # B as blended: moved on the ground onto A
    pa = positions(Motion(a.skeleton, FPS, *vars(a.sample(r.a_frames / FPS)).values()))
    pb = positions(Motion(a.skeleton, FPS, *vars(aligned.sample(r.b_frames / FPS)).values()))
    steps = [np.linalg.norm(np.diff(p, axis=0), axis=-1) for p in (positions(r.motion), pa, pb)]
    assert np.all(steps[0] <= 1.5 * np.maximum(steps[1], steps[2]) + 0.001)


def test_add_of_b_onto_its_own_base_is_a():
    a = walk(3.0)
    b = walk(3.0, period=1.2, arm=0.8)
    out = bl.blend(a, b, half(0.7), bl.Layer("add", base=b)).motion
    np.testing.assert_allclose(tf.quat_angle(out.rotations, a.rotations), 0.0, atol=1e-6)
    np.testing.assert_allclose(out.locations, a.locations, atol=1e-6)


def test_add_of_a_constant_offset_rotates_those_joints_by_it():
    a = walk(3.0)
    neutral = walk(0.5, period=1.7)
    base = neutral.take(np.full(neutral.n_frames, 10))          # one pose held
    offset = qx(math.radians(-25))                              # head down, in the head's own axes
    sad = base.copy()
    sad.rotations[:, 8] = tf.quat_multiply(base.rotations[:, 8], offset)
    out = bl.blend(a, sad, half(1.0), bl.Layer("add", base=base, base_frame=3.0), warp="none").motion
    want = np.einsum("fab,bc->fac", tf.quat_to_matrix(a.rotations[:, 8]), tf.quat_to_matrix(offset))
    np.testing.assert_allclose(tf.quat_to_matrix(out.rotations[:, 8]), want, atol=1e-9)
    others = [j for j in range(len(WALK_JOINTS)) if j != 8]
    np.testing.assert_allclose(tf.quat_angle(out.rotations[:, others], a.rotations[:, others]), 0.0, atol=1e-9)
    # Half the weight: half the angle.
    out = bl.blend(a, sad, half(0.5), bl.Layer("add", base=base), warp="none").motion
    np.testing.assert_allclose(tf.quat_angle(out.rotations[:, 8], a.rotations[:, 8]), math.radians(12.5),
                               atol=1e-9)


def test_joints_outside_the_mask_are_a_bit_for_bit():
    a, b = walk(3.0), walk(3.6, period=1.2, arm=0.9)
    arms = [WALK_JOINTS.index(n) for n in ("LeftArm", "LeftHand")]
    r = bl.blend(a, b, half(0.6), joints=arms)
    assert r.timing == "a" and r.motion.n_frames == a.n_frames
    outside = [j for j in range(len(WALK_JOINTS)) if j not in arms]
    for x, y in ((r.motion.rotations, a.rotations), (r.motion.locations, a.locations)):
        np.testing.assert_array_equal(x[:, outside], y[:, outside])
    assert tf.quat_angle(r.motion.rotations[:, arms], a.rotations[:, arms]).max() > 0.05
    with pytest.raises(InputError, match="no bone"):
        bl.blend(a, b, half(0.6), joints=[])


def test_inputs_are_not_changed():
    a, b = walk(2.0), walk(2.4, period=1.2, heading=0.3)
    copies = [m.copy() for m in (a, b)]
    bl.blend(a, b, half(0.5))
    bl.blend(a, b, half(0.5), bl.Layer("add", base=a))
    for m, c in zip((a, b), copies):
        np.testing.assert_array_equal(m.rotations, c.rotations)
        np.testing.assert_array_equal(m.locations, c.locations)
