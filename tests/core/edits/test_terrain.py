"""Terrain on a generated walk (the foot-lock tests' biped) over ground given as heights: flat ground at the
recorded floor changes nothing, stance feet stand on stairs and a slope, legs never straighter than the
source's own, no pop."""
import numpy as np
import pytest

from addon.core.edits.terrain import foot_offsets, plan, swing, terrain
from tests.core.edits.test_footlock import UP, biped, positions, skating_walk


@pytest.fixture(scope="module")
def walk():
    return skating_walk(biped(), seconds=3.0, fps=60.0, skate=1.0)


def stairs(points, step=0.08, depth=0.5, start=-0.6):
    """Heights of stairs rising along -Y (the walk's way) from y = start."""
    return step * np.clip(np.floor((start - points[..., 1]) / depth) + 1, 0, None)


def slope(points, grade=0.1, start=-0.6):
    return grade * np.clip(start - points[..., 1], 0, None)


def test_flat_ground_at_the_floor_changes_nothing(walk):
    p = plan(walk, UP)
    out, rep = terrain(p, np.full(p.probe_points().shape[:2], p.contacts.floor))
    assert out is walk and not rep.unreached.any() and not rep.low_swing.any()


@pytest.mark.parametrize("ground", [stairs, slope])
def test_stance_feet_stand_on_the_ground(walk, ground):
    p = plan(walk, UP)
    sk = walk.skeleton
    floor = p.contacts.floor
    out, rep = terrain(p, ground(p.probe_points()) + floor)
    src, new = positions(walk), positions(out)
    assert rep.offsets.max() > 0.3                                   # it climbed
    for k, foot in enumerate(p.contacts.feet):
        on = p.contacts.mask[:, k] & ~rep.unreached
        above = new[:, foot] @ UP - (ground(new[:, foot]) + floor)  # over the ground under the new toe
        assert on.sum() > 20
        assert np.abs(above[on] - (src[on, foot] @ UP - floor)).max() < 1e-3
    for leg in p.legs:
        hip, ankle = leg.chain[0], leg.chain[2]
        ext = [np.linalg.norm(q[:, ankle] - q[:, hip], axis=-1).max() for q in (src, new)]
        assert ext[1] <= ext[0] + 1e-9
    step = lambda q: np.linalg.norm(np.diff(q, axis=0), axis=-1).max()     # noqa: E731
    assert step(new) <= 1.5 * step(src) + 1e-3
    changed = {sk.names[j] for j in range(sk.n_joints) if not np.array_equal(out.rotations[:, j],
                                                                              walk.rotations[:, j])}
    assert changed <= {"LThigh", "LShin", "LFoot", "RThigh", "RShin", "RFoot"}
    assert np.array_equal(np.delete(out.locations, p.pelvis, axis=1), np.delete(walk.locations, p.pelvis, axis=1))


def test_offsets_by_hand():
    below = np.array([0, 0, 0, 0, 0, 1, 1, 1, 1, 1.0])
    out = foot_offsets(below, [(0, 2), (7, 9)])
    assert np.array_equal(out[:3], [0, 0, 0]) and np.array_equal(out[7:], [1, 1, 1])
    assert np.all(np.diff(out) >= 0) and out[5] == 1.0                 # up by the middle of the swing
    down = swing(1.0, 0.0, np.zeros(4))
    assert down[0] == 1.0 and down[1] == 1.0 and np.all(np.diff(down) <= 0)
    rock = np.zeros(24)
    rock[10:14] = 0.3                                               # a rock under the middle of the swing
    bump = swing(0.0, 0.0, rock)
    assert np.all(bump >= rock) and bump[0] < 1e-3 and bump[-1] < 1e-3 and bump.max() < 0.31
