"""The body's parts found from the pose and the topology, never from names.

A skeleton's top joint is not always the body: glTF files put a static ``_rootJoint``
above the hips, game rigs a reference ``root`` on the floor, some BVH exporters a joint
whose channels are zero on every frame. What moves the character through the world is
the **pelvis**: the joint where the chain to the head and the chain to the feet part.
Edits that align, compare or turn whole bodies (transition, splice's HEADING space,
the cut search, foot contacts relative to the body's travel) work on it.

Positions are (J, 3) joint positions in a space where ``up`` is up: the world (a frame
of the motion posed by the adapter with the object's matrix), never the armature's own
space, whose up may be +Y (FBX) or anything (a BVH lying along X in rest).
"""
from __future__ import annotations

import numpy as np

from .arrays import Bools, Floats
from .skeleton import Skeleton
from .transforms import Vector3


def body_root(skeleton: Skeleton, positions: Vector3, up: Vector3) -> int:
    """The pelvis: the deepest joint whose subtree holds both the head and the lowest end effector.

    The head is the highest end effector and the foot the lowest in ``positions`` (one pose,
    in a space where ``up`` is up). Where they do not part (a single chain, one end
    effector), the first joint below the top root that branches, or the top root itself.
    """
    ends = skeleton.end_effectors
    h = np.asarray(positions, float) @ (np.asarray(up, float) / np.linalg.norm(up))
    head = max(ends, key=lambda e: h[e])
    foot = min(ends, key=lambda e: h[e])
    if head != foot:
        return common_ancestor(skeleton, [head, foot])
    top = skeleton.roots[0]
    branching = [j for j in skeleton.subtree(top) if len(skeleton.children(j)) > 1]
    return branching[0] if branching else top


def common_ancestor(skeleton: Skeleton, joints: list[int]) -> int:
    """The deepest joint whose subtree holds every joint of ``joints`` (a joint holds itself)."""
    common = set([joints[0]] + skeleton.ancestors(joints[0]))
    for j in joints[1:]:
        common &= set([j] + skeleton.ancestors(j))
    if not common:
        raise ValueError("the joints are in different trees")
    return max(common, key=skeleton.depth)



def placement_joint(skeleton: Skeleton, body: int, moving: Bools | None = None) -> int:
    """The joint that places the body in its skeleton: the highest joint from the top down to ``body``
    (the pelvis) that moves (``moving``: per joint, whether its channels change over the clips; None:
    only the pelvis moves), or the nearest joint above that one that is not connected, when its own
    location is ignored. Edits move the body through that joint's channels: a static reference root
    above it (a BVH 'Reference', glTF's ``_rootJoint``) keeps its channels, and a root that carries
    the motion (a game rig's root motion) moves with the body, so that no two joints hold offsets
    that compensate each other."""
    path = [body] + skeleton.ancestors(body)               # the pelvis up to the top
    j = body
    if moving is not None:
        j = next((k for k in reversed(path) if moving[k]), body)
    while skeleton.connected[j] and skeleton.parents[j] >= 0:
        j = int(skeleton.parents[j])
    return j


def moving_joints(rotations: Floats, locations: Floats) -> Bools:
    """(J,) whether each joint's rotation or location changes over the (F, J, .) channels."""
    def varies(a: Floats) -> Bools:
        a = np.asarray(a, float)
        return (a.max(axis=0) - a.min(axis=0)).max(axis=-1) > 1e-9 if len(a) else np.zeros(a.shape[1], bool)
    return varies(rotations) | varies(locations)


def chain_length(skeleton: Skeleton, top: int, bottom: int) -> float:
    """The rest length of the chain from ``top`` down to ``bottom`` (the sum of its bones' offsets):
    a leg's length, whatever pose the rest is in."""
    path = [bottom] + skeleton.ancestors(bottom)
    if top not in path:
        raise ValueError(f"joint {skeleton.names[bottom]!r} is not below {skeleton.names[top]!r}")
    below = path[:path.index(top)]
    return float(sum(np.linalg.norm(skeleton.rest_local2parent[j, :3, 3]) for j in below))
