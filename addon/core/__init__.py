"""Motion Toolkit's core: skeletons, transforms, motions, FK and edits. numpy only, no bpy."""
from . import transforms, skeleton, motion, fk  # noqa: F401
from .skeleton import Skeleton  # noqa: F401
from .motion import Motion, Pose  # noqa: F401
