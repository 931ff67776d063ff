"""Benchmark: foot lock on the 10-minute 120 fps take against Blender's own path.

    OPENBLAS_NUM_THREADS=1 $PY bench/bench_footlock.py [--seconds 600] [--slice 20] [--repeat 2]

Workload (``workload.build``): the CMU 12_01 walk tiled to ``--seconds`` at 120 fps (72,000 frames
at 10 minutes). Timed, best of ``--repeat``:

* the edit on Blender data (``footlock``, defaults: toe lock, contacts found, the whole take),
  with its read / core / write phases;
* Blender's path for the same result: per leg an empty as the IK target, keyed on every frame
  (the ankle's path, held where each contact span starts: what a TD keys by hand; making these
  keys is not timed), an IK constraint (chain 2) on each shin, then ``nla.bake`` (step 1, visual
  keying, pose) over the frames. The bake is measured on the first ``--slice`` seconds and scaled
  linearly to the whole take (the output says so): a bake's cost is per frame, and the whole
  take would take many minutes.

The ratio is measured in the same run. Nothing here asserts a time.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import bpy  # noqa: E402
import numpy as np  # noqa: E402

import workload  # noqa: E402
from bench_edits import Restore, machine_info, nla_bake  # noqa: E402
from addon.blender import read  # noqa: E402
from addon.blender.edits import EditContext, edit_named  # noqa: E402
from addon.blender.positions import motion_world_positions  # noqa: E402

TARGETS = {"seconds": 3.0, "vs_blender": 20.0}


def run_footlock(ob, timings):
    edit = edit_named("footlock")
    return edit(ob, edit.options(), EditContext(timings=timings))


def target_paths(ob, found, n_frames):
    """{shin: (ankle, (n, 3) world path of its IK target)}: the ankle's path, held from each span's start."""
    src = read.read_action(ob, None, frame_range=(1.0, float(n_frames)))
    heads = motion_world_positions(ob, src.motion)
    names = src.motion.skeleton.names
    paths = {}
    for foot in found["contacts"]:
        hip, knee, ankle = foot["leg"]
        path = heads[:, names.index(ankle)].copy()
        for a, b in foot["spans"]:
            lo, hi = int(a) - 1, min(int(b), n_frames) - 1
            if lo < n_frames:
                path[lo:hi + 1] = path[lo]
        paths[knee] = (ankle, path)
    return paths


def blender_path(ob, paths, n_frames):
    """Seconds of adding the IK constraints and baking ``n_frames`` (the target empties keyed before)."""
    empties = []
    for knee, (_ankle, path) in paths.items():
        empty = bpy.data.objects.new(f"IK_{knee}", None)
        bpy.context.scene.collection.objects.link(empty)
        empty.animation_data_create()
        action = bpy.data.actions.new(f"IK_{knee}")
        empty.animation_data.action = action
        frames = np.arange(1, n_frames + 1, dtype=np.float64)
        for i in range(3):
            empty.keyframe_insert("location", index=i, frame=1)
        from addon.blender import compat
        for fc in compat.channels_for(empty, action).fcurves:
            kp = fc.keyframe_points
            kp.add(n_frames - len(kp))
            co = np.empty(2 * n_frames)
            co[0::2], co[1::2] = frames, path[:, fc.array_index]
            kp.foreach_set("co", co)
            kp.foreach_set("interpolation", np.full(n_frames, 1, np.int32))   # LINEAR
            fc.update()
        empties.append(empty)
    t = time.perf_counter()
    for empty, knee in zip(empties, paths):
        c = ob.pose.bones[knee].constraints.new("IK")
        c.target, c.chain_count = empty, 2
    nla_bake(ob, n_frames, 1)
    dt = time.perf_counter() - t
    for knee in paths:
        pb = ob.pose.bones[knee]
        for c in list(pb.constraints):
            pb.constraints.remove(c)
    for empty in empties:
        bpy.data.objects.remove(empty)
    return dt


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=600.0, help="the take's length (default 600: 10 minutes)")
    p.add_argument("--slice", type=float, default=20.0, help="seconds Blender's bake is measured on (default 20)")
    p.add_argument("--repeat", type=int, default=2, help="runs of the edit; the best is reported (default 2)")
    p.add_argument("--mocap", default=None)
    args = p.parse_args(argv)
    info = machine_info()
    print(f"machine: {info.get('cpu')}, {info.get('cores')} cores, bpy {bpy.app.version_string}, "
          f"load {os.getloadavg()[0]:.1f}")
    take = workload.build(args.seconds, args.mocap)
    ob, n = take.walk, take.n_frames
    restore = Restore(ob)
    best, found = None, None
    for _ in range(max(1, args.repeat)):
        timings = {}
        t = time.perf_counter()
        result = run_footlock(ob, timings)
        dt = time.perf_counter() - t
        if best is None or dt < best[0]:
            best = (dt, dict(timings))
        found = result.to_json()
        restore()
    assert found is not None and best is not None
    spans = sum(len(c["spans"]) for c in found["contacts"])
    slide = found["quality"]["foot_slide_leg_s"]
    print(f"take: {n} frames at 120 fps ({args.seconds:g} s), {spans} contact spans pinned; foot slide "
          f"{slide.get('source', 0):.4f} -> {slide.get('result', 0):.4f} leg/s")
    phases = ", ".join(f"{k} {v:.2f}" for k, v in best[1].items())
    print(f"footlock edit: {best[0]:.2f} s ({phases})")
    m = min(n, int(round(args.slice * workload.FPS)))
    paths = target_paths(ob, found, m)
    bake = blender_path(ob, paths, m)
    restore()
    scaled = bake * n / m
    note = "" if m == n else f" (measured on the first {m} frames: {bake:.2f} s, scaled linearly to {n})"
    print(f"Blender: IK constraints + nla.bake: {scaled:.1f} s{note}")
    ratio = scaled / best[0]
    ok = lambda good: "met" if good else "MISSED"   # noqa: E731
    print(f"Targets: {ratio:.1f}x faster than Blender (target {TARGETS['vs_blender']:g}x: "
          f"{ok(ratio >= TARGETS['vs_blender'])}); {best[0]:.2f} s (target < {TARGETS['seconds']:g} s: "
          f"{ok(best[0] < TARGETS['seconds'])})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
