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
import threading
import traceback
from collections.abc import Iterable, Iterator
from typing import TextIO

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


EXIT_INTERRUPTED = 130


def main(argv: list[str] | None = None) -> int:
    """Run one command line (default: ``sys.argv[1:]``); returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    with _interrupts_deferred() as interrupted:
        try:
            _import_everything(interrupted)
            if argv[:1] != ["batch"]:
                if interrupted.is_set():
                    raise KeyboardInterrupt
                return _main(argv)
        except KeyboardInterrupt:       # outputs are written atomically: none was changed
            _flush_c_stdio()
            print("error: interrupted: nothing was written", file=sys.stderr)
            return EXIT_INTERRUPTED
        if interrupted.is_set():
            print("batch: interrupted before any work: nothing was written", file=sys.stderr)
            return EXIT_INTERRUPTED
    from . import batch       # its own command line (INPUT... --out-dir DIR -- COMMAND ...) and signals
    return batch.main(argv[1:])


def _import_everything(interrupted: threading.Event) -> None:
    """numpy, bpy and the add-on, once; atomic writes then stop on ``interrupted``."""
    from . import batch, parser  # noqa: F401
    from ..core import atomic
    atomic.interrupted = interrupted
    try:
        from . import commands  # noqa: F401 - bpy and the add-on
    except ImportError:
        pass            # no bpy: the command says so when it needs it


@contextlib.contextmanager
def _interrupts_deferred() -> Iterator[threading.Event]:
    """While a command runs, Ctrl+C and SIGTERM only set the event the block gets (``core.atomic``'s
    ``interrupted``): the command stops where it can stop cleanly (an atomic write checks it before it
    writes and before it replaces anything), never inside numpy's or Blender's C code, where a
    KeyboardInterrupt is printed as a traceback and the process may crash (SIGSEGV in bpy's start-up).
    A second signal stops at once. The main thread only (elsewhere signals are left alone)."""
    import signal
    flag = threading.Event()

    def note(signum: int, frame: object) -> None:
        if flag.is_set():
            raise KeyboardInterrupt
        flag.set()

    # (a handler Blender's C code installed reads as None: it is left as it is, Blender handles that signal)
    ours = [s for s in (signal.SIGINT, signal.SIGTERM) if signal.getsignal(s) is not None]
    try:
        previous = {s: signal.signal(s, note) for s in ours}
    except ValueError:
        yield flag
        return
    try:
        yield flag
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        flag.clear()


def _main(argv: list[str]) -> int:
    from .parser import UsageError, parse_args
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
