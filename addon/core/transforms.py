"""Rigid transforms, quaternions and Euler angles, batched over any leading shape.

Conventions (stated once, used everywhere in the core):

* Matrices act on column vectors: ``p' = M @ p``. A homogeneous transform is
  ``[[R, d], [0, 1]]`` and acts on points ``[p; 1]`` and vectors ``[v; 0]``.
  ``A @ B`` applies ``B`` first.
* Quaternions are w-first ``(w, x, y, z)``, unit length, shape ``(..., 4)``.
  ``q`` and ``-q`` are the same rotation; functions return whichever sign their
  formula gives unless they say otherwise.
* Euler orders use Blender's names: order ``'XYZ'`` rotates about X first, then Y,
  then Z, i.e. ``R = Rz @ Ry @ Rx``. Angles are radians, shape ``(..., 3)``, stored
  as (x, y, z) whatever the order, like ``PoseBone.rotation_euler``.
* Axis-angle is ``(angle, x, y, z)`` like ``PoseBone.rotation_axis_angle``.

Every function accepts arrays with any number of leading batch dimensions and
raises ``ValueError`` naming the expected trailing shape.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, TypeAlias, cast

import numpy as np
import numpy.typing as npt

from .arrays import Floats, einsum

# The conventions above, in the types. Each alias is a float64 ndarray with the given
# trailing axes after any batch axes; a parameter typed with one also accepts whatever
# np.asarray turns into it (lists, tuples).
QuatWXYZ: TypeAlias = Floats      # (..., 4) unit quaternions (w, x, y, z), w first
Matrix3: TypeAlias = Floats # (..., 3, 3) rotations (or rotation times scale), act on column vectors
Matrix4: TypeAlias = Floats # (..., 4, 4) homogeneous [R d; 0 1], act on column vectors
Vector3: TypeAlias = Floats # (..., 3) points, directions, locations or scales
EulerRadians: TypeAlias = Floats # (..., 3) Euler angles in radians, stored (x, y, z) whatever the order
AxisAngle: TypeAlias = Floats # (..., 4) (angle, x, y, z), angle in radians first
EulerOrder: TypeAlias = str           # one of EULER_ORDERS (Blender's names)



class _Kernel(Protocol):
    """A batched kernel ``kernel(out_block, *arg_blocks)`` marked with its ``out_ndim`` (see _kernel)."""
    out_ndim: int

    def __call__(self, out: Floats, /, *args: Floats) -> None: ...

EULER_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")

# Blender's EulerOrderInfo (rotation.cc): axis permutation and parity per order.
_EULER_AXES = {
    "XYZ": ((0, 1, 2), 0), "XZY": ((0, 2, 1), 1), "YXZ": ((1, 0, 2), 1),
    "YZX": ((1, 2, 0), 0), "ZXY": ((2, 0, 1), 0), "ZYX": ((2, 1, 0), 1),
}
_FLT_EPSILON = 1.1920928955078125e-07


def _check(a: npt.ArrayLike, tail: tuple[int, ...], name: str) -> Floats:
    a = np.asarray(a, dtype=np.float64)
    if a.shape[-len(tail):] != tail or a.ndim < len(tail):
        raise ValueError(f"{name} must have shape (..., {', '.join(map(str, tail))}), got {a.shape}")
    return a


# Batched kernels run over blocks of about this many batch elements, so that their
# temporaries stay in the CPU cache (a 10-minute take at 120 fps with 31 joints is
# 2.2M quaternions; whole-array temporaries of that size are memory-bound).
_BLOCK = 1 << 14


def _blockwise(kernel: _Kernel, out: Floats, *args: Floats) -> Floats:
    """Run ``kernel(out_block, *arg_blocks)`` over blocks of the leading batch axis.

    The batch is ``out``'s shape without the kernel's ``out_ndim`` trailing axes;
    ``args`` must already be broadcast to it (their own trailing axes may differ).
    Every kernel is element-wise over the batch, so blocks give the same numbers as
    one call on the whole array.
    """
    batch = out.shape[:out.ndim - kernel.out_ndim]
    if len(batch) == 0 or out.size == 0:
        kernel(out, *args)
        return out
    inner = int(np.prod(batch[1:], dtype=np.int64))
    step = max(1, _BLOCK // max(1, inner))
    n = batch[0]
    if step >= n:
        kernel(out, *args)
        return out
    for a in range(0, n, step):
        e = min(n, a + step)
        kernel(out[a:e], *(x[a:e] for x in args))
    return out


def _kernel(out_ndim: int) -> Callable[[Callable[..., None]], _Kernel]:
    """Mark a kernel with the number of trailing axes of its output (for _blockwise)."""
    def mark(fn: Callable[..., None]) -> _Kernel:
        kernel = cast(_Kernel, fn)
        kernel.out_ndim = out_ndim
        return kernel
    return mark


# --------------------------------------------------------------------------- 4x4 transforms

def make_transform(rotation: Matrix3 | None = None, translation: Vector3 | None = None) -> Matrix4:
    """Homogeneous ``[R d; 0 1]`` from a (..., 3, 3) rotation and a (..., 3) translation."""
    if rotation is None and translation is None:
        return np.eye(4)
    r = np.eye(3) if rotation is None else _check(rotation, (3, 3), "rotation")
    d = np.zeros(3) if translation is None else _check(translation, (3,), "translation")
    shape = np.broadcast_shapes(r.shape[:-2], d.shape[:-1])
    out = np.zeros(shape + (4, 4))
    out[..., :3, :3] = r
    out[..., :3, 3] = d
    out[..., 3, 3] = 1.0
    return out


def rigid_inverse(m: Matrix4) -> Matrix4:
    """Inverse of a rigid ``[R d; 0 1]``: ``[R^T, -R^T d; 0 1]``."""
    m = _check(m, (4, 4), "transform")
    rt = np.swapaxes(m[..., :3, :3], -1, -2)
    return make_transform(rt, -einsum("...ij,...j->...i", rt, m[..., :3, 3]))


def affine_inverse(m: Matrix4) -> Matrix4:
    """Inverse of an affine ``[A d; 0 1]`` (A may scale or shear)."""
    m = _check(m, (4, 4), "transform")
    ai = np.linalg.inv(m[..., :3, :3])
    return make_transform(ai, -einsum("...ij,...j->...i", ai, m[..., :3, 3]))


def transform_points(m: Matrix4, p: Vector3) -> Vector3:
    """Apply (..., 4, 4) transforms to (..., 3) points (w = 1)."""
    m = _check(m, (4, 4), "transform")
    p = _check(p, (3,), "points")
    return einsum("...ij,...j->...i", m[..., :3, :3], p) + m[..., :3, 3]


def transform_vectors(m: Matrix4, v: Vector3) -> Vector3:
    """Apply (..., 4, 4) transforms to (..., 3) direction vectors (w = 0)."""
    m = _check(m, (4, 4), "transform")
    return einsum("...ij,...j->...i", m[..., :3, :3], _check(v, (3,), "vectors"))


def rotation_about_axis(axis: str, angle: npt.ArrayLike) -> Matrix3:
    """3x3 rotation about 'X', 'Y' or 'Z' by ``angle`` radians (batched over angle)."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    i = "XYZ".index(axis.upper())
    j, k = (i + 1) % 3, (i + 2) % 3
    out = np.zeros(a.shape + (3, 3))
    out[..., i, i] = 1.0
    out[..., j, j] = c
    out[..., k, k] = c
    out[..., j, k] = -s
    out[..., k, j] = s
    return out


# --------------------------------------------------------------------------- quaternions

def quat_identity(shape: int | tuple[int, ...] = ()) -> QuatWXYZ:
    """Identity quaternions of batch shape ``shape``."""
    shape = (shape,) if isinstance(shape, (int, np.integer)) else tuple(shape)
    q = np.zeros(shape + (4,))
    q[..., 0] = 1.0
    return q


def quat_normalize(q: QuatWXYZ) -> QuatWXYZ:
    """Quaternions divided by their length (any non-zero length)."""
    q = _check(q, (4,), "quaternion")
    return _blockwise(_normalize_kernel, np.empty(q.shape), q)


def _sum_squares(q: Floats) -> Floats:
    """w^2 + x^2 + y^2 + z^2, summed left to right: bit for bit what np.sum(q*q, -1) gives."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return w * w + x * x + y * y + z * z


def _check_nonzero(n2: Floats) -> None:
    if np.any(n2 == 0):
        raise ValueError("cannot normalize a zero quaternion")


@_kernel(1)
def _normalize_kernel(out: QuatWXYZ, q: QuatWXYZ) -> None:
    n = np.sqrt(_sum_squares(q))   # == np.linalg.norm(q, axis=-1)
    _check_nonzero(n)
    for i in range(4):
        np.divide(q[..., i], n, out=out[..., i])


def quat_multiply(a: QuatWXYZ, b: QuatWXYZ) -> QuatWXYZ:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``)."""
    a = _check(a, (4,), "quaternion")
    b = _check(b, (4,), "quaternion")
    batch = np.broadcast_shapes(a.shape[:-1], b.shape[:-1])
    out = np.empty(batch + (4,))
    return _blockwise(_multiply_kernel, out, np.broadcast_to(a, out.shape), np.broadcast_to(b, out.shape))


@_kernel(1)
def _multiply_kernel(out: QuatWXYZ, a: QuatWXYZ, b: QuatWXYZ) -> None:
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out[..., 0] = aw * bw - ax * bx - ay * by - az * bz
    out[..., 1] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 2] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw


def quat_conjugate(q: QuatWXYZ) -> QuatWXYZ:
    """(w, -x, -y, -z): the inverse rotation of a unit quaternion."""
    q = _check(q, (4,), "quaternion")
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_inverse(q: QuatWXYZ) -> QuatWXYZ:
    """Inverse of any non-zero quaternion (the conjugate for unit ones)."""
    q = _check(q, (4,), "quaternion")
    return quat_conjugate(q) / np.sum(q * q, axis=-1, keepdims=True)


def quat_to_matrix(q: QuatWXYZ) -> Matrix3:
    """(..., 4) quaternions (normalized first) to (..., 3, 3) rotation matrices."""
    q = _check(q, (4,), "quaternion")
    return _blockwise(_to_matrix_kernel, np.empty(q.shape[:-1] + (3, 3)), q)


@_kernel(2)
def _to_matrix_kernel(out: Matrix3, q: QuatWXYZ) -> None:
    n = np.sqrt(_sum_squares(q))
    _check_nonzero(n)
    w, x, y, z = q[..., 0] / n, q[..., 1] / n, q[..., 2] / n, q[..., 3] / n
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - w * z)
    out[..., 0, 2] = 2 * (x * z + w * y)
    out[..., 1, 0] = 2 * (x * y + w * z)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - w * x)
    out[..., 2, 0] = 2 * (x * z - w * y)
    out[..., 2, 1] = 2 * (y * z + w * x)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)


def rotation_to_quat(m: Matrix3) -> QuatWXYZ:
    """Unit quaternions of the rotation in (..., 3, 3) rotation-times-scale matrices.

    Columns are normalised first (exact for any rotation times a scale; with shear it
    is the usual approximation). Cheaper than a polar decomposition by SVD.
    """
    m = _check(m, (3, 3), "matrix")
    n = np.sqrt(einsum("...ij,...ij->...j", m, m))[..., None, :]  # column lengths
    return matrix_to_quat(m / np.where(n == 0, 1.0, n))


def polar_rotation(m: Matrix3) -> Matrix3:
    """The rotation ``U`` of the polar decomposition ``M = U P`` (P symmetric positive definite) of
    (..., 3, 3) matrices with a positive determinant: the rotation nearest to M.

    Unlike normalising columns it is exact for matrices that are not quite orthogonal (Blender's
    importers leave rest matrices off by 1e-6 to 1e-5), and ``polar(M R) = polar(M) R`` for any
    rotation R, which is what solving for a held orientation relies on. Newton's iteration
    ``U <- (U + U^-T) / 2`` from M (uniformly scaled) converges quadratically (two or three
    steps for such matrices).
    """
    m = _check(m, (3, 3), "matrix")
    return _blockwise(_polar_kernel, np.empty(m.shape), m)


def polar_to_quat(m: Matrix3) -> QuatWXYZ:
    """Unit quaternions (w >= 0) of the polar rotation of (..., 3, 3) matrices (``polar_rotation``)."""
    return matrix_to_quat(polar_rotation(m))


_POLAR_STEPS = 30       # Newton steps at most (a sheared matrix takes about ten, a near rotation three)


@_kernel(2)
def _polar_kernel(out: Matrix3, m: Matrix3) -> None:
    # Rows of ``c`` are the columns of the iterate (U^-1's rows are the cross products of U's
    # columns over its determinant), so each step is a few element-wise products. A uniform
    # scale does not change the polar rotation: the start is M over its RMS column length.
    n = np.sqrt(einsum("...ij,...ij->...", m, m) / 3.0)[..., None, None]
    c = np.swapaxes(m, -1, -2) / np.where(n == 0, 1.0, n)
    for _ in range(_POLAR_STEPS):
        a, b, d = c[..., 0, :], c[..., 1, :], c[..., 2, :]
        bd, da, ab = np.cross(b, d), np.cross(d, a), np.cross(a, b)
        det = einsum("...i,...i->...", a, bd)[..., None, None]
        inv_t = np.stack([bd, da, ab], axis=-2) / np.where(det == 0, 1.0, det)
        new = 0.5 * (c + inv_t)
        # Quadratic convergence: a step that moved the iterate by d leaves it about d^2 / 2 off.
        done = np.abs(new - c).max(initial=0.0) <= 1e-8
        c = new
        if done:
            break
    out[...] = np.swapaxes(c, -1, -2)


def matrix_to_quat(m: Matrix3) -> QuatWXYZ:
    """(..., 3, 3) rotation matrices to unit quaternions with w >= 0.

    Each element uses the stable branch of its largest quaternion component.
    """
    m = _check(m, (3, 3), "rotation matrix")
    return _blockwise(_from_matrix_kernel, np.empty(m.shape[:-2] + (4,)), m)


@_kernel(1)
def _from_matrix_kernel(out: QuatWXYZ, m: Matrix3) -> None:
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    s21, s02, s10 = m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]
    a01, a02, a12 = m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1]
    # Four candidates, each scaled by 4 * (its largest component); normalizing fixes the scale.
    # The branch is the first largest of (trace, m00, m11, m22), as argmax picks it.
    best = np.argmax(np.stack([m00 + m11 + m22, m00, m11, m22], -1), axis=-1)
    out[..., 0] = np.choose(best, (1 + m00 + m11 + m22, s21, s02, s10))
    out[..., 1] = np.choose(best, (s21, 1 + m00 - m11 - m22, a01, a02))
    out[..., 2] = np.choose(best, (s02, a01, 1 - m00 + m11 - m22, a12))
    out[..., 3] = np.choose(best, (s10, a02, a12, 1 - m00 - m11 + m22))
    n = np.sqrt(_sum_squares(out))
    for i in range(4):
        out[..., i] /= n
    np.negative(out, out=out, where=out[..., :1] < 0)


def quat_hemisphere_continuity(q: QuatWXYZ, axis: int = 0) -> QuatWXYZ:
    """Flip signs along ``axis`` so consecutive quaternions have a non-negative dot.

    Blender interpolates quaternion F-curves component-wise, so keys must stay in one
    hemisphere or playback takes the long way round between them.
    """
    q = _check(q, (4,), "quaternion")
    q = np.moveaxis(q, axis, 0).copy()
    if len(q) < 2:
        return np.moveaxis(q, 0, axis)
    flips = np.sum(q[1:] * q[:-1], axis=-1) < 0
    sign = np.where(np.cumsum(flips, axis=0) % 2 == 1, -1.0, 1.0)
    q[1:] *= sign[..., None]
    return np.moveaxis(q, 0, axis)


def quat_toward(q: QuatWXYZ, reference: QuatWXYZ) -> QuatWXYZ:
    """(N, 4) ``q`` with each row's sign chosen on ``reference``'s side (the same rotation, no needless
    flip against a channel it replaces)."""
    q = np.asarray(q, float)
    return np.where((np.sum(q * reference, axis=-1) < 0)[..., None], -q, q)


def quat_slerp(a: QuatWXYZ, b: QuatWXYZ, u: npt.ArrayLike) -> QuatWXYZ:
    """Shortest-path spherical interpolation from ``a`` (u=0) to ``b`` (u=1).

    ``u`` broadcasts against the batch shape. At u=0 and u=1 the inputs are returned
    unchanged (bit for bit), so sampling at key times reproduces the keys.
    """
    a_in = _check(a, (4,), "quaternion")
    b_in = _check(b, (4,), "quaternion")
    u = np.asarray(u, dtype=np.float64)
    batch = np.broadcast_shapes(a_in.shape[:-1], b_in.shape[:-1], u.shape)
    out = np.empty(batch + (4,))
    return _blockwise(_slerp_kernel, out, np.broadcast_to(a_in, out.shape), np.broadcast_to(b_in, out.shape),
                      np.broadcast_to(u, batch))


@_kernel(1)
def _slerp_kernel(out: QuatWXYZ, a_in: QuatWXYZ, b_in: QuatWXYZ, u: Floats) -> None:
    if np.all((u == 0) | (u == 1)):  # on the samples themselves: nothing to interpolate
        _check_nonzero(_sum_squares(a_in))
        _check_nonzero(_sum_squares(b_in))
        np.copyto(out, np.where((u == 0)[..., None], a_in, b_in))
        return
    a, b = np.empty(a_in.shape), np.empty(b_in.shape)
    _normalize_kernel(a, a_in)
    _normalize_kernel(b, b_in)
    u = u[..., None]
    dot = (a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2] + a[..., 3] * b[..., 3])[..., None]
    b = np.where(dot < 0, -b, b)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.sin(theta)
    close = sin_theta < 1e-9
    safe = np.where(close, 1.0, sin_theta)
    wa = np.where(close, 1.0 - u, np.sin((1.0 - u) * theta) / safe)
    wb = np.where(close, u, np.sin(u * theta) / safe)
    res = wa * a + wb * b
    res = res / np.sqrt(_sum_squares(res))[..., None]
    res = np.where(u == 0, a_in, res)
    np.copyto(out, np.where(u == 1, b_in, res))


def quat_angle(a: QuatWXYZ, b: QuatWXYZ) -> Floats:
    """Angle in radians of the rotation taking ``a`` to ``b`` (0..pi), precise near 0."""
    d = quat_multiply(quat_conjugate(quat_normalize(a)), quat_normalize(b))
    return 2.0 * np.arctan2(np.linalg.norm(d[..., 1:], axis=-1), np.abs(d[..., 0]))


# --------------------------------------------------------------------------- axis-angle

def axis_angle_to_quat(aa: AxisAngle) -> QuatWXYZ:
    """(..., 4) ``(angle, x, y, z)`` to quaternions; a zero axis gives the identity."""
    aa = _check(aa, (4,), "axis-angle")
    axis = aa[..., 1:]
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    unit = np.where(n > 0, axis / np.where(n > 0, n, 1.0), np.array([0.0, 1.0, 0.0]))
    half = 0.5 * aa[..., :1]
    q = np.concatenate([np.cos(half), np.sin(half) * unit], axis=-1)
    return np.where(n > 0, q, quat_identity())


def quat_to_axis_angle(q: QuatWXYZ) -> AxisAngle:
    """Quaternions to ``(angle, x, y, z)`` with angle in [0, 2pi); identity gives axis Y."""
    q = quat_normalize(q)
    w = np.clip(q[..., :1], -1.0, 1.0)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, w)
    axis = np.where(s > 1e-12, q[..., 1:] / np.where(s > 1e-12, s, 1.0), np.array([0.0, 1.0, 0.0]))
    return np.concatenate([angle, axis], axis=-1)



def quat_to_rotation_vector(q: QuatWXYZ) -> Vector3:
    """Shortest-path rotation vectors (angle * axis, angle in [0, pi]) of (..., 4) quaternions."""
    q = np.asarray(q, float)
    q = np.where((q[..., :1] < 0), -q, q)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    return np.where(s > 1e-12, q[..., 1:] * (angle / np.where(s > 1e-12, s, 1.0)), 2.0 * q[..., 1:])


def rotation_vector_to_quat(v: Vector3) -> QuatWXYZ:
    """(..., 3) rotation vectors (angle * axis) to unit quaternions (w >= 0 for angles up to pi)."""
    v = np.asarray(v, float)
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    axis = v / np.where(angle > 0, angle, 1.0)
    return np.concatenate([np.cos(angle / 2.0), axis * np.sin(angle / 2.0)], axis=-1)

# --------------------------------------------------------------------------- Euler angles

def _order(order: EulerOrder) -> tuple[tuple[int, int, int], int]:
    """The axes (first, second, third) and parity of an Euler order, or ValueError."""
    try:
        return _EULER_AXES[order]
    except KeyError:
        raise ValueError(f"Euler order must be one of {', '.join(EULER_ORDERS)}, got {order!r}") from None


def euler_to_matrix(e: EulerRadians, order: EulerOrder = "XYZ") -> Matrix3:
    """(..., 3) Euler angles (x, y, z) to rotation matrices; 'XYZ' gives Rz @ Ry @ Rx."""
    e = _check(e, (3,), "Euler angles")
    _order(order)
    m = None
    for axis in order:
        r = rotation_about_axis(axis, e[..., "XYZ".index(axis)])
        m = r if m is None else r @ m
    assert m is not None        # an order has three axes
    return m


def euler_to_quat(e: EulerRadians, order: EulerOrder = "XYZ") -> QuatWXYZ:
    """(..., 3) Euler angles (x, y, z) to quaternions, the rotation ``euler_to_matrix`` gives."""
    e = _check(e, (3,), "Euler angles")
    _order(order)
    return _blockwise(_euler_to_quat_kernel(order), np.empty(e.shape[:-1] + (4,)), e)


def _euler_to_quat_kernel(order: EulerOrder) -> _Kernel:
    """q = q3 * q2 * q1 for the axes (a1, a2, a3) of ``order``, in closed form.

    With ck, sk the cosine and sine of half the angle about axis ak and P = +1 for the
    cyclic orders (XYZ, YZX, ZXY), -1 for the others: w = c1c2c3 + P s1s2s3,
    v[a1] = s1c2c3 - P c1s2s3, v[a2] = c1s2c3 + P s1c2s3, v[a3] = c1c2s3 - P s1s2c3.
    """
    (a1, a2, a3), parity = _order(order)
    sign = -1.0 if parity else 1.0

    @_kernel(1)
    def kernel(out: QuatWXYZ, e: EulerRadians) -> None:
        h1, h2, h3 = 0.5 * e[..., a1], 0.5 * e[..., a2], 0.5 * e[..., a3]
        c1, s1, c2, s2, c3, s3 = np.cos(h1), np.sin(h1), np.cos(h2), np.sin(h2), np.cos(h3), np.sin(h3)
        c1c2, s1s2, s1c2, c1s2 = c1 * c2, s1 * s2, s1 * c2, c1 * s2
        out[..., 0] = c1c2 * c3 + sign * (s1s2 * s3)
        out[..., 1 + a1] = s1c2 * c3 - sign * (c1s2 * s3)
        out[..., 1 + a2] = c1s2 * c3 + sign * (s1c2 * s3)
        out[..., 1 + a3] = c1c2 * s3 - sign * (s1s2 * c3)
    return kernel


def _matrix_to_euler_two(m: Matrix3, order: EulerOrder) -> tuple[EulerRadians, EulerRadians]:
    """Blender's mat3_normalized_to_eulo2: both solutions, (..., 3) each."""
    _order(order)
    out = np.empty(m.shape[:-2] + (2, 3))
    _blockwise(_euler_two_kernel(order), out, m)
    return out[..., 0, :], out[..., 1, :]


def _euler_two_kernel(order: EulerOrder) -> _Kernel:
    (i, j, k), parity = _order(order)

    @_kernel(2)
    def kernel(out: Floats, m: Matrix3) -> None:
        # Blender indexes mat[col][row]; numpy M[row, col]. So C m[a][b] == M[..., b, a].
        _two_solutions(lambda a, b: m[..., b, a], i, j, k, parity, out)
    return kernel


def _two_solutions(c: Callable[[int, int], Floats], i: int, j: int, k: int, parity: int,
                   out: Floats) -> None:
    """Blender's mat3_normalized_to_eulo2 from entries c(a, b) (C order), into out[..., 0/1, :]."""
    cy = np.hypot(c(i, i), c(i, j))
    e1, e2 = out[..., 0, :], out[..., 1, :]
    regular = cy > 16.0 * _FLT_EPSILON
    e1[..., i] = np.where(regular, np.arctan2(c(j, k), c(k, k)), np.arctan2(-c(k, j), c(j, j)))
    e1[..., j] = np.arctan2(-c(i, k), cy)
    e1[..., k] = np.where(regular, np.arctan2(c(i, j), c(i, i)), 0.0)
    e2[..., i] = np.where(regular, np.arctan2(-c(j, k), -c(k, k)), e1[..., i])
    e2[..., j] = np.where(regular, np.arctan2(-c(i, k), -cy), e1[..., j])
    e2[..., k] = np.where(regular, np.arctan2(-c(i, j), -c(i, i)), e1[..., k])
    if parity:
        np.negative(out, out=out)


def _quat_euler_two_kernel(order: EulerOrder) -> _Kernel:
    """Both Euler solutions straight from quaternions (the rotation matrix entries the
    decomposition reads, from the normalised quaternion, without building the matrix)."""
    (i, j, k), parity = _order(order)

    @_kernel(2)
    def kernel(out: Floats, q: QuatWXYZ) -> None:
        w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
        n2 = w * w + x * x + y * y + z * z
        _check_nonzero(n2)
        s = 2.0 / n2
        v = (x, y, z)
        entries: dict[tuple[int, int], Floats] = {}

        def c(a: int, b: int) -> Floats:   # C m[a][b] == M[b, a]
            key = (b, a)
            if key not in entries:
                r, col = key
                if r == col:
                    o1, o2 = [t for t in range(3) if t != r]
                    entries[key] = 1.0 - s * (v[o1] * v[o1] + v[o2] * v[o2])
                else:
                    third = 3 - r - col
                    eps = 1.0 if (r, col, third) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
                    entries[key] = s * (v[r] * v[col] - eps * (w * v[third]))
            return entries[key]
        _two_solutions(c, i, j, k, parity, out)
    return kernel


def matrix_to_euler(m: Matrix3, order: EulerOrder = "XYZ") -> EulerRadians:
    """Rotation matrices to Euler angles, Blender's choice of the two solutions.

    Blender picks the solution with the smaller sum of absolute angles.
    """
    m = _orthonormal(_check(m, (3, 3), "rotation matrix"))
    e1, e2 = _matrix_to_euler_two(m, order)
    pick1 = np.sum(np.abs(e1), axis=-1) <= np.sum(np.abs(e2), axis=-1)
    return np.where(pick1[..., None], e1, e2)


def _wrap_toward(e: EulerRadians, ref: EulerRadians) -> EulerRadians:
    """Add multiples of 2pi to each angle so it is within pi of ``ref``."""
    return e + 2.0 * np.pi * np.round((ref - e) / (2.0 * np.pi))


def matrix_to_euler_compatible(m: Matrix3, order: EulerOrder = "XYZ",
                               reference: EulerRadians | None = None) -> EulerRadians:
    """Euler angles for a sequence (axis 0 = time), continuous from frame to frame.

    Follows Blender's ``to_euler(order, compat)`` applied frame after frame: of the
    two solutions, each wrapped to within pi of the previous frame's angles, the one
    closer to it (sum of absolute differences) wins. ``reference`` (3,) seeds the
    first frame; by default the first frame is Blender's plain decomposition.
    """
    m = _check(m, (3, 3), "rotation matrix")
    ref = None if reference is None else np.asarray(reference, float)[None]
    return euler_compatible_many(m[:, None], order, ref)[:, 0]


def euler_compatible_many(m: Matrix3, order: EulerOrder = "XYZ",
                          reference: EulerRadians | None = None) -> EulerRadians:
    """``matrix_to_euler_compatible`` for several sequences at once: (N, K, 3, 3) -> (N, K, 3).

    Sequence k is ``m[:, k]`` (``reference`` (K, 3) or None); each gets what
    ``matrix_to_euler_compatible(m[:, k], order, reference[k])`` gives, in one pass.
    """
    m = _orthonormal(_check(m, (3, 3), "rotation matrix"))
    e1, e2 = _matrix_to_euler_two(m, order)
    if len(m) == 0:
        return e1.copy()
    first = matrix_to_euler(m[0], order) if reference is None else np.asarray(reference, float)
    return _compatible_from_two(e1, e2, first)


def quat_to_euler_compatible_many(q: QuatWXYZ, order: EulerOrder = "XYZ",
                                  reference: EulerRadians | None = None) -> EulerRadians:
    """Quaternion sequences (N, K, 4) to continuous Euler angles (N, K, 3).

    ``euler_compatible_many(quat_to_matrix(q), order, reference)`` computed directly from
    the quaternions (equal to rounding: no matrix is built or re-orthonormalised).
    """
    q = _check(q, (4,), "quaternion")
    two = _blockwise(_quat_euler_two_kernel(order), np.empty(q.shape[:-1] + (2, 3)), q)
    e1, e2 = two[..., 0, :], two[..., 1, :]
    if len(q) == 0:
        return e1.copy()
    if reference is None:   # Blender's plain decomposition: the smaller sum of absolute angles
        pick1 = np.sum(np.abs(e1[0]), axis=-1) <= np.sum(np.abs(e2[0]), axis=-1)
        first = np.where(pick1[..., None], e1[0], e2[0])
    else:
        first = np.asarray(reference, float)
    return _compatible_from_two(e1, e2, first)


def _compatible_from_two(e1: EulerRadians, e2: EulerRadians, first: EulerRadians) -> EulerRadians:
    """The compatible sequence (N, K, 3) from both solutions per frame and the seed ``first`` (K, 3)."""
    # Fast path: stay on the branch chosen for the first frame and unwrap. It is
    # Blender's answer unless the motion crosses gimbal lock, which the check detects.
    on_e1 = (_l1(_wrap_toward(e1[0], first) - first) <= _l1(_wrap_toward(e2[0], first) - first))[..., None]
    base = np.where(on_e1, e1, e2)
    seq = np.concatenate([first[None], base], axis=0)
    out = _unwrap(seq)[1:]
    prev = np.concatenate([first[None], out[:-1]], axis=0)
    step = _l1(out - prev)
    if np.all(step < np.pi - 1e-6):
        # The two solutions of one rotation differ by (pi, pi - 2 y, pi) modulo 2 pi, so the
        # other one, wrapped toward the previous frame, is at least 2 pi - step away: with
        # every step below pi no frame can switch branch and the unwrapped branch is the answer.
        return out
    alt = _wrap_toward(np.where(on_e1, e2, e1), prev)
    switched = _l1(alt - prev) < step
    for k in np.flatnonzero(switched.any(axis=0)):
        # From the first branch switch on: Blender's greedy rule, frame by frame.
        f0 = int(np.flatnonzero(switched[:, k])[0])
        out[f0:, k] = _greedy_compatible(e1[f0:, k], e2[f0:, k], prev[f0, k])
    return out


def _l1(d: Floats) -> Floats:
    """Sum of absolute values over the last axis (3), added left to right like np.sum."""
    a: Floats = np.abs(d)
    return a[..., 0] + a[..., 1] + a[..., 2]


def _unwrap(p: Floats) -> Floats:
    """np.unwrap(p, axis=0), the same arithmetic, computed only where a step reaches pi."""
    dd = p[1:] - p[:-1]
    big = np.abs(dd) >= np.pi
    up = p.copy()
    if not big.any():
        return up                # np.unwrap would add zero corrections
    d = dd[big]
    ddmod = np.mod(d - -np.pi, 2 * np.pi) + -np.pi
    ddmod[(ddmod == -np.pi) & (d > 0)] = np.pi
    ph_correct = np.zeros_like(dd)
    ph_correct[big] = ddmod - d
    up[1:] = p[1:] + ph_correct.cumsum(axis=0)
    return up


def _greedy_compatible(e1: EulerRadians, e2: EulerRadians, p: EulerRadians) -> EulerRadians:
    """Frame f takes whichever of e1[f], e2[f] (each wrapped toward frame f-1) is closer.

    ``p`` is the frame before the first. Gives the numbers of a loop over frames, in
    vectorised runs: while the choice stays on one branch, each frame's whole turns are
    the previous frame's plus those of the branch's own step (a cumulative sum), so a
    run of any length costs a few array operations. A run ends where the other branch
    becomes closer (or where rounding would differ from the frame-by-frame step); that
    frame is taken by the rule itself and a new run starts.
    """
    n = len(e1)
    out = np.empty_like(e1)
    p = np.asarray(p, dtype=np.float64)
    f = 0
    while f < n:
        a, b = _wrap_toward(e1[f], p), _wrap_toward(e2[f], p)
        on_e1 = np.sum(np.abs(a - p)) <= np.sum(np.abs(b - p))
        out[f] = p = a if on_e1 else b
        base, other = (e1, e2) if on_e1 else (e2, e1)
        f, p = _run_on_branch(base, other, on_e1, f + 1, p, out)
    return out


def _run_on_branch(base: EulerRadians, other: EulerRadians, on_e1: bool, f: int, p: EulerRadians,
                   out: EulerRadians) -> tuple[int, EulerRadians]:
    """Write frames f, f+1, ... of ``base``'s branch into ``out`` while the rule stays on it.

    ``p`` is frame f-1's angles. Windows of 16, 32, 64, ... frames are checked at once.
    Returns the first frame not taken (``len(out)`` when the run reaches the end) and
    the angles of the frame before it.
    """
    n = len(base)
    window = 16
    while f < n:
        w = min(window, n - f)
        seq, k = _branch_window(base[f:f + w], other[f:f + w], on_e1, p)
        out[f:f + k] = seq[:k]
        if k:
            p = seq[k - 1]
        f += k
        if k < w:
            break
        window *= 2
    return f, p


def _branch_window(base: EulerRadians, other: EulerRadians, on_e1: bool,
                   p: EulerRadians) -> tuple[EulerRadians, int]:
    """``base`` (W, 3) unwrapped frame after frame from ``p``, and how many leading frames stay on it."""
    two_pi = 2.0 * np.pi
    turns = np.empty_like(base)
    turns[0] = np.round((p - base[0]) / two_pi)
    turns[1:] = np.round((base[:-1] - base[1:]) / two_pi)
    m = np.cumsum(turns, axis=0)
    seq = base + two_pi * m                      # == _wrap_toward(base, prev) where exact
    prev = np.concatenate([p[None], seq[:-1]])
    exact = np.all(np.round((prev - base) / two_pi) == m, axis=-1)
    alt = _wrap_toward(other, prev)
    c_seq = np.sum(np.abs(seq - prev), axis=-1)
    c_alt = np.sum(np.abs(alt - prev), axis=-1)
    stay = (c_seq <= c_alt) if on_e1 else (c_alt > c_seq)   # ties go to e1, as in the rule
    bad = np.flatnonzero(~(stay & exact))
    return seq, (int(bad[0]) if bad.size else len(base))


def _orthonormal(m: Matrix3) -> Matrix3:
    """Remove scale from rotation-like matrices (columns normalized)."""
    return _blockwise(_orthonormal_kernel, np.empty(m.shape), m)


@_kernel(2)
def _orthonormal_kernel(out: Matrix3, m: Matrix3) -> None:
    for c in range(3):
        a, b, d = m[..., 0, c], m[..., 1, c], m[..., 2, c]
        n = np.sqrt(a * a + b * b + d * d)               # == np.linalg.norm(m, axis=-2)
        n = np.where(n == 0, 1.0, n)
        for r in range(3):
            np.divide(m[..., r, c], n, out=out[..., r, c])
