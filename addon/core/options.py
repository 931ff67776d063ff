"""Edit options, declared once: each edit's options are one dataclass.

Every field carries what a person needs to set it (label, description, unit,
limits, choices) and how each front end spells it. The CLI subcommand, the
operator's properties, the sidebar settings, the Adjust Last Operation panel and
the JSON of a run are all generated from these declarations (``addon.cli`` and
``addon.ui``), and ``validate`` is the one place the values are checked.

Options hold plain data (numbers, strings, tuples): Blender frames, bone and
action names, never Blender objects, so they are JSON-serialisable and the same
options give the same edit from any front end.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Callable, Iterator, Mapping, Self, Sequence, cast

from .errors import InputError
from .kinds import KIND_TYPES, MAX_FRAME, ChoiceKind, Kind, parse_names
from .parsing import MAX_TYPED_NUMBER, parse_euler_degrees, parse_numbers, parse_quaternion

__all__ = ["MAX_FRAME", "MAX_TYPED_NUMBER", "KINDS", "Choice", "Cli", "Spec", "Field", "Options", "option", "fields",
           "field", "applies", "iter_shown", "choice_ids", "parse_rate", "parse_frame_range", "parse_numbers",
           "parse_names", "parse_euler_degrees", "parse_quaternion"]

# What a field holds, beyond its Python type: the names of the kinds (``core.kinds``), which front ends
# choose their widgets and parsers from.
KINDS = tuple(KIND_TYPES)
UNITS = ("NONE", "FRAMES", "SECONDS", "FPS", "FACTOR")

@dataclass(frozen=True)
class Choice:
    id: str            # the value in Python and JSON
    label: str
    description: str


@dataclass(frozen=True)
class Cli:
    """How the command line spells a field.

    ``flags``: the option strings (default ``--field-name``); several flags of one
    field (``--euler``/``--quat``) each have their own ``parse``. ``group``: fields
    (or flags) in one group exclude each other; ``required`` makes the group (or
    the flag) required. ``sets``: other fields set when this flag is given (e.g.
    ``--fps`` sets ``target='FPS'``). ``invert``: a store-false switch
    (``--keep-scene-fps`` for ``set_scene``). ``choice_flags``: for a choice, one
    switch per choice id listed (``--rest``, ``--mean``) instead of one option, its help
    ``choice_help[id]`` (default: the choice's description).
    """
    flags: tuple[str, ...] = ()
    metavar: str | None = None
    help: str | None = None
    parse: Callable[[str, str], Any] | None = None      # (text, flag) -> value; raises InputError
    group: str | None = None
    required: bool = False
    sets: Mapping[str, Any] = dataclasses.field(default_factory=dict[str, Any])
    invert: bool = False
    choice_flags: tuple[str, ...] = ()
    choice_help: Mapping[str, str] = dataclasses.field(default_factory=dict[str, str])
    extra: tuple[tuple[str, str | None, str, Callable[[str, str], Any] | None], ...] = ()  # (flag, metavar, help, parse)


@dataclass(frozen=True)
class Spec:
    """What a field means to a person, and where it is shown."""
    kind: str
    label: str
    description: str
    unit: str = "NONE"
    min: float | None = None
    max: float | None = None
    min_exclusive: bool = False      # min itself is not allowed (a positive rate)
    soft_min: float | None = None
    soft_max: float | None = None
    precision: int | None = None
    choices: tuple[Choice, ...] = ()
    cli: Cli | None = Cli()          # None: not on the command line
    in_operator: bool = True         # a property of the operator (and its redo panel)
    in_panel: bool = True            # a sidebar setting
    shown: Callable[[Any], bool] | None = None   # whether it applies, given the options
    # How front ends present it:
    advanced: bool = False           # a rarer option: in the collapsed "Options" sub-panel or section
    drawn: Callable[[Any], bool] | None = None   # drawn only when this holds too (Blend without a Range: no outside)
    from_selection: bool = False     # empty means the selected bones: prefilled, greyed and reported from them

    type: Kind = dataclasses.field(init=False, repr=False, compare=False)    # the kind itself

    def __post_init__(self) -> None:
        if self.kind not in KIND_TYPES:
            raise ValueError(f"unknown option kind {self.kind!r}")
        if self.unit not in UNITS:
            raise ValueError(f"unknown unit {self.unit!r}")
        kind_type = KIND_TYPES[self.kind]
        kind = kind_type(tuple(c.id for c in self.choices)) if kind_type is ChoiceKind else kind_type()
        object.__setattr__(self, "type", kind)


def option(default: Any, kind: str, label: str, description: str, *, unit: str = "NONE",
           min: float | None = None, max: float | None = None, min_exclusive: bool = False,
           soft_min: float | None = None, soft_max: float | None = None, precision: int | None = None,
           choices: tuple[Choice, ...] = (), cli: Cli | None = Cli(), in_operator: bool = True,
           in_panel: bool = True, shown: Callable[[Any], bool] | None = None, advanced: bool = False,
           drawn: Callable[[Any], bool] | None = None, from_selection: bool = False) -> Any:
    """A dataclass field with its Spec (use as ``name: type = option(...)``; the keywords are Spec's)."""
    spec = Spec(kind, label, description, unit=unit, min=min, max=max, min_exclusive=min_exclusive,
                soft_min=soft_min, soft_max=soft_max, precision=precision, choices=choices, cli=cli,
                in_operator=in_operator, in_panel=in_panel, shown=shown, advanced=advanced, drawn=drawn,
                from_selection=from_selection)
    return dataclasses.field(default=default, metadata={"spec": spec})


def set_frame_range_option() -> Any:
    """The ``set_scene`` field of edits whose result has its own length: set the scene's frame range to it
    (``--keep-frame-range`` leaves it alone)."""
    return option(True, "bool", "Set Frame Range", "Set the scene's frame range to the result", advanced=True,
                  cli=Cli(flags=("--keep-frame-range",), invert=True, help="leave the scene's frame range alone"))


@dataclass(frozen=True)
class Field:
    name: str
    default: Any
    spec: Spec

    @property
    def kind(self) -> Kind:
        """What the field holds: its checks and parsing (``core.kinds``)."""
        return self.spec.type

    @property
    def flag(self) -> str:
        """The CLI's main flag for the field."""
        cli = self.spec.cli
        return cli.flags[0] if cli and cli.flags else "--" + self.name.replace("_", "-")


def fields(options_type: type) -> tuple[Field, ...]:
    """The declared fields of an options dataclass, in declaration order."""
    return tuple(Field(f.name, f.default, f.metadata["spec"]) for f in dataclasses.fields(options_type)
                 if "spec" in f.metadata)


def field(options_type: type, name: str) -> Field:
    return next(f for f in fields(options_type) if f.name == name)


def applies(options: Any, f: Field) -> bool:
    """Whether field ``f`` has an effect with these options (front ends draw only those)."""
    return f.spec.shown is None or bool(f.spec.shown(options))


class Options:
    """Base of every edit's options: validation, JSON and copies with changes."""

    def validate(self) -> Self:
        """Check every field against its declaration, then the edit's own rules; returns self."""
        for f in fields(type(self)):
            _check_field(f, getattr(self, f.name))
        self.check()
        return self

    def check(self) -> None:
        """The edit's rules between fields (override); raise InputError."""

    def to_json(self) -> dict[str, Any]:
        return {f.name: _jsonable(getattr(self, f.name)) for f in fields(type(self))}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> "Options":
        known = {f.name: f for f in fields(cls)}
        unknown = sorted(set(data) - set(known))
        if unknown:
            raise InputError(f"unknown option(s) for {cls.__name__}: {', '.join(unknown)}")
        values = {k: known[k].kind.from_json(v) for k, v in data.items()}
        return cls(**values).validate()

    def replace(self, **changes: Any) -> Self:
        return dataclasses.replace(cast(Any, self), **changes)     # every Options subclass is a dataclass


def _jsonable(value: Any) -> Any:
    return list(cast(tuple[Any, ...], value)) if isinstance(value, tuple) else value


def _check_field(f: Field, value: Any) -> None:
    f.kind.check(f.spec, value)


def choice_ids(options_type: type, name: str) -> tuple[str, ...]:
    return tuple(c.id for c in field(options_type, name).spec.choices)


def iter_shown(options: Options, names: Sequence[str] | None = None) -> Iterator[Field]:
    """The fields that apply to these options, in declaration order (or ``names`` order)."""
    all_fields = fields(type(options))
    if names is not None:
        by_name = {f.name: f for f in all_fields}
        all_fields = tuple(by_name[n] for n in names)
    return (f for f in all_fields if applies(options, f))


# --------------------------------------------------------------------------- text to values
# The command line's spellings of option values; each parser names the flag it read.

def parse_rate(text: str, flag: str) -> float:
    """A frame rate: ``30``, ``29.97`` or ``30000/1001``."""
    try:
        value = float(Fraction(text.strip())) if "/" in text else float(text)
    except (ValueError, ZeroDivisionError):
        raise InputError(f"{flag} expects a number like 30, 29.97 or 30000/1001, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"{flag} must be positive, got {text}")
    return value


def parse_frame_range(text: str, flag: str) -> tuple[float, float]:
    """``A:B``: two frame numbers Blender can hold (within +-MAX_FRAME), B not before A."""
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise InputError(f"{flag} expects A:B (two frame numbers), got {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise InputError(f"{flag} expects A:B (two finite frame numbers), got {text!r}")
    if max(abs(a), abs(b)) > MAX_FRAME:
        raise InputError(f"{flag} {text}: Blender's frames go from {-MAX_FRAME} to {MAX_FRAME}")
    if b < a:
        raise InputError(f"{flag} {text}: the end is before the start")
    return a, b
