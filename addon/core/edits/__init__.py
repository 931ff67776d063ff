"""Skeleton-level edits of Motions. Each returns a new Motion; inputs are never modified."""
from .resample import output_plan, resample, retime_frame, standard_rate  # noqa: F401
from .freeze import freeze  # noqa: F401
from .splice import splice, default_splice_root  # noqa: F401
