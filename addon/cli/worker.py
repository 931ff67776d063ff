"""A batch worker: one long-lived process that imports bpy once and runs single-file commands
(``resample``, ``freeze``, ``splice``, ``transition``, ``positions``) one after another, for
``motion batch`` (``addon.cli.batch``).

Started as ``python addon/cli/worker.py`` with the bpy module, or inside a Blender binary as
``blender --background --factory-startup --python-exit-code 1 --python addon/cli/worker.py --``.
Requests arrive on stdin, one JSON object per line; each answer is one line on the original
stdout, prefixed with ``PREFIX`` (Blender prints its banner and its importers' chatter on the
C-level stdout: fd 1 is pointed at stderr once the protocol has its own copy of it, and the
parent ignores stdout lines without the prefix).

A request is ``{"id", "argv", "output", "sidecar", "recipe"}``: ``argv`` is the whole single-file
command line (``[COMMAND, IN, ..., "-o", OUT]``). The worker removes the old sidecar and any
temporary left by an interrupted write of ``output``, runs the command (which opens the input in
a reset Blender and writes ``output`` atomically), then writes the sidecar atomically: the recipe
and the output's sha256. The answer is ``{"id", "status": "done" | "failed", "seconds", "error"}``.
A closed stdin ends the worker.
"""
from __future__ import annotations

import glob
import hashlib
import json
import os
import signal
import sys
import time
import traceback
from pathlib import Path
from typing import IO, Any

PREFIX = "\x1emotion-batch "
SIDECAR_SUFFIX = ".motion.json"     # OUT.blend -> OUT.blend.motion.json
_TEMP_STEM = 32                     # as addon.blender.files: the temporaries' names keep 32 characters of the stem


def sha256_file(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


def leftovers(path: str | os.PathLike) -> list[str]:
    """Temporaries an interrupted atomic write of ``path`` may have left beside it
    (``.STEM-XXXXXXXX.SUFFIX``, and Blender's ``...blend1`` backup of one)."""
    p = Path(path)
    pattern = str(p.parent / glob.escape("." + p.stem[:_TEMP_STEM] + "-")) + "?" * 8 + glob.escape(p.suffix)
    return sorted(glob.glob(pattern) + glob.glob(pattern + "1"))


def remove_leftovers(*paths: str | os.PathLike) -> None:
    for path in paths:
        for leftover in leftovers(path):
            try:
                os.unlink(leftover)
            except OSError:
                pass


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
    from ..blender import files

    t0 = time.perf_counter()
    output, sidecar = request["output"], request["sidecar"]
    answer: dict[str, Any] = {"id": request["id"], "status": "failed", "error": None}
    try:
        if os.path.lexists(sidecar):
            os.unlink(sidecar)
        remove_leftovers(output, sidecar)
        os.makedirs(os.path.dirname(os.path.abspath(output)), exist_ok=True)
        commands.run(parse_args(request["argv"]))
        record = {"recipe": request["recipe"], "output": os.path.basename(output),
                  "output_sha256": sha256_file(output)}
        text = json.dumps(record, indent=1, sort_keys=True).encode() + b"\n"
        files.write_atomically(sidecar, lambda fh: fh.write(text))
        answer["status"] = "done"
    except (InputError, UsageError) as exc:
        answer["error"] = str(exc)
    except Exception as exc:  # noqa: BLE001 - one bad file must not end the batch
        traceback.print_exc(file=sys.stderr)
        answer["error"] = f"unexpected failure: {type(exc).__name__}: {exc}"
    finally:
        _flush_output()
    answer["seconds"] = round(time.perf_counter() - t0, 4)
    return answer


def serve(stdin: IO[str] | None = None) -> int:
    """The worker's loop: answer requests from stdin until it closes."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # the parent decides when a worker stops
    sys.stdout.flush()
    proto = os.fdopen(os.dup(1), "w", encoding="utf-8")
    os.dup2(2, 1)                                     # Blender's prints (and ours) go to stderr
    stdin = stdin or sys.stdin

    def send(message: dict[str, Any]) -> None:
        proto.write(PREFIX + json.dumps(message) + "\n")
        proto.flush()

    import bpy
    from . import commands  # noqa: F401 - imports the add-on and the edits once
    try:
        send({"ready": True, "pid": os.getpid(), "blender": bpy.app.version_string})
        for line in stdin:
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
