"""Reach on a generated swinging arm, checked through FK: the wrist on the target inside the range, the
source bit for bit outside it and its blends, the arm never stretched past the source's own reach, the
elbow bending its way, no pop at the blends."""
import numpy as np
import pytest

from addon.core import Motion, Skeleton, fk
from addon.core.edits.reach import ReachOptions, arm_chain, reach, target_point, weights
from addon.core.errors import InputError

NAMES = ["Chest", "UpperArm", "ForeArm", "Hand", "Finger"]
PARENTS = [None, "Chest", "UpperArm", "ForeArm", "Hand"]
HEADS = [(0, 0, 1.4), (0.2, 0, 1.4), (0.2, 0, 1.1), (0.2, 0.02, 0.85), (0.2, 0.02, 0.75)]


def qx(a):
    a = np.asarray(a, float)
    return np.stack([np.cos(a / 2), np.sin(a / 2), 0 * a, 0 * a], -1)


@pytest.fixture(scope="module")
def arm():
    rest = np.tile(np.eye(4), (len(NAMES), 1, 1))
    rest[:, :3, 3] = HEADS
    sk = Skeleton.from_rest_global(NAMES, PARENTS, rest)
    t = np.arange(60) / 30.0
    rot = np.tile([1.0, 0, 0, 0], (len(t), sk.n_joints, 1))
    rot[:, sk.index("UpperArm")] = qx(0.4 * np.sin(2 * np.pi * t))          # the arm swings
    rot[:, sk.index("ForeArm")] = qx(-0.3 - 0.2 * np.cos(2 * np.pi * t))    # the elbow stays bent
    loc = np.zeros((len(t), sk.n_joints, 3))
    loc[:, 0, 1] = -0.8 * t                                                 # the body walks along -Y
    return Motion(sk, 30.0, rot, loc)


def heads(m):
    return fk.joint_positions(fk.local2global(m.skeleton, m.rotations, m.locations, m.scales))


def test_weights_by_hand():
    w = weights(30, 10, 20, 4)
    assert np.all(w[10:21] == 1.0) and np.all(w[:7] == 0.0) and np.all(w[24:] == 0.0)
    assert w[8] == pytest.approx(0.5) and w[22] == pytest.approx(0.5)
    assert np.all(np.diff(w[6:11]) > 0)
    assert np.array_equal(weights(5, 1, 2, 0), [0, 1, 1, 0, 0])


def test_the_wrist_lands_on_a_reachable_target_and_the_rest_is_the_source(arm):
    sk = arm.skeleton
    hand = sk.index("Hand")
    p = heads(arm)
    target = p[27, hand] + np.array([0.04, -0.06, 0.1])          # a cup a little ahead of the hand
    w = weights(arm.n_frames, 24, 30, 6)
    out, rep = reach(arm, hand, target, w, 1e-6)
    q = heads(out)
    assert rep.chain == (sk.index("UpperArm"), sk.index("ForeArm"), hand)
    assert np.abs(q[24:31, hand] - target).max() < 1e-6
    assert rep.unreached.sum() == 0 and rep.reached.sum() == 7
    far = w == 0
    assert np.array_equal(out.rotations[far], arm.rotations[far])            # bit for bit outside
    changed = [sk.names[j] for j in range(sk.n_joints) if not np.array_equal(out.rotations[:, j],
                                                                              arm.rotations[:, j])]
    assert changed == ["UpperArm", "ForeArm"]
    assert np.array_equal(out.locations, arm.locations)
    # Segment lengths kept and the elbow on the source's side of the shoulder-wrist line.
    ua, fa = sk.index("UpperArm"), sk.index("ForeArm")
    for pp in (p, q):
        assert np.allclose(np.linalg.norm(pp[:, fa] - pp[:, ua], axis=-1), 0.3)
    side = lambda pp: np.cross(pp[:, fa] - pp[:, ua], pp[:, hand] - pp[:, ua])   # noqa: E731
    assert np.all(np.sum(side(p) * side(q), axis=-1) > 0)
    # No pop: the wrist's per-frame step stays within 1.5x the source's largest.
    step = lambda pp: np.linalg.norm(np.diff(pp[:, hand], axis=0), axis=-1).max()  # noqa: E731
    assert step(q) <= 1.5 * step(p) + 1e-3


def test_an_unreachable_target_is_clamped_at_the_sources_reach_and_reported(arm):
    sk = arm.skeleton
    hand, ua = sk.index("Hand"), sk.index("UpperArm")
    p = heads(arm)
    source_max = np.linalg.norm(p[:, hand] - p[:, ua], axis=-1).max()
    target = p[30, ua] + np.array([0.0, -2.0, 0.0])                 # two metres ahead of the shoulder
    out, rep = reach(arm, hand, target, weights(arm.n_frames, 25, 35, 5), 1e-3)
    q = heads(out)
    assert np.linalg.norm(q[:, hand] - q[:, ua], axis=-1).max() <= source_max + 1e-9
    assert list(np.flatnonzero(rep.unreached)) == list(range(25, 36))
    assert rep.max_reach == pytest.approx(source_max)
    assert rep.miss.max() == pytest.approx(np.linalg.norm(q[25:36, hand] - target, axis=-1).max())
    assert 2.0 - source_max - 1e-9 <= rep.miss[30] < 2.0 - source_max + 0.02 * source_max


def test_a_moving_target_is_followed(arm):
    hand = arm.skeleton.index("Hand")
    p = heads(arm)
    targets = p[:, hand] + np.array([0.02, -0.05, 0.05]) + np.linspace(0, 0.1, arm.n_frames)[:, None]
    out, rep = reach(arm, hand, targets, weights(arm.n_frames, 10, 50, 5), 1e-6)
    assert np.abs(heads(out)[10:51, hand] - targets[10:51]).max() < 1e-6


def test_bad_input():
    rest = np.tile(np.eye(4), (2, 1, 1))
    sk = Skeleton.from_rest_global(["A", "B"], [None, "A"], rest)
    with pytest.raises(InputError, match="no two bones above it"):
        arm_chain(sk, 1)
    for text, message in (("1,2", "three finite numbers"), ("nan,0,0", "three finite numbers"),
                          ("a,b,c", "an object's name or X,Y,Z")):
        with pytest.raises(InputError, match=message):
            target_point(text)
    assert target_point(" 1, 2.5,-3 ") == (1.0, 2.5, -3.0) and target_point("Cup") is None
    with pytest.raises(InputError, match="--bone"):
        ReachOptions(target="Cup").validate()
    with pytest.raises(InputError, match="--target"):
        ReachOptions(bone="Hand").validate()
