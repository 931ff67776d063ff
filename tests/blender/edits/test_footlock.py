"""Foot lock on Blender data, checked with Blender's own evaluation (frame_set + pose_bone.matrix).

Clips: the shared CMU takes with walking (12_01, 02_01, 131_01: real mocap from ../shared/mocap),
imported in metres; the 12_01 walk also made Y-up and scaled as a Mixamo download is (rotated 90
degrees about X, scale 0.01) and re-keyed with quaternion bones.
"""
import numpy as np
import pytest

from tests.builders import blender_pose_matrices, curves_by_path, make_y_up, run_edit
from tests.conftest import CMU_METRES

WALKS = ("cmu_12_01_walk.bvh", "02_01.bvh", "131_01.bvh")
MM = 1e-3


def world_heads(bpy, ob, frames):
    """{bone: (F, 3)} every bone's head in the world as Blender plays ``frames``."""
    pose = blender_pose_matrices(bpy, ob, frames)
    mw = np.array(ob.matrix_world)
    heads = pose[..., :3, 3] @ mw[:3, :3].T + mw[:3, 3]
    return {pb.name: heads[:, j] for j, pb in enumerate(ob.pose.bones)}


def played(bpy, ob, action, frames):
    from addon.blender import compat
    compat.assign_action(ob, action)
    return world_heads(bpy, ob, frames)


def pin_drift(heads, contacts, first_frame):
    """The largest distance (world units) the pinned point moves from where its span starts, over all spans."""
    worst = 0.0
    for foot in contacts:
        p = heads[foot["foot"]]
        for a, b in foot["spans"]:
            seg = p[int(a - first_frame):int(b - first_frame) + 1]
            worst = max(worst, float(np.linalg.norm(seg - seg[0], axis=-1).max()))
    return worst


@pytest.fixture
def walk_locked(bpy, walk):
    source = walk.animation_data.action
    frames = np.arange(1, 525, dtype=float)
    before = world_heads(bpy, walk, frames)
    result = run_edit("footlock", walk)
    after = world_heads(bpy, walk, frames)
    return walk, source, result, frames, before, after


def test_pins_hold_within_a_millimetre_as_blender_plays(walk_locked):
    walk, source, result, frames, before, after = walk_locked
    contacts = result.to_json()["contacts"]
    assert [c["foot"] for c in contacts] == ["LeftToeBase", "RightToeBase"]
    assert all(len(c["spans"]) == 4 for c in contacts)
    assert pin_drift(after, contacts, frames[0]) <= MM
    assert pin_drift(before, contacts, frames[0]) > 20 * MM       # the source's toes do slide


def test_only_the_legs_and_the_dropped_pelvis_are_rewritten_the_rest_bit_for_bit(walk_locked):
    walk, source, result, *_ = walk_locked
    legs = {b for c in result.to_json()["contacts"] for b in c["leg"]}
    assert legs == {"LeftUpLeg", "LeftLeg", "LeftFoot", "RightUpLeg", "RightLeg", "RightFoot"}
    src, out = curves_by_path(walk, source), curves_by_path(walk, result.action)
    assert src.keys() == out.keys()
    changed = {path for path in src if not np.array_equal(src[path], out[path])}
    bones = {path.split('"')[1] for path, _ in changed}
    assert bones <= legs | {"Hips"}
    assert {p for p, _ in changed if p.endswith(".location")} <= {'pose.bones["Hips"].location'}
    assert not any(p.endswith(".location") for p, _ in changed if '"Hips"' not in p)
    hips_moved = any('"Hips"' in p for p, _ in changed)
    assert hips_moved == (result.to_json()["pelvis_drop_m"] > 0)
    assert result.to_json()["pelvis"] == "Hips" and result.to_json()["pelvis_drop_m"] < 0.15 * 0.9


def test_knees_bend_the_sources_way_and_no_step_is_over_one_and_a_half_the_sources(walk_locked):
    walk, source, result, frames, before, after = walk_locked
    def bend(h, leg):
        hip, knee, ankle = leg
        return np.cross(h[knee] - h[hip], h[ankle] - h[knee])

    for c in result.to_json()["contacts"]:
        hip, knee, _ = c["leg"]
        b0, b1 = bend(before, c["leg"]), bend(after, c["leg"])
        bent = np.linalg.norm(b0, axis=-1) > 1e-3 * np.linalg.norm(before[knee] - before[hip], axis=-1)
        assert (np.sum(b0 * b1, axis=-1)[bent] > 0).all()
    for bone in before:
        s0 = np.linalg.norm(np.diff(before[bone], axis=0), axis=-1).max()
        s1 = np.linalg.norm(np.diff(after[bone], axis=0), axis=-1).max()
        assert s1 <= 1.5 * s0 + 1e-6, bone


def test_json_lists_the_contacts_and_the_quality(walk_locked):
    *_, result, _frames, _before, _after = walk_locked
    j = result.to_json()
    assert {"contacts", "lock", "floor_m", "pelvis", "pelvis_drop_m", "dropped_frames", "unreached", "quality"} <= j.keys()
    assert j["lock"] == "toe" and j["unreached"] == []
    spans = j["contacts"][0]["spans"]
    assert all(a < b for a, b in spans) and all(b1 < a2 for (_, b1), (a2, _) in zip(spans, spans[1:]))
    assert 0.0 <= j["floor_m"] < 0.1


@pytest.mark.parametrize("name", WALKS)
def test_quality_foot_slide_drops_by_80_percent_on_the_shared_walks(bpy, mocap_dir, name, capsys):
    from addon.blender.files import import_bvh
    ob = import_bvh(mocap_dir / name, scale=CMU_METRES)
    result = run_edit("footlock", ob)
    slide = result.to_json()["quality"]["foot_slide_leg_s"]
    with capsys.disabled():
        print(f"\nfootlock {name}: foot slide {slide['source']:.4f} -> {slide['result']:.4f} leg/s "
              f"({100 * (1 - slide['result'] / slide['source']):.1f}% less)")
    assert slide["result"] <= 0.2 * slide["source"]


def test_a_y_up_scaled_armature_locks_like_the_z_up_one(bpy, walk):
    frames = np.arange(1, 525, 4, dtype=float)
    z_up = run_edit("footlock", walk).to_json()
    z_heads = world_heads(bpy, walk, frames)
    from addon.blender import compat
    compat.assign_action(walk, bpy.data.actions["cmu_12_01_walk"])
    make_y_up(bpy, walk)
    assert abs(walk.matrix_world.to_scale()[0] - 0.01) < 1e-9
    result = run_edit("footlock", walk)
    y_up = result.to_json()
    assert y_up["contacts"] == z_up["contacts"]
    assert abs(y_up["floor_m"] - z_up["floor_m"]) < 1e-6 and abs(y_up["pelvis_drop_m"] - z_up["pelvis_drop_m"]) < 1e-6
    y_heads = world_heads(bpy, walk, frames)
    assert max(float(np.abs(y_heads[b] - z_heads[b]).max()) for b in z_heads) < 1e-4
    every = np.arange(1, 525, dtype=float)
    assert pin_drift(world_heads(bpy, walk, every), y_up["contacts"], every[0]) <= MM


def test_quaternion_bones_are_written_as_quaternions_and_pinned(bpy, walk):
    from addon.blender import read, write
    src = read.read_action(walk)
    for pb in walk.pose.bones:
        pb.rotation_mode = "QUATERNION"
    quat = write.write_action(walk, src.motion, "walk_quat", src.frames,
                              rotation_modes={pb.name: "QUATERNION" for pb in walk.pose.bones})
    result = run_edit("footlock", walk)
    out = curves_by_path(walk, result.action)
    assert all("rotation_euler" not in p for p, _ in out)
    assert {p for p, _ in out} == {p for p, _ in curves_by_path(walk, quat)}
    every = np.arange(1, 525, dtype=float)
    assert pin_drift(world_heads(bpy, walk, every), result.to_json()["contacts"], every[0]) <= MM


def test_a_range_locks_only_the_contacts_inside_it(bpy, walk):
    result = run_edit("footlock", walk, frame_range=(100.0, 300.0), lock_point="ankle", blend=10.0).to_json()
    spans = [s for c in result["contacts"] for s in c["spans"]]
    assert spans and all(100 <= a <= b <= 300 for a, b in spans)
    every = np.arange(1, 525, dtype=float)
    heads = world_heads(bpy, walk, every)
    assert [c["foot"] for c in result["contacts"]] == [c["leg"][2] for c in result["contacts"]]
    assert pin_drift(heads, result["contacts"], every[0]) <= MM


@pytest.mark.parametrize("options, message", [
    ({"feet": ("Nope", "LeftToeBase")}, "has no bone named 'Nope'"),
    ({"frame_range": (1.0, 9000.0)}, "the range end (9000) is outside the action's frames 1..524"),
    ({"feet": ("Hips",)}, "has no hip and knee above it"),
])
def test_bad_options_are_refused_and_nothing_is_written(bpy, walk, options, message):
    from addon.core.errors import InputError
    action, n = walk.animation_data.action, len(bpy.data.actions)
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        run_edit("footlock", walk, **options)
    assert walk.animation_data.action == action and len(bpy.data.actions) == n


def test_hints_preflight_and_unchanged(bpy, walk):
    from addon.blender.edits import edit_named
    edit = edit_named("footlock")
    options = edit.options()
    assert edit.preflight(walk, options) is None
    assert [h.text for h in edit.hints(walk, options)] == ["Contacts: LeftToeBase 4, RightToeBase 4"]
    assert edit.unchanged(walk, options) is None
    high = edit.options(floor=-5.0)          # a floor far below the feet: nothing is near it
    assert "no foot contacts found" in edit.unchanged(walk, high)
    assert "no bone named 'Nope'" in edit.preflight(walk, edit.options(feet=("Nope",)))
