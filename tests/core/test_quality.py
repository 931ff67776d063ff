"""core.quality on hand-made trajectories: contacts, foot slide, steps, sign flips."""
import numpy as np

from addon.core import Skeleton, quality

UP = np.array([0.0, 0.0, 1.0])


def body(n, foot_x, foot_z):
    """(n, 3, 3) positions of a head (z = 1.7), a hip (z = 1) and a foot moving as given."""
    p = np.zeros((n, 3, 3))
    p[:, 0] = (0, 0, 1.7)
    p[:, 1] = (0, 0, 1.0)
    p[:, 2, 0], p[:, 2, 2] = foot_x, foot_z
    return p


def test_a_planted_foot_sliding_10_cm_per_second():
    n, fps = 101, 100.0
    t = np.arange(n) / fps
    p = body(n, 0.10 * t, np.zeros(n))            # on the ground, 0.1 m/s
    assert abs(quality.foot_slide(p, [2], fps, UP) - 10.0) < 1e-9     # cm/s


def test_a_foot_in_the_air_or_moving_fast_is_not_in_contact():
    n, fps = 101, 100.0
    t = np.arange(n) / fps
    lifted = body(n, np.zeros(n), np.full(n, 0.3))             # 30 cm up: far above 4% of the body's height
    lifted[:50, 2, 2] = 0.0                                     # on the ground for the first half
    c = quality.contacts(lifted, [2], fps, UP, quality.body_height(lifted, UP))
    assert c[:49, 0].all() and not c[51:, 0].any()
    fast = body(n, 1.0 * t, np.zeros(n))                        # 1 m/s along the ground: 0.59 heights/s
    assert not quality.contacts(fast, [2], fps, UP, 1.7).any() and quality.foot_slide(fast, [2], fps, UP) == 0.0


def test_feet_are_the_lowest_end_effectors():
    sk = Skeleton(["Hips", "Head", "Foot"], [-1, 0, 0], np.tile(np.eye(4), (3, 1, 1)))
    p = np.array([[[0, 0, 1.0], [0, 0, 1.7], [0, 0, 0.05]]])
    assert quality.find_feet(sk, p, UP) == [2]


def test_steps_and_sign_flips():
    p = np.zeros((4, 1, 3))
    p[:, 0, 0] = [0.0, 0.01, 0.03, 0.06]
    np.testing.assert_allclose(quality.steps(p)[:, 0], [0, 0.01, 0.02, 0.03])
    np.testing.assert_allclose(quality.velocity_steps(p)[:, 0], [0, 0, 0.01, 0.01])
    q = np.array([[1, 0, 0, 0], [0.9, 0.1, 0, 0], [-0.9, -0.1, 0, 0], [-1, 0, 0, 0]], float)[:, None]
    assert quality.sign_flips(q) == 1
