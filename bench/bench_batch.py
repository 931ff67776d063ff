"""Batch throughput: ``motion batch`` against a shell loop of single-file CLI runs.

    python bench/bench_batch.py [--takes 100] [--min-seconds 10] [--max-seconds 60] [--jobs 2] [--dask] [--keep DIR]

Makes ``--takes`` BVH takes from ../shared/mocap/cmu_12_01_walk.bvh (its motion rows after the T-pose
frame, tiled and trimmed to lengths spread evenly from --min-seconds to --max-seconds at 120 fps), then
resamples every take from 120 to 30 fps four ways and prints what each costs, measured in this run:

* in process: one Python with bpy, ``commands.run`` per take (the edit itself: import, resample, save);
* a shell loop: ``for f in ...; do python -m addon.cli resample $f --fps 30 -o ...; done``;
* ``batch --jobs 1`` (per-file time against the in-process time: the start-up amortised) and
  ``batch --jobs N``: files per second against the shell loop;
* with ``--dask``, ``batch --scheduler``: a Dask scheduler and N single-thread Dask workers on
  127.0.0.1, started here (``distributed`` installed), the cluster's start-up not counted.

No assertion: the numbers are printed (and written as JSON with ``--json FILE``).
"""
from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MOCAP = Path(os.environ.get("MOTION_TOOLKIT_MOCAP", REPO.parent / "shared" / "mocap"))
LAUNCH = "import sys; from addon.cli import batch; sys.exit(batch.main(sys.argv[1:]))"
FPS = 120


def make_takes(folder: Path, n: int, lo: float, hi: float) -> list[Path]:
    src = (MOCAP / "cmu_12_01_walk.bvh").read_text().splitlines()
    i = next(k for k, ln in enumerate(src) if ln.startswith("Frame Time"))
    rows = [ln for ln in src[i + 1:] if ln.strip()][1:]          # frame 0 is a T-pose
    head = src[:i + 1]
    takes = []
    for k in range(n):
        seconds = lo + (hi - lo) * k / max(n - 1, 1)
        frames = int(round(seconds * FPS))
        tiled = (rows * (frames // len(rows) + 1))[:frames]
        lines = [ln if not ln.startswith("Frames:") else f"Frames: {frames}" for ln in head] + tiled
        path = folder / f"take_{k:03d}.bvh"
        path.write_text("\n".join(lines) + "\n")
        takes.append(path)
    return takes


def env() -> dict:
    return dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""),
                OPENBLAS_NUM_THREADS="1")


def in_process(takes: list[Path], out: Path) -> float:
    """Seconds per take of the edit in this process (bpy imported once, before the clock starts)."""
    sys.path.insert(0, str(REPO))
    from addon.cli import commands
    from addon.cli.parser import parse_args
    out.mkdir()
    t0 = time.perf_counter()
    for take in takes:
        commands.run(parse_args(["resample", str(take), "--fps", "30", "-o", str(out / (take.stem + ".blend"))]))
    return (time.perf_counter() - t0) / len(takes)


def shell_loop(takes: list[Path], out: Path) -> float:
    out.mkdir()
    script = (f"for f in {' '.join(shlex.quote(str(t)) for t in takes)}; do "
              f"{shlex.quote(sys.executable)} -m addon.cli resample \"$f\" --fps 30 "
              f"-o {shlex.quote(str(out))}/$(basename \"$f\" .bvh).blend >/dev/null 2>&1 || exit 1; done")
    t0 = time.perf_counter()
    subprocess.run(["sh", "-c", script], check=True, cwd=REPO, env=env())
    return time.perf_counter() - t0


def batch(folder: Path, out: Path, jobs: int) -> tuple[float, dict]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", LAUNCH, str(folder), "--out-dir", str(out), "--jobs", str(jobs),
                           "--json", "--", "resample", "--fps", "30"], capture_output=True, text=True, cwd=REPO,
                          env=env(), check=True)
    return time.perf_counter() - t0, json.loads(proc.stdout)


def dask_batch(folder: Path, out: Path, address: str) -> tuple[float, dict]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", LAUNCH, str(folder), "--out-dir", str(out), "--scheduler", address,
                           "--json", "--", "resample", "--fps", "30"], capture_output=True, text=True, cwd=REPO,
                          env=env(), check=True)
    return time.perf_counter() - t0, json.loads(proc.stdout)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--takes", type=int, default=100)
    p.add_argument("--min-seconds", type=float, default=10)
    p.add_argument("--max-seconds", type=float, default=60)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--dask", action="store_true", help="also run the batch on a local Dask cluster of --jobs workers")
    p.add_argument("--keep", type=Path, help="keep the takes and outputs in this folder")
    p.add_argument("--json", type=Path, help="write the numbers here")
    args = p.parse_args()
    if not (MOCAP / "cmu_12_01_walk.bvh").is_file():
        print(f"bench_batch: {MOCAP}/cmu_12_01_walk.bvh not found (set MOTION_TOOLKIT_MOCAP)", file=sys.stderr)
        return 2
    root = Path(tempfile.mkdtemp(prefix="motion-bench-batch-")) if args.keep is None else args.keep
    root.mkdir(parents=True, exist_ok=True)
    try:
        takes_dir = root / "takes"
        takes_dir.mkdir()
        takes = make_takes(takes_dir, args.takes, args.min_seconds, args.max_seconds)
        n = len(takes)
        mb = sum(t.stat().st_size for t in takes) / 1e6
        print(f"{n} takes, {args.min_seconds:g}-{args.max_seconds:g} s at 120 fps ({mb:.0f} MB of BVH), "
              f"resampled to 30 fps; {os.cpu_count()} cores", flush=True)
        per_file = in_process(takes, root / "inproc")
        print(f"in process:       {per_file:.3f} s per take ({1 / per_file:.2f} files/s)", flush=True)
        loop = shell_loop(takes, root / "loop")
        print(f"shell loop:       {loop:.1f} s, {n / loop:.2f} files/s ({loop / n:.3f} s per take)", flush=True)
        b1, rep1 = batch(takes_dir, root / "batch1", 1)
        print(f"batch --jobs 1:   {b1:.1f} s, {n / b1:.2f} files/s ({b1 / n:.3f} s per take, "
              f"{b1 / n / per_file:.2f}x the in-process time)", flush=True)
        bn, repn = batch(takes_dir, root / f"batch{args.jobs}", args.jobs)
        print(f"batch --jobs {args.jobs}:   {bn:.1f} s, {n / bn:.2f} files/s", flush=True)
        assert rep1["counts"]["done"] == n and repn["counts"]["done"] == n, (rep1["counts"], repn["counts"])
        worker_mean = sum(i["seconds"] for i in rep1["items"]) / n
        result = {"takes": n, "cores": os.cpu_count(), "in_process_s_per_take": per_file,
                  "loop_s": loop, "batch1_s": b1, f"batch{args.jobs}_s": bn,
                  "throughput_vs_loop": loop / bn, "batch1_per_file_vs_in_process": b1 / n / per_file,
                  "worker_item_s_mean": worker_mean}
        if args.dask:
            sys.path.insert(0, str(REPO))
            from tests.dask_local import local_cluster
            with local_cluster(args.jobs, root / "dask-logs", env(), REPO, timeout=90) as address:
                bd, repd = dask_batch(takes_dir, root / "dask", address)
            assert repd["counts"]["done"] == n, repd["counts"]
            print(f"batch --scheduler ({args.jobs} Dask workers): {bd:.1f} s, {n / bd:.2f} files/s "
                  f"({loop / bd:.2f}x the shell loop)", flush=True)
            result.update(dask_s=bd, dask_vs_loop=loop / bd)
        print(f"throughput, batch --jobs {args.jobs} / shell loop: {loop / bn:.2f}x")
        print(f"per-file time, batch --jobs 1 (wall / takes) / in process: {b1 / n / per_file:.2f}x "
              f"(the worker's own time per item: {worker_mean / per_file:.2f}x)")
        if args.json:
            args.json.write_text(json.dumps(result, indent=1) + "\n")
    finally:
        if args.keep is None:
            shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
