"""Benchmark: the transition edit on two long takes, against the NLA path a user would take.

    bench/run.sh --transition [--sizes 10s,1m,10m] [--skip-baselines-over 1m] [--repeat 3]

Workload (``workload.build``): the CMU 12_01 walk and the CMU 13_26 wave (another subject)
each tiled to the size at 120 fps. Ours: ``transition`` from the walk to the wave with
``--cut auto`` over full-length windows (all of A, all of B but the blend), the default
0.2 s inertialized blend, ground alignment and the quality report, in one process with the
file open. Blender's path: the walk on one NLA strip, the wave on a strip above it starting
at our cut with a 24-frame blend-in, then ``nla.bake`` (step 1, visual keying) over the
output's frames. Ratios are measured in the same run; nothing here asserts a time.

The cut search is also timed on its own at every size, with the number of frames whose
features it computed: its cost must not grow like the product of the window lengths.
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
from addon.blender import compat  # noqa: E402
from addon.blender.armature import armature_axes  # noqa: E402
from addon.blender.edits import EditContext, edit_named  # noqa: E402
from addon.blender.edits import transition as adapter  # noqa: E402
from addon.core.edits import transition as core  # noqa: E402

TARGETS = {"seconds_10m": 2.0, "vs_nla": 20.0}


def run_transition(w, timings=None):
    edit = edit_named("transition")
    n = w.n_frames
    options = edit.options(to_action=w.wave.animation_data.action.name, window_a=(1.0, float(n)),
                           window_b=(1.0, float(n)), set_scene=False)
    return edit(w.walk, options, EditContext(timings=timings))


def time_cut_search(w):
    """The cut search alone over full windows: seconds and frames whose features were computed."""
    a = adapter._Clip(w.walk, None, bpy.context.scene)
    b = core.AtRateOn(adapter._Clip(w.wave, None, bpy.context.scene).motion, a.motion.fps, a.motion.skeleton)
    up, forward = armature_axes(w.walk)
    blend = core.blend_frames(None, a.motion.fps)
    feet = adapter._feet(a.motion, up)
    counted = []
    wa, wb = (1, a.motion.n_frames - 1), (0, b.n_frames - 1 - blend)

    def feat(m, window):
        contact = adapter._contacts(m, window, feet, up)     # once per clip, as the adapter does
        def f(frames):
            counted.append(len(frames))
            return core.features(m, frames, feet, up, forward, adapter.MILLIMETRE, blend, contact)
        return f
    t = time.perf_counter()
    cut = core.search_cut(feat(a.motion, wa), feat(b, wb), wa, wb)
    return {"search_s": time.perf_counter() - t, "feature_frames": int(sum(counted)), "cut": [cut.a, cut.b],
            "window_frames": [a.motion.n_frames - 1, b.n_frames - blend]}


def baseline_nla(w, cut_frame, n_out):
    """Walk strip, wave strip above it from ``cut_frame`` with a 24-frame blend-in, baked."""
    ob = w.walk
    restore = Restore(ob)
    ad = ob.animation_data
    walk_action, wave_action = ad.action, w.wave.animation_data.action
    ad.action = None
    lower = ad.nla_tracks.new().strips.new("walk", 1, walk_action)
    upper = ad.nla_tracks.new(prev=ad.nla_tracks[0]).strips.new("wave", int(cut_frame), wave_action)
    upper.blend_in = 24
    for strip, act in ((lower, walk_action), (upper, wave_action)):
        if compat.HAS_SLOTS and getattr(strip, "action_slot", None) is None and len(act.slots):
            strip.action_slot = act.slots[0]
    t = time.perf_counter()
    nla_bake(ob, n_out, 1)
    dt = time.perf_counter() - t
    restore()
    return {"wall_s": dt, "what": "NLA walk + wave strip (blend-in 24) + bpy.ops.nla.bake(step=1, visual_keying=True)"}


def bench_size(label, seconds, args):
    print(f"== {label}: building the workload ...", flush=True)
    w = workload.build(seconds)
    restore = Restore(w.walk)
    splits = []

    def once():
        t = {}
        result = run_transition(w, t)
        splits.append(t)
        restore()
        return result
    best, runs, result = best_of(once, args.repeat)
    split = splits[int(np.argmin(runs))]
    row = {"frames_in": w.n_frames, "wall_s": best, "runs_s": runs, **{k + "_s": v for k, v in split.items()},
           "cut_a": result.data["cut_a"], "cut_b": result.data["cut_b"], "frames_out": result.data["frame_end"],
           "seam_cm": result.data["quality"]["seam"]["step_cm"]}
    row.update(time_cut_search(w))
    if seconds <= args.skip_baselines_over:
        print("   NLA + bake ...", flush=True)
        base = baseline_nla(w, result.data["cut_a"], int(result.data["frame_end"]))
        row["nla_s"] = base["wall_s"]
        row["vs_nla"] = base["wall_s"] / best
    return row


def _judge(rows: dict) -> list:
    """The issue's targets, on the longest take measured."""
    if not rows:
        return []
    label, r = max(rows.items(), key=lambda kv: kv[1]["frames_in"])
    lines = [f"target: transition under {TARGETS['seconds_10m']:g} s at {label}: {r['wall_s']:.2f} s "
             f"{'met' if r['wall_s'] < TARGETS['seconds_10m'] else 'NOT met'}"]
    if "vs_nla" in r:
        lines.append(f"target: at least {TARGETS['vs_nla']:g}x the NLA path at {label}: {r['vs_nla']:.0f}x "
                     f"{'met' if r['vs_nla'] >= TARGETS['vs_nla'] else 'NOT met'}")
    small = min(rows.values(), key=lambda x: x["frames_in"])
    lines.append(f"cut search: windows {small['window_frames']} -> {r['window_frames']} frames, features of "
                 f"{small['feature_frames']} -> {r['feature_frames']} frames, {small['search_s']:.3f} -> "
                 f"{r['search_s']:.3f} s")
    return lines


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="10s,1m,10m")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--skip-baselines-over", default="10m", help="no NLA baseline for longer takes")
    p.add_argument("--json", default=str(HERE / "results" / "transition.json"))
    args = p.parse_args(argv)
    args.skip_baselines_over = parse_duration(args.skip_baselines_over)
    rows = {}
    for size in [s.strip() for s in args.sizes.split(",") if s.strip()]:
        rows[size] = bench_size(size, parse_duration(size), args)
        r = rows[size]
        print(f"   transition {r['wall_s']:.2f} s (read {r.get('read_s', 0):.2f}, core {r.get('core_s', 0):.2f}, "
              f"write {r.get('write_s', 0):.2f}); cut {r['cut_a']:g}/{r['cut_b']:g}, seam {r['seam_cm']:.1f} cm; "
              f"search alone {r['search_s']:.3f} s over {r['window_frames']} frames, "
              f"{r['feature_frames']} feature frames"
              + (f"; NLA+bake {r['nla_s']:.1f} s = {r['vs_nla']:.0f}x" if "nla_s" in r else ""), flush=True)
    judged = _judge(rows)
    for line in judged:
        print(line)
    out = {"machine": machine_info(), "rows": rows, "targets": TARGETS, "judged": judged}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=1))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
