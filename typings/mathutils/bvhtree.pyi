# What the add-on uses of mathutils.bvhtree (Blender's BVH tree of triangles): ray casts on a ground mesh.
from collections.abc import Sequence
from typing import Any

class BVHTree:
    @classmethod
    def FromPolygons(cls, vertices: Sequence[Sequence[float]], polygons: Sequence[Sequence[int]],
                     all_triangles: bool = ..., epsilon: float = ...) -> BVHTree: ...
    def ray_cast(self, origin: Sequence[float], direction: Sequence[float],
                 distance: float = ...) -> tuple[Any, Any, int | None, float | None]: ...
