"""What every edit on Blender data shares: its registry entry, its context and its result.

An edit is one ``Edit``: its options dataclass (``addon.core.edits.<name>``) and a
``run(obj, options, context)`` that reads the action, calls the core edit and writes a
new action. The CLI, the operators and the panels are made from these entries
(``addon.blender.edits.EDITS``); nothing else names an edit.

``run`` returns the ``EditResult``, or is a generator that yields its progress (0..1)
between phases and returns the result: ``Edit.steps`` hands those steps to the sidebar's
operator, which runs one per event-loop turn so Esc can stop the edit between them. A
generator yields only before it writes anything (reading and the core's work), so closing
it there leaves the file as it was.
"""
from __future__ import annotations

import inspect
import time
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass, field
from typing import TypeAlias

import bpy
import numpy as np

from ...core.options import Options
from .. import write
from ..armature import require_editable
from ..read import ActionRef, find_action


@dataclass
class EditResult:
    """What an edit made: the new action, and what front ends report about it."""
    action: bpy.types.Action        # the new action, assigned to the armature
    message: str                    # one line for the report / CLI
    data: dict                      # the --json keys
    warnings: list[str] = field(default_factory=list)

    @property
    def report(self) -> str:
        """The message with the quality headline when the edit measured one (blender.quality)."""
        q = self.data.get("quality") or {}
        if "source" not in q.get("foot_slide_m_s", {}):
            return self.message          # the transition's message carries its own numbers
        from ..quality import headline
        return f"{self.message}; {headline(q)}"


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
    scene: bpy.types.Scene | None = None        # None: the context's scene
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
    """One edit: its options, what runs it, and how front ends present it."""
    name: str                       # CLI command and JSON "command"
    options: type[Options]          # an Options dataclass
    run: Callable[[bpy.types.Object, Options, EditContext], "EditResult | Steps"]
    label: str                      # operator and panel title
    description: str                # operator tooltip, CLI help
    operator: str                   # bl_idname suffix: bpy.ops.motion.<operator>
    icon: str = "NONE"
    button: str = ""                # the panel button's text (default: the label)
    needs_action: bool = True       # poll: the armature must have an action (or one be chosen)

    def __call__(self, obj: bpy.types.Object, options: Options, context: EditContext | None = None) -> EditResult:
        """Run the edit on ``obj`` with ``options`` validated first, to the end (``steps``)."""
        return run_to_end(self.steps(obj, options, context))

    def steps(self, obj: bpy.types.Object, options: Options, context: EditContext | None = None) -> Steps:
        """The edit as steps: validates, then runs ``run`` one phase per ``next``.

        The new action is marked as this edit's result (``write.mark_result``) and a
        suffix repeated from its source is dropped (Walk_frozen, not Walk_frozen_frozen). When the
        object's previous action was a result and is now kept in an NLA stash, the message says where.
        """
        options = options.validate()
        require_editable(obj)       # linked or in NLA tweak mode: refused before anything changes
        previous = obj.animation_data.action if obj.animation_data is not None else None
        out = self.run(obj, options, context or EditContext())
        result = (yield from out) if inspect.isgenerator(out) else out
        sources = [a for a in (bpy.data.actions.get(n) for n in result.data.get("source_actions", ())) if a]
        source = sources[0] if sources else None
        if source is not None:
            name = write.unstacked_name(source.name, result.action.name)
            if name != result.action.name:
                old = result.action.name
                result.action.name = name
                result.message = result.message.replace(old, result.action.name)
                result.data["action"] = result.action.name
        write.mark_result(result.action, self.name, source)
        kept = write.where_kept(obj, previous)      # an earlier result stashed so that it survives saving
        if kept:
            result.message += f"; {kept}"
            result.data["kept"] = kept
        return result


def run_to_end(steps: Steps) -> EditResult:
    """Run an edit's steps to the end; its result."""
    while True:
        try:
            next(steps)
        except StopIteration as stop:
            return stop.value


def common_data(obj: bpy.types.Object, action: bpy.types.Action, sources: Sequence[bpy.types.Action],
                frames: np.ndarray, fps: float) -> dict:
    """The --json keys every edit has."""
    return {"armature": obj.name, "action": action.name, "source_actions": [a.name for a in sources],
            "frame_start": float(frames[0]), "frame_end": float(frames[-1]), "fps": float(fps)}
