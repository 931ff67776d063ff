"""Skeletons, motions and hand-written rotations shared by the core tests.

Every builder is deterministic: a random draw comes from a generator made inside the
function from its ``seed`` parameter, so a test gets the same inputs whichever tests
run before it (``-k``, ``-x``, reordering). There is no module-level random state.

The rotation helpers (``rx``, ``qz``, ...) are the textbook definitions typed in by
hand, independent of ``addon.core.transforms``: tests use them to write down expected
values.
"""
import math

import numpy as np

from addon.core import Motion, Skeleton
from addon.core import transforms as tf
from addon.core.motion import constant_channel

S2 = math.sqrt(2.0) / 2.0       # cos 45 deg = sin 45 deg
IDENTITY_Q = np.array([1.0, 0.0, 0.0, 0.0])


# --------------------------------------------------------------------------- hand-written rotations

def _elementary(angle, i):
    """Right-handed rotation by ``angle`` (radians, any shape) about axis i, as (..., 3, 3)."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    j, k = (i + 1) % 3, (i + 2) % 3
    m = np.zeros(a.shape + (3, 3))
    m[..., i, i] = 1.0
    m[..., j, j] = c
    m[..., k, k] = c
    m[..., j, k] = -s
    m[..., k, j] = s
    return m


def rx(angle):
    """[[1, 0, 0], [0, c, -s], [0, s, c]]"""
    return _elementary(angle, 0)


def ry(angle):
    """[[c, 0, s], [0, 1, 0], [-s, 0, c]]"""
    return _elementary(angle, 1)


def rz(angle):
    """[[c, -s, 0], [s, c, 0], [0, 0, 1]]"""
    return _elementary(angle, 2)


def _axis_quat(angle, i):
    a = np.asarray(angle, dtype=float)
    q = np.zeros(a.shape + (4,))
    q[..., 0] = np.cos(a / 2)
    q[..., 1 + i] = np.sin(a / 2)
    return q


def qx(angle):
    """(cos a/2, sin a/2, 0, 0): rotation by ``angle`` about +X."""
    return _axis_quat(angle, 0)


def qy(angle):
    return _axis_quat(angle, 1)


def qz(angle):
    return _axis_quat(angle, 2)


def deg(x):
    return math.radians(x)


def random_quats(shape, seed=7):
    """Unit quaternions, uniformly distributed over rotations."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=tuple(shape) + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


# --------------------------------------------------------------------------- skeletons

def chain_skeleton():
    """The lecture's 3-joint chain: rest offsets d1 = (1, -1, 1), d2 = (2, 0, 0), d3 = (2, -1, 0)."""
    rest = np.zeros((3, 4, 4))
    rest[:] = np.eye(4)
    rest[:, :3, 3] = [[1, -1, 1], [2, 0, 0], [2, -1, 0]]
    return Skeleton(["j1", "j2", "j3"], [-1, 0, 1], rest)


def two_joints(rest_a=None, rest_b=None, head_a=(0.0, 0.0, 0.0), head_b=(0.0, 1.0, 0.0), **flags):
    """Root "A" and its child "B", from their skeleton-space rest rotations (3x3) and heads.

    rest_local2parent of B is written out by hand: [A^T B, A^T (head_b - head_a)].
    """
    a = np.eye(3) if rest_a is None else np.asarray(rest_a, float)
    b = np.eye(3) if rest_b is None else np.asarray(rest_b, float)
    local = np.zeros((2, 4, 4))
    local[:] = np.eye(4)
    local[0, :3, :3], local[0, :3, 3] = a, head_a
    local[1, :3, :3] = a.T @ b
    local[1, :3, 3] = a.T @ (np.asarray(head_b, float) - np.asarray(head_a, float))
    return Skeleton(["A", "B"], [-1, 0], local, **flags)


HUMANOID_NAMES = ["Hips", "LeftUpLeg", "LeftLeg", "RightUpLeg", "RightLeg", "Spine", "Spine1", "Neck", "Head",
                  "LeftArm", "LeftHand", "RightArm", "RightHand"]
HUMANOID_PARENTS = [None, "Hips", "LeftUpLeg", "Hips", "RightUpLeg", "Hips", "Spine", "Spine1", "Neck",
                    "Spine1", "LeftArm", "Spine1", "RightArm"]
HUMANOID_HEADS = {"Hips": (0, 0, 1), "LeftUpLeg": (0.1, 0, 0.95), "LeftLeg": (0.1, 0, 0.5),
                  "RightUpLeg": (-0.1, 0, 0.95), "RightLeg": (-0.1, 0, 0.5), "Spine": (0, 0, 1.1),
                  "Spine1": (0, 0, 1.3), "Neck": (0, 0, 1.5), "Head": (0, 0, 1.6), "LeftArm": (0.2, 0, 1.45),
                  "LeftHand": (0.5, 0, 1.45), "RightArm": (-0.2, 0, 1.45), "RightHand": (-0.5, 0, 1.45)}


def humanoid(seed=3):
    """A 13-joint humanoid (Z up) with random rest orientations, listed children-first.

    The joints are given to ``Skeleton.from_rest_global`` in the reverse of
    HUMANOID_NAMES on purpose, so it must reorder them parent-first.
    """
    rng = np.random.default_rng(seed)
    order = list(reversed(HUMANOID_NAMES))
    rest = np.zeros((len(order), 4, 4))
    rest[:] = np.eye(4)
    q = rng.normal(size=(len(order), 4))
    rest[:, :3, :3] = tf.quat_to_matrix(q / np.linalg.norm(q, axis=-1, keepdims=True))
    rest[:, :3, 3] = [HUMANOID_HEADS[n] for n in order]
    parents = [HUMANOID_PARENTS[HUMANOID_NAMES.index(n)] for n in order]
    return Skeleton.from_rest_global(order, parents, rest)


def other_rest(sk, seed=4):
    """The same joint names and tree with other rest orientations (offsets 1.1 times longer)."""
    rng = np.random.default_rng(seed)
    rest = sk.rest_global.copy()
    q = rng.normal(size=(sk.n_joints, 4))
    rest[:, :3, :3] = tf.quat_to_matrix(q / np.linalg.norm(q, axis=-1, keepdims=True))
    rest[:, :3, 3] *= 1.1
    return Skeleton.from_rest_global(sk.names, [None if p < 0 else sk.names[p] for p in sk.parents], rest)


# --------------------------------------------------------------------------- motions

def smooth_motion(sk, n=121, fps=120.0, seed=0):
    """Smoothly varying rotations (random fixed axes, sinusoidal angles) and a moving root."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fps
    axes = rng.normal(size=(sk.n_joints, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    freq = rng.uniform(0.3, 1.5, sk.n_joints)
    amp = rng.uniform(0.2, 1.2, sk.n_joints)
    phase = rng.uniform(0, 6, sk.n_joints)
    half = 0.5 * amp * np.sin(2 * np.pi * freq * t[:, None] + phase)          # (n, J) half-angles
    rot = np.concatenate([np.cos(half)[..., None], np.sin(half)[..., None] * axes], -1)
    loc = np.zeros((n, sk.n_joints, 3))
    loc[:, 0] = np.stack([np.sin(t), -t, 0.05 * np.cos(5 * t)], -1)
    return Motion(sk, fps, rot, loc)


def with_constant_channels(m):
    """(dense, compact): ``m`` with only the root's location moving and unit scales, stored
    as full arrays and as constant_channel views."""
    loc = np.array(m.locations)
    loc[:, 1:] = loc[0, 1:]
    dense = Motion(m.skeleton, m.fps, m.rotations, loc, np.ones_like(loc))
    compact = Motion(m.skeleton, m.fps, m.rotations, loc, constant_channel(np.ones(loc.shape[1:]), len(loc)))
    return dense, compact
