"""Compact VSCMG attitude dynamics for the slew NLP, the same map from the generic
Euler-Poincare model (to verify it), and the singularity measure of the gimbal array.

A hub with ``n`` VSCMG units: state ``[q, Om, alpha (n), alpha' (n), Omega (n)]``
(``q`` hub body -> inertial, scalar first; ``Omega = gamma'`` rotor speeds [rad/s]). The
compact form (:func:`vscmg_servo_model`) is valid for units with a diagonal gimbal inertia
and no mounting offsets, the classical VSCMG: building the NLP from the generic
Euler-Poincare model (11x11 symbolic mass-matrix solve) takes minutes; the compact form is
tested equal to it.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from dynamics.attitude import Attitude
from dynamics.errors import ModelParameterError
from dynamics.quaternion import quat_kinematics
from dynamics.vscmg import VscmgMode, VscmgSpacecraft

__all__ = [
    "check_compact",
    "vscmg_servo_model",
    "vscmg_servo_model_full",
    "vscmg_singularity_measure",
    "xdot_only",
]


def check_compact(sc: VscmgSpacecraft) -> None:
    """``ModelParameterError`` unless the compact model holds for ``sc``: VSCMG mode,
    quaternion attitude, no rotor angles, diagonal gimbal inertias, no mounting offsets."""
    if sc.mode is not VscmgMode.VSCMG or sc.attitude is not Attitude.QUATERNION:
        raise ModelParameterError(
            "the VSCMG slew needs VscmgMode.VSCMG and Attitude.QUATERNION (got "
            f"{sc.mode.value}, {sc.attitude.value})"
        )
    if sc.include_rotor_angles:
        raise ModelParameterError("the VSCMG slew needs include_rotor_angles=False")
    for i, unit in enumerate(sc.units):
        Jg = unit.gimbal_inertia
        if np.max(np.abs(Jg - np.diag(np.diag(Jg)))) > 1e-12 * np.max(np.abs(Jg)):
            raise ModelParameterError(
                f"VSCMG slew: units[{i}].gimbal_inertia must be diagonal in the gimbal frame "
                "(g, beta, g x beta) for the compact model"
            )
        if np.any(unit.gimbal_position != 0.0) or unit.rotor_offset != 0.0:
            raise ModelParameterError(
                f"VSCMG slew: units[{i}] has a mounting offset (gimbal_position or "
                "rotor_offset != 0), which the compact model does not include"
            )


def vscmg_servo_model(sc: VscmgSpacecraft) -> ca.Function:
    """Compact VSCMG dynamics driven by gimbal and rotor ACCELERATIONS (servo model).

    Inputs ``x = [q, Om, alpha, alpha', Omega]`` (``sc``'s state layout), ``u = [alpha''
    (n), Omega' (n)]`` [rad/s^2], ``p = tau_ext`` (3) [N m]; outputs ``xdot`` and the motor
    torques ``tau = [tau_gimbal (n), tau_rotor (n)]`` [N m] that produce them (friction of
    ``sc.friction`` included). From the Lagrangian of equations.md §7 with zero mounting
    offsets and a diagonal gimbal inertia (gimbal frame ``g, beta, t = g x beta``;
    ``G_g = J_gg + I_t``, ``G_s = J_gs + I_s``, ``G_t = J_gt + I_t``):

        H = J(alpha) Om + sum_i [G_g alpha'_i g_i + I_s Omega_i beta_i]
        J(alpha) = J_b + sum_i [G_g g g^T + G_s beta beta^T + G_t t t^T]
        d/dt H|body = H x Om + tau_ext                                   (thesis eq. 63)
        tau_g = G_g (g.Om' + alpha'') - (G_s - G_t)(beta.Om)(t.Om) - I_s Omega (t.Om)  (64)
        tau_r = I_s (beta.Om' + alpha' (t.Om) + Omega')                            (65)

    so ``J Om' = H x Om + tau_ext - sum_i [alpha' (G_s - G_t)(t beta^T + beta t^T) Om
    + G_g alpha'' g + I_s Omega' beta + I_s Omega alpha' t]``. Holding the accelerations
    (a gimbal-rate servo) instead of the torques removes the fast, lightly damped gimbal
    nutation (frequency ``~ I_s Omega / sqrt(G_g J)``, about 13 rad/s for the tests' array)
    that makes the torque-driven form stiff. :func:`vscmg_servo_model_full` builds the same
    map from the generic Euler-Poincare model (tested equal).
    """
    check_compact(sc)
    n = sc.n
    x = ca.SX.sym("x", sc.nx)
    u = ca.SX.sym("u", 2 * n)
    p = ca.SX.sym("p", sc.np)
    q, Om = x[0:4], x[4:7]
    al, ald, Og = x[7 : 7 + n], x[7 + n : 7 + 2 * n], x[7 + 2 * n : 7 + 3 * n]
    add, Ogd = u[0:n], u[n : 2 * n]
    Jb = ca.DM(sc.hub_inertia)
    J = ca.SX(Jb)
    H = ca.mtimes(Jb, Om)
    rhs = ca.SX.zeros(3)
    units = []
    for i, unit in enumerate(sc.units):
        Jg = np.diag(unit.gimbal_inertia)
        Is, It = unit.rotor_spin_inertia, unit.rotor_transverse_inertia
        Gg, Gs, Gt = Jg[0] + It, Jg[1] + Is, Jg[2] + It
        g = ca.DM(unit.gimbal_axis)
        b = unit.spin_axis(al[i])
        t = ca.cross(g, b)
        bO, tO, gO = ca.dot(b, Om), ca.dot(t, Om), ca.dot(g, Om)
        J = J + Gg * ca.mtimes(g, g.T) + Gs * ca.mtimes(b, b.T) + Gt * ca.mtimes(t, t.T)
        H = H + Gg * gO * g + Gs * bO * b + Gt * tO * t + Gg * ald[i] * g + Is * Og[i] * b
        rhs = rhs - (ald[i] * (Gs - Gt) * (t * bO + b * tO) + Gg * add[i] * g
                     + Is * Ogd[i] * b + Is * Og[i] * ald[i] * t)  # fmt: skip
        units.append((Gg, Gs, Gt, Is, g, b, t, bO, tO))
    dOm = ca.solve(J, rhs + ca.cross(H, Om) + p[0:3])
    fr = sc.friction
    tau_g, tau_r = [], []
    for i, (Gg, Gs, Gt, Is, g, b, _t, bO, tO) in enumerate(units):
        tau_g.append(Gg * (ca.dot(g, dOm) + add[i]) - (Gs - Gt) * bO * tO - Is * Og[i] * tO
                     + fr.gimbal_torque(ald[i]))  # fmt: skip
        tau_r.append(Is * (ca.dot(b, dOm) + ald[i] * tO + Ogd[i]) + fr.rotor_torque(Og[i]))
    xdot = ca.vertcat(quat_kinematics(q, Om), dOm, ald, add, Ogd)
    tau = ca.vertcat(*tau_g, *tau_r)
    return ca.Function("vscmg_servo", [x, u, p], [xdot, tau], ["x", "u", "p"], ["xdot", "tau"])


def vscmg_servo_model_full(sc: VscmgSpacecraft) -> ca.Function:
    """:func:`vscmg_servo_model` from the generic Euler-Poincare model of ``sc``.

    ``M(alpha) v' = r(x) + B tau`` (thesis eqs. 63-69; the motor torques enter only the
    shape rows): with the shape accelerations ``s'' = u`` given, the hub rows give
    ``M_OO Om' = r_O - M_Os s''`` and the shape rows the torques
    ``tau = M_sO Om' + M_ss s'' - r_s``. Used to verify OCP solutions independently.
    """
    if sc.mode is not VscmgMode.VSCMG or sc.include_rotor_angles:
        raise ModelParameterError("vscmg_servo_model_full needs VscmgMode.VSCMG, no rotor angles")
    n = sc.n
    sysm = sc.system
    x = ca.SX.sym("x", sc.nx)
    u = ca.SX.sym("u", 2 * n)
    p = ca.SX.sym("p", sc.np)
    att = sc.attitude.size
    al = x[att + 3 : att + 3 + n]
    M = sysm.mass_matrix(ca.vertcat(al, ca.SX.zeros(n)), p)
    r = sysm.rhs(x, ca.SX.zeros(2 * n), p)
    dOm = ca.solve(M[0:3, 0:3], r[0:3] - ca.mtimes(M[0:3, 3:], u))
    tau = ca.mtimes(M[3:, 0:3], dOm) + ca.mtimes(M[3:, 3:], u) - r[3:]
    Om = x[att : att + 3]
    xdot = ca.vertcat(quat_kinematics(x[0:4], Om), dOm, x[att + 3 + n : att + 3 + 2 * n], u)
    return ca.Function("vscmg_servo_full", [x, u, p], [xdot, tau], ["x", "u", "p"],
                       ["xdot", "tau"])  # fmt: skip


def xdot_only(model: ca.Function) -> ca.Function:
    """``ode(x, u, p) -> xdot``: the first output of ``model(x, u, p)`` alone."""
    x, u, p = (ca.SX.sym(nm, model.size_in(i)) for i, nm in enumerate(("x", "u", "p")))
    return ca.Function("ode", [x, u, p], [model(x, u, p)[0]], ["x", "u", "p"], ["xdot"])


def vscmg_singularity_measure(sc: VscmgSpacecraft) -> ca.Function:
    """``m(alpha) = det(C C^T)``, ``C = [g_i x beta_i(alpha_i)]`` (3 x n unit columns).

    ``C`` holds the directions of the gimbal output torques (``-h_i alpha'_i t_i``); with
    unit columns ``m`` is scale-free: ``m = 0`` at a singular gimbal configuration, where no
    gimbal motion produces torque along some direction.
    """
    al = ca.SX.sym("alpha", sc.n)
    cols = [ca.cross(ca.DM(u.gimbal_axis), u.spin_axis(al[i])) for i, u in enumerate(sc.units)]
    C = ca.horzcat(*cols)
    return ca.Function("singularity_measure", [al], [ca.det(ca.mtimes(C, C.T))],
                       ["alpha"], ["m"])  # fmt: skip
