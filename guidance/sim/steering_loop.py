"""Closed loop: torque command → VSCMG steering → gimbal servo → full VSCMG dynamics (CVODES).

At every sampling instant ``t_k`` the torque law gives ``L_r(t_k, x_k)``, the steering law
turns it into ``(α'_cmd, γ''_cmd)`` with its singularity measure ``δ``, the servo turns those
into unit torques ``u_k`` through the model's own mass matrix, and CVODES propagates
``VscmgSpacecraft.ode`` with ``u_k`` held over ``[t_k, t_{k+1})`` (sample-and-hold).

The torque realised on the spacecraft is measured from the full dynamics by (★) of
``vscmg_steering``: ``L = J_lock(α) Om' + Om × Π − τ_ext`` with ``Om'`` from the ODE.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynamics.errors import ModelParameterError, SolverError, StateError
from dynamics.integrators import cvodes_integrator
from dynamics.validation import as_vector
from dynamics.vscmg import VscmgSpacecraft
from guidance.control.attitude import TorqueLaw
from guidance.control.steering.gimbal_servo import GimbalRateServo
from guidance.control.steering.vscmg_steering import VscmgSteering, default_parameters

__all__ = ["SteeringRun", "actuator_torque", "simulate_steering"]

def actuator_torque(model: VscmgSpacecraft) -> ca.Function:
    """Torque the units exert on the spacecraft, from the full dynamics (★ of
    ``vscmg_steering``): ``L = J_lock(α) Om' + Om × Π − τ_ext`` [N m], body frame, with
    ``Om'`` from ``model.ode`` and ``Π``, ``J_lock = ∂Π/∂Om`` from ``model.momenta``
    (thesis eqs. 63, 66). SX Function ``(x, u, p) -> torque``."""
    x = ca.SX.sym("x", model.nx)
    u = ca.SX.sym("u", model.nu)
    p = ca.SX.sym("p", model.np)
    om = model.state_slice("omega")
    Pi = model.momenta(x, p)[0]
    Jl = ca.jacobian(Pi, x)[:, om]
    wd = model.ode(x, u, p)[om]
    L = ca.mtimes(Jl, wd) + ca.cross(x[om], Pi) - p[:3]
    return ca.Function("actuator_torque", [x, u, p], [L], ["x", "u", "p"], ["torque"])


@dataclass(frozen=True)
class SteeringRun:
    """Log of a steering closed loop; row ``k`` of the per-interval arrays is interval
    ``[t_k, t_{k+1})``.

    Attributes:
        t: sampling times (N+1) [s].
        x: states (N+1, nx).
        torque_command: ``L_r`` (N, 3) [N m], body frame.
        torque_realised: torque from the full dynamics at ``t_k`` with ``u_k`` (N, 3) [N m].
        torque_realised_end: same at ``t_{k+1}⁻`` (held ``u_k``, state ``x_{k+1}``) (N, 3).
        gimbal_rate_cmd: ``α'_cmd`` (N, n) [rad/s].
        rotor_accel_cmd: ``γ''_cmd`` (N, n) [rad/s^2].
        singularity: ``δ`` at each step (N,).
        u: unit torques (N, nu) [N m].
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    torque_command: NDArray[np.float64]
    torque_realised: NDArray[np.float64]
    torque_realised_end: NDArray[np.float64]
    gimbal_rate_cmd: NDArray[np.float64]
    rotor_accel_cmd: NDArray[np.float64]
    singularity: NDArray[np.float64]
    u: NDArray[np.float64]


def simulate_steering(
    steering: VscmgSteering,
    servo: GimbalRateServo,
    torque_law: TorqueLaw,
    x0: ArrayLike,
    t_grid: ArrayLike,
    p: ArrayLike | None = None,
    feedforward: bool = True,
    abstol: float = 1e-10,
    reltol: float = 1e-10,
) -> SteeringRun:
    """Propagate torque law → steering → servo → ``model.ode`` with CVODES, sample-and-hold.

    Args:
        steering, servo: built on the same ``VscmgSpacecraft`` object.
        torque_law: ``L_r(t, x)`` [N m], body frame, evaluated at each ``t_k``.
        x0: initial state (nx); t_grid: strictly increasing sampling times [s].
        p: model parameters (``tau_ext`` [N m], and rotor speeds in CONSTANT_SPEED_CMG mode).
        feedforward: give the servo ``α''_ff = (α'_cmd,k − α'_cmd,k−1)/Δt`` (backward
            difference, zero at the first step).
        abstol, reltol: CVODES tolerances.

    Raises:
        ModelParameterError: steering and servo on different models, or ``k Δt > 1`` (the
            sampled rate loop would overshoot; lower the bandwidth or the step).
        StateError: a NaN/inf command (never passed to the plant).
        SolverError: CVODES failed on an interval.
    """
    model = steering.model
    if servo.model is not model:
        raise ModelParameterError(
            "simulate_steering: steering.model and servo.model must be the same "
            "VscmgSpacecraft object"
        )
    t = np.asarray(t_grid, dtype=float).reshape(-1)
    if t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
        raise ModelParameterError(
            "t_grid must hold at least two finite, strictly increasing times [s]"
        )
    dt_max = float(np.max(np.diff(t)))
    if servo.bandwidth_rad_s * dt_max > 1.0:
        raise ModelParameterError(
            f"servo bandwidth k = {servo.bandwidth_rad_s:g} rad/s with a sampling step of "
            f"{dt_max:g} s gives k Δt = {servo.bandwidth_rad_s * dt_max:.3g} > 1: the "
            "sample-and-hold rate loop overshoots (unstable beyond 2); lower the bandwidth "
            f"or use a step <= {1.0 / servo.bandwidth_rad_s:g} s"
        )
    xk = as_vector(x0, model.nx, "x0")
    pv = default_parameters(model, p)
    n, N = model.n, t.size - 1
    F = cvodes_integrator("steering_step", model.ode, None, abstol, reltol)
    torque = actuator_torque(model)
    X = np.empty((N + 1, model.nx))
    X[0] = xk
    Lc, Lr, Le = (np.empty((N, 3)) for _ in range(3))
    A, Gd, U = np.empty((N, n)), np.empty((N, n)), np.empty((N, model.nu))
    S = np.empty(N)
    prev: NDArray[np.float64] | None = None
    for k in range(N):
        dt = t[k + 1] - t[k]
        L = as_vector(torque_law(float(t[k]), X[k].copy()), 3, f"torque_law(t={t[k]:g}, x)")
        cmd = steering.command(X[k], L, pv)
        ff = np.zeros(n) if (prev is None or not feedforward) else (cmd.gimbal_rate - prev) / (
            t[k] - t[k - 1]
        )
        prev = cmd.gimbal_rate
        sc = servo.command(X[k], cmd.gimbal_rate, cmd.rotor_acceleration, pv, ff)
        if not (np.all(np.isfinite(sc.u)) and np.isfinite(cmd.singularity)):
            raise StateError(
                f"steering/servo produced a non-finite command at t = {t[k]:g} s "
                f"(δ = {cmd.singularity:g}); the plant was not propagated"
            )
        try:
            xf = F(x0=X[k], p=pv, u=sc.u, tf=dt)["xf"]
        except RuntimeError as exc:
            raise SolverError(f"CVODES failed on [{t[k]:g}, {t[k + 1]:g}] s: {exc}") from exc
        X[k + 1] = np.asarray(xf, dtype=float).reshape(-1)
        Lc[k], A[k], Gd[k], S[k], U[k] = L, cmd.gimbal_rate, cmd.rotor_acceleration, (
            cmd.singularity
        ), sc.u
        Lr[k] = np.asarray(torque(X[k], sc.u, pv), dtype=float).reshape(-1)
        Le[k] = np.asarray(torque(X[k + 1], sc.u, pv), dtype=float).reshape(-1)
    return SteeringRun(
        t=t.copy(),
        x=X,
        torque_command=Lc,
        torque_realised=Lr,
        torque_realised_end=Le,
        gimbal_rate_cmd=A,
        rotor_accel_cmd=Gd,
        singularity=S,
        u=U,
    )
