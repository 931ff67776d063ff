"""Every edit's ``--json`` keys are the ones it printed before its result became typed (commit 3f4015f),
in the same order: front ends and batch reports read them. The quality numbers' own keys belong to
``blender.quality`` and are checked there."""
import pytest

from tests.conftest import REPO

SAMPLE = REPO / "sample_blends" / "humanoid_walk_wave.blend"
COMMON = ["armature", "action", "source_actions", "frame_start", "frame_end", "fps"]
CLI = ["output", "warnings", "command", "options"]
# What 3f4015f printed, between the common keys and the command line's (plus the keys of options added
# since: transition's scale_root).
OWN = {
    "resample": (["--fps", "30"], ["source_fps", "extra_curves", "quality"]),
    "freeze": (["--bones", "LeftArm", "--rest"], ["bones", "frozen_frames", "quality"]),
    "splice": (["--upper", "Wave"], ["root_bone", "lower_action", "upper_action", "quality"]),
    "transition": (["--to", "Wave"], ["from_action", "to_action", "cut_a", "cut_b", "blend_frames", "method",
                                      "align", "scale_root", "quality"]),
    "reach": (["--bone", "LeftHand", "--target", "0.5,-0.3,1.2", "--range", "10:30"],
              ["bone", "chain", "target", "hold", "range", "blend", "reached_frames", "unreached_frames", "max_miss_m",
               "max_reach_m", "quality"]),
    "mirror": ([], ["axis", "pairs", "centre", "unpaired", "asymmetric", "quality"]),
}


@pytest.mark.parametrize("command", sorted(OWN))
def test_json_keys_are_as_before(bpy, tmp_path, command):
    if not SAMPLE.is_file():
        pytest.skip("sample_blends/humanoid_walk_wave.blend is missing (scripts/make_samples.py)")
    from addon.cli import commands
    from addon.cli.parser import parse_args
    flags, own = OWN[command]
    data = commands.run(parse_args([command, str(SAMPLE), *flags, "-o", str(tmp_path / "out.blend")])).data
    assert list(data) == COMMON + own + CLI
    assert data["armature"] == "Humanoid" and data["source_actions"][0] == "Walk" and data["command"] == command
    assert data["fps"] == (30.0 if command == "resample" else 120.0)
