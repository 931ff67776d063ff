"""Option kinds: what a field holds beyond its Python type, as small classes.

A kind checks a value (``check``, called by ``Options.validate``), reads it back from JSON
(``from_json``) and from the command line (``cli_arguments`` for argparse, ``from_cli`` for
what argparse hands back; a field's own ``Cli.parse`` comes first). The Blender half of each
kind (its RNA properties, how it is drawn and read back) is ``addon.ui.kinds``, keyed by these
classes. A declaration names its kind by ``name`` (``option(default, "frame_range", ...)``).
"""
from __future__ import annotations

import math
from typing import Any, ClassVar, Protocol

from .errors import InputError
from .parsing import parse_euler_degrees

# What Blender can hold (its DNA limits), shared by every front end's checks.
MAX_FRAME = 1048574             # MAXFRAME: the last frame a scene or a key can have (and -MAX_FRAME the first)


class Limits(Protocol):
    """What a kind reads of a field's declaration (``options.Spec``)."""
    @property
    def label(self) -> str: ...
    @property
    def min(self) -> float | None: ...
    @property
    def max(self) -> float | None: ...
    @property
    def min_exclusive(self) -> bool: ...


class Kind:
    """A kind that holds any value as it is (the base of every kind)."""
    name: ClassVar[str] = ""
    holds_action: ClassVar[bool] = False     # its value names an action (pickers; FILE[:ACTION] is an input)

    def check(self, spec: Limits, value: Any) -> None:
        """Refuse a value the field cannot hold (InputError naming the field); None is always allowed."""

    def from_json(self, value: Any) -> Any:
        return value

    def cli_arguments(self, metavar: str, required: bool) -> dict[str, Any]:
        """argparse's keyword arguments for one spelling of the field (besides dest and help)."""
        return {"metavar": metavar, "required": required}

    def from_cli(self, raw: Any, flag: str, invert: bool) -> Any:
        """The value of what argparse read for ``flag`` (when the field has no ``Cli.parse`` of its own)."""
        return raw

    def repeat_flag(self, flag: str) -> str | None:
        """A second flag giving one value per use (``--bone NAME``), or None."""
        return None


class Text(Kind):
    name = "str"


class Bool(Kind):
    name = "bool"

    def cli_arguments(self, metavar: str, required: bool) -> dict[str, Any]:
        return {"action": "store_true"}

    def from_cli(self, raw: Any, flag: str, invert: bool) -> Any:
        return not invert


class Number(Kind):
    """A float; ``reach``: the largest size a Blender frame (or number of frames) of this kind can be."""
    name = "float"
    reach: ClassVar[float | None] = None

    def check(self, spec: Limits, value: Any) -> None:
        if value is not None:
            check_number(spec, value, self.reach)

    expects: ClassVar[str] = "a number"

    def from_cli(self, raw: Any, flag: str, invert: bool) -> Any:
        try:
            return self.convert(raw)
        except ValueError:
            raise InputError(f"{flag} expects {self.expects}, got {raw!r}") from None

    def convert(self, raw: str) -> float:
        return float(raw)


class Int(Number):
    name = "int"
    expects = "a whole number"

    def convert(self, raw: str) -> int:
        return int(raw)


class Frame(Number):
    """A Blender frame number (a float; the UI shows whole frames)."""
    name = "frame"
    reach = MAX_FRAME


class Frames(Number):
    """A number of frames (a float; between two frames, so up to twice MAX_FRAME)."""
    name = "frames"
    reach = 2 * MAX_FRAME


class ChoiceKind(Kind):
    """One of the field's ``choices`` (ids); the command line takes them in lower case."""
    name = "choice"

    def __init__(self, ids: tuple[str, ...] = ()) -> None:
        self.ids = ids

    def check(self, spec: Limits, value: Any) -> None:
        if value is not None and value not in self.ids:
            raise InputError(f"{spec.label} must be one of {', '.join(self.ids)}, got {value!r}")

    def cli_arguments(self, metavar: str, required: bool) -> dict[str, Any]:
        return {"choices": [i.lower() for i in self.ids], "default": None}

    def from_cli(self, raw: Any, flag: str, invert: bool) -> Any:
        return next(i for i in self.ids if i.lower() == raw)


class FramePair(Kind):
    """(frame of one clip, frame of another), or None for automatic."""
    name = "frame_pair"

    def check(self, spec: Limits, value: Any) -> None:
        for v in value if value is not None else ():
            check_number(spec, v, MAX_FRAME)

    def from_json(self, value: Any) -> Any:
        return tuple(value) if value is not None else None


class FrameRange(FramePair):
    """(start, end) Blender frames, the end not before the start, or None for the whole action."""
    name = "frame_range"

    def check(self, spec: Limits, value: Any) -> None:
        super().check(spec, value)
        if value is not None and float(value[1]) < float(value[0]):
            raise InputError(f"{spec.label} {float(value[0]):g}..{float(value[1]):g}: the end is before the start")


class Rotation(Kind):
    """A w-first rotation quaternion (w, x, y, z) of any non-zero length, or None."""
    name = "rotation"

    def check(self, spec: Limits, value: Any) -> None:
        if value is None:
            return
        if len(value) != 4 or not all(math.isfinite(float(v)) for v in value):
            raise InputError(f"{spec.label} must be 4 finite numbers (w, x, y, z), got {value!r}")
        if not math.isfinite(math.hypot(*(float(v) for v in value))) or not any(float(v) for v in value):
            raise InputError(f"{spec.label} must be a rotation (w, x, y, z) of unit length, got {value!r}")

    def from_json(self, value: Any) -> Any:
        return tuple(value) if value is not None else None

    def from_cli(self, raw: Any, flag: str, invert: bool) -> Any:
        """``X,Y,Z[:ORDER]`` in degrees (a field may add other spellings, such as ``--quat W,X,Y,Z``)."""
        return parse_euler_degrees(raw, flag)


class ActionKind(Kind):
    """An action's name ("" = the armature's own; the CLI also takes FILE[:ACTION])."""
    name = "action"
    holds_action = True


class Bone(Kind):
    """A bone name ("" = chosen automatically)."""
    name = "bone"


class ObjectName(Kind):
    """An object's name ("" = none chosen). The field's own ``Cli.parse`` may take more spellings that front
    ends pass through as text (a point ``X,Y,Z``, ``FILE[:OBJECT]``): pickers suggest the file's objects."""
    name = "object"


class Bones(Kind):
    """A tuple of bone names (empty = the selected bones, for a field filled from the selection)."""
    name = "bones"

    def from_json(self, value: Any) -> Any:
        return tuple(value) if value is not None else None

    def from_cli(self, raw: Any, flag: str, invert: bool) -> Any:
        return parse_names(raw, flag)

    def repeat_flag(self, flag: str) -> str | None:
        """``--bones A,B`` can also be given ``--bone NAME`` repeated, so a name may hold a comma."""
        return flag[:-1] if flag.endswith("s") and len(flag) > 3 else flag + "-name"


KIND_TYPES: dict[str, type[Kind]] = {k.name: k for k in (Text, Bool, Number, Int, Frame, Frames, ChoiceKind,
                                                          FramePair, FrameRange, Rotation, ActionKind, Bone,
                                                          ObjectName, Bones)}


def check_number(spec: Limits, value: Any, reach: float | None = None) -> None:
    """Refuse a value that is not a finite number within the field's limits (and a frame's ``reach``)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{spec.label} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{spec.label} must be a finite number, got {value!r}")
    if reach is not None and abs(v) > reach:
        raise InputError(f"{spec.label} {v:g} is past what Blender can hold: frames go from {-MAX_FRAME} to "
                         f"{MAX_FRAME}")
    low = spec.min is not None and (v <= spec.min if spec.min_exclusive else v < spec.min)
    high = spec.max is not None and v > spec.max
    if low or high:
        raise InputError(_out_of_limits(spec, v))


def _out_of_limits(spec: Limits, v: float) -> str:
    if spec.min is not None and spec.max is not None:
        return f"{spec.label} must be between {spec.min:g} and {spec.max:g}, got {v:g}"
    if spec.max is not None:
        return f"{spec.label} must be at most {spec.max:g}, got {v:g}"
    if spec.min_exclusive and spec.min == 0:
        return f"{spec.label} must be positive, got {v:g}"
    return f"{spec.label} must be {'more than' if spec.min_exclusive else 'at least'} {spec.min:g}, got {v:g}"


def parse_names(text: str, flag: str) -> tuple[str, ...]:
    """Comma-separated names, blanks dropped."""
    names = tuple(b.strip() for b in text.split(",") if b.strip())
    if not names:
        raise InputError(f"{flag} needs at least one name")
    return names
