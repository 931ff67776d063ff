"""addon/core/skeleton.py: the joint tree, its parent-first ids, queries and rest transforms.

Oracles: the humanoid's tree written down by hand (HUMANOID_NAMES / HUMANOID_PARENTS,
given children-first so the parent-first order is worked out here, depth-first with
siblings in their given order), rest transforms composed by hand, and round trips.
"""
import numpy as np
import pytest

from addon.core import Skeleton
from addon.core import transforms as tf
from tests.core.skeletons import HUMANOID_HEADS, chain_skeleton, humanoid, rz, deg

# humanoid() lists joints reversed: RightHand, RightArm, LeftHand, LeftArm, Head, Neck, Spine1,
# Spine, RightLeg, RightUpLeg, LeftLeg, LeftUpLeg, Hips. Depth-first from Hips with siblings in
# that order: Hips's children are Spine, RightUpLeg, LeftUpLeg; Spine1's are RightArm, LeftArm, Neck.
PARENT_FIRST = ("Hips", "Spine", "Spine1", "RightArm", "RightHand", "LeftArm", "LeftHand", "Neck", "Head",
                "RightUpLeg", "RightLeg", "LeftUpLeg", "LeftLeg")


def test_skeleton_ids_parent_first_and_queries():
    sk = humanoid()
    assert sk.names == PARENT_FIRST
    assert sk.parents.tolist() == [-1, 0, 1, 2, 3, 2, 5, 2, 7, 0, 9, 0, 11]
    assert sk.roots == [0] and len(sk) == sk.n_joints == 13
    assert [sk.names[c] for c in sk.children("Hips")] == ["Spine", "RightUpLeg", "LeftUpLeg"]
    assert [sk.names[c] for c in sk.children("Spine1")] == ["RightArm", "LeftArm", "Neck"]
    assert sk.children("Head") == []
    assert [sk.names[j] for j in sk.subtree("Spine1")] == ["Spine1", "RightArm", "RightHand", "LeftArm",
                                                           "LeftHand", "Neck", "Head"]
    assert sk.subtree_mask("Spine1").tolist() == [False, False] + [True] * 7 + [False] * 4
    assert sk.subtree("LeftLeg") == [12]
    assert [sk.names[j] for j in sk.end_effectors] == ["RightHand", "LeftHand", "Head", "RightLeg", "LeftLeg"]
    assert [sk.names[a] for a in sk.ancestors("Head")] == ["Neck", "Spine1", "Spine", "Hips"]
    assert sk.ancestors("Hips") == [] and sk.depth("Head") == 4 and sk.depth("Hips") == 0
    assert sk.index("Neck") == 7 and sk.index(7) == 7 and sk.index(np.int64(0)) == 0
    assert "Neck" in sk and "Tail" not in sk
    with pytest.raises(KeyError, match="no joint named 'Tail'"):
        sk.index("Tail")
    with pytest.raises(KeyError, match="joint id 13 out of range 0..12"):
        sk.index(13)
    with pytest.raises(KeyError, match="out of range"):
        sk.index(-1)


def test_rest_global_of_the_lecture_chain_by_hand():
    # Rest offsets only: the globals are the running sums (1,-1,1), (3,-1,1), (5,-2,1).
    g = chain_skeleton().rest_global
    np.testing.assert_array_equal(g[:, :3, 3], [[1, -1, 1], [3, -1, 1], [5, -2, 1]])
    np.testing.assert_array_equal(g[:, :3, :3], np.broadcast_to(np.eye(3), (3, 3, 3)))


def test_from_rest_global_by_hand():
    # Parent at (0,0,1) turned Rz(90); child at (0,1,1) with the same orientation. Relative to
    # the parent the child sits at Rz(90)^T (0,1,0) = (1,0,0), unrotated.
    rest = np.stack([tf.make_transform(rz(deg(90)), [0, 0, 1]), tf.make_transform(rz(deg(90)), [0, 1, 1])])
    sk = Skeleton.from_rest_global(["child", "parent"], ["parent", None], rest[::-1],
                                   inherit_rotation=[False, True], inherit_scale=["NONE", "FULL"])
    assert sk.names == ("parent", "child")
    np.testing.assert_allclose(sk.rest_local2parent[1], tf.make_transform(np.eye(3), [1, 0, 0]), atol=1e-15)
    np.testing.assert_array_equal(sk.rest_local2parent[0], rest[0])
    np.testing.assert_allclose(sk.rest_global, rest, atol=1e-15)
    # Flags follow their joints through the reordering.
    assert sk.inherit_rotation.tolist() == [True, False]
    assert sk.inherit_scale == ("FULL", "NONE")
    assert not sk.is_default_inheritance


def test_skeleton_rest_round_trip():
    sk = humanoid()
    again = Skeleton.from_rest_global(sk.names, [None if p < 0 else sk.names[p] for p in sk.parents],
                                      sk.rest_global)
    assert again.names == sk.names
    np.testing.assert_allclose(again.rest_local2parent, sk.rest_local2parent, atol=1e-12)
    # Rest heads are where humanoid() put them.
    np.testing.assert_allclose(sk.rest_global[:, :3, 3], [HUMANOID_HEADS[n] for n in sk.names], atol=1e-12)


def test_defaults_size_and_read_only_arrays():
    sk = humanoid()
    assert sk.is_default_inheritance
    assert sk.inherit_rotation.all() and sk.local_location.all() and not sk.connected.any()
    assert sk.inherit_scale == ("FULL",) * 13
    # Largest extent of the rest heads: z from 0.5 (knees) to 1.6 (head) = 1.1; x spans 1.0.
    assert sk.size() == pytest.approx(1.1, abs=1e-12)
    for arr in (sk.parents, sk.rest_local2parent, sk.inherit_rotation, sk.local_location, sk.connected):
        with pytest.raises(ValueError, match="read-only"):
            arr[...] = arr
    one = Skeleton(["only"], [-1], np.eye(4)[None])
    assert one.size() == 1e-9 and one.roots == [0] and one.end_effectors == [0]


def test_skeleton_rejects_bad_order_and_shapes():
    eye2 = np.tile(np.eye(4), (2, 1, 1))
    with pytest.raises(ValueError, match="parent-before-child"):
        Skeleton(["a", "b"], [1, -1], eye2)
    with pytest.raises(ValueError, match="parent-before-child"):
        Skeleton(["a", "b"], [-1, 1], eye2)              # its own parent
    with pytest.raises(ValueError, match=r"\(2, 4, 4\)"):
        Skeleton(["a", "b"], [-1, 0], np.eye(4))
    with pytest.raises(ValueError, match=r"parents must have shape \(2,\)"):
        Skeleton(["a", "b"], [-1], eye2)
    with pytest.raises(ValueError, match="repeated: a"):
        Skeleton(["a", "a"], [-1, 0], eye2)
    with pytest.raises(ValueError, match="inherit_scale"):
        Skeleton(["a", "b"], [-1, 0], eye2, inherit_scale=["FULL", "SOMETIMES"])
    with pytest.raises(ValueError, match=r"per-joint flags must have shape \(2,\)"):
        Skeleton(["a", "b"], [-1, 0], eye2, connected=[True])
    with pytest.raises(ValueError, match="unknown parent 'z'"):
        Skeleton.from_rest_global(["a", "b"], [None, "z"], eye2)
    with pytest.raises(ValueError, match="parent cycle: a, b"):
        Skeleton.from_rest_global(["a", "b", "c"], ["b", "a", None], np.tile(np.eye(4), (3, 1, 1)))
