"""Benchmark: the three edits on a long mocap take, against Blender's own tools, in one process.

Run it through ``bench/run.sh`` (sets up the venv, one BLAS thread, a throw-away Blender
user folder). For every take length it builds the workload (``workload.py``), then times:

* our operations (the registry's edits, ``addon.blender.edits``), with the file already open: the best
  of ``--repeat`` runs, split into read / core / write by the ``timings`` hook, then one
  more run for peak memory;
* Blender's Bake Action (``bpy.ops.nla.bake``): step 4 for the resample, step 1 for the
  freeze (Copy Rotation constraints, visual keying) and for the splice (NLA: the walk in
  one track, an upper-body-only copy of the wave in a REPLACE track above);
* each operation's I/O floor: ``foreach_get`` of the keys it must read plus
  ``foreach_set`` of the keys it must write into a new action;
* a per-key ``keyframe_insert`` loop writing each operation's output (10-second take
  only) and the core's FK over the whole take against a per-frame Python loop.

Prints a table per take and writes JSON (``--json``, default bench/results/latest.json).
No assertion is made on any number.
"""
from __future__ import annotations

import argparse
import cProfile
import datetime
import io
import json
import os
import platform
import pstats
import resource
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(HERE))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

import workload  # noqa: E402
from addon.blender import compat, read, write  # noqa: E402
from addon.blender.armature import skeleton_from_armature  # noqa: E402
from addon.blender.channels import LINEAR, bone_name_from_path  # noqa: E402
from addon.blender.edits import EditContext, edit_named  # noqa: E402
from addon.core.edits import resample as core_resample  # noqa: E402
from addon.core import fk  # noqa: E402

FREEZE_BONES = ["Head", "RightHand"]
KEY_BYTES = 8                   # one key = float32 (frame, value): what foreach_get('co') moves
TARGETS = {                     # from the issue, judged on the longest take
    "resample_vs_bake": 5.0,    # at least 5x faster than nla.bake(step=4)
    "resample_vs_floor": 1.5,   # within 1.5x of its I/O floor
    "freeze_vs_bake": 50.0,     # at least 50x faster than nla.bake(step=1)
    "splice_vs_bake": 20.0,     # at least 20x faster than the baked NLA setup
    "fk_rate": 5e6,             # joint-frames per second, one core
    "memory_vs_keys": 3.0,      # Python-side peak at most 3x the key data read
    "linear": 1.3,              # time per frame at the longest take / at the next shorter one
}


# --------------------------------------------------------------------------- measuring

def _status_kb(field):
    """A kB field of /proc/self/status (VmRSS: resident now, VmHWM: its peak); 0 if absent."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    return 0


def rss_kb():
    return _status_kb("VmRSS")


def hwm_kb():
    return _status_kb("VmHWM")


def reset_hwm():
    """Reset the kernel's peak-RSS counter (VmHWM) to the current RSS; False if not allowed."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


class Memory:
    """Peak memory of one call.

    * ``py_peak_mb``: tracemalloc's peak, Python and numpy allocations (numpy reports its
      buffers to tracemalloc); Blender's C allocations are not in it.
    * ``rss_peak_mb``: the peak resident set above the RSS at the start (VmHWM after
      resetting it through /proc/self/clear_refs): everything, including Blender's C
      allocations such as the new action's keys (about 72 bytes per key).
    * ``maxrss_delta_mb``: the change of getrusage(RUSAGE_SELF).ru_maxrss over the call,
      taken after the reset (without one it only moves when the call exceeds every
      earlier peak of the process).
    ``phase_peaks`` (with a timings dict from ``phase_recorder``): tracemalloc peak per phase.
    """

    def __enter__(self):
        self.rss0 = rss_kb()
        self.hwm_ok = reset_hwm()
        self.maxrss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        tracemalloc.start()
        return self

    def __exit__(self, *exc):
        _cur, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        self.py_peak_mb = peak / 1e6
        self.rss_peak_mb = (hwm_kb() - self.rss0) / 1e3 if self.hwm_ok else None
        self.maxrss_delta_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - self.maxrss0) / 1e3
        return False


class PhasePeaks(dict):
    """A ``timings`` dict that also records tracemalloc's peak of each phase as it ends."""

    def __init__(self):
        super().__init__()
        self.peaks = {}

    def __setitem__(self, phase, seconds):
        super().__setitem__(phase, seconds)
        if tracemalloc.is_tracing():
            _cur, peak = tracemalloc.get_traced_memory()
            self.peaks[phase] = max(self.peaks.get(phase, 0.0), peak / 1e6)
            tracemalloc.reset_peak()


def best_of(fn, repeat, cleanup=None):
    """(best seconds, all runs, best run's result of fn) over ``repeat`` calls."""
    runs, best = [], None
    for _ in range(max(1, repeat)):
        t = time.perf_counter()
        result = fn()
        dt = time.perf_counter() - t
        runs.append(dt)
        if best is None or dt < best[0]:
            if best is not None and cleanup:
                cleanup(best[1])
            best = (dt, result)
        elif cleanup:
            cleanup(result)
    return best[0], runs, best[1]


def profile_top(fn, n=14):
    pr = cProfile.Profile()
    pr.enable()
    try:
        fn()
    finally:
        pr.disable()
    out = io.StringIO()
    pstats.Stats(pr, stream=out).sort_stats("tottime").print_stats(n)
    text = out.getvalue()
    start = text.find("   ncalls")
    text = text[start:] if start >= 0 else text
    text = text.replace(str(REPO) + os.sep, "").replace(os.path.dirname(np.__path__[0]) + os.sep, "")
    return text.rstrip()


# --------------------------------------------------------------------------- scene helpers

class Restore:
    """Put an armature's action (and slot) back after something replaced it."""

    def __init__(self, ob):
        self.ob = ob
        self.action = ob.animation_data.action
        self.slot = compat.slot_identifier(ob)
        self.actions = set(bpy.data.actions)

    def __call__(self):
        ad = self.ob.animation_data
        while len(ad.nla_tracks):
            ad.nla_tracks.remove(ad.nla_tracks[0])
        compat.assign_action(self.ob, self.action, self.slot)
        for act in list(bpy.data.actions):
            if act not in self.actions:
                bpy.data.actions.remove(act)
        # Channels an action does not animate read the pose bones' values: put the rest pose
        # back (a bake leaves its last visual pose in them).
        for pb in self.ob.pose.bones:
            pb.location = (0.0, 0.0, 0.0)
            pb.rotation_quaternion = (1.0, 0.0, 0.0, 0.0)
            pb.rotation_euler = (0.0, 0.0, 0.0)
            pb.scale = (1.0, 1.0, 1.0)
        bpy.context.scene.frame_set(1)


def container(ob):
    return compat.channels_for(ob, ob.animation_data.action)


def select_only(ob):
    for o in bpy.context.view_layer.objects:
        o.select_set(o == ob)
    bpy.context.view_layer.objects.active = ob


def nla_bake(ob, n_frames, step):
    select_only(ob)
    with bpy.context.temp_override(active_object=ob, object=ob, selected_objects=[ob],
                                   selected_editable_objects=[ob]):
        bpy.ops.nla.bake(frame_start=1, frame_end=n_frames, step=step, only_selected=False,
                         visual_keying=True, clear_constraints=False, use_current_action=False,
                         bake_types={"POSE"})
    return ob.animation_data.action


# --------------------------------------------------------------------------- our operations

def run_edit(name, ob, timings, **options):
    """The edit as the CLI and operators run it, with its phase timings."""
    edit = edit_named(name)
    return edit(ob, edit.options(**options), EditContext(timings=timings))


def op_resample(ob):
    return lambda t: run_edit("resample", ob, t, fps=30, set_scene=False)


def op_freeze(ob, space):
    first = float(ob.animation_data.action.frame_range[0])
    return lambda t: run_edit("freeze", ob, t, bones=tuple(FREEZE_BONES), frame=first, space=space)


def op_splice(ob, upper):
    return lambda t: run_edit("splice", ob, t, upper_action=upper.animation_data.action.name)


def run_op(name, ob, op, repeat, memory=True):
    restore = Restore(ob)
    splits = []

    def once():
        t = {}
        result = op(t)
        splits.append(t)
        restore()
        return result

    best, runs, _ = best_of(once, repeat)
    split = splits[int(np.argmin(runs))]
    row = {"wall_s": best, "runs_s": runs, "read_s": split.get("read", 0.0), "core_s": split.get("core", 0.0),
           "write_s": split.get("write", 0.0)}
    if memory:
        phases = PhasePeaks()
        with Memory() as mem:
            op(phases)
        restore()
        # Each phase mark resets tracemalloc's peak: the call's peak is the largest phase peak.
        py_peak = max([mem.py_peak_mb, *phases.peaks.values()])
        row.update(py_peak_mb=py_peak, rss_peak_mb=mem.rss_peak_mb, maxrss_delta_mb=mem.maxrss_delta_mb,
                   py_peak_by_phase_mb=phases.peaks)
    return row


# --------------------------------------------------------------------------- I/O floors

def curves_of(ob, bones=None, props=None):
    out = []
    for fc in container(ob).fcurves:
        bone, prop = bone_name_from_path(fc.data_path)
        if (bones is None or bone in bones) and (props is None or prop in props):
            out.append(fc)
    return out


def floor_read(fcurves, interpolation):
    t = time.perf_counter()
    n = 0
    for fc in fcurves:
        kp = fc.keyframe_points
        k = len(kp)
        co = np.empty(2 * k, np.float32)
        kp.foreach_get("co", co)
        if interpolation:
            ip = np.empty(k, np.uint8)
            kp.foreach_get("interpolation", ip)
        n += k
    return time.perf_counter() - t, n


def floor_write(ob, specs, n_keys):
    """Write ``specs`` [(data_path, index, group)] curves of ``n_keys`` LINEAR keys into a new action."""
    restore = Restore(ob)
    co = np.empty(2 * n_keys, np.float32)
    co[0::2] = np.arange(1, n_keys + 1)
    co[1::2] = np.linspace(0, 1, n_keys)
    ip = np.full(n_keys, LINEAR, np.uint8)
    t = time.perf_counter()
    _action, bag = compat.new_action_for(ob, "io_floor")
    for path, index, group in specs:
        kp = compat.new_fcurve(bag, path, index, group).keyframe_points
        kp.add(n_keys)
        kp.foreach_set("co", co)
        kp.foreach_set("interpolation", ip)
    dt = time.perf_counter() - t
    restore()
    return dt, len(specs) * n_keys


def spec(fc):
    bone, _prop = bone_name_from_path(fc.data_path)
    return fc.data_path, fc.array_index, bone


def io_floor(ob, read_curves, write_curves, write_keys, interpolation, repeat):
    best_r = best_w = None
    for _ in range(max(1, repeat)):
        r, n_read = floor_read(read_curves, interpolation)
        w, n_written = floor_write(ob, [spec(fc) for fc in write_curves], write_keys)
        best_r = r if best_r is None else min(best_r, r)
        best_w = w if best_w is None else min(best_w, w)
    return {"wall_s": best_r + best_w, "read_s": best_r, "write_s": best_w, "keys_read": n_read,
            "keys_written": n_written, "reads_interpolation": interpolation}


# --------------------------------------------------------------------------- baselines

def baseline_bake_resample(w):
    restore = Restore(w.walk)
    t = time.perf_counter()
    nla_bake(w.walk, w.n_frames, 4)
    dt = time.perf_counter() - t
    restore()
    return {"wall_s": dt, "what": "bpy.ops.nla.bake(step=4, visual_keying=True)"}


def baseline_bake_freeze(w):
    """Copy Rotation (world space) from empties holding the bones' frame-1 orientation, baked."""
    ob = w.walk
    restore = Restore(ob)
    scene = bpy.context.scene
    scene.frame_set(1)
    empties, cons = [], []
    for name in FREEZE_BONES:
        pb = ob.pose.bones[name]
        e = bpy.data.objects.new(f"hold_{name}", None)
        scene.collection.objects.link(e)
        e.matrix_world = ob.matrix_world @ pb.matrix
        c = pb.constraints.new("COPY_ROTATION")
        c.target = e
        empties.append(e)
        cons.append((pb, c))
    bpy.context.view_layer.update()
    t = time.perf_counter()
    nla_bake(ob, w.n_frames, 1)
    dt = time.perf_counter() - t
    for pb, c in cons:
        pb.constraints.remove(c)
    for e in empties:
        bpy.data.objects.remove(e)
    restore()
    return {"wall_s": dt, "what": "Copy Rotation constraints + bpy.ops.nla.bake(step=1, visual_keying=True)"}


def baseline_bake_splice(w):
    """The built-in splice: NLA walk strip, upper-body-only wave strip above (REPLACE), baked."""
    ob, wave = w.walk, w.wave
    restore = Restore(ob)
    sk = skeleton_from_armature(ob)
    from addon.core.edits import freeze as core_freeze, splice as core_splice  # noqa: F401
    root = core_splice.default_splice_root(sk)
    upper_bones = {sk.names[j] for j in sk.subtree(root)}
    upper = wave.animation_data.action.copy()
    upper.name = "wave_upper_only"
    bag = compat.channels_for(wave, upper) if not compat.HAS_SLOTS else _first_bag(upper)
    for fc in [fc for fc in bag.fcurves if bone_name_from_path(fc.data_path)[0] not in upper_bones]:
        bag.fcurves.remove(fc)
    ad = ob.animation_data
    lower_action = ad.action
    ad.action = None
    lower_track = ad.nla_tracks.new()
    lower_strip = lower_track.strips.new("walk", 1, lower_action)
    upper_track = ad.nla_tracks.new(prev=lower_track)
    upper_strip = upper_track.strips.new("wave_upper", 1, upper)
    for strip, act in ((lower_strip, lower_action), (upper_strip, upper)):
        strip.blend_type = "REPLACE"
        if compat.HAS_SLOTS and getattr(strip, "action_slot", None) is None and len(act.slots):
            strip.action_slot = act.slots[0]
    t = time.perf_counter()
    nla_bake(ob, w.n_frames, 1)
    dt = time.perf_counter() - t
    restore()                    # also removes the upper-only copy and the baked action
    return {"wall_s": dt, "what": f"NLA (walk; wave from {root} up, REPLACE) + bpy.ops.nla.bake(step=1, visual_keying=True)"}


def _first_bag(action):
    for layer in action.layers:
        for strip in layer.strips:
            for bag in strip.channelbags:
                return bag
    return None


def baseline_keyframe_insert(ob, motion, frames, channels, modes):
    """Write ``motion`` with pose_bone.keyframe_insert, one call per bone, property and frame."""
    restore = Restore(ob)
    values = {}
    for j, name in enumerate(motion.skeleton.names):
        props = channels.get(name, ())
        mode = modes[name]
        arr = write.joint_channel_arrays(motion, j, mode, props)
        if arr:
            values[name] = arr
    compat.new_action_for(ob, "keyframe_insert_loop")
    t = time.perf_counter()
    calls = keys = 0
    for i, f in enumerate(frames.tolist()):
        for name, arrays in values.items():
            pb = ob.pose.bones[name]
            for prop, vals in arrays.items():
                setattr(pb, prop, vals[i])
                pb.keyframe_insert(prop, frame=f, group=name)
                calls += 1
                keys += vals.shape[1]
    dt = time.perf_counter() - t
    restore()
    return {"wall_s": dt, "calls": calls, "keys": keys}


FK_REPEAT = 5       # FK takes well under a second: more runs steady its best on a shared machine


def bench_fk(motion, repeat):
    """FK of the whole take into a reused output array (judged) and into a new one each call.

    The difference is the cost of first touching a new output array, which depends on
    where its memory comes from (on a VM, pages fresh from the host are slow to fault in):
    ``first_touch`` allocates and fills arrays of the output's size, keeping each one, so
    every run gets memory the process has not used yet.
    """
    sk = motion.skeleton
    jf = motion.n_frames * sk.n_joints
    shape = (motion.n_frames, sk.n_joints, 4, 4)

    def fk_into(out=None):
        return fk.local2global(sk, motion.rotations, motion.locations, motion.scales, out=out)

    held = []

    def touch_new():
        held.append(np.empty(shape))
        held[-1].fill(0.0)

    touch_s, touch_runs, _ = best_of(touch_new, repeat)
    held.clear()
    new_s, new_runs, _ = best_of(fk_into, repeat, cleanup=lambda a: None)
    buf = np.empty(shape)
    reused_s, reused_runs, _ = best_of(lambda: fk_into(buf), max(repeat, FK_REPEAT))
    return {"fk_core": {"wall_s": reused_s, "runs_s": reused_runs, "joint_frames": jf,
                        "joint_frames_per_s": jf / reused_s},
            "fk_new_output": {"wall_s": new_s, "runs_s": new_runs, "joint_frames_per_s": jf / new_s},
            "first_touch": {"runs_s": touch_runs, "mb": np.prod(shape) * 8 / 1e6}}


def fk_python_loop(motion):
    """FK with mathutils, frame by frame and joint by joint (what a per-frame script does)."""
    from mathutils import Matrix, Quaternion, Vector
    sk = motion.skeleton
    rest = [Matrix(m.tolist()) for m in sk.rest_local2parent]
    parents = sk.parents.tolist()
    rot, loc, scale = motion.rotations, motion.locations, motion.scales
    connected = sk.connected.tolist()
    n, j = rot.shape[:2]
    t = time.perf_counter()
    for f in range(n):
        g = [None] * j
        rf, lf, sf = rot[f].tolist(), loc[f].tolist(), scale[f].tolist()
        for k in range(j):
            basis = Matrix.LocRotScale(Vector((0, 0, 0)) if connected[k] else Vector(lf[k]),
                                       Quaternion(rf[k]).normalized(), Vector(sf[k]))
            local = rest[k] @ basis
            g[k] = local if parents[k] < 0 else g[parents[k]] @ local
    return time.perf_counter() - t


# --------------------------------------------------------------------------- one take

def bench_size(label, seconds, args):
    print(f"\n== {label}: building the workload ...", flush=True)
    t = time.perf_counter()
    w = workload.build(seconds, args.mocap)
    setup_s = time.perf_counter() - t
    run_baselines = seconds <= args.skip_baselines_over
    info = {"seconds": seconds, "frames": w.n_frames, "fps": workload.FPS, "source": w.source, "setup_s": setup_s,
            "walk": {"curves": w.n_curves(w.walk), "keys": w.n_keys(w.walk), "rotation": "Euler ZYX"},
            "walk_quat": {"curves": w.n_curves(w.walk_quat), "keys": w.n_keys(w.walk_quat), "rotation": "quaternion"},
            "wave": {"curves": w.n_curves(w.wave), "keys": w.n_keys(w.wave), "rotation": "Euler ZYX"},
            "baselines_run": run_baselines, "rss_after_setup_gb": round(rss_kb() / 1024 ** 2, 2)}
    ops, base = {}, {}
    r = args.repeat
    keys = {"walk": info["walk"]["keys"], "walk_quat": info["walk_quat"]["keys"], "wave": info["wave"]["keys"]}

    plan = [
        ("resample", w.walk, op_resample(w.walk), keys["walk"]),
        ("freeze_local", w.walk, op_freeze(w.walk, "LOCAL"), keys["walk"]),
        ("freeze_world", w.walk, op_freeze(w.walk, "WORLD"), keys["walk"]),
        ("splice", w.walk, op_splice(w.walk, w.wave), keys["walk"] + keys["wave"]),
        ("resample_quat", w.walk_quat, op_resample(w.walk_quat), keys["walk_quat"]),
        ("freeze_local_quat", w.walk_quat, op_freeze(w.walk_quat, "LOCAL"), keys["walk_quat"]),
        ("freeze_world_quat", w.walk_quat, op_freeze(w.walk_quat, "WORLD"), keys["walk_quat"]),
        ("splice_quat", w.walk_quat, op_splice(w.walk_quat, w.wave), keys["walk_quat"] + keys["wave"]),
    ]
    for name, ob, op, n_keys in plan:
        print(f"   {name} ...", flush=True)
        row = run_op(name, ob, op, r, memory=not args.no_memory)
        row["key_data_mb"] = n_keys * KEY_BYTES / 1e6
        ops[name] = row

    # I/O floors (always measured: they are cheap).
    print("   I/O floors ...", flush=True)
    sk = skeleton_from_armature(w.walk)
    from addon.core.edits import freeze as core_freeze, splice as core_splice  # noqa: F401
    root = core_splice.default_splice_root(sk)
    subtree = {sk.names[j] for j in sk.subtree(root)}
    frozen_world = set(FREEZE_BONES) | {sk.names[a] for b in FREEZE_BONES for a in sk.ancestors(sk.index(b))}
    n_out = core_resample.plan((w.n_frames - 1) / workload.FPS, workload.FPS, 30.0).n
    rot_props = {"rotation_euler", "rotation_quaternion"}
    for suffix, ob in (("", w.walk), ("_quat", w.walk_quat)):
        all_curves = curves_of(ob)
        # The imported take plays at 120.00048 fps (the BVH frame time), so 30 fps samples fall
        # between keys: the resample must read each curve's interpolation, and so does its floor.
        base["io_floor_resample" + suffix] = io_floor(ob, all_curves, all_curves, n_out, True, r)
        frozen_rot = curves_of(ob, set(FREEZE_BONES), rot_props)
        base["io_floor_freeze_local" + suffix] = io_floor(ob, curves_of(ob, set(FREEZE_BONES)), frozen_rot,
                                                          w.n_frames, False, r)
        base["io_floor_freeze_world" + suffix] = io_floor(ob, curves_of(ob, frozen_world), frozen_rot,
                                                          w.n_frames, False, r)
        lower_sub = curves_of(ob, subtree)
        upper_sub = curves_of(w.wave, subtree)
        fl = io_floor(ob, lower_sub + upper_sub, curves_of(ob, subtree, rot_props), w.n_frames, False, r)
        base["io_floor_splice" + suffix] = fl
    t = time.perf_counter()
    copy = w.walk.animation_data.action.copy()
    base["action_copy"] = {"wall_s": time.perf_counter() - t, "keys": keys["walk"]}
    bpy.data.actions.remove(copy)

    # FK over the whole take.
    print("   FK ...", flush=True)
    action_read = read.read_action(w.walk)
    m = action_read.motion
    jf = m.n_frames * m.skeleton.n_joints
    base.update(bench_fk(m, r))
    if run_baselines:
        print("   FK per-frame Python loop ...", flush=True)
        loop_s = fk_python_loop(m)
        base["fk_python_loop"] = {"wall_s": loop_s, "joint_frames": jf, "joint_frames_per_s": jf / loop_s}
    del action_read, m

    if run_baselines:
        print("   nla.bake(step=4) ...", flush=True)
        base["bake_resample"] = baseline_bake_resample(w)
        print("   nla.bake(step=1), freeze constraints ...", flush=True)
        base["bake_freeze"] = baseline_bake_freeze(w)
        print("   nla.bake(step=1), NLA splice ...", flush=True)
        base["bake_splice"] = baseline_bake_splice(w)
    if run_baselines and seconds <= 10:
        print("   keyframe_insert loops ...", flush=True)
        src = read.open_action(w.walk)
        grid = src.grid()
        clip_fps = src.grid_fps(grid)
        t_out = core_resample.plan((len(grid) - 1) / clip_fps, clip_fps, 30.0).source_times
        played = float(grid[0]) + t_out * (clip_fps * float(read.grid_step(grid)))
        out, animated = src.sample(played, 30.0)
        channels = {b: p for b, p in animated.items() if p}
        base["keyframe_insert_resample"] = baseline_keyframe_insert(
            w.walk, out, 1.0 + np.arange(out.n_frames), channels, src.modes)
        full = src.read(grid)
        held = core_freeze.FreezeOptions(bones=tuple(FREEZE_BONES), frame=0.0).validate()
        frozen = core_freeze.freeze(full.motion, held)
        base["keyframe_insert_freeze"] = baseline_keyframe_insert(
            w.walk, frozen, grid, {b: {"rotation"} for b in FREEZE_BONES}, src.modes)
        upper = read.open_action(w.wave).read()
        spliced = core_splice.splice(full.motion, upper.motion, root=root)
        base["keyframe_insert_splice"] = baseline_keyframe_insert(
            w.walk, spliced, grid, {b: {"rotation"} for b in subtree}, src.modes)
    return {"info": info, "ops": ops, "baselines": base}, w


# --------------------------------------------------------------------------- judging

def judge(results, labels):
    """Targets on the longest take measured (and the growth from the next shorter one)."""
    out = {}
    if not labels:
        return out
    last = results[labels[-1]]
    ops, base = last["ops"], last["baselines"]

    def add(key, value, target, better, note):
        met = None if value is None else (value >= target if better == "higher" else value <= target)
        out[key] = {"value": value, "target": target, "better": better, "met": met, "note": note,
                    "take": labels[-1]}

    def ratio(a, b):
        return None if a is None or b is None or b == 0 else a / b

    bake = {k: base.get(k, {}).get("wall_s") for k in ("bake_resample", "bake_freeze", "bake_splice")}
    add("resample_vs_bake", ratio(bake["bake_resample"], ops["resample"]["wall_s"]), TARGETS["resample_vs_bake"],
        "higher", "nla.bake(step=4) s / resample s")
    add("resample_vs_floor", ratio(ops["resample"]["wall_s"], base["io_floor_resample"]["wall_s"]),
        TARGETS["resample_vs_floor"], "lower", "resample s / its I/O floor s")
    add("resample_quat_vs_floor", ratio(ops["resample_quat"]["wall_s"], base["io_floor_resample_quat"]["wall_s"]),
        TARGETS["resample_vs_floor"], "lower", "quaternion take: resample s / its I/O floor s")
    for space in ("local", "world"):
        add(f"freeze_{space}_vs_bake", ratio(bake["bake_freeze"], ops[f"freeze_{space}"]["wall_s"]),
            TARGETS["freeze_vs_bake"], "higher", "nla.bake(step=1) s / freeze s")
    add("splice_vs_bake", ratio(bake["bake_splice"], ops["splice"]["wall_s"]), TARGETS["splice_vs_bake"],
        "higher", "baked NLA splice s / splice s")
    add("fk_rate", base["fk_core"]["joint_frames_per_s"], TARGETS["fk_rate"], "higher",
        "joint-frames per second, into a reused output array"
        + (f" (into a new one: {base['fk_new_output']['joint_frames_per_s']:.3g})" if "fk_new_output" in base else ""))
    for k, row in ops.items():
        if row.get("py_peak_mb") is not None:
            phases = ", ".join(f"{p} {v:.0f}" for p, v in row.get("py_peak_by_phase_mb", {}).items())
            add(f"memory_{k}", row["py_peak_mb"] / row["key_data_mb"], TARGETS["memory_vs_keys"], "lower",
                f"Python-side peak / key data read ({row['py_peak_mb']:.0f} / {row['key_data_mb']:.0f} MB; "
                f"peak MB by phase: {phases})")
    if len(labels) > 1:
        prev = results[labels[-2]]
        scale = last["info"]["frames"] / prev["info"]["frames"]
        for k, row in ops.items():
            before = prev["ops"][k]
            growth = (row["wall_s"] / before["wall_s"]) / scale
            parts = ", ".join(f"{p} {row[p + '_s'] / before[p + '_s'] / scale:.2f}" for p in ("read", "core", "write")
                              if before.get(p + "_s", 0) > 0.005)
            add(f"linear_{k}", growth, TARGETS["linear"], "lower",
                f"s per frame at {labels[-1]} / at {labels[-2]} ({before['wall_s']:.3f} s -> {row['wall_s']:.3f} s "
                f"for {scale:g}x the frames; by phase: {parts})")
    return out


# --------------------------------------------------------------------------- output

OP_NAMES = {
    "resample": ("resample 120->30 fps", "bake_resample", "io_floor_resample"),
    "freeze_local": ("freeze 2 joints LOCAL", "bake_freeze", "io_floor_freeze_local"),
    "freeze_world": ("freeze 2 joints WORLD", "bake_freeze", "io_floor_freeze_world"),
    "splice": ("splice upper body", "bake_splice", "io_floor_splice"),
    "resample_quat": ("  quaternion take: resample", None, "io_floor_resample_quat"),
    "freeze_local_quat": ("  quaternion: freeze LOCAL", None, "io_floor_freeze_local_quat"),
    "freeze_world_quat": ("  quaternion: freeze WORLD", None, "io_floor_freeze_world_quat"),
    "splice_quat": ("  quaternion: splice", None, "io_floor_splice_quat"),
}


def _span(runs):
    return f"{min(runs):.3f}" if len(runs) == 1 else f"{min(runs):.3f}-{max(runs):.3f}"


def fmt(v, spec=".2f", none="-"):
    return none if v is None else format(v, spec)


def table(label, res):
    info, ops, base = res["info"], res["ops"], res["baselines"]
    lines = [f"\n{label}: {info['frames']:,} frames at {info['fps']} fps ({info['source']} mocap); "
             f"walk {info['walk']['curves']} curves / {info['walk']['keys']:,} keys (Euler), "
             f"{info['walk_quat']['curves']} / {info['walk_quat']['keys']:,} (quaternion); "
             f"wave {info['wave']['curves']} / {info['wave']['keys']:,}; setup {info['setup_s']:.1f} s"]
    head = (f"{'operation':28s} {'total s':>8s} {'read':>6s} {'core':>6s} {'write':>6s} {'py MB':>7s} {'rss MB':>7s}"
            f" {'keys MB':>7s} {'x keys':>6s} | {'Blender bake s':>14s} {'faster':>7s} | {'I/O floor s':>11s}"
            f" {'x floor':>7s}")
    lines += [head, "-" * len(head)]
    for k, row in ops.items():
        title, bake_key, floor_key = OP_NAMES[k]
        bake = base.get(bake_key, {}).get("wall_s") if bake_key else None
        floor = base.get(floor_key, {}).get("wall_s")
        lines.append(
            f"{title:28s} {row['wall_s']:8.3f} {row['read_s']:6.3f} {row['core_s']:6.3f} {row['write_s']:6.3f} "
            f"{fmt(row.get('py_peak_mb'), '7.1f'):>7s} {fmt(row.get('rss_peak_mb'), '7.1f'):>7s} "
            f"{row['key_data_mb']:7.1f} {fmt(row['py_peak_mb'] / row['key_data_mb'] if row.get('py_peak_mb') else None, '6.2f'):>6s} | {fmt(bake, '14.2f'):>14s} "
            f"{(fmt(bake / row['wall_s'], '6.1f') + 'x') if bake else '-':>7s} | "
            f"{fmt(floor, '11.3f'):>11s} {fmt(row['wall_s'] / floor if floor else None, '7.2f'):>7s}")
    fkc = base["fk_core"]
    line = (f"FK whole take: {fkc['wall_s']:.3f} s = {fkc['joint_frames_per_s'] / 1e6:.2f} M joint-frames/s "
            "(one core, into a reused output array)")
    if "fk_new_output" in base:
        new, touch = base["fk_new_output"], base["first_touch"]
        line += (f"; allocating its output each call {new['wall_s']:.3f} s (runs {_span(new['runs_s'])} s); "
                 f"first touch of a new {touch['mb']:.0f} MB array on this machine: {_span(touch['runs_s'])} s")
    if "fk_python_loop" in base:
        loop = base["fk_python_loop"]
        ours = base.get("fk_new_output", fkc)["wall_s"]
        line += (f"; per-frame Python (mathutils) loop {loop['wall_s']:.2f} s = "
                 f"{loop['joint_frames_per_s'] / 1e3:.0f} k/s: {loop['wall_s'] / ours:.0f}x slower than FK "
                 "into a new array")
    lines.append(line)
    lines.append(f"action.copy() of the walk ({base['action_copy']['keys']:,} keys): {base['action_copy']['wall_s']:.3f} s")
    for k in ("keyframe_insert_resample", "keyframe_insert_freeze", "keyframe_insert_splice"):
        if k in base:
            b = base[k]
            op = k.split("_")[-1]
            ours = ops["freeze_local" if op == "freeze" else op]["wall_s"]
            lines.append(f"keyframe_insert loop writing the {op} output: {b['wall_s']:.2f} s for {b['keys']:,} keys "
                         f"({b['calls']:,} calls; {b['keys'] / b['wall_s'] / 1e3:.0f} k keys/s) vs {ours:.3f} s for "
                         f"the whole {op}: {b['wall_s'] / ours:.0f}x")
    if not info["baselines_run"]:
        lines.append("(Blender baselines skipped for this take: --skip-baselines-over)")
    return "\n".join(lines)


def targets_text(targets):
    lines = ["\nTargets (issue), judged on the longest take:"]
    for k, t in targets.items():
        state = {True: "MET", False: "MISSED", None: "not measured"}[t["met"]]
        cmp = ">=" if t["better"] == "higher" else "<="
        val = fmt(t["value"], ".3g")
        lines.append(f"  {k:24s} {val:>9s} (target {cmp} {t['target']:g}) {state:12s} {t['note']}")
    return "\n".join(lines)


def machine_info():
    cpu = "unknown"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem_kb = None
    try:
        for line in open("/proc/meminfo"):
            if line.startswith("MemTotal:"):
                mem_kb = int(line.split()[1])
    except OSError:
        pass
    try:
        commit = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, timeout=10).stdout.strip()
        dirty = bool(subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "--", "addon", "bench"],
                                    capture_output=True, text=True, timeout=10).stdout.strip())
    except (OSError, subprocess.SubprocessError):
        commit, dirty = "", False
    return {"cpu": cpu, "cores": os.cpu_count(), "ram_gb": round(mem_kb / 1024 ** 2, 1) if mem_kb else None,
            "bpy": bpy.app.version_string, "numpy": np.__version__, "python": platform.python_version(),
            "os": platform.platform(), "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
            "commit": commit + ("+local changes" if dirty else ""),
            "openblas_threads": os.environ.get("OPENBLAS_NUM_THREADS")}


def parse_duration(text):
    text = str(text).strip().lower()
    if text in ("inf", "none", "never"):
        return float("inf")
    if text.endswith("m"):
        return float(text[:-1]) * 60
    if text.endswith("s"):
        return float(text[:-1])
    return float(text)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="10s,1m,10m", help="take lengths, e.g. 10s,1m,10m (default)")
    p.add_argument("--skip-baselines-over", default="inf", metavar="N",
                   help="skip the slow baselines (nla.bake, keyframe_insert, Python FK loop) for takes longer "
                        "than N seconds (also 1m, 10m); the I/O floors are always measured")
    p.add_argument("--repeat", type=int, default=3, help="runs per operation; the best is reported (default 3)")
    p.add_argument("--no-memory", action="store_true", help="skip the extra run that measures peak memory")
    p.add_argument("--no-profile", action="store_true", help="do not profile operations that miss a target")
    p.add_argument("--json", default=str(HERE / "results" / "latest.json"), help="where to write the results")
    p.add_argument("--mocap", default=None, help="folder with cmu_12_01_walk.bvh and cmu-13_26.bvh")
    p.add_argument("--results-md", default=None, metavar="PATH",
                   help="also write the tables and the machine as Markdown (bench/RESULTS.md)")
    args = p.parse_args(argv)
    args.skip_baselines_over = parse_duration(args.skip_baselines_over)
    sizes = [(s.strip(), parse_duration(s)) for s in args.sizes.split(",") if s.strip()]
    machine = machine_info()
    print(f"Motion Toolkit benchmark on {machine['cpu']} ({machine['cores']} cores, {machine['ram_gb']} GB), "
          f"bpy {machine['bpy']}, numpy {machine['numpy']}, OPENBLAS_NUM_THREADS={machine['openblas_threads']}")
    results, labels, text = {}, [], []
    w = None
    for label, seconds in sizes:
        res, w = bench_size(label, seconds, args)
        results[label] = res
        labels.append(label)
        t = table(label, res)
        print(t, flush=True)
        text.append(t)
    targets = judge(results, labels)
    profiles = {}
    if not args.no_profile and w is not None and labels:
        missed = {k for k, t in targets.items() if t["met"] is False}
        wanted = set()
        names = ("resample_quat", "freeze_local_quat", "freeze_world_quat", "splice_quat",
                 "resample", "freeze_local", "freeze_world", "splice")
        for k in missed:
            for op in names:
                if op in k:
                    wanted.add(op)
                    break
        ops = {"resample": op_resample(w.walk), "freeze_local": op_freeze(w.walk, "LOCAL"),
               "freeze_world": op_freeze(w.walk, "WORLD"), "splice": op_splice(w.walk, w.wave),
               "resample_quat": op_resample(w.walk_quat), "freeze_local_quat": op_freeze(w.walk_quat, "LOCAL"),
               "freeze_world_quat": op_freeze(w.walk_quat, "WORLD"),
               "splice_quat": op_splice(w.walk_quat, w.wave)}
        for op in sorted(wanted):
            if op in ops:
                ob = w.walk_quat if op.endswith("_quat") else w.walk
                restore = Restore(ob)
                profiles[op] = profile_top(lambda op=op: ops[op]({}))
                restore()
    t = targets_text(targets)
    print(t)
    text.append(t)
    for op, prof in profiles.items():
        block = f"\nProfile of {op} at {labels[-1]} (a target is missed; cProfile, top functions by own time):\n{prof}"
        print(block)
        text.append(block)
    out = {"machine": machine, "args": {"sizes": args.sizes, "skip_baselines_over": args.skip_baselines_over
                                        if np.isfinite(args.skip_baselines_over) else None,
                                        "repeat": args.repeat},
           "definitions": {
               "key_data_mb": "keys x 8 bytes (float32 frame and value, as foreach_get('co') moves them)",
               "py_peak_mb": "tracemalloc peak during the operation: Python and numpy allocations",
               "rss_peak_mb": "peak RSS above the RSS at the start (VmHWM reset via /proc/self/clear_refs): "
                              "includes Blender's C allocations such as the new action's keys",
               "maxrss_delta_mb": "change of getrusage(RUSAGE_SELF).ru_maxrss over the operation, measured "
                                  "after resetting the peak (clear_refs resets it too): about rss_peak_mb",
               "py_peak_by_phase_mb": "tracemalloc peak within each phase (read, core, write)",
               "read_s/core_s/write_s": "EditContext timings: read = foreach_get of the keys, checks and "
                                        "sampling to quaternions; core = the numpy edit (for the default "
                                        "resample: evaluating the curves at the output times); write = channel "
                                        "values, action copy, F-curves and foreach_set",
               "io_floor": "foreach_get('co') (and 'interpolation' where the operation evaluates between keys) "
                           "of the curves the operation reads + new F-curves with keyframe_points.add and "
                           "foreach_set('co'/'interpolation') of the keys it writes, into a new action",
               "wall_s": "best of --repeat runs (time.perf_counter), the file already open",
               "fk_core": f"fk.local2global of the whole walk into a reused output array (best of at least "
                          f"{FK_REPEAT}); fk_new_output: the same allocating its output each call; first_touch: "
                          "np.empty + fill of arrays of the output's size, each kept (memory not used before)"},
           "sizes": results, "targets": targets, "profiles": profiles, "text": "\n".join(text)}
    path = Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1, default=float))
    print(f"\nJSON: {path}")
    if args.results_md:
        Path(args.results_md).write_text(results_markdown(machine, args, "\n".join(text)))
        print(f"Markdown: {args.results_md}")
    return 0


def results_markdown(machine, args, text):
    sizes = args.sizes
    skip = args.skip_baselines_over
    return "\n".join([
        "# Benchmark results",
        "",
        "Written by `bench/run.sh --results-md bench/RESULTS.md` (see bench/README.md for what is measured).",
        "",
        f"- Machine: {machine['cpu']}, {machine['cores']} cores, {machine['ram_gb']} GB RAM; {machine['os']}",
        f"- bpy {machine['bpy']}, numpy {machine['numpy']}, Python {machine['python']}, "
        f"OPENBLAS_NUM_THREADS={machine['openblas_threads']}",
        f"- Date: {machine['date']}; code: {machine['commit'] or 'unknown'}",
        f"- Run: `--sizes {sizes}`" + (f" `--skip-baselines-over {skip:g}`" if np.isfinite(skip) else "")
        + f" `--repeat {args.repeat}` (times are the best of {args.repeat} runs)",
        "",
        "```",
        text.strip("\n"),
        "```",
        "",
    ])


if __name__ == "__main__":
    sys.exit(main())
