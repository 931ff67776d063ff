"""What every edit on Blender data shares: its registry entry, its context and its result.

An edit is one ``Edit``: its ``SPEC`` (name, options dataclass and words, declared in
``addon.core.edits.<name>`` and readable without bpy), a ``run(obj, options, context)``
that reads the action, calls the core edit and writes a new action, and its hooks
(``preflight``, ``unchanged``, ``describe``, ``hints``). The CLI, the operators and the
panels are made from these entries (``addon.blender.edits.EDITS``); nothing else names an
edit.

``run`` returns the ``EditResult``, or is a generator that yields its progress (0..1)
between phases and returns the result: ``Edit.steps`` hands those steps to the sidebar's
operator, which runs one per event-loop turn so Esc can stop the edit between them. A
generator yields only before it writes anything (reading and the core's work), so closing
it there leaves the file as it was.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeAlias

import bpy
import numpy as np

from ...core.edit import Details, EditSpec
from ...core.options import Options, fields
from .. import write
from ..armature import require_editable
from ..bones import selected_bones, selection_problem
from ..read import ActionRef, find_action


@dataclass
class EditResult:
    """What an edit made: the fields every edit has, and its own typed ``details``.

    ``to_json`` gives the ``--json`` keys: the common ones, the edit's details in their
    declaration order, then ``quality`` when the edit measured it (``blender.quality``).
    """
    action: bpy.types.Action        # the new action, assigned to the armature
    message: str                    # one line for the report / CLI (``Edit.describe`` adds the quality headline)
    armature: str
    sources: list[bpy.types.Action]  # what it read, its main source first (the result is named after it)
    frame_start: float
    frame_end: float
    fps: float
    details: Details = field(default_factory=Details)
    quality: dict[str, Any] | None = None
    warnings: list[str] = field(default_factory=list)
    kept: str | None = None          # where the armature's previous result was stashed (``write.where_kept``)

    def to_json(self) -> dict[str, Any]:
        """The --json keys of the result (the CLI adds the command's own)."""
        out: dict[str, Any] = {"armature": self.armature, "action": self.action.name,
                               "source_actions": [a.name for a in self.sources],
                               "frame_start": self.frame_start, "frame_end": self.frame_end, "fps": self.fps}
        out.update(self.details.to_json())
        if self.quality is not None:
            out["quality"] = self.quality
        if self.kept:
            out["kept"] = self.kept
        return out


def new_result(obj: bpy.types.Object, action: bpy.types.Action, sources: Sequence[bpy.types.Action],
               frames: np.ndarray, fps: float, message: str, details: Details = Details(),
               quality: dict[str, Any] | None = None, warnings: Sequence[str] = ()) -> EditResult:
    """The result of an edit that wrote ``action`` on ``frames`` at ``fps`` from ``sources``."""
    return EditResult(action, message, obj.name, list(sources), float(frames[0]), float(frames[-1]), float(fps),
                      details, quality, list(warnings))


def describe(result: EditResult) -> str:
    """The default report line: the message with the quality headline when the edit measured one."""
    q = result.quality or {}
    if "source" not in q.get("foot_slide_m_s", {}):
        return result.message          # the transition's message carries its own numbers
    from ..quality import headline
    return f"{result.message}; {headline(q)}"


@dataclass(frozen=True)
class Hint:
    """A line the panel and dialog show: under ``field`` (its name), or under the settings (None)."""
    text: str
    field: str | None = None
    icon: str = "INFO"


def no_reason(_obj: bpy.types.Object, _options: Options) -> str | None:
    return None


def no_hints(_obj: bpy.types.Object, _options: Options) -> tuple[Hint, ...]:
    return ()


def no_defaults(_action: bpy.types.Action, _scene: bpy.types.Scene) -> dict[str, Any]:
    return {}


def action_in_file(name: str) -> ActionRef:
    """The default way to resolve an action option: an action of the open file."""
    return ActionRef(find_action(name))


def _noop(_fraction: float) -> None:
    pass


@dataclass
class EditContext:
    """What an edit needs besides the armature and its options.

    ``resolve`` turns an action option (a name, or for the CLI ``FILE[:ACTION]``) into
    an ActionRef; ``progress`` receives fractions 0..1; ``timings`` (a dict) receives
    the seconds spent per phase ('read', 'core', 'write').
    """
    scene: bpy.types.Scene = None               # None (the default): the context's scene, set below
    progress: Callable[[float], None] = _noop
    timings: dict[str, float] | None = None
    resolve: Callable[[str], ActionRef] = action_in_file

    def __post_init__(self) -> None:
        self.scene = self.scene or bpy.context.scene
        self._t = time.perf_counter()

    def mark(self, phase: str, progress: float | None = None) -> float | None:
        """Add the seconds since the last mark to ``timings[phase]``; report ``progress`` (returned,
        so an edit's generator can ``yield context.mark(...)``)."""
        now = time.perf_counter()
        if self.timings is not None:
            self.timings[phase] = self.timings.get(phase, 0.0) + (now - self._t)
        self._t = now
        if progress is not None:
            self.progress(progress)
        return progress


# An edit run in steps: yields its progress between phases, returns its result.
Steps: TypeAlias = Generator["float | None", None, "EditResult"]


@dataclass(frozen=True)
class Edit:
    """One edit: its SPEC (name, options, words: readable without bpy), what runs it, and its hooks.

    * ``preflight(obj, options)``: why it cannot run on ``obj`` (a one-line reason) or None; it
      greys the panel's button, gives the tooltip, and the operator and the CLI refuse with it.
    * ``unchanged(obj, options)``: why it would change nothing, or None: the panel greys the
      button and the operator refuses; the CLI and batch run it anyway (a library's copy).
    * ``describe(result)``: the report line and the panel's last-result text.
    * ``hints(obj, options)``: what the panel and the dialog show under the settings.
    * ``clip_defaults(action, scene)``: {field name: value} the sidebar and the dialog take when the
      source ``action`` is picked (the dialog: for what neither the caller nor the sidebar set),
      besides what follows the clip for every edit (a range, a frame, a duration).
    """
    spec: EditSpec
    run: Callable[[bpy.types.Object, Any, EditContext], "EditResult | Steps"]
    preflight: Callable[[bpy.types.Object, Any], str | None] = no_reason
    unchanged: Callable[[bpy.types.Object, Any], str | None] = no_reason
    describe: Callable[[EditResult], str] = describe
    hints: Callable[[bpy.types.Object, Any], Sequence[Hint]] = no_hints
    clip_defaults: Callable[[bpy.types.Action, bpy.types.Scene], dict[str, Any]] = no_defaults

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def options(self) -> type[Options]:
        return self.spec.options

    @property
    def label(self) -> str:
        return self.spec.label

    @property
    def description(self) -> str:
        return self.spec.description

    @property
    def operator(self) -> str:
        return self.spec.operator

    @property
    def icon(self) -> str:
        return self.spec.icon

    @property
    def button(self) -> str:
        return self.spec.button or self.spec.label

    def problem(self, obj: bpy.types.Object, options: Options) -> str | None:
        """Why the edit cannot run on ``obj`` with ``options`` (lower case, as the CLI says it), or None: a
        field filled from the selection left empty with no bone selected, then the edit's ``preflight``."""
        for f in fields(type(options)):
            if f.spec.from_selection and not getattr(options, f.name) and not selected_bones(obj):
                return selection_problem(self.spec.verb or self.name)
        return self.preflight(obj, options)

    def __call__(self, obj: bpy.types.Object, options: Options, context: EditContext | None = None) -> EditResult:
        """Run the edit on ``obj`` with ``options`` validated first, to the end (``steps``)."""
        return run_to_end(self.steps(obj, options, context))

    def steps(self, obj: bpy.types.Object, options: Options, context: EditContext | None = None) -> Steps:
        """The edit as steps: validates, then runs ``run`` one phase per ``next``.

        The new action is marked as this edit's result (``write.mark_result``) and named from the
        chain's first action and this edit (``write.result_name``: Walk_frozen, not Walk_30fps_frozen
        or Walk_frozen_frozen). When the
        object's previous action was a result and is now kept in an NLA stash, the message says where.
        """
        options = options.validate()
        require_editable(obj)       # linked or in NLA tweak mode: refused before anything changes
        previous = obj.animation_data.action if obj.animation_data is not None else None
        out = self.run(obj, options, context or EditContext())
        result = out if isinstance(out, EditResult) else (yield from out)
        source = result.sources[0] if result.sources else None
        if source is not None:
            name = write.result_name(result.action.name, result.sources)
            if name != result.action.name:
                old = result.action.name
                result.action.name = name
                result.message = result.message.replace(old, result.action.name)
        write.mark_result(result.action, self.name, result.sources)
        kept = write.where_kept(obj, previous)      # an earlier result stashed so that it survives saving
        if kept:
            result.message += f"; {kept}"
            result.kept = kept
        return result


def run_to_end(steps: Steps) -> EditResult:
    """Run an edit's steps to the end; its result."""
    while True:
        try:
            next(steps)
        except StopIteration as stop:
            return stop.value
