"""Loop on Blender data, checked with Blender's own evaluation (frame_set + pose bones, the Cycles
modifiers playing the loop beyond its range) on CMU walks and on generated rigs."""
import numpy as np
import pytest

from tests.builders import blender_pose_matrices, edit_armature, humanoid_bones, key_curve, run_edit
from tests.conftest import CMU_METRES

WALKS = ("cmu_12_01_walk.bvh", "02_01.bvh")
NEAR = 10            # frames at each end of the source's range: what "typical near the wrap" means


def _import(bpy, mocap_dir, name):
    from addon.blender.files import import_bvh
    return import_bvh(mocap_dir / name, scale=CMU_METRES)


def _assign(ob, action):
    from addon.blender import compat
    compat.assign_action(ob, action)


def _positions(bpy, ob, action, frames):
    _assign(ob, action)
    return blender_pose_matrices(bpy, ob, frames)


def _steps(p):
    return np.linalg.norm(np.diff(p, axis=0), axis=-1)


def _velocity_changes(p):
    return np.linalg.norm(p[2:] - 2 * p[1:-1] + p[:-2], axis=-1)


def _strides(ob):
    """[(first, second heel strike) of one foot] in Blender frames: consecutive contact starts (core.contacts
    on the source as the edit reads it)."""
    import bpy
    from addon.blender import read
    from addon.blender.armature import armature_axes
    from addon.core import contacts
    src = read.open_action(ob, None, bpy.context.scene)
    grid = src.grid()
    m, _ = src.sample(grid, src.grid_fps(grid))
    found = contacts.motion_contacts(m, armature_axes(ob)[0])
    return m, grid, [(a[0], b[0]) for spans in found.spans for a, b in zip(spans, spans[1:])]


@pytest.mark.parametrize("name", WALKS)
def test_auto_range_is_a_whole_gait_cycle_with_a_low_seam(bpy, mocap_dir, name):
    """The found range is at least 0.5 s, both ends at the same foot contacts, the best pair of the take
    (every pair compared by brute force), and its seam costs less than any stride measured by the heel
    strikes (a hand-chosen loop)."""
    from addon.blender.armature import armature_axes
    from addon.core.edits import loop as core
    from addon.core.edits.transition import pair_costs
    ob = _import(bpy, mocap_dir, name)
    m, grid, strides = _strides(ob)
    up, forward = armature_axes(ob)
    result = run_edit("loop", ob)
    d = result.to_json()
    a, b = (int(np.argmin(np.abs(grid - f))) for f in d["range"])
    assert (b - a) / m.fps >= 0.5 and d["range_found"]
    features = core._range_features(m, up, forward)
    every = features(np.arange(m.n_frames))
    costs = pair_costs(every, every)
    i, j = np.indices(costs.shape)
    costs[j - i < int(np.ceil(0.5 * m.fps))] = np.inf
    assert d["seam_cost"] == pytest.approx(costs.min(), rel=1e-9)
    from addon.core import contacts
    mask = contacts.motion_contacts(m, up).mask
    np.testing.assert_array_equal(mask[a], mask[b])
    assert len(strides) >= 3
    hand = min(core.seam_cost(m, s, e, up, forward) for s, e in strides)
    assert d["seam_cost"] <= hand
    # About one or two whole strides of this subject (a stride: heel strike to heel strike of one foot).
    stride = np.median([e - s for s, e in strides])
    assert 0.8 * stride <= b - a <= 2.2 * stride


@pytest.mark.parametrize("name", WALKS)
@pytest.mark.parametrize("repair", ["auto", "spread", "inertialize"])
def test_guarantees_in_blender_on_cmu_walks(bpy, mocap_dir, name, repair):
    """Played by Blender past its range, the loop repeats one cycle's travel on (1e-6 m); across the wrap
    every joint's step and velocity change stay within 1.5x the source's own near the wrap; inside the
    loop no joint moves from the source by more than reported; with the automatic repair that is no
    more than the gap at the wrap (the spread's step-change term can move joints further: 12 cm for a
    3 cm gap on 12_01)."""
    ob = _import(bpy, mocap_dir, name)
    source = ob.animation_data.action
    result = run_edit("loop", ob, repair=repair)
    d = result.to_json()
    first, last = (int(f) for f in d["range"])
    n = last - first
    travel = np.array(d["cycle_offset_m"])
    assert np.linalg.norm(travel) > 0.5          # a walk's cycle travels
    looped = _positions(bpy, ob, result.action, np.arange(first, last + 2 * n + 1))
    p, r = looped[..., :3, 3], looped[..., :3, :3]
    for k in (1, 2):                             # the second and third cycles as Blender plays them
        np.testing.assert_allclose(p[k * n:(k + 1) * n + 1], p[:n + 1] + k * travel, atol=1e-6)
        np.testing.assert_allclose(r[k * n:(k + 1) * n + 1], r[:n + 1], atol=1e-6)
    src = _positions(bpy, ob, source, np.arange(first, last + 1))[..., :3, 3]
    ends = (src[:NEAR + 1], src[n - NEAR:])
    step = np.maximum(*(_steps(e).max(0) for e in ends))
    change = np.maximum(*(_velocity_changes(e).max(0) for e in ends))
    wrap = p[n - 3:n + 4]
    assert np.all(_steps(wrap).max(0) <= 1.5 * step + 1e-9)
    assert np.all(_velocity_changes(wrap).max(0) <= 1.5 * change + 1e-9)
    moved = np.linalg.norm(p[:n] - src[:n], axis=-1).max(0)
    reported = np.array([d["offsets_m"][pb.name] for pb in ob.pose.bones])
    assert np.all(moved <= reported + 1e-6)
    assert max(reported) == pytest.approx(d["largest_offset_m"], abs=1e-9)
    if repair == "auto":        # the repair that keeps closest moves no joint by more than the gap at the wrap
        gap = np.linalg.norm(src[n] - travel - src[0], axis=-1)     # each joint one cycle on, less the travel
        assert d["largest_offset_m"] <= gap.max()
    assert d["repair"] in ("spread", "inertialize") and (repair == "auto" or d["repair"] == repair)
    assert result.action.use_frame_range and result.action.use_cyclic
    assert tuple(result.action.frame_range) == (first, last)
    # The scene plays A..B-1 and wraps onto A: frame B, A's twin, is not shown twice.
    assert (bpy.context.scene.frame_start, bpy.context.scene.frame_end) == (first, last - 1)


def test_in_place_closes_on_itself(bpy, mocap_dir):
    """With --root inplace Blender plays frame B + k as frame A + k (no travel), and the loop's mean ground
    velocity is nought."""
    ob = _import(bpy, mocap_dir, WALKS[0])
    result = run_edit("loop", ob, root_motion="inplace")
    d = result.to_json()
    first, last = (int(f) for f in d["range"])
    n = last - first
    assert d["cycle_offset_m"] == [0.0, 0.0, 0.0]
    m = _positions(bpy, ob, result.action, np.arange(first, last + n + 1))
    np.testing.assert_allclose(m[n:], m[:n + 1], atol=1e-6)
    hips = m[:, 0, :3, 3]
    assert np.linalg.norm((hips[n] - hips[0])[:2]) < 1e-6
    assert np.abs(np.diff(hips[:n + 1, :2], axis=0).mean(0)).max() < 1e-6


def test_a_take_that_is_no_cycle_is_named_a_poor_loop(bpy, mocap_dir):
    """CMU 13_26 (directing traffic: arms waving, no repeat) has no pair of frames close in pose: the
    loop's repair moves a hand by more than the body's size, and the warning says so with the joint and
    its share of the body. The walk (a cycle) gets no such warning."""
    ob = _import(bpy, mocap_dir, "cmu-13_26.bvh")
    warnings = run_edit("loop", ob).warnings
    poor = [w for w in warnings if "far apart in pose" in w]
    assert len(poor) == 1 and "of the body's size" in poor[0] and "--range" in poor[0]
    walk = _import(bpy, mocap_dir, WALKS[0])
    assert not [w for w in run_edit("loop", walk).warnings if "far apart in pose" in w]


def test_no_cyclic_writes_keys_only(bpy, mocap_dir):
    ob = _import(bpy, mocap_dir, WALKS[1])
    result = run_edit("loop", ob, cyclic=False)
    from addon.blender import compat
    assert result.to_json()["cyclic"] == "none"
    assert not any(len(fc.modifiers) for fc in compat.all_fcurves(result.action))
    assert not result.action.use_frame_range


# --------------------------------------------------------------------------- a generated periodic cycle

PERIOD = 40
SPEED = 0.03     # metres per frame along -Y


def periodic_rig(bpy, cycles=3):
    """The small humanoid keyed on every frame 1..1 + cycles * PERIOD with an exactly periodic motion: every
    bone swinging (Hips quaternion, legs XYZ Euler, arms ZXY Euler, the rest YXZ), the Hips travelling
    SPEED per frame and bobbing; frame f + PERIOD is frame f one cycle (PERIOD * SPEED) on."""
    from addon.blender import compat
    ob = edit_armature(bpy, "Cycle", humanoid_bones())
    bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = 30, 1.0
    _, bag = compat.new_action_for(ob, "Cycle")
    frames = np.arange(1, 2 + cycles * PERIOD)
    phase = 2 * np.pi * (frames - 1) / PERIOD
    rng = np.random.default_rng(4)
    for pb in ob.pose.bones:
        shift, amp = rng.uniform(0, 6, 3), rng.uniform(0.05, 0.4, 3)
        angles = amp * np.sin(phase[:, None] + shift)
        if pb.name == "Hips":
            pb.rotation_mode = "QUATERNION"
            half = angles / 2
            q = np.stack([np.cos(np.linalg.norm(half, axis=1))] + [np.sin(half[:, i]) for i in range(3)], 1)
            q /= np.linalg.norm(q, axis=1, keepdims=True)
            for i in range(4):
                key_curve(bpy, bag, ob, pb.path_from_id("rotation_quaternion"), i, pb.name, frames, q[:, i])
            # The Hips bone points up (+Z), so its local Y is world +Z and its local Z world -Y: travel
            # along its local Z, the bob along its local Y.
            loc = np.stack([np.zeros_like(phase), 0.02 * np.sin(2 * phase), SPEED * (frames - 1)], 1)
            for i in range(3):
                key_curve(bpy, bag, ob, pb.path_from_id("location"), i, pb.name, frames, loc[:, i])
            continue
        pb.rotation_mode = "XYZ" if "Leg" in pb.name else "ZXY" if "Arm" in pb.name else "YXZ"
        for i in range(3):
            key_curve(bpy, bag, ob, pb.path_from_id("rotation_euler"), i, pb.name, frames, angles[:, i])
    return ob


def test_a_seamless_range_changes_nothing(bpy):
    """The middle cycle of an exactly periodic take, given as its range: the result's frames are the
    source's (1e-6), Blender plays the next cycles as the source's, and the panel says it changes nothing."""
    from addon.blender.edits import edit_named
    ob = periodic_rig(bpy)
    source = ob.animation_data.action
    first, last = 1 + PERIOD, 1 + 2 * PERIOD
    edit = edit_named("loop")
    options = edit.options(frame_range=(first, last))
    assert edit.unchanged(ob, options) == f"frames {first}..{last} already loop seamlessly"
    result = edit(ob, options)
    d = result.to_json()
    assert d["largest_offset_m"] < 1e-6
    frames = np.arange(first, last + PERIOD + 1)
    src = _positions(bpy, ob, source, frames)
    out = _positions(bpy, ob, result.action, frames)
    np.testing.assert_allclose(out, src, atol=1e-6)
    travel = np.array(d["cycle_offset_m"])
    np.testing.assert_allclose(travel, [0, -SPEED * PERIOD, 0], atol=1e-6)
    assert edit.unchanged(ob, edit.options()) is None       # an automatic range: not claimed unchanged
    # Under an automatic Range the panel names the range it will use: whole periods of the cycle.
    _assign(ob, source)
    (hint,) = edit.hints(ob, edit.options())
    a, b = (float(x) for x in hint.text.removeprefix("Automatic: frames ").split(".."))
    assert hint.field == "frame_range" and (b - a) % PERIOD == 0 and b > a


def test_a_broken_range_on_a_generated_rig_closes_within_the_guarantees(bpy):
    """A range that is not a whole cycle (0.8 of one): Blender plays the wrap with steps and velocity
    changes within 1.5x the source's near the ends and moves no joint more than reported."""
    ob = periodic_rig(bpy)
    source = ob.animation_data.action
    first, last = 11, 11 + int(0.8 * PERIOD)
    n = last - first
    result = run_edit("loop", ob, frame_range=(first, last), blend=8)
    d = result.to_json()
    assert d["largest_offset_m"] > 1e-3
    looped = _positions(bpy, ob, result.action, np.arange(first, last + n + 1))[..., :3, 3]
    src = _positions(bpy, ob, source, np.arange(first - NEAR, last + NEAR + 1))[..., :3, 3]
    ends = (src[NEAR:2 * NEAR + 1], src[n:n + NEAR + 1])
    step = np.maximum(*(_steps(e).max(0) for e in ends))
    change = np.maximum(*(_velocity_changes(e).max(0) for e in ends))
    wrap = looped[n - 3:n + 4]
    assert np.all(_steps(wrap).max(0) <= 1.5 * step + 1e-6)
    assert np.all(_velocity_changes(wrap).max(0) <= 1.5 * change + 1e-6)
    moved = np.linalg.norm(looped[:n] - src[NEAR:NEAR + n], axis=-1).max(0)
    assert np.all(moved <= np.array([d["offsets_m"][pb.name] for pb in ob.pose.bones]) + 1e-6)


def test_bad_ranges_are_refused_and_nothing_is_written(bpy):
    from addon.blender.edits import edit_named
    from addon.core.errors import InputError
    ob = periodic_rig(bpy, cycles=1)
    source = ob.animation_data.action
    edit = edit_named("loop")
    before = len(bpy.data.actions)
    cases = {(100.0, 200.0): "is outside Cycle's frames 1..41", (-50.0, 10.0): "is outside Cycle's frames 1..41",
             (5.0, 6.0): "shorter than 2 frames"}
    for rng, message in cases.items():
        assert message in (edit.preflight(ob, edit.options(frame_range=rng)) or
                           _refusal(edit.options(frame_range=rng).validate))
        with pytest.raises(InputError, match=message.replace("(", r"\(").replace(".", r"\.")):
            edit(ob, edit.options(frame_range=rng))
    with pytest.raises(InputError, match="Blend must be"):
        edit(ob, edit.options(blend=-1.0))
    assert len(bpy.data.actions) == before and ob.animation_data.action == source


def _refusal(call):
    from addon.core.errors import InputError
    try:
        call()
    except InputError as exc:
        return str(exc)
    return ""
