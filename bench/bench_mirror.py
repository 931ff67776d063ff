"""Benchmark: the mirror edit on a long take, against a per-frame Paste X-Flipped loop and the key I/O floor.

    OPENBLAS_NUM_THREADS=1 $PY bench/bench_mirror.py [--sizes 10m] [--repeat 3] [--loop-frames 240]

(bench/run.sh runs only the edits and the transition benchmarks; this one runs on its own.)

Workload (``workload.build``): the CMU 12_01 walk tiled to the size at 120 fps, with Euler channels
(``walk``: 96 F-curves) and quaternion channels (``walk_quat``: 127). Timed per take, best of
``--repeat``:

* the edit (``mirror``, every bone paired by name: read, core, write, quality numbers) on the takes as
  imported (CMU's measured rest is not symmetric: every bone is sampled and solved) and on the Euler
  take with its rest made symmetric (``symmetrize_rest``: every bone mirrored curve by curve);
* the per-frame loop a user would script: on a copy of the action, at every frame ``frame_set``,
  ``pose.copy()``, ``pose.paste(flipped=True)`` and ``keyframe_insert`` of each bone's animated
  channels (its rotation in its mode, and location where it has location curves), which
  overwrites the frame's keys in place (the next frame still reads its own, untouched key). It is
  measured on the first ``--loop-frames`` frames and extrapolated linearly to the take (its cost
  per frame does not depend on the frame; the extrapolation is printed as such);
* the key I/O floor: reading every F-curve's keys with ``foreach_get('co')`` and writing as many
  LINEAR keys into a new action with ``keyframe_points.add`` + ``foreach_set`` (``io_floor`` of
  ``bench_edits``): what any edit that reads and rewrites the whole action costs at least.

Ratios are measured in the same run. Targets (issue 21): the edit at least 50x the per-frame loop,
and within 2x the key I/O floor. Nothing here asserts a time.
"""
from __future__ import annotations

import argparse
import json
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
from bench_edits import Restore, best_of, curves_of, io_floor, machine_info, parse_duration, profile_top  # noqa: E402
from addon.blender import compat  # noqa: E402
from addon.blender.channels import bone_name_from_path  # noqa: E402
from addon.blender.edits import EditContext, edit_named  # noqa: E402

TARGETS = {"vs_loop": 50.0, "vs_floor": 2.0}


def run_edit(ob, timings):
    edit = edit_named("mirror")
    return edit(ob, edit.options(), EditContext(timings=timings))


def edit_row(ob, repeat, profile):
    restore = Restore(ob)
    splits = []

    def once():
        t = {}
        result = run_edit(ob, t)
        splits.append(t)
        restore()
        return result
    best, runs, result = best_of(once, repeat)
    split = splits[int(np.argmin(runs))]
    row = {"edit_s": best, "edit_runs_s": runs, **{f"edit_{k}_s": v for k, v in split.items()},
           "pairs": len(result.details.pairs), "centre": len(result.details.centre)}
    if profile:
        row["profile"] = profile_top(lambda: (run_edit(ob, {}), restore()))
    return row


def paste_loop(ob, n_frames):
    """Seconds for the per-frame Copy Pose + Paste X-Flipped + keyframe_insert loop over frames 1..n."""
    restore = Restore(ob)
    source = ob.animation_data.action
    work = source.copy()
    compat.assign_action(ob, work, restore.slot)
    keyed = {}
    for fc in curves_of(ob):
        bone, prop = bone_name_from_path(fc.data_path)
        keyed.setdefault(bone, set()).add(prop)
    bones = [(ob.pose.bones[b], sorted(props)) for b, props in keyed.items() if b in ob.pose.bones]
    for pb in ob.pose.bones:
        if hasattr(pb, "select"):
            pb.select = True
        else:
            pb.bone.select = True
    scene = bpy.context.scene
    bpy.context.view_layer.objects.active = ob
    for other in bpy.context.view_layer.objects:
        other.select_set(other is ob)
    with bpy.context.temp_override(object=ob, active_object=ob, selected_pose_bones=list(ob.pose.bones)):
        bpy.ops.object.mode_set(mode="POSE")
        t = time.perf_counter()
        for f in range(1, n_frames + 1):
            scene.frame_set(f)
            bpy.ops.pose.copy()
            bpy.ops.pose.paste(flipped=True)
            for pb, props in bones:
                for prop in props:
                    pb.keyframe_insert(prop, frame=f, group=pb.name)
        dt = time.perf_counter() - t
        bpy.ops.object.mode_set(mode="OBJECT")
    restore()
    return dt


def bench_take(label, ob, n_frames, args):
    row = {"frames": n_frames, "curves": len(curves_of(ob))}
    row.update(edit_row(ob, args.repeat, args.profile))
    all_curves = curves_of(ob)
    floor = io_floor(ob, all_curves, all_curves, n_frames, False, args.repeat)
    row["floor_s"], row["floor"] = floor["wall_s"], floor
    sliced = min(args.loop_frames, n_frames)
    loop = paste_loop(ob, sliced)
    row["loop_frames_measured"] = sliced
    row["loop_measured_s"] = loop
    row["loop_s"] = loop * n_frames / sliced
    row["loop_extrapolated"] = sliced < n_frames
    row["vs_loop"] = row["loop_s"] / row["edit_s"]
    row["vs_floor"] = row["edit_s"] / row["floor_s"]
    phases = ", ".join(f"{k[5:-2]} {row[k]:.2f}" for k in ("edit_read_s", "edit_core_s", "edit_write_s") if k in row)
    print(f"   {label}: mirror {row['edit_s']:.2f} s ({phases}); key I/O floor {row['floor_s']:.2f} s "
          f"= {row['vs_floor']:.2f}x; paste loop {row['loop_s']:.1f} s"
          + (f" (extrapolated from {sliced} frames: {loop:.2f} s)" if row["loop_extrapolated"] else "")
          + f" = {row['vs_loop']:.0f}x", flush=True)
    return row


def symmetrize_rest(ob):
    """The armature's rest made symmetric across X (centre bones into the plane, each Right/R bone its
    Left/L partner reflected, roll negated), as a symmetric production rig is: the curve-by-curve path."""
    bpy.context.view_layer.objects.active = ob          # mode_set acts on the view layer's active object
    with bpy.context.temp_override(active_object=ob, object=ob):
        bpy.ops.object.mode_set(mode="EDIT")
        bones = ob.data.edit_bones
        right = {}
        for eb in bones:
            name = eb.name
            other = ("Right" + name[4:] if name.startswith("Left") else
                     "R" + name[1:] if name[:1] == "L" and name[1:2].isupper() else None)
            if other is not None and other in bones:
                right[other] = name
        for eb in bones:
            if eb.name not in right and eb.name not in right.values():
                eb.head.x = eb.tail.x = 0.0
                eb.roll = 0.0
        for r, left in right.items():
            a, b = bones[left], bones[r]
            b.head, b.tail, b.roll = (-a.head.x, a.head.y, a.head.z), (-a.tail.x, a.tail.y, a.tail.z), -a.roll
        bpy.ops.object.mode_set(mode="OBJECT")


def bench_size(label, seconds, args):
    print(f"== {label}: building the workload ...", flush=True)
    w = workload.build(seconds)
    out = {}
    for take, ob in (("euler", w.walk), ("quaternion", w.walk_quat)):
        out[take] = bench_take(f"{label} {take} ({w.n_keys(ob):,} keys)", ob, w.n_frames, args)
    symmetrize_rest(w.walk)
    out["euler_symmetric_rest"] = bench_take(f"{label} euler, rest made symmetric", w.walk, w.n_frames, args)
    return out


def judge(rows: dict) -> list:
    lines = []
    label = max(rows, key=lambda k: rows[k]["euler"]["frames"])
    for take, r in rows[label].items():
        how = f" (loop extrapolated from {r['loop_frames_measured']} frames)" if r["loop_extrapolated"] else ""
        lines.append(f"target: mirror at least {TARGETS['vs_loop']:g}x the per-frame paste loop at {label} {take}: "
                     f"{r['vs_loop']:.0f}x{how} {'met' if r['vs_loop'] >= TARGETS['vs_loop'] else 'NOT met'}")
        lines.append(f"target: mirror within {TARGETS['vs_floor']:g}x the key I/O floor at {label} {take}: "
                     f"{r['vs_floor']:.2f}x {'met' if r['vs_floor'] <= TARGETS['vs_floor'] else 'NOT met'}")
    return lines


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for flag, default, kind in (("--sizes", "10m", str), ("--repeat", 3, int), ("--loop-frames", 240, int),
                                ("--json", str(HERE / "results" / "mirror.json"), str)):
        p.add_argument(flag, default=default, type=kind)
    p.add_argument("--profile", action="store_true", help="profile one edit run per take")
    args = p.parse_args(argv)
    rows = {size: bench_size(size, parse_duration(size), args) for size in args.sizes.split(",") if size}
    judged = judge(rows)
    print("\n".join(judged))
    path = Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"machine": machine_info(), "rows": rows, "targets": TARGETS, "judged": judged},
                               indent=1, default=str))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
