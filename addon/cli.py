"""Command line: ``python -m addon.cli COMMAND ...`` with the bpy module,
``blender --background --python scripts/motion_cli.py -- COMMAND ...`` with a Blender
binary, or ``blender --command motion COMMAND ...`` once the extension is installed.

Errors the user can fix print one ``error: ...`` line on stderr and exit with 2;
unexpected failures exit with 1. Input files are never modified.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import traceback

EXIT_USAGE = 2
EXIT_FAILURE = 1


class UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        raise UsageError(f"{message} (see {self.prog} --help)")


def build_parser():
    p = _Parser(prog="motion", description="Edit armature motion: info, positions, resample, freeze, splice.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    info = sub.add_parser("info", help="armatures, bones, actions and scene fps of a file")
    _add_input(info)
    info.add_argument("--json", action="store_true", help="print one JSON object")

    pos = sub.add_parser("positions", help="world positions of every joint at every frame")
    _add_input(pos)
    _add_pick(pos)
    pos.add_argument("--frames", metavar="A:B", help="Blender frame range (default: the action's)")
    pos.add_argument("--out", required=True, help="output .npz or .csv")
    pos.add_argument("--json", action="store_true", help="print a JSON summary")

    from .blender import commands
    commands.add_edit_parsers(sub, _add_input, _add_pick)
    return p


def _add_input(p):
    p.add_argument("input", metavar="IN", help=".blend, or .bvh imported with Blender's importer")
    p.add_argument("--bvh-scale", type=float, default=1.0, metavar="S", help="BVH import scale (default 1)")


def _add_pick(p):
    p.add_argument("--armature", metavar="A", help="armature object (implied when there is one)")
    p.add_argument("--action", metavar="X", help="action to read (default: the armature's)")


def _flush_c_stdio():
    """Flush C's stdio buffers (Blender's own prints) before file descriptors move."""
    try:
        import ctypes
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def _stdout_to_stderr():
    """Blender prints to the C-level stdout; keep it off ours so --json stays parseable."""
    sys.stdout.flush()
    _flush_c_stdio()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        yield os.fdopen(os.dup(saved), "w")
    finally:
        sys.stdout.flush()
        _flush_c_stdio()
        os.dup2(saved, 1)
        os.close(saved)


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = build_parser().parse_args(argv)
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    from .core.errors import InputError
    from .blender import commands
    out_lines = []
    try:
        with _stdout_to_stderr() as real_stdout:
            result = commands.run(args)
            text = json.dumps(result.data, indent=None, sort_keys=False) if args.json else result.text
            out_lines.append(text)
            real_stdout.write(text + "\n")
            real_stdout.close()
    except (InputError, UsageError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except Exception as exc:  # noqa: BLE001 - the last line of defence of a CLI
        traceback.print_exc(file=sys.stderr)
        print(f"error: unexpected failure: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_FAILURE
    return 0


def script_args(argv=None):
    """Arguments after ``--`` (Blender's launcher), or all of them (plain Python)."""
    argv = sys.argv if argv is None else argv
    return argv[argv.index("--") + 1:] if "--" in argv else argv[1:]



def blender_command(argv):
    """Entry point of ``blender --command motion ...`` (registered by the extension)."""
    return main(list(argv))


if __name__ == "__main__":
    sys.exit(main())
