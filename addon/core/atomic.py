"""The names of the temporary files an atomic write makes beside its output, and finding the ones a
killed process left behind. No bpy: the batch's parent and its Dask tasks use it too.

A write of ``DIR/NAME.SUFFIX`` goes to ``DIR/.STEM-PID-XXXXXXXX.SUFFIX`` (STEM: the first 32
characters of NAME, PID: the writing process, XXXXXXXX: ``tempfile``'s random part) and is renamed
over the output. Blender's save writes that temporary through its own ``TEMPORARY@`` and may leave a
``TEMPORARY1`` backup: a kill during the save leaves the ``@`` file, as big as the whole .blend.
"""
from __future__ import annotations

import os
import re
import threading
from pathlib import Path

TEMP_STEM = 32      # characters of the output's name kept in the temporary's (which must fit NAME_MAX)
_ENDINGS = ("", "1", "@")   # the temporary itself, Blender's backup of it, Blender's own temporary of it

# Set by the CLI's Ctrl+C / SIGTERM handler: an atomic write stops (KeyboardInterrupt) before it writes,
# and before it replaces its output, so that an interrupted command changes nothing.
interrupted = threading.Event()


def stop_if_interrupted() -> None:
    if interrupted.is_set():
        raise KeyboardInterrupt


def temporary_prefix(path: str | os.PathLike[str]) -> str:
    """The prefix ``tempfile.mkstemp`` gets for a temporary of ``path`` (in ``path``'s folder)."""
    return f".{Path(path).stem[:TEMP_STEM]}-{os.getpid()}-"


def _pattern(path: Path) -> re.Pattern[str]:
    # (the PID part is optional: temporaries of versions before it was added have none)
    return re.compile(rf"^\.{re.escape(path.stem[:TEMP_STEM])}-(?:(?P<pid>\d+)-)?[a-z0-9_]{{8}}"
                      rf"{re.escape(path.suffix)}(?:1|@)?$")


def leftovers(path: str | os.PathLike[str], dead_only: bool = False) -> list[str]:
    """Temporaries an interrupted atomic write of ``path`` may have left beside it, sorted; with
    ``dead_only``, only those of processes that are gone (a write running now keeps its own)."""
    p = Path(path)
    try:
        names = os.listdir(p.parent or ".")
    except OSError:
        return []
    pattern = _pattern(p)
    found: list[str] = []
    for name in names:
        m = pattern.match(name)
        if m and not (dead_only and m["pid"] and _alive(int(m["pid"]))):
            found.append(str(p.parent / name))
    return sorted(found)


def remove_leftovers(*paths: str | os.PathLike[str], dead_only: bool = False) -> list[str]:
    """Remove the leftovers of every path; returns what was removed."""
    removed: list[str] = []
    for path in paths:
        for leftover in leftovers(path, dead_only):
            try:
                os.unlink(leftover)
                removed.append(leftover)
            except OSError:
                pass
    return removed


def temporaries_of(tmp: str) -> tuple[str, ...]:
    """``tmp`` and the files Blender's save may make from it."""
    return tuple(tmp + end for end in _ENDINGS)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:     # another user's process
        return True
    return True
