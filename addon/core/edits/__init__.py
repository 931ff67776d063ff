"""Skeleton-level edits of Motions, one module each: ``f(motion, ...) -> Motion``.

Inputs are never modified. Each module also declares its edit's options (the one
place the CLI, operators and panels are generated from).
"""
from . import freeze, resample, splice  # noqa: F401
