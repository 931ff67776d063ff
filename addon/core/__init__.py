"""Motion Toolkit's core: skeletons, transforms, motions, FK and edits. numpy only, no bpy."""
from . import transforms, skeleton, motion, fk
from .skeleton import Skeleton
from .motion import Motion, Pose

__all__ = ["transforms", "skeleton", "motion", "fk", "Skeleton", "Motion", "Pose"]
