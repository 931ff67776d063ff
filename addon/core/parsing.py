"""The command line's spellings of numbers and rotations (each parser names the flag it read)."""
from __future__ import annotations

import math

import numpy as np

from . import transforms
from .errors import InputError

MAX_TYPED_NUMBER = 1e9          # the size of a number typed in a list (angles, quaternion components)


def parse_numbers(text: str, n: int, flag: str) -> tuple[float, ...]:
    """``n`` comma-separated finite numbers, none larger than MAX_TYPED_NUMBER."""
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        values = ()
    if len(values) != n:
        raise InputError(f"{flag} expects {n} comma-separated numbers, got {text!r}")
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"{flag} expects {n} finite numbers, got {text!r}")
    if max(abs(v) for v in values) > MAX_TYPED_NUMBER:
        raise InputError(f"{flag} {text}: each number must be at most {MAX_TYPED_NUMBER:g} in size")
    return values


def parse_euler_degrees(text: str, flag: str) -> tuple[float, ...]:
    """``X,Y,Z[:ORDER]`` in degrees (default order XYZ) to a w-first quaternion."""
    angles, _, order = text.partition(":")
    order = (order or "XYZ").upper()
    if order not in transforms.EULER_ORDERS:
        raise InputError(f"{flag} order must be one of {', '.join(transforms.EULER_ORDERS)}, got {order!r}")
    return tuple(float(v) for v in transforms.euler_to_quat(np.radians(parse_numbers(angles, 3, flag)), order))


def parse_quaternion(text: str, flag: str) -> tuple[float, ...]:
    """``W,X,Y,Z``, normalised."""
    q = np.array(parse_numbers(text, 4, flag))
    if np.linalg.norm(q) == 0:
        raise InputError(f"{flag} must not be all zeros")
    return tuple(float(v) for v in q / np.linalg.norm(q))
