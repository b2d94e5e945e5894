"""Closed loop: torque command → VSCMG steering → gimbal servo → full VSCMG dynamics (CVODES).

The controller is :class:`~guidance.control.steering_chain.SteeringChain` (torque law →
steering → servo, unit torques ``u_k`` at each ``t_k``); the plant is
:class:`VscmgPlant`, which propagates ``VscmgSpacecraft.ode`` with CVODES, ``u_k`` held
over ``[t_k, t_{k+1})`` (sample-and-hold). Both are fed to
:class:`~guidance.sim.runner.ClosedLoopRun` (guard with :attr:`GuardPolicy.RAISE`: a
non-finite command raises ``StateError`` and is never propagated).

The torque realised on the spacecraft is measured from the full dynamics by (★) of
``vscmg_steering``: ``L = J_lock(α) Om' + Om × Π − τ_ext`` with ``Om'`` from the ODE.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynamics.errors import ModelParameterError, SolverError
from dynamics.hints import Arr
from dynamics.integrators import cvodes_integrator
from dynamics.validation import as_vector
from dynamics.vscmg import VscmgSpacecraft
from guidance.control.attitude import TorqueLaw
from guidance.control.steering.gimbal_servo import GimbalRateServo
from guidance.control.steering.vscmg_steering import VscmgSteering, default_parameters
from guidance.control.steering_chain import SteeringChain
from guidance.sim.log import ClosedLoopLog, slices_of
from guidance.sim.runner import (
    ClosedLoopRun,
    GuardOptions,
    GuardPolicy,
    RecordOptions,
    Sample,
    Schedule,
)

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


def _names(group: str, n: int) -> list[str]:
    return [f"{group}.{i}" for i in range(n)]


class VscmgPlant:
    """The full VSCMG spacecraft as a :class:`~guidance.sim.runner.SampledPlant`: the
    state ``x`` is measured exactly, the unit torques ``u`` are held over each interval and
    CVODES propagates ``model.ode``; the realised torque (★) is measured at both ends of the
    interval.

    Log columns: ``k``, ``t_s`` [s], ``x`` (nx), ``torque_command`` (3) [N m],
    ``torque_realised``, ``torque_realised_end`` (3) [N m], ``gimbal_rate_cmd`` (n) [rad/s],
    ``rotor_accel_cmd`` (n) [rad/s^2], ``singularity``, ``u`` (nu) [N m] (body frame).

    Args:
        model: the spacecraft; x0: its state at ``t0`` [s]; p: its parameters.
        abstol, reltol: CVODES tolerances.
    """

    def __init__(self, model: VscmgSpacecraft, x0: ArrayLike, p: ArrayLike | None = None,
                 t0: float = 0.0, abstol: float = 1e-10, reltol: float = 1e-10) -> None:
        self.model = model
        self.x = as_vector(x0, model.nx, "x0")
        self.parameters = default_parameters(model, p)
        self._t = float(t0)
        self._k = 0
        self._times: Arr | None = None
        self.abstol, self.reltol = abstol, reltol
        self._F = cvodes_integrator("steering_step", model.ode, None, abstol, reltol)
        self._torque = actuator_torque(model)
        n, nx, nu = model.n, model.nx, model.nu
        self.log_columns: tuple[str, ...] = tuple(
            ["k", "t_s", *_names("x", nx), *_names("torque_command", 3),
             *_names("torque_realised", 3), *_names("torque_realised_end", 3),
             *_names("gimbal_rate_cmd", n), *_names("rotor_accel_cmd", n), "singularity",
             *_names("u", nu)]
        )
        self._slices = {g: (sl if isinstance(sl, slice) else slice(sl, sl + 1))
                        for g, sl in slices_of(self.log_columns).items()}

    @property
    def t(self) -> float:
        """Plant clock [s]."""
        return self._t

    @property
    def measurement_size(self) -> int:
        """``model.nx``."""
        return int(self.model.nx)

    @property
    def control_size(self) -> int:
        """``model.nu``."""
        return int(self.model.nu)

    def prepare(self, schedule: Schedule) -> None:
        """Keep the grid, so the clock lands on its instants exactly."""
        self._times = schedule.times

    def truth(self) -> Arr:
        """The state at the current time."""
        return self.x.copy()

    def measure(self, k: int) -> Arr:
        """The state (exact)."""
        return self.x.copy()

    def nonfinite_fields(self, measurement: Any) -> list[str]:
        """``["x"]`` when the state holds NaN/inf."""
        return [] if np.all(np.isfinite(measurement)) else ["x"]

    def apply(self, command: Arr, dt: float) -> tuple[Arr, Arr]:
        """Propagate over ``dt`` [s] with ``u`` held; the realised torque at both ends."""
        t0 = self._t
        pv = self.parameters
        try:
            xf = self._F(x0=self.x, p=pv, u=command, tf=dt)["xf"]
        except RuntimeError as exc:
            raise SolverError(f"CVODES failed on [{t0:g}, {t0 + dt:g}] s: {exc}") from exc
        x1 = np.asarray(xf, dtype=float).reshape(-1)
        Lr = np.asarray(self._torque(self.x, command, pv), dtype=float).reshape(-1)
        Le = np.asarray(self._torque(x1, command, pv), dtype=float).reshape(-1)
        self.x = x1
        self._k += 1
        self._t = float(self._times[self._k]) if self._times is not None else t0 + dt
        return Lr, Le

    def _put(self, row: Arr, group: str, value: Any) -> None:
        row[self._slices[group]] = value

    def log_row(self, sample: Sample) -> Arr:
        """A row of :attr:`log_columns` (class docstring)."""
        row = np.full(len(self.log_columns), np.nan)
        self._put(row, "k", sample.k)
        self._put(row, "t_s", sample.t)
        self._put(row, "x", sample.truth)
        g = sample.call
        if g is not None and g.decision is not None and sample.command is not None:
            st = g.decision.stats
            self._put(row, "torque_command", st["torque_command_Nm"])
            self._put(row, "gimbal_rate_cmd", st["gimbal_rate_cmd_rad_s"])
            self._put(row, "rotor_accel_cmd", st["rotor_accel_cmd_rad_s2"])
            self._put(row, "singularity", st["singularity"])
            self._put(row, "u", sample.command)
            Lr, Le = sample.outcome
            self._put(row, "torque_realised", Lr)
            self._put(row, "torque_realised_end", Le)
        return row

    def progress_range(self) -> float:
        """Not a distance: NaN."""
        return float("nan")

    def header(self) -> dict[str, Any]:
        """The layouts."""
        return {"measurement_layout": "the full VSCMG state x (dynamics.vscmg)",
                "control_layout": f"unit torques u ({self.model.nu}) [N m]"}

    def manifest(self, final: bool) -> dict[str, Any]:
        """Nothing beyond the runner's."""
        return {}

    def run_log(self, log: ClosedLoopLog) -> SteeringRun:
        """The :class:`SteeringRun` of a finished run's log."""
        rows = log.rows

        def col(group: str, last: bool = False) -> NDArray[np.float64]:
            sl = self._slices[group]
            return np.array(rows[:, sl] if last else rows[:-1, sl], dtype=float)

        return SteeringRun(
            t=col("t_s", True).reshape(-1),
            x=col("x", True),
            torque_command=col("torque_command"),
            torque_realised=col("torque_realised"),
            torque_realised_end=col("torque_realised_end"),
            gimbal_rate_cmd=col("gimbal_rate_cmd"),
            rotor_accel_cmd=col("rotor_accel_cmd"),
            singularity=col("singularity").reshape(-1),
            u=col("u"),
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
