"""Vectorised numpy kernels for SO(3) and unit quaternions (leading axes = samples).

The formulas and conventions are those of :mod:`dynamics.so3` and
:mod:`dynamics.quaternion` (scalar-first Hamilton quaternions, ``R(q)`` body -> inertial,
equations.md §0-1), which are symbolic-first: on numbers they cost ~30 us per call through
a CasADi Function. These take ``(..., 3)``, ``(..., 4)`` and ``(..., 3, 3)`` float arrays
and run in microseconds, for post-processing, interpolation and per-step plant bookkeeping.
``tests/dynamics/test_batched.py`` checks every kernel against the symbolic module.
"""

from __future__ import annotations

import numpy as np

from dynamics.hints import Arr

__all__ = [
    "SERIES_T2",
    "exp_so3",
    "hat",
    "log_so3",
    "mat_t_vec",
    "mat_vec",
    "quat_conj",
    "quat_exp",
    "quat_log",
    "quat_mul",
    "quat_positive",
    "quat_sign_continuous",
    "quat_to_rot",
    "right_jacobian_inv_so3",
    "right_jacobian_so3",
    "rot_to_quat",
]


#: ``t^2`` [rad^2] below which the Taylor branches of the batched kernels are used.
SERIES_T2 = 1e-4


def mat_vec(M: Arr, v: Arr) -> Arr:
    """``M v`` per sample: ``(..., 3, 3) x (..., 3) -> (..., 3)`` (e.g. body -> frame)."""
    return np.einsum("...ij,...j->...i", M, v)


def mat_t_vec(M: Arr, v: Arr) -> Arr:
    """``M^T v`` per sample: ``(..., 3, 3) x (..., 3) -> (..., 3)`` (e.g. frame -> body)."""
    return np.einsum("...ji,...j->...i", M, v)


def hat(w: Arr) -> Arr:
    """``(N, 3) -> (N, 3, 3)`` skew matrices, ``hat(a) c = a x c``."""
    W = np.zeros(w.shape[:-1] + (3, 3))
    W[..., 0, 1] = -w[..., 2]
    W[..., 0, 2] = w[..., 1]
    W[..., 1, 0] = w[..., 2]
    W[..., 1, 2] = -w[..., 0]
    W[..., 2, 0] = -w[..., 1]
    W[..., 2, 1] = w[..., 0]
    return W


def _coeffs(w: Arr) -> tuple[Arr, Arr, Arr, Arr]:
    """``sin t / t``, ``(1 - cos t) / t^2``, ``(t - sin t) / t^3``, ``(1 - t/2 cot(t/2)) / t^2``.

    Taylor series below :data:`SERIES_T2` (errors < 1e-18 there), closed forms above.
    """
    t2 = np.einsum("...i,...i->...", w, w)
    small = t2 < SERIES_T2
    tt = np.sqrt(np.where(small, 1.0, t2))
    t2s = np.where(small, 1.0, t2)
    a = np.where(small, 1 - t2 / 6 * (1 - t2 / 20), np.sin(tt) / tt)
    b = np.where(small, 0.5 - t2 / 24 * (1 - t2 / 30), 2 * np.sin(tt / 2) ** 2 / t2s)
    c = np.where(small, 1 / 6 - t2 / 120 * (1 - t2 / 42), (tt - np.sin(tt)) / (tt * t2s))
    with np.errstate(divide="ignore", invalid="ignore"):
        d_closed = (1 - (tt / 2) / np.tan(tt / 2)) / t2s
    d = np.where(small, 1 / 12 + t2 / 720 * (1 + t2 / 42), d_closed)
    return a, b, c, d


def exp_so3(w: Arr) -> Arr:
    """Rodrigues ``exp(w^)`` of ``(N, 3)`` rotation vectors [rad] (equations.md §1)."""
    W = hat(w)
    a, b, _, _ = _coeffs(w)
    return np.eye(3) + a[..., None, None] * W + b[..., None, None] * (W @ W)


def right_jacobian_so3(w: Arr) -> Arr:
    """``J_r(w) = I - ((1 - cos t)/t^2) w^ + ((t - sin t)/t^3) (w^)^2`` (body rate of exp)."""
    W = hat(w)
    _, b, c, _ = _coeffs(w)
    return np.eye(3) - b[..., None, None] * W + c[..., None, None] * (W @ W)


def right_jacobian_inv_so3(w: Arr) -> Arr:
    """``J_r(w)^-1 = I + w^/2 + ((1 - (t/2) cot(t/2)) / t^2) (w^)^2``, ``|w| < 2 pi``."""
    W = hat(w)
    _, _, _, d = _coeffs(w)
    return np.eye(3) + 0.5 * W + d[..., None, None] * (W @ W)


def rot_to_quat(R: Arr) -> Arr:
    """``(N, 3, 3) -> (N, 4)`` unit quaternions ``(w, x, y, z)``, ``w >= 0`` (Shepperd/Markley).

    Of the four candidates ``4 q_k q`` the one with the largest ``|q_k|`` is normalised,
    as in :func:`dynamics.quaternion.rot_to_quat`.
    """
    R = np.asarray(R, dtype=float)
    tr = np.trace(R, axis1=-2, axis2=-1)
    d = np.stack([tr, R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]], axis=-1)
    cand = np.stack(
        [
            np.stack(
                [
                    1 + tr,
                    R[..., 2, 1] - R[..., 1, 2],
                    R[..., 0, 2] - R[..., 2, 0],
                    R[..., 1, 0] - R[..., 0, 1],
                ],
                axis=-1,
            ),
            np.stack(
                [
                    R[..., 2, 1] - R[..., 1, 2],
                    1 + 2 * R[..., 0, 0] - tr,
                    R[..., 0, 1] + R[..., 1, 0],
                    R[..., 0, 2] + R[..., 2, 0],
                ],
                axis=-1,
            ),
            np.stack(
                [
                    R[..., 0, 2] - R[..., 2, 0],
                    R[..., 0, 1] + R[..., 1, 0],
                    1 + 2 * R[..., 1, 1] - tr,
                    R[..., 1, 2] + R[..., 2, 1],
                ],
                axis=-1,
            ),
            np.stack(
                [
                    R[..., 1, 0] - R[..., 0, 1],
                    R[..., 0, 2] + R[..., 2, 0],
                    R[..., 1, 2] + R[..., 2, 1],
                    1 + 2 * R[..., 2, 2] - tr,
                ],
                axis=-1,
            ),
        ],
        axis=-2,
    )
    idx = np.argmax(d, axis=-1)
    q = np.take_along_axis(cand, idx[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def quat_to_rot(q: Arr) -> Arr:
    """``(N, 4) -> (N, 3, 3)``: rotation (body -> frame) of scalar-first unit quaternions."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def log_so3(R: Arr) -> Arr:
    """Principal rotation vectors (``|w| <= pi``) of ``(..., 3, 3)`` rotations.

    Through the quaternion, ``w = 2 atan2(|v|, q_w) v / |v|`` with ``q_w >= 0``: accurate
    near 0 and near pi.
    """
    return quat_log(rot_to_quat(R))


def quat_sign_continuous(q: Arr) -> Arr:
    """Flip quaternion signs so consecutive rows have a non-negative dot product."""
    q = np.array(q, dtype=float)
    if q.shape[0] == 0:
        return q
    if q[0, 0] < 0:
        q[0] = -q[0]
    dots = np.einsum("ij,ij->i", q[1:], q[:-1])
    flips = np.cumsum(dots < 0) % 2 == 1
    q[1:][flips] = -q[1:][flips]
    return q


def quat_mul(p: Arr, q: Arr) -> Arr:
    """Hamilton product ``p ⊗ q`` of ``(..., 4)`` quaternions (broadcasting)."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    pw, px, py, pz = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def quat_conj(q: Arr) -> Arr:
    """Conjugate ``(w, -x, -y, -z)`` (the inverse of a unit quaternion)."""
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_positive(q: Arr) -> Arr:
    """The same rotations with non-negative scalar parts."""
    q = np.asarray(q, dtype=float)
    return np.where(q[..., :1] < 0, -q, q)


def quat_exp(w: Arr) -> Arr:
    """Unit quaternions of ``(..., 3)`` rotation vectors [rad] (smooth at 0)."""
    w = np.asarray(w, dtype=float)
    t2 = np.einsum("...i,...i->...", w, w)
    small = t2 < SERIES_T2
    t = np.sqrt(np.where(small, 1.0, t2))
    c = np.where(small, 1 - t2 / 8 * (1 - t2 / 48), np.cos(t / 2))
    s = np.where(small, 0.5 - t2 / 48 * (1 - t2 / 80), np.sin(t / 2) / t)
    return np.concatenate([c[..., None], s[..., None] * w], axis=-1)


def quat_log(q: Arr) -> Arr:
    """Rotation vectors [rad], ``|w| <= pi``, of ``(..., 4)`` unit quaternions (shortest)."""
    q = quat_positive(q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    small = s < 1e-8
    ang = 2 * np.arctan2(s, q[..., 0])
    scale = np.where(
        small, 2.0 / np.where(q[..., 0] > 0, q[..., 0], 1.0), ang / np.where(small, 1.0, s)
    )
    return scale[..., None] * v
