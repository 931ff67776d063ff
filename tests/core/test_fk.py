"""addon/core/fk.py: forward kinematics, batched over frames, with Blender's bone options.

Oracles: the lecture's kinematic chain (numbers by hand), two-joint rigs whose
skeleton-space transforms are worked out by hand for each bone option (inherit
scale modes, hinge, local location off, connected), physical properties that do
not depend on how FK is written (editing a joint moves only its subtree; a rigid
motion of the root keeps every distance), and agreement between FK's independent
code paths (per-frame vs batched vs blocked, all joints vs kept joints, the fast
default-inheritance path vs the general Blender path on rigs where the options
cannot matter).
"""
import math

import numpy as np
import pytest

from addon.core import Skeleton, fk
from addon.core import transforms as tf
from addon.core.motion import constant_channel
from tests.core.skeletons import S2, chain_skeleton, deg, humanoid, qz, random_quats, rz, two_joints

S3 = math.sqrt(3.0)
S6 = math.sqrt(6.0)


def test_fk_reproduces_the_lecture_chain():
    sk = chain_skeleton()
    rot = np.stack([qz(deg(-45)), qz(deg(-30)), qz(0.0)])
    g = fk.local2global(sk, rot[None])[0]
    # By hand (see test_transforms): P1 = d1, P2 = d1 + R1 d2, P3 = d1 + R1 (d2 + R2 d3).
    p2 = [1 + 2 * S2, -1 - 2 * S2, 1]
    p3 = [1 + (math.sqrt(2) + S6) / 4, -1 - (5 * math.sqrt(2) + 3 * S6) / 4, 1]
    np.testing.assert_allclose(fk.joint_positions(g), [[1, -1, 1], p2, p3], atol=1e-12)
    np.testing.assert_allclose(g[2, :3, :3], rz(deg(-75)), atol=1e-12)
    # World origin in joint 3's frame: (-2 - (sqrt6 + 2 sqrt3)/2, -sqrt2/2, -1).
    np.testing.assert_allclose(fk.point_in_other_frame(g, [0, 0, 0], None, 2),
                               [-2 - (S6 + 2 * S3) / 2, -S2, -1], atol=1e-12)
    # The point (1,0,0) of joint 3's frame in joint 1's frame: T2 T3 p = Rz(-30)(3,-1,0) + (2,0,0).
    np.testing.assert_allclose(fk.point_in_other_frame(g, [1, 0, 0], 2, 0),
                               [1.5 + 1.5 * S3, -1.5 - S3 / 2, 0], atol=1e-12)
    # Joint 3's origin seen from joint 2's frame is d3; from the skeleton's own space, P3.
    np.testing.assert_allclose(fk.point_in_other_frame(g, [0, 0, 0], 2, 1), [2, -1, 0], atol=1e-12)
    np.testing.assert_allclose(fk.point_in_other_frame(g, [0, 0, 0], 2, None), p3, atol=1e-12)


def test_basis_matrix_by_hand():
    # [R(q) diag(s), location]: Rz(90) = [[0,-1,0],[1,0,0],[0,0,1]] with column 0 scaled by 2.
    b = fk.basis_matrices(3 * qz(deg(90)), [0, 0, 3], [2, 1, 1])           # q need not be unit
    np.testing.assert_allclose(b, [[0, -1, 0, 0], [2, 0, 0, 0], [0, 0, 1, 3], [0, 0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(fk.basis_matrices([1.0, 0, 0, 0]), np.eye(4), atol=0)
    with pytest.raises(ValueError, match="zero quaternion"):
        fk.basis_matrices(np.zeros((2, 4)))


# --------------------------------------------------------------------------- bone options, by hand
#
# A at the origin (rest identity), its child B with head (0, 1, 0). A's basis: Rz(90), scale s.

def _two_joint_pose(sk, scale_a=1.0, rot_b=(1.0, 0, 0, 0), loc_b=(0, 0, 0)):
    rot = np.stack([qz(deg(90)), np.asarray(rot_b, float)])[None]
    loc = np.array([[[0, 0, 0], loc_b]], float)
    scale = np.array([[[scale_a] * 3, [1, 1, 1]]], float)
    return fk.local2global(sk, rot, loc, scale)[0]


@pytest.mark.parametrize("mode, b_scale", [("FULL", 2), ("FIX_SHEAR", 2), ("ALIGNED", 2), ("AVERAGE", 2),
                                           ("NONE", 1), ("NONE_LEGACY", 1)])
def test_inherit_scale_modes_under_a_uniformly_scaled_parent(mode, b_scale):
    # A scaled 2 and turned Rz(90): B's head is 2 Rz(90) (0,1,0) = (-2, 0, 0) in every mode
    # (the head follows the scaled parent); B's axes are Rz(90) times 2 if it inherits scale.
    sk = two_joints(inherit_scale=["FULL", mode])
    g = _two_joint_pose(sk, scale_a=2.0)
    np.testing.assert_allclose(g[0, :3, :3], 2 * rz(deg(90)), atol=1e-12)
    np.testing.assert_allclose(g[1, :3, 3], [-2, 0, 0], atol=1e-12)
    np.testing.assert_allclose(g[1, :3, :3], b_scale * rz(deg(90)), atol=1e-12)


def test_hinge_does_not_inherit_the_parents_rotation():
    # inherit_rotation off: B keeps its rest orientation (identity) while its head still
    # follows A: Rz(90) (0,1,0) = (-1, 0, 0).
    sk = two_joints(inherit_rotation=[True, False])
    g = _two_joint_pose(sk)
    np.testing.assert_allclose(g[1, :3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(g[1, :3, 3], [-1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(_two_joint_pose(two_joints())[1, :3, :3], rz(deg(90)), atol=1e-12)


def test_local_location_off_moves_in_the_parents_axes():
    # B's rest is turned Rz(90); A is not posed here (its basis is set to identity below).
    # Location (1,0,0) in B's own rest axes is the skeleton's +Y: head (0,1,0) + (0,1,0);
    # with local location off it is the parent's +X: (0,1,0) + (1,0,0).
    rot = np.array([[[1.0, 0, 0, 0], [1, 0, 0, 0]]])
    loc = np.array([[[0.0, 0, 0], [1, 0, 0]]])
    on = fk.local2global(two_joints(rest_b=rz(deg(90))), rot, loc)[0]
    off = fk.local2global(two_joints(rest_b=rz(deg(90)), local_location=[True, False]), rot, loc)[0]
    np.testing.assert_allclose(on[1, :3, 3], [0, 2, 0], atol=1e-12)
    np.testing.assert_allclose(off[1, :3, 3], [1, 1, 0], atol=1e-12)
    np.testing.assert_allclose(off[1, :3, :3], rz(deg(90)), atol=1e-12)


@pytest.mark.parametrize("default", [True, False])
def test_connected_joints_ignore_their_location(default):
    flags = {"connected": [False, True]}
    if not default:
        flags["inherit_scale"] = ["FULL", "NONE"]           # the general (Blender) code path
    sk = two_joints(**flags)
    assert sk.is_default_inheritance == default
    g = _two_joint_pose(sk, loc_b=(5, 5, 5))
    np.testing.assert_allclose(g[1, :3, 3], [-1, 0, 0], atol=1e-12)      # as with location zero


# --------------------------------------------------------------------------- properties

def _random_channels(sk, f, seed, unit_scale=False):
    rng = np.random.default_rng(seed)
    rot = rng.normal(size=(f, sk.n_joints, 4))                       # not unit on purpose
    loc = rng.normal(size=(f, sk.n_joints, 3))
    scale = np.ones((f, sk.n_joints, 3)) if unit_scale else rng.uniform(0.5, 1.5, size=(f, sk.n_joints, 3))
    return rot, loc, scale


def test_editing_a_joint_moves_only_its_subtree():
    sk = humanoid()
    rot, loc, scale = _random_channels(sk, 4, seed=40)
    g = fk.local2global(sk, rot, loc, scale)
    j = sk.index("LeftArm")
    rot2 = rot.copy()
    rot2[:, j] = random_quats((4,), seed=41)
    g2 = fk.local2global(sk, rot2, loc, scale)
    inside = sk.subtree_mask(j)
    np.testing.assert_array_equal(g2[:, ~inside], g[:, ~inside])
    assert np.all(np.abs(g2[:, inside] - g[:, inside]).max(axis=(-1, -2)) > 1e-3)
    # Its own head does not move (a rotation turns the joint about its head).
    np.testing.assert_allclose(g2[:, j, :3, 3], g[:, j, :3, 3], atol=1e-12)


def test_rigid_motion_of_the_root_keeps_every_distance():
    sk = humanoid()
    rot, loc, _ = _random_channels(sk, 3, seed=42, unit_scale=True)
    g = fk.local2global(sk, rot, loc)
    rot2, loc2 = rot.copy(), loc.copy()
    rot2[:, 0] = random_quats((3,), seed=43)
    loc2[:, 0] += [3.0, -2.0, 7.0]
    g2 = fk.local2global(sk, rot2, loc2)

    def distances(x):
        p = fk.joint_positions(x)
        return np.linalg.norm(p[:, :, None] - p[:, None, :], axis=-1)

    np.testing.assert_allclose(distances(g2), distances(g), atol=1e-12)
    assert np.abs(fk.joint_positions(g2) - fk.joint_positions(g)).max() > 1.0     # it did move


def test_unit_scale_makes_every_inherit_scale_mode_the_default_chain():
    # With unit scales nothing is scaled, so every mode must give what the fast default path
    # gives: two independent code paths (_fk_default and the general Blender chain).
    sk = humanoid()
    rot, loc, scale = _random_channels(sk, 5, seed=44, unit_scale=True)
    want = fk.local2global(sk, rot, loc, scale)
    for mode in ("FIX_SHEAR", "ALIGNED", "AVERAGE", "NONE", "NONE_LEGACY"):
        other = Skeleton(sk.names, sk.parents, sk.rest_local2parent, inherit_scale=[mode] * sk.n_joints)
        assert not other.is_default_inheritance
        np.testing.assert_allclose(fk.local2global(other, rot, loc, scale), want, atol=1e-12, err_msg=mode)
        # With only some joints flagged too (kept joints go through the blocked general path).
        mixed = Skeleton(sk.names, sk.parents, sk.rest_local2parent,
                         inherit_scale=[mode if j % 2 else "FULL" for j in range(sk.n_joints)])
        np.testing.assert_allclose(fk.local2global(mixed, rot, loc, scale, joints=[12, 4]), want[:, [12, 4]],
                                   atol=1e-12, err_msg=mode)


def test_unit_and_absent_scales_agree():
    sk = humanoid()
    rot, loc, _ = _random_channels(sk, 3, seed=45)
    a = fk.local2global(sk, rot, loc)
    np.testing.assert_array_equal(fk.local2global(sk, rot, loc, np.ones((3, sk.n_joints, 3))), a)
    np.testing.assert_array_equal(fk.local2global(sk, rot, loc, constant_channel(np.ones((sk.n_joints, 3)), 3)), a)


def test_fk_batched_equals_per_frame():
    sk = humanoid()
    rot, loc, scale = _random_channels(sk, 7, seed=46)
    g = fk.local2global(sk, rot, loc, scale)
    for i in range(7):
        np.testing.assert_allclose(fk.local2global(sk, rot[i], loc[i], scale[i]), g[i], atol=1e-12)
    # Any batch shape: (7,) frames as (7, 1).
    np.testing.assert_array_equal(fk.local2global(sk, rot[:, None], loc[:, None], scale[:, None])[:, 0], g)


def _non_default_inheritance(sk):
    modes = ["FULL", "ALIGNED", "NONE", "AVERAGE", "FIX_SHEAR", "NONE_LEGACY"]
    return Skeleton(sk.names, sk.parents, sk.rest_local2parent,
                    inherit_scale=[modes[j % len(modes)] for j in range(sk.n_joints)],
                    inherit_rotation=[j % 4 != 3 for j in range(sk.n_joints)])


@pytest.mark.parametrize("default", [True, False])
def test_fk_kept_joints_and_out_match_the_full_chain(default):
    sk = humanoid() if default else _non_default_inheritance(humanoid())
    assert sk.is_default_inheritance == default
    f = 1500                       # several blocks of frames (a block is 8192 joint-frames)
    rot, loc, scale = _random_channels(sk, f, seed=47)
    full = fk.local2global(sk, rot, loc, scale)
    ids = [sk.index("RightHand"), sk.index("Hips"), sk.index("Spine1")]
    kept = fk.local2global(sk, rot, loc, scale, joints=ids)
    assert kept.shape == (f, 3, 4, 4)
    np.testing.assert_allclose(kept, full[:, ids], rtol=0, atol=1e-12)
    # The last frames, alone (one block), give the same as inside the long run.
    np.testing.assert_allclose(fk.local2global(sk, rot[-3:], loc[-3:], scale[-3:]), full[-3:], rtol=0, atol=1e-12)
    buf = np.full((f, sk.n_joints, 4, 4), np.nan)
    assert fk.local2global(sk, rot, loc, scale, out=buf) is buf
    np.testing.assert_array_equal(buf, full)
    with pytest.raises(ValueError, match=r"out must be a C-contiguous float64 array of shape \(1500, 3, 4, 4\)"):
        fk.local2global(sk, rot, loc, scale, joints=ids, out=buf)
    with pytest.raises(ValueError, match="joint ids must be in 0..12"):
        fk.local2global(sk, rot, loc, scale, joints=[13])


def test_fk_shape_errors():
    sk = humanoid()
    with pytest.raises(ValueError, match=r"rotations must have shape \(\.\.\., 13, 4\)"):
        fk.local2global(sk, np.ones((2, 12, 4)))
    with pytest.raises(ValueError, match=r"locations must have shape \(2, 13, 3\)"):
        fk.local2global(sk, np.ones((2, 13, 4)), np.zeros((2, 13, 4)))


# --------------------------------------------------------------------------- Blender's matrix helpers

def test_size_fix_shear_and_orthogonalize_by_hand():
    m = np.eye(4)
    m[:3, :3] = np.diag([2.0, 3.0, 4.0])
    np.testing.assert_allclose(fk.size_fix_shear(m), [2, 3, 4], atol=1e-15)
    # A shear: columns (1,0,0), (1,1,0), (0,0,1) have lengths 1, sqrt2, 1 and volume 1, so the
    # sizes are scaled by cbrt(1 / sqrt2).
    shear = np.eye(4)
    shear[0, 1] = 1.0
    np.testing.assert_allclose(fk.size_fix_shear(shear), np.array([1, math.sqrt(2), 1]) * 2 ** (-1 / 6), atol=1e-15)
    # orthogonalize_stable keeps the Y axis and makes the others perpendicular to it.
    o = fk.orthogonalize_stable(shear, normalize=True)
    np.testing.assert_allclose(o[:3, 1], [S2, S2, 0], atol=1e-15)
    np.testing.assert_allclose(o[:3, :3].T @ o[:3, :3], np.eye(3), atol=1e-12)
    r = tf.make_transform(rz(0.4), [1, 2, 3])
    np.testing.assert_allclose(fk.orthogonalize_stable(r, normalize=True), r, atol=1e-15)
