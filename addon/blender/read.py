"""Actions to core Motions, in bulk (``foreach_get``); the ``write`` module goes the other way.

Reading samples what Blender plays: each F-curve is evaluated on one time grid
(the keys themselves when every curve shares one uniform key grid, else every
scene frame of the key range), with numpy for LINEAR/CONSTANT curves and
``FCurve.evaluate`` for Bezier or modified curves. Channels the action does not
animate hold the pose bone's current values, as they do in playback.

Motion time 0 is the action's first sampled frame; ``ActionRead.frames`` maps
motion frames back to Blender frames.
"""
from __future__ import annotations

from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass, field

import bpy
import numpy as np

from ..core import Motion, Skeleton
from ..core.motion import constant_channel
from ..core import transforms as tf
from ..core.transforms import QuatWXYZ, Vector3
from ..core.errors import InputError
from . import compat
from .compat import Container
from .armature import no_action_message, require_armature, skeleton_from_armature
from .channels import CHANNEL_SIZES, CONSTANT, LINEAR, ChannelValues, bone_name_from_path, rotation_prop

_GRID_TOL = 1e-4  # frames: keys closer than this to a grid point are on it


def effective_fps(scene: bpy.types.Scene) -> float:
    """The scene's frame rate (``fps / fps_base``); not positive and finite is an InputError."""
    fps = scene.render.fps / scene.render.fps_base
    if not np.isfinite(fps) or fps <= 0:
        raise InputError(f"scene {scene.name!r} has a frame rate of {fps:g} fps: it must be positive")
    return float(fps)


@dataclass(frozen=True)
class ActionRef:
    """An action to read, the armature whose rest pose plays it, and its rate if it came from elsewhere."""
    action: bpy.types.Action | None             # None: the armature's own action
    owner: bpy.types.Object | None = None       # None: found from the action's users and slots
    fps: float | None = None                    # None: the scene's


@dataclass
class ActionRead:
    """A motion read from an action, and what it takes to write one back."""
    motion: Motion
    action: bpy.types.Action
    frames: np.ndarray                  # Blender frame of every motion frame
    rotation_modes: dict[str, str]      # bone name -> rotation mode
    warnings: list[str] = field(default_factory=list)

    @property
    def frame_start(self) -> float:
        return float(self.frames[0])

    @property
    def frame_end(self) -> float:
        return float(self.frames[-1])

    @property
    def frame_step(self) -> float:
        return float(self.frames[1] - self.frames[0]) if len(self.frames) > 1 else 1.0


NO_KEYS = np.empty((0, 2), np.float32)      # a curve's keys before they are read and once released


@dataclass
class _Curve:
    fcurve: bpy.types.FCurve
    bone: str
    prop: str
    index: int
    co: np.ndarray = field(default_factory=lambda: NO_KEYS)   # (K, 2) float32 frames, values, as stored
    shared: bool = False                # keyed on exactly the same frames as every other curve
    interpolation: str | None = None    # 'LINEAR', 'CONSTANT' (every key) or 'OTHER', once read


@dataclass
class ActionSource:
    """An action opened for reading: its bone F-curves (keys read once), before sampling."""
    obj: bpy.types.Object
    action: bpy.types.Action
    skeleton: Skeleton
    fps: float
    curves: list[_Curve]
    modes: dict[str, str]               # bone name -> rotation mode
    warnings: list[str]

    def grid(self, frame_range: tuple[float, float] | None = None) -> np.ndarray:
        """The Blender frames to sample (see ``_sample_grid``)."""
        return _sample_grid(self.curves, frame_range, self.action)

    def key_range(self) -> tuple:
        """(first, last) Blender frames of the keys read: where the action's data starts and ends."""
        keyed = [c.co[:, 0] for c in self.curves if len(c.co)]
        return float(min(k[0] for k in keyed)), float(max(k[-1] for k in keyed))

    def grid_fps(self, grid: np.ndarray) -> float:
        """Samples per second on ``grid`` (the scene's fps over the grid's step)."""
        return self.fps / grid_step(grid)

    def sample(self, grid: np.ndarray, motion_fps: float,
               joints: Iterable[int] | None = None) -> tuple[Motion, dict[str, set[str]]]:
        """(Motion, animated) at Blender frames ``grid``; ``joints`` limits it to those ids.

        ``animated`` maps every bone sampled to its animated channel kinds
        ('rotation', 'location', 'scale').

        A subset keeps every joint's armature-space rest (a joint whose parent is left
        out becomes a root at its rest), so FK is exact when each joint's ancestors are in.
        """
        skeleton = self.skeleton if joints is None else _sub_skeleton(self.skeleton, joints)
        rot, loc, scale, animated = _channels_on_grid(self.obj, skeleton, self.curves, grid, self.modes)
        return Motion(skeleton, motion_fps, rot, loc, scale), animated

    def evaluate(self, frames: np.ndarray, bones: Collection[str] | None = None) -> ChannelValues:
        """{bone: {data property: (N, k) values}}: every animated channel as played at ``frames``
        (of ``bones`` only, when given).

        The values are the channels' own (Euler angles, quaternion or axis-angle
        components as stored): no rotation is converted. Components without a curve
        hold the pose bone's value, as in playback.
        """
        by_bone = _curves_by_bone(self.curves, self.skeleton)
        samplers, out = [], {}
        for name in self.skeleton.names:
            if name not in by_bone or (bones is not None and name not in bones):
                continue
            arrays: dict[str, np.ndarray | None] = {"location": None, rotation_prop(self.modes[name]): None,
                                                    "scale": None}
            done = _sample_bone(self.obj.pose.bones[name], by_bone[name], frames, samplers, arrays)
            if done:
                out[name] = {p: a for p, a in arrays.items() if p in done}
        return out

    def release(self, keep: Collection[str] = ()) -> None:
        """Drop the keys read, but those of the bones ``keep`` (the source can then sample only those)."""
        for c in self.curves:
            if c.bone not in keep:
                c.co = NO_KEYS

    def read(self, grid: np.ndarray | None = None, joints: Iterable[int] | None = None) -> ActionRead:
        """The action sampled on ``grid`` (default: ``self.grid()``), for ``joints`` (default: all)."""
        grid = self.grid() if grid is None else grid
        motion, _ = self.sample(grid, self.grid_fps(grid), joints)
        return ActionRead(motion, self.action, grid, self.modes, list(self.warnings))


def read_keys(fcurve: bpy.types.FCurve) -> np.ndarray:
    """(K, 2) float64 keys (frame, value) of an F-curve."""
    return _read_co(fcurve).astype(np.float64)


def _read_co(fcurve: bpy.types.FCurve) -> np.ndarray:
    """(K, 2) float32 keys of an F-curve, as stored (one ``foreach_get``)."""
    kp = fcurve.keyframe_points
    n = len(kp)
    buf = np.empty(2 * n, np.float32)
    kp.foreach_get("co", buf)
    return buf.reshape(n, 2)


def find_action(name: str | None) -> bpy.types.Action | None:
    """The action called ``name``; None when no name is given (use the armature's own)."""
    if not name:
        return None
    action = bpy.data.actions.get(name)
    if action is None:      # a linked action by its full name, "Walk [lib.blend]" (a local one may be "Walk")
        action = next((a for a in bpy.data.actions if a.name_full == name), None)
    if action is None:
        raise InputError(f"no action named {name!r}")
    return action


def read_action(obj: bpy.types.Object, action: bpy.types.Action | None = None, scene: bpy.types.Scene | None = None,
                frame_range: tuple[float, float] | None = None, fps: float | None = None) -> ActionRead:
    """Read ``action`` (default: the armature's own) as seen by armature ``obj``.

    ``fps`` overrides the scene's frame rate (for actions imported from elsewhere).
    """
    src = open_action(obj, action, scene, fps)
    return src.read(src.grid(frame_range))


def grid_step(grid: np.ndarray) -> float:
    """Blender frames between samples of a grid (1 for a single sample)."""
    return grid[1] - grid[0] if len(grid) > 1 else 1.0


def open_action(obj: bpy.types.Object, action: bpy.types.Action | None = None, scene: bpy.types.Scene | None = None,
                fps: float | None = None) -> ActionSource:
    """The checks and key reads of ``read_action``, before sampling (an ``ActionSource``)."""
    require_armature(obj)
    scene = scene or bpy.context.scene
    if action is None:
        ad = obj.animation_data
        action = ad.action if ad else None
        if action is None:      # NLA strips alone are not read: says so when the motion is there
            raise InputError(no_action_message(obj))
    container = compat.channels_for(obj, action)
    if container is None and compat.slot_for(obj, action) is None:
        raise InputError(f"action {action.name!r} has no slot for armature {obj.name!r}")
    if not compat.all_fcurves(action):
        raise InputError(f"action {action.name!r} is empty: it has no F-curves (no keys) to read")
    if container is None or not len(container.fcurves):
        # A slot for the armature that holds nothing yet (other slots have the curves): no keys, not no slot.
        slot = compat.slot_for(obj, action)
        raise InputError(f"action {action.name!r} has no F-curves (no keys) for armature {obj.name!r}: "
                         f"its slot {slot.identifier if slot is not None else ''!r} holds none")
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
    return ActionSource(obj, action, skeleton, fps, curves, modes, warnings)


def _sub_skeleton(skeleton: Skeleton, joints: Iterable[int]) -> Skeleton:
    """The joints ``joints`` (ids) of ``skeleton``, in order, each keeping its rest in armature space."""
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
    return Skeleton(tuple(skeleton.names[j] for j in ids), np.array(parents), np.array(rest),
                    inherit_rotation=skeleton.inherit_rotation[ids], inherit_scale=tuple(skeleton.inherit_scale[j] for j in ids),
                    local_location=skeleton.local_location[ids], connected=skeleton.connected[ids])


def _bone_curves(obj: bpy.types.Object, action: bpy.types.Action, container: Container, skeleton: Skeleton,
                 warnings: list[str]) -> list[_Curve]:
    """The bone F-curves to read, with their keys read and checked; what is skipped goes to ``warnings``."""
    curves = _select_bone_curves(obj, action, container, skeleton, warnings)
    _read_curve_keys(curves, action)
    modified = [c for c in curves if len(c.fcurve.modifiers)]
    if modified:
        warnings.append(f"{len(modified)} F-curve(s) of {action.name!r} have modifiers: they are evaluated in the "
                        "key range only; bake the action first to keep their effect outside it")
    return curves


def _select_bone_curves(obj: bpy.types.Object, action: bpy.types.Action, container: Container,
                        skeleton: Skeleton, warnings: list[str]) -> list[_Curve]:
    """The unmuted, non-empty F-curves of known channels of the skeleton's bones (keys not read yet).

    Curves of missing bones, muted curves and object-level channels are warned about;
    none left is an InputError.
    """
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
        warnings.append(f"action {action.name!r} also animates the object itself ({', '.join(sorted(object_level))}): "
                        "only the bone channels are read as the pose")
    if not curves:
        raise InputError(f"action {action.name!r} animates none of the bones of {obj.name!r}")
    return curves


def _read_curve_keys(curves: list[_Curve], action: bpy.types.Action) -> None:
    """Fill every curve's ``co`` (a NaN or infinite key is an InputError) and mark them ``shared``
    when all are keyed on exactly the same frames."""
    for c in curves:
        c.co = checked_keys(c.fcurve, action)
    if not any(len(c.co) for c in curves):
        raise InputError(f"action {action.name!r} has no keys on the bones of the armature (only F-curve "
                         "modifiers): bake the action first")
    first = curves[0].co[:, 0]
    if all(len(c.co) == len(first) and np.array_equal(c.co[:, 0], first) for c in curves):
        for c in curves:
            c.shared = True


def checked_keys(fcurve: bpy.types.FCurve, action: bpy.types.Action) -> np.ndarray:
    """(K, 2) float32 keys of ``fcurve`` of ``action``; a NaN or infinite key, or keys out of order, is an
    InputError (Blender's evaluation assumes sorted finite keys)."""
    co = _read_co(fcurve)
    if not np.isfinite(co).all():
        k = int(np.flatnonzero(~np.isfinite(co).all(axis=1))[0])
        raise InputError(f"action {action.name!r}: F-curve {fcurve.data_path}[{fcurve.array_index}] has a NaN or "
                         f"infinite key (key {k})")
    back = np.flatnonzero(np.diff(co[:, 0]) < 0)
    if len(back):   # Blender sorts keys when they are edited; a script may leave them out of order
        k = int(back[0]) + 1
        raise InputError(f"action {action.name!r}: F-curve {fcurve.data_path}[{fcurve.array_index}] has keys out of "
                         f"order (key {k} at frame {co[k, 0]:g} comes after frame {co[k - 1, 0]:g}): "
                         "move a key in the Graph Editor (or call FCurve.update()) to sort them")
    return co


def _unreproduced_effects(obj: bpy.types.Object) -> list[str]:
    """Warnings for what changes the pose but is not in the action."""
    out = []
    constrained = [pb.name for pb in obj.pose.bones if any(not c.mute and c.influence > 0 for c in pb.constraints)]
    if constrained:
        out.append(f"bones of {obj.name!r} have constraints ({', '.join(constrained[:5])}"
                   f"{', ...' if len(constrained) > 5 else ''}): the result follows the keys, not the constrained "
                   "pose; bake the action (Pose > Animation > Bake Action) to include them")
    ad = obj.animation_data
    if ad is not None:
        driven = sorted({b for b in (bone_name_from_path(d.data_path)[0] for d in ad.drivers) if b is not None})
        if driven:
            out.append(f"bones of {obj.name!r} are driven ({', '.join(driven[:5])}): drivers are not applied; "
                       "bake the action to include them")
        if any(not t.mute and len(t.strips) for t in ad.nla_tracks):
            out.append(f"{obj.name!r} has NLA strips: only the action itself is read, not the NLA mix")
    return out


def _sample_grid(curves: list[_Curve], frame_range: tuple[float, float] | None,
                 action: bpy.types.Action) -> np.ndarray:
    """Blender frames at which to sample: the shared key grid, or every frame of the range."""
    if frame_range is not None:
        a, b = float(frame_range[0]), float(frame_range[1])
        if not b >= a:
            raise InputError(f"frame range {a:g}..{b:g} is empty")
        return a + np.arange(int(np.floor(b - a + _GRID_TOL)) + 1)
    first32 = curves[0].co[:, 0]
    shared = all(c.shared for c in curves)      # every curve keyed on the same frames (_bone_curves)
    if shared and len(first32) > 1:
        first = first32.astype(np.float64)
        steps = np.diff(first)
        if steps.max() - steps.min() < _GRID_TOL and steps[0] <= 1.0 + _GRID_TOL:
            # Every curve keyed on one uniform grid no coarser than the scene's frames.
            return first[0] + np.arange(len(first)) * (first[-1] - first[0]) / (len(first) - 1)
    # The keys are the data, a manual frame range (``use_frame_range``) is playback: the grid spans
    # the keys whatever that range says, so an edit never drops the keys outside it.
    lo = min(float(c.co[0, 0]) for c in curves if len(c.co))
    hi = max(float(c.co[-1, 0]) for c in curves if len(c.co))
    lo, hi = np.floor(lo + _GRID_TOL), np.ceil(hi - _GRID_TOL)
    return lo + np.arange(int(hi - lo) + 1)


def read_interpolation(fcurve: bpy.types.FCurve) -> np.ndarray:
    """Each key's interpolation enum value (uint8: Blender's raw storage, read 4x faster than int32)."""
    kp = fcurve.keyframe_points
    out = np.empty(len(kp), np.uint8)
    kp.foreach_get("interpolation", out)
    return out


_ON_KEY_TOL = 1e-8  # frames: a sample this close to a key is on it (k / fps times carry rounding errors)


def _snap_to_keys(x: np.ndarray, xp: np.ndarray) -> np.ndarray:
    """``x`` with every sample within _ON_KEY_TOL of a key of ``xp`` (sorted) moved onto it."""
    hi = np.clip(np.searchsorted(xp, x), 0, len(xp) - 1)
    for k in (np.maximum(hi - 1, 0), hi):
        x = np.where(np.abs(xp[k] - x) <= _ON_KEY_TOL, xp[k], x)
    return x


class _LinearSampler:
    """``np.interp(grid, frames, values)`` for every curve keyed on ``frames``.

    Bit for bit np.interp's numbers, except that a sample within _ON_KEY_TOL of a key
    takes the key's value. The segment search and the offsets into segments are
    shared, so each curve only gathers the keys around each sample (np.interp would
    convert all its keys to float64 and search again). When every sample is on a
    key, the values are the keys' whatever the interpolation (``all_on_keys``).
    """

    def __init__(self, frames32: np.ndarray, grid: np.ndarray, shared: bool = False) -> None:
        self.frames32 = frames32
        self.shared = shared            # the frames every curve of the action is keyed on
        xp = frames32.astype(np.float64)
        x = np.asarray(grid, np.float64)
        n = len(xp)
        self.usable = n >= 2 and bool(np.all(xp[1:] > xp[:-1]))
        if not self.usable:
            return
        self.size = len(x)
        x = _snap_to_keys(x, xp)
        self.nan = np.isnan(x)
        j = np.searchsorted(xp, x, side="right") - 1        # xp[j] <= x < xp[j+1]
        self.left = (x < xp[0]) & ~self.nan
        self.right = (x > xp[-1]) & ~self.nan
        jc = np.clip(j, 0, n - 1)
        self.on_key = ~(self.left | self.right | self.nan) & ((j == n - 1) | (xp[jc] == x))
        self.key = jc[self.on_key]
        inside = ~(self.left | self.right | self.nan | self.on_key)
        self.inside = inside
        self.j = j[inside]
        self.dx = x[inside] - xp[self.j]
        self.span = xp[self.j + 1] - xp[self.j]
        self.all_on_keys = bool(self.on_key.all())     # e.g. 24 to 12 fps: every other key
        self.all_inside = bool(inside.all())            # e.g. 120.00048 fps mocap to 30 fps

    def on_keys(self, values32: np.ndarray) -> np.ndarray:
        """The values at the samples when every sample is on a key, whatever the interpolation
        (a curve passes through its keys)."""
        return values32[self.key].astype(np.float64)

    def matches(self, frames32: np.ndarray) -> bool:
        """Is this sampler for curves keyed on exactly ``frames32``?"""
        return len(frames32) == len(self.frames32) and np.array_equal(frames32, self.frames32)

    def __call__(self, values32: np.ndarray) -> np.ndarray:
        if self.all_on_keys:
            return self.on_keys(values32)
        y0 = values32[self.j].astype(np.float64)
        y1 = values32[self.j + 1].astype(np.float64)
        between = (y1 - y0) / self.span * self.dx + y0
        if self.all_inside:
            return between
        out = np.empty(self.size)
        out[self.nan] = np.nan
        out[self.left] = values32[0]
        out[self.right] = values32[-1]
        out[self.on_key] = values32[self.key]
        out[self.inside] = between
        return out


def _curve_on_grid(c: _Curve, grid: np.ndarray, samplers: list[_LinearSampler] | None = None) -> np.ndarray:
    fc, co = c.fcurve, c.co
    if len(fc.modifiers) == 0 and len(co):
        if len(co) == len(grid) and np.abs(co[:, 0] - grid).max() < 1e-6:
            return co[:, 1].astype(np.float64)
        sampler = _sampler_for(samplers, c, grid)
        if sampler is not None and sampler.all_on_keys:
            return sampler.on_keys(co[:, 1])        # no interpolation to read
        if c.interpolation is None:     # read once: a source sampled again (between frames) reuses it
            interp = read_interpolation(fc)
            c.interpolation = "LINEAR" if np.all(interp[:-1] == LINEAR) else \
                "CONSTANT" if np.all(interp[:-1] == CONSTANT) else "OTHER"
        if fc.extrapolation == "CONSTANT":
            if c.interpolation == "LINEAR":
                if sampler is not None:
                    return sampler(co[:, 1])
                return np.interp(grid, co[:, 0].astype(np.float64), co[:, 1].astype(np.float64))
            if c.interpolation == "CONSTANT":
                frames = co[:, 0].astype(np.float64)
                idx = np.clip(np.searchsorted(frames, grid + 1e-6, side="right") - 1, 0, len(co) - 1)
                return co[idx, 1].astype(np.float64)
    # Bezier, easing, modifiers, extrapolation: let Blender evaluate what it plays.
    evaluate = fc.evaluate
    return np.fromiter((evaluate(f) for f in grid.tolist()), np.float64, len(grid))


def sample_fcurve(fcurve: bpy.types.FCurve, keys: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """(N,) float64 values of any F-curve as Blender plays it at ``frames`` (``keys``: its ``checked_keys``):
    numpy for LINEAR/CONSTANT keys, ``FCurve.evaluate`` for the rest (Bezier, easing, modifiers,
    extrapolation), as the bone channels are sampled."""
    return _curve_on_grid(_Curve(fcurve, "", "", fcurve.array_index, keys), np.asarray(frames, np.float64))


def _sampler_for(samplers: list[_LinearSampler] | None, curve: _Curve, grid: np.ndarray) -> _LinearSampler | None:
    """A shared _LinearSampler for curves keyed on ``curve``'s frames (None: use np.interp)."""
    if samplers is None:
        return None
    frames32 = curve.co[:, 0]
    for s in samplers:
        if (curve.shared and s.shared) or s.matches(frames32):
            return s if s.usable else None
    if len(samplers) >= 4:          # many different key grids: not worth caching
        return None
    s = _LinearSampler(frames32.copy(), grid, curve.shared)
    samplers.append(s)
    return s if s.usable else None


def _channels_on_grid(obj: bpy.types.Object, skeleton: Skeleton, curves: list[_Curve], grid: np.ndarray,
                      modes: dict[str, str]) -> tuple[QuatWXYZ, Vector3, Vector3, dict[str, set[str]]]:
    """(frames, joints, k) rotation, location and scale arrays sampled on ``grid``.

    Channels without curves hold the pose bone's value: the (frames, joints, 3) arrays
    start as one block copy of those values and only animated channels are then
    written, one column per curve. Where no joint of ``skeleton`` has a location (or
    scale) curve, that array is a ``constant_channel`` and takes no memory.
    """
    n, j = len(grid), skeleton.n_joints
    by_bone = _curves_by_bone(curves, skeleton)
    pbs = [obj.pose.bones[name] for name in skeleton.names]
    keyed = {c.prop for cs in by_bone.values() for c in cs}
    loc = _pose_values(pbs, "location", n, dense="location" in keyed)
    scale = _pose_values(pbs, "scale", n, dense="scale" in keyed)
    rot = np.empty((n, j, 4))
    animated = {}
    samplers = []
    for jid, name in enumerate(skeleton.names):
        pb = pbs[jid]
        mode = modes[name]
        rprop = rotation_prop(mode)
        values = {"location": loc[:, jid], rprop: None, "scale": scale[:, jid]}
        done = _sample_bone(pb, by_bone.get(name, []), grid, samplers, values)
        animated[name] = {"rotation" if p == rprop else p for p in done}
        r = values[rprop]
        if r is None:                    # not animated: the bone's own rotation, every frame
            r = np.broadcast_to(np.array(getattr(pb, rprop), np.float64), (n, CHANNEL_SIZES[rprop]))
        rot[:, jid] = played_rotation(r, mode)
    return rot, loc, scale, animated


def _curves_by_bone(curves: list[_Curve], skeleton: Skeleton) -> dict[str, list[_Curve]]:
    by_bone = {}
    for c in curves:
        if c.bone in skeleton:
            by_bone.setdefault(c.bone, []).append(c)
    return by_bone


def _sample_bone(pose_bone: bpy.types.PoseBone, curves: list[_Curve], grid: np.ndarray,
                 samplers: list[_LinearSampler] | None, arrays: dict[str, np.ndarray | None]) -> set[str]:
    """Sample one bone's ``curves`` on ``grid`` into ``arrays`` {data property: (N, k) array or None}.

    A property whose array is None gets a new one, holding the pose bone's value in
    the components without a curve (as in playback). Curves of properties not in
    ``arrays`` (another rotation mode's: warned about on opening) are skipped.
    Returns the properties sampled.
    """
    done = set()
    for c in curves:
        if c.prop not in arrays or c.index >= CHANNEL_SIZES[c.prop]:
            continue
        array = arrays[c.prop]
        if array is None:
            array = arrays[c.prop] = np.empty((len(grid), CHANNEL_SIZES[c.prop]))
            array[...] = np.array(getattr(pose_bone, c.prop), np.float64)
        array[:, c.index] = _curve_on_grid(c, grid, samplers)
        done.add(c.prop)
    return done


def _pose_values(pose_bones: Sequence[bpy.types.PoseBone], prop: str, n_frames: int, dense: bool) -> Vector3:
    """(frames, joints, 3) of each pose bone's current ``prop``: writable if ``dense``, else constant."""
    values = np.array([tuple(getattr(pb, prop)) for pb in pose_bones], np.float64).reshape(-1, 3)
    if not dense:
        return constant_channel(values, n_frames)
    out = np.empty((n_frames,) + values.shape)
    out[...] = values
    return out


def motion_from_values(obj: bpy.types.Object, skeleton: Skeleton, values: dict, rows: np.ndarray,
                       modes: dict, fps: float) -> Motion:
    """A Motion of the channel values ``values`` ({bone: {data property: (N, k)}}, as written) at
    ``rows``; channels without values hold the pose bone's own, as in playback."""
    n = len(rows)
    rot = np.empty((n, skeleton.n_joints, 4))
    loc = np.empty((n, skeleton.n_joints, 3))
    scale = np.empty((n, skeleton.n_joints, 3))
    for j, name in enumerate(skeleton.names):
        pb, mode, given = obj.pose.bones[name], modes[name], values.get(name, {})
        rprop = rotation_prop(mode)
        r = given[rprop][rows] if rprop in given else np.broadcast_to(np.array(getattr(pb, rprop)), (n, CHANNEL_SIZES[rprop]))
        rot[:, j] = played_rotation(np.asarray(r, np.float64), mode)
        loc[:, j] = given["location"][rows] if "location" in given else np.array(pb.location)
        scale[:, j] = given["scale"][rows] if "scale" in given else np.array(pb.scale)
    return Motion(skeleton, fps, rot, loc, scale)


def played_rotation(values: np.ndarray, mode: str) -> QuatWXYZ:
    """(N, 4) the rotations Blender plays for channel values (N, k) of rotation ``mode``."""
    if mode == "QUATERNION":
        norm = np.linalg.norm(values, axis=-1, keepdims=True)
        # Blender normalises at evaluation; a zero quaternion plays as the identity.
        return np.where(norm > 0, values / np.where(norm > 0, norm, 1.0), np.array([1.0, 0, 0, 0]))
    if mode == "AXIS_ANGLE":
        return tf.axis_angle_to_quat(values)
    return tf.euler_to_quat(values, mode)

