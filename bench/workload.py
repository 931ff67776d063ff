"""The benchmark's workload: CMU mocap imported with Blender's importer, tiled to length.

``build(seconds)`` returns a ``Workload`` with three armatures in the current file:

* ``walk``      cmu_12_01_walk, Blender's default (native Euler, ZYX) channels: 31 bones x 3
                rotation curves + 3 root location curves = 96 F-curves;
* ``walk_quat`` the same take imported with ``rotate_mode='QUATERNION'``: 31 x 4 + 3 = 127 F-curves;
* ``wave``      cmu-13_26 (a standing wave, another subject) on its own armature, Euler channels.

Every action is tiled to ``seconds`` at 120 fps: one LINEAR key on every frame 1..N of every
F-curve, written with ``foreach_set``. Tiling repeats a looped segment of the take (the pair
of frames whose poses are closest closes the loop; Euler angles keep continuity across the
seam by whole turns, quaternions by sign, and the root keeps walking forward by the
segment's horizontal displacement each cycle). The motion is not meant to be exact: the
point is a realistic, dense, continuous take of the size of a long mocap session.

When ``../shared/mocap`` is absent the two clips are synthesized: a BVH file with the same
31-joint CMU hierarchy (made-up bone offsets, same channel layout) and smooth periodic motion,
written to a temporary file and imported with the same importer, so the shape is identical.
"""
from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import bpy
import numpy as np

from addon.blender import compat
from addon.blender.files import import_bvh

FPS = 120
CMU_METRES = 0.056444
REPO = Path(__file__).resolve().parents[1]
DEFAULT_MOCAP = Path(os.environ.get("MOTION_TOOLKIT_MOCAP", REPO.parent / "shared" / "mocap"))
LINEAR = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["LINEAR"].value


@dataclass
class Workload:
    seconds: float
    n_frames: int
    walk: object
    walk_quat: object
    wave: object
    source: str                 # "cmu" or "synthesized"

    def container(self, ob):
        return compat.channels_for(ob, ob.animation_data.action)

    def n_keys(self, ob):
        return sum(len(fc.keyframe_points) for fc in self.container(ob).fcurves)

    def n_curves(self, ob):
        return len(self.container(ob).fcurves)


def mocap_files(mocap_dir=None):
    d = Path(mocap_dir) if mocap_dir else DEFAULT_MOCAP
    walk, wave = d / "cmu_12_01_walk.bvh", d / "cmu-13_26.bvh"
    if walk.is_file() and wave.is_file():
        return walk, wave, "cmu"
    tmp = Path(tempfile.mkdtemp(prefix="motion-bench-bvh-"))
    walk, wave = tmp / "synth_walk.bvh", tmp / "synth_wave.bvh"
    walk.write_text(synth_bvh(524, kind="walk"))
    wave.write_text(synth_bvh(3029, kind="wave"))
    return walk, wave, "synthesized"


def build(seconds, mocap_dir=None):
    """A fresh file holding the three tiled takes of ``seconds`` at 120 fps."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    walk_path, wave_path, source = mocap_files(mocap_dir)
    n = int(round(seconds * FPS))
    walk = import_bvh(walk_path, scale=CMU_METRES)
    walk.name = "Walk"
    walk_quat = import_bvh(walk_path, scale=CMU_METRES, rotate_mode="QUATERNION")
    walk_quat.name = "WalkQuat"
    wave = import_bvh(wave_path, scale=CMU_METRES)
    wave.name = "Wave"
    for ob, act_name in ((walk, "walk"), (walk_quat, "walk_quat"), (wave, "wave")):
        act = ob.animation_data.action
        act.name = act_name
        tile_action(ob, n)
        ob.location.x += {"walk": 0.0, "walk_quat": 2.0, "wave": -2.0}[act_name]
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, n
    scene.frame_set(1)
    bpy.context.view_layer.update()
    return Workload(seconds, n, walk, walk_quat, wave, source)


# --------------------------------------------------------------------------- tiling

def _read(fc):
    kp = fc.keyframe_points
    buf = np.empty(2 * len(kp), np.float32)
    kp.foreach_get("co", buf)
    return buf.reshape(-1, 2).astype(np.float64)


def _loop_segment(rot, skip_first):
    """(a, b): frames whose poses are closest, b - a long enough to be a real cycle.

    ``rot`` (frames, curves) Euler angles or quaternion components.
    """
    n = len(rot)
    lo = 1 if skip_first else 0
    min_len = max(2, min(n // 3, 120))
    best, pair = np.inf, (lo, n - 1)
    for a in range(lo, max(lo + 1, n - min_len), max(1, (n - lo) // 200)):
        d = rot[a + min_len:] - rot[a]
        d = np.abs((d + np.pi) % (2 * np.pi) - np.pi).sum(axis=1)
        k = int(np.argmin(d))
        if d[k] < best:
            best, pair = d[k], (a, a + min_len + k)
    return pair


def tile_action(ob, n):
    """Rewrite every F-curve of ob's action as N dense LINEAR keys on frames 1..N."""
    bag = compat.channels_for(ob, ob.animation_data.action)
    fcs = list(bag.fcurves)
    keys = {(fc.data_path, fc.array_index): _read(fc) for fc in fcs}
    values = {(path.rsplit(".", 1)[1], path, i): k[:, 1] for (path, i), k in keys.items()}
    rot = np.stack([v for (prop, _p, _i), v in values.items() if prop.startswith("rotation")], axis=1)
    a, b = _loop_segment(rot, skip_first=True)   # CMU frame 1 is a T-pose
    period = b - a
    cycles = np.arange(n) // period
    phase = a + np.arange(n) % period
    # Root displacement per cycle, horizontal only (armature Z is up after the importer's conversion).
    root = ob.pose.bones[0]
    rest3 = np.array(root.bone.matrix_local)[:3, :3]
    loc = {i: values[("location", p, i)] for (prop, p, i) in values if prop == "location" and p.startswith(
        f'pose.bones["{root.name}"]')}
    step_local = np.zeros(3)
    if len(loc) == 3:
        d_arm = rest3 @ np.array([loc[i][b] - loc[i][a] for i in range(3)])
        d_arm[2] = 0.0
        step_local = rest3.T @ d_arm
    frames = np.arange(1, n + 1, dtype=np.float64)
    for fc in fcs:
        prop = fc.data_path.rsplit(".", 1)[1]
        v = values[(prop, fc.data_path, fc.array_index)]
        if prop == "rotation_euler":
            turn = 2 * np.pi * np.round((v[b] - v[a]) / (2 * np.pi))
            out = v[phase] + cycles * turn
        elif prop == "rotation_quaternion":
            out = v[phase]          # signs fixed below, per bone
        elif prop == "location" and fc.data_path.startswith(f'pose.bones["{root.name}"]'):
            out = v[phase] + cycles * step_local[fc.array_index]
        else:
            out = v[phase]
        values[(prop, fc.data_path, fc.array_index)] = out
    # Quaternions: keep each bone's keys in one hemisphere across seams.
    for path in {p for (prop, p, _i) in values if prop == "rotation_quaternion"}:
        q = np.stack([keys[(path, i)][:, 1] for i in range(4)], axis=1)
        flip = -1.0 if np.dot(q[a], q[b]) < 0 else 1.0
        sign = flip ** cycles
        for i in range(4):
            values[("rotation_quaternion", path, i)] = values[("rotation_quaternion", path, i)] * sign
    for fc in fcs:
        out = values[(fc.data_path.rsplit(".", 1)[1], fc.data_path, fc.array_index)]
        kp = fc.keyframe_points
        if len(kp) < n:
            kp.add(n - len(kp))
        elif len(kp) > n:
            for _ in range(len(kp) - n):
                kp.remove(kp[-1], fast=True)
        co = np.empty(2 * n, np.float32)
        co[0::2] = frames
        co[1::2] = out
        kp.foreach_set("co", co)
        kp.foreach_set("interpolation", np.full(n, LINEAR, np.int32))
        fc.update()
    return n


# --------------------------------------------------------------------------- synthesized clips

# The CMU "MotionBuilder-friendly" 31-joint hierarchy with made-up offsets (BVH units, Y up).
_SYNTH_TREE = [
    ("Hips", None, (0, 0, 0)),
    ("LHipJoint", "Hips", (0, 0, 0)), ("LeftUpLeg", "LHipJoint", (1.8, -1.6, 1.0)),
    ("LeftLeg", "LeftUpLeg", (2.0, -5.6, 0)), ("LeftFoot", "LeftLeg", (2.6, -7.4, 0)),
    ("LeftToeBase", "LeftFoot", (0.1, -0.25, 2.0)),
    ("RHipJoint", "Hips", (0, 0, 0)), ("RightUpLeg", "RHipJoint", (-1.8, -1.6, 1.0)),
    ("RightLeg", "RightUpLeg", (-2.0, -5.6, 0)), ("RightFoot", "RightLeg", (-2.6, -7.4, 0)),
    ("RightToeBase", "RightFoot", (-0.1, -0.25, 2.0)),
    ("LowerBack", "Hips", (0, 0, 0)), ("Spine", "LowerBack", (-0.1, 1.8, -0.3)),
    ("Spine1", "Spine", (0, 1.9, 0.15)), ("Neck", "Spine1", (0, 0, 0)),
    ("Neck1", "Neck", (0, 1.8, 0.1)), ("Head", "Neck1", (0.05, 1.8, -0.3)),
    ("LeftShoulder", "Spine1", (0, 0, 0)), ("LeftArm", "LeftShoulder", (3.6, 0.8, -0.4)),
    ("LeftForeArm", "LeftArm", (4.9, 0, 0)), ("LeftHand", "LeftForeArm", (2.7, 0, 0)),
    ("LeftFingerBase", "LeftHand", (0, 0, 0)), ("LeftHandIndex1", "LeftFingerBase", (0.7, 0, 0)),
    ("LThumb", "LeftHand", (0, 0, 0)),
    ("RightShoulder", "Spine1", (0, 0, 0)), ("RightArm", "RightShoulder", (-3.8, 0.5, -0.45)),
    ("RightForeArm", "RightArm", (-4.6, 0, 0)), ("RightHand", "RightForeArm", (-2.9, 0, 0)),
    ("RightFingerBase", "RightHand", (0, 0, 0)), ("RightHandIndex1", "RightFingerBase", (-0.75, 0, 0)),
    ("RThumb", "RightHand", (0, 0, 0)),
]
_END_SITES = {"LeftToeBase": (0, 0, 1.0), "RightToeBase": (0, 0, 1.0), "Head": (0, 1.85, -0.1),
              "LeftHandIndex1": (0.6, 0, 0), "LThumb": (0.6, 0, 0.6), "RightHandIndex1": (-0.6, 0, 0),
              "RThumb": (-0.6, 0, 0.6)}


def synth_bvh(n_frames, kind="walk", seed=0):
    """BVH text: the CMU hierarchy and smooth periodic motion (degrees), 120 fps."""
    rng = np.random.default_rng(seed if kind == "walk" else seed + 1)
    kids = {}
    for name, parent, _off in _SYNTH_TREE:
        kids.setdefault(parent, []).append(name)
    offsets = {name: off for name, _p, off in _SYNTH_TREE}
    lines = ["HIERARCHY"]

    def emit(name, depth):
        pad = "\t" * depth
        lines.append(f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {name}")
        lines.append(pad + "{")
        lines.append(pad + "\tOFFSET " + " ".join(f"{v:.5f}" for v in offsets[name]))
        chans = ("6 Xposition Yposition Zposition " if depth == 0 else "3 ") + "Zrotation Yrotation Xrotation"
        lines.append(pad + "\tCHANNELS " + chans)
        for k in kids.get(name, []):
            emit(k, depth + 1)
        if name in _END_SITES:
            lines.extend([pad + "\tEnd Site", pad + "\t{",
                          pad + "\t\tOFFSET " + " ".join(f"{v:.5f}" for v in _END_SITES[name]), pad + "\t}"])
        lines.append(pad + "}")

    emit("Hips", 0)
    t = np.arange(n_frames) / FPS
    period = 1.1 if kind == "walk" else 2.3
    cols = []
    speed = 8.0 if kind == "walk" else 0.0
    cols += [np.zeros_like(t), 16.2 + 0.3 * np.sin(4 * math.pi * t / period), speed * t]
    for name, _p, _off in _SYNTH_TREE:
        amp = rng.uniform(2, 25, size=3) * (0.3 if name.startswith(("L", "R")) and kind == "wave"
                                           and "Arm" not in name else 1.0)
        phase = rng.uniform(0, 2 * math.pi, size=3)
        for i in range(3):
            cols.append(amp[i] * np.sin(2 * math.pi * t / period + phase[i]))
    data = np.stack(cols, axis=1)
    lines += ["MOTION", f"Frames: {n_frames}", "Frame Time: .0083333"]
    lines += [" ".join(f"{v:.4f}" for v in row) for row in data]
    return "\n".join(lines) + "\n"
