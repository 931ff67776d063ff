"""Benchmark: the blend's time warp and core on long takes, and (with the adapter) the whole edit
against the NLA path a user would take.

    OPENBLAS_NUM_THREADS=1 $PY bench/bench_blend.py [--sizes 10s,1m,10m] [--repeat 3] [--skip-baselines-over 1m]

(bench/run.sh runs only the edits and the transition benchmarks; this one runs on its own.)

Workload (``workload.build``): the CMU 12_01 walk tiled to the size at 120 fps, read as the
edit reads it (``read.open_action``), and the same walk retimed by 0.8 (``resample`` core:
0.8 times the speed, 1.25 times the frames). Timed per size, best of ``--repeat``:

* the time warp alone (``blend.time_map``: grid features of both clips, the banded
  coarse-to-fine dynamic programme, the map), with the grid's sizes and how many cells the
  full quadratic grid would have had;
* the whole core blend at w = 0.5, ``--timewarp auto``, ``--timing blend``;
* with ``blend`` in the registry: the edit on Blender data (read, core, write), and Blender's
  path for the same result without registration: the walk and its retimed copy as two NLA
  strips, the upper one at influence 0.5, then ``nla.bake`` (step 1, visual keying).

Ratios are measured in the same run: every size's time per frame against the 10-second take's
(1.0 is linear growth), and the edit against the NLA bake. Nothing here asserts a time.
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
from bench_edits import Restore, best_of, machine_info, nla_bake, parse_duration  # noqa: E402
from addon.blender import compat, read  # noqa: E402
from addon.blender.armature import armature_axes  # noqa: E402
from addon.blender.edits import EDITS, EditContext, edit_named  # noqa: E402
from addon.blender.write import write_action  # noqa: E402
from addon.core.edits import blend as core  # noqa: E402
from addon.core.edits.resample import ResampleOptions, resample  # noqa: E402

TARGETS = {"seconds_10m": 3.0, "vs_nla": 20.0}
FACTOR = 0.8


def read_walk(ob):
    src = read.open_action(ob, None, bpy.context.scene)
    grid = src.grid()
    motion, _animated = src.sample(grid, src.grid_fps(grid))
    src.release()
    return motion


def retimed(a):
    """The walk at FACTOR times its speed (the resample edit's core, its options validated)."""
    return resample(a, ResampleOptions(target="FACTOR", factor=FACTOR).validate())


def time_warp_only(a, b, up, forward, repeat):
    best, runs, tmap = best_of(lambda: core.time_map(a, b, up, forward), repeat)
    stride = max(1, int(round(a.fps / core.WARP_FPS)))
    ga, gb = (len(core.grid_frames(m.n_frames, stride)) for m in (a, b))
    return {"warp_s": best, "warp_runs_s": runs, "grid": [ga, gb], "full_grid_cells": ga * gb,
            "slope_range": list(tmap.slope_range()),
            "map_error_frames": float(np.abs(tmap.b_of_a - np.arange(a.n_frames) / FACTOR).max())}


def core_blend(a, b, up, forward, repeat):
    best, runs, result = best_of(lambda: core.blend(a, b, core.Weight.constant(0.5), up=up, forward=forward),
                                 repeat)
    return {"core_s": best, "core_runs_s": runs, "frames_out": result.motion.n_frames}


def animated_channels(ob):
    """{bone: channel kinds} the armature's action keys (the walk's 96 F-curves)."""
    src = read.open_action(ob, None, bpy.context.scene)
    animated = src.sample(src.grid()[:2], src.fps)[1]
    src.release()
    return animated


def store_retimed(w, b, channels=None):
    """The retimed walk as an action of the walk's armature (for the edit and the NLA path), keyed on
    the channels the walk keys, as ``resample --factor`` writes it (``channels`` None: every channel
    of every bone, 255 F-curves, as this benchmark stored it before 2026-12-21)."""
    ob = w.walk
    keep = ob.animation_data.action
    action = write_action(ob, b, "walk_0.8", 1.0 + np.arange(b.n_frames), channels)
    compat.assign_action(ob, keep)
    return action


def run_edit(w, with_action, timings):
    options = edit_named("blend").options(with_action=with_action.name, weight=0.5, set_scene=False)
    return edit_named("blend")(w.walk, options, EditContext(timings=timings))


def baseline_nla(w, with_action, n_out):
    """The walk on one strip, its retimed copy on a strip above at influence 0.5, baked."""
    ob = w.walk
    restore = Restore(ob)
    ad = ob.animation_data
    walk_action = ad.action
    ad.action = None
    lower_track = ad.nla_tracks.new()
    upper_track = ad.nla_tracks.new(prev=lower_track)
    strips = [lower_track.strips.new("walk", 1, walk_action), upper_track.strips.new("walk_0.8", 1, with_action)]
    for strip in strips:
        if compat.HAS_SLOTS and getattr(strip, "action_slot", None) is None and len(strip.action.slots):
            strip.action_slot = strip.action.slots[0]
    # A strip's influence counts only when animated: one key at 0.5 on the upper strip.
    strips[1].use_animated_influence = True
    strips[1].influence = 0.5
    strips[1].keyframe_insert("influence", frame=1)
    t = time.perf_counter()
    nla_bake(ob, n_out, 1)
    dt = time.perf_counter() - t
    restore()
    return dt


def bench_size(label, seconds, args):
    print(f"== {label}: building the workload ...", flush=True)
    w = workload.build(seconds)
    up, forward = armature_axes(w.walk)
    a = read_walk(w.walk)
    b = retimed(a)
    row = {"frames_a": a.n_frames, "frames_b": b.n_frames}
    row.update(time_warp_only(a, b, up, forward, args.repeat))
    row.update(core_blend(a, b, up, forward, args.repeat))
    print(f"   time warp {row['warp_s']:.3f} s (grid {row['grid']}, slopes {row['slope_range'][0]:.2f}.."
          f"{row['slope_range'][1]:.2f}, largest error against the retiming {row['map_error_frames']:.2f} "
          f"frames); core blend {row['core_s']:.3f} s, {row['frames_out']} frames out", flush=True)
    if any(e.name == "blend" for e in EDITS):
        row.update(edit_and_baseline(w, b, seconds, args))
    return row


def edit_and_baseline(w, b, seconds, args):
    with_action = store_retimed(w, b, animated_channels(w.walk))
    restore = Restore(w.walk)
    splits = []

    def once():
        t = {}
        result = run_edit(w, with_action, t)
        splits.append(t)
        restore()
        return result
    best, runs, result = best_of(once, args.repeat)
    row = {"edit_s": best, "edit_runs_s": runs, **{f"edit_{k}_s": v for k, v in splits[int(np.argmin(runs))].items()},
           "quality": result.quality}
    print(f"   edit {best:.2f} s (" + ", ".join(f"{k} {v:.2f}" for k, v in splits[int(np.argmin(runs))].items())
          + ")", flush=True)
    if seconds <= args.skip_baselines_over:
        print("   NLA + bake ...", flush=True)
        row["nla_s"] = baseline_nla(w, with_action, int(result.frame_end))
        row["vs_nla"] = row["nla_s"] / best
        print(f"   NLA + bake {row['nla_s']:.1f} s: the edit is {row['vs_nla']:.0f}x faster", flush=True)
    return row


def judge(rows: dict) -> list:
    """Growth against the shortest take measured in this run, and the issue's targets."""
    small = min(rows.values(), key=lambda r: r["frames_a"])
    lines = []
    for label, r in rows.items():
        growth = (r["warp_s"] / small["warp_s"]) / (r["frames_a"] / small["frames_a"])
        lines.append(f"{label}: time warp {r['warp_s']:.3f} s over {r['grid']} grid points "
                     f"({r['full_grid_cells']:,} cells in the full grid), per frame {growth:.2f}x the "
                     f"shortest take's; core blend {r['core_s']:.3f} s"
                     + (f"; edit {r['edit_s']:.2f} s" if "edit_s" in r else "")
                     + (f", NLA+bake {r['nla_s']:.1f} s = {r['vs_nla']:.0f}x" if "nla_s" in r else ""))
    label, big = max(rows.items(), key=lambda kv: kv[1]["frames_a"])
    total = big.get("edit_s", big["core_s"])
    what = "edit" if "edit_s" in big else "core blend (no adapter yet)"
    lines.append(f"target: under {TARGETS['seconds_10m']:g} s at {label} ({what}): {total:.2f} s "
                 f"{'met' if total < TARGETS['seconds_10m'] else 'NOT met'}")
    if "vs_nla" in big:
        lines.append(f"target: at least {TARGETS['vs_nla']:g}x the NLA path at {label}: {big['vs_nla']:.0f}x "
                     f"{'met' if big['vs_nla'] >= TARGETS['vs_nla'] else 'NOT met'}")
    return lines


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for flag, default, kind in (("--sizes", "10s,1m,10m", str), ("--repeat", 3, int),
                                ("--skip-baselines-over", "10m", parse_duration),
                                ("--json", str(HERE / "results" / "blend.json"), str)):
        p.add_argument(flag, default=default, type=kind)
    args = p.parse_args(argv)
    rows = {size: bench_size(size, parse_duration(size), args) for size in args.sizes.split(",") if size}
    judged = judge(rows)
    print("\n".join(judged))
    path = Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"machine": machine_info(), "rows": rows, "targets": TARGETS, "judged": judged},
                               indent=1))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
