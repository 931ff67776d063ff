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


def _non_default_inheritance(sk):
    modes = ["FULL", "ALIGNED", "NONE", "AVERAGE", "FIX_SHEAR", "NONE_LEGACY"]
    return Skeleton(sk.names, sk.parents, sk.rest_local2parent,
                    inherit_scale=[modes[j % len(modes)] for j in range(sk.n_joints)],
                    inherit_rotation=[j % 4 != 3 for j in range(sk.n_joints)])


@pytest.mark.parametrize("default", [True, False])
def test_fk_kept_joints_and_out_match_the_full_chain(default):
    sk = humanoid() if default else _non_default_inheritance(humanoid())
    f = 1500                       # several blocks of frames (a block is 8192 joint-frames)
    rot = RNG.normal(size=(f, sk.n_joints, 4))
    loc = RNG.normal(size=(f, sk.n_joints, 3))
    scale = RNG.uniform(0.5, 1.5, size=(f, sk.n_joints, 3))
    full = fk.local2global(sk, rot, loc, scale)
    ids = [sk.index("RightHand"), sk.index("Hips"), sk.index("Spine1")]
    kept = fk.local2global(sk, rot, loc, scale, joints=ids)
    assert kept.shape == (f, 3, 4, 4)
    np.testing.assert_allclose(kept, full[:, ids], rtol=0, atol=1e-12)
    buf = np.full((f, sk.n_joints, 4, 4), np.nan)
    assert fk.local2global(sk, rot, loc, scale, out=buf) is buf
    np.testing.assert_array_equal(buf, full)
    with pytest.raises(ValueError, match=r"out must be a C-contiguous float64 array of shape \(1500, 3, 4, 4\)"):
        fk.local2global(sk, rot, loc, scale, joints=ids, out=buf)
    with pytest.raises(ValueError, match="joint ids must be in 0..12"):
        fk.local2global(sk, rot, loc, scale, joints=[13])


def test_constant_channels_cost_nothing_and_sample_like_dense_ones():
    from addon.core.motion import constant_channel, is_constant
    sk = humanoid()
    n = 50
    rot = tf.quat_normalize(RNG.normal(size=(n, sk.n_joints, 4)))
    rest_loc = RNG.normal(size=(sk.n_joints, 3))
    m = Motion(sk, 30.0, rot, constant_channel(rest_loc, n))      # scales default to constant ones
    dense = Motion(sk, 30.0, rot, np.repeat(rest_loc[None], n, 0), np.ones((n, sk.n_joints, 3)))
    assert is_constant(m.locations) and is_constant(m.scales) and not is_constant(m.rotations)
    assert m.locations.strides[0] == 0 and not m.locations.flags.writeable
    t = np.array([0.0, 0.013, 0.5, 1.2, 1.2, 0.7])
    for a, b in zip((m.sample(t).rotations, m.sample(t).locations, m.sample(t).scales),
                    (dense.sample(t).rotations, dense.sample(t).locations, dense.sample(t).scales)):
        np.testing.assert_array_equal(a, b)
    assert is_constant(m.sample(t).locations)
    # Times on stored poses, in order: read-only views; in any other order: copies.
    on_frames = m.sample(np.arange(10, 20) / 30.0)
    assert np.shares_memory(on_frames.rotations, m.rotations) and not on_frames.rotations.flags.writeable
    np.testing.assert_array_equal(on_frames.rotations, rot[10:20])
    shuffled = m.sample(np.array([3, 1, 2]) / 30.0)
    assert not np.shares_memory(shuffled.rotations, m.rotations)
    np.testing.assert_array_equal(shuffled.rotations, rot[[3, 1, 2]])
    c = m.copy()
    assert c.locations.flags.writeable and not is_constant(c.locations)
    c.locations[:, 0] += 1.0
    np.testing.assert_array_equal(m.locations[:, 0], np.broadcast_to(rest_loc[0], (n, 3)))
    bad = constant_channel(np.where(np.arange(sk.n_joints)[:, None] == 2, np.nan, rest_loc), n)
    with pytest.raises(ValueError, match="locations has a non-finite value at frame 0, joint"):
        Motion(sk, 30.0, rot, bad)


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
