"""Motions and channel values to new actions, in bulk (``keyframe_points.add`` + ``foreach_set``).

Every writer makes a new action (or a copy of the source) and assigns it; the
object's previous action is kept so that it survives saving: the user's own with a fake
user, an earlier result of the add-on (marked by ``mark_result``) in a muted NLA track
named "[Action Stash]", as Blender's Action editor stashes the action it replaces, so a
fake user on a result is always the user's. A write that fails half-way leaves nothing
behind (``undo_on_failure``).
"""
from __future__ import annotations

import contextlib
import re
from collections.abc import Collection, Iterator, Mapping, Sequence

import bpy
import numpy as np
import numpy.typing as npt

from ..core import Motion, Skeleton
from ..core import transforms as tf
from ..core.transforms import QuatWXYZ
from . import compat
from .channels import LINEAR, ROTATION_PROPS, ChannelValues, bone_name_from_path, rotation_prop
from .compat import Container
from .read import ActionRead, ActionSource


def channel_values(quats: QuatWXYZ, mode: str, previous: np.ndarray | None = None) -> np.ndarray:
    """Quaternions (N, 4) (w, x, y, z) of one joint as the key values of its rotation mode.

    ``previous``: the key values before the first frame, for the result to follow on
    from (a quaternion in QUATERNION mode, Euler angles in an Euler mode; unused for
    AXIS_ANGLE).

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
    ref = None if previous is None else np.asarray(previous, np.float64)[None]
    return tf.quat_to_euler_compatible_many(np.asarray(quats, np.float64)[:, None], mode, ref)[:, 0]


def write_fcurve(container: Container, data_path: str, index: int, group: str, frames: npt.ArrayLike,
                 values: npt.ArrayLike) -> bpy.types.FCurve:
    """One F-curve with LINEAR keys at ``frames``, written in bulk."""
    return KeyWriter(frames).write(container, data_path, index, group, values)


class KeyWriter:
    """Writes LINEAR F-curves keyed on one frame grid, reusing its buffers curve after curve.

    ``co`` is a float32 buffer with the frames filled in once (float32 is what Blender
    stores: a float64 buffer costs a conversion on every write).
    """

    def __init__(self, frames: npt.ArrayLike) -> None:
        frames = np.asarray(frames)
        self.n = len(frames)
        self.co = np.empty(2 * self.n, np.float32)
        self.co[0::2] = frames
        self.interpolation = np.full(self.n, LINEAR, np.uint8)   # raw storage type: 4x faster than int32

    def write(self, container: Container, data_path: str, index: int, group: str,
              values: npt.ArrayLike) -> bpy.types.FCurve:
        """A new F-curve ``data_path[index]`` in ``group`` keyed with ``values`` on the grid."""
        fc = compat.new_fcurve(container, data_path, index, group)
        kp = fc.keyframe_points
        kp.add(self.n)
        self.co[1::2] = values
        kp.foreach_set("co", self.co)
        kp.foreach_set("interpolation", self.interpolation)
        return fc


def joint_channel_arrays(motion: Motion, jid: int, mode: str, props: Collection[str],
                         rotation: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """{data property: (N, k) values} for one joint's channels in ``props``.

    ``rotation``: the joint's rotation key values when already computed (rotation_values).
    """
    out = {}
    if "location" in props:
        out["location"] = motion.locations[:, jid]
    if "rotation" in props:
        out[rotation_prop(mode)] = channel_values(motion.rotations[:, jid], mode) if rotation is None else rotation
    if "scale" in props:
        out["scale"] = motion.scales[:, jid]
    return out


_BATCH = 1 << 17    # joint-frames converted at once (bounds the temporaries of long takes)


def rotation_values(motion: Motion, modes: Mapping[int, str]) -> dict[int, np.ndarray]:
    """{joint id: (N, k) key values} of the rotation channels, for the joints in ``modes``.

    ``modes`` maps joint ids to rotation modes. Euler joints of one mode are converted
    together (``channel_values`` joint by joint gives the same numbers, slower).
    """
    by_mode = {}
    out = {}
    for j, mode in modes.items():
        by_mode.setdefault(mode, []).append(j)
    n = max(1, motion.n_frames)
    for mode, joints in by_mode.items():
        if mode in ROTATION_PROPS:
            for j in joints:
                out[j] = channel_values(motion.rotations[:, j], mode)
            continue
        step = max(1, _BATCH // n)
        for a in range(0, len(joints), step):
            part = joints[a:a + step]
            e = tf.quat_to_euler_compatible_many(motion.rotations[:, part], mode)
            for k, j in enumerate(part):
                out[j] = e[:, k]
    return out


def write_joint_channels(container: Container, pose_bone: bpy.types.PoseBone, arrays: Mapping[str, np.ndarray],
                         frames: npt.ArrayLike, writer: KeyWriter | None = None) -> None:
    """One LINEAR F-curve per component of each of ``arrays`` {data property: (N, k) values}."""
    writer = writer or KeyWriter(frames)
    for prop, values in arrays.items():
        path = pose_bone.path_from_id(prop)
        for i in range(values.shape[1]):
            writer.write(container, path, i, pose_bone.name, values[:, i])


def default_channels(skeleton: Skeleton) -> dict[str, set[str]]:
    """Every channel of every bone, except location on connected bones (Blender ignores it)."""
    return {name: ({"rotation", "scale"} if skeleton.connected[j] else {"location", "rotation", "scale"})
            for j, name in enumerate(skeleton.names)}


RESULT_KEY = "motion_toolkit_result"     # custom property of actions the add-on made: the edit's name
SOURCE_KEY = "motion_toolkit_source"     # ... and the name of the user's action it was made from
# ... and the result's own name when it was marked. Custom properties are copied with the action
# (the Action editor's duplicate button, action.copy()) but a copy has another name: a marker that
# does not name its action is on the user's copy (or a result the user renamed), which is the user's.
RESULT_NAME_KEY = "motion_toolkit_result_name"
STEM_KEY = "motion_toolkit_stem"         # ... and what names made from it start with (``result_name``)
STASH_TRACK = "[Action Stash]"           # Blender's own name for the NLA track of a stashed action
_NUMBERED = re.compile(r"\.\d{3,}$")


def is_result(action: bpy.types.Action | None) -> bool:
    """Whether ``action`` is a result of the add-on (``mark_result``), not a copy or rename of one."""
    return action is not None and bool(action.get(RESULT_KEY)) and action.get(RESULT_NAME_KEY) == action.name


def mark_result(action: bpy.types.Action, edit: str, sources: Sequence[bpy.types.Action]) -> None:
    """Mark ``action`` as made by ``edit`` from ``sources`` (the first: the user's action at the start
    of a chain).

    Call it once the action has its final name: the marker records that name. Its stem, what the
    names of results made from it start with: a join of clips (Walk+Wave, Walk>Wave) is its own stem,
    the result of one clip has its source's (Walk_x2 and Walk_x2_frozen: Walk).
    """
    action[RESULT_KEY] = edit
    action[RESULT_NAME_KEY] = action.name
    if sources:
        source = sources[0]
        action[SOURCE_KEY] = str(source.get(SOURCE_KEY) or source.name) if is_result(source) else source.name
        action[STEM_KEY] = _NUMBERED.sub("", action.name) if len(sources) > 1 else stem(source)


def stem(action: bpy.types.Action) -> str:
    """What the names of results made from ``action`` start with (``mark_result``): a user's action, its name."""
    if not is_result(action):
        return action.name
    return str(action.get(STEM_KEY) or action.get(SOURCE_KEY) or action.name)


def result_name(name: str, sources: Sequence[bpy.types.Action]) -> str:
    """``name`` made from the chain's first actions: each source that is itself a result is named by its
    stem (``mark_result``: Walk_30fps_frozen -> Walk_frozen, Walk+Wave_x2_frozen -> Walk+Wave_frozen,
    Walk_frozen>Wave -> Walk>Wave), so names say the clips and the last edit instead of every edit on
    the way. Blender numbers a name that is taken (Walk_frozen.001)."""
    for source in sources:
        if is_result(source) and source.name in name:
            name = name.replace(source.name, stem(source), 1)
    first = sources[0] if sources else None
    # A user's action named like a result (a copy, Walk_frozen): its repeated suffix is dropped.
    return unstacked_name(first.name, name) if first is not None and not is_result(first) else name


def unstacked_name(source_name: str, name: str) -> str:
    """``name`` without a suffix repeated from ``source_name`` (Walk_frozen + _frozen -> Walk_frozen).

    Blender then numbers it (Walk_frozen.001) if the name is taken.
    """
    if not name.startswith(source_name) or name == source_name:
        return name
    tail = name[len(source_name):]
    base = _NUMBERED.sub("", source_name)
    return base if base.endswith(tail) else name


def is_stash_track(track: bpy.types.NlaTrack) -> bool:
    """A muted NLA track named as Blender names its stash tracks ("[Action Stash]", ".001", ...):
    it plays nothing, it only keeps its actions in the file."""
    return track.mute and track.name.startswith(STASH_TRACK)


def stash_strips() -> Iterator[tuple[bpy.types.AnimData, bpy.types.NlaTrack, bpy.types.NlaStrip]]:
    """(animation data, track, strip) of every strip in the stash tracks of the file's objects."""
    for ob in bpy.data.objects:
        ad = ob.animation_data
        for track in (ad.nla_tracks if ad is not None else ()):
            if is_stash_track(track):
                yield from ((ad, track, strip) for strip in track.strips)


def unused_results() -> list[bpy.types.Action]:
    """The add-on's results nobody uses and the user did not protect: no fake user, not linked,
    and no user but stash tracks. A copy or rename of a result is the user's (``is_result``)."""
    held: dict[bpy.types.Action, int] = {}
    for _ad, _track, strip in stash_strips():
        if strip.action is not None:
            held[strip.action] = held.get(strip.action, 0) + 1
    return [a for a in bpy.data.actions if is_result(a) and not a.use_fake_user and a.library is None
            and a.users <= held.get(a, 0)]


def remove_results(actions: Collection[bpy.types.Action]) -> list[str]:
    """Delete ``actions`` with their stash strips (and stash tracks left empty); their names."""
    names = []
    for action in actions:
        for ad, track, strip in [s for s in stash_strips() if s[2].action == action]:
            track.strips.remove(strip)
            if not len(track.strips):
                ad.nla_tracks.remove(track)
        names.append(action.name)
        bpy.data.actions.remove(action)
    return names


def stash_action(obj: bpy.types.Object, action: bpy.types.Action) -> bpy.types.NlaTrack:
    """Keep ``action`` in a new muted "[Action Stash]" NLA track of ``obj``, as the Action editor does
    with an action it replaces: it survives saving, plays nothing, and shows in the NLA editor."""
    tracks = obj.animation_data.nla_tracks
    taken = {t.name for t in tracks}
    track = tracks.new()
    # Numbered as Blender numbers its stash tracks ([Action Stash].001, ...): RNA does not make it unique.
    track.name = next(n for n in (STASH_TRACK, *(f"{STASH_TRACK}.{k:03d}" for k in range(1, len(taken) + 2)))
                      if n not in taken)
    track.mute = True
    track.select = False
    strip = track.strips.new(action.name, int(np.floor(action.frame_range[0])), action)
    strip.select = False
    return track


def where_kept(obj: bpy.types.Object, action: bpy.types.Action | None) -> str:
    """Where ``action`` (the object's action before an edit) is kept now, for the report; "" if it
    is not in a stash track of ``obj``."""
    ad = obj.animation_data
    if action is None or ad is None:
        return ""
    tracks = [t.name for t in ad.nla_tracks if is_stash_track(t) and any(s.action == action for s in t.strips)]
    return f"{action.name} kept in the NLA track {tracks[-1]!r} of {obj.name}" if tracks else ""


def protect_current_action(obj: bpy.types.Object) -> None:
    """Keep the object's current action if reassigning would orphan it: the user's own with a
    fake user, a result of the add-on in a stash track (``stash_action``)."""
    ad = obj.animation_data
    action = ad.action if ad is not None else None
    # A linked action stays in its library file: it is not the open file's to protect (or change).
    if action is None or action.users > 1 or action.use_fake_user or action.library is not None:
        return
    if is_result(action):
        stash_action(obj, action)
    else:
        action.use_fake_user = True


@contextlib.contextmanager
def undo_on_failure(obj: bpy.types.Object) -> Iterator[None]:
    """If the block raises, delete the actions and NLA tracks it made and give ``obj`` back its action.

    So a failed edit never leaves a half-written action assigned. (An object whose new action would
    not stick, linked or in NLA tweak mode, is refused before the edit reads anything: ``Edit.steps``.)
    """
    ad = obj.animation_data
    previous = ad.action if ad else None
    slot_id = compat.slot_identifier(obj)
    fake = previous.use_fake_user if previous is not None else None
    before = set(bpy.data.actions)
    tracks = {t.as_pointer() for t in ad.nla_tracks} if ad is not None else set()
    try:
        yield
    except BaseException:
        for action in set(bpy.data.actions) - before:
            bpy.data.actions.remove(action)
        _remove_tracks_but(obj, tracks)     # a stash of the previous action
        if previous is not None:
            compat.assign_action(obj, previous, slot_id)
            previous.use_fake_user = fake
        elif obj.animation_data is not None:
            obj.animation_data.action = None
        raise


def _remove_tracks_but(obj: bpy.types.Object, kept: Collection[int]) -> None:
    """Remove the object's NLA tracks whose pointers are not in ``kept``."""
    ad = obj.animation_data
    if ad is None:
        return
    for track in [t for t in ad.nla_tracks if t.as_pointer() not in kept]:
        ad.nla_tracks.remove(track)


def write_action(obj: bpy.types.Object, motion: Motion, name: str, frames: npt.ArrayLike,
                 channels: Mapping[str, Collection[str]] | None = None,
                 rotation_modes: Mapping[str, str] | None = None) -> bpy.types.Action:
    """Write ``motion`` to a new action assigned to ``obj``; returns the action.

    ``frames`` are the Blender frames of the motion's frames; ``channels`` maps bone
    names to the channel kinds to key (default: all). The source action is untouched
    (and kept with a fake user if it would otherwise be orphaned).
    """
    frames = np.asarray(frames, np.float64)
    if len(frames) != motion.n_frames:
        raise ValueError(f"{len(frames)} frames given for a motion of {motion.n_frames}")
    return write_channels(obj, name, frames, motion_channel_values(obj, motion, channels, rotation_modes))


def motion_channel_values(obj: bpy.types.Object, motion: Motion, channels: Mapping[str, Collection[str]] | None = None,
                          rotation_modes: Mapping[str, str] | None = None) -> ChannelValues:
    """{bone: {data property: (N, k) key values}}: what ``write_action`` keys for ``motion`` (same arguments)."""
    channels = channels or default_channels(motion.skeleton)
    modes = {}
    for jid, bone in enumerate(motion.skeleton.names):
        if "rotation" in (channels.get(bone) or ()):
            modes[jid] = (rotation_modes or {}).get(bone, obj.pose.bones[bone].rotation_mode)
    rotations = rotation_values(motion, modes)
    values = {}
    for jid, bone in enumerate(motion.skeleton.names):
        props = channels.get(bone)
        if props:
            mode = (rotation_modes or {}).get(bone) or obj.pose.bones[bone].rotation_mode
            values[bone] = joint_channel_arrays(motion, jid, mode, props, rotations.get(jid))
    return values


def write_channels(obj: bpy.types.Object, name: str, frames: npt.ArrayLike, values: ChannelValues) -> bpy.types.Action:
    """A new action assigned to ``obj`` with LINEAR keys at ``frames``; returns it.

    ``values`` {bone: {data property: (N, k) key values}}. The object's current action is
    kept (with a fake user if it would otherwise be orphaned); on failure nothing is left.
    """
    with undo_on_failure(obj):
        protect_current_action(obj)
        action, container = compat.new_action_for(obj, name)
        writer = KeyWriter(frames)
        for bone, arrays in values.items():
            write_joint_channels(container, obj.pose.bones[bone], arrays, frames, writer)
        return action


def copy_action_for(obj: bpy.types.Object, source: bpy.types.Action, name: str) -> tuple[bpy.types.Action, Container]:
    """A copy of ``source`` assigned to ``obj`` (same slot), and its container."""
    slot_id = None
    if compat.HAS_SLOTS:
        slot = compat.slot_for(obj, source)
        slot_id = slot.identifier if slot is not None else None
    protect_current_action(obj)
    action = source.copy()
    action.name = name
    action.use_fake_user = False
    for key in (RESULT_KEY, SOURCE_KEY, RESULT_NAME_KEY):      # the copy is marked again by its edit
        if key in action:
            del action[key]
    compat.assign_action(obj, action, slot_id)
    container = compat.channels_for(obj, action)
    return action, container


def remove_channel_curves(container: Container, bone: str, props: Collection[str]) -> None:
    """Remove the F-curves of ``bone`` for the given data properties."""
    doomed = []
    for fc in container.fcurves:
        b, p = bone_name_from_path(fc.data_path)
        if b == bone and p in props:
            doomed.append(fc)
    for fc in doomed:
        container.fcurves.remove(fc)


def rewrite_channels(obj: bpy.types.Object, source: bpy.types.Action, name: str, frames: npt.ArrayLike,
                     values: ChannelValues) -> bpy.types.Action:
    """Copy ``source`` and replace the curves of ``values`` ({bone: {data property: (N, k) key
    values}}) with LINEAR keys at ``frames``; every other curve stays bit-identical, and so do the
    action's own settings (its manual frame range among them). On failure nothing is left."""
    with undo_on_failure(obj):
        action, container = copy_action_for(obj, source, name)
        writer = KeyWriter(frames)
        for bone, arrays in values.items():
            remove_channel_curves(container, bone, set(arrays))
            write_joint_channels(container, obj.pose.bones[bone], arrays, frames, writer)
        return action


def rewrite_changed(obj: bpy.types.Object, read: ActionRead, out: Motion, name: str) -> bpy.types.Action:
    """Copy the source action and rewrite only the channels whose values changed.

    ``read.motion`` may hold only some of the armature's joints: the others are
    unchanged by definition and stay as the copy has them.
    """
    with undo_on_failure(obj):
        return _rewrite_changed(obj, read, out, name)


def _rewrite_changed(obj: bpy.types.Object, read: ActionRead, out: Motion, name: str) -> bpy.types.Action:
    action, container = copy_action_for(obj, read.action, name)
    changed = _changed_channels(read.motion, out)
    names = read.motion.skeleton.names
    rotations = rotation_values(out, {j: read.rotation_modes[names[j]] for j, kinds in changed.items()
                                      if "rotation" in kinds})
    writer = KeyWriter(read.frames) if changed else None
    for j, kinds in changed.items():
        bone, mode = names[j], read.rotation_modes[names[j]]
        remove_channel_curves(container, bone, {rotation_prop(mode) if k == "rotation" else k for k in kinds})
        arrays = joint_channel_arrays(out, j, mode, kinds, rotations.get(j))
        write_joint_channels(container, obj.pose.bones[bone], arrays, read.frames, writer)
    return action


def _changed_channels(src: Motion, out: Motion) -> dict[int, set[str]]:
    """{joint id: {'rotation', 'location', 'scale'}} of the channel kinds whose values differ.

    Location is left out on connected bones: Blender ignores it there.
    """
    same = {kind: _same_per_joint(getattr(src, attr), getattr(out, attr))
            for kind, attr in (("rotation", "rotations"), ("location", "locations"), ("scale", "scales"))}
    changed = {}
    for j in range(src.skeleton.n_joints):
        kinds = {kind for kind, flags in same.items() if not flags[j]}
        if src.skeleton.connected[j]:
            kinds.discard("location")
        if kinds:
            changed[j] = kinds
    return changed


def _same_per_joint(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per joint (axis 1): are all of its values equal (np.array_equal of a[:, j], b[:, j])?"""
    if a.shape != b.shape:
        return np.zeros(a.shape[1] if a.ndim > 1 else 0, bool)
    return np.all(a == b, axis=tuple(k for k in range(a.ndim) if k != 1))


# --------------------------------------------------------------------------- a run of rotation keys rewritten

def rotation_keys(src: ActionSource, frames: np.ndarray, rotations: Mapping[str, np.ndarray],
                  weight: np.ndarray) -> ChannelValues:
    """{bone: {rotation property: (N, k)}} keys at ``frames`` for bones given new (N, 4) ``rotations``
    over one run (where ``weight`` > 0): the source's own numbers as Blender plays them elsewhere
    (bit-identical at its keys), the rotations in each bone's mode inside, continuous at both ends
    (``splice_values``). A bone without curves plays its pose bone's value on every frame."""
    played = src.evaluate(frames, bones=set(rotations))
    out: ChannelValues = {}
    for bone, new in rotations.items():
        mode = src.modes[bone]
        prop = rotation_prop(mode)
        own = played.get(bone, {}).get(prop)
        if own is None:
            value = np.array(getattr(src.obj.pose.bones[bone], prop), np.float64)
            own = np.broadcast_to(value, (len(frames), len(value)))
        out[bone] = {prop: splice_values(np.asarray(own, np.float64), new, weight, mode)}
    return out


def splice_values(own: np.ndarray, rotations: np.ndarray, weight: np.ndarray, mode: str) -> np.ndarray:
    """Key values (N, k): ``own`` where ``weight`` is 0, ``rotations`` (N, 4) in ``mode`` where it is
    not (one run: the range and its blends), continuous with the key before the run.

    After the run ``own`` resumes as it is, unless the run ends on another branch (whole turns
    of an Euler angle or the other sign of a quaternion, after a spin inside the range): then
    it resumes on the run's branch, which plays the same, so Blender does not spin between.
    """
    on = np.flatnonzero(weight > 0)
    out = np.array(own)
    if not len(on):
        return out
    i0, i1 = int(on[0]), int(on[-1])
    previous = own[i0 - 1] if i0 > 0 and mode != "AXIS_ANGLE" else None
    out[i0:i1 + 1] = channel_values(rotations[i0:i1 + 1], mode, previous)
    if i1 + 1 < len(out) and mode != "AXIS_ANGLE":
        out[i1 + 1:] = _follow_on(own[i1 + 1:], rotations[i1 + 1:], out[i1], mode)
    return out


def _follow_on(own: np.ndarray, rotations: np.ndarray, last: np.ndarray, mode: str) -> np.ndarray:
    """``own`` (the key values after a rewritten run) on the branch of the run's ``last`` key values."""
    if mode == "QUATERNION":
        return -own if np.dot(own[0], last) < 0 else own
    turns = np.round((last - own[0]) / (2 * np.pi))
    if not turns.any():
        return own
    shifted = own + 2 * np.pi * turns
    if np.all(np.abs(shifted[0] - last) <= np.pi):
        return shifted
    return channel_values(rotations, mode, last)       # the other Euler solution: converted, continuously
