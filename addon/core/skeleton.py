"""Skeleton: a joint tree with rest transforms.

Joint ids run 0..n-1 in parent-before-child order (a parent's id is smaller than
its children's), so forward kinematics is one pass over the ids. Each joint's
rest transform is stored relative to its parent (``rest_local2parent``; for a
root, relative to the skeleton's space). In Blender terms ``rest_local2parent``
is ``parent.matrix_local^-1 @ bone.matrix_local`` and ``rest_global`` is
``bone.matrix_local``.

Per-joint inheritance flags mirror Blender's bone options; the defaults (inherit
rotation and full scale, local location, not connected) give the textbook chain
``G_j = G_parent @ rest_local2parent_j @ local_j``.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, TypeAlias

import numpy as np
import numpy.typing as npt

from . import transforms as tf
from .arrays import Bools, Ints
from .transforms import Matrix4

INHERIT_SCALE_MODES = ("FULL", "FIX_SHEAR", "ALIGNED", "AVERAGE", "NONE", "NONE_LEGACY")

# A flag not given: None, which ``Skeleton.__post_init__`` replaces by the default for every joint.
DEFAULT: Any = None

JointRef: TypeAlias = int | np.integer[Any] | str   # a joint id (0..J-1, parent-first) or its name


@dataclass(frozen=True, eq=False)
class Skeleton:
    """Joints in parent-first order. Given as sequences; stored as a tuple and read-only arrays.

    A flag left None (``DEFAULT``) takes its default for every joint (shown in brackets):
    ``__post_init__`` stores every flag as an array (a tuple for the scale modes).
    """
    names: tuple[str, ...]                          # (J,) unique
    parents: Ints                                   # (J,) int64, -1 for roots
    rest_local2parent: Matrix4                      # (J, 4, 4)
    inherit_rotation: Bools = DEFAULT               # (J,) bool [True]
    inherit_scale: tuple[str, ...] = DEFAULT        # (J,) of INHERIT_SCALE_MODES ["FULL"]
    local_location: Bools = DEFAULT                 # (J,) bool [True]
    connected: Bools = DEFAULT                      # (J,) bool [False]: location channels are ignored
    _index: dict[str, int] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = len(self.names)
        parents = np.asarray(self.parents, dtype=np.int64).reshape(-1)
        rest = np.asarray(self.rest_local2parent, dtype=np.float64)
        if parents.shape != (n,):
            raise ValueError(f"parents must have shape ({n},), got {parents.shape}")
        if rest.shape != (n, 4, 4):
            raise ValueError(f"rest_local2parent must have shape ({n}, 4, 4), got {rest.shape}")
        if len(set(self.names)) != n:
            dup = sorted({x for x in self.names if list(self.names).count(x) > 1})
            raise ValueError(f"joint names must be unique; repeated: {', '.join(dup)}")
        bad = np.flatnonzero((parents >= np.arange(n)) | (parents < -1))
        if bad.size:
            j = int(bad[0])
            raise ValueError(f"joint {self.names[j]!r} (id {j}) has parent id {parents[j]}: "
                             "ids must be in parent-before-child order")
        set_ = object.__setattr__
        set_(self, "names", tuple(self.names))
        set_(self, "parents", parents)
        set_(self, "rest_local2parent", rest)
        set_(self, "inherit_rotation", _flags(self.inherit_rotation, n, True))
        set_(self, "local_location", _flags(self.local_location, n, True))
        set_(self, "connected", _flags(self.connected, n, False))
        set_(self, "inherit_scale", _scale_modes(self.inherit_scale, n))
        set_(self, "_index", {name: i for i, name in enumerate(self.names)})
        for arr in (self.parents, self.rest_local2parent, self.inherit_rotation,
                    self.local_location, self.connected):
            arr.setflags(write=False)

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_rest_global(cls, names: Sequence[str], parent_names: Sequence[str | None], rest_global: Matrix4,
                         **flags: Sequence[bool] | None) -> Skeleton:
        """Build from armature-space rest matrices, reordering joints parent-first.

        ``parent_names[i]`` is the parent of ``names[i]`` or None. Flag arrays in
        ``flags`` follow the order of ``names`` and are reordered with them.
        """
        names = list(names)
        rest_global = np.asarray(rest_global, dtype=np.float64)
        pos = {n: i for i, n in enumerate(names)}
        for n, p in zip(names, parent_names):
            if p is not None and p not in pos:
                raise ValueError(f"joint {n!r} has unknown parent {p!r}")
        order = _parent_first_order(names, parent_names)
        new_id = {names[i]: k for k, i in enumerate(order)}
        parents = np.array([-1 if (parent := parent_names[i]) is None else new_id[parent] for i in order])
        glob = rest_global[order]
        local = glob.copy()
        has_parent = parents >= 0
        local[has_parent] = tf.affine_inverse(glob[parents[has_parent]]) @ glob[has_parent]
        reordered: dict[str, Any] = {k: (None if v is None else [v[i] for i in order]) for k, v in flags.items()}
        return cls(tuple(names[i] for i in order), parents, local, **reordered)

    # ----------------------------------------------------------------- queries
    @property
    def n_joints(self) -> int:
        return len(self.names)

    def __len__(self) -> int:
        return len(self.names)

    def index(self, name_or_id: JointRef) -> int:
        """Joint id for a name (or an id, checked)."""
        if isinstance(name_or_id, (int, np.integer)):
            if not 0 <= name_or_id < len(self.names):
                raise KeyError(f"joint id {name_or_id} out of range 0..{len(self.names) - 1}")
            return int(name_or_id)
        try:
            return self._index[name_or_id]
        except KeyError:
            raise KeyError(f"no joint named {name_or_id!r}") from None

    def __contains__(self, name: object) -> bool:
        return name in self._index

    @property
    def roots(self) -> list[int]:
        return [int(j) for j in np.flatnonzero(self.parents < 0)]

    def children(self, joint: JointRef) -> list[int]:
        j = self.index(joint)
        return [int(c) for c in np.flatnonzero(self.parents == j)]

    @property
    def end_effectors(self) -> list[int]:
        """Joints without children (the leaves of the tree)."""
        has_child = np.zeros(len(self.names), bool)
        has_child[self.parents[self.parents >= 0]] = True
        return [int(j) for j in np.flatnonzero(~has_child)]

    def subtree(self, joint: JointRef) -> list[int]:
        """Ids of ``joint`` and all its descendants, ascending (parent-first)."""
        inside = self.subtree_mask(joint)
        return [int(j) for j in np.flatnonzero(inside)]

    def subtree_mask(self, joint: JointRef) -> Bools:
        """(J,) bool: True for ``joint`` and all its descendants."""
        j = self.index(joint)
        inside = np.zeros(len(self.names), bool)
        inside[j] = True
        for k in range(j + 1, len(self.names)):  # parent-first order: one pass suffices
            p = self.parents[k]
            inside[k] = p >= 0 and inside[p]
        return inside

    def ancestors(self, joint: JointRef) -> list[int]:
        """Ids from the joint's parent up to its root."""
        out: list[int] = []
        p = self.parents[self.index(joint)]
        while p >= 0:
            out.append(int(p))
            p = self.parents[p]
        return out

    def depth(self, joint: JointRef) -> int:
        return len(self.ancestors(joint))

    @property
    def rest_global(self) -> Matrix4:
        """(J, 4, 4) rest transforms in skeleton space (Blender's ``matrix_local``)."""
        out = self.rest_local2parent.copy()
        for j, p in enumerate(self.parents):
            if p >= 0:
                out[j] = out[p] @ self.rest_local2parent[j]
        return out

    @property
    def is_default_inheritance(self) -> bool:
        """True when every joint uses the textbook chain (no special bone options)."""
        return (bool(self.inherit_rotation.all()) and bool(self.local_location.all())
                and all(m == "FULL" for m in self.inherit_scale))

    def size(self) -> float:
        """A length scale: the largest extent of the rest joint positions (at least 1e-9)."""
        p = self.rest_global[:, :3, 3]
        return float(max(np.ptp(p, axis=0).max(initial=0.0), 1e-9))


def _flags(value: npt.ArrayLike | None, n: int, default: bool) -> Bools:
    """(n,) bool flags, a copy of ``value`` or ``default`` for every joint."""
    if value is None:
        return np.full(n, default, dtype=bool)
    arr = np.asarray(value, dtype=bool).reshape(-1).copy()
    if arr.shape != (n,):
        raise ValueError(f"per-joint flags must have shape ({n},), got {arr.shape}")
    return arr


def _scale_modes(value: Sequence[str] | None, n: int) -> tuple[str, ...]:
    """One of INHERIT_SCALE_MODES per joint, "FULL" for every joint by default."""
    modes = ("FULL",) * n if value is None else tuple(value)
    unknown = set(modes) - set(INHERIT_SCALE_MODES)
    if len(modes) != n or unknown:
        raise ValueError(f"inherit_scale must list one of {INHERIT_SCALE_MODES} per joint")
    return modes


def _parent_first_order(names: list[str], parent_names: Sequence[str | None]) -> list[int]:
    """Depth-first order keeping siblings in their given order; rejects cycles."""
    kids: dict[str | None, list[int]] = {}
    for i, p in enumerate(parent_names):
        kids.setdefault(p, []).append(i)
    order: list[int] = []
    stack = list(reversed(kids.get(None, [])))
    while stack:
        i = stack.pop()
        order.append(i)
        stack.extend(reversed(kids.get(names[i], [])))
    if len(order) != len(names):
        missing = sorted(set(range(len(names))) - set(order))
        raise ValueError(f"joints in a parent cycle: {', '.join(names[i] for i in missing)}")
    return order
