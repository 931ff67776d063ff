"""Loop repair checked by hand-computed offsets and by FK across the wrap: a seamless cycle is left
as it is, a broken one closes with steps like the clip's own, the root keeps or drops its travel."""
import numpy as np
import pytest

from addon.core import Motion, fk
from addon.core.edits.loop import loop, spread_offsets, wrap_gaps

from ..skeletons import humanoid

UP = np.array([0.0, 0.0, 1.0])


def cycle(n=60, periods=1.0, travel=(0.0, -1.2, 0.0), seed=0, following=0):
    """Every joint swinging about a fixed axis with ``periods`` periods over the n frames; the root
    moving at a constant ground velocity (``travel`` per n frames) and bobbing with the cycle.
    ``following``: that many more frames, the take's frames after the cycle."""
    sk = humanoid()
    rng = np.random.default_rng(seed)
    i = np.arange(n + following)[:, None]
    axes = rng.normal(size=(sk.n_joints, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    half = 0.3 * np.sin(2 * np.pi * periods * i / n + rng.uniform(0, 6, sk.n_joints))
    rot = np.concatenate([np.cos(half)[..., None], np.sin(half)[..., None] * axes], -1)
    loc = np.zeros((n + following, sk.n_joints, 3))
    world = i / n * np.asarray(travel) + [0, 0, 0.03] * np.sin(2 * np.pi * periods * i / n)
    loc[:, 0] = world @ sk.rest_local2parent[0, :3, :3]     # the channel that moves the head so in the world
    return Motion(sk, 30.0, rot, loc)


def positions(m):
    return fk.joint_positions(fk.local2global(m.skeleton, m.rotations, m.locations, m.scales))


def test_gaps_and_spread_by_hand():
    """0, 1, 2, 3 closing on 0: heading for 4, a gap of -4 and no step change; spread takes 1 off
    per frame and the ramp becomes constant. D = 2, V = 0.4 over 4 frames at s = 1/2: 1 - 0.2 = 0.8."""
    d, v = wrap_gaps(np.array([0.0, 1, 2, 3]), np.array(0.0))
    assert (d, v) == (-4.0, 0.0)
    np.testing.assert_allclose(np.array([0.0, 1, 2, 3, 4]) + spread_offsets(d, v, 4), 0.0)
    assert spread_offsets(np.array(2.0), np.array(0.4), 4)[2] == pytest.approx(0.8)


@pytest.mark.parametrize("repair", ["spread", "inertialize", "auto"])
def test_a_seamless_cycle_is_left_as_it_is(repair):
    """The take goes on past the cycle and its next frame is the first one again (one cycle on)."""
    m = cycle(following=2)
    out, report = loop(m, UP, repair=repair, following=2)
    assert out.n_frames == m.n_frames - 1
    np.testing.assert_allclose(out.rotations[:-1], m.rotations[:-2], atol=1e-9)
    np.testing.assert_allclose(out.locations[:-1], m.locations[:-2], atol=1e-9)
    assert report.largest_offset < 1e-9
    np.testing.assert_allclose(report.travel, [0, -1.2, 0], atol=1e-9)
    # The closing frame is the first one, one cycle on.
    np.testing.assert_array_equal(out.rotations[-1], out.rotations[0])
    np.testing.assert_allclose(positions(out)[-1] - positions(out)[0], np.tile([0, -1.2, 0], (m.skeleton.n_joints, 1)),
                               atol=1e-9)


@pytest.mark.parametrize("repair", ["spread", "inertialize"])
def test_a_broken_cycle_wraps_with_the_clips_own_steps(repair):
    m = cycle(periods=1.15, seed=3)            # the last frame is far from heading back to the first
    p0 = positions(m)
    # the jump the raw clip makes at its wrap, one cycle's travel taken off
    raw_jump = np.linalg.norm(p0[0] + [0, -1.2, 0] - p0[-1], axis=-1).max()
    out, report = loop(m, UP, repair=repair, blend=15)
    p = positions(out)
    steps = np.linalg.norm(np.diff(p0, axis=0), axis=-1)          # the clip's own per-frame steps
    near = np.concatenate([steps[:8], steps[-8:]])
    wrap_step = np.linalg.norm(p[-1] - p[-2], axis=-1)
    assert (wrap_step <= 1.5 * near.max(axis=0) + 1e-9).all(), repair
    accel0 = np.linalg.norm(np.diff(p0, 2, axis=0), axis=-1)
    typical_accel = np.concatenate([accel0[:8], accel0[-8:]]).max(axis=0)
    across = np.linalg.norm((p[1] - p[0]) - (p[-1] - p[-2]), axis=-1)   # the step change across the wrap
    assert (across <= 1.5 * typical_accel + 1e-6).all(), repair
    assert raw_jump > 5 * near.max()
    assert 0 < report.largest_offset == pytest.approx(np.linalg.norm(p[:-1] - p0, axis=-1).max())


def _wrap_ratio(out, m):
    """The largest joint step and velocity change across the wrap (frames n-1, n = 0 one cycle on, 1 one
    cycle on) over the largest of the source within 10 frames of its ends."""
    p, src = positions(out), positions(m)
    travel = p[-1] - p[0]
    wrap = np.concatenate([p[-3:-1], p[:2] + travel])
    ratios = []
    for f in (lambda x: np.diff(x, axis=0), lambda x: x[2:] - 2 * x[1:-1] + x[:-2]):
        near = np.concatenate([np.linalg.norm(f(src[:11]), axis=-1), np.linalg.norm(f(src[-11:]), axis=-1)]).max(0)
        ratios.append((np.linalg.norm(f(wrap), axis=-1).max(0) / np.maximum(near, 1e-9)).max())
    return max(ratios)


@pytest.mark.parametrize("periods", [1.03, 1.15])
def test_auto_picks_the_least_moved_repair_that_keeps_the_wrap_smooth(periods):
    """A small gap (1.03 periods): both repairs keep the wrap's steps and velocity changes within 1.5x the
    clip's, and auto takes the one that moves least. A large one (1.15): inertialized over 15 frames the
    wrap's velocity changes more than that, spread over the whole loop it does not, and auto takes that
    though it moves more."""
    m = cycle(periods=periods, seed=3)
    runs = {r: loop(m, UP, repair=r, blend=15) for r in ("spread", "inertialize")}
    ratios = {r: _wrap_ratio(out, m) for r, (out, _) in runs.items()}
    _, auto = loop(m, UP, repair="auto", blend=15)
    smooth = [r for r in runs if ratios[r] <= 1.5]
    assert auto.repair == min(smooth, key=lambda r: runs[r][1].largest_offset)
    if periods > 1.1:
        assert smooth == ["spread"] and runs["spread"][1].largest_offset > runs["inertialize"][1].largest_offset
    else:
        assert len(smooth) == 2


def test_without_following_frames_auto_keeps_a_seamless_cycle_close():
    """Extrapolating the last step misses the curve's bend. Spread over the whole clip that error
    bends every frame (0.82 of the largest step here); inertialized at the ends it stays there (0.12),
    and auto picks that."""
    m = cycle()
    largest_step = np.linalg.norm(np.diff(positions(m), axis=0), axis=-1).max()
    _, spread = loop(m, UP, repair="spread")
    out, auto = loop(m, UP)
    assert auto.repair == "inertialize"
    assert auto.largest_offset < 0.2 * largest_step < spread.largest_offset


def test_in_place_removes_the_travel():
    m = cycle(following=2)
    out, report = loop(m, UP, root="inplace", following=2)
    np.testing.assert_array_equal(report.travel, np.zeros(3))
    p = positions(out)
    np.testing.assert_allclose(p[-1], p[0], atol=1e-9)                 # the path closes on itself
    hips = p[:-1, 0]
    np.testing.assert_allclose(hips[:, :2], np.tile(hips[0, :2], (len(hips), 1)), atol=1e-9)   # no ground travel
    np.testing.assert_allclose(hips[:, 2], positions(m)[:-2, 0, 2], atol=1e-9)                 # the bob stays


def test_bad_arguments_and_the_input_unchanged():
    m = cycle()
    before = m.rotations.copy()
    with pytest.raises(ValueError, match="repair"):
        loop(m, UP, repair="nope")
    with pytest.raises(ValueError, match="root"):
        loop(m, UP, root="nope")
    with pytest.raises(ValueError, match="3 frames"):
        loop(Motion(m.skeleton, 30.0, m.rotations[:2], m.locations[:2]), UP)
    loop(m, UP, root="inplace")
    np.testing.assert_array_equal(m.rotations, before)
