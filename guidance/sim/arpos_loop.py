"""Closed loop: a chaser ARPOS simulator mimicking an orbiting chaser spacecraft
(thesis ch. 4; equations.md §6).

One combined ODE is integrated by CVODES (``dynamics.integrators.propagate``), so the
control laws act continuously (no sample-and-hold) and the closed-loop error equations hold
to the integrator's tolerance::

    z = [x_s (spacecraft, dynamics.rigid_body quaternion layout, 13),
         x_g (ARPOS, dynamics.arpos layout, 15), t (clock, 1)]

- The **spacecraft** is a thesis-form ``RigidBody6DOF`` (use a full-body gravity option for
  the gravity-gradient moment ``M_g``) driven by ``tau_c = spacecraft_torque(t, x_s)``
  (a given profile, or a simple reference via ``attitude_hold_torque``) and no force; a
  ``TumblingTarget`` (uncontrolled) can be mimicked as well.
- The **ARPOS** attitude stage follows ``ArposAttitudeLaw`` with ``Om_s`` and the exact
  ``Om_s'`` of the spacecraft ODE (thesis eq. 14: gravity gradient, control and disturbance
  included); the base heading follows ``ArposHeadingLaw`` (reference rate ``psi_r'(t)``,
  default 0 as in thesis eq. 16); the base translation follows ``ArposTranslationLaw``,
  holding the offset ``p`` from a target simulator whose lab position ``b0_g(t)`` is given
  (velocity and acceleration by automatic differentiation).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import DimensionError, ModelParameterError
from dynamics.hints import Arr
from dynamics.integrators import propagate
from dynamics.quaternion import quat_to_rot
from dynamics.rigid_body import Attitude, RigidBody6DOF
from dynamics.so3 import vee
from dynamics.validation import as_vector, check_rotation
from guidance.control.arpos import ArposAttitudeLaw, ArposHeadingLaw, ArposTranslationLaw
from guidance.control.attitude import SpacecraftTorque
from guidance.io.atomic import atomic_path

#: ``f(t)`` of a symbolic scalar time [s], returning a CasADi expression.
TimeFunction = Callable[[Any], Any]


@dataclass(frozen=True, eq=False)
class ArposSimResult:
    """Time histories of ``simulate_arpos_mimicking`` (one row per sample; SI units).

    Attributes:
        t: times [s].
        x_spacecraft: spacecraft states (``dynamics.rigid_body`` quaternion layout).
        x_arpos: ARPOS states (``dynamics.arpos`` layout).
        rate_error: ``e = Om_g + psi' Gamma - Om_s`` [rad/s] (thesis Theorem 1), body frame.
        law_rate_error: ``e_W`` of the law used (``= e`` for the rate-only law).
        attitude_error_rad: angle [rad] of ``Q = R_d^T R``, ``R_d = R_off R_s``.
        lyapunov: the law's Lyapunov function ``V`` [J].
        position_error: ``x_g - p = b_g - b0_g - p`` [m], lab frame.
        tau_u: attitude-stage torque [N m], body frame.
        f: base force [N], base frame.
        tau_psi: heading torque [N m].
        tau_c: spacecraft control torque [N m], spacecraft body frame.
        rate_bound: ``lambda_min(L)/lambda_max(J_b)`` [1/s].
        asymptotic_rate: ``min eig(J_b^-1 L)`` [1/s].
        attitude_offset: ``R_off`` (inertial -> lab map of the mimicked attitude).
    """

    t: Arr
    x_spacecraft: Arr
    x_arpos: Arr
    rate_error: Arr
    law_rate_error: Arr
    attitude_error_rad: Arr
    lyapunov: Arr
    position_error: Arr
    tau_u: Arr
    f: Arr
    tau_psi: Arr
    tau_c: Arr
    rate_bound: float
    asymptotic_rate: float
    attitude_offset: Arr

    def plot(self, path: str | Path) -> Path:
        """Save a 4-panel figure (rate error vs bound, attitude error, position error,
        control effort) to ``path`` atomically; returns the path."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        t = self.t
        fig, ax = plt.subplots(4, 1, figsize=(7, 10), sharex=True)
        en = np.linalg.norm(self.rate_error, axis=1)
        ax[0].semilogy(t, np.maximum(en, 1e-16), label="|e|")
        ax[0].semilogy(
            t, en[0] * np.exp(-self.rate_bound * (t - t[0])), "--", label="|e0| exp(-lam t)"
        )
        ax[0].set_ylabel("rate error [rad/s]")
        ax[0].legend()
        ax[1].plot(t, np.degrees(self.attitude_error_rad))
        ax[1].set_ylabel("attitude error [deg]")
        ax[2].plot(t, self.position_error)
        ax[2].set_ylabel("x_g - p [m]")
        ax[3].plot(t, self.tau_u)
        ax[3].set_ylabel("tau_u [N m]")
        ax[3].set_xlabel("t [s]")
        fig.tight_layout()
        out = Path(path)
        with atomic_path(out) as tmp:
            fig.savefig(tmp)
        plt.close(fig)
        return out


def _time_vector(fn: TimeFunction | None, t: Any, name: str, size: int) -> Any:
    if fn is None:
        return ca.SX.zeros(size, 1)
    val = ca.SX(fn(t))
    if val.numel() != size:
        raise DimensionError(f"{name}(t) must return {size} entries, got shape {val.shape}")
    return ca.reshape(val, size, 1)


def simulate_arpos_mimicking(
    attitude_law: ArposAttitudeLaw,
    translation_law: ArposTranslationLaw,
    spacecraft: RigidBody6DOF,
    x_spacecraft0: ArrayLike,
    x_arpos0: ArrayLike,
    t_grid: ArrayLike,
    *,
    spacecraft_torque: SpacecraftTorque | None = None,
    spacecraft_disturbance: ArrayLike | None = None,
    target_position: TimeFunction | None = None,
    heading_law: ArposHeadingLaw | None = None,
    heading_rate_ref: TimeFunction | None = None,
    attitude_offset: ArrayLike | None = None,
    arpos_disturbance: ArrayLike | None = None,
    abstol: float = 1e-10,
    reltol: float = 1e-10,
) -> ArposSimResult:
    """Propagate the spacecraft and the ARPOS mimicking it (module docstring).

    Args:
        attitude_law, translation_law: the ARPOS laws (same ``ArposModel``).
        spacecraft: quaternion-attitude ``RigidBody6DOF`` (controlled or not).
        x_spacecraft0: spacecraft state at ``t_grid[0]``.
        x_arpos0: ARPOS state at ``t_grid[0]``.
        t_grid: output times [s], strictly increasing.
        spacecraft_torque: ``tau_c(t, x_s)`` [N m] (CasADi expression); None -> 0.
        spacecraft_disturbance: the spacecraft model's ``p = [phi_d, tau_d]`` (constant).
        target_position: ``b0_g(t)`` [m], lab, of the target simulator; None -> at rest at 0.
        heading_law: base heading law; None -> ``ArposHeadingLaw(model, 1.0)``.
        heading_rate_ref: ``psi_r'(t)`` [rad/s]; None -> 0 (thesis eq. 16).
        attitude_offset: ``R_off`` (3x3) with ``R_d = R_off R_s``; None -> ``R(0) R_s(0)^T``
            (no initial attitude error).
        arpos_disturbance: the ARPOS model's ``p`` (constant) if it has disturbances.
        abstol, reltol: CVODES tolerances.

    Raises:
        ModelParameterError: laws on different models, rotation-matrix spacecraft, torque
            given for an uncontrolled spacecraft.
        DimensionError: wrong sizes.
    """
    model = attitude_law.model
    if translation_law.model is not model:
        raise ModelParameterError("attitude_law and translation_law must share one ArposModel")
    if not isinstance(spacecraft, RigidBody6DOF):
        raise ModelParameterError(
            f"spacecraft must be a RigidBody6DOF, got {type(spacecraft).__name__}"
        )
    if spacecraft.attitude is not Attitude.QUATERNION:
        raise ModelParameterError("spacecraft must use Attitude.QUATERNION")
    if spacecraft_torque is not None and not spacecraft.controlled:
        raise ModelParameterError("spacecraft_torque given for an uncontrolled spacecraft")
    heading = heading_law if heading_law is not None else ArposHeadingLaw(model, 1.0)
    if heading.model is not model:
        raise ModelParameterError("heading_law must use the same ArposModel as the other laws")

    xs0 = as_vector(x_spacecraft0, spacecraft.nx, "x_spacecraft0")
    xa0 = as_vector(x_arpos0, model.nx, "x_arpos0")
    ps = (
        as_vector(spacecraft_disturbance, spacecraft.np, "spacecraft_disturbance")
        if spacecraft_disturbance is not None
        else np.zeros(spacecraft.np)
    )
    pa = (
        as_vector(arpos_disturbance, model.np, "arpos_disturbance")
        if arpos_disturbance is not None
        else np.zeros(model.np)
    )
    t_arr = np.asarray(t_grid, dtype=float)
    if t_arr.ndim != 1 or t_arr.size < 2:
        raise DimensionError(f"t_grid: expected >= 2 times, got shape {t_arr.shape}")

    sl_s = spacecraft.state_slices
    R_s0 = np.array(ca.DM(quat_to_rot(xs0[sl_s["q_wxyz"]])), dtype=float)
    R_a0 = np.array(ca.DM(model.attitude_lab(ca.DM(xa0))), dtype=float)
    if attitude_offset is None:
        R_off = R_a0 @ R_s0.T
    else:
        R_off = check_rotation(attitude_offset, "attitude_offset")

    # ---- symbolic closed loop
    x_s = ca.SX.sym("x_s", spacecraft.nx)
    x_a = ca.SX.sym("x_a", model.nx)
    t = ca.SX.sym("t")
    tau_c = _time_vector(
        (lambda tt: spacecraft_torque(tt, x_s)) if spacecraft_torque is not None else None,
        t,
        "spacecraft_torque",
        3,
    )
    u_s = ca.vertcat(ca.SX.zeros(3, 1), tau_c) if spacecraft.controlled else ca.SX(0, 1)
    xs_dot = spacecraft.xdot(x_s, u_s, ca.DM(ps))
    Om_s = x_s[sl_s["Om"]]
    Om_s_dot = xs_dot[sl_s["Om"]]
    R_d = ca.mtimes(ca.DM(R_off), quat_to_rot(x_s[sl_s["q_wxyz"]]))

    b0 = _time_vector(target_position, t, "target_position", 3)
    v0 = ca.jacobian(b0, t)
    a0 = ca.jacobian(v0, t)
    f = translation_law.force(x_a, b0, v0, a0)
    psi_r_dot = _time_vector(heading_rate_ref, t, "heading_rate_ref", 1)
    psi_r_ddot = ca.jacobian(psi_r_dot, t)
    tau_psi = heading.torque(x_a, psi_r_dot, psi_r_ddot)
    tau_u = attitude_law.torque(x_a, Om_s, Om_s_dot, R_d, f)
    xa_dot = model.xdot(x_a, ca.vertcat(tau_u, f, tau_psi), ca.DM(pa))
    z = ca.vertcat(x_s, x_a, t)
    ode = ca.Function(
        "arpos_closed_loop",
        [z, ca.SX(0, 1), ca.SX(0, 1)],
        [ca.vertcat(xs_dot, xa_dot, 1.0)],
        ["x", "u", "p"],
        ["xdot"],
    )
    z0 = np.concatenate([xs0, xa0, [t_arr[0]]])
    tt, Z = propagate(ode, z0, t_arr, abstol=abstol, reltol=reltol)

    # ---- outputs along the trajectory
    e = model.total_rate(x_a) - Om_s
    e_W, _, V = attitude_law.errors(x_a, Om_s, R_d)
    Q = ca.mtimes(R_d.T, model.attitude_lab(x_a))
    angle = ca.atan2(0.5 * ca.norm_2(vee(Q - Q.T)), 0.5 * (ca.trace(Q) - 1.0))
    pos_err = x_a[model.state_slices["b_g"]] - b0 - ca.DM(np.asarray(translation_law.offset_p_m))
    out = ca.Function("arpos_outputs", [z], [e, e_W, angle, V, pos_err, tau_u, f, tau_psi, tau_c])
    vals = [np.asarray(v, dtype=float) for v in out.map(tt.size)(Z.T)]
    ns = spacecraft.nx
    return ArposSimResult(
        t=tt,
        x_spacecraft=Z[:, :ns],
        x_arpos=Z[:, ns : ns + model.nx],
        rate_error=vals[0].T,
        law_rate_error=vals[1].T,
        attitude_error_rad=vals[2].reshape(-1),
        lyapunov=vals[3].reshape(-1),
        position_error=vals[4].T,
        tau_u=vals[5].T,
        f=vals[6].T,
        tau_psi=vals[7].reshape(-1),
        tau_c=vals[8].T,
        rate_bound=attitude_law.rate_bound,
        asymptotic_rate=attitude_law.asymptotic_rate,
        attitude_offset=R_off,
    )
