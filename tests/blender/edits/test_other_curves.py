"""The F-curves besides the bones' transforms (custom and B-Bone properties, the object's own channels)
through every edit, checked with Blender's own evaluation (issue 9, #5).

Resample samples them as Blender plays them at its output times (FCurve.evaluate on the source, and
the property values after scene.frame_set); freeze and splice keep the source's (the lower's)
bit-identical; splice and transition name in a warning what they do not carry.
"""
import numpy as np
import pytest

from tests.builders import animate_randomly, curves_by_path, edit_armature, humanoid_bones, key_curve, run_edit

FPS = 24
FIRST, LAST = 1, 31


def rig_with_other_curves(bpy, seed=0, name="Walk"):
    """A humanoid with random bone keys on frames 1..31 and, in the same action (the armature's slot):
    a Bezier custom property, a stepped one, B-Bone properties (one keyed inside the bones' range with
    constant extrapolation, one Bezier vector with linear extrapolation), the object's own custom
    property (no group) and a custom property with a modifier."""
    from addon.blender import compat
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = FPS, 1.0
    ob = edit_armature(bpy, "Hum", humanoid_bones())
    action = animate_randomly(bpy, ob, np.random.default_rng(seed), frames=np.arange(FIRST, LAST + 1),
                              scale_sigma=0.0, action_name=name, with_location=False)
    bag = compat.channels_for(ob, action)
    hips, spine = ob.pose.bones["Hips"], ob.pose.bones["Spine"]
    hips["prop"], spine["step"], ob["oprop"], ob.pose.bones["Head"]["noisy"] = 0.0, 0.0, 0.0, 0.0
    key_curve(bpy, bag, ob, hips.path_from_id('["prop"]'), 0, "Hips", [1, 9, 22, 31], [0.0, 5.0, -2.0, 1.0],
              "BEZIER")
    key_curve(bpy, bag, ob, spine.path_from_id('["step"]'), 0, "Spine", [1, 7, 13, 26], [0.0, 1.0, 3.0, 2.0],
              "CONSTANT")
    key_curve(bpy, bag, ob, hips.path_from_id("bbone_curveinx"), 0, "Hips", [5, 20], [0.0, 2.0])
    for i in range(3):
        fc = key_curve(bpy, bag, ob, hips.path_from_id("bbone_scalein"), i, "Hips", [3, 12, 25],
                       [1.0, 1.5 + i, 0.5], "BEZIER")
        fc.extrapolation = "LINEAR"
    key_curve(bpy, bag, ob, '["oprop"]', 0, "", [1, 16], [3.0, 4.0])
    fc = key_curve(bpy, bag, ob, 'pose.bones["Head"]["noisy"]', 0, "Head", [1, 31], [0.0, 1.0])
    fc.modifiers.new("NOISE").strength = 0.5
    bpy.context.view_layer.update()
    return ob, action


def played_values(bpy, ob, frames):
    """(F, 8) the other curves' properties after scene.frame_set at each (sub-)frame."""
    scene = bpy.context.scene
    out = []
    for f in frames:
        whole = int(np.floor(f + 1e-9))
        scene.frame_set(whole, subframe=float(f - whole))
        hips = ob.pose.bones["Hips"]
        out.append([hips["prop"], ob.pose.bones["Spine"]["step"], hips.bbone_curveinx, *hips.bbone_scalein,
                    ob["oprop"], ob.pose.bones["Head"]["noisy"]])
    return np.array(out, np.float64)


def other_keys(ob, action):
    from addon.blender.other_curves import is_pose_channel
    return {k: v for k, v in curves_by_path(ob, action).items() if not is_pose_channel(k[0])}


def groups(ob, action):
    from addon.blender import compat
    from addon.blender.other_curves import is_pose_channel
    return {(fc.data_path, fc.array_index): fc.group.name if fc.group else None
            for fc in compat.channels_for(ob, action).fcurves if not is_pose_channel(fc.data_path)}


@pytest.mark.parametrize("options, speed, fps", [
    ({"fps": 30.0}, 1.0, 30.0),
    ({"fps": 10.0, "method": "cubic"}, 1.0, 10.0),
    ({"target": "DURATION", "duration": 2.0}, (LAST - FIRST) / FPS / 2.0, FPS),
    ({"target": "FACTOR", "factor": 0.5, "lowpass": True}, 0.5, FPS),
])
def test_resample_samples_the_other_curves_as_blender_plays_them(bpy, options, speed, fps):
    from addon.blender import compat
    ob, source = rig_with_other_curves(bpy)
    before = other_keys(ob, source)
    source_curves = {(fc.data_path, fc.array_index): fc for fc in compat.channels_for(ob, source).fcurves}
    duration = (LAST - FIRST) / FPS
    n_out = round(duration / speed * fps) + 1
    t = np.minimum(np.arange(n_out) / fps * speed, duration)
    t[-1] = duration                                          # the result ends on the source's last pose
    src_frames = FIRST + t * FPS
    want_played = played_values(bpy, ob, src_frames)

    result = run_edit("resample", ob, set_scene=False, **options)
    assert ob.animation_data.action == result.action != source
    assert result.details.extra_curves == 8
    assert "with 8 other F-curves" in result.message
    assert ("resampled as they play, without their modifiers: 1 other F-curve of 'Walk' "
            '(pose.bones["Head"]["noisy"])') in result.warnings
    out_frames = FIRST + np.arange(n_out)
    got = other_keys(ob, result.action)
    assert got.keys() == before.keys()
    assert groups(ob, result.action) == groups(ob, source)
    for key, keys in got.items():
        np.testing.assert_array_equal(keys[:, 0], out_frames)
        want = np.array([source_curves[key].evaluate(f) for f in src_frames])
        np.testing.assert_allclose(keys[:, 1], want, rtol=0, atol=1e-5 * max(1.0, np.abs(want).max()),
                                   err_msg=str(key))
    # Played: the result at its whole frames shows what the source showed at the mapped (sub-)frames.
    got_played = played_values(bpy, ob, out_frames)
    np.testing.assert_allclose(got_played, want_played, rtol=0, atol=1e-5 * max(1.0, np.abs(want_played).max()))
    step = compat.channels_for(ob, result.action).fcurves.find('pose.bones["Spine"]["step"]')
    assert {k.interpolation for k in step.keyframe_points} == {"CONSTANT"}     # a step stays a step
    # The source is untouched.
    assert other_keys(ob, source).keys() == before.keys()
    assert all(np.array_equal(other_keys(ob, source)[k], v) for k, v in before.items())


def test_resample_of_other_curves_keyed_past_the_bones_says_so(bpy):
    from addon.blender import compat
    ob, source = rig_with_other_curves(bpy)
    ob.pose.bones["Hips"]["late"] = 0.0
    key_curve(bpy, compat.channels_for(ob, source), ob, 'pose.bones["Hips"]["late"]', 0, "Hips", [20, 40],
              [0.0, 4.0])
    result = run_edit("resample", ob, fps=30.0)
    assert result.details.extra_curves == 9
    assert ("resampled over the bones' keys, frames 1..31, only: 1 other F-curve of 'Walk' keyed outside them "
            '(pose.bones["Hips"]["late"])') in result.warnings


def test_an_empty_other_curve_stays_empty_and_a_muted_one_muted(bpy):
    """A curve with no keys plays nothing (FCurve.evaluate would say 0): the result must not set 0."""
    from addon.blender import compat
    ob, source = rig_with_other_curves(bpy)
    bag = compat.channels_for(ob, source)
    ob.pose.bones["Hips"]["unkeyed"] = 7.0
    compat.new_fcurve(bag, 'pose.bones["Hips"]["unkeyed"]', 0, "Hips")
    bag.fcurves.find('["oprop"]').mute = True
    ob["oprop"] = 9.0
    result = run_edit("resample", ob, fps=30.0)
    new = compat.channels_for(ob, result.action).fcurves
    assert len(new.find('pose.bones["Hips"]["unkeyed"]').keyframe_points) == 0
    assert new.find('["oprop"]').mute
    bpy.context.scene.frame_set(10)
    assert ob.pose.bones["Hips"]["unkeyed"] == 7.0 and ob["oprop"] == 9.0


def test_freeze_keeps_the_other_curves_bit_identical(bpy):
    ob, source = rig_with_other_curves(bpy)
    before = other_keys(ob, source)
    result = run_edit("freeze", ob, bones=("Hips", "Spine"), value="rest", space="LOCAL")
    after = other_keys(ob, result.action)
    assert after.keys() == before.keys()
    for key, keys in before.items():
        np.testing.assert_array_equal(after[key], keys, err_msg=str(key))
    assert groups(ob, result.action) == groups(ob, source)


def test_splice_keeps_the_lower_curves_and_names_the_upper_ones_it_does_not_carry(bpy):
    from addon.blender import compat
    ob, lower = rig_with_other_curves(bpy)
    before = other_keys(ob, lower)
    upper = animate_randomly(bpy, ob, np.random.default_rng(5), frames=np.arange(1, 21), scale_sigma=0.0,
                             action_name="Wave", with_location=False,
                             modes={pb.name: pb.rotation_mode for pb in ob.pose.bones})
    upper.use_fake_user = True
    bag = compat.channels_for(ob, upper)
    ob.pose.bones["Spine1"]["grip"], ob.pose.bones["LeftUpLeg"]["kick"] = 0.0, 0.0
    key_curve(bpy, bag, ob, 'pose.bones["Spine1"]["grip"]', 0, "Spine1", [1, 20], [0.0, 1.0])       # spliced bone
    key_curve(bpy, bag, ob, 'pose.bones["Head"].bbone_curveinx', 0, "Head", [1, 20], [0.0, 1.0])    # spliced bone
    key_curve(bpy, bag, ob, 'pose.bones["LeftUpLeg"]["kick"]', 0, "LeftUpLeg", [1, 20], [0.0, 1.0])  # lower body
    key_curve(bpy, bag, ob, '["oprop"]', 0, "", [1, 20], [5.0, 6.0])                                  # the object
    compat.assign_action(ob, lower)
    result = run_edit("splice", ob, upper_action="Wave", root_bone="Spine1")
    after = other_keys(ob, result.action)
    assert after.keys() == before.keys()
    for key, keys in before.items():
        np.testing.assert_array_equal(after[key], keys, err_msg=str(key))
    named = [w for w in result.warnings if "spliced bones" in w]
    assert named == ["the splice keeps the lower action's other F-curves, not 2 other F-curves of the spliced bones "
                     """in 'Wave': pose.bones["Spine1"]["grip"], pose.bones["Head"].bbone_curveinx"""], result.warnings
    # Splicing an action into itself carries everything: nothing to name.
    compat.assign_action(ob, lower)
    result = run_edit("splice", ob, upper_action="Walk", root_bone="Spine1")
    assert not [w for w in result.warnings if "spliced bones" in w]


def test_transition_names_the_curves_it_does_not_carry(bpy):
    from addon.blender import compat
    ob, a = rig_with_other_curves(bpy)
    b = animate_randomly(bpy, ob, np.random.default_rng(7), frames=np.arange(1, 31), scale_sigma=0.0,
                         action_name="Run", with_location=False,
                         modes={pb.name: pb.rotation_mode for pb in ob.pose.bones})
    b.use_fake_user = True
    key_curve(bpy, compat.channels_for(ob, b), ob, 'pose.bones["Hips"]["prop"]', 0, "Hips", [1, 30], [0.0, 1.0])
    compat.assign_action(ob, a)
    result = run_edit("transition", ob, to_action="Run", cut=(15.0, 5.0), blend=4.0, align="none")
    assert other_keys(ob, result.action) == {}
    warned = [w for w in result.warnings if w.startswith("the transition writes")]
    assert warned == [
        "the transition writes the bones' transforms only, not 8 other F-curves of 'Walk': "
        'pose.bones["Hips"]["prop"], pose.bones["Hips"].bbone_curveinx, pose.bones["Hips"].bbone_scalein[0, 1, 2], '
        'pose.bones["Spine"]["step"], pose.bones["Head"]["noisy"], ["oprop"]',
        "the transition writes the bones' transforms only, not 1 other F-curve of 'Run': "
        'pose.bones["Hips"]["prop"]'], result.warnings


def test_a_failure_while_writing_the_other_curves_leaves_nothing(bpy, monkeypatch):
    from addon.blender import other_curves
    ob, source = rig_with_other_curves(bpy)
    names = {a.name for a in bpy.data.actions}
    calls = []
    real = other_curves.read.sample_fcurve

    def broken(*args):
        calls.append(1)
        if len(calls) > 2:
            raise MemoryError("simulated failure half-way through the other curves")
        return real(*args)
    monkeypatch.setattr(other_curves.read, "sample_fcurve", broken)
    with pytest.raises(MemoryError):
        run_edit("resample", ob, fps=30.0)
    assert ob.animation_data.action == source and not source.use_fake_user
    assert {a.name for a in bpy.data.actions} == names
