"""Euler angles 3-2-1 (yaw, pitch, roll; intrinsic z-y'-x'') (lecture eqs. 9-18, equations.md §1).

Angles ``Theta = (phi, theta, psi)`` = (roll, pitch, yaw) [rad] and

    R(Theta) = Rz(psi) Ry(theta) Rx(phi)          (body -> inertial)

The lecture's eq. 9 writes ``Rx(phi) Ry(theta) Rz(psi)``, which is inconsistent with its own
eq. 18; the project uses ``Rz Ry Rx`` (equations.md §1, tested in tests/dynamics/test_euler.py).
The kinematic map ``Theta' = Binv(Theta) Om`` (``Om`` body rate) is *derived* here
symbolically from ``hat(Om) = R^T R'`` (:func:`binv_321`) and checked against the lecture's
closed form eq. 18 (:func:`binv_321_lecture`). It is singular at ``cos(theta) = 0`` (gimbal
lock): :func:`check_euler_margin` refuses numeric states within ``GIMBAL_LOCK_MARGIN_RAD``.
Every function except the check works on CasADi SX/MX/DM and numpy (see :mod:`dynamics.so3`).
"""

from __future__ import annotations

import math
from functools import cache
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from dynamics.errors import ModelParameterError, StateError
from dynamics.so3 import Scalar, Sym, SymLike, lift, vee
from dynamics.validation import as_vector

#: Default margin [rad] to gimbal lock (pitch within 1 deg of +-90 deg is refused). At the
#: margin ``|cos theta| = sin(1 deg)``, so ``|Binv|`` entries reach ``1/sin(1 deg) ~ 57``:
#: Euler rates 57 times the body rate, beyond which fixed-step integration is unreliable.
GIMBAL_LOCK_MARGIN_RAD = math.radians(1.0)


@lift((), out=(3, 3), out_name="R")
def _rot_x(angle: Any) -> Any:
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


@lift((), out=(3, 3), out_name="R")
def _rot_y(angle: Any) -> Any:
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


@lift((), out=(3, 3), out_name="R")
def _rot_z(angle: Any) -> Any:
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


@lift((3,), out=(3, 3), out_name="R")
def _euler321_to_rot(Theta: Any) -> Any:
    return _rot_z(Theta[2]) @ _rot_y(Theta[1]) @ _rot_x(Theta[0])


@lift((3, 3), out=(3,), out_name="Theta")
def _rot_to_euler321(R: Any) -> Any:
    phi = ca.atan2(R[2, 1], R[2, 2])
    theta = ca.atan2(-R[2, 0], ca.sqrt(R[2, 1] ** 2 + R[2, 2] ** 2))
    psi = ca.atan2(R[1, 0], R[0, 0])
    return ca.vertcat(phi, theta, psi)


@cache
def body_rate_matrix_function(order: str = "zyx") -> ca.Function:
    """Derive ``B(Theta)`` with ``Om = B(Theta) Theta'`` from ``hat(Om) = R^T R'``.

    ``order="zyx"`` uses the project's ``R = Rz(psi) Ry(theta) Rx(phi)``; ``order="xyz"``
    the lecture's eq. 9 product ``Rx(phi) Ry(theta) Rz(psi)`` (kept to document that it is
    inconsistent with eq. 18). ``R'`` is the CasADi Jacobian of ``R(Theta)`` times
    ``Theta'``; ``B`` is the Jacobian of ``vee(R^T R')`` in ``Theta'`` (linear in it).
    Returns the SX Function ``Theta -> B``.
    """
    Theta = ca.SX.sym("Theta", 3)
    Theta_dot = ca.SX.sym("Theta_dot", 3)
    if order == "zyx":
        R = _euler321_to_rot(Theta)
    elif order == "xyz":
        R = _rot_x(Theta[0]) @ _rot_y(Theta[1]) @ _rot_z(Theta[2])
    else:
        raise ModelParameterError(
            f"order must be 'zyx' (project, Rz Ry Rx) or 'xyz' (lecture eq. 9), got {order!r}"
        )
    R_dot = ca.reshape(ca.jacobian(ca.vec(R), Theta) @ Theta_dot, 3, 3)
    Om = vee(R.T @ R_dot)
    B = ca.jacobian(Om, Theta_dot)
    return ca.Function(f"b_{order}", [Theta], [B], ["Theta"], ["B"])


@cache
def binv_321_function() -> ca.Function:
    """SX Function ``Theta -> Binv`` of the derived map ``Theta' = Binv(Theta) Om``.

    ``Binv = B^-1`` by cofactors (``casadi.inv_minor``) of the derived ``B`` (see
    :func:`body_rate_matrix_function`); ``det B = cos(theta)``.
    """
    Theta = ca.SX.sym("Theta", 3)
    B = body_rate_matrix_function("zyx")(Theta)
    return ca.Function("binv_321", [Theta], [ca.inv_minor(B)], ["Theta"], ["Binv"])


@lift((3,), out=(3, 3), out_name="B")
def _b_321(Theta: Any) -> Any:
    return body_rate_matrix_function("zyx")(Theta)


@lift((3,), out=(3, 3), out_name="Binv")
def _binv_321(Theta: Any) -> Any:
    return binv_321_function()(Theta)


@lift((3,), out=(3, 3), out_name="Binv")
def _binv_321_lecture(Theta: Any) -> Any:
    sp, cp = ca.sin(Theta[0]), ca.cos(Theta[0])
    ct, tt = ca.cos(Theta[1]), ca.tan(Theta[1])
    return ca.vertcat(
        ca.horzcat(1, sp * tt, cp * tt),
        ca.horzcat(0, cp, -sp),
        ca.horzcat(0, sp / ct, cp / ct),
    )


@lift((3,), (3,), out=(3,), out_name="Theta_dot")
def _euler321_rates(Theta: Any, Om: Any) -> Any:
    return _binv_321_lecture(Theta) @ Om


@lift((3,), (), out=(), out_name="margin")
def _euler_margin_constraint(Theta: Any, margin_rad: Any) -> Any:
    return ca.cos(Theta[1]) ** 2 - ca.sin(margin_rad) ** 2


def rot_x(angle: Scalar) -> Any:
    """Rotation by ``angle`` [rad] about x (lecture eq. 10)."""
    return _rot_x(angle)


def rot_y(angle: Scalar) -> Any:
    """Rotation by ``angle`` [rad] about y (lecture eq. 11)."""
    return _rot_y(angle)


def rot_z(angle: Scalar) -> Any:
    """Rotation by ``angle`` [rad] about z (lecture eq. 12)."""
    return _rot_z(angle)


def euler321_to_rot(Theta: Sym) -> Sym:
    """``R = Rz(psi) Ry(theta) Rx(phi)`` (body -> inertial), ``Theta = (phi, theta, psi)`` [rad]."""
    return _euler321_to_rot(Theta)


def rot_to_euler321(R: Sym) -> Sym:
    """Angles ``(phi, theta, psi)`` [rad] of ``R``, ``theta`` in [-pi/2, pi/2], others in (-pi, pi].

    ``phi = atan2(R32, R33)``, ``theta = atan2(-R31, sqrt(R32^2 + R33^2))``,
    ``psi = atan2(R21, R11)``; ill-defined at gimbal lock (``cos theta = 0``).
    """
    return _rot_to_euler321(R)


def b_321(Theta: Sym) -> Sym:
    """Derived ``B(Theta)`` with body rate ``Om = B(Theta) Theta'`` (lecture eq. 17 form)."""
    return _b_321(Theta)


def binv_321(Theta: Sym) -> Sym:
    """Derived ``Binv(Theta)`` with ``Theta' = Binv(Theta) Om`` (equations.md §1).

    Derived symbolically (on first call) from ``hat(Om) = R^T R'``; equal to the lecture's
    eq. 18 (:func:`binv_321_lecture`). The SX Function is :func:`binv_321_function`.
    """
    return _binv_321(Theta)


def binv_321_lecture(Theta: Sym) -> Sym:
    """Lecture eq. 18 written out: ``[[1, s_phi t_th, c_phi t_th], [0, c_phi, -s_phi],
    [0, s_phi/c_th, c_phi/c_th]]``."""
    return _binv_321_lecture(Theta)


def euler321_rates(Theta: SymLike, Om: SymLike) -> Any:
    """Euler-angle rates ``Theta' = Binv(Theta) Om`` [rad/s] for body rate ``Om`` [rad/s].

    Uses the closed form eq. 18 (22 operations against ~200 for the unsimplified derived
    expression; the two are equal, see tests/dynamics/test_euler.py). No gimbal-lock check
    here (symbolic use): call :func:`check_euler_margin` on numeric states, or constrain
    :func:`euler_margin_constraint` ``>= 0`` in an OCP.
    """
    return _euler321_rates(Theta, Om)


def euler_margin_constraint(Theta: SymLike, margin_rad: Scalar = GIMBAL_LOCK_MARGIN_RAD) -> Any:
    """``cos(theta)^2 - sin(margin)^2``: ``>= 0`` iff the pitch is ``margin_rad`` from gimbal lock.

    Smooth; use as a path constraint where a symbolic Euler-angle state must stay valid.
    """
    return _euler_margin_constraint(Theta, margin_rad)


def check_euler_margin(
    Theta: Any, margin_rad: float = GIMBAL_LOCK_MARGIN_RAD, name: str = "Theta"
) -> NDArray[np.float64]:
    """Raise ``StateError`` when numeric ``Theta`` is within ``margin_rad`` of gimbal lock.

    The state is refused when ``|cos theta| < sin(margin_rad)``, i.e. the pitch is within
    ``margin_rad`` of +-90 deg, where ``Binv`` (lecture eq. 18) blows up. Returns ``Theta`` as
    a float array of shape ``(3,)``.
    """
    if isinstance(Theta, ca.SX | ca.MX):
        raise TypeError(
            f"check_euler_margin needs numeric angles, got a symbolic {type(Theta).__name__}; "
            "in an OCP constrain euler_margin_constraint(Theta) >= 0 instead"
        )
    margin = float(margin_rad)
    if not 0.0 <= margin < math.pi / 2:
        raise ModelParameterError(
            f"margin_rad = {margin_rad!r} is invalid: it must be in [0, pi/2) rad "
            f"(default {GIMBAL_LOCK_MARGIN_RAD:.6g} rad = 1 deg)"
        )
    angles = as_vector(Theta, 3, name)
    cos_theta = math.cos(angles[1])
    if abs(cos_theta) < math.sin(margin):
        raise StateError(
            f"{name} = ({angles[0]:.6g}, {angles[1]:.6g}, {angles[2]:.6g}) rad has pitch "
            f"theta = {math.degrees(angles[1]):.4f} deg, within {math.degrees(margin):.4g} deg "
            f"of gimbal lock at +-90 deg (|cos theta| = {abs(cos_theta):.3g} < "
            f"sin(margin) = {math.sin(margin):.3g}); the Euler 3-2-1 kinematics "
            "Theta' = Binv(Theta) Om (lecture eq. 18) is singular there. Use an attitude model "
            "that has no singularity: unit quaternions (dynamics.quaternion.quat_kinematics) "
            "or the rotation matrix R' = R hat(Om)."
        )
    return angles


__all__ = [
    "GIMBAL_LOCK_MARGIN_RAD",
    "b_321",
    "binv_321",
    "binv_321_function",
    "binv_321_lecture",
    "body_rate_matrix_function",
    "check_euler_margin",
    "euler321_rates",
    "euler321_to_rot",
    "euler_margin_constraint",
    "rot_to_euler321",
    "rot_x",
    "rot_y",
    "rot_z",
]
