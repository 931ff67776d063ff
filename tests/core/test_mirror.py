"""Mirroring a whole motion, checked through FK: reflected world positions, hand-computed rotations,
mirroring twice, and the rest pose on rests that are not symmetric."""
import math

import numpy as np
import pytest

from addon.core import Motion, Skeleton, fk
from addon.core import transforms as tf
from addon.core.mirror import mirror_motion, partner_ids, rest_asymmetry

from .skeletons import qx, qz, smooth_motion

S = np.diag([-1.0, 1.0, 1.0])
PAIRS = {"LeftUpLeg": "RightUpLeg", "LeftLeg": "RightLeg", "LeftArm": "RightArm", "LeftHand": "RightHand"}
PARENTS = {"Hips": None, "LeftUpLeg": "Hips", "LeftLeg": "LeftUpLeg", "RightUpLeg": "Hips", "RightLeg": "RightUpLeg",
           "Spine": "Hips", "Head": "Spine", "LeftArm": "Spine", "LeftHand": "LeftArm",
           "RightArm": "Spine", "RightHand": "RightArm"}
HEADS = {"Hips": (0, 0, 1), "LeftUpLeg": (0.1, 0, 0.95), "LeftLeg": (0.1, 0.01, 0.5), "Spine": (0, 0, 1.1),
         "Head": (0, 0.02, 1.6), "LeftArm": (0.2, 0, 1.45), "LeftHand": (0.5, 0.03, 1.4)}


def symmetric_humanoid(seed=1, identity_rest=False):
    """Left joints with random rest rotations R, right joints S R S, centre joints turned about X only."""
    rng = np.random.default_rng(seed)
    rest = {}
    for name, head in HEADS.items():
        if identity_rest:
            r = np.eye(3)
        elif name in PAIRS:
            q = rng.normal(size=4)
            r = tf.quat_to_matrix(q / np.linalg.norm(q))
        else:
            a = rng.uniform(-1, 1)
            r = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
        rest[name] = (r, np.array(head, float))
        if name in PAIRS:
            rest[PAIRS[name]] = (S @ r @ S, S @ np.array(head, float))
    names = list(PARENTS)
    m = np.tile(np.eye(4), (len(names), 1, 1))
    for i, n in enumerate(names):
        m[i, :3, :3], m[i, :3, 3] = rest[n]
    return Skeleton.from_rest_global(names, [PARENTS[n] for n in names], m)


def moving(sk, seed=2):
    m = smooth_motion(sk, n=50, fps=30.0, seed=seed)
    loc = np.array(m.locations)
    loc[:, sk.index("Hips")] += [0.3, 0.1, 0.05]         # off the symmetry plane
    loc[:, sk.index("LeftHand")] = np.linspace(0, 0.05, 50)[:, None] * [1, 2, 3]   # a located child
    return Motion(sk, m.fps, m.rotations, loc, m.scales)


def positions(m):
    return fk.local2global(m.skeleton, m.rotations, m.locations, m.scales)[..., :3, 3]


def test_every_joint_is_where_its_partner_was_reflected():
    sk = symmetric_humanoid()
    m = moving(sk)
    out = mirror_motion(m, PAIRS)
    partners = partner_ids(sk, PAIRS)
    np.testing.assert_allclose(positions(out), positions(m)[:, partners] @ S, atol=1e-9)
    g, g2 = (fk.local2global(sk, x.rotations, x.locations, x.scales)[..., :3, :3] for x in (m, out))
    np.testing.assert_allclose(g2, S @ g[:, partners] @ S, atol=1e-9)      # orientations reflected too


def test_mirroring_twice_gives_the_motion_back():
    sk = symmetric_humanoid(seed=3)
    m = moving(sk, seed=4)
    back = mirror_motion(mirror_motion(m, PAIRS), PAIRS)
    assert tf.quat_angle(back.rotations, m.rotations).max() < 1e-9
    np.testing.assert_allclose(back.locations, m.locations, atol=1e-9)


def test_hand_computed_arm_rotations():
    """Identity rests: the left arm turned +30 degrees about Z (in front of the body) mirrors to the
    right arm turned -30 degrees about Z; a turn about X (the plane's normal) stays a turn about X."""
    sk = symmetric_humanoid(identity_rest=True)
    rot = np.tile([1.0, 0, 0, 0], (2, sk.n_joints, 1))
    rot[0, sk.index("LeftArm")] = qz(math.radians(30))
    rot[1, sk.index("LeftArm")] = qx(math.radians(40))
    out = mirror_motion(Motion(sk, 30.0, rot), PAIRS)
    np.testing.assert_allclose(out.rotations[0, sk.index("RightArm")], qz(math.radians(-30)), atol=1e-12)
    np.testing.assert_allclose(out.rotations[1, sk.index("RightArm")], qx(math.radians(40)), atol=1e-12)
    np.testing.assert_allclose(out.rotations[:, sk.index("LeftArm")], np.tile([1.0, 0, 0, 0], (2, 1)), atol=1e-12)


def test_a_root_moving_sideways_mirrors_to_the_other_side():
    sk = symmetric_humanoid(identity_rest=True)
    loc = np.zeros((3, sk.n_joints, 3))
    loc[:, 0] = [[0.5, 1.0, 0.0], [0.6, 1.1, 0.1], [0.7, 1.2, 0.2]]
    out = mirror_motion(Motion(sk, 30.0, np.tile([1.0, 0, 0, 0], (3, sk.n_joints, 1)), loc), PAIRS)
    np.testing.assert_allclose(out.locations[:, 0], loc[:, 0] * [-1, 1, 1], atol=1e-12)


def test_an_asymmetric_rest_keeps_the_rest_pose_and_is_named():
    sk = symmetric_humanoid(seed=5)
    rest = sk.rest_global.copy()
    j = sk.index("RightHand")
    rest[j, :3, :3] = rest[j, :3, :3] @ tf.quat_to_matrix(qz(0.3))        # one hand rolled off
    asym = Skeleton.from_rest_global(list(sk.names), [PARENTS[n] for n in sk.names], rest)
    assert set(rest_asymmetry(asym, PAIRS)) == {"LeftHand", "RightHand"}
    assert rest_asymmetry(sk, PAIRS) == {}
    still = Motion(asym, 30.0, np.tile([1.0, 0, 0, 0], (4, asym.n_joints, 1)))
    out = mirror_motion(still, PAIRS)
    assert tf.quat_angle(out.rotations, still.rotations).max() < 1e-9


@pytest.mark.parametrize("axis", ["y", "z"])
def test_other_axes_mirror_twice_to_the_motion(axis):
    """The rig is not symmetric about Y = 0 or Z = 0: each joint's motion from its rest is reflected
    onto its own rest (no pairs: every joint is its own partner), and twice gives it back."""
    sk = symmetric_humanoid(identity_rest=True)
    m = moving(sk, seed=6)
    once = mirror_motion(m, {}, axis)
    assert tf.quat_angle(once.rotations, m.rotations).max() > 0.1
    back = mirror_motion(once, {}, axis)
    assert tf.quat_angle(back.rotations, m.rotations).max() < 1e-9
    np.testing.assert_allclose(back.locations, m.locations, atol=1e-9)


def test_the_input_is_not_changed():
    sk = symmetric_humanoid()
    m = moving(sk)
    before = (m.rotations.copy(), m.locations.copy())
    mirror_motion(m, PAIRS)
    np.testing.assert_array_equal(m.rotations, before[0])
    np.testing.assert_array_equal(m.locations, before[1])
