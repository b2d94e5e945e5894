"""Closed loop: a chaser ARPOS simulator mimicking an orbiting chaser spacecraft
(thesis ch. 4; equations.md §6).

The controller is :class:`~guidance.control.arpos_mimicking.ArposMimicking` (attitude,
heading and translation laws); the plant is :class:`ArposPlant`, the combined state::

    z = [x_s (spacecraft, dynamics.rigid_body quaternion layout, 13),
         x_a (ARPOS, dynamics.arpos layout, 15), t (clock, 1)]

propagated by CVODES: the mimicked spacecraft
(:class:`~guidance.control.arpos_mimicking.MimickedSpacecraft`, driven by its own torque,
e.g. :func:`~guidance.control.attitude.attitude_hold_torque`) and the ARPOS under the
controller's law. Both are fed to :class:`~guidance.sim.runner.ClosedLoopRun`, which
samples the loop at the output times, guards
(:attr:`~guidance.sim.options.GuardPolicy.RAISE`) and logs it.

The laws act continuously: :class:`ArposPlant` closes the loop inside its ODE with the
controller's own law Function (``ArposMimicking.function``), without sample-and-hold, so
the closed-loop error equations (``J_b e' = -L e``, Theorem 1; the translation's
second-order response) hold to the integrator's tolerance. The command the runner passes
at ``t_k`` is that law's value at ``z_k`` (guarded, logged), which is what the ODE applies
at ``t_k``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import DimensionError
from dynamics.hints import Arr
from dynamics.integrators import propagate
from dynamics.rigid_body import RigidBody6DOF
from dynamics.validation import as_vector
from guidance.control.arpos import ArposAttitudeLaw, ArposHeadingLaw, ArposTranslationLaw
from guidance.control.arpos_mimicking import ArposMimicking, MimickedSpacecraft, TimeFunction
from guidance.control.attitude import SpacecraftTorque
from guidance.io.atomic import atomic_path
from guidance.sim.options import GuardOptions, GuardPolicy, RecordOptions
from guidance.sim.protocol import Sample
from guidance.sim.runner import ClosedLoopRun
from guidance.sim.schedule import Schedule
from guidance.sim.state_plant import StatePlant

__all__ = ["ArposPlant", "ArposSimResult", "simulate_arpos_mimicking"]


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


class ArposPlant(StatePlant):
    """The mimicked spacecraft and the ARPOS, ``z = [x_s, x_a, t]``, as a
    :class:`~guidance.sim.protocol.SampledPlant` (:class:`~guidance.sim.state_plant.StatePlant`;
    module docstring): ``z' = [x_s'(t, x_s), x_a'(x_a, law(z), p_a), 1]`` with the
    controller's law inside the ODE (continuous feedback).

    Since the feedback is inside the ODE, the trajectory does not depend on the sampled
    commands: :meth:`prepare` integrates it over the whole schedule in ONE CVODES run
    (output at the samples) and :meth:`apply` steps along it. Restarting CVODES at every
    sample instead accumulates the integrator's error at each restart (measured: 3.7e-7 m
    over 3000 samples at tol 1e-10 in the translation response, against 1.4e-8 m for one
    run), which would hide the exactness of the error equations.

    Log columns: ``k``, ``t_s`` [s], ``x`` (``z``), ``u`` (the law's
    ``[tau_u, f, tau_psi]`` at ``t_k``).

    Args:
        controller: the ARPOS laws (its ``function`` is embedded).
        z0: ``z`` at ``t0`` [s]; arpos_disturbance: the ARPOS model's ``p`` (constant).
        abstol, reltol: CVODES tolerances.
    """

    def __init__(self, controller: ArposMimicking, z0: ArrayLike, t0: float,
                 arpos_disturbance: ArrayLike | None = None, abstol: float = 1e-10,
                 reltol: float = 1e-10) -> None:
        model, ms = controller.model, controller.mimicked
        pa = (as_vector(arpos_disturbance, model.np, "arpos_disturbance")
              if arpos_disturbance is not None else np.zeros(model.np))
        ns = ms.nx
        z = ca.SX.sym("z", controller.measurement_size)
        x_s, x_a, t = z[:ns], z[ns : ns + model.nx], z[ns + model.nx]
        xa_dot = model.xdot(x_a, controller.function(z), ca.DM(pa))
        ode = ca.Function("arpos_closed_loop", [z, ca.SX(0, 1), ca.SX(0, 1)],
                          [ca.vertcat(ms.xdot(t, x_s), xa_dot, 1.0)], ["x", "u", "p"],
                          ["xdot"])
        super().__init__(ode, z0, np.zeros(0), t0, controller.control_size,
                         (("u", controller.control_size),), abstol, reltol, "arpos_step")
        self._trajectory = np.zeros((0, z.numel()))

    def prepare(self, schedule: Schedule) -> None:
        """Integrate the closed loop over the whole schedule in one CVODES run (outputs at
        the samples; class docstring)."""
        super().prepare(schedule)
        times = schedule.times
        if times is None:
            times = schedule.t_start + schedule.interval(0) * np.arange(schedule.n_steps + 1)
        _, self._trajectory = propagate(self.ode, self.x, times, abstol=self.abstol,
                                        reltol=self.reltol)

    def apply(self, command: Arr, dt: float) -> None:
        """Advance to the next sample of the continuous trajectory (the law, inside the
        ODE, is what acted; ``command`` is its value at ``t_k``)."""
        self._k += 1
        self.x = self._trajectory[self._k].copy()
        self._t = float(self._times[self._k]) if self._times is not None else self._t + dt

    def fill_row(self, row: Arr, sample: Sample) -> None:
        """The law's value at ``t_k``."""
        if sample.command is not None:
            self.put(row, "u", sample.command)

    def header(self) -> dict[str, Any]:
        """The layouts."""
        return {"measurement_layout": "z = [x_s (13), x_a (15), t]",
                "control_layout": "[tau_u (3) N m, f (3) N, tau_psi (1) N m]"}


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
        t_grid: output times [s], strictly increasing (the runner's samples).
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
        StateError: the law gave NaN/inf (never propagated).
    """
    mimicked = MimickedSpacecraft(spacecraft, spacecraft_torque, spacecraft_disturbance)
    model = attitude_law.model
    xs0 = as_vector(x_spacecraft0, spacecraft.nx, "x_spacecraft0")
    xa0 = as_vector(x_arpos0, model.nx, "x_arpos0")
    t_arr = np.asarray(t_grid, dtype=float)
    if t_arr.ndim != 1 or t_arr.size < 2:
        raise DimensionError(f"t_grid: expected >= 2 times, got shape {t_arr.shape}")
    if attitude_offset is None:
        R_s0 = np.array(ca.DM(mimicked.rotation(ca.DM(xs0))), dtype=float)
        R_a0 = np.array(ca.DM(model.attitude_lab(ca.DM(xa0))), dtype=float)
        attitude_offset = R_a0 @ R_s0.T
    controller = ArposMimicking(attitude_law, translation_law, mimicked, attitude_offset,
                                target_position=target_position, heading_law=heading_law,
                                heading_rate_ref=heading_rate_ref)
    schedule = Schedule.grid(t_arr)
    z0 = np.concatenate([xs0, xa0, [schedule.t_start]])
    plant = ArposPlant(controller, z0, schedule.t_start, arpos_disturbance, abstol, reltol)
    run = ClosedLoopRun(plant, controller, schedule, guard=GuardOptions(policy=GuardPolicy.RAISE),
                        record=RecordOptions(progress=False)).run()
    tt = plant.column(run.log, "t_s").reshape(-1)
    Z = plant.column(run.log, "x")
    vals = [np.asarray(v, dtype=float) for v in controller.diagnostics.map(tt.size)(Z.T)]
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
        attitude_offset=controller.attitude_offset,
    )
