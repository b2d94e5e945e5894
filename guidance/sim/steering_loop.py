"""Closed loop: torque command → VSCMG steering → gimbal servo → full VSCMG dynamics (CVODES).

The controller is :class:`~guidance.control.steering_chain.SteeringChain` (torque law →
steering → servo, unit torques ``u_k`` at each ``t_k``); the plant is
:class:`VscmgPlant`, which propagates ``VscmgSpacecraft.ode`` with CVODES, ``u_k`` held
over ``[t_k, t_{k+1})`` (sample-and-hold). Both are fed to
:class:`~guidance.sim.runner.ClosedLoopRun` (guard with
:attr:`~guidance.sim.options.GuardPolicy.RAISE`: a non-finite command raises ``StateError``
and is never propagated).

The torque realised on the spacecraft is measured from the full dynamics by (★) of
``vscmg_steering``: ``L = J_lock(α) Om' + Om × Π − τ_ext`` with ``Om'`` from the ODE.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from dynamics.vscmg import VscmgSpacecraft
from guidance.control.attitude import TorqueLaw
from guidance.control.steering.gimbal_servo import GimbalRateServo
from guidance.control.steering.vscmg_steering import VscmgSteering, default_parameters
from guidance.control.steering_chain import SteeringChain
from guidance.sim.log import ClosedLoopLog
from guidance.sim.options import GuardOptions, GuardPolicy, RecordOptions
from guidance.sim.protocol import Sample
from guidance.sim.runner import ClosedLoopRun
from guidance.sim.schedule import Schedule
from guidance.sim.state_plant import StatePlant

__all__ = ["SteeringRun", "VscmgPlant", "actuator_torque", "simulate_steering"]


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


class VscmgPlant(StatePlant):
    """The full VSCMG spacecraft as a :class:`~guidance.sim.protocol.SampledPlant`
    (:class:`~guidance.sim.state_plant.StatePlant`): the state ``x`` is measured exactly,
    the unit torques ``u`` are held over each interval while CVODES propagates
    ``model.ode``; the realised torque (★) is measured at both ends of the interval.

    Log columns: ``k``, ``t_s`` [s], ``x`` (nx), ``torque_command`` (3) [N m],
    ``torque_realised``, ``torque_realised_end`` (3) [N m], ``gimbal_rate_cmd`` (n) [rad/s],
    ``rotor_accel_cmd`` (n) [rad/s^2], ``singularity``, ``u`` (nu) [N m] (body frame);
    the commands come from the decisions' stats
    (:class:`~guidance.control.steering_chain.SteeringChain`).

    Args:
        model: the spacecraft; x0: its state at ``t0`` [s]; p: its parameters.
        abstol, reltol: CVODES tolerances.
    """

    def __init__(self, model: VscmgSpacecraft, x0: ArrayLike, p: ArrayLike | None = None,
                 t0: float = 0.0, abstol: float = 1e-10, reltol: float = 1e-10) -> None:
        n = model.n
        super().__init__(
            model.ode, x0, default_parameters(model, p), t0, model.nu,
            (("torque_command", 3), ("torque_realised", 3), ("torque_realised_end", 3),
             ("gimbal_rate_cmd", n), ("rotor_accel_cmd", n), ("singularity", 1),
             ("u", model.nu)),
            abstol, reltol, "steering_step",
        )
        self.model = model
        self._torque = actuator_torque(model)

    def outcome(self, x0: Arr, x1: Arr, command: Arr) -> tuple[Arr, Arr]:
        """The realised torque at ``t_k`` and at ``t_{k+1}⁻`` with ``u_k`` held [N m]."""
        pv = self.parameters
        Lr = np.asarray(self._torque(x0, command, pv), dtype=float).reshape(-1)
        Le = np.asarray(self._torque(x1, command, pv), dtype=float).reshape(-1)
        return Lr, Le

    def fill_row(self, row: Arr, sample: Sample) -> None:
        """The chain's commands and the realised torques (class docstring)."""
        g = sample.call
        if g is None or g.decision is None or sample.command is None:
            return
        st = g.decision.stats
        self.put(row, "torque_command", st["torque_command_Nm"])
        self.put(row, "gimbal_rate_cmd", st["gimbal_rate_cmd_rad_s"])
        self.put(row, "rotor_accel_cmd", st["rotor_accel_cmd_rad_s2"])
        self.put(row, "singularity", st["singularity"])
        self.put(row, "u", sample.command)
        Lr, Le = sample.outcome
        self.put(row, "torque_realised", Lr)
        self.put(row, "torque_realised_end", Le)

    def header(self) -> dict[str, Any]:
        """The layouts."""
        return {"measurement_layout": "the full VSCMG state x (dynamics.vscmg)",
                "control_layout": f"unit torques u ({self.model.nu}) [N m]"}

    def run_log(self, log: ClosedLoopLog) -> SteeringRun:
        """The :class:`SteeringRun` of a finished run's log."""
        col = self.column
        return SteeringRun(
            t=col(log, "t_s").reshape(-1),
            x=col(log, "x"),
            torque_command=col(log, "torque_command", False),
            torque_realised=col(log, "torque_realised", False),
            torque_realised_end=col(log, "torque_realised_end", False),
            gimbal_rate_cmd=col(log, "gimbal_rate_cmd", False),
            rotor_accel_cmd=col(log, "rotor_accel_cmd", False),
            singularity=col(log, "singularity", False).reshape(-1),
            u=col(log, "u", False),
        )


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
    """Propagate torque law → steering → servo → ``model.ode`` with CVODES, sample-and-hold:
    a :class:`~guidance.control.steering_chain.SteeringChain` against a :class:`VscmgPlant`
    in :class:`~guidance.sim.runner.ClosedLoopRun`.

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
    chain = SteeringChain(steering, servo, torque_law, p, feedforward)
    schedule = Schedule.grid(t_grid)
    dt_max = schedule.max_interval
    if servo.bandwidth_rad_s * dt_max > 1.0:
        raise ModelParameterError(
            f"servo bandwidth k = {servo.bandwidth_rad_s:g} rad/s with a sampling step of "
            f"{dt_max:g} s gives k Δt = {servo.bandwidth_rad_s * dt_max:.3g} > 1: the "
            "sample-and-hold rate loop overshoots (unstable beyond 2); lower the bandwidth "
            f"or use a step <= {1.0 / servo.bandwidth_rad_s:g} s"
        )
    plant = VscmgPlant(steering.model, x0, chain.parameters, schedule.t_start, abstol, reltol)
    run = ClosedLoopRun(plant, chain, schedule, guard=GuardOptions(policy=GuardPolicy.RAISE),
                        record=RecordOptions(progress=False))
    return plant.run_log(run.run().log)
