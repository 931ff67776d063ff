"""The CLI parser made from the edits' options declarations (in process, no subprocess)."""
import math

import pytest

from tests.conftest import _bpy

pytestmark = pytest.mark.skipif(_bpy is None, reason="the parser lists the registry's edits (needs bpy)")


def parse(*argv):
    from addon.cli.parser import options_from_args, parse_args
    from addon.blender.edits import edit_named
    args = parse_args(argv)
    return options_from_args(edit_named(args.command).options, args)


def test_every_edit_has_a_subcommand_with_every_declared_flag():
    from addon.blender.edits import EDITS
    from addon.cli.parser import build_parser
    from addon.core.options import fields
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert [e.name for e in EDITS] == [n for n in sub.choices if n not in ("info", "positions", "batch")]
    for edit in EDITS:
        flags = {s for a in sub.choices[edit.name]._actions for s in a.option_strings}
        for f in fields(edit.options):
            if f.spec.cli is None:
                continue
            wanted = ({f"--{c}" for c in f.spec.cli.choice_flags} if f.spec.cli.choice_flags
                      else {f.flag} | {extra[0] for extra in f.spec.cli.extra})
            assert wanted <= flags, (edit.name, f.name, wanted - flags)


def test_resample_targets_and_switches():
    from addon.core.edits.resample import ResampleOptions
    assert parse("resample", "in.bvh", "--fps", "30000/1001", "-o", "o.blend") == ResampleOptions(fps=30000 / 1001)
    assert parse("resample", "in.bvh", "--duration", "2.5", "-o", "o.blend") == \
        ResampleOptions(target="DURATION", duration=2.5)
    opts = parse("resample", "in.bvh", "--factor", "2", "--method", "cubic", "--lowpass", "--keep-scene-fps",
                 "-o", "o.blend")
    assert opts == ResampleOptions(target="FACTOR", factor=2.0, method="cubic", lowpass=True, set_scene=False)
    assert (opts.target_fps(), opts.target_duration(), opts.target_factor()) == (None, None, 2.0)


def test_freeze_value_flags_and_rotations():
    from addon.core.edits.freeze import FreezeOptions
    assert parse("freeze", "in.bvh", "--bones", "A, B", "--rest", "-o", "o.blend") == \
        FreezeOptions(bones=("A", "B"), value="rest")
    opts = parse("freeze", "in.bvh", "--bones", "A", "--euler", "0,0,90:ZYX", "--space", "world",
                 "--range", "-15:-5", "--blend", "4", "-o", "o.blend")
    # 90 degrees about Z: (cos 45, 0, 0, sin 45), w first.
    assert opts.value == "custom" and opts.space == "WORLD" and opts.frame_range == (-15.0, -5.0)
    assert opts.rotation_wxyz == pytest.approx((math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)))
    assert parse("freeze", "in.bvh", "--bones", "A", "--quat", "2,0,0,0", "-o", "o.blend").rotation_wxyz == \
        (1.0, 0.0, 0.0, 0.0)
    assert parse("freeze", "in.bvh", "--bones", "A", "--frame", "12.5", "-o", "o.blend").frame == 12.5


@pytest.mark.parametrize("argv, message", [
    (["resample", "in.bvh", "-o", "o.blend"], "one of the arguments --fps --duration --factor is required"),
    (["resample", "in.bvh", "--fps", "30", "--factor", "2", "-o", "o.blend"], "not allowed with argument"),
    (["freeze", "in.bvh", "--bones", "A", "--rest", "--mean", "-o", "o.blend"], "not allowed with argument"),
    (["freeze", "in.bvh", "-o", "o.blend", "--rest"], "the following arguments are required: --bones"),
    (["splice", "in.bvh", "--upper", "U", "--space", "sideways", "-o", "o.blend"], "invalid choice: 'sideways'"),
])
def test_usage_errors(argv, message):
    from addon.cli.parser import UsageError, parse_args
    with pytest.raises(UsageError, match=message):
        parse_args(argv)


@pytest.mark.parametrize("argv, message", [
    (["resample", "in.bvh", "--fps", "abc", "-o", "o.blend"], "--fps expects a number like 30"),
    (["resample", "in.bvh", "--duration", "-1", "-o", "o.blend"], "Duration must be positive, got -1"),
    (["freeze", "in.bvh", "--bones", "A", "--euler", "1,2", "-o", "o.blend"], "--euler expects 3 comma-separated"),
    (["freeze", "in.bvh", "--bones", "A", "--euler", "1,2,3:XXY", "-o", "o.blend"], "--euler order must be one"),
    (["freeze", "in.bvh", "--bones", "A", "--quat", "0,0,0,0", "-o", "o.blend"], "--quat must not be all zeros"),
    (["freeze", "in.bvh", "--bones", "A", "--range", "10:5", "-o", "o.blend"], "--range 10:5: the end is before"),
    (["freeze", "in.bvh", "--bones", "A", "-o", "o.blend"], "choose what to hold"),
    (["freeze", "in.bvh", "--bones", "A", "--frame", "3", "--offset", "-o", "o.blend"], "an offset needs a target"),
    (["freeze", "in.bvh", "--bones", "A", "--rest", "--blend", "-2", "-o", "o.blend"], "Blend must be at least 0"),
    (["splice", "in.bvh", "--upper", "U", "--weight", "3", "-o", "o.blend"], "Weight must be between 0 and 1"),
    (["splice", "in.bvh", "--upper", "U", "--offset", "x", "-o", "o.blend"], "--offset expects a number"),
])
def test_option_errors_name_the_problem(argv, message):
    from addon.core.errors import InputError
    with pytest.raises(InputError, match=message):
        parse(*argv)


def test_options_json_round_trip():
    from addon.blender.edits import EDITS
    for edit, argv in zip(EDITS, (["--fps", "24"], ["--bones", "A,B", "--euler", "10,20,30", "--range", "3:9"],
                                  ["--upper", "x.bvh:Wave", "--space", "heading"])):
        opts = parse(edit.name, "in.bvh", *argv, "-o", "o.blend")
        assert type(opts).from_json(opts.to_json()) == opts
