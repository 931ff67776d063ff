"""The quality numbers in every edit's report (blender.quality), on the real CMU walk."""
import numpy as np

from tests.builders import run_edit
from tests.conftest import CMU_METRES


def test_freeze_and_splice_of_the_upper_body_leave_the_feet_as_they_were(bpy, walk, mocap_dir):
    from addon.blender.files import import_bvh
    frozen = run_edit("freeze", walk, bones=("LeftArm", "RightArm"), value="rest")
    q = frozen.data["quality"]
    assert q["feet"] == ["LeftToeBase", "RightToeBase"] and q["sign_flips"] == 0
    slide = q["foot_slide_cm_s"]
    assert slide["result"] == slide["source"] > 0                    # the legs are untouched
    assert frozen.report == frozen.message + (f"; foot slide {slide['result']:.1f} cm/s (source "
                                              f"{slide['source']:.1f}), 0 quaternion sign flips")
    wave = import_bvh(mocap_dir / "cmu-13_26.bvh", scale=CMU_METRES, update_scene=False)
    spliced = run_edit("splice", walk, upper_action=wave.animation_data.action.name,
                       lower_action=frozen.data["source_actions"][0])
    s = spliced.data["quality"]["foot_slide_cm_s"]
    assert s["result"] == s["source"] == slide["source"]


def test_resample_reports_the_foot_slide_it_leaves_and_no_sign_flips_on_quaternions(bpy, mocap_dir):
    from addon.blender.files import import_bvh
    ob = import_bvh(mocap_dir / "cmu_12_01_walk.bvh", scale=CMU_METRES, rotate_mode="QUATERNION")
    q = run_edit("resample", ob, fps=30.0).data["quality"]
    assert q["sign_flips"] == 0                                     # the writer keeps one hemisphere
    slide = q["foot_slide_cm_s"]
    # Same motion at a quarter of the rate: about the same sliding (finite differences over 4x the time).
    assert slide["source"] > 0 and abs(slide["result"] - slide["source"]) < 0.5 * slide["source"]
    assert np.isfinite(slide["result"])
