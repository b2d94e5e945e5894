"""The rigid-motion group SE(3) with twists ``xi = (Om, nu)``, angular first (equations.md §1).

A pose is the 4x4 homogeneous matrix ``g = [R b; 0 1]`` (``R`` body -> inertial, ``b`` the
body origin in the inertial frame); ``hat_se3(xi) = [Om^ nu; 0 0]`` so that the kinematics
``g' = g hat_se3(xi)`` reads ``R' = R Om^``, ``b' = R nu`` (thesis eqs. 7-8). Every function
works on CasADi SX/MX/DM and numpy alike (see :mod:`dynamics.so3`).
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from dynamics.so3 import (
    Sym,
    SymLike,
    dexp_inv_so3,
    exp_so3,
    hat,
    left_jacobian_so3,
    lift,
    log_so3,
    vee,
)

_BOTTOM = ca.DM([[0.0, 0.0, 0.0, 1.0]])


def _pose(R: Any, b: Any) -> Any:
    return ca.vertcat(ca.horzcat(R, b), _BOTTOM)


@lift((6,), out=(4, 4), out_name="X")
def _hat_se3(xi: Any) -> Any:
    return ca.vertcat(ca.horzcat(hat(xi[0:3]), xi[3:6]), ca.DM.zeros(1, 4))


@lift((4, 4), out=(6,), out_name="xi")
def _vee_se3(X: Any) -> Any:
    return ca.vertcat(vee(X[0:3, 0:3]), X[0:3, 3])


@lift((3, 3), (3,), out=(4, 4), out_name="g")
def _se3_from_rb(R: Any, b: Any) -> Any:
    return _pose(R, b)


@lift((6,), out=(4, 4), out_name="g")
def _exp_se3(xi: Any) -> Any:
    Om, nu = xi[0:3], xi[3:6]
    return _pose(exp_so3(Om), left_jacobian_so3(Om) @ nu)


@lift((4, 4), out=(6,), out_name="xi")
def _log_se3(g: Any) -> Any:
    Om = log_so3(g[0:3, 0:3])
    return ca.vertcat(Om, dexp_inv_so3(Om) @ g[0:3, 3])


@lift((4, 4), (4, 4), out=(4, 4), out_name="g12")
def _se3_compose(g1: Any, g2: Any) -> Any:
    R1, b1 = g1[0:3, 0:3], g1[0:3, 3]
    return _pose(R1 @ g2[0:3, 0:3], R1 @ g2[0:3, 3] + b1)


@lift((4, 4), out=(4, 4), out_name="g_inv")
def _se3_inverse(g: Any) -> Any:
    Rt = g[0:3, 0:3].T
    return _pose(Rt, -Rt @ g[0:3, 3])


@lift((4, 4), out=(6, 6), out_name="Ad")
def _adjoint_se3(g: Any) -> Any:
    R, b = g[0:3, 0:3], g[0:3, 3]
    return ca.vertcat(
        ca.horzcat(R, ca.DM.zeros(3, 3)),
        ca.horzcat(hat(b) @ R, R),
    )


@lift((6,), out=(6, 6), out_name="ad")
def _ad_se3(xi: Any) -> Any:
    W, N = hat(xi[0:3]), hat(xi[3:6])
    return ca.vertcat(ca.horzcat(W, ca.DM.zeros(3, 3)), ca.horzcat(N, W))


def hat_se3(xi: Sym) -> Sym:
    """4x4 matrix ``[Om^ nu; 0 0]`` of a twist ``xi = (Om [rad/s], nu [m/s])``."""
    return _hat_se3(xi)


def vee_se3(X: Sym) -> Sym:
    """Inverse of :func:`hat_se3`: ``(vee(X[:3, :3]), X[:3, 3])``."""
    return _vee_se3(X)


def se3_from_rb(R: SymLike, b: SymLike) -> Any:
    """Pose ``[R b; 0 1]`` from rotation ``R`` (body -> inertial) and position ``b`` [m]."""
    return _se3_from_rb(R, b)


def V_so3(w: Sym) -> Sym:
    """``V = I + ((1 - cos t)/t^2) w^ + ((t - sin t)/t^3) (w^)^2`` (equations.md §1).

    Identical to the left Jacobian of SO(3), :func:`dynamics.so3.left_jacobian_so3`.
    """
    return left_jacobian_so3(w)


def exp_se3(xi: Sym) -> Sym:
    """``exp(hat_se3(xi)) = [exp_so3(Om), V(Om) nu; 0 1]`` (equations.md §1); smooth at 0."""
    return _exp_se3(xi)


def log_se3(g: Sym) -> Sym:
    """Twist ``xi = (Om, nu)`` with ``exp_se3(xi) = g``, ``|Om| <= pi``: ``nu = V(Om)^-1 b``."""
    return _log_se3(g)


def se3_compose(g1: SymLike, g2: SymLike) -> Any:
    """Product ``g1 g2 = [R1 R2, R1 b2 + b1; 0 1]``."""
    return _se3_compose(g1, g2)


def se3_inverse(g: Sym) -> Sym:
    """Inverse ``[R^T, -R^T b; 0 1]``."""
    return _se3_inverse(g)


def adjoint_se3(g: Sym) -> Sym:
    """6x6 adjoint ``Ad_g = [R 0; b^ R R]`` for ``xi = (Om, nu)`` ordering.

    ``g hat_se3(xi) g^-1 = hat_se3(Ad_g xi)`` and ``g exp(xi) g^-1 = exp(Ad_g xi)``.
    """
    return _adjoint_se3(g)


def ad_se3(xi: Sym) -> Sym:
    """6x6 ``ad_xi = [Om^ 0; nu^ Om^]``: ``ad_xi eta = vee_se3([hat(xi), hat(eta)])``."""
    return _ad_se3(xi)


__all__ = [
    "V_so3",
    "ad_se3",
    "adjoint_se3",
    "exp_se3",
    "hat_se3",
    "log_se3",
    "se3_compose",
    "se3_from_rb",
    "se3_inverse",
    "vee_se3",
]
