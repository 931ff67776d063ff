"""An edit's ``preflight`` hook is the one reason every front end gives: the CLI refuses with it (one
``error:`` line, nothing written), the panel greys its button with it (``ui.sources.problem``, which the operator's execute refuses with too).
Checked with a hook given to the registered Resample entry (no edit has one of its own yet)."""
import dataclasses

import pytest

from tests.conftest import REPO

SAMPLE = REPO / "sample_blends" / "humanoid_walk_wave.blend"
REASON = "the clip is on a holiday: resample it another day"


@pytest.fixture
def resample_with_preflight(monkeypatch):
    from addon.blender import edits
    from addon.cli import commands
    edit = dataclasses.replace(edits.edit_named("resample"), preflight=lambda obj, options: REASON)
    monkeypatch.setattr(commands, "EDITS", tuple(edit if e.name == "resample" else e for e in commands.EDITS))
    return edit


def test_the_cli_refuses_with_the_preflight_reason_and_writes_nothing(bpy, tmp_path, resample_with_preflight):
    if not SAMPLE.is_file():
        pytest.skip("sample_blends/humanoid_walk_wave.blend is missing (scripts/make_samples.py)")
    from addon.cli import commands
    from addon.cli.parser import parse_args
    from addon.core.errors import InputError
    out = tmp_path / "out.blend"
    with pytest.raises(InputError) as exc:
        commands.run(parse_args(["resample", str(SAMPLE), "--fps", "30", "-o", str(out)]))
    assert str(exc.value) == REASON and not out.exists()


def test_the_panel_greys_with_the_same_words(bpy, addon, resample_with_preflight):
    from addon.ui import sources
    from tests.ui.test_operator_bad_input import make_scene
    ob, _ = make_scene(bpy)
    options = resample_with_preflight.options(fps=30.0)
    assert sources.problem(resample_with_preflight, options, ob, bpy.context.scene) == \
        "The clip is on a holiday: resample it another day"
