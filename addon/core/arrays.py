"""The core's array types, for the type checker: numpy arrays by dtype, any shape.

The shape conventions (quaternions w first, 4x4 matrices acting on column vectors, ...) are
owned by ``transforms``, whose aliases are these with the trailing axes named in a comment.
"""
from __future__ import annotations

from typing import Any, TypeAlias

import numpy as np
import numpy.typing as npt

Floats: TypeAlias = npt.NDArray[np.float64]   # positions, angles, times, weights, costs
Ints: TypeAlias = npt.NDArray[np.intp]        # joint indices, frame indices, parents (-1: none)
Bools: TypeAlias = npt.NDArray[np.bool_]      # masks: per frame, per joint, per channel
Integer: TypeAlias = "int | np.integer[Any]"  # one index, a Python int or a numpy scalar


def einsum(subscripts: str, *operands: Floats) -> Floats:
    """``np.einsum`` on float arrays, typed (numpy 1.26's stubs leave its overloads partly unknown)."""
    out: Floats = np.einsum(subscripts, *operands)  # pyright: ignore[reportUnknownMemberType]
    return out


def cross(a: Floats, b: Floats) -> Floats:
    """``np.cross`` over the last axis, typed (numpy 1.26's stubs leave its result unknown)."""
    out: Floats = np.cross(a, b)  # pyright: ignore[reportUnknownVariableType]
    return out
