"""Unit quaternions: scalar first ``q = (w, x, y, z)``, Hamilton product (equations.md §0).

``quat_to_rot(q)`` maps body to inertial, ``quat_to_rot(p ⊗ q) = quat_to_rot(p) quat_to_rot(q)``
and the body-rate kinematics is ``q' = q ⊗ (0, Om) / 2``. Every function except
:func:`quat_slerp` works on CasADi SX/MX/DM and numpy alike (see :mod:`dynamics.so3`);
functions returning a quaternion from a rotation choose the sign with ``w >= 0`` (shortest).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from dynamics.so3 import Scalar, Sym, SymLike, cos_sqrt_t2, lift, sinc_t2
from dynamics.validation import as_vector, check_unit_quaternion, check_unit_vector

# ---------------------------------------------------------------------------------------
# Formulas.
# ---------------------------------------------------------------------------------------


@lift((4,), (4,), out=(4,), out_name="pq")
def _quat_mul(p: Any, q: Any) -> Any:
    pw, pv = p[0], p[1:4]
    qw, qv = q[0], q[1:4]
    return ca.vertcat(pw * qw - ca.dot(pv, qv), pw * qv + qw * pv + ca.cross(pv, qv))


@lift((4,), out=(4,), out_name="q_conj")
def _quat_conj(q: Any) -> Any:
    return ca.vertcat(q[0], -q[1:4])


@lift((4,), out=(4,), out_name="q_unit")
def _quat_normalize(q: Any) -> Any:
    return q / ca.norm_2(q)


@lift((4,), out=(3, 3), out_name="R")
def _quat_to_rot(q: Any) -> Any:
    w, x, y, z = q[0], q[1], q[2], q[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        ca.horzcat(2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        ca.horzcat(2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def _positive_scalar(q: Any) -> Any:
    return ca.if_else(q[0] < 0, -q, q)


@lift((3, 3), out=(4,), out_name="q")
def _rot_to_quat(R: Any) -> Any:
    # Markley (2008) / Shepperd (1978): four unnormalised candidates 4 q_k q, take the one
    # with the largest |q_k| (>= 1/2, so no cancellation or sqrt near 0), then normalise.
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    c0 = ca.vertcat(1 + tr, R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1])
    c1 = ca.vertcat(R[2, 1] - R[1, 2], 1 + 2 * R[0, 0] - tr, R[0, 1] + R[1, 0], R[0, 2] + R[2, 0])
    c2 = ca.vertcat(R[0, 2] - R[2, 0], R[0, 1] + R[1, 0], 1 + 2 * R[1, 1] - tr, R[1, 2] + R[2, 1])
    c3 = ca.vertcat(R[1, 0] - R[0, 1], R[0, 2] + R[2, 0], R[1, 2] + R[2, 1], 1 + 2 * R[2, 2] - tr)
    d0, d1, d2 = R[0, 0], R[1, 1], R[2, 2]
    pick0 = ca.logic_and(ca.logic_and(tr >= d0, tr >= d1), tr >= d2)
    pick1 = ca.logic_and(d0 >= d1, d0 >= d2)
    pick2 = d1 >= d2
    cand = ca.if_else(pick0, c0, ca.if_else(pick1, c1, ca.if_else(pick2, c2, c3)))
    return _positive_scalar(cand / ca.norm_2(cand))


@lift((3,), (), out=(4,), out_name="q")
def _quat_from_axis_angle(axis: Any, angle: Any) -> Any:
    return ca.vertcat(ca.cos(angle / 2), ca.sin(angle / 2) * axis)


@lift((3,), out=(4,), out_name="q")
def _quat_exp(w: Any) -> Any:
    t2 = ca.sumsqr(w) / 4  # (t/2)^2
    return ca.vertcat(cos_sqrt_t2(t2), 0.5 * sinc_t2(t2) * w)


@lift((4,), out=(3,), out_name="w")
def _quat_log(q: Any) -> Any:
    q = _positive_scalar(q)
    qw, v = q[0], q[1:4]
    s2 = ca.sumsqr(v)
    small = s2 < 1e-4 * qw * qw
    # 2 atan(s / w) / s = (2 / w) (1 - x^2/3 + x^4/5 - ...), x^2 = s^2 / w^2.
    x2 = s2 / ca.if_else(small, qw * qw, 1.0)
    series = 2 * (1 - x2 * (1 / 3 - x2 * (1 / 5 - x2 * (1 / 7 - x2 / 9)))) / qw
    s = ca.sqrt(ca.if_else(small, 1.0, s2))
    return ca.if_else(small, series, 2 * ca.atan2(s, qw) / s) * v


@lift((4,), (3,), out=(4,), out_name="qdot")
def _quat_kinematics(q: Any, Om: Any) -> Any:
    return 0.5 * _quat_mul(q, ca.vertcat(0, Om))


@lift((4,), out=(3,), out_name="sigma")
def _quat_to_mrp(q: Any) -> Any:
    q = _positive_scalar(q)
    return q[1:4] / (1 + q[0])


@lift((3,), out=(4,), out_name="q")
def _mrp_to_quat(sigma: Any) -> Any:
    s2 = ca.sumsqr(sigma)
    return ca.vertcat(1 - s2, 2 * sigma) / (1 + s2)


# ---------------------------------------------------------------------------------------
# Public API.
# ---------------------------------------------------------------------------------------


def quat_mul(p: SymLike, q: SymLike) -> Any:
    """Hamilton product ``p ⊗ q = (pw qw - pv.qv, pw qv + qw pv + pv x qv)``."""
    return _quat_mul(p, q)


def quat_conj(q: Sym) -> Sym:
    """Conjugate ``(w, -x, -y, -z)``; the inverse of a unit quaternion."""
    return _quat_conj(q)


def quat_normalize(q: Sym) -> Sym:
    """``q / |q|`` (``q`` must be non-zero)."""
    return _quat_normalize(q)


def quat_to_rot(q: Sym) -> Sym:
    """Rotation matrix (body -> inertial) of a unit quaternion ``(w, x, y, z)``.

    ``R = I + 2 w v^ + 2 (v^)^2``, ``v = (x, y, z)``; ``q`` is assumed unit (not normalised).
    """
    return _quat_to_rot(q)


def rot_to_quat(R: Sym) -> Sym:
    """Unit quaternion (``w >= 0``) of a rotation matrix, robust for every rotation.

    Shepperd's method in Markley's form (Markley, J. Guid. Control Dyn. 31(2), 2008): of
    the four candidates ``4 q_k q`` the one with the largest ``|q_k|`` is normalised, so the
    result is accurate to round-off also at 180 deg and for slightly non-orthogonal ``R``.
    """
    return _rot_to_quat(R)


def quat_from_axis_angle(axis: SymLike, angle: Scalar) -> Any:
    """``(cos(angle/2), sin(angle/2) axis)`` for a unit ``axis`` and ``angle`` [rad].

    A numeric ``axis`` must have unit norm (``ModelParameterError`` otherwise).
    """
    if not isinstance(axis, ca.SX | ca.MX | ca.DM):
        axis = check_unit_vector(axis, "quat_from_axis_angle: axis")
    return _quat_from_axis_angle(axis, angle)


def quat_exp(w: Sym) -> Sym:
    """Unit quaternion of rotation vector ``w`` [rad]: ``(cos(t/2), sin(t/2) w / t)``, ``t = |w|``.

    Smooth at ``w = 0`` (Taylor branch); ``quat_to_rot(quat_exp(w)) = exp_so3(w)``.
    """
    return _quat_exp(w)


def quat_log(q: Sym) -> Sym:
    """Rotation vector ``w`` [rad], ``|w| <= pi``, with ``quat_exp(w) = +-q`` (inverse of quat_exp).

    Note: the *full* rotation vector (twice the quaternion logarithm's vector part); ``q`` and
    ``-q`` give the same result (shortest rotation).
    """
    return _quat_log(q)


def quat_kinematics(q: SymLike, Om: SymLike) -> Any:
    """``q' = q ⊗ (0, Om) / 2`` for body-frame angular velocity ``Om`` [rad/s].

    Consistent with ``R' = R Om^`` for ``R = quat_to_rot(q)`` (equations.md §1-2).
    """
    return _quat_kinematics(q, Om)


def quat_to_mrp(q: Sym) -> Sym:
    """Modified Rodrigues parameters ``sigma = v / (1 + w)`` (shortest set, ``|sigma| <= 1``).

    Same convention as Basilisk's ``sigma_BN`` (``sigma = axis tan(angle/4)``) when ``q`` maps
    body to inertial (``[BN]^T``).
    """
    return _quat_to_mrp(q)


def mrp_to_quat(sigma: Sym) -> Sym:
    """Unit quaternion of MRPs: ``((1 - |s|^2), 2 s) / (1 + |s|^2)`` (inverse of quat_to_mrp)."""
    return _mrp_to_quat(sigma)


def quat_slerp(q0: Any, q1: Any, s: Any) -> NDArray[np.float64]:
    """Spherical linear interpolation on the shortest arc (numpy only).

    ``q(s) = q0 ⊗ quat_exp(s quat_log(q0* ⊗ q1))`` for ``s`` in [0, 1] (scalar -> ``(4,)``,
    1-D array of ``N`` values -> ``(N, 4)``); ``q1`` is replaced by ``-q1`` when
    ``q0 . q1 < 0``. Inputs must be unit quaternions (``StateError`` otherwise).
    """
    a = check_unit_quaternion(q0, "quat_slerp: q0")
    b = check_unit_quaternion(q1, "quat_slerp: q1")
    delta = np.asarray(quat_log(quat_mul(quat_conj(a), b)), dtype=float)
    ss = np.asarray(s, dtype=float)
    values = as_vector(ss, ss.size, "quat_slerp: s")
    out = np.array([quat_mul(a, quat_exp(si * delta)) for si in values])
    return out[0] if ss.ndim == 0 else out


__all__ = [
    "mrp_to_quat",
    "quat_conj",
    "quat_exp",
    "quat_from_axis_angle",
    "quat_kinematics",
    "quat_log",
    "quat_mul",
    "quat_normalize",
    "quat_slerp",
    "quat_to_mrp",
    "quat_to_rot",
    "rot_to_quat",
]
