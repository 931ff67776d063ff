"""Transforms: the lecture's worked examples, round trips, batching, Blender's Euler rules."""
import math

import numpy as np
import pytest

from addon.core import transforms as tf

RNG = np.random.default_rng(7)


def random_quats(shape):
    q = RNG.normal(size=tuple(shape) + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def rz(deg):
    return tf.rotation_about_axis("Z", math.radians(deg))


def test_frame_example_origin_and_point():
    t = tf.make_transform(rz(45), [5, 2, 0])
    np.testing.assert_allclose(tf.transform_points(t, [0, 0, 0]), [5, 2, 0], atol=1e-12)
    h = math.sqrt(2) / 2
    np.testing.assert_allclose(tf.transform_points(t, [1, 0, 0]), [5 + h, 2 + h, 0], atol=1e-12)
    # A vector ignores the translation.
    np.testing.assert_allclose(tf.transform_vectors(t, [1, 0, 0]), [h, h, 0], atol=1e-12)


def test_chain_example_and_its_inverse():
    t1 = tf.make_transform(rz(-45), [1, -1, 1])
    t2 = tf.make_transform(rz(-30), [2, 0, 0])
    t3 = tf.make_transform(np.eye(3), [2, -1, 0])
    p3 = (t1 @ t2 @ t3 @ np.array([0, 0, 0, 1.0]))[:3]
    # By hand: T2 T3 origin = (2,0,0) + Rz(-30)(2,-1,0) = (2 + sqrt3 - 1/2, -1 - sqrt3/2, 0)
    s3 = math.sqrt(3)
    a = np.array([2 + s3 - 0.5, -1 - s3 / 2, 0])
    c, s = math.cos(math.radians(-45)), math.sin(math.radians(-45))
    expected = np.array([1 + c * a[0] - s * a[1], -1 + s * a[0] + c * a[1], 1])
    np.testing.assert_allclose(p3, expected, atol=1e-12)
    np.testing.assert_allclose(p3, [1.9659258, -4.6048843, 1.0], atol=1e-6)  # by hand: (1 + (sqrt2 + sqrt6)/4, -1 - (5sqrt2 + 3sqrt6)/4, 1)
    # The world origin seen from joint 3's frame: the rigid inverse of the chain.
    inv = tf.rigid_inverse(t1 @ t2 @ t3)
    o3 = tf.transform_points(inv, [0, 0, 0])
    np.testing.assert_allclose(tf.transform_points(t1 @ t2 @ t3, o3), [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(inv, np.linalg.inv(t1 @ t2 @ t3), atol=1e-12)
    # Its rotation is Rz(75) (inverse of Rz(-75)); the distance is |P3|.
    np.testing.assert_allclose(np.linalg.norm(o3), np.linalg.norm(p3), atol=1e-12)


def test_rigid_and_affine_inverse_batched():
    r = tf.quat_to_matrix(random_quats((5, 3)))
    m = tf.make_transform(r, RNG.normal(size=(5, 3, 3)))
    np.testing.assert_allclose(tf.rigid_inverse(m) @ m, np.broadcast_to(np.eye(4), m.shape), atol=1e-12)
    m[..., :3, :3] *= RNG.uniform(0.5, 2, size=(5, 3, 1, 3))
    np.testing.assert_allclose(tf.affine_inverse(m) @ m, np.broadcast_to(np.eye(4), m.shape), atol=1e-12)


def test_quaternion_matrix_round_trip_and_batching():
    q = random_quats((4, 6))
    m = tf.quat_to_matrix(q)
    np.testing.assert_allclose(m @ np.swapaxes(m, -1, -2), np.broadcast_to(np.eye(3), m.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=1e-12)
    back = tf.matrix_to_quat(m)
    assert np.all(back[..., 0] >= 0)
    np.testing.assert_allclose(np.abs(np.sum(back * q, -1)), 1.0, atol=1e-12)
    # Batched equals unbatched.
    for i in range(4):
        np.testing.assert_allclose(tf.quat_to_matrix(q[i, 2]), m[i, 2], atol=0)
        np.testing.assert_allclose(tf.matrix_to_quat(m[i, 2]), back[i, 2], atol=1e-15)


def test_matrix_to_quat_near_180_degrees_every_axis():
    for axis in "XYZ":
        m = tf.rotation_about_axis(axis, np.array([math.pi, math.pi - 1e-9, -math.pi + 1e-7]))
        np.testing.assert_allclose(tf.quat_to_matrix(tf.matrix_to_quat(m)), m, atol=1e-9)


def test_quat_multiply_matches_matrix_product_and_inverse():
    a, b = random_quats((10,)), random_quats((10,))
    np.testing.assert_allclose(tf.quat_to_matrix(tf.quat_multiply(a, b)),
                               tf.quat_to_matrix(a) @ tf.quat_to_matrix(b), atol=1e-12)
    ident = tf.quat_multiply(a, tf.quat_inverse(a))
    np.testing.assert_allclose(ident, np.tile([1.0, 0, 0, 0], (10, 1)), atol=1e-12)
    np.testing.assert_allclose(tf.quat_inverse(2 * a), tf.quat_conjugate(a) / 2, atol=1e-12)


@pytest.mark.parametrize("order", tf.EULER_ORDERS)
def test_euler_definition_and_round_trip(order):
    e = RNG.uniform(-3, 3, size=(50, 3))
    m = tf.euler_to_matrix(e, order)
    # 'XYZ' means Rz @ Ry @ Rx: build it by hand from the order string.
    by_hand = np.eye(3)
    for axis in order:
        by_hand = tf.rotation_about_axis(axis, e[:, "XYZ".index(axis)]) @ by_hand
    np.testing.assert_allclose(m, by_hand, atol=1e-12)
    np.testing.assert_allclose(tf.quat_to_matrix(tf.euler_to_quat(e, order)), m, atol=1e-12)
    back = tf.matrix_to_euler(m, order)
    np.testing.assert_allclose(tf.euler_to_matrix(back, order), m, atol=1e-9)
    # Blender's choice: the solution with the smaller sum of absolute angles.
    e1, e2 = tf._matrix_to_euler_two(m, order)
    np.testing.assert_allclose(np.abs(back).sum(-1), np.minimum(np.abs(e1).sum(-1), np.abs(e2).sum(-1)))


def test_xyz_is_rz_ry_rx_numbers():
    e = np.radians([10.0, 20.0, 30.0])
    expect = rz(30) @ tf.rotation_about_axis("Y", e[1]) @ tf.rotation_about_axis("X", e[0])
    np.testing.assert_allclose(tf.euler_to_matrix(e, "XYZ"), expect, atol=1e-15)


@pytest.mark.parametrize("order", tf.EULER_ORDERS)
def test_euler_compatible_is_continuous(order):
    # A spin of 3 turns about a tilted axis: plain decomposition wraps, compat must not.
    t = np.linspace(0, 6 * math.pi, 400)
    q = tf.axis_angle_to_quat(np.stack([t, np.full_like(t, 0.3), np.full_like(t, 0.2), np.ones_like(t)], -1))
    m = tf.quat_to_matrix(q)
    e = tf.matrix_to_euler_compatible(m, order)
    np.testing.assert_allclose(tf.euler_to_matrix(e, order), m, atol=1e-9)
    assert np.abs(np.diff(e, axis=0)).max() < 0.5
    plain = tf.matrix_to_euler(m, order)
    assert np.abs(np.diff(plain, axis=0)).max() > 3  # the plain one does jump


def test_euler_compatible_through_gimbal_lock_matches_greedy_rule():
    # Pitch passing through +90 degrees about Y in XYZ: the branch must switch.
    t = np.linspace(0, math.pi, 181)
    e_in = np.stack([0.3 * np.sin(t), t, 0.2 * np.cos(t)], -1)
    m = tf.euler_to_matrix(e_in, "XYZ")
    e = tf.matrix_to_euler_compatible(m, "XYZ")
    np.testing.assert_allclose(tf.euler_to_matrix(e, "XYZ"), m, atol=1e-7)
    assert np.abs(np.diff(e, axis=0)).max() < 0.2


def test_euler_compatible_with_reference_unwraps_first_frame():
    m = tf.rotation_about_axis("Z", np.array([0.1]))
    e = tf.matrix_to_euler_compatible(m, "XYZ", reference=[0, 0, 4 * math.pi])
    np.testing.assert_allclose(e[0], [0, 0, 4 * math.pi + 0.1], atol=1e-12)


def test_axis_angle_round_trip_and_zero_axis():
    aa = np.array([[math.pi / 2, 0, 0, 2.0], [0.0, 0, 0, 0], [1.0, 1, 1, 1]])
    q = tf.axis_angle_to_quat(aa)
    np.testing.assert_allclose(q[0], [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)], atol=1e-15)
    np.testing.assert_allclose(q[1], [1, 0, 0, 0])
    back = tf.quat_to_axis_angle(q)
    np.testing.assert_allclose(tf.axis_angle_to_quat(back), q, atol=1e-12)


def test_slerp_shortest_path_and_end_points():
    a = tf.axis_angle_to_quat([math.radians(170), 0, 0, 1])
    b = tf.axis_angle_to_quat([math.radians(190), 0, 0, 1])  # dot(a, b) < 0
    mid = tf.quat_slerp(a, b, 0.5)
    assert math.degrees(tf.quat_angle(mid, tf.axis_angle_to_quat([math.pi, 0, 0, 1]))) < 1e-9
    np.testing.assert_array_equal(tf.quat_slerp(a, b, 0.0), tf.quat_normalize(a))
    assert tf.quat_angle(tf.quat_slerp(a, b, 1.0), b) < 1e-12
    u = np.linspace(0, 1, 11)
    path = tf.quat_slerp(np.broadcast_to(a, (11, 4)), np.broadcast_to(b, (11, 4)), u)
    np.testing.assert_allclose(tf.quat_angle(path, a), u * math.radians(20), atol=1e-9)


def test_hemisphere_continuity():
    q = random_quats((20, 3))
    signs = np.where(RNG.random((20, 3, 1)) < 0.5, -1.0, 1.0)
    smooth = tf.quat_hemisphere_continuity(tf.quat_slerp(q[:1], q[1:2], np.linspace(0, 1, 20)[:, None]) * signs)
    assert np.all(np.sum(smooth[1:] * smooth[:-1], -1) >= 0)


def test_shape_errors_name_the_expected_shape():
    with pytest.raises(ValueError, match=r"\(\.\.\., 4\)"):
        tf.quat_to_matrix(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="Euler order"):
        tf.euler_to_matrix(np.zeros(3), "XYX")


def test_matches_mathutils_when_available():
    mathutils = pytest.importorskip("mathutils", reason="mathutils comes with the bpy module")
    for order in tf.EULER_ORDERS:
        for e in RNG.uniform(-3, 3, size=(20, 3)):
            ours = tf.euler_to_matrix(e, order)
            theirs = np.array(mathutils.Euler(e, order).to_matrix())
            np.testing.assert_allclose(ours, theirs, atol=1e-6)
            np.testing.assert_allclose(tf.matrix_to_euler(ours, order),
                                       np.array(mathutils.Matrix(ours.tolist()).to_euler(order)), atol=2e-5)
            prev = e + RNG.uniform(-0.2, 0.2, 3) + 2 * math.pi
            ours_c = tf.matrix_to_euler_compatible(ours[None], order, reference=prev)[0]
            theirs_c = np.array(mathutils.Matrix(ours.tolist()).to_euler(order, mathutils.Euler(prev, order)))
            np.testing.assert_allclose(ours_c, theirs_c, atol=2e-5)
