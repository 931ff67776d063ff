"""``motion batch``: run one single-file command over a whole motion library, in parallel.

    motion batch INPUT... --out-dir DIR [--jobs N] [--scheduler tcp://HOST:PORT] [--report FILE.json]
                 [--force] [--json] [--format npz|csv] [--verbose] -- COMMAND [OPTIONS]

COMMAND is ``resample``, ``freeze``, ``splice``, ``transition`` or ``positions`` with its usual
options except IN and ``-o``/``--out``. The command line is checked once before any work (a usage
error exits with 2 and one ``error:`` line, nothing written).

Inputs are files, folders (searched recursively for .bvh, .fbx, .glb, .gltf and .blend, the output folder left
out), glob patterns and ``@LIST`` files (one path per line, relative to the list's folder; blank
lines and ``#`` comments skipped; UTF-8 with or without a byte order mark). Each output mirrors its
input's relative path under DIR: a folder's files relative to the folder, a file or glob match as
written when that is a relative path inside the current folder (else its name alone), a list's
entries likewise relative to the list's folder; the suffix becomes .blend (``positions``: .npz, or
.csv with ``--format csv``). Two inputs that would write one output are a usage error. Never taken
as inputs (listed in the report's ``skipped`` with the reason): what is in DIR, an earlier batch's
outputs (a file with a sidecar), what is not a regular file (a FIFO would hang the batch).

The batch writes only what it owns: DIR is locked (``DIR/.motion-batch.lock``: pid and host, flock)
for one batch at a time; an existing file in DIR that no sidecar claims is a usage error unless
``--force``; no output leads out of DIR through a symbolic link; ``--report`` is never a file the
batch reads or writes, and is checked writable before any work.

Every output gets a sidecar ``OUT.motion.json``, written atomically before the output (a pending
claim) and after it, with what made it: the input's sha256, the command and its parsed options,
every import option, the sha256 of files the options read (``--upper``, ``--to``), the add-on
version, and the output's own sha256. A rerun skips items whose sidecar matches (``up-to-date``)
and redoes the rest; ``--force`` redoes all.

Work runs in worker processes (``addon.cli.worker``) that import bpy once and process many files
each; a worker that dies, or is killed while it starts, is replaced and its file retried once, then
recorded as failed. With ``--scheduler`` the same requests (absolute paths) go to a Dask distributed
cluster instead: each Dask worker process keeps its own worker subprocesses (bpy never runs in Dask's
threads); the task is sent by value (the scheduler needs nothing of this package), and stops, killing
its worker, when the batch sets its stop event (Ctrl+C) or the scheduler is gone.

Exit status: 0 when every item is done or up to date, 3 when some failed (listed at the end), 2 for a
usage error before any work, 1 for an unexpected failure (workers that never start), 130 when
interrupted (one line; what was finished stays finished; a rerun resumes).
"""
from __future__ import annotations

import argparse
import atexit
import builtins
import contextlib
import glob
import json
import logging
import os
import queue
import re
import signal
import socket
import stat
import subprocess
import sys
import tempfile
import threading
import time
import traceback
import types
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .worker import PREFIX, SIDECAR_SUFFIX, release_claim, remove_leftovers, sha256_file

EXIT_OK, EXIT_FAILURE, EXIT_USAGE, EXIT_SOME_FAILED, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
INPUT_SUFFIXES = (".bvh", ".fbx", ".glb", ".gltf", ".blend")
STATUSES = ("done", "up-to-date", "failed")
_OUTPUT_FLAGS = ("-o", "--output", "--out", "--in-place", "--json")
_PLACEHOLDER_IN = "__motion_batch_input__.bvh"
_PLACEHOLDER_OUT = "__motion_batch_output__"
_WORKER_SCRIPT = Path(__file__).resolve().with_name("worker.py")
_ROOT = Path(__file__).resolve().parents[2]


class BatchUsageError(Exception):
    """A usage error found before any work: exit 2, one ``error:`` line."""


class WorkerDied(Exception):
    """The worker process ended while it held a request (killed, crashed)."""


class WorkerStartError(Exception):
    """A worker process could not start (killed while it started, no bpy, a broken installation)."""


class NoWorkerStarts(Exception):
    """Worker processes fail to start again and again and none ever did: the batch cannot run."""


class WorkerCancelled(Exception):
    """The batch stopped (Ctrl+C, a dead Dask scheduler) while a worker held a request."""


# --------------------------------------------------------------------------- the plan


@dataclass
class Item:
    index: int
    input: str          # as found (what the report says)
    rel: str            # the relative path mirrored under DIR (what progress lines say)
    output: str         # absolute
    status: str = ""
    seconds: float = 0.0
    error: str | None = None
    recipe: dict | None = None

    @property
    def sidecar(self) -> str:
        return self.output + SIDECAR_SUFFIX

    @property
    def source(self) -> str:
        """The input as an absolute path: what workers are sent (a Dask worker runs in another folder)."""
        return os.path.abspath(self.input)

    def report(self) -> dict:
        return {"input": self.input, "output": self.output, "status": self.status,
                "seconds": round(self.seconds, 4), "error": self.error}


@dataclass
class Plan:
    command: str
    command_argv: list[str]         # the options after COMMAND, as given
    options: dict                   # the parsed options (what the sidecar compares)
    option_files: dict[str, str]    # {path: sha256} of the files the options read
    out_dir: Path
    out_flag: str
    items: list[Item]
    jobs: int
    scheduler: str | None
    report: str | None
    force: bool
    json: bool
    verbose: bool
    version: str = ""
    lists: list[str] = field(default_factory=list)      # the @LIST files read
    skipped: list[dict] = field(default_factory=list)   # {input, reason} of what was found and not taken
    cwd: str = field(default_factory=os.getcwd)
    stop_event: str = ""                                # the Dask event that tells running tasks to stop

    def argv(self, item: Item) -> list[str]:
        return [self.command, item.source, *self.command_argv, self.out_flag, item.output]

    def request(self, item: Item) -> dict:
        return {"id": item.index, "argv": self.argv(item), "output": item.output, "sidecar": item.sidecar,
                "recipe": item.recipe, "cwd": self.cwd, "stop_event": self.stop_event,
                "module": __name__, "root": str(_ROOT)}


def _batch_parser() -> argparse.ArgumentParser:
    from .parser import _Parser
    p = _Parser(prog="motion batch", description="Run one command over many files: "
                "motion batch INPUT... --out-dir DIR [options] -- COMMAND [OPTIONS]")
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="files, folders, glob patterns or @LIST")
    p.add_argument("--out-dir", required=True, metavar="DIR", help="where the outputs go (mirroring the inputs)")
    p.add_argument("--jobs", "-j", type=int, default=None, metavar="N",
                   help="worker processes (default: the number of cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a Dask scheduler (tcp://HOST:PORT) to run the items on")
    p.add_argument("--report", metavar="FILE.json", help="write the report to this file")
    p.add_argument("--force", action="store_true", help="redo outputs that are up to date")
    p.add_argument("--json", action="store_true", help="print the report as one JSON object on stdout")
    p.add_argument("--format", choices=("npz", "csv"), default="npz", help="positions: the output format")
    p.add_argument("--verbose", "-v", action="store_true", help="also say which worker runs which file")
    return p


def plan_batch(argv: list[str]) -> Plan:
    """Parse and check the whole command line; raises BatchUsageError (nothing is written)."""
    from ..core.errors import InputError
    from .parser import UsageError
    ns, command_line = _parse_batch_line([str(a) for a in argv])
    if ns.jobs is not None and ns.jobs < 1:
        raise BatchUsageError(f"--jobs must be at least 1, got {ns.jobs}")
    if ns.scheduler:
        check_scheduler_address(ns.scheduler)
    else:
        _check_blender_binary()
    try:
        command, options, option_files, out_flag = _check_command(command_line, ns.format)
    except (UsageError, InputError) as exc:
        raise BatchUsageError(str(exc)) from None
    out_dir = _check_out_dir(Path(ns.out_dir))
    suffix = "." + ns.format if command == "positions" else ".blend"
    items, lists, skipped = _items(ns.inputs, out_dir, suffix)
    _check_outputs(items, option_files, out_dir)
    if ns.report:
        protected = [i.input for i in items] + [i.output for i in items] + [i.sidecar for i in items]
        _check_report(ns.report, protected + lists + list(option_files) + [str(out_dir / LOCK_NAME)])
    jobs = ns.jobs or os.cpu_count() or 1
    return Plan(command, command_line[1:], options, option_files, out_dir, out_flag, items, jobs, ns.scheduler,
                ns.report, ns.force, ns.json, ns.verbose, version=addon_version(), lists=lists, skipped=skipped)


def _parse_batch_line(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    """(the batch's own options, COMMAND and its options)."""
    from .parser import UsageError
    if "--" not in argv:
        if any(a in ("-h", "--help") for a in argv):
            _batch_parser().print_help()
            raise SystemExit(0)
        raise BatchUsageError("batch needs the command after '--': motion batch INPUT... --out-dir DIR -- "
                              "COMMAND [OPTIONS]")
    cut = argv.index("--")
    try:
        ns = _batch_parser().parse_args(_dash_inputs(argv[:cut]))
    except UsageError as exc:
        raise BatchUsageError(str(exc)) from None
    if not argv[cut + 1:]:
        raise BatchUsageError("batch: no COMMAND after '--'")
    return ns, argv[cut + 1:]


def _dash_inputs(argv: list[str]) -> list[str]:
    """An INPUT whose name starts with '-' (``-take.bvh``) is a file, not an option, when it exists and
    is no option of batch's: given as ``./-take.bvh`` (which mirrors as ``-take.bvh``)."""
    actions = _batch_parser()._actions
    flags = {s for a in actions for s in a.option_strings}
    take_values = {s for a in actions if a.nargs != 0 for s in a.option_strings}
    out = []
    for i, token in enumerate(argv):
        value_of_flag = i > 0 and argv[i - 1] in take_values
        if token.startswith("-") and token.split("=", 1)[0] not in flags and not value_of_flag \
                and os.path.lexists(token):
            token = os.path.join(".", token)
        out.append(token)
    return out


def check_scheduler_address(address: str) -> None:
    """``SCHEME://HOST:PORT`` with a scheme Dask knows and a port that can be one, before connecting
    (a bad one made ``distributed`` raise tracebacks, then hang 20 s at exit)."""
    m = re.fullmatch(r"(?P<scheme>[a-z]+)://(?P<host>\[[0-9a-fA-F:]+\]|[^:/\s]+)(?::(?P<port>[0-9]+))?/?", address)
    schemes = ("tcp", "tls", "ws", "wss", "ucx")
    if m is None or m["scheme"] not in schemes:
        raise BatchUsageError(f"--scheduler expects an address such as tcp://HOST:8786 ({', '.join(schemes)}), "
                              f"got {address!r}")
    if m["port"] is not None and not 1 <= int(m["port"]) <= 65535:
        raise BatchUsageError(f"--scheduler: the port must be between 1 and 65535, got {m['port']}")


def _check_blender_binary() -> None:
    """``MOTION_TOOLKIT_BLENDER``, when set, must name a Blender binary that can be run."""
    binary = os.environ.get("MOTION_TOOLKIT_BLENDER")
    if not binary:
        return
    if not os.path.isfile(binary):
        raise BatchUsageError(f"MOTION_TOOLKIT_BLENDER names {binary}, which is not a file: point it at a "
                              f"Blender binary, or unset it to use this Python's bpy module")
    if not os.access(binary, os.X_OK):
        raise BatchUsageError(f"MOTION_TOOLKIT_BLENDER names {binary}, which cannot be run (not executable)")


def _check_command(command_line: list[str], fmt: str) -> tuple[str, dict, dict[str, str], str]:
    """Parse COMMAND and its options once, as every item will: (command, parsed options, {option file:
    sha256}, the output flag)."""
    from ..blender import files
    from ..blender.edits import EDITS
    from ..core.options import parse_frame_range
    from .parser import UsageError, options_from_args, parse_args
    command, opts = command_line[0], command_line[1:]
    names = [e.name for e in EDITS] + ["positions"]
    if command not in names:
        raise UsageError(f"batch: COMMAND must be one of {', '.join(names)}, got {command!r}")
    for token in opts:
        flag = token.split("=", 1)[0]
        if flag in _OUTPUT_FLAGS or (token.startswith("-o") and not token.startswith("--")):
            raise UsageError(f"batch: {flag} is not a batch option: outputs go under --out-dir "
                             f"(and --json goes before '--')")
    out_flag = "--out" if command == "positions" else "-o"
    placeholder = _PLACEHOLDER_OUT + (("." + fmt) if command == "positions" else ".blend")
    args = parse_args([command, _PLACEHOLDER_IN, *opts, out_flag, placeholder])
    if getattr(args, "out" if command == "positions" else "output") != placeholder or args.input != _PLACEHOLDER_IN:
        raise UsageError("batch: give COMMAND's options only (no IN, no output)")
    files.check_bvh_scale(args.bvh_scale)
    options: dict[str, Any] = {"armature": args.armature, **_import_recipe(args)}
    option_paths: list[Path] = []
    if command == "positions":
        if args.frames:
            parse_frame_range(args.frames, "--frames")
        options.update(action=args.action, frames=args.frames, format=fmt)
    else:
        from .commands import option_files
        edit = next(e for e in EDITS if e.name == command)
        parsed = options_from_args(edit.options, args)
        options["options"] = parsed.to_json()
        option_paths = [p for paths in option_files(edit, parsed).values() for p in paths]
    hashes = {}
    for path in option_paths:
        if not path.is_file():
            raise UsageError(f"batch: file not found: {path}")
        hashes[str(path)] = sha256_file(path)
    return command, options, hashes, out_flag


def _import_recipe(args: argparse.Namespace) -> dict[str, Any]:
    """How the files are imported, checked once for the whole batch: every one of these changes the
    result, so each is in the sidecar's recipe (a rerun with another one redoes the outputs)."""
    from .parser import import_options
    imports = import_options(args).check()
    return {"bvh_scale": args.bvh_scale, "fbx_scale": imports.scale,
            "fbx_bone_axes": f"{imports.primary_bone_axis},{imports.secondary_bone_axis}",
            "fbx_auto_bone_orientation": imports.automatic_bone_orientation}


def _check_out_dir(out_dir: Path) -> Path:
    """The output folder (absolute) is a folder, or can be made: its nearest existing ancestor is a
    writable folder."""
    out_dir = Path(os.path.abspath(out_dir))
    if out_dir.exists():
        if not out_dir.is_dir():
            raise BatchUsageError(f"--out-dir {out_dir} is not a folder")
        return out_dir
    ancestor = next(p for p in out_dir.parents if os.path.lexists(p))
    if not ancestor.is_dir():
        raise BatchUsageError(f"--out-dir {out_dir} cannot be made: {ancestor} is not a folder")
    if not _can_create_in(ancestor):
        raise BatchUsageError(f"--out-dir {out_dir} cannot be made: the folder {ancestor} is not writable")
    return out_dir


def _can_create_in(folder: Path) -> bool:
    """Can a file be made in ``folder``? (tried: permissions, read-only mounts, root, ACLs all count)"""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".motion-batch-check-", dir=folder)
    except OSError:
        return False
    os.close(fd)
    os.unlink(tmp)
    return True


def _check_report(report: str, protected: list[str]) -> None:
    """``--report`` is checked before any work: a file (or a new name) in a writable folder, and never
    a file the batch reads or writes (an input, the @LIST, an option's file, an output, a sidecar)."""
    path = Path(os.path.abspath(report))
    if path.is_dir():
        raise BatchUsageError(f"--report {report} is a folder: give a file name")
    if path.exists() and not path.is_file():
        raise BatchUsageError(f"--report {report} is not a regular file")
    real = os.path.realpath(path)
    for other in protected:
        if real == os.path.realpath(other) or (path.exists() and _same_file(path, other)):
            raise BatchUsageError(f"--report {report} is a file the batch reads or writes ({other}): "
                                  f"choose another file")
    if not path.parent.is_dir():
        raise BatchUsageError(f"--report: the folder {path.parent} does not exist")
    if not _can_create_in(path.parent):
        raise BatchUsageError(f"--report: cannot write in the folder {path.parent}")


def _same_file(a: Path, b: str) -> bool:
    with contextlib.suppress(OSError):
        return os.path.samefile(a, b)
    return False


def _items(specs: list[str], out_dir: Path, suffix: str) -> tuple[list[Item], list[str], list[dict]]:
    """Expand INPUTs into items (input, relative path, output), in order, each input once; also the
    @LIST files read and what was found but not taken ({input, reason})."""
    found: list[tuple[str, str]] = []       # (input, rel)
    lists: list[str] = []
    for spec in specs:
        if spec.startswith("@"):
            found += _from_list(Path(spec[1:]), out_dir)
            lists.append(spec[1:])
        else:
            found += _expand(spec, Path.cwd(), out_dir, spec)
    items, seen, skipped = [], set(), []
    for inp, rel in found:
        key = os.path.realpath(inp) if os.path.exists(inp) else os.path.abspath(inp)
        if key in seen:
            continue
        seen.add(key)
        reason = _not_an_input(inp, out_dir)
        if reason:
            skipped.append({"input": inp, "reason": reason})
            continue
        out = out_dir / Path(rel).with_suffix(suffix)
        items.append(Item(len(items), inp, rel, str(out)))
    if not items:
        raise BatchUsageError("batch: no input files (.bvh, .fbx, .glb, .gltf or .blend) found in " + " ".join(specs)
                              + "".join(f"; {s['input']}: {s['reason']}" for s in skipped[:3]))
    return items, lists, skipped


def _not_an_input(path: str, out_dir: Path) -> str | None:
    """Why a file found is not taken as an input, or None: what is in the output folder (this batch's
    results), an earlier batch's output (it has a sidecar), or no regular file (a FIFO, a socket or a
    device would hang the batch). A dangling link is taken: its item fails, saying it cannot be read."""
    real = os.path.realpath(path)
    if _inside(real, os.path.realpath(out_dir)):
        return "skipped: it is in --out-dir (the batch's own outputs are never its inputs)"
    if os.path.lexists(path + SIDECAR_SUFFIX):
        return f"skipped: it is the output of an earlier batch (it has a {SIDECAR_SUFFIX} sidecar)"
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return None
    if not stat.S_ISREG(mode):
        kind = ("a FIFO" if stat.S_ISFIFO(mode) else "a socket" if stat.S_ISSOCK(mode)
                else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "not a file")
        return f"skipped: not a regular file ({kind})"
    return None


def _inside(path: str, folder: str) -> bool:
    return path == folder or path.startswith(folder.rstrip(os.sep) + os.sep)


def _from_list(path: Path, out_dir: Path) -> list[tuple[str, str]]:
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()   # a byte order mark is no part of a path
    except OSError as exc:
        raise BatchUsageError(f"cannot read the list @{path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise BatchUsageError(f"the list @{path} is not UTF-8 text (byte {exc.start})") from None
    base = path.parent
    found = []
    for line in lines:
        entry = line.strip()
        if not entry or entry.startswith("#"):
            continue
        full = entry if os.path.isabs(entry) else str(base / entry)
        found += _expand(full, base, out_dir, f"@{path}: {entry}", written=entry)
    return found


def _has_magic(text: str) -> bool:
    return any(c in text for c in "*?[")


def _expand(spec: str, base: Path, out_dir: Path, what: str, written: str | None = None) -> list[tuple[str, str]]:
    """One INPUT: a folder, a file or a glob pattern. ``written`` is the path as the user wrote it
    (relative to ``base``), which a file's output mirrors."""
    written = spec if written is None else written
    if os.path.isdir(spec):
        if os.path.realpath(spec) == os.path.realpath(out_dir):
            raise BatchUsageError(f"--out-dir {out_dir} is the input folder {what}: choose another folder")
        return _walk(Path(spec), out_dir)
    if os.path.lexists(spec):
        _check_suffix(spec, what)
        return [(spec, _mirrored(written))]
    if _has_magic(spec):
        matches = sorted(glob.glob(spec, recursive=True))
        if not matches:
            raise BatchUsageError(f"no file matches {what}")
        out: list[tuple[str, str]] = []
        for m in matches:
            if os.path.isdir(m):
                out += _walk(Path(m), out_dir)
            elif Path(m).suffix.lower() in INPUT_SUFFIXES:
                rel_written = m if os.path.isabs(written) else os.path.relpath(m, base)
                out.append((m, _mirrored(rel_written)))
        return out
    raise BatchUsageError(f"input not found: {what}")


def _check_suffix(spec: str, what: str) -> None:
    if Path(spec).suffix.lower() not in INPUT_SUFFIXES:
        raise BatchUsageError(f"{what}: expected a .bvh, .fbx, .glb, .gltf or .blend file (or a folder)")


def _mirrored(written: str) -> str:
    """The relative path an input given as ``written`` keeps under DIR."""
    norm = os.path.normpath(written)
    if os.path.isabs(norm) or norm == ".." or norm.startswith(".." + os.sep):
        return Path(norm).name
    return norm


def _walk(folder: Path, out_dir: Path) -> list[tuple[str, str]]:
    """Files with an input suffix under ``folder`` (recursively, sorted, hidden entries and the output
    folder left out), with their paths relative to ``folder``."""
    out_real = os.path.realpath(out_dir)
    found = []
    for dirpath, dirnames, filenames in os.walk(folder):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith(".")
                             and os.path.realpath(os.path.join(dirpath, d)) != out_real)
        for name in sorted(filenames):
            if name.startswith(".") or Path(name).suffix.lower() not in INPUT_SUFFIXES:
                continue
            full = os.path.join(dirpath, name)
            found.append((full, os.path.relpath(full, folder)))
    return found


def _check_outputs(items: list[Item], option_files: dict[str, str], out_dir: Path) -> None:
    """No two inputs write one output; no output is an input (or a file an option reads); no output or
    sidecar leads out of the output folder through a symbolic link."""
    by_output: dict[str, Item] = {}
    inputs: dict[str, Item | None] = {os.path.realpath(i.input): i for i in items}
    for path in option_files:
        inputs.setdefault(os.path.realpath(path), None)
    out_real = os.path.realpath(out_dir)
    for item in items:
        key = os.path.normcase(os.path.abspath(item.output))
        if key in by_output:
            raise BatchUsageError(f"{by_output[key].input} and {item.input} would both write {item.output}: "
                                  f"rename one, or run them in separate batches")
        by_output[key] = item
        real = os.path.realpath(item.output)
        if real in inputs:
            raise BatchUsageError(f"the output {item.output} would overwrite an input: choose another --out-dir")
        for path in (item.output, item.sidecar):
            if not _inside(os.path.realpath(path), out_real):
                raise BatchUsageError(f"{path} leads out of --out-dir through a symbolic link (to "
                                      f"{os.path.realpath(path)}): the batch writes only inside {out_dir}")


def unclaimed_outputs(plan: Plan) -> list[str]:
    """Outputs (and sidecars) that exist in the output folder and that no sidecar of a batch claims:
    the user's own files, which are not overwritten without ``--force``."""
    found = []
    for item in plan.items:
        record = _read_record(item.sidecar)
        claimed = isinstance(record, dict) and record.get("output") == os.path.basename(item.output)
        if os.path.lexists(item.sidecar) and not claimed:
            found.append(item.sidecar)
        elif os.path.lexists(item.output) and not claimed:
            found.append(item.output)
    return found


def _read_record(sidecar: str) -> Any:
    try:
        with open(sidecar, encoding="utf-8") as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


def addon_version() -> str:
    """The add-on's version from blender_manifest.toml (the extension's root or the repository's)."""
    for folder in (Path(__file__).resolve().parents[2], Path(__file__).resolve().parents[1]):
        manifest = folder / "blender_manifest.toml"
        if manifest.is_file():
            m = re.search(r'^version\s*=\s*"([^"]+)"', manifest.read_text(), re.MULTILINE)
            if m:
                return m.group(1)
    return "unknown"


# --------------------------------------------------------------------------- resuming


def hash_and_check(plan: Plan) -> list[Item]:
    """Give every item its recipe; mark the up-to-date ones, and inputs that cannot be read as failed.
    Returns the items to run."""
    todo = []
    for item in plan.items:
        try:
            digest = sha256_file(item.input)
        except OSError as exc:
            item.status, item.error = "failed", f"cannot read {item.input}: {exc.strerror or exc}"
            continue
        item.recipe = {"input_sha256": digest, "command": plan.command, "options": plan.options,
                       "option_files": plan.option_files, "version": plan.version}
        if not plan.force and up_to_date(item):
            item.status = "up-to-date"
        else:
            todo.append(item)
    return todo


def up_to_date(item: Item) -> bool:
    try:
        with open(item.sidecar) as fh:
            record = json.load(fh)
        return (record.get("recipe") == json.loads(json.dumps(item.recipe))
                and record.get("output_sha256") == sha256_file(item.output))
    except (OSError, ValueError, AttributeError):
        return False


# --------------------------------------------------------------------------- workers


def worker_command() -> list[str]:
    """How to start a worker: under a Blender binary (this process runs inside one, or
    ``MOTION_TOOLKIT_BLENDER`` names one), else this Python with the bpy module."""
    binary = ""
    bpy = sys.modules.get("bpy")
    if bpy is not None and getattr(bpy.app, "binary_path", ""):
        binary = bpy.app.binary_path
    binary = os.environ.get("MOTION_TOOLKIT_BLENDER") or binary
    if binary:
        return [binary, "--background", "--factory-startup", "--python-exit-code", "1",
                "--python", str(_WORKER_SCRIPT), "--"]
    return [sys.executable, str(_WORKER_SCRIPT)]


class Worker:
    """One worker subprocess and its pipes; ``run`` sends a request and waits for its answer (a thread
    reads the worker's protocol lines, so that waiting can stop when the batch stops)."""

    def __init__(self) -> None:
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONUNBUFFERED="1")
        self.log = tempfile.TemporaryFile(mode="w+b", prefix="motion-batch-worker-")
        self.proc = subprocess.Popen(worker_command(), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=self.log, env=env, text=True, encoding="utf-8", bufsize=1,
                                     start_new_session=True)
        self.pid = self.proc.pid
        self.lines: "queue.Queue[str | None]" = queue.Queue()
        threading.Thread(target=self._pump, daemon=True, name=f"batch-worker-{self.pid}").start()
        try:
            hello = self._read()
        except WorkerDied as exc:
            self.close(kill=True)
            raise WorkerStartError(str(exc)) from None
        self.blender = hello.get("blender")

    def _pump(self) -> None:
        with contextlib.suppress(OSError, ValueError):
            for line in self.proc.stdout or ():
                if line.startswith(PREFIX):
                    self.lines.put(line[len(PREFIX):])
        self.lines.put(None)

    def _read(self, should_stop: Callable[[], bool] | None = None) -> dict:
        while True:
            try:
                line = self.lines.get(timeout=0.25)
            except queue.Empty:
                if should_stop is not None and should_stop():
                    raise WorkerCancelled("the batch was stopped") from None
                continue
            if line is None:
                self.proc.wait()
                raise WorkerDied(self._death())
            return json.loads(line)

    def _death(self) -> str:
        code = self.proc.returncode
        how = f"killed by signal {-code}" if code is not None and code < 0 else f"exit status {code}"
        tail = self.tail()
        return f"the worker process {self.pid} died ({how})" + (f": {tail}" if tail else "")

    def tail(self, lines: int = 1) -> str:
        try:
            self.log.flush()
            self.log.seek(0)
            text = self.log.read().decode(errors="replace")
        except (OSError, ValueError):
            return ""
        useful = [ln.strip() for ln in text.splitlines() if ln.strip()]
        return " | ".join(useful[-lines:]) if useful and ("Error" in useful[-1] or "error" in useful[-1]) else ""

    def run(self, request: dict, should_stop: Callable[[], bool] | None = None) -> dict:
        try:
            stdin = self.proc.stdin
            assert stdin is not None            # made with stdin=PIPE
            stdin.write(json.dumps(request) + "\n")
            stdin.flush()
        except (BrokenPipeError, OSError, ValueError):
            self.proc.wait()
            raise WorkerDied(self._death()) from None
        return self._read(should_stop)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def close(self, kill: bool = False) -> None:
        try:
            if kill:
                os.killpg(self.proc.pid, signal.SIGTERM)
            elif self.proc.stdin is not None:
                self.proc.stdin.close()
        except (OSError, ValueError):
            pass
        try:
            self.proc.wait(timeout=None if not kill else 10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        for pipe in (self.proc.stdout, self.proc.stdin):
            try:
                if pipe is not None:
                    pipe.close()
            except (OSError, ValueError):
                pass
        self.log.close()


def run_with_retry(get_worker: Callable[[], Worker], drop_worker: Callable[[Worker], None], request: dict,
                   on_start: Callable[[Worker], None] | None = None,
                   should_stop: Callable[[], bool] | None = None) -> dict:
    """Run a request on a worker; a worker that dies, or cannot start (killed while it imports bpy), is
    replaced and the request retried once; then it is recorded as failed. When ``should_stop`` says so
    the worker is killed: the item is left unfinished (``cancelled``) and nothing of it stays."""
    errors = []
    for _attempt in range(2):
        worker = None
        try:
            if should_stop is not None and should_stop():
                raise WorkerCancelled("the batch was stopped")
            worker = get_worker()
            if on_start:
                on_start(worker)
            return worker.run(request, should_stop)
        except WorkerStartError as exc:
            errors.append(f"a worker process could not start ({exc})")
        except WorkerDied as exc:
            errors.append(str(exc))
        except WorkerCancelled as exc:
            _forget(worker, drop_worker, request)
            return {"id": request["id"], "status": "cancelled", "seconds": 0.0, "error": str(exc)}
        _forget(worker, drop_worker, request)
    release_claim(request["output"], request["sidecar"], request["recipe"])   # an older output: not up to date
    return {"id": request["id"], "status": "failed", "seconds": 0.0,
            "error": f"{errors[0]}; retried once: {errors[1]}"}


def _forget(worker: Worker | None, drop_worker: Callable[[Worker], None], request: dict) -> None:
    """Kill the worker that held ``request``; nothing of the item stays (no temporary, no claim on an
    output that does not exist)."""
    if worker is not None:
        drop_worker(worker)
    remove_leftovers(request["output"], request["sidecar"])
    release_claim(request["output"], request["sidecar"])


class LocalPool:
    """``jobs`` threads, each feeding one worker subprocess from a shared queue."""

    def __init__(self, plan: Plan, todo: list[Item], results: "queue.Queue[tuple[Item, dict] | BaseException]",
                 log: Callable[[str], None]) -> None:
        self.plan, self.results, self.log = plan, results, log
        self.queue: "queue.Queue[Item]" = queue.Queue()
        for item in todo:
            self.queue.put(item)
        self.workers: set[Worker] = set()
        self.lock = threading.Lock()
        self.stopping = threading.Event()
        self.started, self.failed_starts = 0, 0
        n = max(1, min(plan.jobs, len(todo)))
        self.threads = [threading.Thread(target=self._slot, daemon=True, name=f"batch-slot-{i}") for i in range(n)]

    def start(self) -> None:
        for t in self.threads:
            t.start()

    def _new_worker(self) -> Worker:
        if self.stopping.is_set():
            raise WorkerCancelled("the batch was stopped")
        try:
            w = Worker()
        except WorkerStartError as exc:
            with self.lock:
                self.failed_starts += 1
                hopeless = self.started == 0 and self.failed_starts >= _HOPELESS_STARTS
            if hopeless:     # no worker ever started: the installation is broken, not a file
                raise NoWorkerStarts(str(exc)) from None
            raise
        with self.lock:
            self.workers.add(w)
            self.started += 1
        if self.plan.verbose:
            self.log(f"batch: worker {w.pid} started (Blender {w.blender})")
        return w

    def _drop(self, w: Worker) -> None:
        with self.lock:
            self.workers.discard(w)
        w.close(kill=True)

    def _slot(self) -> None:
        current: list[Worker] = []

        def get() -> Worker:
            if not current or not current[0].alive():
                if current:
                    self._drop(current.pop())
                current.append(self._new_worker())
            return current[0]

        def drop(w: Worker) -> None:
            current.clear()
            self._drop(w)

        try:
            while not self.stopping.is_set():
                try:
                    item = self.queue.get_nowait()
                except queue.Empty:
                    break
                started = (lambda w, item=item: self.log(f"batch: worker {w.pid}: {item.rel}")) \
                    if self.plan.verbose else None
                answer = run_with_retry(get, drop, self.plan.request(item), started, self.stopping.is_set)
                self.results.put((item, answer))
        except BaseException as exc:  # noqa: BLE001 - handed to the main thread
            self.results.put(exc)
        finally:
            for w in current:
                with self.lock:
                    self.workers.discard(w)
                w.close()

    def stop(self) -> None:
        self.stopping.set()
        with self.lock:
            workers = list(self.workers)
        for w in workers:
            w.close(kill=True)


_HOPELESS_STARTS = 4    # worker starts failing in a row, none ever started: stop the batch


# --------------------------------------------------------------------------- Dask

_DASK_WORKERS: list[Worker] = []        # idle worker subprocesses of this Dask worker process
_DASK_LOCK = threading.Lock()


def _dask_get() -> Worker:
    with _DASK_LOCK:
        while _DASK_WORKERS:
            w = _DASK_WORKERS.pop()
            if w.alive():
                return w
            w.close(kill=True)
    return Worker()


def _dask_close_all() -> None:
    with _DASK_LOCK:
        for w in _DASK_WORKERS:
            w.close()
        _DASK_WORKERS.clear()


def dask_item(request: dict) -> dict:
    """A Dask task: run one request on one of this Dask worker process's worker subprocesses
    (started lazily, kept between tasks; one per concurrently running task). It stops, killing its
    worker, as soon as the batch sets its stop event or the scheduler is gone."""
    held: list[Worker] = []

    def get() -> Worker:
        w = _dask_get()
        held.append(w)
        return w

    def drop(w: Worker) -> None:
        held.remove(w)
        w.close(kill=True)

    try:
        answer = run_with_retry(get, drop, request, should_stop=_dask_should_stop(request["stop_event"]))
    finally:
        with _DASK_LOCK:
            _DASK_WORKERS.extend(held)
    return answer


def _dask_should_stop(event_name: str) -> Callable[[], bool]:
    """True once the batch's stop event is set (asked once a second), the Dask worker is closing or its
    connection to the scheduler is lost (the scheduler died: no one would take the answer)."""
    import distributed
    from distributed.core import Status
    worker = distributed.get_worker()
    event = distributed.Event(event_name)
    asked = [0.0, False]

    def should_stop() -> bool:
        comm = getattr(worker.batched_stream, "comm", None)
        if worker.status != Status.running or comm is None or comm.closed():
            return True
        if time.monotonic() - asked[0] >= 1.0:
            asked[0] = time.monotonic()
            try:
                asked[1] = bool(event.is_set())
            except Exception:  # noqa: BLE001 - the scheduler cannot be asked: stop
                return True
        return asked[1]
    return should_stop


def _dask_task_body(request: dict) -> Any:
    import importlib
    import sys
    try:
        module = importlib.import_module(request["module"])
    except ImportError:         # the Dask worker does not have the package on its path: the batch's copy
        sys.path.insert(0, request["root"])
        module = importlib.import_module(request["module"])
    return module.dask_item(request)


# What is submitted: the scheduler unpickles every task's function, and a function of "__main__" is sent
# by value (cloudpickle), so the scheduler needs nothing of this package (only the Dask workers do, and
# they find it at the batch's own path when it is not on theirs). It references nothing but builtins.
dask_task = types.FunctionType(_dask_task_body.__code__, {"__builtins__": builtins, "__name__": "__main__"},
                               "motion_batch_task")


atexit.register(_dask_close_all)


def connect(address: str, log: Callable[[str], None], timeout: float = 10.0) -> Any:
    """A Dask client of the scheduler at ``address`` (``distributed`` imported only here). What answers
    there is asked who it is first, within ``timeout``: a port that is no Dask scheduler fails then."""
    try:
        import distributed
    except ImportError:
        raise BatchUsageError("--scheduler needs the 'distributed' package (pip install distributed), "
                              "which is not installed in this Python") from None
    _quiet_dask_logs()
    _probe_scheduler(address, timeout)
    try:
        client = distributed.Client(address, timeout=f"{timeout}s", set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise BatchUsageError(f"cannot reach the Dask scheduler {address}: {exc}") from None
    n_workers = len(client.scheduler_info().get("workers", {}))
    if n_workers == 0:
        log(f"batch: warning: the Dask scheduler {address} has no workers yet: tasks wait for one")
    else:
        log(f"batch: Dask scheduler {address} with {n_workers} worker(s)")
    return client


def _quiet_dask_logs() -> None:
    """distributed logs its reconnection attempts with tracebacks: the batch says itself what failed."""
    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] in ("distributed", "tornado")]
    for name in ("distributed", "tornado", *names):
        logging.getLogger(name).setLevel(logging.CRITICAL)


def _probe_scheduler(address: str, timeout: float) -> None:
    """Ask ``address`` for its identity with Dask's own protocol, within ``timeout`` seconds (a client
    made on something else hangs, or reads an HTTP reply as a length of exabytes)."""
    import asyncio

    from distributed.comm.core import connect as dask_connect

    async def identity() -> Any:
        comm = await dask_connect(address, timeout=timeout)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    try:
        who = asyncio.run(asyncio.wait_for(identity(), timeout))
    except (OSError, TimeoutError, asyncio.TimeoutError) as exc:
        raise BatchUsageError(f"cannot reach the Dask scheduler {address}: {exc or 'no answer'}") from None
    except Exception as exc:  # noqa: BLE001 - whatever it said, it was not Dask
        raise BatchUsageError(f"{address} did not answer as a Dask scheduler ({type(exc).__name__})") from None
    if not isinstance(who, dict) or who.get("type") != "Scheduler":
        raise BatchUsageError(f"{address} did not answer as a Dask scheduler")


class DaskRun:
    """Every item submitted to the scheduler; a thread puts the answers on ``results``."""

    def __init__(self, client: Any, plan: Plan, todo: list[Item], results: "queue.Queue") -> None:
        import distributed
        self.client = client
        token = f"{os.getpid()}-{time.time_ns()}"
        plan.stop_event = f"motion-batch-{token}-stop"
        self.stop = distributed.Event(plan.stop_event, client=client)
        self.by_key: dict = {}
        self.futures = []
        for item in todo:
            fut = self.client.submit(dask_task, plan.request(item), key=f"motion-batch-{token}-{item.index}",
                                     pure=False, retries=0)
            self.by_key[fut.key] = item
            self.futures.append(fut)
        self.results = results
        self._as_completed = distributed.as_completed
        self.thread = threading.Thread(target=self._collect, daemon=True, name="batch-dask")
        self.thread.start()

    def _collect(self) -> None:
        try:
            for fut in self._as_completed(self.futures, loop=self.client.loop):
                item = self.by_key[fut.key]
                try:
                    answer = fut.result()
                except Exception as exc:  # noqa: BLE001 - the task itself failed (a lost Dask worker)
                    answer = {"id": item.index, "status": "failed", "seconds": 0.0,
                              "error": f"the Dask task failed: {type(exc).__name__}: {' '.join(str(exc).split())}"}
                self.results.put((item, answer))
        except BaseException as exc:  # noqa: BLE001 - handed to the main thread
            self.results.put(exc)

    def close(self, cancel: bool = False, wait: float = 20.0) -> bool:
        """Cancelling: the running tasks are told to stop (they kill their workers) and waited for
        (up to ``wait`` seconds), the others cancelled, so that no task writes after the batch ends.
        True when every task has ended (then the parent may tidy the items' files)."""
        if not cancel:
            self.thread.join(timeout=30)
            return True
        deadline = time.monotonic() + wait
        try:       # (tasks that had not started end at once: they find the event set)
            self.stop.set()
            while time.monotonic() < deadline and not all(f.done() for f in self.futures):
                time.sleep(0.2)
            ended = all(f.done() for f in self.futures)
            self.client.cancel(self.futures)
            return ended
        except Exception:  # noqa: BLE001 - the scheduler is gone: its tasks stop by themselves
            return False


# --------------------------------------------------------------------------- the report


def _fmt_eta(seconds: float) -> str:
    seconds = int(round(seconds))
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"


def build_report(plan: Plan, wall: float, interrupted: bool = False) -> dict:
    finished = [i for i in plan.items if i.status]
    counts = {s: sum(1 for i in finished if i.status == s) for s in STATUSES}
    return {"command": plan.command, "options": plan.command_argv, "out_dir": str(plan.out_dir),
            "version": plan.version, "total": len(plan.items), "counts": counts,
            "items": [i.report() for i in finished], "skipped": plan.skipped, "interrupted": interrupted,
            "seconds": round(wall, 3),
            "runner": {"scheduler": plan.scheduler} if plan.scheduler else {"jobs": plan.jobs}}


def _write_report(path: str, report: dict) -> None:
    """Atomically, with the mode an existing report has (a new one: what the umask gives)."""
    from ..blender import files
    text = (json.dumps(report, indent=1) + "\n").encode()
    files.write_atomically(path, lambda fh: fh.write(text))


# --------------------------------------------------------------------------- the output folder's lock

LOCK_NAME = ".motion-batch.lock"


class OutDirLock:
    """``DIR/.motion-batch.lock``, holding the pid and host of the batch that writes DIR, locked with
    ``flock`` (released by the system when the process ends, however it ends: a stale file is taken
    over) and removed at the end. A second batch on DIR is refused while the first runs."""

    def __init__(self, out_dir: Path) -> None:
        self.path = out_dir / LOCK_NAME
        self.fd: int | None = None
        self.made_dir = not out_dir.exists()
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BatchUsageError(f"--out-dir {out_dir} cannot be made: {exc.strerror or exc}") from None
        import fcntl
        while self.fd is None:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.read(fd, 200).decode(errors="replace").split()
                os.close(fd)
                raise BatchUsageError(f"another batch (pid {' on '.join(holder) or 'unknown'}) is writing to "
                                      f"--out-dir {out_dir}: wait for it to end, or choose another folder") from None
            if _same_inode(fd, self.path):   # not a file the previous holder removed meanwhile
                self.fd = fd
            else:
                os.close(fd)
        os.ftruncate(self.fd, 0)
        os.write(self.fd, f"{os.getpid()} {socket.gethostname()}\n".encode())

    def release(self) -> None:
        if self.fd is None:
            return
        with contextlib.suppress(OSError):
            os.unlink(self.path)        # while still locked: a batch waiting on it retries on a new file
        os.close(self.fd)
        self.fd = None
        if self.made_dir:               # a folder made only to hold the lock of a batch that did nothing
            with contextlib.suppress(OSError):
                self.path.parent.rmdir()


def _same_inode(fd: int, path: Path) -> bool:
    try:
        return os.fstat(fd).st_ino == os.stat(path).st_ino
    except FileNotFoundError:
        return False


# --------------------------------------------------------------------------- the run


def execute(plan: Plan, log: Callable[[str], None]) -> tuple[dict, int]:
    """Run the plan (its output folder locked); returns (report, exit status)."""
    t0 = time.perf_counter()
    client = connect(plan.scheduler, log) if plan.scheduler else None
    try:
        todo = hash_and_check(plan)
        done_count = _announce(plan, todo, log)
        interrupted = bool(todo) and _run_items(plan, client, todo, done_count, log)
    finally:
        if client is not None:
            with contextlib.suppress(Exception):
                client.close(timeout=5)
    report = build_report(plan, time.perf_counter() - t0, interrupted)
    failed = [i for i in plan.items if i.status == "failed"]
    c = report["counts"]
    log(f"batch: {c['done']} done, {c['up-to-date']} up to date, {c['failed']} failed "
        f"in {report['seconds']:.1f} s")
    for item in failed:
        log(f"failed: {item.input}: {item.error}")
    if interrupted:
        return report, EXIT_INTERRUPTED
    return report, EXIT_SOME_FAILED if failed else EXIT_OK


def _announce(plan: Plan, todo: list[Item], log: Callable[[str], None]) -> int:
    """Log what will run, what was skipped and the inputs that failed before any work; returns the
    items counted so far."""
    n, skipped = len(plan.items), sum(1 for i in plan.items if i.status == "up-to-date")
    runner = f"Dask scheduler {plan.scheduler}" if plan.scheduler else \
        f"{max(1, min(plan.jobs, len(todo)))} worker(s)"
    left_out = f", {len(plan.skipped)} left out" if plan.skipped else ""
    log(f"batch: {n} input(s), {skipped} up to date, {len(todo)} to do with {runner}{left_out}")
    for s in plan.skipped:
        log(f"batch: {s['input']}: {s['reason']}")
    done_count = skipped
    for item in (i for i in plan.items if i.status == "failed"):
        done_count += 1
        log(f"[{done_count}/{n}] {item.rel}: failed: {item.error}")
    return done_count


def _run_items(plan: Plan, client: Any, todo: list[Item], done_count: int, log: Callable[[str], None]) -> bool:
    """Run ``todo`` on the local workers or the Dask client; True when interrupted (Ctrl+C)."""
    results: "queue.Queue" = queue.Queue()
    pool = dask = None
    complete = False
    try:
        if client is not None:
            dask = DaskRun(client, plan, todo, results)
        else:
            pool = LocalPool(plan, todo, results, log)
            pool.start()
        _collect(results, todo, done_count, len(plan.items), log)
        complete = True
        return False
    except KeyboardInterrupt:
        log("batch: interrupted: finished outputs are kept; run the same command again to resume")
        return True
    finally:
        _stop(pool, dask, todo, complete)


def _collect(results: "queue.Queue", todo: list[Item], done_count: int, n: int, log: Callable[[str], None]) -> None:
    """Record each answer as it comes, with a progress line (rate and ETA)."""
    t_work, finished = time.perf_counter(), 0
    while finished < len(todo):
        try:
            got = results.get(timeout=0.5)
        except queue.Empty:
            continue
        if isinstance(got, BaseException):
            raise got
        item, answer = got
        item.status = answer["status"] if answer["status"] in STATUSES else "failed"   # "cancelled": stopped
        item.seconds, item.error = answer.get("seconds", 0.0), answer.get("error")
        finished += 1
        done_count += 1
        rate = finished / max(time.perf_counter() - t_work, 1e-9)
        eta = (len(todo) - finished) / rate
        tail = f": {item.error}" if item.error else ""
        log(f"[{done_count}/{n}] {item.rel}: {item.status} {item.seconds:.2f} s "
            f"({rate:.2f} files/s, ETA {_fmt_eta(eta)}){tail}")


def _stop(pool: Any, dask: Any, todo: list[Item], complete: bool) -> None:
    """Stop the workers (Dask tasks: told to stop and waited for); when the run did not complete,
    nothing of the items in flight stays (no temporary, no claim on an output that was not made)."""
    if pool is not None:
        if not complete:
            pool.stop()
        for t in pool.threads:
            t.join(timeout=30)
    ended = dask.close(cancel=not complete) if dask is not None else True
    if not complete and ended:      # (a task that may still run keeps its claim: it is redone next time)
        for item in todo:
            if item.status != "done":
                remove_leftovers(item.output, item.sidecar)
                release_claim(item.output, item.sidecar)


def _terminate(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def main(argv: list[str]) -> int:
    """``motion batch ...`` (the arguments after ``batch``); returns the exit status."""
    lock = threading.Lock()

    def log(line: str) -> None:         # whole lines: worker threads log too
        with lock:
            sys.stderr.write(line + "\n")
            sys.stderr.flush()

    previous = None
    with contextlib.suppress(ValueError):      # not the main thread: leave signals alone
        previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return _main(argv, log)
    except KeyboardInterrupt:           # while planning or hashing: before any work
        log("batch: interrupted before any work: nothing was written")
        return EXIT_INTERRUPTED
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _main(argv: list[str], log: Callable[[str], None]) -> int:
    try:
        plan = plan_batch(list(argv))
        out_lock = OutDirLock(plan.out_dir)
    except BatchUsageError as exc:
        log(f"error: {exc}")
        return EXIT_USAGE
    except SystemExit as exc:   # --help
        return int(exc.code or 0)
    try:
        return _run_locked(plan, log)
    finally:
        out_lock.release()


def _run_locked(plan: Plan, log: Callable[[str], None]) -> int:
    """Everything that reads or writes the output folder, under its lock."""
    from ..core.errors import InputError
    unclaimed = [] if plan.force else unclaimed_outputs(plan)
    try:
        if unclaimed:
            raise BatchUsageError(f"{len(unclaimed)} file(s) in --out-dir that no batch wrote would be overwritten "
                                  f"({', '.join(unclaimed[:3])}{', ...' if len(unclaimed) > 3 else ''}): "
                                  f"move them, choose another --out-dir, or pass --force")
        report, status = execute(plan, log)
    except BatchUsageError as exc:      # the scheduler cannot be reached, the user's files: nothing was run
        log(f"error: {exc}")
        return EXIT_USAGE
    except (WorkerStartError, NoWorkerStarts) as exc:
        log(f"error: cannot start a worker process: {exc}")
        return EXIT_FAILURE
    except Exception as exc:  # noqa: BLE001 - the last line of defence of a CLI
        traceback.print_exc(file=sys.stderr)
        log(f"error: unexpected failure: {type(exc).__name__}: {exc}")
        return EXIT_FAILURE
    if plan.report:
        try:
            _write_report(plan.report, report)
        except InputError as exc:       # checked before the work; the disk filled up since
            log(f"error: the report was not written: {exc}")
            status = EXIT_FAILURE
    if plan.json:
        sys.stdout.write(json.dumps(report) + "\n")
        sys.stdout.flush()
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
