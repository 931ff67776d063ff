"""core.quality on hand-made trajectories: foot slide over the contacts, steps, sign flips, Euler jumps."""
import numpy as np
import pytest

from addon.core import Skeleton, contacts, quality

UP = np.array([0.0, 0.0, 1.0])


def body(n, foot_x, foot_z):
    """(n, 3, 3) positions of a hip (z = 1), a head (z = 1.7) and a foot moving as given."""
    p = np.zeros((n, 3, 3))
    p[:, 0] = (0, 0, 1.0)
    p[:, 1] = (0, 0, 1.7)
    p[:, 2, 0], p[:, 2, 2] = foot_x, foot_z
    return p


SK = Skeleton(["Hips", "Head", "Foot"], [-1, 0, 0], np.tile(np.eye(4), (3, 1, 1)))


def test_a_planted_foot_sliding_10_cm_per_second():
    n, fps = 101, 100.0
    t = np.arange(n) / fps
    p = body(n, 0.10 * t, np.zeros(n))            # on the ground, 0.1 m/s
    c = contacts.detect(SK, p, fps, UP)
    assert c.mask.all() and c.leg_length == 1.0    # the hip 1 m above the foot
    assert abs(quality.foot_slide(p, fps, UP, c) - 0.10) < 1e-9     # m/s: the positions' units


def test_a_foot_in_the_air_or_moving_fast_is_not_in_contact():
    n, fps = 101, 100.0
    t = np.arange(n) / fps
    lifted = body(n, np.zeros(n), np.full(n, 0.3))             # 30 cm up: far above 8% of the leg
    lifted[:50, 2, 2] = 0.0                                     # on the ground for the first half
    c = contacts.detect(SK, lifted, fps, UP)
    assert c.mask[:49, 0].all() and not c.mask[51:, 0].any() and c.spans == [[(0, 49)]]
    fast = body(n, 1.0 * t, np.zeros(n))                        # 1 m/s along the ground: 1 leg length per second
    fast[:, :2, 0] += 1.0 * t[:, None]                          # the body goes with it (on still ground, sliding)
    c = contacts.detect(SK, fast, fps, UP)
    assert not c.mask.any() and quality.foot_slide(fast, fps, UP, c) == 0.0


def test_feet_are_the_lowest_end_effectors():
    p = np.array([[[0, 0, 1.0], [0, 0, 1.7], [0, 0, 0.05]]])        # hips, head, foot
    assert contacts.find_feet(SK, p, UP) == [2]


def test_euler_jumps_count_steps_of_more_than_half_a_turn_per_curve():
    a = np.radians([[0.0, 10.0], [10.0, 200.0], [-175.0, 200.0], [-175.0, 20.0], [-175.0, 19.0]])
    # 10 -> 200 (190 degrees) and 10 -> -175 (185) count; 200 -> 20 (exactly 180) does not.
    assert quality.euler_jumps(a) == 2
    assert quality.euler_jumps(a[:1]) == 0


def test_steps_and_sign_flips():
    p = np.zeros((4, 1, 3))
    p[:, 0, 0] = [0.0, 0.01, 0.03, 0.06]
    np.testing.assert_allclose(quality.steps(p)[:, 0], [0, 0.01, 0.02, 0.03])
    np.testing.assert_allclose(quality.velocity_steps(p)[:, 0], [0, 0, 0.01, 0.01])
    q = np.array([[1, 0, 0, 0], [0.9, 0.1, 0, 0], [-0.9, -0.1, 0, 0], [-1, 0, 0, 0]], float)[:, None]
    assert quality.sign_flips(q) == 1


def test_worst_slide_is_the_farthest_pair_of_planted_frames_relative_to_the_ground():
    """A foot stands 10 frames, skates 0.3 m along x over 5 frames, stands 10: the slide is 0.3 m over
    frames 10-15, not the whole span; on a belt moving 1 m/s the same foot carried by the belt
    (x = t) has slid nothing, and one standing still in the world has slid the belt's travel."""
    from addon.core.quality import worst_slide
    fps, up = 30.0, np.array([0.0, 0.0, 1.0])
    x = np.concatenate([np.zeros(10), np.linspace(0.0, 0.3, 6), np.full(10, 0.3)])
    p = np.zeros((len(x), 1, 3))
    p[:, 0, 0] = x
    planted = np.ones((len(x), 1), bool)
    s = worst_slide(p, fps, up, [0], planted, np.zeros(3))
    assert (s.foot, s.first, s.last) == (0, 10, 15)
    assert s.distance == pytest.approx(0.3)
    t = np.arange(30) / fps
    belt = np.zeros((30, 1, 3))
    belt[:, 0, 0] = t                                    # carried at 1 m/s
    assert worst_slide(belt, fps, up, [0], np.ones((30, 1), bool), np.array([1.0, 0, 0])).distance == \
        pytest.approx(0.0, abs=1e-9)
    still = np.zeros((30, 1, 3))
    s = worst_slide(still, fps, up, [0], np.ones((30, 1), bool), np.array([1.0, 0, 0]))
    # A steady drift: the shortest pair of frames within 95 % of the whole travel (29 frames, 0.967 m).
    assert (s.last - s.first, s.distance) == (28, pytest.approx(28 / fps))
    assert worst_slide(p, fps, up, [0], np.zeros((len(x), 1), bool), np.zeros(3)) is None
