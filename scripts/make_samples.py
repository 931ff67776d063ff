"""Generate the sample .blend files in ``sample_blends/`` from code only.

Usage (any bpy venv from scripts/setup.sh)::

    PY scripts/make_samples.py [--out sample_blends]

Writes, deterministically (no randomness, nothing read from disk; the same
content on every run and version, though not the same bytes, since Blender
stores memory addresses in .blend files):

* ``humanoid_walk_wave.blend``: armature "Humanoid" (21 CMU-like bones, Z up,
  facing -Y), scene at 120 fps; action "Walk" (assigned; 2 synthesized gait
  cycles of 1.1 s, 265 frames, pose markers contact_L/contact_R) and "Wave"
  (unassigned, fake user; upper body, 3 s, 361 frames). Dense LINEAR keys on
  every frame; some bones in QUATERNION mode, the others Euler XYZ.
* ``keyframed_jump.blend``: the same armature, scene at 24 fps, action "Jump"
  with sparse BEZIER keys (AUTO_CLAMPED handles) at frames 1, 8, 14, 20, 30
  (the hips' height also at 4 and 25, to keep the feet out of the ground),
  every bone in Euler XYZ.

The walk is synthesized from gait curves with planar leg kinematics: each
frame the hips are placed so that the supporting heel or ball of the foot
touches the ground and does not slide (to about a centimetre per second).

Which Blender writes the committed files: **bpy 4.2.23** (the oldest supported
version). Files written by 5.0 cannot be opened by 4.2 (new file header), and
4.5 files open in 4.2 only with a warning, so regenerate the committed samples
with the 4.2.23 venv::

    ~/.cache/motion-toolkit/venvs/bpy-4.2.23/bin/python scripts/make_samples.py

The script itself runs on 4.2.23, 4.5.15 and 5.0.1 (tests write into a temp
dir with whatever bpy runs them). tests/test_samples.py checks that the
committed files still match what this script produces (action names and
frame counts) and that they were saved by 4.2.
"""
from __future__ import annotations

import argparse
import atexit
import contextlib
import math
import os
import shutil
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# A fresh, empty user-resources dir: no user preferences can change the output,
# and nothing is written under $HOME. Set before bpy is imported.
_USER_RESOURCES = tempfile.mkdtemp(prefix="motion-toolkit-samples-")
os.environ["BLENDER_USER_RESOURCES"] = _USER_RESOURCES
atexit.register(shutil.rmtree, _USER_RESOURCES, True)

import bpy  # noqa: E402
import numpy as np  # noqa: E402
from mathutils import Quaternion, Vector  # noqa: E402

from addon.blender import compat  # noqa: E402
from addon.blender.channels import rotation_prop  # noqa: E402
from addon.blender.write import write_fcurve  # noqa: E402

ARMATURE = "Humanoid"
WALK_FPS, JUMP_FPS = 120, 24
CYCLE_S = 1.1               # one gait cycle (two steps)
WALK_FRAMES = 265           # 2 cycles at 120 fps: frames 1..265 (264 intervals = 2.2 s)
WAVE_FRAMES = 361           # 3 s at 120 fps
JUMP_KEYS = (1, 8, 14, 20, 30)
THIGH, SHIN = 0.44, 0.43    # leg segment lengths (m), from the bones below
ANKLE_Z = 0.08              # ankle height standing (toes touch z=0)
BALL_Z = 0.025              # ball of the foot (LeftToeBase head) standing
FOOT = (-0.12, BALL_Z - ANKLE_Z)  # ankle to ball at rest, (y, z)
TRACK = 0.08                # feet this far either side of the walking line

X, Y, Z = (1, 0, 0), (0, 1, 0), (0, 0, 1)


# ----------------------------------------------------------------------------- the armature

def humanoid_bones():
    """(name, parent, head, tail, roll, connected) in armature space, Z up, facing -Y.

    The character's left is +X. Legs and spine are chains of connected bones;
    shoulders, upper arms and upper legs are not connected to their parents; the
    arm bones have non-zero rolls (mirrored left/right).
    """
    bones = [
        ("Hips", None, (0, 0, 1.00), (0, 0, 1.10), 0.0, False),
        ("Spine", "Hips", (0, 0, 1.10), (0, 0, 1.25), 0.0, True),
        ("Spine1", "Spine", (0, 0, 1.25), (0, 0, 1.42), 0.0, True),
        ("Neck", "Spine1", (0, 0, 1.42), (0, -0.01, 1.53), 0.0, True),
        ("Head", "Neck", (0, -0.01, 1.53), (0, -0.01, 1.75), 0.0, True),
    ]
    for side, s in (("Left", 1.0), ("Right", -1.0)):
        bones += [
            (f"{side}UpLeg", "Hips", (s * 0.09, 0, 0.95), (s * 0.09, 0, 0.51), 0.0, False),
            (f"{side}Leg", f"{side}UpLeg", (s * 0.09, 0, 0.51), (s * 0.09, 0, ANKLE_Z), 0.0, True),
            (f"{side}Foot", f"{side}Leg", (s * 0.09, 0, ANKLE_Z), (s * 0.09, -0.12, 0.025), 0.0, True),
            (f"{side}ToeBase", f"{side}Foot", (s * 0.09, -0.12, 0.025), (s * 0.09, -0.19, 0.015), 0.0, True),
            (f"{side}Shoulder", "Spine1", (s * 0.03, 0, 1.39), (s * 0.16, 0, 1.42), s * 0.15, False),
            (f"{side}Arm", f"{side}Shoulder", (s * 0.17, 0, 1.42), (s * 0.45, 0, 1.42), s * 0.35, False),
            (f"{side}ForeArm", f"{side}Arm", (s * 0.45, 0, 1.42), (s * 0.71, 0, 1.42), s * 0.35, True),
            (f"{side}Hand", f"{side}ForeArm", (s * 0.71, 0, 1.42), (s * 0.80, 0, 1.42), s * -0.2, True),
        ]
    return bones


# Rotation mode of every bone in humanoid_walk_wave.blend (a pose-bone property,
# so one per bone for the whole file); keyframed_jump.blend uses XYZ throughout.
WALK_FILE_MODES = {
    "Hips": "QUATERNION", "Spine": "XYZ", "Spine1": "QUATERNION", "Neck": "XYZ", "Head": "QUATERNION",
    "UpLeg": "QUATERNION", "Leg": "XYZ", "Foot": "QUATERNION", "ToeBase": "XYZ",
    "Shoulder": "XYZ", "Arm": "QUATERNION", "ForeArm": "XYZ", "Hand": "QUATERNION",
}


def mode_for(name):
    return WALK_FILE_MODES.get(name) or WALK_FILE_MODES[name.replace("Left", "").replace("Right", "")]


def new_humanoid():
    arm = bpy.data.armatures.new(ARMATURE)
    ob = bpy.data.objects.new(ARMATURE, arm)
    bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.objects.active = ob
    ob.select_set(True)
    with bpy.context.temp_override(active_object=ob, object=ob, selected_objects=[ob],
                                   selected_editable_objects=[ob]):
        bpy.ops.object.mode_set(mode="EDIT")
        for name, parent, head, tail, roll, connected in humanoid_bones():
            eb = arm.edit_bones.new(name)
            eb.head, eb.tail, eb.roll = head, tail, roll
            if parent:
                eb.parent = arm.edit_bones[parent]
                eb.use_connect = connected
        bpy.ops.object.mode_set(mode="OBJECT")
    # Builds ob.pose; reassigning actions on a never-evaluated pose crashes 4.5/5.0.
    bpy.context.view_layer.update()
    return ob


def new_scene(fps, frame_end):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.preferences.filepaths.save_version = 0  # no .blend1 backups
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = fps, 1.0
    scene.frame_start, scene.frame_end = 1, frame_end
    scene.frame_current = 1
    return scene


# ----------------------------------------------------------------------------- pose helpers

class Rig:
    """Turns rotations about armature (world) axes at rest into bone-local channels."""

    def __init__(self, ob):
        self.ob = ob
        self.rest = {b.name: b.matrix_local.to_quaternion() for b in ob.data.bones}
        self.rest3 = {b.name: b.matrix_local.to_3x3() for b in ob.data.bones}

    def local(self, bone, *rotations):
        """Bone-local quaternion of ``rotations`` ((axis, degrees), applied right to left).

        Axes are armature axes in the bone's rest frame (for a child, as carried
        by its parent's pose), so e.g. (X, -20) swings a leg forward.
        """
        return self.to_local(bone, rot(*rotations))

    def to_local(self, bone, q):
        """Bone-local quaternion of rotation ``q`` expressed in armature axes."""
        r = self.rest[bone]
        return r.inverted() @ q @ r

    def location(self, bone, world_delta):
        """Bone-local location that moves the bone's head by ``world_delta`` (root bones)."""
        return self.rest3[bone].transposed() @ Vector(world_delta)


def channels(rig, poses, modes):
    """{bone: (N, k) rotation channel values} for per-frame pose dicts {bone: Quaternion}."""
    out = {}
    for bone in poses[0]:
        mode = modes[bone]
        vals, prev = [], None
        for pose in poses:
            q = pose[bone]
            if mode == "QUATERNION":
                if prev is not None and q.dot(prev) < 0:
                    q = -q
                prev = q
                vals.append(tuple(q))
            else:
                e = q.to_euler(mode, prev) if prev is not None else q.to_euler(mode)
                prev = e
                vals.append(tuple(e))
        out[bone] = np.array(vals, np.float64)
    return out


def write_dense(ob, container, frames, rotations, locations):
    """Dense LINEAR keys: rotation channels of every bone, location of the given bones."""
    for pb in ob.pose.bones:
        if pb.name in rotations:
            values = rotations[pb.name]
            path = pb.path_from_id(rotation_prop(pb.rotation_mode))
            for i in range(values.shape[1]):
                write_fcurve(container, path, i, pb.name, frames, values[:, i])
        if pb.name in locations:
            values = locations[pb.name]
            for i in range(3):
                write_fcurve(container, pb.path_from_id("location"), i, pb.name, frames, values[:, i])


def smoothstep(a, b, x):
    u = min(max((x - a) / (b - a), 0.0), 1.0)
    return u * u * (3 - 2 * u)


def bump(p, centre, width):
    """A periodic Gaussian bump in gait phase p (cycles)."""
    d = (p - centre + 0.5) % 1.0 - 0.5
    return math.exp(-0.5 * (d / width) ** 2)


# ----------------------------------------------------------------------------- Walk

PHASE0 = -0.1   # left heel strike a little after frame 1


def leg_angles(p):
    """Sagittal angles (degrees) of one leg at gait phase p (0 = its heel strike)."""
    c = math.cos(2 * math.pi * p)
    thigh = 10 + 20 * c                                      # +30 flexed at strike, -10 at push-off
    knee = 4 + 14 * bump(p, 0.13, 0.07) + 58 * bump(p, 0.72, 0.1)
    # Foot pitch in the world (+ = toes down): toes up at strike, heel rise, swing.
    pitch = -8 * bump(p, 0.0, 0.04) + 25 * bump(p, 0.58, 0.06) + 12 * bump(p, 0.76, 0.08)
    ankle = min(max(pitch + thigh - knee, -35.0), 35.0)      # foot = shin (knee - thigh) + ankle
    toe = -25 * bump(p, 0.58, 0.06)                          # toes stay flat while the heel rises
    return thigh, knee, ankle, toe


def contact_points(thigh, knee, ankle):
    """Heel (ankle) and ball of one foot relative to the hip joint, sagittal (y, z); forward is -Y.

    Each comes with the height it has when standing, so ``z - rest`` is its
    clearance once the hip joint is placed.
    """
    a, s = math.radians(thigh), math.radians(thigh - knee)
    y = -(THIGH * math.sin(a) + SHIN * math.sin(s))
    z = -(THIGH * math.cos(a) + SHIN * math.cos(s))
    phi = math.radians(knee - thigh + ankle)                 # the foot's pitch about X
    fy, fz = FOOT
    ball = (y + fy * math.cos(phi) - fz * math.sin(phi), z + fy * math.sin(phi) + fz * math.cos(phi))
    return {"heel": (y, z, ANKLE_Z), "ball": (ball[0], ball[1], BALL_Z)}


def rot(*rotations):
    """Quaternion of ((axis, degrees), ...) about armature axes, applied right to left."""
    q = Quaternion()
    for axis, deg in rotations:
        q = q @ Quaternion(Vector(axis), math.radians(deg))
    return q


def walk(rig):
    """Per-frame poses, hips world offsets and contact frames of a 2-cycle walk.

    Each frame, the hips are placed so that the lowest contact point (a heel or
    the ball of a foot) touches the ground, and moved forward so that it does
    not slide; the legs are turned against the pelvis' yaw and sway so that the
    feet keep their track. Planar leg kinematics, exact to a few millimetres.
    """
    poses, offsets, stance = [], [], []
    y_root, prev_rel = 0.0, None
    tilt = 4.0                                              # forward pelvic tilt
    hips_z = rig.ob.data.bones["Hips"].head_local.z
    for f in range(WALK_FRAMES):
        t = f / WALK_FPS
        p_l = (t / CYCLE_S + PHASE0) % 1.0
        p_r = (p_l + 0.5) % 1.0
        c, s = math.cos(2 * math.pi * p_l), math.sin(2 * math.pi * p_l)
        sway = 0.022 * s                                    # over the supporting leg
        pelvis = rot((Z, -4 * c), (X, tilt), (Y, -2 * s))
        legs = {"Left": leg_angles(p_l), "Right": leg_angles(p_r)}
        rel, thigh_rot = {}, {}
        for side, sgn in (("Left", 1), ("Right", -1)):
            joint = pelvis @ (rig.ob.data.bones[f"{side}UpLeg"].head_local - Vector((0, 0, hips_z)))
            points = contact_points(*legs[side][:3])
            # Turn the leg sideways so that the heel stays on its track (x = +-TRACK).
            across = sgn * TRACK - (sway + joint.x)
            side_deg = math.degrees(math.asin(across / points["heel"][1]))
            lateral = rot((Y, side_deg))
            thigh_rot[side] = lateral @ rot((X, -legs[side][0]))
            for name, (y, z, rest_z) in points.items():
                v = joint + lateral @ Vector((0, y, z))
                rel[(side, name)] = (v.y, v.z, rest_z)
        support = max(rel, key=lambda k: rel[k][2] - rel[k][1])
        # The supporting point stays put in the world: the root moves against it.
        if prev_rel is not None:
            y_root -= rel[support][0] - prev_rel[support][0]
        prev_rel = rel
        stance.append(support[0])
        z_root = rel[support][2] - rel[support][1] - hips_z
        offsets.append((sway, y_root, z_root))
        pose = {"Hips": rig.to_local("Hips", pelvis)}
        for side in ("Left", "Right"):
            pose[f"{side}UpLeg"] = rig.to_local(f"{side}UpLeg", pelvis.inverted() @ thigh_rot[side])
        pose["Spine"] = rig.local("Spine", (Z, 3 * c), (X, -tilt + 2))
        pose["Spine1"] = rig.local("Spine1", (Z, 4 * c), (X, 1))
        pose["Neck"] = rig.local("Neck", (Z, -1.5 * c))
        pose["Head"] = rig.local("Head", (Z, -1.5 * c), (X, -2))
        for side, sgn, p in (("Left", 1, p_l), ("Right", -1, p_r)):
            _thigh, knee, ankle, toe = legs[side]
            pose[f"{side}Leg"] = rig.local(f"{side}Leg", (X, knee))
            pose[f"{side}Foot"] = rig.local(f"{side}Foot", (X, ankle))
            pose[f"{side}ToeBase"] = rig.local(f"{side}ToeBase", (X, toe))
            swing = -16 * math.cos(2 * math.pi * p) + 4       # forward (+) when this leg is back
            pose[f"{side}Shoulder"] = rig.local(f"{side}Shoulder", (Z, -sgn * 0.08 * swing))
            pose[f"{side}Arm"] = rig.local(f"{side}Arm", (X, -swing), (Y, sgn * 75))
            elbow = 18 + 0.4 * swing
            pose[f"{side}ForeArm"] = rig.local(f"{side}ForeArm", (Z, -sgn * elbow))
            pose[f"{side}Hand"] = rig.local(f"{side}Hand", (Z, -sgn * 0.3 * elbow))
        poses.append(pose)
    contacts = {}
    for f in range(1, WALK_FRAMES):
        if stance[f] != stance[f - 1] and stance[f] not in contacts:
            contacts[stance[f]] = f + 1                       # Blender frames start at 1
    return poses, offsets, contacts


# ----------------------------------------------------------------------------- Wave

def wave(rig):
    poses, offsets = [], []
    for f in range(WAVE_FRAMES):
        t = f / WALK_FPS
        up = smoothstep(0.2, 0.8, t) * (1 - smoothstep(2.3, 2.9, t))      # arm raised
        w = smoothstep(0.6, 0.9, t) * (1 - smoothstep(2.0, 2.4, t))       # waving
        osc = math.sin(2 * math.pi * 1.8 * (t - 0.6))
        lag = math.sin(2 * math.pi * 1.8 * (t - 0.6) - 0.8)
        shift = 0.02 * up                                                 # weight onto the left leg
        lean = math.degrees(math.asin(shift / 0.87))
        breathe = math.sin(2 * math.pi * 0.25 * t)
        offsets.append((shift, 0.0, 0.0))
        pose = {"Hips": rig.local("Hips", (Y, -lean))}
        pose["Spine"] = rig.local("Spine", (Y, lean + 3 * up), (X, 0.8 * breathe))
        pose["Spine1"] = rig.local("Spine1", (Y, 1.5 * up), (X, 0.8 * breathe))
        head_yaw = -18 * up + 6 * math.sin(2 * math.pi * 0.4 * t)
        pose["Neck"] = rig.local("Neck", (Z, 0.4 * head_yaw))
        pose["Head"] = rig.local("Head", (Z, 0.6 * head_yaw), (Y, -4 * up))
        for side in ("Left", "Right"):
            pose[f"{side}UpLeg"] = rig.local(f"{side}UpLeg", (Y, 2 * lean))  # under the tilted pelvis
            pose[f"{side}Leg"] = rig.local(f"{side}Leg", (X, 2.0))
            pose[f"{side}Foot"] = rig.local(f"{side}Foot", (Y, -lean), (X, -2.0))
            pose[f"{side}ToeBase"] = rig.local(f"{side}ToeBase")
        pose["LeftShoulder"] = rig.local("LeftShoulder")
        pose["LeftArm"] = rig.local("LeftArm", (X, -3 * breathe), (Y, 75))
        pose["LeftForeArm"] = rig.local("LeftForeArm", (Z, -12))
        pose["LeftHand"] = rig.local("LeftHand", (Z, -4))
        pose["RightShoulder"] = rig.local("RightShoulder", (Y, 10 * up))
        pose["RightArm"] = rig.local("RightArm", (Z, 15 * up), (Y, -75 + 110 * up))
        pose["RightForeArm"] = rig.local("RightForeArm", (Y, 60 * up + 22 * w * osc), (Z, 12 * (1 - up)))
        pose["RightHand"] = rig.local("RightHand", (Y, 20 * w * lag))
        poses.append(pose)
    return poses, offsets


# ----------------------------------------------------------------------------- Jump

def jump_pose(rig, bend, lean, arm_swing, elbow, toes_down):
    """A symmetric pose: legs bent by ``bend`` with the feet flat under the hips."""
    tilt = 0.4 * bend
    pose = {"Hips": rig.local("Hips", (X, tilt)), "Spine": rig.local("Spine", (X, lean - tilt))}
    for side, sgn in (("Left", 1), ("Right", -1)):
        pose[f"{side}UpLeg"] = rig.local(f"{side}UpLeg", (X, -(bend + tilt)))
        pose[f"{side}Leg"] = rig.local(f"{side}Leg", (X, 2 * bend))
        pose[f"{side}Foot"] = rig.local(f"{side}Foot", (X, -bend + toes_down))
        pose[f"{side}Arm"] = rig.local(f"{side}Arm", (X, -arm_swing), (Y, sgn * 75))
        pose[f"{side}ForeArm"] = rig.local(f"{side}ForeArm", (Z, -sgn * elbow))
    return pose, leg_drop(bend)


JUMP_SPEC = {  # frame: leg bend, lean, arm swing, elbow, toes down (degrees), forward, lift (m)
    1: (3, 0, 0, 10, 0, 0.0, 0.0),
    8: (44, 25, -45, 20, 0, 0.0, 0.0),        # crouch, arms back
    14: (10, -5, 160, 10, 30, -0.35, 0.30),   # airborne, arms up
    20: (35, 18, 40, 25, 0, -0.70, 0.0),      # landing
    30: (3, 0, 0, 10, 0, -0.70, 0.0),         # standing again
}
# Extra keys on the hips' height only, while both feet are on the ground: the
# knees bend along Bezier curves and the feet would sink between the main keys.
JUMP_GROUNDED = (4, 25)


def jump(rig):
    """{frame: (pose, hips world offset)} at the sparse key frames."""
    out = {}
    for frame, (bend, lean, swing, elbow, toes, fwd, lift) in JUMP_SPEC.items():
        pose, drop = jump_pose(rig, bend, lean, swing, elbow, toes)
        out[frame] = (pose, (0.0, fwd, lift - drop))
    return out


def leg_drop(bend):
    return (THIGH + SHIN) * (1 - math.cos(math.radians(bend)))


def add_sparse_keys(fc, frames, values):
    for frame, value in zip(frames, values):
        kp = fc.keyframe_points.insert(float(frame), float(value))
        kp.interpolation = "BEZIER"
        kp.handle_left_type = kp.handle_right_type = "AUTO_CLAMPED"
    fc.update()


# ----------------------------------------------------------------------------- files

def set_modes(ob, modes):
    for pb in ob.pose.bones:
        pb.rotation_mode = modes(pb.name)


def make_walk_wave():
    new_scene(WALK_FPS, WALK_FRAMES)
    ob = new_humanoid()
    set_modes(ob, mode_for)
    rig = Rig(ob)
    modes = {pb.name: pb.rotation_mode for pb in ob.pose.bones}

    # Wave first: it is made while assigned (so it gets a slot for the armature on
    # 4.4+), then left unassigned with a fake user when Walk is assigned.
    wave_poses, wave_offsets = wave(rig)
    action, bag = compat.new_action_for(ob, "Wave")
    action.use_fake_user = True
    write_dense(ob, bag, np.arange(1, WAVE_FRAMES + 1, dtype=np.float64), channels(rig, wave_poses, modes),
                {"Hips": np.array([tuple(rig.location("Hips", d)) for d in wave_offsets])})

    walk_poses, walk_offsets, contacts = walk(rig)
    action, bag = compat.new_action_for(ob, "Walk")
    write_dense(ob, bag, np.arange(1, WALK_FRAMES + 1, dtype=np.float64), channels(rig, walk_poses, modes),
                {"Hips": np.array([tuple(rig.location("Hips", d)) for d in walk_offsets])})
    for side in ("Left", "Right"):
        marker = action.pose_markers.new(f"contact_{side[0]}")
        marker.frame = contacts[side]
    return ob


def make_jump():
    new_scene(JUMP_FPS, JUMP_KEYS[-1])
    ob = new_humanoid()
    set_modes(ob, lambda name: "XYZ")
    rig = Rig(ob)
    keys = jump(rig)
    frames = sorted(keys)
    assert tuple(frames) == JUMP_KEYS
    action, bag = compat.new_action_for(ob, "Jump")
    hips_loc = ob.pose.bones["Hips"].path_from_id("location")
    curves = {}   # (data path, index, group) -> values per key frame
    prev = {}
    for frame in frames:
        pose, offset = keys[frame]
        loc = rig.location("Hips", offset)
        for i in range(3):
            curves.setdefault((hips_loc, i, "Hips"), []).append(loc[i])
        for bone, q in pose.items():
            e = q.to_euler("XYZ", prev[bone]) if bone in prev else q.to_euler("XYZ")
            prev[bone] = e
            path = ob.pose.bones[bone].path_from_id("rotation_euler")
            for i in range(3):
                curves.setdefault((path, i, bone), []).append(e[i])
    # The knee bends along the same easing as a curve through the bend angles
    # (every leg channel is proportional to it): sample that curve where the
    # feet are grounded, and key the hips' height to match there.
    probe = compat.new_fcurve(bag, 'pose.bones["Hips"]["_bend"]', 0, "Hips")
    add_sparse_keys(probe, frames, [JUMP_SPEC[f][0] for f in frames])
    grounded = {f: -leg_drop(probe.evaluate(f)) for f in JUMP_GROUNDED}
    bag.fcurves.remove(probe)
    up = rig.location("Hips", (0, 0, 1))
    height = max(range(3), key=lambda i: abs(up[i]))
    assert abs(abs(up[height]) - 1) < 1e-6, "the hips' rest frame must map world Z to one local axis"
    for (path, index, group), values in curves.items():
        fc = compat.new_fcurve(bag, path, index, group)
        if path == hips_loc and index == height:
            extra = {f: up[height] * z for f, z in grounded.items()}
            extra.update(zip(frames, values))
            add_sparse_keys(fc, sorted(extra), [extra[f] for f in sorted(extra)])
        else:
            add_sparse_keys(fc, frames, values)
    return ob


@contextlib.contextmanager
def quiet_stdout():
    """Silence Blender's C-level prints to stdout (errors still reach stderr)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def save(path):
    """Save the current file to ``path`` atomically (temp name, then os.replace)."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}.blend")
    try:
        with quiet_stdout():  # Blender prints 'Info: Saved as "<temp name>"'
            result = bpy.ops.wm.save_as_mainfile(filepath=str(tmp), compress=False)
        if "FINISHED" not in result or not tmp.is_file():
            raise RuntimeError(f"saving {path} failed: {result}")
        os.replace(tmp, path)
    finally:
        for leftover in (tmp, Path(str(tmp) + "1"), Path(str(path) + "1")):
            if leftover.exists():
                leftover.unlink()


def frame_count(action):
    start, end = action.frame_range
    return int(round(end - start)) + 1


def describe(path, ob):
    scene = bpy.context.scene
    fps = scene.render.fps / scene.render.fps_base
    acts = ", ".join(f"{a.name} {frame_count(a)} frames @ {fps:g} fps"
                     + (" (assigned)" if ob.animation_data.action == a else " (fake user)" if a.use_fake_user else "")
                     for a in sorted(bpy.data.actions, key=lambda a: a.name))
    return f"{path}: armature {ob.name} ({len(ob.data.bones)} bones), actions: {acts}"


def script_args(argv):
    return argv[argv.index("--") + 1:] if "--" in argv else argv[1:]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=str(REPO / "sample_blends"), help="output folder (default: %(default)s)")
    args = parser.parse_args(script_args(sys.argv if argv is None else argv))
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    if out == (REPO / "sample_blends").resolve() and bpy.app.version[:2] != (4, 2):
        print(f"warning: writing the committed samples with bpy {bpy.app.version_string}; "
              "Blender 4.2 cannot open files from 5.0: use the 4.2.23 venv", file=sys.stderr)
    for name, make in (("humanoid_walk_wave.blend", make_walk_wave), ("keyframed_jump.blend", make_jump)):
        ob = make()
        save(out / name)
        print(describe(out / name, ob), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
