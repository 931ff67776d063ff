"""Benchmark: the loop of a long walk against its key I/O floor and against Blender's path.

    OPENBLAS_NUM_THREADS=1 $PY bench/bench_loop.py [--sizes 10s,1m] [--repeat 3] [--skip-baselines-over 1m]

(bench/run.sh runs only the edits and the transition benchmarks; this one runs on its own.)

Workload (``workload.build``): the CMU 12_01 walk tiled to the size at 120 fps (96 Euler F-curves, one
key per frame). Timed per size, best of ``--repeat``, all in the same run:

* ``loop auto``: the edit as the CLI runs it (read every key, find the range over the whole take,
  repair the wrap, write the range's keys, Cycles modifiers, the quality numbers);
* ``loop given``: the same with that range given (no search);
* the key I/O floor: ``foreach_get('co')`` of every key the edit reads plus ``foreach_set`` of the keys
  it writes (as many curves, the range's frames) into a new action;
* Blender's path for the same result by hand: the walk on an NLA strip, the range's start played again
  on a strip above, fading in over the blend at the range's end (a crossfade of the end into the start),
  ``nla.bake`` of the range (visual keying), then a Cycles modifier on every baked curve.

Ratios: the edit over the floor (how close to moving the keys it is) and Blender's path over the edit.
Nothing here asserts a time.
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

import workload  # noqa: E402
from bench_edits import Restore, best_of, curves_of, io_floor, machine_info, parse_duration, select_only  # noqa: E402
from addon.blender import compat  # noqa: E402
from addon.blender.edits import EditContext, edit_named  # noqa: E402


def run_loop(ob, timings, **options):
    edit = edit_named("loop")
    return edit(ob, edit.options(set_scene=False, **options), EditContext(timings=timings))


def time_edit(ob, repeat, **options):
    """(best seconds, its phase timings, the result's JSON)."""
    restore = Restore(ob)
    best = None
    for _ in range(max(1, repeat)):
        timings = {}
        t = time.perf_counter()
        result = run_loop(ob, timings, **options)
        dt = time.perf_counter() - t
        data = result.to_json()
        restore()
        if best is None or dt < best[0]:
            best = (dt, timings, data)
    return best


def blender_path(ob, first, last, blend):
    """Seconds of the NLA crossfade + bake + Cycles modifiers over frames first..last."""
    restore = Restore(ob)
    ad = ob.animation_data
    walk = ad.action
    ad.action = None
    lower, upper = ad.nla_tracks.new(), None
    upper = ad.nla_tracks.new(prev=lower)
    base = lower.strips.new("walk", 1, walk)
    again = upper.strips.new("start", int(last - blend), walk)
    again.action_frame_start, again.action_frame_end = first - blend, first
    again.frame_start, again.frame_end = last - blend, last
    again.blend_in = blend
    for strip in (base, again):
        if compat.HAS_SLOTS and getattr(strip, "action_slot", None) is None and len(strip.action.slots):
            strip.action_slot = strip.action.slots[0]
    t = time.perf_counter()
    select_only(ob)
    with bpy.context.temp_override(active_object=ob, object=ob, selected_objects=[ob],
                                   selected_editable_objects=[ob]):
        bpy.ops.nla.bake(frame_start=int(first), frame_end=int(last), step=1, only_selected=False,
                         visual_keying=True, clear_constraints=False, use_current_action=False,
                         bake_types={"POSE"})
    baked = ad.action
    for fc in compat.all_fcurves(baked):
        fc.modifiers.new("CYCLES")
    dt = time.perf_counter() - t
    restore()
    return dt


def bench_size(label, seconds, args):
    print(f"== {label}: building the workload ...", flush=True)
    w = workload.build(seconds, args.mocap)
    ob = w.walk
    auto_s, auto_t, data = time_edit(ob, args.repeat)
    first, last = data["range"]
    given_s, given_t, _ = time_edit(ob, args.repeat, frame_range=(first, last))
    curves = curves_of(ob)
    frames = int(last - first + 1)
    floor = io_floor(ob, curves, curves, frames, False, args.repeat)
    row = {"frames": w.n_frames, "curves": len(curves), "keys_read": floor["keys_read"],
           "keys_written": floor["keys_written"], "range": [first, last], "repair": data["repair"],
           "seam_cost": data["seam_cost"], "auto_s": auto_s, "auto_phases_s": auto_t, "given_s": given_s,
           "given_phases_s": given_t, "floor_s": floor["wall_s"], "floor_read_s": floor["read_s"],
           "floor_write_s": floor["write_s"], "auto_vs_floor": auto_s / floor["wall_s"],
           "given_vs_floor": given_s / floor["wall_s"]}
    if seconds <= args.skip_baselines_over:
        blend = max(1, int(round(0.2 * workload.FPS)))
        best, _runs, _ = best_of(lambda: blender_path(ob, first, last, blend), args.repeat)
        row["blender_s"] = best
        row["blender_vs_auto"] = best / auto_s
    return row


def table(label, r):
    phases = ", ".join(f"{k} {v:.3f}" for k, v in r["auto_phases_s"].items())
    lines = [f"{label}: {r['frames']:,} frames, {r['curves']} curves, {r['keys_read']:,} keys read, "
             f"{r['keys_written']:,} written; range {r['range'][0]:g}..{r['range'][1]:g} ({r['repair']})",
             f"  loop auto   {r['auto_s']:.3f} s ({phases}) = {r['auto_vs_floor']:.1f}x the key I/O floor",
             f"  loop given  {r['given_s']:.3f} s = {r['given_vs_floor']:.1f}x the floor",
             f"  I/O floor   {r['floor_s']:.3f} s (foreach_get {r['floor_read_s']:.3f}, foreach_set "
             f"{r['floor_write_s']:.3f})"]
    if "blender_s" in r:
        lines.append(f"  Blender: NLA crossfade + bake + Cycles {r['blender_s']:.2f} s: the edit is "
                     f"{r['blender_vs_auto']:.0f}x faster")
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="10s,1m", help="take lengths (default 10s,1m)")
    p.add_argument("--repeat", type=int, default=3, help="runs per measurement; the best is reported")
    p.add_argument("--skip-baselines-over", default="inf", metavar="N", help="skip the NLA bake above N seconds")
    p.add_argument("--mocap", default=None, help="folder with cmu_12_01_walk.bvh and cmu-13_26.bvh")
    p.add_argument("--json", default=None, help="also write the results here")
    args = p.parse_args(argv)
    args.skip_baselines_over = parse_duration(args.skip_baselines_over)
    machine = machine_info()
    print(f"Loop benchmark on {machine['cpu']} ({machine['cores']} cores), bpy {machine['bpy']}", flush=True)
    results = {}
    for label in (s.strip() for s in args.sizes.split(",") if s.strip()):
        results[label] = bench_size(label, parse_duration(label), args)
        print(table(label, results[label]), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps({"machine": machine, "sizes": results}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
