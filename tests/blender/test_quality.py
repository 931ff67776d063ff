"""The quality numbers in every edit's report (blender.quality), on the real CMU walk and files made from it:
the same take in centimetres, the same take in place (a treadmill walk), a curve with a 190-degree jump."""
import math

import numpy as np
import pytest

from addon.blender.edits.base import describe  # the report line every edit gives by default
from tests.builders import run_edit
from tests.conftest import CMU_METRES

UP = np.array([0.0, 0.0, 1.0])


def close(a, b, rel=0.05):
    return abs(a - b) <= rel * max(abs(a), abs(b))


def assert_same_numbers(q, rel=0.05):
    """Source and result report the same foot slide (both units), contacts and ground speed within ``rel``."""
    for key in ("foot_slide_m_s", "foot_slide_leg_s", "contact_share", "ground_speed_m_s"):
        assert close(q[key]["source"], q[key]["result"], rel) or abs(q[key]["source"] - q[key]["result"]) < 1e-9, \
            (key, q[key])


def scaled_bvh(src, dst, factor):
    """Write ``src`` with every OFFSET and every position channel multiplied by ``factor`` (other units)."""
    lines = src.read_text().splitlines()
    position_columns, column, out, motion = [], 0, [], False
    for line in lines:
        words = line.split()
        if not motion and words[:1] == ["OFFSET"]:
            line = line[:len(line) - len(line.lstrip())] + "OFFSET " + " ".join(
                repr(float(w) * factor) for w in words[1:])
        elif not motion and words[:1] == ["CHANNELS"]:
            names = words[2:]
            position_columns += [column + i for i, n in enumerate(names) if n.lower().endswith("position")]
            column += len(names)
        elif words[:1] == ["MOTION"]:
            motion = True
        elif motion and words and words[0][0] in "-.0123456789":
            values = [float(w) for w in words]
            for i in position_columns:
                values[i] *= factor
            line = " ".join(repr(v) for v in values)
        out.append(line)
    dst.write_text("\n".join(out) + "\n")
    return dst


def remove_ground_travel(ob, root="Hips"):
    """Take the root's travel on the ground (world +Z up) out of its location keys: the walk in place,
    as on a treadmill (the stance foot slides back at walking speed while the body stays)."""
    from addon.blender import compat
    curves = {fc.array_index: fc for fc in compat.channels_for(ob, ob.animation_data.action).fcurves
              if fc.data_path == f'pose.bones["{root}"].location'}
    loc = np.stack([[kp.co[1] for kp in curves[i].keyframe_points] for i in range(3)], -1)
    to_world = np.array(ob.matrix_world)[:3, :3] @ np.array(ob.data.bones[root].matrix_local)[:3, :3]
    travel = (loc - loc[0]) @ to_world.T
    travel[:, 2] = 0.0
    new = loc - travel @ np.linalg.inv(to_world).T
    for i in range(3):
        for kp, value in zip(curves[i].keyframe_points, new[:, i]):
            kp.co[1] = kp.handle_left[1] = kp.handle_right[1] = value
        curves[i].update()


def heads(bpy, ob, bones, frames):
    """(F, len(bones), 3) world bone heads as Blender evaluates them."""
    out = []
    mw = np.array(ob.matrix_world)
    for f in frames:
        bpy.context.scene.frame_set(int(f))
        out.append([(mw @ np.append(np.array(ob.pose.bones[b].head), 1.0))[:3] for b in bones])
    return np.array(out)


def test_an_exact_resample_from_120_to_30_fps_reports_the_same_numbers_for_source_and_result(bpy, walk):
    result = run_edit("resample", walk, fps=30.0)
    q = result.to_json()["quality"]
    assert q["feet"] == ["LeftToeBase", "RightToeBase"] and q["time_base"] == "source seconds"
    assert q["analysis_fps"] == 30.0 and q["sign_flips"] == 0 and q["euler_jumps"] == 0
    assert_same_numbers(q, rel=0.001)
    assert 0.01 < q["foot_slide_m_s"]["source"] < 0.2                 # cm/s, not the 120 fps noise
    assert 0.4 < q["contact_share"]["source"] < 0.8                   # a walk: each foot down about half the time
    assert 0.8 < q["leg_length_m"] < 1.2 and q["ground_speed_m_s"]["source"] == 0.0
    m = q["foot_slide_m_s"]
    assert describe(result) == result.message + (      # no flips or jumps: not said (the JSON has the zeros)
        f"; feet slide {100 * m['result']:.1f} cm/s while planted (source {100 * m['source']:.1f} cm/s)")


def test_a_speed_change_alone_does_not_change_the_numbers(bpy, walk):
    for options in ({"factor": 2.0}, {"factor": 0.5}, {"duration": 3.0}):
        q = run_edit("resample", walk, **options).to_json()["quality"]
        assert_same_numbers(q), options


def test_a_centimetre_bvh_reports_the_metre_bvh_numbers_in_scene_metres(bpy, mocap_dir, tmp_path):
    """The same take with its OFFSETs and positions x 100 / 0.056444 (centimetres) imported at scale 1:
    with the scene's unit scale saying 1 unit = 1 cm its metres per second are the metre import's;
    at unit scale 1 (Blender units taken as metres) they are 100 times that; in leg lengths always the same."""
    from addon.blender.files import import_bvh
    metre = run_edit("resample", import_bvh(mocap_dir / "cmu_12_01_walk.bvh", scale=CMU_METRES), fps=30.0)
    cm_file = scaled_bvh(mocap_dir / "cmu_12_01_walk.bvh", tmp_path / "walk_cm.bvh", 100 * CMU_METRES)
    cm_rig = import_bvh(cm_file, scale=1.0)
    at_unit_scale_1 = run_edit("resample", cm_rig, fps=30.0, set_scene=False)    # the scene stays at 120 fps
    bpy.context.scene.unit_settings.scale_length = 0.01
    in_cm_scene = run_edit("resample", cm_rig, fps=30.0, action=at_unit_scale_1.to_json()["source_actions"][0])
    qm, q1, qc = (r.to_json()["quality"] for r in (metre, at_unit_scale_1, in_cm_scene))
    for clip in ("source", "result"):
        assert qc["foot_slide_m_s"][clip] == pytest.approx(qm["foot_slide_m_s"][clip], rel=1e-3)
        assert q1["foot_slide_m_s"][clip] == pytest.approx(100 * qm["foot_slide_m_s"][clip], rel=1e-3)
        assert q1["foot_slide_leg_s"][clip] == pytest.approx(qm["foot_slide_leg_s"][clip], rel=1e-3)
        assert qc["contact_share"][clip] == qm["contact_share"][clip]
    assert qc["leg_length_m"] == pytest.approx(qm["leg_length_m"], rel=1e-4)


def test_an_in_place_walk_has_contacts_on_its_stance_phases_and_resamples_to_the_same_numbers(bpy, mocap_dir):
    from addon.blender.files import import_bvh
    travelling = import_bvh(mocap_dir / "cmu_12_01_walk.bvh", scale=CMU_METRES)
    q_travel = run_edit("resample", travelling, fps=30.0, set_scene=False).to_json()["quality"]
    in_place = import_bvh(mocap_dir / "cmu_12_01_walk.bvh", scale=CMU_METRES, update_scene=False)
    remove_ground_travel(in_place)
    root = heads(bpy, in_place, ["Hips"], [100, 400])[:, 0]
    assert np.linalg.norm((root[1] - root[0])[:2]) < 0.05             # in place: the body stays put
    q = run_edit("resample", in_place, fps=30.0).to_json()["quality"]
    assert_same_numbers(q)
    # The treadmill: about the walk's own speed (3.8 m in 4.4 s).
    assert 0.6 < q["ground_speed_m_s"]["source"] < 1.2
    assert abs(q["contact_share"]["source"] - q_travel["contact_share"]["source"]) < 0.1
    assert q["foot_slide_m_s"]["source"] < 2.0 * q_travel["foot_slide_m_s"]["source"]


def test_the_stance_frames_of_the_in_place_walk_are_the_travelling_walks(bpy, mocap_dir):
    """Blender's own evaluation as the oracle: on the travelling walk a foot is in stance where it is still
    (under 0.15 m/s); the in-place walk's contacts (core.contacts on it) must fall on those frames."""
    from addon.blender.files import import_bvh
    from addon.blender.armature import skeleton_from_armature
    from addon.core import contacts
    frames = np.arange(21, 500, 4)
    travelling = import_bvh(mocap_dir / "cmu_12_01_walk.bvh", scale=CMU_METRES)
    toes = ["LeftToeBase", "RightToeBase"]
    p = heads(bpy, travelling, toes, frames)
    still = np.linalg.norm(np.gradient(p, axis=0)[..., :2], axis=-1) * 30.0 < 0.15
    in_place = import_bvh(mocap_dir / "cmu_12_01_walk.bvh", scale=CMU_METRES, update_scene=False)
    remove_ground_travel(in_place)
    sk = skeleton_from_armature(in_place)
    everything = heads(bpy, in_place, sk.names, frames)
    found = contacts.detect(sk, everything, 30.0, UP)
    assert [sk.names[j] for j in found.feet] == toes and all(len(s) >= 3 for s in found.spans)
    assert still.sum() > 0.3 * still.size
    assert (found.mask & still).sum() >= 0.9 * still.sum()          # the still frames are found
    assert (found.mask & ~still).sum() <= 0.25 * found.mask.sum()   # and little else (heel strike, toe off)


def test_no_op_edits_report_the_same_numbers(bpy, walk):
    spliced = run_edit("splice", walk, upper_action=walk.animation_data.action.name,
                       lower_action=walk.animation_data.action.name)
    assert_same_numbers(spliced.to_json()["quality"], rel=1e-9)
    frozen = run_edit("freeze", walk, bones=("LeftArm", "RightArm"), value="rest",
                      action=spliced.to_json()["source_actions"][0])
    q = frozen.to_json()["quality"]
    assert q["feet"] == ["LeftToeBase", "RightToeBase"] and q["sign_flips"] == 0
    assert q["foot_slide_m_s"]["result"] == q["foot_slide_m_s"]["source"] > 0     # the legs are untouched
    assert describe(frozen).startswith(frozen.message + "; feet slide ")


def test_an_euler_curve_with_a_190_degree_jump_is_counted(bpy, walk):
    from addon.blender import compat
    source = walk.animation_data.action
    assert walk.pose.bones["LeftForeArm"].rotation_mode != "QUATERNION"          # the BVH's own Euler order
    for fc in compat.channels_for(walk, source).fcurves:
        if fc.data_path == 'pose.bones["LeftForeArm"].rotation_euler' and fc.array_index == 0:
            for kp in fc.keyframe_points:
                if kp.co[0] >= 300:
                    kp.co[1] += math.radians(190)
                    kp.handle_left[1] += math.radians(190)
                    kp.handle_right[1] += math.radians(190)
            fc.update()
    frozen = run_edit("freeze", walk, bones=("RightArm",), value="rest")     # copies the other curves
    assert frozen.to_json()["quality"]["euler_jumps"] == 1 and frozen.to_json()["quality"]["sign_flips"] == 0
    assert describe(frozen).endswith("cm/s), 1 Euler key jump more than half a turn")
    resampled = run_edit("resample", walk, fps=30.0, action=source.name)      # the values as played, at 30 fps
    assert resampled.to_json()["quality"]["euler_jumps"] == 1


def test_sign_flips_counted_on_the_written_values_equal_the_keys_read_back(bpy, mocap_dir):
    """Resample counts quaternion sign flips on the values it wrote (no read-back): the count is
    what the result's keys show. The source gets flips: one bone's keys negated from frame 200 on
    (the same rotations; Blender plays the jump as a spin the long way round)."""
    from addon.blender import compat
    from addon.blender.files import import_bvh
    from addon.blender.quality import written_quaternion_flips
    ob = import_bvh(mocap_dir / "cmu_12_01_walk.bvh", scale=CMU_METRES, rotate_mode="QUATERNION")
    for fc in compat.channels_for(ob, ob.animation_data.action).fcurves:
        if fc.data_path == 'pose.bones["LeftArm"].rotation_quaternion':
            co = np.zeros(2 * len(fc.keyframe_points))
            fc.keyframe_points.foreach_get("co", co)
            co = co.reshape(-1, 2)
            co[co[:, 0] >= 200, 1] *= -1
            fc.keyframe_points.foreach_set("co", co.ravel())
            fc.update()
    result = run_edit("resample", ob, fps=30.0)
    q = result.to_json()["quality"]
    assert q["sign_flips"] == written_quaternion_flips(ob, result.action) == 1 and q["euler_jumps"] == 0
    assert_same_numbers(q, rel=0.001)          # the same rotations: the same motion


def gait_phase(bpy, ob, frame, forward):
    """The gait's phase angle (degrees) at ``frame`` from Blender's evaluation: how far the left toe leads
    the right one along ``forward`` (d) and how fast that changes (d'), each over its range in the clip,
    as an angle atan2(d', d): the same angle is the same foot in stance at the same point of its step."""
    frames = np.arange(21, 500, 2)
    p = heads(bpy, ob, ["LeftToeBase", "RightToeBase"], frames)
    d = (p[:, 0] - p[:, 1]) @ forward
    rate = np.gradient(d)
    k = int(np.argmin(np.abs(frames - frame)))
    return math.degrees(math.atan2(rate[k] / np.abs(rate).max(), d[k] / np.abs(d).max()))


def phase_gap(a, b):
    return abs((a - b + 180.0) % 360.0 - 180.0)


@pytest.mark.parametrize("files", [("cmu_12_01_walk.bvh", "02_01.bvh"), ("02_01.bvh", "cmu_12_01_walk.bvh")])
def test_a_transition_between_two_in_place_walks_cuts_at_the_same_phase(bpy, mocap_dir, files):
    """The cut joins stance with stance and swing with swing: the gait's phase (which foot leads and
    whether it is drawing ahead or falling behind, from Blender's own evaluation of each source) is
    the same at A's cut and at B's. (With contacts by world speed, 02_01 into 12_01 cut 52 degrees apart.)"""
    from addon.blender.files import import_bvh
    walks, forwards = [], []
    for name, update in zip(files, (True, False)):
        ob = import_bvh(mocap_dir / name, scale=CMU_METRES, update_scene=update)
        root = heads(bpy, ob, ["Hips"], [60, 300])[:, 0]
        forwards.append((root[1] - root[0]) * (1, 1, 0) / np.linalg.norm((root[1] - root[0])[:2]))
        remove_ground_travel(ob)
        walks.append(ob)
    a, b = walks
    bpy.context.view_layer.objects.active = a
    result = run_edit("transition", a, to_action=b.animation_data.action.name)
    cut_a, cut_b = result.to_json()["cut_a"], result.to_json()["cut_b"]
    phase_a, phase_b = gait_phase(bpy, a, cut_a, forwards[0]), gait_phase(bpy, b, cut_b, forwards[1])
    assert phase_gap(phase_a, phase_b) < 45.0, (cut_a, cut_b, phase_a, phase_b)
    q = result.to_json()["quality"]
    assert q["ground_speed_m_s"]["a"] > 0.5 and q["ground_speed_m_s"]["b"] > 0.5      # both on a treadmill
