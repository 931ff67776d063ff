"""core.retarget: one motion played by a skeleton with the same names and other rests."""
import numpy as np

from addon.core import Motion, Skeleton, fk
from addon.core.retarget import onto_skeleton
from tests.core.skeletons import IDENTITY_Q, qx, qz


def pelvis_under_reference(pelvis_offset):
    """A static 'Reference' at the origin, 'Hips' at ``pelvis_offset`` from it, a 'Foot' 0.9 below."""
    rest = np.tile(np.eye(4), (3, 1, 1))
    rest[1, :3, 3] = pelvis_offset
    rest[2, :3, 3] = (0.0, 0.0, -0.9)
    return Skeleton(["Reference", "Hips", "Foot"], [-1, 0, 1], rest)


def test_a_located_joint_plays_where_its_own_skeleton_plays_it():
    """Two takes of one skeleton whose pelvis OFFSET differs (1.0 m up against 1.3 m up, 0.2 m aside): the
    pelvis's position is what B plays (carried relative to B's rest it would be 0.36 m off); the foot
    hangs 0.9 m below it on both."""
    b_sk, a_sk = pelvis_under_reference((0.2, 0.0, 1.3)), pelvis_under_reference((0.0, 0.0, 1.0))
    n = 5
    rot = np.tile(IDENTITY_Q, (n, 3, 1))
    rot[:, 1] = qz(np.linspace(0.0, 1.0, n))
    rot[:, 2] = qx(np.linspace(0.0, 0.5, n))
    loc = np.zeros((n, 3, 3))
    loc[:, 1] = np.array([[0.1 * k, 2.0, 0.05 * k] for k in range(n)])
    b = Motion(b_sk, 30.0, rot, loc)
    on_a = onto_skeleton(b, a_sk)
    p = lambda m: fk.joint_positions(fk.local2global(m.skeleton, m.rotations, m.locations, m.scales))
    np.testing.assert_allclose(p(on_a)[:, :2], p(b)[:, :2], atol=1e-12)
    np.testing.assert_allclose(p(on_a)[:, 2], p(b)[:, 2], atol=1e-12)       # same rest bone below: same foot
    np.testing.assert_allclose(p(on_a)[:, 1], loc[:, 1] + (0.2, 0.0, 1.3), atol=1e-12)


def test_unlocated_joints_keep_their_own_skeletons_offsets():
    """A joint with zero location channels keeps the target's rest offset (its bone length)."""
    b_sk, a_sk = pelvis_under_reference((0.0, 0.0, 1.0)), pelvis_under_reference((0.0, 0.0, 1.0))
    rest = np.array(b_sk.rest_local2parent)
    rest[2, :3, 3] = (0.0, 0.0, -1.2)
    b = Motion(Skeleton(b_sk.names, b_sk.parents, rest), 30.0, np.tile(IDENTITY_Q, (2, 3, 1)), np.zeros((2, 3, 3)))
    on_a = onto_skeleton(b, a_sk)
    g = fk.local2global(a_sk, on_a.rotations, on_a.locations, on_a.scales)
    np.testing.assert_allclose(g[:, 2, :3, 3], [[0.0, 0.0, 0.1]] * 2, atol=1e-12)    # A's 0.9 m, not B's 1.2
