"""core.contacts on hand-made walks with known answers: a foot planted from 1/3 s to 1 s (frames 10-30
at 30 fps) then swinging, the same walk on a treadmill, in centimetres, at 30 and 120 fps."""
import numpy as np
import pytest

from addon.core import Skeleton, contacts, quality

UP = np.array([0.0, 0.0, 1.0])
SPEED = 1.0            # m/s: the body's walking speed; a step is 1 m, stance 2/3 s, swing 1/3 s
STANCE, PERIOD = 2.0 / 3.0, 1.0


def skeleton():
    """Hips (the body's root), a head and two legs of two bones (leg length: 0.5 + 0.5 m)."""
    names = ["Hips", "Head", "LKnee", "LFoot", "RKnee", "RFoot"]
    return Skeleton(names, [-1, 0, 0, 2, 0, 4], np.tile(np.eye(4), (6, 1, 1)))


def foot_path(t, shift, slide):
    """(x, z) of a foot whose stance starts at ``shift`` s (mod the period): on the ground and drifting
    forward at ``slide`` m/s in stance, then a swing of constant forward speed lifted 20 cm."""
    phase = np.mod(t - shift, PERIOD)
    cycle = np.floor((t - shift) / PERIOD)
    start = cycle * SPEED * PERIOD + shift * SPEED                 # where this cycle's stance begins
    stance = phase < STANCE
    s = np.clip((phase - STANCE) / (PERIOD - STANCE), 0, 1)        # swing progress 0..1
    end_of_stance = start + slide * STANCE
    x = np.where(stance, start + slide * phase, end_of_stance + s * (start + SPEED * PERIOD - end_of_stance))
    z = np.where(stance, 0.0, 0.2 * np.sin(np.pi * s))
    return x, z


def walk(fps, seconds=2.0, slide=0.0, treadmill=False, scale=1.0):
    """(F, 6, 3) positions: the left foot planted from 1/3 s to 1 s (and from 4/3 s to 2 s), the right
    half a period later; the body travels at SPEED (or stays put on a treadmill moving back at SPEED)."""
    t = np.arange(int(round(seconds * fps)) + 1) / fps
    p = np.zeros((len(t), 6, 3))
    hips = SPEED * t
    p[:, 0] = np.stack([hips, np.zeros_like(t), np.full_like(t, 1.0)], -1)
    p[:, 1] = p[:, 0] + (0, 0, 0.7)
    for foot, shift, side in ((3, 1.0 / 3.0, 0.1), (5, 1.0 / 3.0 + 0.5, -0.1)):
        x, z = foot_path(t, shift, slide)
        p[:, foot] = np.stack([x, np.full_like(t, side), z], -1)
        p[:, foot - 1] = 0.5 * (p[:, 0] + p[:, foot]) + (0.05, 0, 0)      # the knee, a little forward
    if treadmill:
        p[..., 0] -= hips[:, None]
    return p * scale


def span_times(c, fps):
    return [[(first / fps, last / fps) for first, last in spans] for spans in c.spans]


def test_a_foot_planted_from_frame_10_to_30_then_swinging_has_that_span():
    c = contacts.detect(skeleton(), walk(30.0), 30.0, UP)
    assert c.feet == [3, 5]
    assert 1.0 <= c.leg_length <= 1.3         # hips 1 m up, the feet up to 0.67 m behind or ahead in the first pose
    left = c.spans[0]
    # Frames 10 and 30 touch the swing on one side (central differences): the span is 11..29.
    assert (11, 29) in left and all(s[0] >= 40 for s in left if s != (11, 29))
    assert not c.mask[31:40, 0].any()                         # in the air
    assert c.ground_speed == 0.0                              # the body travels: the ground is still
    np.testing.assert_array_equal(c.mask[:, 0], contacts.spans_mask([left], len(c.mask), 1)[:, 0])


def test_the_same_walk_on_a_treadmill_has_the_same_contacts():
    """In place: the body stays, a planted foot moves back at walking speed (1 m/s, twice the contact speed)."""
    travelling = contacts.detect(skeleton(), walk(30.0), 30.0, UP)
    in_place = contacts.detect(skeleton(), walk(30.0, treadmill=True), 30.0, UP)
    assert in_place.spans == travelling.spans
    np.testing.assert_allclose(in_place.ground_velocity, (-SPEED, 0, 0), atol=1e-9)
    assert quality.foot_slide(walk(30.0, treadmill=True), 30.0, UP, in_place) == pytest.approx(0.0, abs=1e-9)


def test_world_speed_alone_finds_no_contact_on_the_treadmill():
    """The reason for the ground's velocity: measured against still ground, a planted foot is never slow
    (only a frame where the central difference straddles the swing's end and the stance's start)."""
    p = walk(30.0, treadmill=True)
    v = contacts.ground_velocities(p[:, [3, 5]], 30.0, UP)
    low = p[:, [3, 5], 2] <= 0.08
    world_slow = low & (np.linalg.norm(v, axis=-1) <= contacts.CONTACT_SPEED)
    in_place = contacts.detect(skeleton(), p, 30.0, UP)
    assert world_slow.sum() <= 4 and in_place.mask.sum() >= 60


def test_centimetres_give_the_same_contacts_and_a_slide_100_times_larger():
    metres = contacts.detect(skeleton(), walk(30.0, slide=0.05), 30.0, UP)
    cm = contacts.detect(skeleton(), walk(30.0, slide=0.05, scale=100.0), 30.0, UP)
    assert cm.spans == metres.spans and cm.leg_length == pytest.approx(100 * metres.leg_length)
    m_slide = quality.foot_slide(walk(30.0, slide=0.05), 30.0, UP, metres)
    cm_slide = quality.foot_slide(walk(30.0, slide=0.05, scale=100.0), 30.0, UP, cm)
    assert m_slide == pytest.approx(0.05, rel=1e-9) and cm_slide == pytest.approx(5.0, rel=1e-9)
    assert cm_slide / cm.leg_length == pytest.approx(m_slide / metres.leg_length, rel=1e-12)


def test_30_and_120_fps_give_the_same_contact_times_and_the_same_slide():
    c30 = contacts.detect(skeleton(), walk(30.0, slide=0.05), 30.0, UP)
    c120 = contacts.detect(skeleton(), walk(120.0, slide=0.05), 120.0, UP)
    for foot30, foot120 in zip(span_times(c30, 30.0), span_times(c120, 120.0)):
        assert len(foot30) == len(foot120)
        np.testing.assert_allclose(foot30, foot120, atol=1.0 / 30.0)
    assert quality.foot_slide(walk(120.0, slide=0.05), 120.0, UP, c120) == pytest.approx(0.05, rel=1e-9)
    assert quality.foot_slide(walk(30.0, slide=0.05), 30.0, UP, c30) == pytest.approx(0.05, rel=1e-9)


def test_a_slow_common_drift_on_still_ground_is_sliding_not_a_moving_ground():
    c = contacts.detect(skeleton(), walk(30.0, slide=0.2), 30.0, UP)
    assert c.ground_speed == 0.0 and (11, 29) in c.spans[0]


def test_spans_shorter_than_the_minimum_are_dropped():
    mask = np.array([0, 1, 1, 1, 0, 1, 0, 0, 1, 1], bool)
    assert contacts.contact_spans(mask, 1) == [(1, 3), (5, 5), (8, 9)]
    assert contacts.contact_spans(mask, 2) == [(1, 3), (8, 9)]
    assert contacts.contact_spans(np.zeros(4, bool), 1) == []
