"""Tracking errors of the chaser w.r.t. a reference trajectory on SE(3) (thesis Table 3, eq. 9).

Given the chaser state ``(b, R, nu, Om)`` and the reference ``(b_r, R_r, nu_r, Om_r)``
(``b`` inertial position [m], ``R`` body -> inertial, ``nu`` body-frame velocity [m/s],
``Om`` body-frame angular velocity [rad/s]; equations.md §0 and §4):

    a = b - b_r                           inertial position error
    x = R_r^T a                           position error in the reference body frame
    Q = R_r^T R                           attitude error
    upsilon = nu - Q^T (nu_r + Om_r x x)  translational velocity error (chaser body frame)
    omega = Om - Q^T Om_r                 angular velocity error (chaser body frame)

The error pose ``h = g_r^-1 g = [Q x; 0 1]`` and twist ``eta = [omega^ upsilon; 0 0]`` obey
the left-invariant error kinematics ``h' = h eta`` (thesis eq. 9), i.e. ``x' = Q upsilon``
and ``Q' = Q omega^``.

Derivation of the sign of the ``Om_r x x`` term (lost in the thesis' extraction). With
``R_r' = R_r Om_r^``, ``b' = R nu``, ``b_r' = R_r nu_r``:

    x' = (R_r')^T a + R_r^T (b' - b_r') = -Om_r^ R_r^T a + R_r^T R nu - nu_r
       = Q nu - (nu_r + Om_r x x)

so ``x' = Q upsilon`` requires ``upsilon = nu - Q^T (nu_r + Om_r x x)`` (plus sign). The
tests check it numerically along random trajectories.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from dynamics.se3 import hat_se3, se3_from_rb
from dynamics.so3 import Sym
from dynamics.validation import as_vector, check_rotation

__all__ = [
    "TrackingErrors",
    "error_pose_h",
    "error_twist_eta",
    "tracking_error_function",
    "tracking_errors",
]

_IN_NAMES = ("b", "R", "nu", "Om", "b_r", "R_r", "nu_r", "Om_r")
_OUT_NAMES = ("x", "Q", "upsilon", "omega")
_MATRIX_INPUTS = {"R", "R_r"}


class TrackingErrors(NamedTuple):
    """Tracking errors (thesis Table 3); unpacks as ``x, Q, upsilon, omega``."""

    x: Any
    """Position error in the reference body frame [m] (3)."""
    Q: Any
    """Attitude error ``R_r^T R`` (3x3)."""
    upsilon: Any
    """Translational velocity error in the chaser body frame [m/s] (3)."""
    omega: Any
    """Angular velocity error in the chaser body frame [rad/s] (3)."""


def _formula(
    b: Any, R: Any, nu: Any, Om: Any, b_r: Any, R_r: Any, nu_r: Any, Om_r: Any
) -> tuple[Any, Any, Any, Any]:
    x = R_r.T @ (b - b_r)
    Q = R_r.T @ R
    upsilon = nu - Q.T @ (nu_r + ca.cross(Om_r, x))
    omega = Om - Q.T @ Om_r
    return x, Q, upsilon, omega


@lru_cache(maxsize=1)
def tracking_error_function() -> ca.Function:
    """CasADi Function ``errors(b, R, nu, Om, b_r, R_r, nu_r, Om_r) -> (x, Q, upsilon, omega)``.

    Built once from SX (module docstring; thesis Table 3); vectors are 3x1, ``R``, ``R_r``
    and ``Q`` are 3x3. Call it with numbers, SX or MX.
    """
    syms = [
        ca.SX.sym(n, 3, 3) if n in _MATRIX_INPUTS else ca.SX.sym(n, 3) for n in _IN_NAMES
    ]
    return ca.Function(
        "tracking_errors", syms, list(_formula(*syms)), list(_IN_NAMES), list(_OUT_NAMES)
    )


def _numeric(value: Any, name: str) -> Any:
    if name in _MATRIX_INPUTS:
        return check_rotation(value, name)
    return as_vector(value, 3, name)


def tracking_errors(
    b: Any, R: Any, nu: Any, Om: Any, b_r: Any, R_r: Any, nu_r: Any, Om_r: Any
) -> TrackingErrors:
    """Tracking errors ``(x, Q, upsilon, omega)`` of thesis Table 3 (module docstring).

    Symbolic or numeric: if any argument is SX the result is SX expressions; if any is MX,
    MX (a call to :func:`tracking_error_function`); otherwise numpy (vectors (3,), ``Q``
    (3, 3)), with ``R``, ``R_r`` checked to be rotation matrices.
    """
    args = (b, R, nu, Om, b_r, R_r, nu_r, Om_r)
    if any(isinstance(a, ca.SX) for a in args):
        sx = [
            a if isinstance(a, ca.SX) else ca.SX(ca.DM(_numeric(a, n)))
            for a, n in zip(args, _IN_NAMES, strict=True)
        ]
        return TrackingErrors(*_formula(*sx))
    f = tracking_error_function()
    if any(isinstance(a, ca.MX) for a in args):
        mx = [
            a if isinstance(a, ca.MX) else ca.DM(_numeric(a, n))
            for a, n in zip(args, _IN_NAMES, strict=True)
        ]
        return TrackingErrors(*f(*mx))
    out = f(*[_numeric(a, n) for a, n in zip(args, _IN_NAMES, strict=True)])
    x, Q, ups, om = (np.asarray(o.full()) for o in out)
    return TrackingErrors(x.reshape(3), Q, ups.reshape(3), om.reshape(3))


def error_pose_h(x: Sym, Q: Sym) -> Sym:
    """Error pose ``h = [Q x; 0 1]`` (4x4) of thesis eq. 9 (``= g_r^-1 g``)."""
    return se3_from_rb(Q, x)


def error_twist_eta(upsilon: Any, omega: Any) -> Any:
    """Error twist ``eta = [omega^ upsilon; 0 0]`` (4x4) of thesis eq. 9, ``h' = h eta``.

    Note the argument order (translational first, as in the thesis' Table 3); the se(3)
    vector is ``(omega, upsilon)`` (angular first, equations.md §0).
    """
    if isinstance(upsilon, (ca.SX, ca.MX, ca.DM)) or isinstance(omega, (ca.SX, ca.MX, ca.DM)):
        return hat_se3(ca.vertcat(omega, upsilon))
    return hat_se3(np.concatenate((as_vector(omega, 3, "omega"),
                                   as_vector(upsilon, 3, "upsilon"))))
