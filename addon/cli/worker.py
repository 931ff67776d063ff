"""A batch worker: one long-lived process that imports bpy once and runs single-file commands
(``resample``, ``freeze``, ``splice``, ``transition``, ``positions``) one after another, for
``motion batch`` (``addon.cli.batch``).

Started as ``python addon/cli/worker.py`` with the bpy module, or inside a Blender binary as
``blender --background --factory-startup --python-exit-code 1 --python addon/cli/worker.py --``.
Requests arrive on stdin, one JSON object per line; each answer is one line on the original
stdout, prefixed with ``PREFIX`` (Blender prints its banner and its importers' chatter on the
C-level stdout: fd 1 is pointed at stderr once the protocol has its own copy of it, and the
parent ignores stdout lines without the prefix).

A request is ``{"id", "argv", "output", "sidecar", "recipe", "cwd"}``: ``argv`` is the whole
single-file command line (``[COMMAND, IN, ..., "-o", OUT]``, IN and OUT absolute), ``cwd`` the folder
the batch was started in (where relative paths in the options resolve). The worker removes any
temporary left by an interrupted write of ``output``, claims ``output`` with a pending sidecar, runs
the command (which opens the input in a reset Blender and writes ``output`` atomically), then writes
the sidecar atomically: the recipe and the output's sha256. The answer is
``{"id", "status": "done" | "failed", "seconds", "error"}``. A closed stdin, or the parent's end,
ends the worker.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import signal
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path
from typing import IO, Any

if __package__:     # (run as a script, this file only imports its package's copy: _script_main)
    from ..core import atomic

PREFIX = "\x1emotion-batch "
SIDECAR_SUFFIX = ".motion.json"     # OUT.blend -> OUT.blend.motion.json


def sha256_file(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


def leftovers(path: str | os.PathLike) -> list[str]:
    """Temporaries an interrupted atomic write of ``path`` may have left beside it (``core.atomic``:
    ``.STEM-PID-XXXXXXXX.SUFFIX``, Blender's ``...@`` and ``...1`` of it)."""
    return atomic.leftovers(path)


def remove_leftovers(*paths: str | os.PathLike) -> None:
    """Remove them, whoever wrote them: the batch holds the output folder's lock."""
    atomic.remove_leftovers(*paths)


def write_record(sidecar: str, record: dict[str, Any]) -> None:
    """Write a sidecar atomically (plain files: no bpy needed)."""
    text = json.dumps(record, indent=1, sort_keys=True).encode() + b"\n"
    fd, tmp = tempfile.mkstemp(prefix=atomic.temporary_prefix(sidecar), suffix=Path(sidecar).suffix,
                               dir=os.path.dirname(os.path.abspath(sidecar)))
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(text)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, sidecar)
    finally:
        if os.path.lexists(tmp):
            os.unlink(tmp)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def claim(output: str, sidecar: str, recipe: dict | None) -> None:
    """A sidecar that claims ``output`` before it is written (``pending``: not up to date), so that an
    output a kill left without its final record is still known as this batch's own."""
    write_record(sidecar, {"recipe": recipe, "output": os.path.basename(output), "pending": True})


def release_claim(output: str, sidecar: str, recipe: dict | None = None) -> None:
    """After a failure: no claim is left on an output that does not exist; with the ``recipe``, an older
    output stays claimed and is no longer up to date (its record is pending again)."""
    if not os.path.lexists(output):
        if os.path.lexists(sidecar):
            with contextlib.suppress(OSError):
                os.unlink(sidecar)
    elif recipe is not None:
        with contextlib.suppress(OSError):
            claim(output, sidecar, recipe)


def _flush_output() -> None:
    """Flush what Blender printed (C stdio) and Python's streams, so the logs keep their order."""
    try:
        import ctypes
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass


def run_item(request: dict[str, Any]) -> dict[str, Any]:
    """Run one request in this process (bpy imported); never raises for a bad file."""
    from ..core.errors import InputError
    from . import commands
    from .parser import UsageError, parse_args

    t0 = time.perf_counter()
    output, sidecar = request["output"], request["sidecar"]
    answer: dict[str, Any] = {"id": request["id"], "status": "failed", "error": None}
    try:
        _enter_batch_folder(request.get("cwd"))
        remove_leftovers(output, sidecar)
        os.makedirs(os.path.dirname(os.path.abspath(output)), exist_ok=True)
        claim(output, sidecar, request["recipe"])
        commands.run(parse_args(request["argv"]))
        write_record(sidecar, {"recipe": request["recipe"], "output": os.path.basename(output),
                               "output_sha256": sha256_file(output)})
        answer["status"] = "done"
    except (InputError, UsageError) as exc:
        answer["error"] = str(exc)
    except Exception as exc:  # noqa: BLE001 - one bad file must not end the batch
        traceback.print_exc(file=sys.stderr)
        answer["error"] = f"unexpected failure: {type(exc).__name__}: {exc}"
    finally:
        _flush_output()
    if answer["status"] != "done":
        release_claim(output, sidecar, request["recipe"])
    answer["seconds"] = round(time.perf_counter() - t0, 4)
    return answer


def _enter_batch_folder(cwd: str | None) -> None:
    """Relative paths in the command's options mean what they meant where the batch was started,
    on every machine (a Dask worker runs in a folder of its own)."""
    from ..core.errors import InputError
    if cwd is None:
        return
    try:
        os.chdir(cwd)
    except OSError as exc:
        raise InputError(f"the folder the batch runs in, {cwd}, cannot be entered on this machine "
                         f"({exc.strerror}): relative paths in the options cannot be resolved") from None


def _exit_with_parent() -> None:
    """End this worker when its parent is gone (a Dask worker process that ended, a killed batch):
    a file it would still write is no one's (whatever it left is removed by the next run)."""
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.2)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="motion-batch-parent").start()


def serve(stdin: IO[str] | None = None) -> int:
    """The worker's loop: answer requests from stdin until it closes."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # the parent decides when a worker stops
    _exit_with_parent()
    sys.stdout.flush()
    proto = os.fdopen(os.dup(1), "w", encoding="utf-8")
    os.dup2(2, 1)                                     # Blender's prints (and ours) go to stderr
    lines = stdin if stdin is not None else sys.stdin

    def send(message: dict[str, Any]) -> None:
        proto.write(PREFIX + json.dumps(message) + "\n")
        proto.flush()

    import bpy
    from . import commands  # noqa: F401 - imports the add-on and the edits once
    try:
        send({"ready": True, "pid": os.getpid(), "blender": bpy.app.version_string})
        for line in lines:
            if not line.strip():
                continue
            send(run_item(json.loads(line)))
    except BrokenPipeError:     # the parent is gone
        return 0
    return 0


def _script_main() -> int:
    """``python addon/cli/worker.py`` / ``blender ... --python addon/cli/worker.py``: make the package
    importable (its folder's parent), then serve from the package's copy of this module."""
    root = str(Path(__file__).resolve().parents[2])
    if root not in sys.path:
        sys.path.insert(0, root)
    package = Path(__file__).resolve().parents[1].name   # "addon"
    module = __import__(f"{package}.cli.worker", fromlist=["serve"])
    return module.serve()


if __name__ == "__main__":
    sys.exit(_script_main())
