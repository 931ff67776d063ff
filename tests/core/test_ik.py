"""Two-bone IK checked by hand-computed poses and by forward kinematics (an independent oracle:
the solved channels are played through the core's FK and the joints measured)."""
import math

import numpy as np
import pytest

from addon.core import Skeleton, fk
from addon.core import transforms as tf
from addon.core.ik import chain_extension, soft_limit, solve_chain, two_bone_ik
from addon.core.orientation import rest_rotations, world_rotations_of_poses

from .skeletons import smooth_motion


def rotate(q, v):
    """Rotate vectors v (F, 3) by quaternions q (F, 4), written out as q v q*."""
    w, x = q[:, :1], q[:, 1:]
    return v + 2 * np.cross(x, np.cross(x, v) + w * v)


def test_right_angle_knee_by_hand():
    """Thigh and shin of 1 m, ankle wanted sqrt(2) m below the hip: the knee bends 90 degrees and
    stands off the line by sqrt(2)/2 on the side it pointed to in the source (+Y)."""
    a = np.array([[0.0, 0, 0]])
    b = np.array([[0.0, 0.1, -1.0]])           # source knee slightly forward (+Y)
    b = b / np.linalg.norm(b)
    c = b + np.array([[0.0, 0, -1.0]])
    t = np.array([[0.0, 0, -math.sqrt(2)]])
    s = two_bone_ik(a, b, c, t)
    np.testing.assert_allclose(s.mid, [[0, math.sqrt(0.5), -math.sqrt(0.5)]], atol=1e-12)
    np.testing.assert_allclose(s.end, t, atol=1e-12)
    assert not s.clamped[0]


def random_chains(n, seed):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, 3))
    b = a + rng.normal(size=(n, 3))
    c = b + rng.normal(size=(n, 3))
    l1 = np.linalg.norm(b - a, axis=1)
    l2 = np.linalg.norm(c - b, axis=1)
    # targets strictly inside the reachable shell (|l1 - l2|, l1 + l2), away from the soft band
    low, high = np.abs(l1 - l2) + 0.02 * (l1 + l2), 0.97 * (l1 + l2)
    dist = low + rng.uniform(0.0, 1.0, n) * (high - low)
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    return a, b, c, a + dist[:, None] * direction


def test_reachable_targets_are_met_with_lengths_and_bend_side_kept():
    a, b, c, t = random_chains(500, seed=1)
    s = two_bone_ik(a, b, c, t)
    assert not s.clamped.any()
    np.testing.assert_allclose(s.end, t, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(s.mid - a, axis=1), np.linalg.norm(b - a, axis=1), rtol=1e-10)
    np.testing.assert_allclose(np.linalg.norm(s.end - s.mid, axis=1), np.linalg.norm(c - b, axis=1), rtol=1e-10)
    # The rotations move the segments exactly where the positions say.
    np.testing.assert_allclose(rotate(s.upper, b - a), s.mid - a, atol=1e-9)
    np.testing.assert_allclose(rotate(s.lower, c - b), s.end - s.mid, atol=1e-9)
    # The knee's hinge is shared: both rotations take the source bend-plane normal to the same axis.
    normal = np.cross(c - a, b - a)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    np.testing.assert_allclose(rotate(s.upper, normal), rotate(s.lower, normal), atol=1e-9)


def test_the_knee_keeps_pointing_its_way():
    """Targets straight below a slightly bent leg: the solved knee stands off towards the same side."""
    n = 50
    a = np.zeros((n, 3))
    side = np.stack([np.cos(np.linspace(0, 6, n)), np.sin(np.linspace(0, 6, n)), np.zeros(n)], 1)
    b = a + 0.05 * side + np.array([0, 0, -1.0])
    c = a + np.array([0, 0, -2.0])
    t = np.array([0, 0, -1.5]) + 0.2 * side[:, [1, 0, 2]] * [1, -1, 0]
    s = two_bone_ik(a, b, c, t)
    u = t / np.linalg.norm(t, axis=1, keepdims=True)
    off = s.mid - np.sum(s.mid * u, axis=1, keepdims=True) * u
    assert (np.sum(off * side, axis=1) > 0).all()


def test_out_of_reach_is_clamped_softly_and_reported():
    a = np.zeros((3, 3))
    b = np.array([[0, 0.2, -1.0]] * 3)
    c = b + [0, -0.2, -1.0]
    full = np.linalg.norm(b[0]) + np.linalg.norm(c[0] - b[0])
    t = np.array([[0, 0, -f * full] for f in (0.5, 1.3, 3.0)])
    s = two_bone_ik(a, b, c, t)
    assert s.clamped.tolist() == [False, True, True]
    reach = np.linalg.norm(s.end - a, axis=1)
    assert (reach[1:] <= full).all() and (reach[1:] > (1 - 0.021) * full).all()
    np.testing.assert_allclose(s.end[1:, :2], 0, atol=1e-12)        # on the way to the target


def test_max_reach_keeps_the_source_extension():
    a, b, c, t = random_chains(200, seed=2)
    far = a + 5 * (t - a)
    limit = 0.8 * (np.linalg.norm(b - a, axis=1) + np.linalg.norm(c - b, axis=1))
    s = two_bone_ik(a, b, c, far, max_reach=limit)
    source = np.linalg.norm(c - a, axis=1)
    reach = np.linalg.norm(s.end - a, axis=1)
    # Never past the limit, or past the source's own reach where that was already beyond it.
    assert (reach <= np.maximum(limit, source) + 1e-12).all()
    assert s.clamped[np.linalg.norm(far - a, axis=1) > np.maximum(limit, source)].all()


def test_soft_limit_is_continuous_monotone_and_bounded():
    d = np.linspace(0, 3, 30001)
    r = soft_limit(d, np.full_like(d, 1.0), np.full_like(d, 0.02))
    assert (np.diff(r) >= 0).all() and (r <= 1.0).all()
    np.testing.assert_array_equal(r[d <= 0.98], d[d <= 0.98])
    assert np.abs(np.diff(r)).max() <= (d[1] - d[0]) * (1 + 1e-9)        # slope at most 1: no kink upward


def test_a_straight_source_leg_bends_towards_the_pole():
    a = np.zeros((1, 3))
    b = np.array([[0, 0, -1.0]])
    c = np.array([[0, 0, -2.0]])
    s = two_bone_ik(a, b, c, np.array([[0, 0, -1.5]]), pole=np.array([0, -1.0, 0]))
    assert s.mid[0, 1] < -0.5


def leg_skeleton(seed=5):
    """Hips -> Thigh -> Shin -> Foot -> Toe, and Spine on the hips, with random rest rolls."""
    rng = np.random.default_rng(seed)
    names = ["Hips", "Thigh", "Shin", "Foot", "Toe", "Spine"]
    parents = [None, "Hips", "Thigh", "Shin", "Foot", "Hips"]
    heads = [(0, 0, 1.0), (0.1, 0, 0.95), (0.1, 0.02, 0.5), (0.1, 0, 0.08), (0.1, -0.12, 0.0), (0, 0, 1.1)]
    rest = np.tile(np.eye(4), (6, 1, 1))
    q = rng.normal(size=(6, 4))
    rest[:, :3, :3] = tf.quat_to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))
    rest[:, :3, 3] = heads
    return Skeleton.from_rest_global(names, parents, rest)


def test_solve_chain_puts_the_ankle_on_the_target_as_fk_plays_it():
    sk = leg_skeleton()
    m = smooth_motion(sk, n=90, fps=30.0, seed=3)
    g = fk.local2global(sk, m.rotations, m.locations, m.scales)
    chain = [sk.index(n) for n in ("Thigh", "Shin", "Foot")]
    # Pull the ankle a fifth of the way towards the hip and push it sideways: always within reach.
    ankle, hip = g[:, chain[2], :3, 3], g[:, chain[0], :3, 3]
    target = ankle + 0.2 * (hip - ankle) + 0.03 * np.stack([np.sin(m.times), np.cos(m.times), 0 * m.times], 1)
    out, sol = solve_chain(m, chain, target, max_reach=10.0)
    assert not sol.clamped.any()
    g2 = fk.local2global(sk, out.rotations, out.locations, out.scales)
    np.testing.assert_allclose(g2[:, chain[2], :3, 3], target, atol=1e-9)
    # The foot keeps its world orientation (a planted foot does not tilt with the shin).
    rest = rest_rotations(sk)
    w1 = world_rotations_of_poses(g[:, chain[2]], rest[chain[2]])
    w2 = world_rotations_of_poses(g2[:, chain[2]], rest[chain[2]])
    assert tf.quat_angle(w1, w2).max() < 1e-9
    # Bone lengths (heads of consecutive joints) stay; channels off the chain are untouched.
    for j, k in ((chain[0], chain[1]), (chain[1], chain[2]), (chain[2], sk.index("Toe"))):
        np.testing.assert_allclose(np.linalg.norm(g2[:, k, :3, 3] - g2[:, j, :3, 3], axis=1),
                                   np.linalg.norm(g[:, k, :3, 3] - g[:, j, :3, 3], axis=1), rtol=1e-9)
    others = [j for j in range(sk.n_joints) if j not in chain]
    np.testing.assert_array_equal(out.rotations[:, others], m.rotations[:, others])
    np.testing.assert_array_equal(out.locations, m.locations)
    assert np.shares_memory(out.locations, m.locations) or np.array_equal(out.locations, m.locations)
    # The source is not changed.
    np.testing.assert_array_equal(m.rotations, smooth_motion(sk, n=90, fps=30.0, seed=3).rotations)


def test_solving_for_where_the_ankle_already_is_changes_nothing():
    sk = leg_skeleton(seed=8)
    m = smooth_motion(sk, n=40, fps=30.0, seed=4)
    chain = [sk.index(n) for n in ("Thigh", "Shin", "Foot")]
    here = fk.local2global(sk, m.rotations, m.locations, m.scales, joints=[chain[2]])[:, 0, :3, 3]
    out, _ = solve_chain(m, chain, here, max_reach=10.0)
    angle = tf.quat_angle(out.rotations[:, chain], m.rotations[:, chain])
    assert angle.max() < 1e-7


def test_chain_extension_is_the_largest_hip_to_ankle_distance():
    sk = leg_skeleton()
    m = smooth_motion(sk, n=60, seed=1)
    chain = [sk.index(n) for n in ("Thigh", "Shin", "Foot")]
    p = fk.local2global(sk, m.rotations, m.locations, m.scales)[..., :3, 3]
    assert chain_extension(m, chain) == pytest.approx(np.linalg.norm(p[:, chain[2]] - p[:, chain[0]], axis=1).max())


def test_bad_keep_end():
    sk = leg_skeleton()
    m = smooth_motion(sk, n=5)
    with pytest.raises(ValueError, match="keep_end"):
        solve_chain(m, [1, 2, 3], np.zeros((5, 3)), keep_end="nope")
