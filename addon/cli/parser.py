"""The argument parser: ``info`` and ``positions``, and one subcommand per edit of the
registry (``addon.core.edits.EDIT_NAMES``, read without bpy), generated from the edit's options
declaration (``addon.core.options``).
"""
from __future__ import annotations

import argparse
import os
import re
from collections.abc import Callable
from typing import Any, NoReturn, TypeAlias

from ..core.edits import spec_named, specs
from ..core.errors import InputError
from ..core.options import Field, Options, fields


class UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, no usage dump
        raise UsageError(f"{message} (see {self.prog} --help)")


def parse_args(argv: list[str]) -> argparse.Namespace:
    """Parse a command line; a value that starts with a minus and a digit (``--range -15:-5``,
    ``--offset -3``) is the value of the flag before it, not a flag of its own."""
    args = build_parser().parse_args(_join_negative_values(_dash_files([str(a) for a in argv])))
    _check_repeated_required(args)
    return args


def _check_repeated_required(args: argparse.Namespace) -> None:
    """A required list of names needs ``--bones A,B`` or ``--bone A`` (argparse cannot say "one or both")."""
    edit = spec_named(getattr(args, "command", None) or "")
    if edit is None:
        return
    for f in fields(edit.options):
        repeat = _repeat_flag(f)
        if repeat and f.spec.cli is not None and f.spec.cli.required and getattr(args, _dest(f, 0), None) is None \
                and not getattr(args, _dest(f, "each"), None):
            raise UsageError(f"the following arguments are required: {f.flag} (or {repeat} NAME, repeatable) "
                             f"(see motion {edit.name} --help)")


def _dash_files(argv: list[str]) -> list[str]:
    """A motion file whose name starts with a minus (``-take.bvh``) is a file, not a flag, when it exists:
    given to argparse as ``./-take.bvh``."""
    return [os.path.join(".", a) if a.startswith("-") and os.path.splitext(a)[1].lower() in _MOTION_SUFFIXES
            and os.path.lexists(a) else a for a in argv]


_MOTION_SUFFIXES = (".bvh", ".fbx", ".glb", ".gltf", ".blend")


def _join_negative_values(argv: list[str]) -> list[str]:
    out: list[str] = []
    for token in argv:
        after_flag = out and out[-1].startswith("--") and "=" not in out[-1]
        if after_flag and (_NEGATIVE.match(token) or (out[-1] in _DASH_VALUES and token.startswith("-"))):
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


_NEGATIVE = re.compile(r"^-[0-9.]")
_DASH_VALUES = ("--fbx-bone-axes",)     # whose value may start with a minus: --fbx-bone-axes -Z,X


def build_parser() -> argparse.ArgumentParser:
    edits = specs()             # the registry's words and options: no bpy to build the parser or --help
    p = _Parser(prog="motion", description="Edit armature motion: info, positions, "
                                           + ", ".join(e.name for e in edits) + ".")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    info = sub.add_parser("info", help="armatures, bones, actions and scene fps of a file")
    add_input(info)
    info.add_argument("--json", action="store_true", help="print one JSON object")

    pos = sub.add_parser("positions", help="world positions of every joint at every frame")
    add_input(pos)
    add_armature(pos)
    pos.add_argument("--action", metavar="X", help="action to read (default: the armature's)")
    pos.add_argument("--frames", metavar="A:B", help="Blender frame range (default: the action's)")
    pos.add_argument("--out", required=True, help="output .npz or .csv")
    pos.add_argument("--json", action="store_true", help="print a JSON summary")

    # Listed for --help; ``motion batch ...`` is dispatched before this parser (addon.cli.main).
    sub.add_parser("batch", add_help=False,
                   help="run one of these commands over a whole motion library, in parallel (batch --help)")
    for edit in edits:
        e = sub.add_parser(edit.name, help=edit.description[0].lower() + edit.description[1:])
        add_input(e)
        add_armature(e)
        add_options(e, edit.options)
        add_output(e)
    return p


def add_input(p: argparse.ArgumentParser) -> None:
    """IN and how BVH and FBX files are imported."""
    p.add_argument("input", metavar="IN", help=".blend, or .bvh, .fbx, .glb or .gltf imported with Blender's importer")
    p.add_argument("--bvh-scale", type=float, default=1.0, metavar="S", help="BVH import scale (default 1)")
    p.add_argument("--fbx-scale", type=float, default=1.0, metavar="S", help="FBX import scale (default 1)")
    p.add_argument("--fbx-bone-axes", default="Y,X", metavar="P,S",
                   help="FBX primary and secondary bone axes (default Y,X: Blender's)")
    p.add_argument("--fbx-auto-bone-orientation", action="store_true",
                   help="let the FBX importer re-orient bones (off: the file's bone axes are kept)")


def import_options(args: argparse.Namespace) -> Any:
    """The ImportOptions the IN flags describe (checked when a file is imported)."""
    from ..blender.importers import ImportOptions
    axes = [a.strip() for a in str(args.fbx_bone_axes).upper().split(",")]
    if len(axes) != 2 or not all(axes):
        raise InputError(f"--fbx-bone-axes expects two axes, PRIMARY,SECONDARY (such as Y,X or -Z,X), "
                         f"got {args.fbx_bone_axes!r}")
    return ImportOptions(scale=float(args.fbx_scale), automatic_bone_orientation=bool(args.fbx_auto_bone_orientation),
                         primary_bone_axis=axes[0], secondary_bone_axis=axes[1])


def add_armature(p: argparse.ArgumentParser) -> None:
    """``--armature``."""
    p.add_argument("--armature", metavar="A", help="armature object (implied when there is one)")


def add_output(p: argparse.ArgumentParser) -> None:
    """``-o OUT.blend``, ``--in-place`` and ``--json``."""
    p.add_argument("-o", "--output", required=True, metavar="OUT.blend", help="output file")
    p.add_argument("--in-place", action="store_true", help="allow OUT to be IN")
    p.add_argument("--json", action="store_true", help="print one JSON object")


# --------------------------------------------------------------------------- options <-> arguments

# One way the CLI writes a field: (flag, metavar, help, parse: (text, flag) -> value, or None)
_Spelling: TypeAlias = tuple[str, str | None, str, Callable[[str, str], Any] | None]


def _dest(f: Field, spelling: int | str = 0) -> str:
    return f"opt.{f.name}.{spelling}"


def _spellings(f: Field) -> list[_Spelling]:
    """(flag, metavar, help, parse) of every way the CLI writes the field."""
    cli = f.spec.cli
    if cli is None:
        return []
    return [(f.flag, cli.metavar, cli.help or f.spec.description.lower(), cli.parse)] + list(cli.extra)


def _repeat_flag(f: Field) -> str | None:
    """A second flag of the field giving one value per use (``--bone NAME`` repeated for ``--bones``: a
    name with a comma in it can be given), when its kind has one and the field no parser of its own."""
    if f.spec.cli is None or f.spec.cli.parse is not None:
        return None
    return f.kind.repeat_flag(f.flag)


def add_options(p: argparse.ArgumentParser, options_type: type[Options]) -> None:
    """Arguments for every field of ``options_type`` that the CLI has."""
    groups: dict[str, argparse._MutuallyExclusiveGroup] = {}
    for f in fields(options_type):
        cli = f.spec.cli
        if cli is None:
            continue
        target = p
        repeat = _repeat_flag(f)     # its requirement is checked by parse_args: either spelling will do
        if cli.group:
            if cli.group not in groups:
                required = any(g.spec.cli and g.spec.cli.group == cli.group and g.spec.cli.required
                               for g in fields(options_type))
                groups[cli.group] = p.add_mutually_exclusive_group(required=required)
            target = groups[cli.group]
        if cli.choice_flags:
            by_id = {c.id: c for c in f.spec.choices}
            for cid in cli.choice_flags:
                target.add_argument(f"--{cid}", dest=_dest(f), action="store_const", const=cid,
                                    help=cli.choice_help.get(cid)
                                    or f"{f.spec.label.lower()}: {by_id[cid].description.lower()}")
            continue
        for i, (flag, metavar, help_text, _parse) in enumerate(_spellings(f)):
            kw = f.kind.cli_arguments(metavar or f.name.upper(), cli.required and not cli.group and not repeat)
            target.add_argument(flag, dest=_dest(f, i), help=help_text, **kw)
        if repeat:
            target.add_argument(repeat, dest=_dest(f, "each"), action="append", metavar="NAME",
                                help=f"one name (repeat the flag for more; the name may hold commas): "
                                     f"the same as {f.flag}")


def options_from_args(options_type: type[Options], args: argparse.Namespace) -> Options:
    """The validated options of a parsed edit command (defaults from the declaration)."""
    values: dict = {}
    for f in fields(options_type):
        cli = f.spec.cli
        if cli is None:
            continue
        if cli.choice_flags:
            given = getattr(args, _dest(f), None)
            if given is not None:
                values[f.name] = given
            continue
        for i, (flag, _metavar, _help, parse) in enumerate(_spellings(f)):
            raw = getattr(args, _dest(f, i), None)
            if raw is None or raw is False:
                continue
            values[f.name] = _value(f, raw, flag, parse)
            values.update(cli.sets)
        repeat = _repeat_flag(f)
        each = getattr(args, _dest(f, "each"), None) if repeat else None
        if each:
            names = tuple(n.strip() for n in each)
            if not all(names):
                raise InputError(f"{repeat} needs a name, got an empty one")
            values[f.name] = tuple(dict.fromkeys(tuple(values.get(f.name, ())) + names))   # with FLAGS A,B
            values.update(cli.sets)
    return options_type(**values).validate()


def _value(f: Field, raw: Any, flag: str, parse: Callable[[str, str], Any] | None) -> Any:
    """The value of what argparse read for ``flag``: the field's own parser, else its kind's."""
    if parse is not None:
        return parse(raw, flag)
    return f.kind.from_cli(raw, flag, f.spec.cli is not None and f.spec.cli.invert)
