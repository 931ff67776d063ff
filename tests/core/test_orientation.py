"""addon/core/orientation.py: skeleton-space rotations from rest, solving a basis for one,
headings and mean rotations.

Oracles: two-joint rigs whose world rotations W = R(G) R(B)^-1 are worked out by hand
(a rotation about a bone's local axis is a rotation about that axis as the rest pose
points it in skeleton space), the rest pose (W = identity for every joint whatever the
rest orientations), round trips through FK, and headings / means of rotations about
Z and X whose answers are written down as numbers.
"""
import numpy as np

from addon.core import Motion, fk
from addon.core import orientation as ori
from addon.core import transforms as tf
from tests.core.skeletons import S2, deg, humanoid, qx, qy, qz, random_quats, rx, rz, smooth_motion, two_joints


def _motion(sk, rot_a, rot_b):
    return Motion(sk, 30, np.stack([rot_a, rot_b])[None])


def test_rest_pose_is_identity_in_every_joint():
    sk = humanoid()                                       # random rest orientations
    m = Motion(sk, 30, np.tile([1.0, 0, 0, 0], (2, sk.n_joints, 1)))
    w = ori.world_rotations(m)
    assert w.shape == (2, 13, 4)
    np.testing.assert_allclose(np.abs(w[..., 0]), 1.0, atol=1e-12)


def test_world_rotations_by_hand():
    # Rests identity, A turned Rz(90), B unposed: both are turned Rz(90) in skeleton space.
    w = ori.world_rotations(_motion(two_joints(), qz(deg(90)), qz(0.0)))[0]
    np.testing.assert_allclose(w, [[S2, 0, 0, S2], [S2, 0, 0, S2]], atol=1e-15)
    # B's rest is turned Rz(90), so its local X is the skeleton's +Y: turning B by Rx(90) is Ry(90).
    w = ori.world_rotations(_motion(two_joints(rest_b=rz(deg(90))), qz(0.0), qx(deg(90))))[0]
    np.testing.assert_allclose(w, [[1, 0, 0, 0], [S2, 0, S2, 0]], atol=1e-15)
    # A's rest is turned Rx(90), so its local Z is the skeleton's -Y: turning A by Rz(90) is Ry(-90),
    # and B (rest identity, unposed) turns with it.
    w = ori.world_rotations(_motion(two_joints(rest_a=rx(deg(90))), qz(deg(90)), qz(0.0)))[0]
    np.testing.assert_allclose(w * np.sign(w[:, :1]), [[S2, 0, -S2, 0], [S2, 0, -S2, 0]], atol=1e-15)


def test_world_rotations_of_some_joints():
    sk = humanoid()
    m = smooth_motion(sk, n=20)
    ids = [sk.index("Head"), sk.index("Hips")]
    np.testing.assert_allclose(ori.world_rotations(m, ids), ori.world_rotations(m)[:, ids], atol=1e-15)


def test_basis_for_world_by_hand():
    # Inverse of the hand cases above. A root whose rest is Rx(90): W = Ry(-90) needs basis Rz(90).
    sk = two_joints(rest_a=rx(deg(90)))
    rest_a = tf.matrix_to_quat(rx(deg(90)))
    q = ori.basis_for_world(sk, 0, None, qy(deg(-90))[None], rest_a)
    np.testing.assert_allclose(q * np.sign(q[:, :1]), [[S2, 0, 0, S2]], atol=1e-15)
    # A child whose parent is posed Rz(90) (rests identity) holds W = identity with basis Rz(-90).
    sk = two_joints()
    parent_pose = fk.local2global(sk, np.stack([qz(deg(90)), qz(0.0)])[None])[:, 0]
    q = ori.basis_for_world(sk, 1, parent_pose, np.array([[1.0, 0, 0, 0]]), np.array([1.0, 0, 0, 0]))
    np.testing.assert_allclose(q * np.sign(q[:, :1]), [[S2, 0, 0, -S2]], atol=1e-15)


def test_basis_for_world_round_trip_through_fk():
    sk = humanoid()
    m = smooth_motion(sk, n=6, seed=1)
    j = sk.index("LeftArm")
    p = sk.parents[j]
    want = random_quats((6,), seed=50)
    parent_pose = fk.local2global(sk, m.rotations, m.locations, m.scales, joints=[p])[:, 0]
    rest = tf.matrix_to_quat(sk.rest_global[j, :3, :3])
    rot = np.array(m.rotations)
    rot[:, j] = ori.basis_for_world(sk, j, parent_pose, want, rest)
    np.testing.assert_allclose(np.linalg.norm(rot[:, j], axis=-1), 1.0, atol=1e-15)
    got = ori.world_rotations(m.with_rotations(rot), [j])[:, 0]
    assert tf.quat_angle(got, want).max() < 1e-9


def test_heading_by_hand():
    # Blender characters face -Y with +Z up. A yaw is its own heading.
    np.testing.assert_allclose(ori.heading_quat(qz(deg(90))), [S2, 0, 0, S2], atol=1e-15)
    # Pitching (about X) does not change the heading; yaw 30 after pitch 40 has heading 30.
    np.testing.assert_allclose(ori.heading_quat(qx(deg(40))), [1, 0, 0, 0], atol=1e-15)
    yaw_pitch = tf.quat_multiply(qz(deg(30)), qx(deg(40)))
    np.testing.assert_allclose(ori.heading_quat(yaw_pitch), qz(deg(30)), atol=1e-15)
    # Batched, and turning the whole way round: -Y to +Y is 180 deg about Z.
    h = ori.heading_quat(np.stack([qz(deg(-45)), qz(deg(180))]))
    np.testing.assert_allclose(h[0], qz(deg(-45)), atol=1e-15)
    assert tf.quat_angle(h[1], [0, 0, 0, 1]) < 1e-12
    # Another up and forward: up +Y, forward +Z; Ry(90) takes Z to X, a quarter turn about +Y.
    np.testing.assert_allclose(ori.heading_quat(qy(deg(90)), up=[0, 1, 0], forward=np.array([0.0, 0, 1])),
                               [S2, 0, S2, 0], atol=1e-15)


def test_mean_rotation_by_hand():
    # Symmetric about 20 deg (about Z): the mean is Rz(20).
    q = np.stack([qz(deg(a)) for a in (0, 10, 20, 30, 40)])
    np.testing.assert_allclose(ori.mean_rotation(q), qz(deg(20)), atol=1e-15)
    # Signs do not matter (aligned to the first), nor does length; the result is unit.
    q2 = np.stack([qz(deg(10)), -2 * qz(deg(-10))])
    np.testing.assert_allclose(ori.mean_rotation(q2), [1, 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(ori.mean_rotation(-q[:1]), -q[0], atol=1e-15)
    # Two rotations about different axes, symmetric: +-30 deg about X -> identity.
    np.testing.assert_allclose(ori.mean_rotation(np.stack([qx(deg(30)), qx(deg(-30))])), [1, 0, 0, 0], atol=1e-15)


def test_defaults_are_blenders_character_convention():
    np.testing.assert_array_equal(ori.UP, [0, 0, 1])
    np.testing.assert_array_equal(ori.FORWARD, [0, -1, 0])


def test_world_rotations_of_poses_by_hand():
    # A pose Rz(90) Rx(90) (scaled by 2: scale is ignored) over a rest Rx(90) is W = Rz(90).
    pose = tf.make_transform(2 * rz(deg(90)) @ rx(deg(90)), [1, 2, 3])
    w = ori.world_rotations_of_poses(np.stack([pose, np.eye(4)]), qx(deg(90)))
    np.testing.assert_allclose(w[0] * np.sign(w[0, 0]), [S2, 0, 0, S2], atol=1e-15)
    np.testing.assert_allclose(w[1] * np.sign(w[1, 0]), qx(deg(-90)), atol=1e-15)
