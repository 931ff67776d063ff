"""addon/core/transforms.py: 4x4 transforms, quaternions, axis-angle, Euler angles, slerp.

Oracles: the lecture's worked examples and other values computed by hand (each
written down with its derivation), elementary rotations typed in by hand
(tests/core/skeletons.py), algebraic identities (R R^T = I, q q^-1 = 1, the other
Euler solution of a rotation), numpy's general matrix inverse, and, when the bpy
module provides it, mathutils (Blender's own C implementation).
"""
import math

import numpy as np
import pytest

from addon.core import transforms as tf
from tests.core.skeletons import S2, deg, qx, qz, random_quats, rx, ry, rz

S3 = math.sqrt(3.0)
S6 = math.sqrt(6.0)
C75, S75 = (S6 - math.sqrt(2)) / 4, (S6 + math.sqrt(2)) / 4     # cos 75 deg, sin 75 deg


# --------------------------------------------------------------------------- 4x4 transforms

def test_frame_example_origin_and_point():
    # Lecture: T = [Rz(45) d; 0 1] with d = (5, 2, 0). Its origin is d; the point (1, 0, 0)
    # is d + (cos 45, sin 45, 0) = (5.707, 2.707, 0) (the handout's (10, 4, 0) is wrong).
    t = tf.make_transform(rz(deg(45)), [5, 2, 0])
    np.testing.assert_allclose(tf.transform_points(t, [0, 0, 0]), [5, 2, 0], atol=1e-12)
    np.testing.assert_allclose(tf.transform_points(t, [1, 0, 0]), [5 + S2, 2 + S2, 0], atol=1e-12)
    # A vector (w = 0) ignores the translation.
    np.testing.assert_allclose(tf.transform_vectors(t, [1, 0, 0]), [S2, S2, 0], atol=1e-12)
    np.testing.assert_array_equal(tf.make_transform(), np.eye(4))


def test_chain_example_and_its_inverse():
    # Lecture: T1 = [Rz(-45) (1,-1,1)], T2 = [Rz(-30) (2,0,0)], T3 = [I (2,-1,0)].
    t1 = tf.make_transform(rz(deg(-45)), [1, -1, 1])
    t2 = tf.make_transform(rz(deg(-30)), [2, 0, 0])
    t3 = tf.make_transform(np.eye(3), [2, -1, 0])
    chain = t1 @ t2 @ t3
    # By hand: P3 = d1 + R1 (d2 + R2 d3) = (1 + (sqrt2 + sqrt6)/4, -1 - (5 sqrt2 + 3 sqrt6)/4, 1),
    # and the rotation is Rz(-75).
    s2 = math.sqrt(2)
    np.testing.assert_allclose(chain[:3, 3], [1 + (s2 + S6) / 4, -1 - (5 * s2 + 3 * S6) / 4, 1], atol=1e-12)
    np.testing.assert_allclose(chain[:3, :3], [[C75, S75, 0], [-S75, C75, 0], [0, 0, 1]], atol=1e-12)
    # The world origin in joint 3's frame, by hand through T3^-1 T2^-1 T1^-1:
    # T1^-1 0 = -Rz(45)(1,-1,1) = (-sqrt2, 0, -1); T2^-1 p = Rz(30)(p - (2,0,0)) =
    # (-(2+sqrt2) sqrt3/2, -(2+sqrt2)/2, -1); T3^-1 p = p - (2,-1,0).
    o3 = [-2 - (S6 + 2 * S3) / 2, -S2, -1]
    inv = tf.rigid_inverse(chain)
    np.testing.assert_allclose(inv[:3, 3], o3, atol=1e-12)
    np.testing.assert_allclose(inv[:3, :3], [[C75, -S75, 0], [S75, C75, 0], [0, 0, 1]], atol=1e-12)  # Rz(75)
    np.testing.assert_allclose(inv, np.linalg.inv(chain), atol=1e-12)
    np.testing.assert_allclose(tf.affine_inverse(chain), np.linalg.inv(chain), atol=1e-12)


def test_affine_inverse_of_a_scale_by_hand():
    # [2I (1,0,0)] maps p to 2p + (1,0,0); its inverse maps q to q/2 - (0.5,0,0).
    m = tf.make_transform(2 * np.eye(3), [1, 0, 0])
    np.testing.assert_allclose(tf.affine_inverse(m), [[0.5, 0, 0, -0.5], [0, 0.5, 0, 0], [0, 0, 0.5, 0],
                                                      [0, 0, 0, 1]], atol=1e-15)


def test_rigid_and_affine_inverse_batched():
    rng = np.random.default_rng(11)
    r = tf.quat_to_matrix(random_quats((5, 3), seed=12))
    m = tf.make_transform(r, rng.normal(size=(5, 3, 3)))
    eye = np.broadcast_to(np.eye(4), m.shape)
    np.testing.assert_allclose(tf.rigid_inverse(m) @ m, eye, atol=1e-12)
    np.testing.assert_allclose(tf.rigid_inverse(m), np.linalg.inv(m), atol=1e-12)
    m[..., :3, :3] *= rng.uniform(0.5, 2, size=(5, 3, 1, 3))
    np.testing.assert_allclose(tf.affine_inverse(m) @ m, eye, atol=1e-12)
    np.testing.assert_allclose(tf.affine_inverse(m), np.linalg.inv(m), atol=1e-12)


def test_transform_points_and_vectors_broadcast():
    # One transform, a (2, 3) batch of points: each is R p + d with R = Rz(90): (x, y) -> (-y, x).
    t = tf.make_transform(rz(deg(90)), [0, 0, 10])
    p = np.arange(18.0).reshape(2, 3, 3)
    want = np.stack([-p[..., 1], p[..., 0], p[..., 2] + 10], -1)
    np.testing.assert_allclose(tf.transform_points(t, p), want, atol=1e-12)
    np.testing.assert_allclose(tf.transform_vectors(t, p), want - [0, 0, 10], atol=1e-12)


def test_rotation_about_axis_by_hand():
    # Right-handed: Rz(90) takes X to Y, Rx(90) takes Y to Z, Ry(90) takes Z to X.
    np.testing.assert_allclose(tf.rotation_about_axis("Z", math.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(tf.rotation_about_axis("X", math.pi / 2) @ [0, 1, 0], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(tf.rotation_about_axis("y", math.pi / 2) @ [0, 0, 1], [1, 0, 0], atol=1e-15)
    angles = np.array([[0.1, 0.2, 0.3], [1.0, -2.0, 3.0]])
    np.testing.assert_allclose(tf.rotation_about_axis("Y", angles), ry(angles), atol=1e-15)


# --------------------------------------------------------------------------- quaternions

def test_quat_to_matrix_by_hand():
    # 90 deg about Z: (cos 45, 0, 0, sin 45); 180 deg about X: (0, 1, 0, 0).
    np.testing.assert_allclose(tf.quat_to_matrix([S2, 0, 0, S2]), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(tf.quat_to_matrix([0, 1, 0, 0]), np.diag([1, -1, -1]), atol=1e-15)
    # Not unit: normalised first.
    np.testing.assert_allclose(tf.quat_to_matrix([3 * S2, 0, 0, 3 * S2]), rz(deg(90)), atol=1e-15)
    np.testing.assert_allclose(tf.matrix_to_quat(rz(deg(90))), [S2, 0, 0, S2], atol=1e-15)
    np.testing.assert_allclose(tf.matrix_to_quat(rx(deg(-120))), [0.5, -S3 / 2, 0, 0], atol=1e-15)


def test_quaternion_matrix_round_trip_and_batching():
    q = random_quats((4, 6), seed=13)
    m = tf.quat_to_matrix(q)
    np.testing.assert_allclose(m @ np.swapaxes(m, -1, -2), np.broadcast_to(np.eye(3), m.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=1e-12)
    back = tf.matrix_to_quat(m)
    assert np.all(back[..., 0] >= 0)
    np.testing.assert_allclose(np.abs(np.sum(back * q, -1)), 1.0, atol=1e-12)   # +-q: the same rotation
    for i in range(4):       # batched equals unbatched
        np.testing.assert_allclose(tf.quat_to_matrix(q[i, 2]), m[i, 2], atol=0)
        np.testing.assert_allclose(tf.matrix_to_quat(m[i, 2]), back[i, 2], atol=1e-15)


def test_matrix_to_quat_near_180_degrees_every_axis():
    for axis in "XYZ":
        m = tf.rotation_about_axis(axis, np.array([math.pi, math.pi - 1e-9, -math.pi + 1e-7]))
        q = tf.matrix_to_quat(m)
        assert np.all(q[:, 0] >= 0)
        np.testing.assert_allclose(np.abs(q[:, 1 + "XYZ".index(axis)]), 1.0, atol=1e-12)   # (~0, +-axis)
        np.testing.assert_allclose(tf.quat_to_matrix(q), m, atol=1e-9)


def test_rotation_to_quat_ignores_column_scale():
    m = rz(deg(90)) @ np.diag([2.0, 3.0, 0.5])
    np.testing.assert_allclose(tf.rotation_to_quat(m), [S2, 0, 0, S2], atol=1e-15)


def test_polar_rotation_by_hand():
    # A rotation times a symmetric positive definite stretch is already M = U P: U is the rotation,
    # exactly, where normalising the columns is off by about the stretch (2e-5 here, as an imported
    # rest matrix can be).
    stretch = np.array([[1.0, 2e-5, -1e-5], [2e-5, 1.0 + 3e-5, 1.5e-5], [-1e-5, 1.5e-5, 1.0 - 1e-5]])
    r = rx(deg(30)) @ rz(deg(50))
    np.testing.assert_allclose(tf.polar_rotation(r @ stretch), r, atol=1e-15)
    np.testing.assert_allclose(tf.polar_to_quat(rz(deg(90)) @ stretch), [S2, 0, 0, S2], atol=1e-15)
    assert tf.quat_angle(tf.rotation_to_quat(r @ stretch), tf.matrix_to_quat(r)) > 1e-5
    # A uniform scale, a strong stretch and a batch: still the rotation factor, exactly.
    big = np.array([[3.0, 1.0, 0.0], [1.0, 2.0, 0.5], [0.0, 0.5, 1.0]])          # SPD (its minors are positive)
    batch = np.stack([rx(deg(30)) @ big * 7.0, ry(deg(-50)) @ stretch * 0.01])
    np.testing.assert_allclose(tf.polar_rotation(batch), [rx(deg(30)), ry(deg(-50))], atol=1e-13)


def test_polar_rotation_turns_with_a_rotation_after_it():
    # polar(M R) = polar(M) R for a rotation R, whatever M (what holding an orientation relies on).
    m = np.array([[1.2, 0.3, -0.1], [0.05, 0.9, 0.2], [0.1, -0.2, 1.1]])
    r = tf.quat_to_matrix(random_quats((20,), seed=21))
    np.testing.assert_allclose(tf.polar_rotation(m @ r), tf.polar_rotation(m) @ r, atol=1e-13)
    u = tf.polar_rotation(m)
    np.testing.assert_allclose(u.T @ u, np.eye(3), atol=1e-14)
    p = u.T @ m
    np.testing.assert_allclose(p, p.T, atol=1e-14)                                 # P symmetric
    assert np.all(np.linalg.eigvalsh(p) > 0)                                      # and positive definite


def test_quat_multiply_by_hand_and_against_matrices():
    i, j, k = [0.0, 1, 0, 0], [0.0, 0, 1, 0], [0.0, 0, 0, 1]
    np.testing.assert_array_equal(tf.quat_multiply(i, j), k)                       # ij = k
    np.testing.assert_array_equal(tf.quat_multiply(j, i), np.negative(k))          # ji = -k
    np.testing.assert_allclose(tf.quat_multiply(qz(deg(90)), qz(deg(90))), [0, 0, 0, 1], atol=1e-15)
    # a * b applies b first: Rz(90) * Rx(90) takes Y to Z (Rx), then Z stays (Rz).
    ab = tf.quat_to_matrix(tf.quat_multiply(qz(deg(90)), qx(deg(90))))
    np.testing.assert_allclose(ab @ [0, 1, 0], [0, 0, 1], atol=1e-15)
    a, b = random_quats((10,), seed=14), random_quats((10,), seed=15)
    np.testing.assert_allclose(tf.quat_to_matrix(tf.quat_multiply(a, b)),
                               tf.quat_to_matrix(a) @ tf.quat_to_matrix(b), atol=1e-12)
    np.testing.assert_allclose(tf.quat_multiply(a, tf.quat_inverse(a)), np.tile([1.0, 0, 0, 0], (10, 1)), atol=1e-12)
    # For a non-unit quaternion the inverse is conj / |q|^2: (2a)^-1 = conj(a) / 2.
    np.testing.assert_allclose(tf.quat_inverse(2 * a), tf.quat_conjugate(a) / 2, atol=1e-12)
    np.testing.assert_array_equal(tf.quat_conjugate([1.0, 2, 3, 4]), [1, -2, -3, -4])


def test_quat_angle_by_hand():
    assert tf.quat_angle([1.0, 0, 0, 0], qx(deg(90))) == pytest.approx(math.pi / 2, abs=1e-15)
    assert tf.quat_angle(qz(deg(10)), qz(deg(350))) == pytest.approx(deg(20), abs=1e-14)   # the short way
    assert tf.quat_angle(qz(0.3), -qz(0.3)) == 0.0                                         # q and -q
    assert tf.quat_angle([1.0, 0, 0, 0], qz(1e-8)) == pytest.approx(1e-8, rel=1e-7)        # precise near 0


def test_quat_normalize_and_zero():
    np.testing.assert_allclose(tf.quat_normalize([[0.0, 3, 0, 4]]), [[0, 0.6, 0, 0.8]], atol=1e-15)
    with pytest.raises(ValueError, match="zero quaternion"):
        tf.quat_normalize(np.zeros(4))
    np.testing.assert_array_equal(tf.quat_identity((2,)), [[1, 0, 0, 0], [1, 0, 0, 0]])


# --------------------------------------------------------------------------- axis-angle

def test_axis_angle_round_trip_and_zero_axis():
    aa = np.array([[math.pi / 2, 0, 0, 2.0], [0.0, 0, 0, 0], [1.0, 0, 0, 0], [1.0, 1, 1, 1]])
    q = tf.axis_angle_to_quat(aa)
    np.testing.assert_allclose(q[0], [S2, 0, 0, S2], atol=1e-15)           # the axis is normalised
    np.testing.assert_array_equal(q[1], [1, 0, 0, 0])                      # zero axis: identity
    np.testing.assert_array_equal(q[2], [1, 0, 0, 0])                      # (whatever the angle)
    np.testing.assert_allclose(q[3], [math.cos(0.5), *(np.full(3, math.sin(0.5) / S3))], atol=1e-15)
    back = tf.quat_to_axis_angle(q)
    np.testing.assert_allclose(back[0], [math.pi / 2, 0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(back[1], [0, 0, 1, 0], atol=0)               # identity: axis Y
    np.testing.assert_allclose(tf.axis_angle_to_quat(back), q, atol=1e-12)
    # Angles run over [0, 2 pi): w = cos 135, z = sin 135 is 270 deg about +Z.
    np.testing.assert_allclose(tf.quat_to_axis_angle([-S2, 0, 0, S2]), [1.5 * math.pi, 0, 0, 1], atol=1e-15)


# --------------------------------------------------------------------------- Euler angles

# What each order means, typed in: order 'ABC' rotates about A first, so R = R_C @ R_B @ R_A.
COMPOSED = {
    "XYZ": lambda x, y, z: rz(z) @ ry(y) @ rx(x),
    "XZY": lambda x, y, z: ry(y) @ rz(z) @ rx(x),
    "YXZ": lambda x, y, z: rz(z) @ rx(x) @ ry(y),
    "YZX": lambda x, y, z: rx(x) @ rz(z) @ ry(y),
    "ZXY": lambda x, y, z: ry(y) @ rx(x) @ rz(z),
    "ZYX": lambda x, y, z: rx(x) @ ry(y) @ rz(z),
}


def _wrap(a):
    """Angles to [-pi, pi)."""
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def _other_solution(e, order):
    """The other Euler triple of the same rotation: first + pi, pi - second, third + pi
    (about the order's axes; R_C(pi) R_B(pi - b) R_A(pi) = R_B(b)), wrapped."""
    alt = np.array(e, dtype=float)
    first, second, third = ("XYZ".index(a) for a in order)
    alt[..., first] += math.pi
    alt[..., second] = math.pi - alt[..., second]
    alt[..., third] += math.pi
    return _wrap(alt)


def test_euler_orders_set_is_blenders():
    assert sorted(tf.EULER_ORDERS) == sorted(COMPOSED)


@pytest.mark.parametrize("order", sorted(COMPOSED))
def test_euler_definition_and_round_trip(order):
    e = np.random.default_rng(16).uniform(-3, 3, size=(50, 3))
    want = COMPOSED[order](e[:, 0], e[:, 1], e[:, 2])
    m = tf.euler_to_matrix(e, order)
    np.testing.assert_allclose(m, want, atol=1e-12)
    np.testing.assert_allclose(tf.quat_to_matrix(tf.euler_to_quat(e, order)), want, atol=1e-12)
    back = tf.matrix_to_euler(m, order)
    np.testing.assert_allclose(tf.euler_to_matrix(back, order), want, atol=1e-9)
    assert np.all(np.abs(back) <= math.pi + 1e-12)
    # Blender's choice of the two solutions: the one with the smaller sum of absolute angles.
    alt = _other_solution(back, order)
    np.testing.assert_allclose(COMPOSED[order](alt[:, 0], alt[:, 1], alt[:, 2]), want, atol=1e-9)  # oracle check
    assert np.all(np.abs(back).sum(-1) <= np.abs(alt).sum(-1) + 1e-12)


def test_euler_orders_by_hand():
    # XYZ (90, 0, 90): Rx(90) then Rz(90). X -> X -> Y, Y -> Z -> Z, Z -> -Y -> X.
    np.testing.assert_allclose(tf.euler_to_matrix(np.radians([90, 0, 90]), "XYZ"),
                               [[0, 0, 1], [1, 0, 0], [0, 1, 0]], atol=1e-15)
    # The cyclic permutation x -> y -> z is 120 deg about (1,1,1)/sqrt3: (cos 60, sin 60 / sqrt3 (1,1,1)).
    np.testing.assert_allclose(tf.euler_to_quat(np.radians([90, 0, 90]), "XYZ"), [0.5, 0.5, 0.5, 0.5], atol=1e-15)
    # ZYX (90, 0, 90): Rz(90) then Rx(90). X -> Y -> Z, Y -> -X -> -X, Z -> Z -> -Y.
    np.testing.assert_allclose(tf.euler_to_matrix(np.radians([90, 0, 90]), "ZYX"),
                               [[0, -1, 0], [0, 0, -1], [1, 0, 0]], atol=1e-15)
    np.testing.assert_allclose(tf.euler_to_quat(np.radians([90, 0, 90]), "ZYX"), [0.5, 0.5, -0.5, 0.5], atol=1e-15)
    # Angles are stored (x, y, z) whatever the order: a pure Z angle is the same in every order.
    for order in tf.EULER_ORDERS:
        np.testing.assert_allclose(tf.euler_to_matrix([0, 0, deg(30)], order), rz(deg(30)), atol=1e-15)
        np.testing.assert_allclose(tf.matrix_to_euler(rz(deg(30)), order), [0, 0, deg(30)], atol=1e-15)


def test_xyz_is_rz_ry_rx_numbers():
    e = np.radians([10.0, 20.0, 30.0])
    np.testing.assert_allclose(tf.euler_to_matrix(e, "XYZ"), rz(e[2]) @ ry(e[1]) @ rx(e[0]), atol=1e-15)


@pytest.mark.parametrize("order", tf.EULER_ORDERS)
def test_euler_compatible_is_continuous(order):
    # A spin of 3 turns about a tilted axis: the plain decomposition wraps, compat must not.
    t = np.linspace(0, 6 * math.pi, 400)
    q = tf.axis_angle_to_quat(np.stack([t, np.full_like(t, 0.3), np.full_like(t, 0.2), np.ones_like(t)], -1))
    m = tf.quat_to_matrix(q)
    e = tf.matrix_to_euler_compatible(m, order)
    np.testing.assert_allclose(tf.euler_to_matrix(e, order), m, atol=1e-9)
    assert np.abs(np.diff(e, axis=0)).max() < 0.5
    plain = tf.matrix_to_euler(m, order)
    assert np.abs(np.diff(plain, axis=0)).max() > 3  # the input does wrap (so the test means something)
    # Several sequences at once give what each gives alone; from quaternions too.
    many = tf.euler_compatible_many(np.stack([m, m[::-1]], 1), order)
    np.testing.assert_allclose(many[:, 0], e, rtol=0, atol=1e-12)          # equal up to rounding
    np.testing.assert_allclose(many[:, 1], tf.matrix_to_euler_compatible(m[::-1], order), rtol=0, atol=1e-12)
    np.testing.assert_allclose(tf.quat_to_euler_compatible_many(q[:, None], order)[:, 0], e, atol=1e-9)


def test_euler_compatible_through_gimbal_lock():
    # Pitch passing through +90 degrees about Y in XYZ: the branch must switch.
    t = np.linspace(0, math.pi, 181)
    e_in = np.stack([0.3 * np.sin(t), t, 0.2 * np.cos(t)], -1)
    m = tf.euler_to_matrix(e_in, "XYZ")
    e = tf.matrix_to_euler_compatible(m, "XYZ")
    np.testing.assert_allclose(tf.euler_to_matrix(e, "XYZ"), m, atol=1e-7)
    assert np.abs(np.diff(e, axis=0)).max() < 0.2


def test_euler_compatible_with_reference_unwraps_first_frame():
    m = rz(np.array([0.1]))
    e = tf.matrix_to_euler_compatible(m, "XYZ", reference=[0, 0, 4 * math.pi])
    np.testing.assert_allclose(e[0], [0, 0, 4 * math.pi + 0.1], atol=1e-12)


# --------------------------------------------------------------------------- slerp and continuity

def test_slerp_shortest_path_and_end_points():
    a = qz(deg(170))
    b = qz(deg(-170))                    # dot(a, b) < 0: the short way (20 deg) is through 180, not 0
    assert np.dot(a, b) < 0
    mid = tf.quat_slerp(a, b, 0.5)
    assert tf.quat_angle(mid, qz(math.pi)) < 1e-12
    np.testing.assert_array_equal(tf.quat_slerp(a, b, 0.0), a)          # end points bit for bit
    np.testing.assert_array_equal(tf.quat_slerp(a, b, 1.0), b)
    # Constant angular speed along the path: angle(a, slerp(u)) = 20 deg * u.
    u = np.linspace(0, 1, 11)
    path = tf.quat_slerp(np.broadcast_to(a, (11, 4)), np.broadcast_to(b, (11, 4)), u)
    np.testing.assert_allclose(tf.quat_angle(path, a), u * deg(20), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(path, axis=-1), 1.0, atol=1e-15)
    # Between two rotations about one axis, slerp is that axis at the interpolated angle.
    np.testing.assert_allclose(tf.quat_slerp(qx(0.2), qx(1.0), 0.25), qx(0.4), atol=1e-15)
    # Non-unit inputs are normalised in between.
    np.testing.assert_allclose(tf.quat_slerp(2 * qx(0.2), 3 * qx(1.0), 0.25), qx(0.4), atol=1e-15)


def test_hemisphere_continuity():
    # A smooth path (consecutive dots near 1) per joint with random signs flipped on: making it
    # continuous must give back the path itself, times the sign of its first element.
    # Path: 20 steps of 0.2 rad about a fixed axis per joint, (cos th/2, sin th/2 axis) by hand.
    axes = np.array([[0.0, 0, 1], [0.6, 0.8, 0], [-1, 0, 0]])
    half = 0.5 * np.linspace(-2.0, 1.8, 20)[:, None, None]
    path = np.concatenate([np.cos(half) * np.ones((1, 3, 1)), np.sin(half) * axes], -1)   # (20, 3, 4)
    assert np.all(np.sum(path[1:] * path[:-1], -1) > 0.99)                         # precondition: smooth
    signs = np.where(np.random.default_rng(19).random((20, 3, 1)) < 0.5, -1.0, 1.0)
    signs[5:7] = -1.0
    signs[6, 0] = 1.0                                   # isolated flips and runs, whatever the draw
    flipped = path * signs
    smooth = tf.quat_hemisphere_continuity(flipped)
    np.testing.assert_array_equal(smooth, path * signs[0])
    np.testing.assert_array_equal(flipped, path * signs)                          # input not modified
    # Along another axis: the same sequences stored (joints, frames, 4).
    np.testing.assert_array_equal(tf.quat_hemisphere_continuity(flipped.transpose(1, 0, 2), axis=1),
                                  (path * signs[0]).transpose(1, 0, 2))
    # By hand: [q, -q, q] -> [q, q, q]; a dot of exactly 0 is not a flip; one element stays.
    q = qz(0.3)
    np.testing.assert_array_equal(tf.quat_hemisphere_continuity(np.stack([q, -q, q])), np.stack([q, q, q]))
    np.testing.assert_array_equal(tf.quat_hemisphere_continuity([[1.0, 0, 0, 0], [0, 1, 0, 0]]),
                                  [[1, 0, 0, 0], [0, 1, 0, 0]])
    np.testing.assert_array_equal(tf.quat_hemisphere_continuity([-q]), [-q])


# --------------------------------------------------------------------------- errors and Blender

def test_shape_errors_name_the_expected_shape():
    with pytest.raises(ValueError, match=r"\(\.\.\., 4\)"):
        tf.quat_to_matrix(np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"\(\.\.\., 3, 3\)"):
        tf.matrix_to_quat(np.zeros((3, 4)))
    with pytest.raises(ValueError, match=r"\(\.\.\., 4, 4\)"):
        tf.rigid_inverse(np.eye(3))
    with pytest.raises(ValueError, match="Euler order"):
        tf.euler_to_matrix(np.zeros(3), "XYX")


def test_matches_mathutils_when_available():
    mathutils = pytest.importorskip("mathutils", reason="mathutils comes with the bpy module")
    rng = np.random.default_rng(20)
    for order in tf.EULER_ORDERS:
        for e in rng.uniform(-3, 3, size=(20, 3)):
            ours = tf.euler_to_matrix(e, order)
            theirs = np.array(mathutils.Euler(e, order).to_matrix())
            np.testing.assert_allclose(ours, theirs, atol=1e-6)
            np.testing.assert_allclose(tf.matrix_to_euler(ours, order),
                                       np.array(mathutils.Matrix(ours.tolist()).to_euler(order)), atol=2e-5)
            prev = e + rng.uniform(-0.2, 0.2, 3) + 2 * math.pi
            ours_c = tf.matrix_to_euler_compatible(ours[None], order, reference=prev)[0]
            theirs_c = np.array(mathutils.Matrix(ours.tolist()).to_euler(order, mathutils.Euler(prev, order)))
            np.testing.assert_allclose(ours_c, theirs_c, atol=2e-5)
        q = random_quats((5,), seed=21)
        theirs_q = np.array([list(mathutils.Quaternion(x).to_matrix()) for x in q])
        np.testing.assert_allclose(tf.quat_to_matrix(q), theirs_q, atol=1e-6)
