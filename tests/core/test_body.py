"""The pelvis found from the pose and the topology: hand-built skeletons with the answer known."""
import numpy as np
import pytest

from addon.core import Skeleton
from addon.core.body import body_root, common_ancestor

Z = np.array([0.0, 0.0, 1.0])
Y = np.array([0.0, 1.0, 0.0])

# name: (parent, head position in a Z-up world)
BODY = {
    "Hips": (None, (0, 0, 1.0)),
    "Spine": ("Hips", (0, 0, 1.2)), "Head": ("Spine", (0, 0, 1.7)),
    "LArm": ("Spine", (0.2, 0, 1.5)), "LHand": ("LArm", (0.7, 0, 1.5)),
    "RArm": ("Spine", (-0.2, 0, 1.5)), "RHand": ("RArm", (-0.7, 0, 1.5)),
    "LLeg": ("Hips", (0.1, 0, 0.95)), "LFoot": ("LLeg", (0.1, 0, 0.05)),
    "RLeg": ("Hips", (-0.1, 0, 0.95)), "RFoot": ("RLeg", (-0.1, 0, 0.05)),
}


def skeleton(joints: dict) -> tuple:
    names = list(joints)
    rest = np.tile(np.eye(4), (len(names), 1, 1))
    rest[:, :3, 3] = [joints[n][1] for n in names]
    sk = Skeleton.from_rest_global(names, [joints[n][0] for n in names], rest)
    return sk, sk.rest_global[:, :3, 3]


def with_reference_roots(*names: str) -> dict:
    """BODY under a chain of static joints on the floor (glTF's _rootJoint, a game rig's root)."""
    out, parent = {}, None
    for n in names:
        out[n] = (parent, (0, 0, 0))
        parent = n
    out.update({n: (p if p is not None else parent, h) for n, (p, h) in BODY.items()})
    return out


@pytest.mark.parametrize("roots", [(), ("_rootJoint",), ("Reference", "Root")])
def test_the_pelvis_whatever_sits_above_it(roots):
    sk, p = skeleton(with_reference_roots(*roots))
    assert sk.names[body_root(sk, p, Z)] == "Hips"


def test_up_comes_from_the_caller_not_the_skeleton():
    """The same body lying along Y in its own space (a Y-up FBX armature): with Z as up the
    'head' would be a hand; with the caller's up (+Y here) it is the pelvis again."""
    sk, p = skeleton(BODY)
    turned = p[:, [0, 2, 1]]          # Z-up heights now along Y
    assert sk.names[body_root(sk, turned, Y)] == "Hips"


def test_fingers_below_the_hips_do_not_matter():
    """Arms hanging below the hips (131_01's rest): the lowest end effector is still a foot."""
    joints = dict(BODY)
    joints["LHand"] = ("LArm", (0.25, 0, 0.8))
    joints["RHand"] = ("RArm", (-0.25, 0, 0.8))
    sk, p = skeleton(joints)
    assert sk.names[body_root(sk, p, Z)] == "Hips"


def test_a_chain_has_its_top_as_the_body():
    sk, p = skeleton({"A": (None, (0, 0, 0)), "B": ("A", (0, 0, 1)), "C": ("B", (0, 0, 2))})
    assert body_root(sk, p, Z) == 0


def test_common_ancestor():
    sk, _ = skeleton(BODY)
    i = sk.index
    assert common_ancestor(sk, [i("LHand"), i("RHand")]) == i("Spine")
    assert common_ancestor(sk, [i("LHand"), i("LFoot")]) == i("Hips")
    assert common_ancestor(sk, [i("LHand"), i("LArm")]) == i("LArm")


def test_placement_joint_is_the_pelvis_or_the_first_free_joint_above_it():
    from addon.core.body import placement_joint
    sk, p = skeleton(with_reference_roots("_rootJoint"))
    assert sk.names[placement_joint(sk, body_root(sk, p, Z))] == "Hips"
    connected = np.array([name == "Hips" for name in sk.names])   # a pelvis whose location Blender ignores
    rigid = Skeleton(sk.names, sk.parents, sk.rest_local2parent, connected=connected)
    assert rigid.names[placement_joint(rigid, rigid.index("Hips"))] == "_rootJoint"


def test_chain_length_sums_the_rest_offsets():
    from addon.core.body import chain_length
    sk, _ = skeleton(BODY)
    assert chain_length(sk, sk.index("Hips"), sk.index("LFoot")) == pytest.approx(np.hypot(0.1, 0.05) + 0.9)
    with pytest.raises(ValueError, match="is not below"):
        chain_length(sk, sk.index("LLeg"), sk.index("RFoot"))


def test_placement_joint_is_the_highest_joint_that_moves():
    from addon.core.body import moving_joints, placement_joint
    sk, p = skeleton(with_reference_roots("Reference", "Root"))
    hips = sk.index("Hips")
    rot = np.tile([1.0, 0.0, 0.0, 0.0], (4, sk.n_joints, 1))
    loc = np.zeros((4, sk.n_joints, 3))
    loc[:, hips, 0] = np.arange(4)                                 # only the pelvis travels
    assert sk.names[placement_joint(sk, hips, moving_joints(rot, loc))] == "Hips"
    loc[:, sk.index("Root"), 1] = np.arange(4)                     # root motion on 'Root'
    assert sk.names[placement_joint(sk, hips, moving_joints(rot, loc))] == "Root"
