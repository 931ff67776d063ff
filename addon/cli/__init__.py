"""Command line: ``python -m addon.cli COMMAND ...`` with the bpy module,
``blender --background --python scripts/motion_cli.py -- COMMAND ...`` with a Blender
binary, or ``blender --command motion COMMAND ...`` once the extension is installed.

Errors the user can fix print one ``error: ...`` line on stderr and exit with 2;
unexpected failures exit with 1. Input files are never modified.

``parser`` builds the argument parser (the edit commands from the edit registry),
``commands`` runs a parsed command; this module only wires them to the process.
"""
from __future__ import annotations

import contextlib
import json
import os
import sys
import traceback
from collections.abc import Iterable, Iterator
from typing import TextIO

from .parser import UsageError, parse_args

EXIT_USAGE = 2
EXIT_FAILURE = 1


def _flush_c_stdio() -> None:
    """Flush C's stdio buffers (Blender's own prints) before file descriptors move."""
    try:
        import ctypes
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def _stdout_to_stderr() -> Iterator[TextIO]:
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


def main(argv: list[str] | None = None) -> int:
    """Run one command line (default: ``sys.argv[1:]``); returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["batch"]:             # its own command line: INPUT... --out-dir DIR -- COMMAND ...
        from . import batch
        return batch.main(argv[1:])
    try:
        args = parse_args(argv)
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    from ..core.errors import InputError
    from . import commands
    try:
        with _stdout_to_stderr() as real_stdout:
            result = commands.run(args)
            text = json.dumps(result.data) if args.json else result.text
            real_stdout.write(text + "\n")
            real_stdout.close()
    except (InputError, UsageError) as exc:
        _flush_c_stdio()        # Blender's prints first: the error line comes last, on a line of its own
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except Exception as exc:  # noqa: BLE001 - the last line of defence of a CLI
        _flush_c_stdio()
        traceback.print_exc(file=sys.stderr)
        print(f"error: unexpected failure: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_FAILURE
    return 0


def script_args(argv: list[str] | None = None) -> list[str]:
    """Arguments after ``--`` (Blender's launcher), or all of them (plain Python)."""
    argv = sys.argv if argv is None else argv
    return argv[argv.index("--") + 1:] if "--" in argv else argv[1:]


def blender_command(argv: Iterable[str]) -> int:
    """Entry point of ``blender --command motion ...`` (registered by the extension)."""
    return main(list(argv))
