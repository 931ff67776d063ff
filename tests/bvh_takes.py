"""BVH walks written in tests, as motion-capture exporters write them: Y up, Z forward, the
pelvis ("Hips") with position channels holding its absolute position, and optionally a static
top joint ("Reference", all six channels zero on every frame) above it, a pelvis OFFSET other
than its rest position, bodies of any size, any frame rate.

The walk: legs swinging ``swing`` degrees (25) at ``steps`` per second with the knee bending on the swing,
the pelvis bobbing 2 % of the height, arms swinging against the legs, travelling ``speed`` body
sizes per second along the heading ``yaw`` (degrees about up, 0 = +Z) from ``start`` (x, z).
"""
import math

import numpy as np

# (name, parent, offset in body sizes (x, y, z), end site offset or None)
JOINTS = (("Hips", None, (0.0, 0.95, 0.0), None),
          ("Spine", "Hips", (0.0, 0.1, 0.0), None),
          ("Chest", "Spine", (0.0, 0.25, 0.0), None),
          ("Neck", "Chest", (0.0, 0.25, 0.0), None),
          ("Head", "Neck", (0.0, 0.1, 0.0), (0.0, 0.15, 0.0)),
          ("LeftArm", "Chest", (0.18, 0.2, 0.0), None),
          ("LeftForeArm", "LeftArm", (0.28, 0.0, 0.0), None),
          ("LeftHand", "LeftForeArm", (0.25, 0.0, 0.0), (0.1, 0.0, 0.0)),
          ("RightArm", "Chest", (-0.18, 0.2, 0.0), None),
          ("RightForeArm", "RightArm", (-0.28, 0.0, 0.0), None),
          ("RightHand", "RightForeArm", (-0.25, 0.0, 0.0), (-0.1, 0.0, 0.0)),
          ("LeftUpLeg", "Hips", (0.1, -0.05, 0.0), None),
          ("LeftLeg", "LeftUpLeg", (0.0, -0.43, 0.0), None),
          ("LeftFoot", "LeftLeg", (0.0, -0.42, 0.0), (0.0, -0.05, 0.12)),
          ("RightUpLeg", "Hips", (-0.1, -0.05, 0.0), None),
          ("RightLeg", "RightUpLeg", (0.0, -0.43, 0.0), None),
          ("RightFoot", "RightLeg", (0.0, -0.42, 0.0), (0.0, -0.05, 0.12)))
ROTATIONS = "Zrotation Xrotation Yrotation"
HIPS_HEIGHT = 0.95     # body sizes: the toes' end sites are on the floor


def walk_bvh(path, fps=30.0, frames=60, size=1.0, static_top=False, hips_offset=(0.0, 0.0, 0.0),
             start=(0.0, 0.0), yaw=0.0, speed=1.2, steps=1.0, phase=0.0, swing=25.0):
    """Write the walk to ``path`` (returns it); lengths in metres times ``size``."""
    lines = ["HIERARCHY"]
    depth = 0
    if static_top:
        lines += ["ROOT Reference", "{", "\tOFFSET 0 0 0",
                  "\tCHANNELS 6 Xposition Yposition Zposition " + ROTATIONS]
        depth = 1
    lines += _joints(size, hips_offset, depth, static_top)
    if static_top:
        lines.append("}")
    t = np.arange(frames) / fps
    rows = _rows(t, size, start, yaw, (speed, steps, phase, swing), static_top)
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {1.0 / fps!r}"]
    lines += [" ".join(f"{v:.6f}" for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def _joints(size, hips_offset, depth, under_top):
    out = []
    children = {}
    for name, parent, _off, _end in JOINTS:
        children.setdefault(parent, []).append(name)
    info = {name: (off, end) for name, _p, off, end in JOINTS}

    def emit(name, level):
        tab = "\t" * level
        off = np.array(info[name][0]) * size
        if name == "Hips":
            off = off + np.asarray(hips_offset, float)
        kind = "ROOT" if name == "Hips" and not under_top else "JOINT"
        channels = ("6 Xposition Yposition Zposition " if name == "Hips" else "3 ") + ROTATIONS
        out.extend([f"{tab}{kind} {name}", tab + "{", f"{tab}\tOFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}",
                    f"{tab}\tCHANNELS {channels}"])
        for child in children.get(name, []):
            emit(child, level + 1)
        end = info[name][1]
        if end is not None:
            e = np.array(end) * size
            out.extend([f"{tab}\tEnd Site", tab + "\t{", f"{tab}\t\tOFFSET {e[0]:.6f} {e[1]:.6f} {e[2]:.6f}",
                        tab + "\t}"])
        out.append(tab + "}")
    emit("Hips", depth)
    return out


def _rows(t, size, start, yaw, gait, static_top):
    """(F, channels) values: [Reference's six zeros], Hips' position and Z X Y rotation, then each joint's."""
    speed, steps, phase, swing_degrees = gait
    swing = 2.0 * math.pi * steps / 2.0 * t + phase           # one stride (two steps) per 2 / steps s
    heading = math.radians(yaw)
    travel = speed * size * t
    x = start[0] + travel * math.sin(heading)
    z = start[1] + travel * math.cos(heading)
    y = HIPS_HEIGHT * size * (1.0 + 0.02 * np.cos(2.0 * swing))
    leg = swing_degrees * np.sin(swing)
    knee_l = 1.2 * swing_degrees * np.clip(np.sin(swing - 1.0), 0.0, None)
    knee_r = 1.2 * swing_degrees * np.clip(-np.sin(swing - 1.0), 0.0, None)
    zero = np.zeros_like(t)
    arm = 0.8 * swing_degrees * np.sin(swing)
    angles = {"Hips": (zero, zero, np.full_like(t, yaw)), "Spine": (zero, 2.0 * np.sin(2 * swing), zero),
              "LeftArm": (np.full_like(t, -70.0), -arm, zero), "RightArm": (np.full_like(t, 70.0), arm, zero),
              "LeftUpLeg": (zero, -leg, zero), "RightUpLeg": (zero, leg, zero),
              "LeftLeg": (zero, knee_l, zero), "RightLeg": (zero, knee_r, zero)}
    columns = [zero] * 6 if static_top else []
    columns += [x + zero, y, z + zero]
    for name, _p, _o, _e in JOINTS:
        columns += list(angles.get(name, (zero, zero, zero)))
    return np.stack(columns, axis=1)
