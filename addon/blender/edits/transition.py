"""Transition on Blender data: a new action playing clip A up to a cut, then clip B, aligned and blended.

Clip B may be another action of the armature or come from another armature with the
same bone names (another file, another import): it is played by this armature's rest
pose as splice does (``core.retarget``). B is sampled by time at A's rate. Up and
forward come from the world: the world's +Z and -Y taken into the armature's space
through its object matrix, so a Y-up (FBX) armature aligns on the ground like a Z-up one.

The result holds the bones' transforms only: the clips' other F-curves (custom and
B-Bone properties, the object's channels) are not carried, and a warning names them.
"""
from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

import bpy
import numpy as np

from ...core import contacts, fk, quality
from ...core import transforms as tf
from ...core.body import body_root, moving_joints, placement_joint
from ...core.edit import Details
from ...core.edits import transition as core
from ...core.edits.transition import Cut, TransitionOptions
from ...core.errors import InputError
from ...core.motion import Motion
from ...core.skeleton import Skeleton
from .. import quality as quality_io
from .. import markers, other_curves, read, write
from ..channels import rotation_prop
from ..positions import motion_world_positions
from ..armature import WORLD_UP, armature_axes, metres_per_unit, owner_armature, require_armature, require_not_flat
from .base import Edit, EditContext, EditResult, Steps, new_result

MILLIMETRE = 0.001                            # metres: the smallest per-frame motion the cut search counts
QUALITY_SECONDS = 1.0                         # the quality numbers look this far before and after the blend
IDLE_SPEED = 0.05                             # metres per second: the default blend treats slower joints as this
PLANTED_CM = 2.0                              # a planted foot that slides less than this near the cut stays put
CUT_MARKER, BLEND_END_MARKER = "Cut", "Blend end"    # the timeline markers a run places (``blender.markers``)


class _Clip:
    """An action read into a Motion on its own key grid, with what maps its motion frames to Blender
    frames; its keys stay read (``source``) to sample it at other times until ``release``."""

    def __init__(self, obj: bpy.types.Object, action: bpy.types.Action | None, scene: bpy.types.Scene,
                 fps: float | None = None):
        src = read.open_action(obj, action, scene, fps)
        self.owner, self.source = obj, src
        self.grid = refuse_too_many_keys(src, _key_grid(src))
        self.scene_fps = src.fps
        self.rate = src.grid_fps(self.grid)
        self.motion, self.animated = src.sample(self.grid, self.rate)
        self.action, self.modes, self.warnings = src.action, src.modes, list(src.warnings)

    def frame_of(self, seconds: float) -> float:
        """The Blender frame at ``seconds`` after the clip's first frame."""
        return float(self.grid[0] + seconds * self.scene_fps)

    def seconds_of(self, frame: float) -> float:
        return (float(frame) - float(self.grid[0])) / self.scene_fps

    def at_rate(self, rate: float) -> tuple:
        """(Blender frames, Motion): the clip as Blender plays it every 1/rate s from its first frame."""
        if rate == self.rate:
            return self.grid, self.motion
        n = core.check_keys(self.motion.duration, rate, self.motion.skeleton.n_joints, f"{self.action.name!r}")
        grid = self.grid[0] + np.arange(n) * (self.scene_fps / rate)
        return grid, self.source.sample(grid, rate)[0]

    def played(self, seconds: np.ndarray) -> Motion:
        """The clip as Blender plays it ``seconds`` after its first frame."""
        return self.source.sample(self.grid[0] + np.asarray(seconds, float) * self.scene_fps, self.rate)[0]

    def key_frames(self, before: float) -> np.ndarray:
        """The frames of the clip's own keys (every curve's), from its first key up to ``before``."""
        keys = _all_keys(self.source)
        return keys[keys < before - _SAME_FRAME]


def refuse_too_many_keys(src: read.ActionSource, grid: np.ndarray) -> np.ndarray:
    """``grid``, checked to hold no more than MAX_KEYS keys of ``src``'s F-curves (an InputError before
    anything is sampled: an action keyed at frames 1 and 400,000 on 40 bones is 150 million)."""
    keys = len(grid) * len(src.curves)
    if keys > core.MAX_KEYS:
        raise InputError(f"action {src.action.name!r} spans {len(grid):,} frames of {len(src.curves)} "
                         f"F-curves, {keys:,} keys: more than the {core.MAX_KEYS:,} an edit writes")
    return grid


def _all_keys(src: read.ActionSource) -> np.ndarray:
    """The distinct frames of every curve's keys, sorted."""
    curves = [c for c in src.curves if len(c.co)]
    if all(c.shared for c in curves):   # one frame array for all (read's check): sorting its copies adds nothing
        curves = curves[:1]
    return _distinct(np.concatenate([c.co[:, 0].astype(np.float64) for c in curves]))


def _key_grid(src: read.ActionSource) -> np.ndarray:
    """The frames to read a clip on: its keys when, all curves together, they are evenly spaced finer than
    the reader's grid (a 120 Hz glTF on a 24 fps scene, keyed every 0.2 frames, with some curves keyed
    less often: read on whole frames it was thinned 5x and started on the whole frame before its first
    key), else the reader's grid."""
    grid = src.grid()
    keys = _all_keys(src)
    if len(keys) > 2:
        steps = np.diff(keys)
        if steps.max() - steps.min() < _SAME_FRAME * 10 and steps[0] < read.grid_step(grid) - _SAME_FRAME:
            return keys[0] + np.arange(len(keys)) * ((keys[-1] - keys[0]) / (len(keys) - 1))
    return grid


_SAME_FRAME = 1e-4        # Blender frames: keys this close are on one frame (float32 keys)


@dataclass(frozen=True)
class TransitionDetails(Details):
    """Transition's own --json keys."""
    from_action: str
    to_action: str
    cut_a: float                # the cut, in each clip's own frames (B's: not whole when the rates differ)
    cut_b: float
    blend_frames: float         # frames of A
    method: str
    align: str
    scale_root: str             # whether B's root translation was scaled to A's size ('auto') or kept ('none')


def transition_action(obj: bpy.types.Object, options: TransitionOptions, context: EditContext) -> Steps:
    require_not_flat(require_armature(obj))
    scene = context.scene
    clip_a = _Clip(obj, context.resolve(options.from_action).action, scene)
    ref_b = context.resolve(options.to_action)
    owner_b = ref_b.owner or owner_armature(ref_b.action, obj)
    require_not_flat(require_armature(owner_b))
    clip_b = _Clip(owner_b, ref_b.action, scene, ref_b.fps)
    yield context.mark("read", 0.2)
    clip_a.warnings += _few_bones(clip_a, clip_b, options.allow_few_bones)
    grid_a, a = clip_a.at_rate(options.fps or core.output_rate(clip_a.rate, clip_b.rate))
    b_all = core.AtRateOn(clip_b.motion, a.fps, a.skeleton, clip_b.played)
    step = read.grid_step(grid_a) if len(grid_a) > 1 else clip_a.scene_fps / a.fps
    blend = core.blend_frames(None if options.blend is None else options.blend / step, a.fps)
    up, forward = armature_axes(obj)
    body = body_root(a.skeleton, motion_world_positions(obj, a.take([0]))[0], WORLD_UP)
    cut = _choose_cut(obj, a, b_all, (clip_a, grid_a, clip_b), options, blend, (up, forward, body))
    # Only B's frames from a second before its cut on are made (the quality numbers look there).
    start = max(0, cut.b - int(round(QUALITY_SECONDS * a.fps)))
    b, local = b_all.take(np.arange(start, b_all.n_frames)), Cut(cut.a, cut.b - start)
    clip_b.source.release()
    core.check_cut(a, b, local, blend)
    b, placed, placing = _placed(obj, a, b, (clip_a, clip_b), local, body, options, (up, forward))
    if options.blend is None:
        blend = min(core.blend_for_offset(a, local.a, b, local.b, IDLE_SPEED / metres_per_unit(obj)),
                    b.n_frames - 1 - local.b)
    out = core.transition(a, b, local, blend, options.method)
    yield context.mark("core", 0.6)
    frames, values = _output(clip_a, grid_a, out, cut.a, _channels(a.skeleton, clip_a.animated, clip_b.animated,
                                                                   placed))
    new = write.write_channels(obj, f"{clip_a.action.name}>{clip_b.action.name}", frames, values)
    clip_a.source.release()
    cut_frame = float(grid_a[cut.a])
    _set_scene(scene, options.set_scene, frames, cut_frame, cut_frame + blend * step)
    context.mark("write", 0.9)
    report = _quality(obj, scene, (a, b, out), local, blend, new, lambda i: cut_frame + i * step)
    clip_a.warnings += placing + _seam_warning(report["seam"])
    context.mark("core", 1.0)
    return _result(obj, new, (clip_a, clip_b, cut_frame, a.fps), cut, blend * step, options, frames, report)


def _set_scene(scene: bpy.types.Scene, frame_range: bool, frames: np.ndarray, cut: float, blend_end: float) -> None:
    """The scene's frame range set to the result's (``frame_range``: Set Scene Range), and the timeline
    markers at the cut and at the end of the blend (replacing the last run's)."""
    if frame_range:
        scene.frame_start, scene.frame_end = int(np.floor(frames[0])), int(np.ceil(frames[-1]))
    markers.place(scene, [(CUT_MARKER, round(cut)), (BLEND_END_MARKER, round(blend_end))])


def _few_bones(clip_a: _Clip, clip_b: _Clip, allowed: bool) -> list[str]:
    """The warning (or refusal) when B's armature lacks some of A's bones (``core.shared_bones``)."""
    warning = core.shared_bones(clip_a.motion.skeleton, clip_b.motion.skeleton, allowed)
    return [warning] if warning else []


def _seam_warning(seam: dict) -> list[str]:
    """A warning when the seam moves a joint faster than both clips move it around the cut (by more
    than half again, and a millimetre): the transition shows there."""
    own = max(seam["a_step_cm"], seam["b_step_cm"])
    if seam["step_cm"] <= 1.5 * own + 0.1:
        return []
    return [f"the seam moves a joint {seam['step_cm']:.2f} cm per frame, {seam['step_cm'] / max(own, 1e-9):.1f} "
            f"times the clips' own steps there (From {seam['a_step_cm']:.2f}, To {seam['b_step_cm']:.2f} cm): "
            "another cut or a longer blend (--blend) may hide it"]


def _placed(obj: bpy.types.Object, a: Motion, b: Motion, clips: tuple[_Clip, _Clip], cut: Cut, body: int,
            options: TransitionOptions, axes: tuple) -> tuple:
    """(B placed, the joint that places it, warnings): B's body scaled to A's size and its feet put on
    A's floor (``--scale-root auto``, when the leg lengths differ by more than SIZE_TOLERANCE), then
    moved on the ground onto A's at the cut (``--align ground``), through the joint that places the
    body (the pelvis below static joints, or the highest joint above it that moves)."""
    clip_a, clip_b = clips
    up, forward = axes
    moving = moving_joints(a.rotations, a.locations) | moving_joints(b.rotations, b.locations)
    placed = placement_joint(a.skeleton, body, moving)
    ratio, metres = _size_ratio(obj, a, clip_b, body)
    lift, warnings = 0.0, []
    if abs(ratio - 1.0) > core.SIZE_TOLERANCE:
        scaled = options.scale_root == "auto"
        names = clip_a.action.name, clip_b.action.name
        warnings.append(f"the bodies differ in size: legs {metres[0]:.3f} m in {names[0]}, {metres[1]:.3f} m in "
                        f"{names[1]} (ratio {ratio:.3f}): " + (
                            f"{names[1]}'s root translation is scaled by {ratio:.3f} and its feet put on "
                            f"{names[0]}'s floor (--scale-root none keeps it)" if scaled else
                            f"{names[1]} keeps its root translation, its feet may float or sink "
                            "(--scale-root auto scales it)"))
        if scaled:
            b = core.move_body(b, placed, np.eye(4), ratio)
            lift = core.floor_height(a, up) - core.floor_height(b, up)
    if options.align == "ground":
        b = core.move_body(b, placed, core.ground_alignment(a, cut.a, b, cut.b, up, forward, body, lift))
    elif lift:
        b = core.move_body(b, placed, tf.make_transform(None, lift * up))
    return b, placed, warnings


def _size_ratio(obj: bpy.types.Object, a: Motion, clip_b: _Clip, body: int) -> tuple:
    """(A's leg length over B's, both in their armature's units; (A's, B's) in metres of the world): the leg
    down to A's lowest foot in its first frame, the same bones in B."""
    foot = core.lowest_end(a.skeleton, body, motion_world_positions(obj, a.take([0]))[0], WORLD_UP)
    length_a, length_b = core.leg_lengths(a.skeleton, clip_b.motion.skeleton, body, foot)
    return (core.size_ratio(length_a, length_b),
            (length_a * metres_per_unit(obj), length_b * metres_per_unit(clip_b.owner)))


def _output(clip_a: _Clip, grid_a: np.ndarray, out: Motion, cut_a: int, channels: dict) -> tuple:
    """(Blender frames, {bone: {data property: (N, k) key values}}): before the cut A as Blender plays
    it on its own frames and keys (sub-frame keys stay where they are; no rotation converted back),
    from the cut on the output's every 1/rate s, continuing A's Euler branch and quaternion sign."""
    cut_frame = float(grid_a[cut_a]) if cut_a < len(grid_a) else float(grid_a[-1]) + (cut_a - len(grid_a) + 1) * (
        read.grid_step(grid_a) if len(grid_a) > 1 else 1.0)
    first = min(float(clip_a.grid[0]), cut_frame)
    head_frames = np.union1d(clip_a.grid[(clip_a.grid < cut_frame - _SAME_FRAME)], clip_a.key_frames(cut_frame))
    head_frames = _distinct(head_frames[head_frames >= first - _SAME_FRAME])
    tail_frames = cut_frame + np.arange(out.n_frames - cut_a) * (clip_a.scene_fps / out.fps)
    head = clip_a.source.evaluate(head_frames)
    played = clip_a.source.sample(head_frames, out.fps)[0] if len(head_frames) else None
    names = out.skeleton.names
    values = {}
    for bone, kinds in channels.items():
        j, mode = names.index(bone), clip_a.modes[bone]
        arrays = {}
        for kind in kinds:
            prop = rotation_prop(mode) if kind == "rotation" else kind
            h = head.get(bone, {}).get(prop)
            if h is None:
                h = (write.joint_channel_arrays(played, j, mode, {kind})[prop] if played is not None
                     else np.zeros((0, 4 if prop in ("rotation_quaternion", "rotation_axis_angle") else 3)))
            if kind == "rotation":
                t = write.channel_values(out.rotations[cut_a:, j], mode, h[-1] if len(h) else None)
            else:
                t = (out.locations if kind == "location" else out.scales)[cut_a:, j]
            arrays[prop] = np.concatenate([h, t], axis=0)
        values[bone] = arrays
    return np.concatenate([head_frames, tail_frames]), values


def _distinct(frames: np.ndarray) -> np.ndarray:
    """Sorted frames with those within _SAME_FRAME of the previous one dropped."""
    frames = np.sort(frames)
    return frames[np.concatenate([[True], np.diff(frames) > _SAME_FRAME])] if len(frames) else frames


def _choose_cut(obj: bpy.types.Object, a: Motion, b: core.AtRateOn, clips: tuple,
                options: TransitionOptions, blend: int, axes: tuple) -> Cut:
    """The cut as motion frame indices: given (Blender frames of each clip) or searched, comparing
    frames aligned on the body's root (``axes``: up, forward and that joint). ``clips``: clip A,
    the Blender frames of ``a``, clip B."""
    clip_a, grid_a, clip_b = clips
    if options.cut is not None:
        return Cut(_index_a(clip_a, grid_a, options.cut[0], "the cut in A"),
                   _index_b(clip_b, options.cut[1], a.fps, b.n_frames, "the cut in B"))
    wa, wb = core.default_windows(a.n_frames, b.n_frames, blend)
    if options.window_a is not None:
        wa = (_index_a(clip_a, grid_a, options.window_a[0], "window A's start"),
              _index_a(clip_a, grid_a, options.window_a[1], "window A's end"))
    if options.window_b is not None:
        wb = (_index_b(clip_b, options.window_b[0], a.fps, b.n_frames, "window B's start"),
              _index_b(clip_b, options.window_b[1], a.fps, b.n_frames, "window B's end"))
    wb = (wb[0], min(wb[1], b.n_frames - 1 - blend))
    if wb[1] < wb[0]:
        raise InputError(f"window B leaves no room for the blend ({blend} frames) before B's end")
    up, forward, body = axes
    feet = _feet(a, up)
    floor = MILLIMETRE / metres_per_unit(obj)
    contact_a, contact_b = _contacts(a, wa, feet, up), _contacts(b, wb, feet, up)
    # B is an AtRateOn: it takes frames as a Motion does, made only where the search asks for them.
    return core.search_cut(lambda f: core.features(a, f, feet, up, forward, floor, blend, root=body, contact=contact_a),
                           lambda f: core.features(b, f, feet, up, forward, floor, blend, root=body,  # pyright: ignore[reportArgumentType]
                                                   contact=contact_b),
                           wa, wb)


def _index_a(clip: _Clip, grid: np.ndarray, frame: float, what: str) -> int:
    step = read.grid_step(grid) if len(grid) > 1 else 1.0
    k = (float(frame) - float(grid[0])) / step
    if not -1e-6 <= k <= len(grid) - 1 + 1e-6:
        raise InputError(f"{what} ({frame:g}) is outside {clip.action.name}'s frames "
                         f"{grid[0]:g}..{grid[-1]:g}")
    return int(round(k))


def _index_b(clip: _Clip, frame: float, fps: float, n: int, what: str) -> int:
    k = clip.seconds_of(frame) * fps
    if not -1e-6 <= k <= n - 1 + 1e-6:
        raise InputError(f"{what} ({frame:g}) is outside {clip.action.name}'s frames "
                         f"{clip.grid[0]:g}..{clip.frame_of((n - 1) / fps):g}")
    return int(round(k))


def _positions(motion: Motion, frames: slice = slice(None)) -> np.ndarray:
    """(F, J, 3) skeleton-space joint positions at ``frames``."""
    g = fk.local2global(motion.skeleton, motion.rotations[frames], motion.locations[frames],
                        motion.scales[frames])
    return fk.joint_positions(g)


def _feet(motion: Motion, up: np.ndarray) -> list:
    return contacts.find_feet(motion.skeleton, _positions(motion, slice(0, 1)), up)


def _contacts(motion: Motion | core.AtRateOn, window: tuple[int, int], feet: list, up: np.ndarray) -> np.ndarray:
    """(n_frames, len(feet)) the clip's contact mask (``core.contacts``, relative to the ground the feet
    stand on) found over the search window and QUALITY_SECONDS either side (the floor and the ground's
    motion need some steps; B's frames are made only there)."""
    pad = int(round(QUALITY_SECONDS * motion.fps))
    frames = np.arange(max(0, window[0] - pad), min(motion.n_frames, window[1] + pad + 1))
    return contacts.motion_contacts(motion, up, feet, frames).mask


def _channels(skeleton: Skeleton, animated_a: dict, animated_b: dict, placed: int) -> dict:
    """Channels to key: what either clip animates, and the rotation and location of the joint that
    places the body (the alignment moves it)."""
    out = {}
    for j, name in enumerate(skeleton.names):
        kinds = set(animated_a.get(name, ())) | set(animated_b.get(name, ()))
        if j == placed:
            kinds |= {"rotation", "location"}
        if skeleton.connected[j]:
            kinds.discard("location")
        if kinds:
            out[name] = kinds
    return out


def _quality(obj: bpy.types.Object, scene: bpy.types.Scene, motions: tuple[Motion, Motion, Motion], cut: Cut,
             blend: int, action: bpy.types.Action, frame_at: Callable[[int], float]) -> dict:
    """Seam (world space, cm of Blender units) and foot slide around the cut (``blender.quality``: scene
    metres and leg lengths per second, contacts relative to the ground), the worst slide of a planted
    foot there (``worst_slide``), and the written quaternion sign flips and Euler jumps.

    ``motions``: A, B (placed) and the result; ``frame_at``: the result's Blender frame that many
    output frames after the cut. The clips are measured where the edit joins them: from
    QUALITY_SECONDS before the cut to QUALITY_SECONDS after the end of the blend, A and B on their
    own and the result, all on A's frames at A's rate (B sampled there), so the numbers say what the
    transition did and cost the same however long the clips are.
    """
    a, b, out = motions
    margin = int(round(QUALITY_SECONDS * a.fps))
    ka, kb = min(margin, cut.a), min(margin, cut.b)
    after = blend + margin

    def around(m: Motion, k: int, before: int) -> np.ndarray:
        return motion_world_positions(obj, m.take(np.arange(k - before, min(k + after + 1, m.n_frames))))
    positions = {"a": around(a, cut.a, ka), "b": around(b, cut.b, kb), "result": around(out, cut.a, ka)}
    up = WORLD_UP
    found = {"a": contacts.detect(a.skeleton, positions["a"], a.fps, up)}
    for clip in ("b", "result"):
        found[clip] = contacts.detect(a.skeleton, positions[clip], a.fps, up, feet=found["a"].feet)
    slides = {clip: quality.foot_slide(p, a.fps, up, found[clip]) for clip, p in positions.items()}
    metres = quality_io.metres_per_unit(scene)
    seam = quality.seam(positions["result"], ka, positions["a"], ka, positions["b"], kb, max(blend, 1))
    report = {"seam": seam.as_dict(), "feet": [a.skeleton.names[j] for j in found["a"].feet],
              "units": quality_io.UNITS, "time_base": "A's frames at A's rate (B sampled there)",
              "leg_length_m": found["a"].leg_length * metres,
              "window_frames": [int(cut.a - ka), int(cut.a + after)]}
    report.update(quality_io.slide_numbers(slides, found, found["a"].leg_length, metres))
    report["worst_slide"] = _worst_slide(a.skeleton, positions, found, (ka, kb), a.fps, metres,
                                         lambda i: frame_at(i - ka))
    report.update(sign_flips=quality_io.written_quaternion_flips(obj, action),
                  euler_jumps=quality_io.written_euler_jumps(obj, action))
    return report


def _worst_slide(skeleton: Skeleton, positions: dict, found: dict, cuts: tuple[int, int], fps: float,
                 metres: float, frame_at: Callable[[int], float]) -> dict:
    """The --json ``worst_slide``: the result's planted foot that slides furthest near the cut
    (``core.quality.worst_slide``), planted where the clip it plays there plants it (A before the
    cut, B from the cut on: a foot B plants but the blend drags is the skate an animator sees),
    and the worst each clip slides on its own over the same frames (what the capture holds)."""
    ka, kb = cuts
    n, feet = len(positions["result"]), found["a"].feet
    planted = np.zeros((n, len(feet)), bool)
    planted[:min(ka, n)] = found["a"].mask[:min(ka, n)]
    j = np.arange(ka, n) - ka + kb
    inside = j < len(found["b"].mask)
    planted[ka:][inside] = found["b"].mask[j[inside]]
    ground = np.zeros((n, 3))
    ground[:ka], ground[ka:] = found["a"].ground_velocity, found["b"].ground_velocity
    worst = quality.worst_slide(positions["result"], fps, WORLD_UP, feet, planted, ground)
    own = {clip: quality.worst_slide(positions[clip], fps, WORLD_UP, feet, found[clip].mask,
                                     found[clip].ground_velocity) for clip in ("a", "b")}
    out: dict = {f"{clip}_m": (s.distance * metres if s else 0.0) for clip, s in own.items()}
    if worst is None:
        return {"foot": None, "m": 0.0, **out}
    where = "after" if worst.first >= ka else "before" if worst.last < ka else "across"
    return {"foot": skeleton.names[worst.foot], "m": worst.distance * metres, "frames": round(frame_at(worst.last) - frame_at(worst.first), 3),
            "first_frame": round(frame_at(worst.first), 3), "last_frame": round(frame_at(worst.last), 3),
            "where": where, **out}


def slide_words(slide: dict) -> str:
    """The worst slide in an animator's words: 'left foot (LeftToeBase) slides 27 cm over 15 frames after
    the cut (frames 229-244)', or that the feet stay planted."""
    if slide.get("foot") is None:
        return "no planted foot near the cut"
    cm = 100 * slide["m"]
    if cm < PLANTED_CM:
        return f"feet stay planted at the cut (at most {cm:.1f} cm of slide)"
    where = {"after": "after the cut", "before": "before the cut", "across": "across the cut"}[slide["where"]]
    frames = round(slide["frames"])
    return (f"{foot_words(slide['foot'])} slides {_length(slide['m'])} over {frames} frame{'s' * (frames != 1)} "
            f"{where} (frames {slide['first_frame']:g}-{slide['last_frame']:g})")


def foot_words(bone: str) -> str:
    """'left foot (LeftToeBase)' for a bone named as a left or right one, else 'foot LeftToeBase'."""
    n = bone.lower()
    for side in ("left", "right"):
        s = side[0]
        if side in n or re.match(rf"^{s}[A-Z_.]", bone) or re.search(rf"[._]{s}$", n):
            return f"{side} foot ({bone})"
    return f"foot {bone}"


def _length(metres: float) -> str:
    return f"{100 * metres:.0f} cm" if metres < 1 else f"{metres:.2f} m"


def seam_words(seam: dict) -> str:
    """The seam in plain words: whether the join moves faster than the clips do around the cut."""
    own = max(seam["a_step_cm"], seam["b_step_cm"])
    if seam["step_cm"] <= 1.5 * own + 0.1:
        return f"smooth join (at most {seam['step_cm']:.1f} cm a frame, the clips move up to {own:.1f})"
    return (f"visible jump at the cut ({seam['step_cm']:.1f} cm in a frame, {seam['step_cm'] / max(own, 1e-9):.1f} "
            "times the clips' own motion there)")


def _result(obj: bpy.types.Object, new: bpy.types.Action, clips: tuple, cut: Cut,
            blend_frames: float, options: TransitionOptions, frames: np.ndarray, report: dict) -> EditResult:
    """The edit's result; ``clips``: clip A, clip B, the cut's Blender frame in A and the output's rate."""
    clip_a, clip_b, cut_a, rate = clips
    cut_b = round(clip_b.frame_of(cut.b / rate), 6)   # B's own frames: not whole when rates differ
    message = (f"Transition {clip_a.action.name} to {clip_b.action.name} as {new.name}: cut at frame {cut_a:g} of "
               f"{clip_a.action.name}, frame {cut_b:g} of {clip_b.action.name}; blended over {blend_frames:g} "
               f"frames ({options.method}); {slide_words(report['worst_slide'])}; {seam_words(report['seam'])}")
    details = TransitionDetails(from_action=clip_a.action.name, to_action=clip_b.action.name, cut_a=cut_a,
                                cut_b=cut_b, blend_frames=blend_frames, method=options.method, align=options.align,
                                scale_root=options.scale_root)
    return new_result(obj, new, [clip_a.action, clip_b.action], frames, rate, message, details,
                      report, clip_a.warnings + clip_b.warnings + _not_carried(clip_a, clip_b))


def _not_carried(clip_a: _Clip, clip_b: _Clip) -> list[str]:
    """Warnings naming each clip's F-curves besides the bones' transforms: the result does not hold them."""
    clips = [clip_a] if clip_b.action == clip_a.action else [clip_a, clip_b]
    out = []
    for clip in clips:
        others = other_curves.other_fcurves(clip.owner, clip.action)
        if others:
            out.append(f"the transition writes the bones' transforms only, not {other_curves.count(len(others))} "
                       f"of {clip.action.name!r}: {other_curves.describe(others)}")
    return out


EDIT = Edit(core.SPEC, run=transition_action)
