"""Transition on core Motions: timing, alignment, inertialization, crossfade, the cut search.

Oracles: a hand-built walker whose root moves along a straight line at a known speed
and heading, with a leg swinging as sin(2 pi t / period): where it is, where it faces
and which frames are in phase are all known in closed form.
"""
import math

import numpy as np
import pytest

from addon.core import Motion, Skeleton
from addon.core import transforms as tf
from addon.core.edits import transition as tr
from addon.core.errors import InputError
from tests.core.skeletons import IDENTITY_Q, qx, qz

FPS = 30.0


def walker_skeleton():
    """Hips at 1 m (root, local location), a leg down to the ground, a head up."""
    rest = np.tile(np.eye(4), (4, 1, 1))
    rest[0, :3, 3] = (0, 0, 1.0)          # Hips in skeleton space
    rest[1, :3, 3] = (0.1, 0, 0)          # Leg at the hip joint
    rest[2, :3, 3] = (0, 0, -1.0)         # Foot, 1 m below the hip joint
    rest[3, :3, 3] = (0, 0, 0.6)          # Head
    return Skeleton(["Hips", "Leg", "Foot", "Head"], [-1, 0, 1, 0], rest)


def walker(n=90, speed=1.2, heading=0.0, start=(0.0, 0.0), period=1.0, phase=0.0, sk=None):
    """The root walks ``speed`` m/s along its heading (0 = facing -Y, Blender's forward), the
    leg swings 0.4 rad * sin(2 pi t / period + phase)."""
    sk = sk or walker_skeleton()
    t = np.arange(n) / FPS
    rot = np.tile(IDENTITY_Q, (n, 4, 1))
    rot[:, 0] = qz(heading)
    rot[:, 1] = qx(0.4 * np.sin(2 * np.pi * t / period + phase))
    loc = np.zeros((n, 4, 3))
    # The root's location is in its rest axes (identity): the skeleton-space offset from rest.
    direction = np.array([math.sin(heading), -math.cos(heading), 0.0])   # Rz(heading) @ (0, -1, 0)
    loc[:, 0] = np.array([start[0], start[1], 0.0]) + (speed * t)[:, None] * direction
    return Motion(sk, FPS, rot, loc)


def root_position(m, k):
    return m.skeleton.rest_global[0, :3, 3] + m.locations[k, 0]


def test_quintic_decay_starts_at_the_offset_and_ends_at_rest():
    x0, v0 = np.array([0.3, -0.2]), np.array([1.5, 0.4])
    x = tr.quintic_decay(x0, v0, n=40, blend=12, fps=FPS)
    np.testing.assert_allclose(x[0], x0)
    assert np.all(x[12:] == 0.0)                                             # exactly zero from the blend on
    np.testing.assert_allclose(x[11], 0.0, atol=2e-4)                        # and already flat before it
    fine = tr.quintic_decay(x0, v0, n=4000, blend=1200, fps=3000.0)          # the same 0.4 s, finely sampled
    np.testing.assert_allclose((fine[1] - fine[0]) * 3000.0, v0, rtol=1e-2)  # starts at velocity v0 (+ a0 dt / 2)
    np.testing.assert_allclose((fine[1199] - fine[1198]) * 3000.0, 0.0, atol=1e-6)   # ends at rest
    assert tr.quintic_decay(x0, v0, n=5, blend=0, fps=FPS).tolist() == [[0.0, 0.0]] * 5


def test_output_timing_and_inertialized_tail_equals_b():
    a, b = walker(60), walker(80, phase=0.5)
    cut = tr.Cut(40, 10)
    out = tr.transition(a, b, cut, blend=6)
    assert out.n_frames == 40 + (80 - 10)                 # cut_a + (n_b - cut_b)
    np.testing.assert_array_equal(out.rotations[:40], a.rotations[:40])
    np.testing.assert_array_equal(out.locations[:40], a.locations[:40])
    # At the cut the output is A's pose (the offset is the whole difference) ...
    np.testing.assert_allclose(tf.quat_angle(out.rotations[40], a.rotations[40]), 0.0, atol=1e-9)
    np.testing.assert_allclose(out.locations[40], a.locations[40], atol=1e-12)
    # ... and from cut + blend on exactly B from its cut.
    np.testing.assert_array_equal(out.rotations[46:], b.rotations[16:])
    np.testing.assert_array_equal(out.locations[46:], b.locations[16:])


def test_crossfade_holds_a_then_is_b():
    a, b = walker(50), walker(60, phase=1.0)
    out = tr.transition(a, b, tr.Cut(49, 5), blend=8, method="crossfade")
    np.testing.assert_array_equal(out.rotations[:49], a.rotations[:49])
    # At the cut the weight is 0: A's last pose (held: A has no frames after 49).
    np.testing.assert_allclose(out.rotations[49], a.rotations[49], atol=1e-12)
    np.testing.assert_allclose(tf.quat_angle(out.rotations[49 + 3], a.rotations[49]), 0.0, atol=0.25)
    np.testing.assert_allclose(out.rotations[49 + 8:], b.rotations[5 + 8:], atol=1e-12)


def test_ground_alignment_puts_b_on_a_at_the_cut():
    """A walks along -Y from the origin; B was recorded walking along +X (heading 90 deg) from
    (5, 3): after alignment B's root at its cut is where A's is at its cut, facing A's way, and
    the path keeps its shape."""
    a = walker(60, heading=0.0)
    b = walker(60, heading=math.pi / 2, start=(5.0, 3.0), speed=1.0)
    b.locations[:, 0, 2] += 0.05                          # B's hips are 5 cm higher
    m = tr.ground_alignment(a, 30, b, 12)
    moved = tr.move_roots(b, m)
    pa, pb = root_position(a, 30), root_position(moved, 12)
    np.testing.assert_allclose(pb[:2], pa[:2], atol=1e-12)             # same ground position
    assert pb[2] == pytest.approx(root_position(b, 12)[2])            # B's own height (1.05)
    _, heading_a = tr.root_ground_frames(Motion(a.skeleton, FPS, a.rotations[30:31], a.locations[30:31]))
    _, heading_b = tr.root_ground_frames(Motion(b.skeleton, FPS, moved.rotations[12:13], moved.locations[12:13]))
    assert tf.quat_angle(heading_a[0], heading_b[0]) < 1e-9
    # B now walks along A's direction (-Y) at its own 1 m/s: one second later it is 1 m further.
    np.testing.assert_allclose(root_position(moved, 42) - pb, [0.0, -1.0, 0.0], atol=1e-9)
    # Distances between B's frames are unchanged (a rigid motion).
    d = lambda m: np.linalg.norm(m.locations[:, 0] - m.locations[0, 0], axis=-1)
    np.testing.assert_allclose(d(moved), d(b), atol=1e-12)


def test_a_clip_into_itself_at_the_same_frame_changes_nothing():
    a = walker(70)
    moved = tr.move_roots(a, tr.ground_alignment(a, 33, a, 33))
    out = tr.transition(a, moved, tr.Cut(33, 33), blend=6)
    np.testing.assert_allclose(out.rotations, a.rotations, atol=1e-12)
    np.testing.assert_allclose(out.locations, a.locations, atol=1e-12)


def test_cut_search_finds_the_frames_in_phase():
    """Same walk, B half a period out of phase: the best pairs have equal leg phase,
    t_a = t_b + 0.5 s (mod 1 s), i.e. frames a = b + 15 (mod 30)."""
    a, b = walker(120), walker(120, phase=math.pi)
    feet = [2]
    cut = tr.search_cut(lambda f: tr.features(a, f, feet), lambda f: tr.features(b, f, feet), (60, 119), (0, 59))
    assert (cut.a - cut.b - 15) % 30 == 0, cut
    assert cut.cost < 1e-12                      # identical poses and velocities in root-aligned space


def test_cut_search_cost_does_not_grow_with_the_windows():
    """Coarse to fine: the frames whose features are computed stay bounded as the windows grow 10x."""
    counts = []
    for n in (600, 6000):
        a, b = walker(n, period=0.9), walker(n, period=1.1)
        seen = []

        def fa(f, a=a, seen=seen):
            seen.append(len(f))
            return tr.features(a, f, [2])
        tr.search_cut(fa, lambda f, b=b: tr.features(b, f, [2]), (n // 2, n - 1), (0, n // 2))
        counts.append(sum(seen))
    assert counts[1] <= 1.5 * counts[0] + 200, counts


def test_features_ignore_where_the_clip_is_and_which_way_it_faces():
    a = walker(40)
    b = walker(40, heading=1.1, start=(7.0, -2.0))
    (va, wa), (vb, wb) = tr.features(a, np.arange(40), [2]), tr.features(b, np.arange(40), [2])
    np.testing.assert_allclose(va, vb, atol=1e-12)
    np.testing.assert_allclose(wa, wb, rtol=1e-9)


def test_feature_weights_make_slow_joints_count_more():
    """A joint moving 2 cm per frame costs 1 / (1.5 * 0.02 + floor) per unit of difference."""
    a = walker(40, speed=0.6)                       # the root moves 0.6 / 30 = 0.02 per frame
    _, w = tr.features(a, np.array([10]), [2], floor=0.001)
    w = w[0, :12].reshape(4, 3)[:, 0]               # per joint, position dimensions
    assert w[0] == pytest.approx(1 / (1.5 * 0.02 + 0.001))
    assert w[3] == pytest.approx(1 / (1.5 * 0.02 + 0.001))            # the head rides on the root


@pytest.mark.parametrize("cut, blend, message", [
    (tr.Cut(60, 0), 5, "the cut in A"),
    (tr.Cut(10, 80), 5, "the cut in B"),
    (tr.Cut(10, 75), 8, r"the blend \(8 frames\) is longer than what follows the cut in B \(4 frames\)"),
])
def test_bad_cuts_are_input_errors(cut, blend, message):
    with pytest.raises(InputError, match=message):
        tr.transition(walker(60), walker(80), cut, blend)


def test_default_windows_and_blend():
    assert tr.default_windows(101, 61, 24) == ((50, 100), (0, 30))
    assert tr.default_windows(101, 40, 24) == ((50, 100), (0, 15))   # room for the blend after B's cut
    assert tr.blend_frames(None, 120.0) == 24 and tr.blend_frames(10.4, 120.0) == 10


def test_b_at_a_rate_on_a_skeleton_is_made_for_the_frames_asked():
    """B recorded at 60 fps played at A's 30: frame k of it is B's pose at k / 30 s, i.e. B's frame 2k."""
    b60 = walker(121)
    b60 = Motion(b60.skeleton, 60.0, b60.rotations, b60.locations)
    lazy = tr.AtRateOn(b60, FPS, walker_skeleton())
    assert lazy.n_frames == 61                                       # 2 s at 30 fps, both ends
    part = lazy.take(np.array([0, 10, 60]))
    np.testing.assert_allclose(part.rotations, b60.rotations[[0, 20, 120]], atol=1e-12)
    np.testing.assert_allclose(part.locations, b60.locations[[0, 20, 120]], atol=1e-12)
    same = tr.AtRateOn(walker(40), FPS, walker_skeleton())
    np.testing.assert_array_equal(same.take(np.arange(5, 9)).rotations, walker(40).rotations[5:9])
    other = Skeleton(["Tail"], [-1], np.eye(4)[None])
    with pytest.raises(InputError, match="no bones in common"):
        tr.AtRateOn(walker(40), FPS, other)


def referenced_walker_skeleton():
    """The walker under a static reference joint on the floor (a BVH 'Reference', glTF's _rootJoint)."""
    base = walker_skeleton()
    rest = np.concatenate([np.eye(4)[None], base.rest_local2parent])
    return Skeleton(["Reference", *base.names], [-1, 0, 1, 2, 1], rest)


def referenced_walker(n=90, **kwargs):
    """``walker`` played under the static reference: the reference's channels are zero on every frame."""
    w = walker(n, **kwargs)
    rot = np.concatenate([np.tile(IDENTITY_Q, (n, 1, 1)), w.rotations], axis=1)
    loc = np.concatenate([np.zeros((n, 1, 3)), w.locations], axis=1)
    return Motion(referenced_walker_skeleton(), FPS, rot, loc)


def positions(m):
    from addon.core import fk
    return fk.joint_positions(fk.local2global(m.skeleton, m.rotations, m.locations, m.scales))


def test_move_body_moves_the_pelvis_subtree_rigidly_and_leaves_the_static_root():
    """Moving the body through the pelvis (below a static reference): every joint of the pelvis's
    subtree goes where the rigid transform takes it, the reference keeps its zero channels."""
    m = referenced_walker(40, heading=0.3, start=(1.0, 2.0))
    transform = tf.make_transform(tf.quat_to_matrix(qz(1.1)), [3.0, -2.0, 0.5])
    moved = tr.move_body(m, 1, transform)
    np.testing.assert_allclose(positions(moved)[:, 1:], tf.transform_points(transform, positions(m)[:, 1:]),
                               atol=1e-12)
    np.testing.assert_array_equal(moved.rotations[:, 0], m.rotations[:, 0])
    np.testing.assert_array_equal(moved.locations[:, 0], m.locations[:, 0])
    np.testing.assert_array_equal(moved.rotations[:, 2:], m.rotations[:, 2:])


def test_alignment_on_the_pelvis_under_a_static_root():
    """On the reference joint (it never moves) the alignment is the identity and B stays 5 m away;
    on the pelvis (joint 1) B's pelvis at its cut lands on A's, facing A's way."""
    a = referenced_walker(60)
    b = referenced_walker(60, heading=math.pi / 2, start=(5.0, 3.0))
    np.testing.assert_allclose(tr.ground_alignment(a, 30, b, 12), np.eye(4), atol=1e-12)
    moved = tr.move_body(b, 1, tr.ground_alignment(a, 30, b, 12, joint=1))
    np.testing.assert_allclose(positions(moved)[12, 1], positions(a)[30, 1], atol=1e-12)
    pa, ha = tr.root_ground_frames(a.take([30]), joint=1)
    pb, hb = tr.root_ground_frames(moved.take([12]), joint=1)
    assert tf.quat_angle(ha[0], hb[0]) < 1e-9
    lifted = tr.move_body(b, 1, tr.ground_alignment(a, 30, b, 12, joint=1, lift=0.25))
    assert positions(lifted)[12, 1, 2] == pytest.approx(positions(a)[30, 1, 2] + 0.25)


def test_leg_length_size_ratio_and_floor():
    sk = walker_skeleton()
    foot = tr.lowest_end(sk, 0, sk.rest_global[:, :3, 3], [0, 0, 1])
    assert sk.names[foot] == "Foot"
    assert tr.leg_lengths(sk, sk, 0, foot) == pytest.approx((1.1, 1.1))   # hip offset + the leg to the foot
    rest = np.array(sk.rest_local2parent)
    rest[2, :3, 3] *= 0.8
    shorter = Skeleton(sk.names, sk.parents, rest)
    assert tr.leg_lengths(sk, shorter, 0, foot) == pytest.approx((1.1, 0.9))
    assert tr.leg_lengths(sk, Skeleton(["Hips"], [-1], rest[:1]), 0, foot) == (pytest.approx(1.1), 0.0)
    assert tr.size_ratio(1.1, 0.88) == pytest.approx(1.25) and tr.size_ratio(1.0, 0.0) == 1.0
    # The walker's foot swings 0.4 rad from straight down: at most 1 - cos(0.4) above the floor, on it twice
    # per period; the median of the lowest joint is between.
    floor = tr.floor_height(walker(60), [0, 0, 1])
    assert 0.0 <= floor <= 1.0 - math.cos(0.4)


def test_few_shared_bones_warn_or_are_refused():
    sk = walker_skeleton()
    fewer = Skeleton(["Hips", "Leg", "Arm", "Tail"], [-1, 0, 0, 0], sk.rest_local2parent)
    few = Skeleton(["Hips", "A", "B", "C"], [-1, 0, 0, 0], sk.rest_local2parent)
    assert tr.shared_bones(sk, sk, False) is None
    assert tr.shared_bones(sk, fewer, False) == ("clip B's armature has 2 of A's 4 bones: the other 2 (Foot, Head) "
                                                 "hold their rest pose after the cut")
    with pytest.raises(InputError, match=r"has 1 of A's 4 bones.*fewer than half.*--allow-few-bones"):
        tr.shared_bones(sk, few, False)
    assert "has 1 of A's 4 bones" in tr.shared_bones(sk, few, True)
    with pytest.raises(InputError, match="no bones in common"):
        tr.shared_bones(sk, Skeleton(["X"], [-1], np.eye(4)[None]), True)


def test_default_blend_follows_the_offset():
    """B's leg half a period out of phase, cut at frame 32 (the legs 0.33 rad apart): the chosen blend
    keeps the decay's peak speed (15/8 x0 / T) within the foot's own speed there (the faster of A
    arriving and B leaving), clamped to 0.2..1 s."""
    a, b = walker(120, speed=0.0), walker(120, speed=0.0, phase=math.pi)   # in place: the foot moves by its swing
    theta = lambda k, phase=0.0: 0.4 * math.sin(2 * math.pi * k / FPS + phase)     # the leg's swing at frame k
    chord = lambda t0, t1: 2.0 * abs(math.sin((t0 - t1) / 2.0))                    # the 1 m foot between angles
    offset = chord(theta(32), theta(32, math.pi))
    own = max(chord(theta(31), theta(32)), chord(theta(32, math.pi), theta(33, math.pi))) * FPS
    assert tr.blend_for_offset(a, 32, b, 32, floor_speed=0.05) == round(15 / 8 * offset / own * FPS) == 8
    assert tr.blend_for_offset(a, 30, a, 30, floor_speed=0.05) == round(0.2 * FPS)     # no offset: the shortest
    still = walker(120, speed=0.0, period=1e9)                 # nothing moves: the longest
    assert tr.blend_for_offset(still, 30, walker(120, speed=0.0, period=1e9, phase=1.0), 30, 0.05) == 30


def test_clip_b_over_the_key_limit_is_refused():
    with pytest.raises(InputError, match=r"clip B lasts 390000 s: at 30 fps that is 11,700,001 frames of 17 bones"):
        tr.check_keys(390000.0, 30.0, 17, "clip B")
    assert tr.check_keys(2.0, 30.0, 17, "clip B") == 61


def test_the_output_rate_is_the_higher_unless_they_are_one_rate():
    assert tr.output_rate(5.0, 24.0) == 24.0 and tr.output_rate(120.0, 24.0) == 120.0
    assert tr.output_rate(120.00048, 120.0048) == 120.00048          # two CMU takes: A's frames


def test_cut_features_are_aligned_on_the_pelvis_not_on_a_static_root():
    """B is the same walk half a period later, 5 m away and turned 90 degrees, under a static reference:
    aligned on the pelvis the in-phase frames match exactly; on the reference (it never moves) the
    5 m and the turn stay in every pair's distance."""
    a = referenced_walker(120, period=1.0)
    b = referenced_walker(120, period=1.0, phase=math.pi, heading=math.pi / 2, start=(5.0, 3.0))
    feet = [3]
    on = lambda m, root: (lambda f: tr.features(m, f, feet, root=root))
    cut = tr.search_cut(on(a, 1), on(b, 1), (60, 119), (0, 59))
    assert (cut.a - cut.b - 15) % 30 == 0 and cut.cost < 1e-12, cut
    static = tr.search_cut(on(a, None), on(b, None), (60, 119), (0, 59))
    assert static.cost > 1e3 * max(cut.cost, 1e-9)


def root_motion_walker(n=90, heading=0.0, start=(0.0, 0.0), phase=0.0):
    """A game rig: a 'Root' on the floor carries the walk's travel and heading (root motion), the pelvis
    below it only bobs and the leg swings; B's root is elsewhere and turned."""
    w = referenced_walker(n, phase=phase)
    rot, loc = np.array(w.rotations), np.array(w.locations)
    t = np.arange(n) / FPS
    direction = np.array([math.sin(heading), -math.cos(heading), 0.0])
    rot[:, 0] = qz(heading)
    loc[:, 0] = np.array([start[0], start[1], 0.0]) + (1.2 * t)[:, None] * direction
    rot[:, 1] = IDENTITY_Q
    loc[:, 1] = np.array([0.0, 0.0, 0.02]) * np.sin(4 * np.pi * t)[:, None]
    return Motion(w.skeleton, FPS, rot, loc)


def test_a_root_that_carries_the_motion_moves_with_the_body_without_a_fight():
    """With root motion the alignment moves the root (the highest joint that moves): the pelvis passes
    the blend at the walk's speed. Moved through the pelvis instead, the root keeps B's 90-degree turn
    and 5 m, the pelvis holds the compensating offset, and decaying both swings the body."""
    from addon.core.body import moving_joints, placement_joint
    a, b = root_motion_walker(), root_motion_walker(heading=math.pi / 2, start=(5.0, 3.0), phase=1.0)
    moving = moving_joints(a.rotations, a.locations) | moving_joints(b.rotations, b.locations)
    assert placement_joint(a.skeleton, 1, moving) == 0 and placement_joint(a.skeleton, 1) == 1
    speeds = []
    for placed in (0, 1):
        aligned = tr.move_body(b, placed, tr.ground_alignment(a, 40, b, 20, joint=1))
        out = tr.transition(a, aligned, tr.Cut(40, 20), blend=9)
        pelvis = positions(out)[35:60, 1]
        speeds.append(np.linalg.norm(np.diff(pelvis[:, :2], axis=0), axis=-1).max() * FPS)
    assert speeds[0] < 1.25 and speeds[1] > 3 * speeds[0], speeds
