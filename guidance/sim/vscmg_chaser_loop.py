"""Closed loop: force/torque law -> thrusters + VSCMG steering + servo -> VSCMG chaser truth.

The plant adapter :class:`VscmgChaserPlant` propagates the full
:class:`~dynamics.vscmg_chaser.VscmgChaser` (thesis-form translation, Euler-Poincare
rotation with rotor offset and friction) with CVODES, the command held over each interval
after the drive limits of :class:`~guidance.plant.vscmg_chaser.VscmgChaserTruth` (thrust
and motor-torque clipping, wheel-speed saturation, gimbal-rate limit); the controller
measures the state with the gimbal-angle sensor noise. The controller is a
:class:`~guidance.control.vscmg_realisation.VscmgChaserController`; both are fed to
:class:`~guidance.sim.runner.ClosedLoopRun` (guard RAISE: a non-finite command raises and
is never integrated).

Logged per sample: the applied command, the limiter flags, the singularity measure
``m = det(C C^T)`` of the unit gimbal-torque directions ``C = [g_i x beta_i]``
(:func:`ocp.problems.slew.vscmg_singularity_measure`, the measure the slew OCP bounds) and
the inertial linear and angular momenta (first integrals without thrust, gravity and
disturbance: thesis eq. 66).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynamics.hints import Arr
from guidance.control.vscmg_realisation import VscmgChaserController
from guidance.plant.vscmg_chaser import VscmgChaserTruth
from guidance.sim.log import ClosedLoopLog
from guidance.sim.options import GuardOptions, GuardPolicy, RecordOptions
from guidance.sim.protocol import Sample
from guidance.sim.runner import ClosedLoopRun
from guidance.sim.schedule import Schedule
from guidance.sim.state_plant import StatePlant
from ocp.problems.slew import vscmg_singularity_measure

__all__ = ["VscmgChaserPlant", "VscmgChaserRun", "simulate_vscmg_chaser"]


@dataclass(frozen=True)
class VscmgChaserRun:
    """Log of a VSCMG chaser closed loop; the per-interval arrays have one row per
    ``[t_k, t_{k+1})``, the others one per sample.

    Attributes:
        t: sampling times (N+1) [s]; x: true states (N+1, nx).
        singularity: ``m = det(C C^T)`` (N+1,); H_inertial, p_inertial: momenta (N+1, 3).
        u_applied: the command after the limits (N, 3 + 2n).
        wheel_speed_limited, gimbal_rate_limited: limiter flags (N, n).
        rate_scale: the realisation's gimbal-rate scaling (N,).
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    singularity: NDArray[np.float64]
    H_inertial: NDArray[np.float64]
    p_inertial: NDArray[np.float64]
    u_applied: NDArray[np.float64]
    wheel_speed_limited: NDArray[np.float64]
    gimbal_rate_limited: NDArray[np.float64]
    rate_scale: NDArray[np.float64]


class VscmgChaserPlant(StatePlant):
    """The VSCMG chaser truth as a sampled plant (module docstring).

    Args:
        truth: the model with its drive limits and sensors; x0: its state at ``t0`` [s];
        p: the chaser's parameters (disturbances; zero by default); seed: of the
        gimbal-angle sensor noise; abstol, reltol: CVODES tolerances.
    """

    def __init__(self, truth: VscmgChaserTruth, x0: ArrayLike, p: ArrayLike | None = None,
                 t0: float = 0.0, seed: int = 0, abstol: float = 1e-10,
                 reltol: float = 1e-10) -> None:  # fmt: skip
        c, n = truth.chaser, truth.n
        super().__init__(
            c.ode, x0, np.zeros(c.np) if p is None else p, t0, 3 + 2 * n,
            (("singularity", 1), ("H_inertial", 3), ("p_inertial", 3), ("u_applied", 3 + 2 * n),
             ("wheel_speed_limited", n), ("gimbal_rate_limited", n), ("rate_scale", 1)),
            abstol, reltol, "vscmg_chaser_step",
        )  # fmt: skip
        self.vehicle = truth
        self._rng = np.random.default_rng(seed)
        self._m = vscmg_singularity_measure(c.spacecraft)
        self._alpha = c.state_slices["alpha"]

    def measure(self, k: int) -> Arr:
        """The state with gimbal-angle sensor noise."""
        return self.vehicle.measure(self.x, self._rng)

    def ode_control(self, command: Arr) -> Arr:
        """The command after the drive limits at the current state."""
        return self.vehicle.apply_limits(self.x, command).u_applied

    def fill_row(self, row: Arr, sample: Sample) -> None:
        """Singularity, momenta; with a command, the applied command and the flags."""
        x = np.asarray(sample.truth, dtype=float)
        self.put(row, "singularity", float(self._m(x[self._alpha])))
        lin, ang = self.vehicle.momenta(x, self.parameters)
        self.put(row, "H_inertial", ang)
        self.put(row, "p_inertial", lin)
        if sample.command is None:
            return
        out = self.vehicle.apply_limits(x, sample.command)
        self.put(row, "u_applied", out.u_applied)
        self.put(row, "wheel_speed_limited", out.wheel_speed_limited)
        self.put(row, "gimbal_rate_limited", out.gimbal_rate_limited)
        g = sample.call
        if g is not None and g.decision is not None:
            self.put(row, "rate_scale", g.decision.stats.get("rate_scale", np.nan))

    def header(self) -> dict[str, Any]:
        """The layouts."""
        return {"measurement_layout": "the VscmgChaser state x (dynamics.vscmg_chaser)",
                "control_layout": f"[phi_c (3) N, tau_gimbal ({self.vehicle.n}), "
                                  f"tau_rotor ({self.vehicle.n}) N m]"}  # fmt: skip

    def run_log(self, log: ClosedLoopLog) -> VscmgChaserRun:
        """The :class:`VscmgChaserRun` of a finished run's log."""
        col = self.column
        return VscmgChaserRun(
            t=col(log, "t_s").reshape(-1), x=col(log, "x"),
            singularity=col(log, "singularity").reshape(-1),
            H_inertial=col(log, "H_inertial"), p_inertial=col(log, "p_inertial"),
            u_applied=col(log, "u_applied", False),
            wheel_speed_limited=col(log, "wheel_speed_limited", False),
            gimbal_rate_limited=col(log, "gimbal_rate_limited", False),
            rate_scale=col(log, "rate_scale", False).reshape(-1),
        )  # fmt: skip


def simulate_vscmg_chaser(
    controller: VscmgChaserController, truth: VscmgChaserTruth, x0: ArrayLike,
    t_grid: ArrayLike, p: ArrayLike | None = None, seed: int = 0,
    abstol: float = 1e-10, reltol: float = 1e-10,
) -> VscmgChaserRun:  # fmt: skip
    """Fly ``controller`` against ``truth`` from ``x0`` on the sampling grid ``t_grid`` [s]
    (module docstring).

    Raises:
        StateError: a NaN/inf command (never passed to the plant).
        SolverError: CVODES failed on an interval.
    """
    schedule = Schedule.grid(t_grid)
    plant = VscmgChaserPlant(truth, x0, p, schedule.t_start, seed, abstol, reltol)
    run = ClosedLoopRun(plant, controller, schedule, guard=GuardOptions(policy=GuardPolicy.RAISE),
                        record=RecordOptions(progress=False))  # fmt: skip
    return plant.run_log(run.run().log)
