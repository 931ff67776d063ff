"""Foot locking on a generated walk whose stance feet skate, checked through FK: pins held to 1 mm,
the rest of the body untouched, knees bending their way, no pops, the slide gone."""
import numpy as np
import pytest

from addon.core import Motion, Skeleton, fk
from addon.core.contacts import Contacts, detect
from addon.core.edits.footlock import find_leg, footlock, pin_offsets
from addon.core.quality import foot_slide

UP = np.array([0.0, 0.0, 1.0])
NAMES = ["Hips", "LStub", "LThigh", "LShin", "LFoot", "LToe", "RStub", "RThigh", "RShin", "RFoot", "RToe",
         "Spine", "Head"]
PARENTS = [None, "Hips", "LStub", "LThigh", "LShin", "LFoot", "Hips", "RStub", "RThigh", "RShin", "RFoot",
           "Hips", "Spine"]


def biped(scale=1.0):
    """A Z-up biped facing -Y with hip stubs (as CMU's LHipJoint), identity rest orientations."""
    heads = {"Hips": (0, 0, 1.0), "Spine": (0, 0, 1.1), "Head": (0, 0, 1.6)}
    for side, x in (("L", 1), ("R", -1)):
        heads.update({side + "Stub": (0.04 * x, 0, 0.98), side + "Thigh": (0.1 * x, 0, 0.95),
                      side + "Shin": (0.1 * x, 0, 0.5), side + "Foot": (0.1 * x, 0, 0.08),
                      side + "Toe": (0.1 * x, -0.12, 0.0)})
    rest = np.tile(np.eye(4), (len(NAMES), 1, 1))
    rest[:, :3, 3] = np.array([heads[n] for n in NAMES]) * scale
    return Skeleton.from_rest_global(NAMES, PARENTS, rest)


def qx(a):
    a = np.asarray(a, float)
    return np.stack([np.cos(a / 2), np.sin(a / 2), 0 * a, 0 * a], -1)


def skating_walk(sk, seconds=3.0, fps=30.0, skate=1.25, scale=1.0):
    """Thighs swing about X, knees bend in swing, the hips travel forward ``skate`` times faster than
    the stance legs sweep back: every stance foot slides forward."""
    t = np.arange(int(seconds * fps)) / fps
    w, amp = 2 * np.pi * 0.9, 0.35
    rot = np.tile([1.0, 0, 0, 0], (len(t), sk.n_joints, 1))
    for side, phase in (("L", 0.0), ("R", np.pi)):
        rot[:, sk.index(side + "Thigh")] = qx(-amp * np.sin(w * t + phase))
        rot[:, sk.index(side + "Shin")] = qx(0.9 * np.maximum(0.0, np.cos(w * t + phase)) + 0.05)
    rot[:, sk.index("Spine")] = qx(0.05 * np.sin(2 * w * t))
    loc = np.zeros((len(t), sk.n_joints, 3))
    loc[:, 0, 1] = -skate * 0.87 * amp * w * t * scale
    return Motion(sk, fps, rot, loc)


def positions(m):
    return fk.joint_positions(fk.local2global(m.skeleton, m.rotations, m.locations, m.scales))


@pytest.fixture(scope="module")
def walk():
    sk = biped()
    m = skating_walk(sk)
    c = detect(sk, positions(m), m.fps, UP)
    return sk, m, c


def test_the_generated_walk_skates(walk):
    sk, m, c = walk
    assert [sk.names[f] for f in c.feet] == ["LToe", "RToe"]
    assert all(len(spans) >= 2 for spans in c.spans)
    assert foot_slide(positions(m), m.fps, UP, c) > 0.05      # m/s: the stance feet slide


def test_legs_skip_the_hip_stubs(walk):
    sk, m, c = walk
    legs = [find_leg(sk, positions(m)[0], UP, f) for f in c.feet]
    assert [[sk.names[j] for j in leg.chain] for leg in legs] == [["LThigh", "LShin", "LFoot"],
                                                                   ["RThigh", "RShin", "RFoot"]]


@pytest.mark.parametrize("lock", ["toe", "ankle"])
def test_pins_hold_within_a_millimetre(walk, lock):
    sk, m, c = walk
    out, report = footlock(m, c, UP, lock=lock)
    p = positions(out)
    for k, foot in enumerate(c.feet):
        joint = foot if lock == "toe" else sk.parents[foot]
        for first, last in c.spans[k]:
            drift = np.linalg.norm(p[first:last + 1, joint] - p[first, joint], axis=-1).max()
            assert drift <= 1e-3, (sk.names[foot], first, last, drift)
    assert report.unreached_frames == 0


def test_only_the_legs_change_and_the_slide_drops(walk):
    sk, m, c = walk
    out, report = footlock(m, c, UP)
    legs = {sk.index(n) for n in ("LThigh", "LShin", "LFoot", "RThigh", "RShin", "RFoot")}
    others = [j for j in range(sk.n_joints) if j not in legs]
    np.testing.assert_array_equal(out.rotations[:, others], m.rotations[:, others])
    if report.pelvis_drop == 0:
        np.testing.assert_array_equal(out.locations, m.locations)
    def slide(p):   # mean ground-plane displacement per frame between consecutive frames of a span
        steps = [np.linalg.norm(np.diff(p[a:b + 1, foot, :2], axis=0), axis=-1)
                 for k, foot in enumerate(c.feet) for a, b in c.spans[k]]
        return float(np.concatenate(steps).mean())
    assert slide(positions(out)) <= 0.2 * slide(positions(m)), (slide(positions(m)), slide(positions(out)))
    assert foot_slide(positions(out), m.fps, UP, c) < foot_slide(positions(m), m.fps, UP, c)


def test_knees_bend_the_source_way_and_nothing_pops(walk):
    sk, m, c = walk
    out, _ = footlock(m, c, UP)
    p0, p1 = positions(m), positions(out)
    def bend(p, hip, knee, ankle):   # the knee's stand-off from the hip-ankle line, along the walk (-Y)
        u = p[:, ankle] - p[:, hip]
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        off = (p[:, knee] - p[:, hip]) - np.sum((p[:, knee] - p[:, hip]) * u, axis=1, keepdims=True) * u
        return -off[:, 1]
    for side in "LR":
        leg = [sk.index(side + n) for n in ("Thigh", "Shin", "Foot")]
        bent = bend(p0, *leg) > 0.01
        assert (bend(p1, *leg)[bent] > 0).all()
    step0 = np.linalg.norm(np.diff(p0, axis=0), axis=-1)
    step1 = np.linalg.norm(np.diff(p1, axis=0), axis=-1)
    assert (step1 <= 1.5 * step0.max(axis=0) + 1e-3).all()


def test_centimetres_give_the_same_pins():
    sk = biped(scale=100.0)
    m = skating_walk(sk, scale=100.0)
    c = detect(sk, positions(m), m.fps, UP)
    out, _ = footlock(m, c, UP)
    metres = biped()
    m1 = skating_walk(metres)
    out1, _ = footlock(m1, detect(metres, positions(m1), m1.fps, UP), UP)
    np.testing.assert_allclose(positions(out) / 100.0, positions(out1), atol=1e-9)


def test_a_treadmill_moves_the_pins_with_the_belt():
    """An in-place cycle: the stance foot is pinned to the belt, which moves at the ground's velocity."""
    sk = biped()
    m = skating_walk(sk, skate=0.0)         # the hips stay: the stance feet sweep back like on a belt
    c = detect(sk, positions(m), m.fps, UP)
    assert c.ground_speed > 0.3
    out, _ = footlock(m, c, UP)
    p = positions(out)
    for k, foot in enumerate(c.feet):
        for first, last in c.spans[k]:
            t = (np.arange(first, last + 1) - first) / m.fps
            want = p[first, foot] + t[:, None] * c.ground_velocity
            assert np.linalg.norm(p[first:last + 1, foot] - want, axis=-1).max() <= 1e-3


def test_a_pin_out_of_reach_drops_the_pelvis_smoothly():
    """A span held 8 frames past its end while the body walks on: the pelvis drops (reported) as little
    as the pin needs, without a pop, and the pin holds wherever it is reached."""
    sk = biped()
    m = skating_walk(sk)
    c = detect(sk, positions(m), m.fps, UP)
    first, last = c.spans[0][1]
    long = Contacts(c.feet, c.mask, [[(first, last + 8)], []], c.leg_length, c.floor, c.ground_velocity)
    out, report = footlock(m, long, UP, blend=6)
    assert 0.005 < report.pelvis_drop <= 0.15 * 0.9 and report.dropped_frames > 0
    p = positions(out)
    assert np.abs(np.diff(p[:, 0, 2], 2)).max() < 2e-3    # m per frame^2 at 30 fps: the height eases
    off = np.linalg.norm(p[first:last + 9, c.feet[0]] - p[first, c.feet[0]], axis=-1)
    assert (off <= 1e-3).sum() >= len(off) - report.unreached_frames


def test_pin_offsets_by_hand():
    """A foot sliding 1 cm per frame, pinned on frames 2..4, released over 2 frames (smootherstep)."""
    path = np.zeros((9, 3))
    path[:, 0] = 0.01 * np.arange(9)
    off = pin_offsets(path, [(2, 4)], np.zeros(3), fps=30.0, blend=2)
    np.testing.assert_allclose(off[:2], 0)
    np.testing.assert_allclose(off[2:5, 0], [0.0, -0.01, -0.02])
    # smootherstep S(x) = 6x^5 - 15x^4 + 10x^3: S(1/3) = 17/81, S(2/3) = 64/81
    np.testing.assert_allclose(off[5:7, 0], [-0.02 * (1 - 17 / 81), -0.02 * (1 - 64 / 81)])
    np.testing.assert_allclose(off[7:], 0)


def test_bad_lock_and_the_input_unchanged(walk):
    sk, m, c = walk
    before = m.rotations.copy()
    with pytest.raises(ValueError, match="lock"):
        footlock(m, c, UP, lock="heel")
    footlock(m, c, UP)
    np.testing.assert_array_equal(m.rotations, before)


# --------------------------------------------------------------------------- the edit's options and plan

def test_options_parse_and_refuse_bad_values():
    from addon.core.edits.footlock import FootlockOptions, parse_feet, parse_floor
    from addon.core.errors import InputError
    assert parse_feet("auto", "--feet") == () and parse_feet("LToe, RToe", "--feet") == ("LToe", "RToe")
    assert parse_floor("auto", "--floor") is None and parse_floor("-0.25", "--floor") == -0.25
    for text in ("nan", "inf", "-inf"):
        with pytest.raises(InputError, match="finite height"):
            parse_floor(text, "--floor")
    with pytest.raises(InputError, match="at least 0"):
        FootlockOptions(blend=-1.0).validate()
    with pytest.raises(InputError, match="names a bone twice"):
        FootlockOptions(feet=("LToe", "LToe")).validate()
    assert FootlockOptions(blend=0.0, floor=0.1, frame_range=(2.0, 9.0)).validate().lock_point == "toe"


def test_lock_feet_keeps_only_the_spans_inside_the_range_and_pins_them(walk):
    from addon.core.edits.footlock import FootlockOptions, lock_feet
    sk, m, _ = walk
    whole = lock_feet(m, FootlockOptions(), up=UP)
    part = lock_feet(m, FootlockOptions(), up=UP, frames=(20, 60))
    assert sum(map(len, whole.contacts.spans)) > sum(map(len, part.contacts.spans)) > 0
    assert all(20 <= a <= b <= 60 for foot in part.contacts.spans for a, b in foot)
    p = positions(part.motion)
    for leg, spans in zip(part.legs, part.contacts.spans):
        for a, b in spans:
            seg = p[a:b + 1, leg.foot]
            assert np.linalg.norm(seg - seg[0], axis=-1).max() < 1e-3
    np.testing.assert_allclose(part.motion.rotations[:10], m.rotations[:10], atol=1e-12)   # before the range


def test_grown_spans_start_earlier_only_where_the_foot_is_low(walk):
    from addon.core.contacts import CONTACT_HEIGHT
    from addon.core.edits.footlock import GROW_START, grown
    sk, m, c = walk
    g = grown(c, positions(m)[:, c.feet], m.fps, UP)
    h = positions(m)[:, c.feet] @ UP
    for k in range(len(c.feet)):
        assert (g.mask[:, k] >= c.mask[:, k]).all()
        added = g.mask[:, k] & ~c.mask[:, k]
        assert (h[added, k] <= c.floor + CONTACT_HEIGHT * c.leg_length).all()
        for (a0, _), (a1, _) in zip(c.spans[k], g.spans[k]):
            assert a0 - round(GROW_START * m.fps) <= a1 <= a0
