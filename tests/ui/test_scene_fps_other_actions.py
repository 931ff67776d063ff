"""Set Scene FPS and the file's other actions: Blender plays every action on the scene's frames, so
a new scene rate retimes them all. The 120 fps CMU walk resampled to 30 fps with another 120 fps take
(CMU 02_01) in the file: the panel says which action would play slower, Set Scene FPS follows the clip
(off when another action is keyed for the scene's rate), and a run that sets it warns by name."""
import pytest

from tests.conftest import CMU_METRES


@pytest.fixture
def walk_and_other(bpy, addon, mocap_dir):
    from addon.blender.files import import_bvh
    walk = import_bvh(mocap_dir / "cmu_12_01_walk.bvh", scale=CMU_METRES)       # the scene: 120 fps
    other = import_bvh(mocap_dir / "02_01.bvh", scale=CMU_METRES, update_scene=False)
    bpy.context.view_layer.objects.active = walk
    walk.select_set(True)
    return walk, other


def _hints(walk, **options):
    from addon.blender.edits import edit_named
    from addon.core.edits.resample import ResampleOptions
    return [h.text for h in edit_named("resample").hints(walk, ResampleOptions(**options))]


def test_the_panel_names_the_action_a_new_scene_rate_slows(bpy, walk_and_other):
    walk, other = walk_and_other
    name = other.animation_data.action.name
    assert bpy.context.scene.render.fps == 120
    (hint,) = _hints(walk, fps=30.0, set_scene=True)
    assert hint.startswith(f"{name} then plays 4x slower (keyed for 120 fps): untick Set Scene FPS"), hint
    (hint,) = _hints(walk, fps=30.0, set_scene=False)
    assert hint == f"The scene stays at 120 fps for {name}: the result plays 4x faster in it"
    assert _hints(walk, fps=120.00048, set_scene=True) == []          # the scene's own rate retimes nothing
    assert _hints(walk, target="FACTOR", factor=2.0) == []


def test_set_scene_fps_is_off_when_the_source_is_picked_with_other_actions_at_the_scene_rate(bpy, walk_and_other):
    walk, other = walk_and_other
    settings = bpy.context.scene.motion_toolkit.resample
    assert settings.set_scene
    walk.motion_toolkit.resample_action = walk.animation_data.action        # the panel's picker
    assert not settings.set_scene
    bpy.data.actions.remove(other.animation_data.action)                     # alone in the file: on again? no:
    settings.set_scene = True                                                # the user's choice is kept
    walk.motion_toolkit.resample_action = walk.animation_data.action
    assert settings.set_scene


def test_a_run_that_sets_the_scene_rate_warns_which_actions_play_slower(bpy, walk_and_other, capfd):
    walk, other = walk_and_other
    name = other.animation_data.action.name
    capfd.readouterr()
    assert bpy.ops.motion.resample(fps=30.0, set_scene=True) == {"FINISHED"}
    out = capfd.readouterr()
    assert bpy.context.scene.render.fps == 30
    expected = f"Warning: The scene now plays 30 fps: {name}, keyed for its 120 fps, plays 4x slower\n"
    assert expected in out.out + out.err, out.out + out.err


def test_an_action_already_resampled_to_the_new_rate_is_not_named(bpy, walk_and_other):
    """The other take resampled to 30 fps first (scene left at 120): then the walk's resample to 30 fps
    names neither the take nor its 30 fps copy."""
    from addon.blender.edits import edit_named
    from addon.core.edits.resample import ResampleOptions
    from tests.builders import run_edit
    walk, other = walk_and_other
    run_edit("resample", other, fps=30.0, set_scene=False)
    assert other.animation_data.action["motion_toolkit_fps"] == 30.0
    assert edit_named("resample").hints(walk, ResampleOptions(fps=30.0)) == ()
    result = run_edit("resample", walk, fps=30.0, set_scene=True)
    assert not [w for w in result.warnings if "slower" in w]


def test_set_scene_fps_is_drawn_with_a_frame_rate_only(bpy, addon):
    from addon.core.edits.resample import ResampleOptions
    from addon.core.options import fields
    from addon.ui.operators import shown_in_ui
    (f,) = [f for f in fields(ResampleOptions) if f.name == "set_scene"]
    assert shown_in_ui(ResampleOptions(target="FPS"), f)
    assert not shown_in_ui(ResampleOptions(target="FACTOR", factor=2.0), f)
    assert not shown_in_ui(ResampleOptions(target="DURATION", duration=2.0), f)
