"""Actions to core Motions and back, in bulk (``foreach_get`` / ``foreach_set``).

Reading samples what Blender plays: each F-curve is evaluated on one time grid
(the keys themselves when every curve shares one uniform key grid, else every
scene frame of the key range), with numpy for LINEAR/CONSTANT curves and
``FCurve.evaluate`` for Bezier or modified curves. Channels the action does not
animate hold the pose bone's current values, as they do in playback.

Motion time 0 is the action's first sampled frame; ``ActionRead.frames`` maps
motion frames back to Blender frames.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

import bpy
import numpy as np

from ..core import Motion
from ..core import transforms as tf
from ..core.errors import InputError
from . import compat
from .armature import require_armature, skeleton_from_armature

# property -> number of array components, for the pose bone channels the reader knows
CHANNEL_SIZES = {"location": 3, "rotation_quaternion": 4, "rotation_euler": 3,
                 "rotation_axis_angle": 4, "scale": 3}
ROTATION_PROPS = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}
_BONE_PATH = re.compile(r'^pose\.bones\["((?:[^"\\]|\\.)*)"\]\.(\w+)$')
_INTERP = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items
LINEAR = _INTERP["LINEAR"].value
CONSTANT = _INTERP["CONSTANT"].value
_GRID_TOL = 1e-4  # frames: keys closer than this to a grid point are on it


def rotation_prop(mode):
    """The pose bone property that holds rotations in ``mode``."""
    return ROTATION_PROPS.get(mode, "rotation_euler")


def effective_fps(scene):
    fps = scene.render.fps / scene.render.fps_base
    if not np.isfinite(fps) or fps <= 0:
        raise InputError(f"scene {scene.name!r} has a frame rate of {fps:g} fps: it must be positive")
    return float(fps)


@dataclass
class ActionRead:
    """A motion read from an action, and what it takes to write one back."""
    motion: Motion
    action: object
    frames: np.ndarray                  # Blender frame of every motion frame
    scene_fps: float
    rotation_modes: dict                # bone name -> rotation mode
    animated: dict                      # bone name -> {'location', 'rotation', 'scale'}
    warnings: list = field(default_factory=list)

    @property
    def frame_start(self):
        return float(self.frames[0])

    @property
    def frame_end(self):
        return float(self.frames[-1])

    @property
    def frame_step(self):
        return float(self.frames[1] - self.frames[0]) if len(self.frames) > 1 else 1.0


@dataclass
class _Curve:
    fcurve: object
    bone: str
    prop: str
    index: int
    co: np.ndarray = None               # (K, 2) float32 frames, values, as Blender stores them

    @property
    def keys(self):
        """(K, 2) float64 frames and values."""
        return self.co.astype(np.float64)


@dataclass
class _Source:
    """An action opened for reading: its bone F-curves (keys read once), before sampling."""
    obj: object
    action: object
    skeleton: object
    fps: float
    curves: list
    modes: dict
    warnings: list

    def grid(self, frame_range=None):
        return _sample_grid(self.curves, frame_range, self.action)

    def sample(self, grid, motion_fps, joints=None):
        """(Motion, animated) at Blender frames ``grid``; ``joints`` limits it to those ids.

        A subset keeps every joint's armature-space rest (a joint whose parent is left
        out becomes a root at its rest), so FK is exact when each joint's ancestors are in.
        """
        skeleton = self.skeleton if joints is None else _sub_skeleton(self.skeleton, joints)
        rot, loc, scale, animated = _channels_on_grid(self.obj, skeleton, self.curves, grid, self.modes)
        return Motion(skeleton, motion_fps, rot, loc, scale), animated

    def read(self, grid, motion_fps, joints=None):
        motion, animated = self.sample(grid, motion_fps, joints)
        return ActionRead(motion, self.action, grid, self.fps, self.modes, animated, list(self.warnings))


def bone_name_from_path(path):
    m = _BONE_PATH.match(path)
    if not m:
        return None, None
    return m.group(1).replace('\\"', '"').replace("\\\\", "\\"), m.group(2)


def read_keys(fcurve):
    return _read_co(fcurve).astype(np.float64)


def _read_co(fcurve):
    """(K, 2) float32 keys of an F-curve, as stored (one ``foreach_get``)."""
    kp = fcurve.keyframe_points
    n = len(kp)
    buf = np.empty(2 * n, np.float32)
    kp.foreach_get("co", buf)
    return buf.reshape(n, 2)


def find_action(name):
    action = bpy.data.actions.get(name)
    if action is None:
        raise InputError(f"no action named {name!r}")
    return action


def read_action(obj, action=None, scene=None, frame_range=None, fps=None, sample_frames=None, sample_fps=None):
    """Read ``action`` (default: the armature's own) as seen by armature ``obj``.

    ``fps`` overrides the scene's frame rate (for actions imported from elsewhere).
    ``sample_frames`` (with ``sample_fps``, the rate the samples represent) reads what
    Blender plays at exactly those, possibly fractional, frames instead of the key grid.
    """
    src = open_action(obj, action, scene, fps)
    if sample_frames is None:
        grid = src.grid(frame_range)
        motion_fps = src.fps / grid_step(grid)
    else:
        grid, motion_fps = np.asarray(sample_frames, np.float64), float(sample_fps)
    return src.read(grid, motion_fps)


def grid_step(grid):
    return grid[1] - grid[0] if len(grid) > 1 else 1.0


def open_action(obj, action=None, scene=None, fps=None):
    """The checks and key reads of ``read_action``, before sampling (a ``_Source``)."""
    require_armature(obj)
    scene = scene or bpy.context.scene
    if action is None:
        ad = obj.animation_data
        action = ad.action if ad else None
        if action is None:
            raise InputError(f"armature {obj.name!r} has no action: assign one or choose one")
    container = compat.channels_for(obj, action)
    if container is None:
        raise InputError(f"action {action.name!r} has no slot for armature {obj.name!r}")
    fps = effective_fps(scene) if fps is None else float(fps)
    if not np.isfinite(fps) or fps <= 0:
        raise InputError(f"frame rate must be positive, got {fps:g}")
    skeleton = skeleton_from_armature(obj)
    warnings = []
    curves = _bone_curves(obj, action, container, skeleton, warnings)
    warnings += _unreproduced_effects(obj)
    modes = {pb.name: pb.rotation_mode for pb in obj.pose.bones}
    wrong_mode = sorted({f"{c.bone} ({c.prop} while the bone is in {modes[c.bone]})" for c in curves
                         if c.prop not in ("location", "scale", rotation_prop(modes[c.bone]))})
    if wrong_mode:
        warnings.append("rotation curves of another rotation mode are ignored, as in playback: "
                        + ", ".join(wrong_mode))
    return _Source(obj, action, skeleton, fps, curves, modes, warnings)


def _sub_skeleton(skeleton, joints):
    """The joints ``joints`` (ids) of ``skeleton``, in order, each keeping its rest in armature space."""
    from ..core import Skeleton
    ids = sorted(set(int(j) for j in joints))
    new_id = {j: k for k, j in enumerate(ids)}
    rest_global = skeleton.rest_global
    parents, rest = [], []
    for j in ids:
        p = int(skeleton.parents[j])
        if p >= 0 and p in new_id:
            parents.append(new_id[p])
            rest.append(skeleton.rest_local2parent[j])
        else:
            parents.append(-1)
            rest.append(rest_global[j])
    return Skeleton([skeleton.names[j] for j in ids], parents, np.array(rest),
                    inherit_rotation=skeleton.inherit_rotation[ids], inherit_scale=[skeleton.inherit_scale[j] for j in ids],
                    local_location=skeleton.local_location[ids], connected=skeleton.connected[ids])


def _bone_curves(obj, action, container, skeleton, warnings):
    curves, missing, muted, object_level = [], set(), 0, set()
    for fc in container.fcurves:
        bone, prop = bone_name_from_path(fc.data_path)
        if bone is None:
            if fc.data_path in ("location", "rotation_euler", "rotation_quaternion", "scale"):
                object_level.add(fc.data_path)
            continue
        if prop not in CHANNEL_SIZES:
            continue
        if bone not in skeleton:
            missing.add(bone)
            continue
        if fc.mute:
            muted += 1
            continue
        if len(fc.keyframe_points) == 0 and len(fc.modifiers) == 0:
            continue
        curves.append(_Curve(fc, bone, prop, fc.array_index))
    if missing:
        warnings.append(f"action {action.name!r} animates bones missing from {obj.name!r}, skipped: "
                        + ", ".join(sorted(missing)))
    if muted:
        warnings.append(f"{muted} muted F-curve(s) in {action.name!r} ignored, as in playback")
    if object_level:
        warnings.append(f"action {action.name!r} also animates the object itself ({', '.join(sorted(object_level))}); "
                        "only bone channels are read and written")
    if not curves:
        raise InputError(f"action {action.name!r} animates none of the bones of {obj.name!r}")
    for c in curves:
        c.co = _read_co(c.fcurve)
        if not np.isfinite(c.co).all():
            k = int(np.flatnonzero(~np.isfinite(c.co).all(axis=1))[0])
            raise InputError(f"action {action.name!r}: F-curve {c.fcurve.data_path}[{c.index}] has a NaN or "
                             f"infinite key (key {k})")
    modified = [c for c in curves if len(c.fcurve.modifiers)]
    if modified:
        warnings.append(f"{len(modified)} F-curve(s) of {action.name!r} have modifiers: they are evaluated in the "
                        "key range only; bake the action first to keep their effect outside it")
    return curves


def _unreproduced_effects(obj):
    """Warnings for what changes the pose but is not in the action."""
    out = []
    constrained = [pb.name for pb in obj.pose.bones if any(not c.mute and c.influence > 0 for c in pb.constraints)]
    if constrained:
        out.append(f"bones of {obj.name!r} have constraints ({', '.join(constrained[:5])}"
                   f"{', ...' if len(constrained) > 5 else ''}): the result follows the keys, not the constrained "
                   "pose; bake the action (Pose > Animation > Bake Action) to include them")
    ad = obj.animation_data
    if ad is not None:
        driven = sorted({bone_name_from_path(d.data_path)[0] for d in ad.drivers} - {None})
        if driven:
            out.append(f"bones of {obj.name!r} are driven ({', '.join(driven[:5])}): drivers are not applied; "
                       "bake the action to include them")
        if any(not t.mute and len(t.strips) for t in ad.nla_tracks):
            out.append(f"{obj.name!r} has NLA strips: only the action itself is read, not the NLA mix")
    return out


def _sample_grid(curves, frame_range, action):
    """Blender frames at which to sample: the shared key grid, or every frame of the range."""
    if frame_range is not None:
        a, b = float(frame_range[0]), float(frame_range[1])
        if not b >= a:
            raise InputError(f"frame range {a:g}..{b:g} is empty")
        return a + np.arange(int(np.floor(b - a + _GRID_TOL)) + 1)
    first32 = curves[0].co[:, 0]
    shared = all(len(c.co) == len(first32) and np.array_equal(c.co[:, 0], first32) for c in curves)
    if shared and len(first32) > 1:
        first = first32.astype(np.float64)
        steps = np.diff(first)
        if steps.max() - steps.min() < _GRID_TOL and steps[0] <= 1.0 + _GRID_TOL:
            # Every curve keyed on one uniform grid no coarser than the scene's frames.
            return first[0] + np.arange(len(first)) * (first[-1] - first[0]) / (len(first) - 1)
    if action.use_frame_range:
        lo, hi = action.frame_range
    else:
        lo = min(float(c.co[0, 0]) for c in curves if len(c.co))
        hi = max(float(c.co[-1, 0]) for c in curves if len(c.co))
    lo, hi = np.floor(lo + _GRID_TOL), np.ceil(hi - _GRID_TOL)
    return lo + np.arange(int(hi - lo) + 1)


def _curve_on_grid(c, grid):
    fc, co = c.fcurve, c.co
    if len(fc.modifiers) == 0 and len(co):
        if len(co) == len(grid) and np.abs(co[:, 0] - grid).max() < 1e-6:
            return co[:, 1].astype(np.float64)
        interp = np.empty(len(co), np.int32)
        fc.keyframe_points.foreach_get("interpolation", interp)
        if fc.extrapolation == "CONSTANT":
            if np.all(interp[:-1] == LINEAR):
                return np.interp(grid, co[:, 0].astype(np.float64), co[:, 1].astype(np.float64))
            if np.all(interp[:-1] == CONSTANT):
                frames = co[:, 0].astype(np.float64)
                idx = np.clip(np.searchsorted(frames, grid + 1e-6, side="right") - 1, 0, len(co) - 1)
                return co[idx, 1].astype(np.float64)
    # Bezier, easing, modifiers, extrapolation: let Blender evaluate what it plays.
    evaluate = fc.evaluate
    return np.fromiter((evaluate(f) for f in grid.tolist()), np.float64, len(grid))


def _channels_on_grid(obj, skeleton, curves, grid, modes):
    """Joint-major channel arrays, sampled on ``grid``, then laid out (frames, joints, k).

    Filling (joints, frames, k) arrays keeps every write contiguous; the final layout
    change copies each joint-frame's k values as one item (a strided write of whole
    rows into (frames, joints, k) would touch one cache line per row instead).
    """
    n, j = len(grid), skeleton.n_joints
    by_bone = {}
    for c in curves:
        by_bone.setdefault(c.bone, []).append(c)
    rot = np.empty((j, n, 4))
    loc = np.empty((j, n, 3))
    scale = np.empty((j, n, 3))
    animated = {}
    for jid, name in enumerate(skeleton.names):
        pb = obj.pose.bones[name]
        mode = modes[name]
        rprop = rotation_prop(mode)
        values = {"location": loc[jid], "scale": scale[jid],
                  rprop: rot[jid] if rprop == "rotation_quaternion" or rprop == "rotation_axis_angle"
                  else np.empty((n, 3))}
        for p, arr in values.items():
            arr[...] = np.array(getattr(pb, p), np.float64)
        done = set()
        for c in by_bone.get(name, []):
            if c.prop not in values:
                continue                 # another mode's rotation curves: warned about on opening
            if c.index < CHANNEL_SIZES[c.prop]:
                values[c.prop][:, c.index] = _curve_on_grid(c, grid)
                done.add("rotation" if c.prop == rprop else c.prop)
        animated[name] = done
        rot[jid] = _to_quat(values[rprop], mode, name)
    return _frames_major(rot), _frames_major(loc), _frames_major(scale), animated


def _frames_major(a):
    """(J, N, k) -> (N, J, k), copying each k-vector as one item."""
    j, n, k = a.shape
    out = np.empty((n, j, k))
    if out.size:
        item = np.dtype((np.void, 8 * k))
        out.view(item)[..., 0] = a.view(item)[..., 0].T
    return out


def _to_quat(values, mode, bone):
    if mode == "QUATERNION":
        norm = np.sqrt(np.einsum("...i,...i->...", values, values))[..., None]
        # Blender normalises at evaluation; a zero quaternion plays as the identity.
        return np.where(norm > 0, values / np.where(norm > 0, norm, 1.0), np.array([1.0, 0, 0, 0]))
    if mode == "AXIS_ANGLE":
        return tf.axis_angle_to_quat(values)
    return tf.euler_to_quat(values, mode)


# --------------------------------------------------------------------------- writing

def channel_values(quats, mode, previous=None):
    """Quaternions (N, 4) of one joint as the key values of its rotation mode.

    Quaternions keep one hemisphere and Eulers stay compatible frame to frame,
    because Blender interpolates the stored numbers component by component.
    """
    if mode == "QUATERNION":
        q = tf.quat_hemisphere_continuity(quats)
        if previous is not None and np.dot(q[0], previous) < 0:
            q = -q
        return q
    if mode == "AXIS_ANGLE":
        aa = tf.quat_to_axis_angle(tf.quat_hemisphere_continuity(quats))
        return aa
    return tf.matrix_to_euler_compatible(tf.quat_to_matrix(quats), mode, reference=previous)


def write_fcurve(container, data_path, index, group, frames, values):
    """One F-curve with LINEAR keys at ``frames``, written in bulk."""
    fc = compat.new_fcurve(container, data_path, index, group)
    n = len(frames)
    kp = fc.keyframe_points
    kp.add(n)
    co = np.empty(2 * n, np.float32)
    co[0::2] = frames
    co[1::2] = values
    kp.foreach_set("co", co)
    kp.foreach_set("interpolation", np.full(n, LINEAR, np.int32))
    return fc


def joint_channel_arrays(motion, jid, mode, props):
    """{data property: (N, k) values} for one joint's channels in ``props``."""
    out = {}
    if "location" in props:
        out["location"] = motion.locations[:, jid]
    if "rotation" in props:
        out[rotation_prop(mode)] = channel_values(motion.rotations[:, jid], mode)
    if "scale" in props:
        out["scale"] = motion.scales[:, jid]
    return out


def write_joint_channels(container, pose_bone, arrays, frames):
    for prop, values in arrays.items():
        path = pose_bone.path_from_id(prop)
        for i in range(values.shape[1]):
            write_fcurve(container, path, i, pose_bone.name, frames, values[:, i])


def default_channels(obj, skeleton):
    """Every channel of every bone, except location on connected bones (Blender ignores it)."""
    return {name: ({"rotation", "scale"} if skeleton.connected[j] else {"location", "rotation", "scale"})
            for j, name in enumerate(skeleton.names)}


def protect_current_action(obj):
    """Give the object's current action a fake user if reassigning would orphan it."""
    ad = obj.animation_data
    if ad is not None and ad.action is not None and ad.action.users <= 1 and not ad.action.use_fake_user:
        ad.action.use_fake_user = True


def write_action(obj, motion, name, frames, channels=None, rotation_modes=None):
    """Write ``motion`` to a new action assigned to ``obj``; returns the action.

    ``frames`` are the Blender frames of the motion's frames; ``channels`` maps bone
    names to the channel kinds to key (default: all). The source action is untouched
    (and kept with a fake user if it would otherwise be orphaned).
    """
    frames = np.asarray(frames, np.float64)
    if len(frames) != motion.n_frames:
        raise ValueError(f"{len(frames)} frames given for a motion of {motion.n_frames}")
    channels = channels or default_channels(obj, motion.skeleton)
    protect_current_action(obj)
    action, container = compat.new_action_for(obj, name)
    for jid, bone in enumerate(motion.skeleton.names):
        props = channels.get(bone)
        if not props:
            continue
        pb = obj.pose.bones[bone]
        mode = (rotation_modes or {}).get(bone, pb.rotation_mode)
        write_joint_channels(container, pb, joint_channel_arrays(motion, jid, mode, props), frames)
    return action


def copy_action_for(obj, source, name):
    """A copy of ``source`` assigned to ``obj`` (same slot), and its container."""
    slot_id = None
    if compat.HAS_SLOTS:
        slot = compat.slot_for(obj, source)
        slot_id = slot.identifier if slot is not None else None
    protect_current_action(obj)
    action = source.copy()
    action.name = name
    action.use_fake_user = False
    compat.assign_action(obj, action, slot_id)
    container = compat.channels_for(obj, action)
    return action, container


def remove_channel_curves(container, bone, props):
    """Remove the F-curves of ``bone`` for the given data properties."""
    doomed = []
    for fc in container.fcurves:
        b, p = bone_name_from_path(fc.data_path)
        if b == bone and p in props:
            doomed.append(fc)
    for fc in doomed:
        container.fcurves.remove(fc)
