"""Edits run in steps (``Edit.steps``, what the sidebar's operator runs one per event-loop turn so
Esc can stop it): stopped after any step, the file is as it was; run to the end, the same result
as the whole edit in one call."""
import numpy as np
import pytest

from tests.builders import curves_by_path

CASES = {
    "resample": dict(fps=30.0),
    "freeze": dict(bones=("LeftArm", "RightArm"), value="rest"),
    "splice": dict(space="LOCAL"),
    "transition": dict(),
}


def _options(name, walk, other):
    opts = dict(CASES[name])
    if name == "splice":
        opts["upper_action"] = other.name
    if name == "transition":
        opts["to_action"] = other.name
    return opts


def _state(bpy, ob):
    scene = bpy.context.scene
    return (sorted((a.name, a.use_fake_user, a.users) for a in bpy.data.actions), ob.animation_data.action.name,
            scene.render.fps, scene.render.fps_base, scene.frame_start, scene.frame_end)


@pytest.fixture
def walk_and_other(bpy, walk):
    """The walk playing, and a copy of its action (the splice's upper, the transition's B)."""
    other = walk.animation_data.action.copy()
    other.name = "Other"
    other.use_fake_user = True
    return walk, other


@pytest.mark.parametrize("name", sorted(CASES))
def test_stopping_after_any_step_leaves_the_file_as_it_was(bpy, walk_and_other, name):
    from addon.blender.edits import edit_named
    walk, other = walk_and_other
    edit = edit_named(name)
    before = _state(bpy, walk)
    source = curves_by_path(walk, walk.animation_data.action)
    stopped_after = 0
    while True:
        steps = edit.steps(walk, edit.options(**_options(name, walk, other)))
        try:
            for _ in range(stopped_after + 1):
                progress = next(steps)      # the edit yields only before it writes
        except StopIteration:               # it ran to the end: every stop before that was checked
            break
        assert 0.0 < progress < 1.0
        steps.close()
        stopped_after += 1
        assert _state(bpy, walk) == before, (name, stopped_after)
        after = curves_by_path(walk, walk.animation_data.action)
        assert after.keys() == source.keys() and all(np.array_equal(after[k], source[k]) for k in source)
    assert stopped_after >= 2, f"{name} can be stopped after {stopped_after} step(s) only"


@pytest.mark.parametrize("name", sorted(CASES))
def test_steps_to_the_end_equal_the_edit_in_one_call(bpy, walk_and_other, name):
    from addon.blender.edits import edit_named
    from addon.blender.edits.base import run_to_end
    walk, other = walk_and_other
    edit = edit_named(name)
    source = walk.animation_data.action
    from addon.blender import compat
    scene = bpy.context.scene
    rate = scene.render.fps, scene.render.fps_base, scene.frame_start, scene.frame_end
    whole = edit(walk, edit.options(**_options(name, walk, other)))
    compat.assign_action(walk, source)
    scene.render.fps, scene.render.fps_base, scene.frame_start, scene.frame_end = rate
    stepped = run_to_end(edit.steps(walk, edit.options(**_options(name, walk, other))))
    assert stepped.message.replace(stepped.action.name, "X") == whole.message.replace(whole.action.name, "X")
    a, b = curves_by_path(walk, whole.action), curves_by_path(walk, stepped.action)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
