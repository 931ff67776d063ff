"""``motion batch``: run one single-file command over a whole motion library, in parallel.

    motion batch INPUT... --out-dir DIR [--jobs N] [--scheduler tcp://HOST:PORT] [--report FILE.json]
                 [--force] [--json] [--format npz|csv] [--verbose] -- COMMAND [OPTIONS]

COMMAND is ``resample``, ``freeze``, ``splice``, ``transition`` or ``positions`` with its usual
options except IN and ``-o``/``--out``. The command line is checked once before any work (a usage
error exits with 2 and one ``error:`` line, nothing written).

Inputs are files, folders (searched recursively for .bvh, .fbx, .glb, .gltf and .blend, the output folder left
out), glob patterns and ``@LIST`` files (one path per line, relative to the list's folder; blank
lines and ``#`` comments skipped). Each output mirrors its input's relative path under DIR: a folder's
files relative to the folder, a file or glob match as written when that is a relative path inside the
current folder (else its name alone), a list's entries likewise relative to the list's folder; the
suffix becomes .blend (``positions``: .npz, or .csv with ``--format csv``). Two inputs that would
write one output are a usage error.

Every output gets a sidecar ``OUT.motion.json`` (written atomically after the output) with what made
it: the input's sha256, the command and its parsed options, the sha256 of files the options read
(``--upper``, ``--to``), the add-on version, and the output's own sha256. A rerun skips items whose
sidecar matches (``up-to-date``) and redoes the rest; ``--force`` redoes all.

Work runs in worker processes (``addon.cli.worker``) that import bpy once and process many files
each; a worker that dies is restarted and its file retried once, then recorded as failed. With
``--scheduler`` the same requests go to a Dask distributed cluster instead: each Dask worker process
keeps its own worker subprocesses (bpy never runs in Dask's threads).

Exit status: 0 when every item is done or up to date, 3 when some failed (listed at the end), 2 for a
usage error before any work, 1 for an unexpected failure (a worker that cannot start), 130 when
interrupted (what was finished stays finished; a rerun resumes).
"""
from __future__ import annotations

import argparse
import atexit
import contextlib
import glob
import json
import os
import queue
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .worker import PREFIX, SIDECAR_SUFFIX, remove_leftovers, sha256_file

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
    """A worker process could not start at all (no bpy, a broken installation)."""


# --------------------------------------------------------------------------- the plan


@dataclass
class Item:
    index: int
    input: str          # as found (what the report says)
    rel: str            # the relative path mirrored under DIR (what progress lines say)
    output: str
    status: str = ""
    seconds: float = 0.0
    error: str | None = None
    recipe: dict | None = None

    @property
    def sidecar(self) -> str:
        return self.output + SIDECAR_SUFFIX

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
    counts: dict = field(default_factory=dict)

    def argv(self, item: Item) -> list[str]:
        return [self.command, item.input, *self.command_argv, self.out_flag, item.output]

    def request(self, item: Item) -> dict:
        return {"id": item.index, "argv": self.argv(item), "output": item.output, "sidecar": item.sidecar,
                "recipe": item.recipe}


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
    argv = [str(a) for a in argv]
    if "--" not in argv:
        if any(a in ("-h", "--help") for a in argv):
            _batch_parser().print_help()
            raise SystemExit(0)
        raise BatchUsageError("batch needs the command after '--': motion batch INPUT... --out-dir DIR -- "
                              "COMMAND [OPTIONS]")
    cut = argv.index("--")
    try:
        ns = _batch_parser().parse_args(argv[:cut])
    except UsageError as exc:
        raise BatchUsageError(str(exc)) from None
    command_line = argv[cut + 1:]
    if not command_line:
        raise BatchUsageError("batch: no COMMAND after '--'")
    if ns.jobs is not None and ns.jobs < 1:
        raise BatchUsageError(f"--jobs must be at least 1, got {ns.jobs}")
    if ns.scheduler and not re.match(r"^[a-z]+://", ns.scheduler):
        raise BatchUsageError(f"--scheduler expects an address such as tcp://HOST:PORT, got {ns.scheduler!r}")
    try:
        command, options, option_files, out_flag = _check_command(command_line, ns.format)
    except (UsageError, InputError) as exc:
        raise BatchUsageError(str(exc)) from None
    out_dir = Path(ns.out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise BatchUsageError(f"--out-dir {out_dir} is not a folder")
    suffix = "." + ns.format if command == "positions" else ".blend"
    items = _items(ns.inputs, out_dir, suffix)
    _check_outputs(items, option_files)
    if ns.report and Path(ns.report).resolve().parent.is_dir() is False:
        raise BatchUsageError(f"--report: the folder {Path(ns.report).resolve().parent} does not exist")
    jobs = ns.jobs or os.cpu_count() or 1
    return Plan(command, command_line[1:], options, option_files, out_dir, out_flag, items, jobs, ns.scheduler,
                ns.report, ns.force, ns.json, ns.verbose, version=addon_version())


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
    options: dict[str, Any] = {"armature": args.armature, "bvh_scale": args.bvh_scale}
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


def _items(specs: list[str], out_dir: Path, suffix: str) -> list[Item]:
    """Expand INPUTs into items (input, relative path, output), in order, each input once."""
    found: list[tuple[str, str]] = []       # (input, rel)
    for spec in specs:
        if spec.startswith("@"):
            found += _from_list(Path(spec[1:]), out_dir)
        else:
            found += _expand(spec, Path.cwd(), out_dir, spec)
    items, seen = [], set()
    for inp, rel in found:
        key = os.path.realpath(inp) if os.path.exists(inp) else os.path.abspath(inp)
        if key in seen:
            continue
        seen.add(key)
        out = out_dir / Path(rel).with_suffix(suffix)
        items.append(Item(len(items), inp, rel, str(out)))
    if not items:
        raise BatchUsageError("batch: no input files (.bvh, .fbx or .blend) found in " + " ".join(specs))
    return items


def _from_list(path: Path, out_dir: Path) -> list[tuple[str, str]]:
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise BatchUsageError(f"cannot read the list @{path}: {exc.strerror or exc}") from None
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
        raise BatchUsageError(f"{what}: expected a .bvh, .fbx or .blend file (or a folder)")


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


def _check_outputs(items: list[Item], option_files: dict[str, str]) -> None:
    """No two inputs write one output; no output is an input (or a file an option reads)."""
    by_output: dict[str, Item] = {}
    inputs = {os.path.realpath(i.input): i for i in items}
    for path in option_files:
        inputs.setdefault(os.path.realpath(path), None)
    for item in items:
        key = os.path.normcase(os.path.abspath(item.output))
        if key in by_output:
            raise BatchUsageError(f"{by_output[key].input} and {item.input} would both write {item.output}: "
                                  f"rename one, or run them in separate batches")
        by_output[key] = item
        real = os.path.realpath(item.output)
        if real in inputs:
            raise BatchUsageError(f"the output {item.output} would overwrite an input: choose another --out-dir")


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
    """One worker subprocess and its pipes; ``run`` sends a request and waits for its answer."""

    def __init__(self) -> None:
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONUNBUFFERED="1")
        self.log = tempfile.TemporaryFile(mode="w+b", prefix="motion-batch-worker-")
        self.proc = subprocess.Popen(worker_command(), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=self.log, env=env, text=True, encoding="utf-8", bufsize=1,
                                     start_new_session=True)
        self.pid = self.proc.pid
        try:
            hello = self._read()
        except WorkerDied as exc:
            raise WorkerStartError(str(exc)) from None
        self.blender = hello.get("blender")

    def _read(self) -> dict:
        while True:
            line = self.proc.stdout.readline()
            if not line:
                self.proc.wait()
                raise WorkerDied(self._death())
            if line.startswith(PREFIX):
                return json.loads(line[len(PREFIX):])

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

    def run(self, request: dict) -> dict:
        try:
            self.proc.stdin.write(json.dumps(request) + "\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError, ValueError):
            self.proc.wait()
            raise WorkerDied(self._death()) from None
        return self._read()

    def alive(self) -> bool:
        return self.proc.poll() is None

    def close(self, kill: bool = False) -> None:
        try:
            if kill:
                os.killpg(self.proc.pid, signal.SIGTERM)
            else:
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
                pipe.close()
            except (OSError, ValueError):
                pass
        self.log.close()


def run_with_retry(get_worker: Callable[[], Worker], drop_worker: Callable[[Worker], None], request: dict,
                   on_start: Callable[[Worker], None] | None = None) -> dict:
    """Run a request on a worker; a worker that dies is replaced and the request retried once."""
    error = ""
    for _attempt in range(2):
        worker = get_worker()
        if on_start:
            on_start(worker)
        try:
            return worker.run(request)
        except WorkerDied as exc:
            error = str(exc)
            drop_worker(worker)
            remove_leftovers(request["output"], request["output"] + SIDECAR_SUFFIX)
    with contextlib.suppress(OSError):     # failed: an older output is no longer claimed up to date
        os.unlink(request["sidecar"])
    return {"id": request["id"], "status": "failed", "seconds": 0.0,
            "error": f"{error}; it died again when the file was retried"}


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
        n = max(1, min(plan.jobs, len(todo)))
        self.threads = [threading.Thread(target=self._slot, daemon=True, name=f"batch-slot-{i}") for i in range(n)]

    def start(self) -> None:
        for t in self.threads:
            t.start()

    def _new_worker(self) -> Worker:
        if self.stopping.is_set():
            raise WorkerStartError("stopping")
        w = Worker()
        with self.lock:
            self.workers.add(w)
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
                answer = run_with_retry(get, drop, self.plan.request(item), started)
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
    (started lazily, kept between tasks; one per concurrently running task)."""
    held: list[Worker] = []

    def get() -> Worker:
        w = _dask_get()
        held.append(w)
        return w

    def drop(w: Worker) -> None:
        held.remove(w)
        w.close(kill=True)

    try:
        answer = run_with_retry(get, drop, request)
    finally:
        with _DASK_LOCK:
            _DASK_WORKERS.extend(held)
    return answer


atexit.register(_dask_close_all)


def connect(address: str, log: Callable[[str], None]) -> Any:
    """A Dask client of the scheduler at ``address`` (``distributed`` imported only here)."""
    try:
        import distributed
    except ImportError:
        raise BatchUsageError("--scheduler needs the 'distributed' package (pip install distributed), "
                              "which is not installed in this Python") from None
    try:
        client = distributed.Client(address, timeout="10s", set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise BatchUsageError(f"cannot reach the Dask scheduler {address}: {exc}") from None
    n_workers = len(client.scheduler_info().get("workers", {}))
    if n_workers == 0:
        log(f"batch: warning: the Dask scheduler {address} has no workers yet: tasks wait for one")
    else:
        log(f"batch: Dask scheduler {address} with {n_workers} worker(s)")
    return client


class DaskRun:
    """Every item submitted to the scheduler; a thread puts the answers on ``results``."""

    def __init__(self, client: Any, plan: Plan, todo: list[Item], results: "queue.Queue") -> None:
        import distributed
        self.client = client
        token = f"{os.getpid()}-{time.time_ns()}"
        self.by_key: dict = {}
        self.futures = []
        for item in todo:
            fut = self.client.submit(dask_item, plan.request(item), key=f"motion-batch-{token}-{item.index}",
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
                              "error": f"the Dask task failed: {type(exc).__name__}: {exc}"}
                self.results.put((item, answer))
        except BaseException as exc:  # noqa: BLE001 - handed to the main thread
            self.results.put(exc)

    def close(self, cancel: bool = False) -> None:
        try:
            if cancel:
                self.client.cancel(self.futures)
            else:
                self.thread.join(timeout=30)
        except Exception:  # noqa: BLE001 - closing is best effort
            pass


# --------------------------------------------------------------------------- the run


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
            "items": [i.report() for i in finished], "interrupted": interrupted,
            "seconds": round(wall, 3),
            "runner": {"scheduler": plan.scheduler} if plan.scheduler else {"jobs": plan.jobs}}


def _write_report(path: str, report: dict) -> None:
    target = Path(path)
    fd, tmp = tempfile.mkstemp(prefix="." + target.name + "-", dir=target.resolve().parent)
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(report, fh, indent=1)
            fh.write("\n")
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def execute(plan: Plan, log: Callable[[str], None]) -> tuple[dict, int]:
    """Run the plan; returns (report, exit status)."""
    t0 = time.perf_counter()
    client = connect(plan.scheduler, log) if plan.scheduler else None
    todo = hash_and_check(plan)
    done_count = _announce(plan, todo, log)
    interrupted = bool(todo) and _run_items(plan, client, todo, done_count, log)
    if client is not None:
        with contextlib.suppress(Exception):
            client.close()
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
    """Log what will run and the inputs that failed before any work; returns the items counted so far."""
    n, skipped = len(plan.items), sum(1 for i in plan.items if i.status == "up-to-date")
    runner = f"Dask scheduler {plan.scheduler}" if plan.scheduler else \
        f"{max(1, min(plan.jobs, len(todo)))} worker(s)"
    log(f"batch: {n} input(s), {skipped} up to date, {len(todo)} to do with {runner}")
    done_count = skipped
    for item in (i for i in plan.items if i.status == "failed"):
        done_count += 1
        log(f"[{done_count}/{n}] {item.rel}: failed: {item.error}")
    return done_count


def _run_items(plan: Plan, client: Any, todo: list[Item], done_count: int, log: Callable[[str], None]) -> bool:
    """Run ``todo`` on the local workers or the Dask client; True when interrupted (Ctrl+C)."""
    plan.out_dir.mkdir(parents=True, exist_ok=True)
    results: "queue.Queue" = queue.Queue()
    pool = dask = None
    if client is not None:
        dask = DaskRun(client, plan, todo, results)
    else:
        pool = LocalPool(plan, todo, results, log)
        pool.start()
    complete = False
    try:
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
        item.status, item.seconds, item.error = answer["status"], answer.get("seconds", 0.0), answer.get("error")
        finished += 1
        done_count += 1
        rate = finished / max(time.perf_counter() - t_work, 1e-9)
        eta = (len(todo) - finished) / rate
        tail = f": {item.error}" if item.error else ""
        log(f"[{done_count}/{n}] {item.rel}: {item.status} {item.seconds:.2f} s "
            f"({rate:.2f} files/s, ETA {_fmt_eta(eta)}){tail}")


def _stop(pool: Any, dask: Any, todo: list[Item], complete: bool) -> None:
    """Stop the workers; when the run did not complete, no temporary of the items in flight stays."""
    if pool is not None:
        if not complete:
            pool.stop()
        for t in pool.threads:
            t.join(timeout=30)
    if dask is not None:
        dask.close(cancel=not complete)
    if not complete:
        for item in todo:
            if not item.status:
                remove_leftovers(item.output, item.sidecar)


def _terminate(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def main(argv: list[str]) -> int:
    """``motion batch ...`` (the arguments after ``batch``); returns the exit status."""
    lock = threading.Lock()

    def log(line: str) -> None:         # whole lines: worker threads log too
        with lock:
            sys.stderr.write(line + "\n")
            sys.stderr.flush()

    try:
        plan = plan_batch(list(argv))
    except BatchUsageError as exc:
        log(f"error: {exc}")
        return EXIT_USAGE
    except SystemExit as exc:   # --help
        return int(exc.code or 0)
    previous = None
    with contextlib.suppress(ValueError):      # not the main thread: leave signals alone
        previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        report, status = execute(plan, log)
    except BatchUsageError as exc:      # the scheduler cannot be reached: nothing was run
        log(f"error: {exc}")
        return EXIT_USAGE
    except WorkerStartError as exc:
        log(f"error: cannot start a worker process: {exc}")
        return EXIT_FAILURE
    except Exception as exc:  # noqa: BLE001 - the last line of defence of a CLI
        traceback.print_exc(file=sys.stderr)
        log(f"error: unexpected failure: {type(exc).__name__}: {exc}")
        return EXIT_FAILURE
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    if plan.report:
        _write_report(plan.report, report)
    if plan.json:
        sys.stdout.write(json.dumps(report) + "\n")
        sys.stdout.flush()
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
