"""Mirror: a whole action played by the other side, left to right, as Blender's Paste X-Flipped does
one frame at a time.

Bones are paired by name (``core.mirror.pair_bones``: Blender's ``flip_name`` rule, ``.L``/``.R``,
``_l``/``_r``, ``l_``/``r_``, Left/Right words, and namespaced ``mixamorig:LeftArm``), extended and
overridden by an explicit map; every other bone is a centre bone, reflected onto itself. Each bone
takes its partner's motion reflected across the armature's plane normal to ``axis`` (X: Blender's
convention), rest and roll accounted for (``core.mirror.mirror_motion``).
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from ..edit import EditSpec
from ..errors import InputError
from ..mirror import map_parts, mirror_motion
from ..motion import Motion
from ..options import Choice, Cli, Options, option

AXIS_CHOICES = (Choice("x", "X", "Across the armature's YZ plane (left and right, Blender's convention)"),
                Choice("y", "Y", "Across the armature's XZ plane (front and back)"),
                Choice("z", "Z", "Across the armature's XY plane (up and down)"))


def parse_map(text: str, flag: str) -> str:
    """The map's text, checked for form (``auto``, or ``A:B,C:D``); the names are checked on the armature."""
    map_parts(text, flag)
    return text.strip()


@dataclass(frozen=True)
class MirrorOptions(Options):
    """Mirror: every bone plays its left/right partner's motion reflected."""
    action: str = option("", "action", "Action", "Source action (default: the armature's current one)",
                         cli=Cli(flags=("--action",), metavar="X", help="action to read (default: the armature's)"))
    bone_map: str = option("auto", "str", "Map", "Bone pairs: auto (by name: .L/.R, _L/_R, Left/Right, l_/r_), "
                           "and LEFT:RIGHT pairs separated by commas that extend or override them",
                           cli=Cli(flags=("--map",), metavar="auto|L:R,...", parse=parse_map,
                                   help="bone pairs: auto (by name), or LEFT:RIGHT,... added to the automatic ones"))
    axis: str = option("x", "choice", "Axis", "The armature's axis across which to mirror", choices=AXIS_CHOICES,
                       advanced=True)

    def check(self) -> None:
        map_parts(self.bone_map, "--map")


SPEC = EditSpec(name="mirror", options=MirrorOptions, label="Mirror Action",
                description="Mirror the action left to right: each bone plays its partner's motion reflected",
                operator="mirror_action", icon="MOD_MIRROR", button="Mirror Action")


def mirror(motion: Motion, options: MirrorOptions, *, pairs: Mapping[str, str]) -> Motion:
    """``motion`` mirrored across ``options.axis``; ``pairs`` {left: right} (``Pairing.as_dict``)."""
    missing = [n for p in pairs.items() for n in p if n not in motion.skeleton]
    if missing:
        raise InputError(f"no bone named {', '.join(repr(n) for n in missing)}")
    return mirror_motion(motion, pairs, options.axis)
