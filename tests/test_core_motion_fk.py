"""Skeleton queries, motion sampling by time, and forward kinematics (no bpy)."""
import math

import numpy as np
import pytest

from addon.core import Motion, KeyframedMotion, Skeleton, fk
from addon.core import transforms as tf

RNG = np.random.default_rng(3)


def chain_skeleton():
    """The lecture's 3-joint chain as a skeleton whose rest offsets are d1, d2, d3."""
    rest = np.stack([tf.make_transform(None, d) for d in ([1, -1, 1], [2, 0, 0], [2, -1, 0])])
    return Skeleton(["j1", "j2", "j3"], [-1, 0, 1], rest)


def humanoid():
    names = ["Hips", "LeftUpLeg", "LeftLeg", "RightUpLeg", "RightLeg", "Spine", "Spine1", "Neck", "Head",
             "LeftArm", "LeftHand", "RightArm", "RightHand"]
    parents = [None, "Hips", "LeftUpLeg", "Hips", "RightUpLeg", "Hips", "Spine", "Spine1", "Neck",
               "Spine1", "LeftArm", "Spine1", "RightArm"]
    heads = {"Hips": (0, 0, 1), "LeftUpLeg": (0.1, 0, 0.95), "LeftLeg": (0.1, 0, 0.5),
             "RightUpLeg": (-0.1, 0, 0.95), "RightLeg": (-0.1, 0, 0.5), "Spine": (0, 0, 1.1),
             "Spine1": (0, 0, 1.3), "Neck": (0, 0, 1.5), "Head": (0, 0, 1.6), "LeftArm": (0.2, 0, 1.45),
             "LeftHand": (0.5, 0, 1.45), "RightArm": (-0.2, 0, 1.45), "RightHand": (-0.5, 0, 1.45)}
    # Listed children-first on purpose: from_rest_global must reorder.
    order = list(reversed(names))
    rest = [tf.make_transform(tf.quat_to_matrix(tf.quat_normalize(RNG.normal(size=4))), heads[n]) for n in order]
    return Skeleton.from_rest_global(order, [parents[names.index(n)] for n in order], rest)


def test_skeleton_ids_parent_first_and_queries():
    sk = humanoid()
    assert all(p < j for j, p in enumerate(sk.parents))
    assert sk.names[0] == "Hips" and sk.roots == [0]
    up = [sk.names[j] for j in sk.subtree("Spine1")]
    assert set(up) == {"Spine1", "Neck", "Head", "LeftArm", "LeftHand", "RightArm", "RightHand"}
    assert {sk.names[j] for j in sk.end_effectors} == {"LeftLeg", "RightLeg", "Head", "LeftHand", "RightHand"}
    assert [sk.names[c] for c in sk.children("Hips")] == ["Spine", "RightUpLeg", "LeftUpLeg"] or \
        {sk.names[c] for c in sk.children("Hips")} == {"Spine", "RightUpLeg", "LeftUpLeg"}
    assert [sk.names[a] for a in sk.ancestors("Head")] == ["Neck", "Spine1", "Spine", "Hips"]
    with pytest.raises(KeyError, match="no joint named 'Tail'"):
        sk.index("Tail")


def test_skeleton_rest_round_trip():
    sk = humanoid()
    again = Skeleton.from_rest_global(sk.names, [None if p < 0 else sk.names[p] for p in sk.parents],
                                      sk.rest_global)
    np.testing.assert_allclose(again.rest_local2parent, sk.rest_local2parent, atol=1e-12)


def test_skeleton_rejects_bad_order_and_shapes():
    with pytest.raises(ValueError, match="parent-before-child"):
        Skeleton(["a", "b"], [1, -1], np.tile(np.eye(4), (2, 1, 1)))
    with pytest.raises(ValueError, match=r"\(2, 4, 4\)"):
        Skeleton(["a", "b"], [-1, 0], np.eye(4))


def test_fk_reproduces_the_lecture_chain():
    sk = chain_skeleton()
    rot = tf.matrix_to_quat(np.stack([tf.rotation_about_axis("Z", math.radians(a)) for a in (-45, -30, 0)]))
    g = fk.local2global(sk, rot[None])[0]
    t1 = tf.make_transform(tf.rotation_about_axis("Z", math.radians(-45)), [1, -1, 1])
    t2 = tf.make_transform(tf.rotation_about_axis("Z", math.radians(-30)), [2, 0, 0])
    t3 = tf.make_transform(None, [2, -1, 0])
    np.testing.assert_allclose(g[2], t1 @ t2 @ t3, atol=1e-12)
    np.testing.assert_allclose(fk.joint_positions(g)[2], [1.9659258, -4.6048843, 1.0], atol=1e-6)
    # World origin in joint 3's frame, through the inverse chain, maps back to the origin.
    o3 = fk.point_in_other_frame(g, [0, 0, 0], None, 2)
    np.testing.assert_allclose(tf.transform_points(g[2], o3), [0, 0, 0], atol=1e-12)
    # A point of joint 3's frame seen from joint 1's frame: T2 T3 p.
    np.testing.assert_allclose(fk.point_in_other_frame(g, [1, 0, 0], 2, 0),
                               tf.transform_points(t2 @ t3, [1, 0, 0]), atol=1e-12)


def test_fk_batched_equals_per_frame():
    sk = humanoid()
    f = 7
    rot = RNG.normal(size=(f, sk.n_joints, 4))
    loc = RNG.normal(size=(f, sk.n_joints, 3))
    scale = RNG.uniform(0.5, 1.5, size=(f, sk.n_joints, 3))
    g = fk.local2global(sk, rot, loc, scale)
    for i in range(f):
        np.testing.assert_allclose(fk.local2global(sk, rot[i], loc[i], scale[i]), g[i], atol=1e-12)
    # The textbook recursion, written out per joint.
    basis = fk.basis_matrices(rot, loc, scale)
    for j, p in enumerate(sk.parents):
        parent = np.eye(4) if p < 0 else g[:, p]
        np.testing.assert_allclose(g[:, j], parent @ sk.rest_local2parent[j] @ basis[:, j], atol=1e-12)


def two_second_motion(fps=30.0):
    sk = chain_skeleton()
    n = int(round(2 * fps)) + 1
    angle = np.linspace(0, math.pi / 2, n)
    rot = np.zeros((n, 3, 4))
    rot[:, :, 0] = np.cos(angle / 2)[:, None]
    rot[:, :, 3] = np.sin(angle / 2)[:, None]
    loc = np.zeros((n, 3, 3))
    loc[:, 0, 0] = np.arange(n)
    return Motion(sk, fps, rot, loc)


def test_motion_sampling_lecture_numbers():
    m = two_second_motion()
    assert m.n_frames == 61 and m.duration == pytest.approx(2.0)
    seg, u = m.segment(0.1)
    assert (int(seg), float(u)) == (3, 0.0)
    p = m.sample(0.1)
    np.testing.assert_array_equal(p.locations, m.locations[3])
    # Half-way between frames 3 and 4: lerp locations, slerp rotations.
    p = m.sample(3.5 / 30)
    np.testing.assert_allclose(p.locations[0, 0], 3.5)
    np.testing.assert_allclose(tf.quat_angle(p.rotations[0], m.rotations[3, 0]), (math.pi / 2) / 60 / 2, atol=1e-12)
    # Exact at the last pose and clamped beyond it.
    np.testing.assert_array_equal(m.sample(2.0).rotations, m.rotations[-1])
    np.testing.assert_array_equal(m.sample(5.0).locations, m.locations[-1])
    # Looping wraps the time.
    np.testing.assert_allclose(m.sample(2.0 + 0.5, loop=True).locations, m.locations[15], atol=1e-12)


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


def test_keyframed_motion_non_uniform_times():
    sk = chain_skeleton()
    times = np.array([0.0, 0.1, 0.35, 1.0])
    loc = np.zeros((4, 3, 3))
    loc[:, 0, 1] = [0, 1, 2, 10]
    rot = np.tile([1.0, 0, 0, 0], (4, 3, 1))
    km = KeyframedMotion(sk, times, rot, loc)
    assert km.duration == 1.0
    seg, u = km.segment(np.array([0.0, 0.1, 0.2, 0.35, 0.675, 1.0]))
    assert seg.tolist() == [0, 1, 1, 2, 2, 2]
    np.testing.assert_allclose(u, [0, 0, 0.4, 0, 0.5, 1.0])
    np.testing.assert_allclose(km.sample(0.675).locations[0, 1], 6.0)
    fixed = km.resampled(20)
    assert fixed.n_frames == 21
    np.testing.assert_allclose(fixed.locations[2, 0, 1], 1.0)


def test_motion_rejects_bad_input():
    sk = chain_skeleton()
    with pytest.raises(ValueError, match="fps must be a positive number"):
        Motion(sk, 0, np.tile([1.0, 0, 0, 0], (2, 3, 1)))
    bad = np.tile([1.0, 0, 0, 0], (2, 3, 1))
    bad[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite value at frame 1, joint 'j3'"):
        Motion(sk, 30, bad)
    with pytest.raises(ValueError, match=r"\(frames, 3, 4\)"):
        Motion(sk, 30, np.zeros((2, 2, 4)))
