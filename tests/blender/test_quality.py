"""The quality numbers in every edit's report (blender.quality), on the real CMU walk."""
import numpy as np

from tests.builders import run_edit
from tests.conftest import CMU_METRES


def test_freeze_and_splice_of_the_upper_body_leave_the_feet_as_they_were(bpy, walk, mocap_dir):
    from addon.blender.edits import edit_named
    from addon.blender.files import import_bvh
    frozen = run_edit("freeze", walk, bones=("LeftArm", "RightArm"), value="rest")
    q = frozen.quality
    assert q["feet"] == ["LeftToeBase", "RightToeBase"] and q["sign_flips"] == 0
    slide = q["foot_slide_cm_s"]
    assert slide["result"] == slide["source"] > 0                    # the legs are untouched
    assert edit_named("freeze").describe(frozen) == frozen.message + (f"; foot slide {slide['result']:.1f} cm/s (source "
                                              f"{slide['source']:.1f}), 0 quaternion sign flips")
    wave = import_bvh(mocap_dir / "cmu-13_26.bvh", scale=CMU_METRES, update_scene=False)
    spliced = run_edit("splice", walk, upper_action=wave.animation_data.action.name,
                       lower_action=frozen.sources[0].name)
    s = spliced.quality["foot_slide_cm_s"]
    assert s["result"] == s["source"] == slide["source"]


def test_resample_reports_the_foot_slide_it_leaves_and_no_sign_flips_on_quaternions(bpy, mocap_dir):
    from addon.blender.files import import_bvh
    ob = import_bvh(mocap_dir / "cmu_12_01_walk.bvh", scale=CMU_METRES, rotate_mode="QUATERNION")
    q = run_edit("resample", ob, fps=30.0).quality
    assert q["sign_flips"] == 0                                     # the writer keeps one hemisphere
    slide = q["foot_slide_cm_s"]
    # Same motion at a quarter of the rate: about the same sliding (finite differences over 4x the time).
    assert slide["source"] > 0 and abs(slide["result"] - slide["source"]) < 0.5 * slide["source"]
    assert np.isfinite(slide["result"])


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
    assert result.quality["sign_flips"] == written_quaternion_flips(ob, result.action) == 1
