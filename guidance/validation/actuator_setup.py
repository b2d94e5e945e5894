"""One actuator case's spacecraft, initial state and torques on both sides, and the
per-quantity comparison of the project's run against Basilisk's (attitude, body rate, wheel
speeds, gimbal angles and rates; the estimate of Basilisk's own error from a run at twice
the step)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from dynamics.hints import Arr
from dynamics.vscmg import VscmgMode, VscmgSpacecraft
from guidance.validation.actuator_basilisk import (
    ReactionWheelAttachment,
    TorqueSchedule,
    VscmgAttachment,
    propagate_schedule,
)
from guidance.validation.actuator_mapping import reaction_wheel_mapping, vscmg_mapping
from guidance.validation.basilisk_sim import (
    BasiliskRun,
    BasiliskSpacecraft,
    BasiliskTrajectory,
    run_basilisk,
)
from guidance.validation.conventions import attitude_error_angle, quat_from_sigma_bn
from guidance.validation.propagation import DEFAULT_ABSTOL, DEFAULT_RELTOL
from guidance.validation.registry import Comparison, basilisk_comparisons
from guidance.validation.setups import fmt_mat, fmt_vec

__all__ = [
    "ActuatorSetup",
    "attitude_rate_differences",
    "compare_with_basilisk",
    "setup_lines",
]


# --------------------------------------------------------------------------- one spacecraft


@dataclass(frozen=True, eq=False)
class ActuatorSetup:
    """One case's spacecraft, initial state and torques, with both sides' builders."""

    sc: VscmgSpacecraft
    sigma_BN: Arr
    omega_BN_B: Arr
    gimbal_angles: Arr
    gimbal_rates: Arr
    wheel_speeds: Arr
    schedule: TorqueSchedule

    @property
    def q0(self) -> Arr:
        """Initial hub attitude ``q_wxyz`` (body -> inertial) from ``sigma_BN``."""
        return np.asarray(quat_from_sigma_bn(self.sigma_BN), dtype=float)

    def x0(self) -> Arr:
        """The project's initial state (``sc``'s layout)."""
        kw: dict[str, Any] = {"q_wxyz": self.q0, "omega": self.omega_BN_B}
        kw["gamma_dot"] = self.wheel_speeds
        if self.sc.mode is VscmgMode.VSCMG:
            kw["alpha"] = self.gimbal_angles
            kw["alpha_dot"] = self.gimbal_rates
        return self.sc.state(**kw)

    def hub_and_attachment(self, sample_ns: int) -> tuple[float, Arr, Any]:
        """Basilisk hub mass [kg], inertia [kg m^2] and the effector attachment."""
        if self.sc.mode is VscmgMode.REACTION_WHEEL:
            hub, wheels = reaction_wheel_mapping(self.sc)
            att: Any = ReactionWheelAttachment(wheels, self.wheel_speeds, self.schedule, sample_ns)
            return self.sc.total_mass, hub, att
        hub, units = vscmg_mapping(self.sc)
        att = VscmgAttachment(
            units,
            self.gimbal_angles,
            self.gimbal_rates,
            self.wheel_speeds,
            self.schedule,
            sample_ns,
        )
        return self.sc.hub_mass, hub, att

    def basilisk(self, run: BasiliskRun) -> BasiliskTrajectory:
        """Basilisk's run of this setup."""
        mass, hub, att = self.hub_and_attachment(run.sample_ns)
        craft = BasiliskSpacecraft(mass, hub, sigma_BN=self.sigma_BN, omega_BN_B=self.omega_BN_B)
        return run_basilisk(craft, run, [att])

    def ours(self, t: Arr, schedule: TorqueSchedule | None = None) -> Arr:
        """The project's states ``(len(t), nx)`` on the grid ``t`` [s] (``schedule``
        replaces the setup's torques if given)."""
        return propagate_schedule(
            self.sc, self.x0(), t, self.schedule if schedule is None else schedule
        )


def _differences(sc: VscmgSpacecraft, X: Arr, traj: BasiliskTrajectory) -> dict[str, Arr]:
    """Per-sample differences between project states ``X`` and a Basilisk run."""
    sl = sc.state_slices
    q_bsk = quat_from_sigma_bn(traj.sigma_BN)
    out = {
        "attitude": np.asarray(attitude_error_angle(X[:, sl["q_wxyz"]], q_bsk), dtype=float),
        "rate": np.linalg.norm(X[:, sl["omega"]] - traj.omega_BN_B, axis=1),
        "wheel_speed": np.max(np.abs(X[:, sl["gamma_dot"]] - traj.extras["wheel_speeds"]), axis=1),
    }
    if "alpha" in sl:
        out["gimbal_angle"] = np.max(
            np.abs(X[:, sl["alpha"]] - traj.extras["gimbal_angles"]), axis=1
        )
        out["gimbal_rate"] = np.max(
            np.abs(X[:, sl["alpha_dot"]] - traj.extras["gimbal_rates"]), axis=1
        )
    return out


def _bsk_differences(a: BasiliskTrajectory, b: BasiliskTrajectory) -> dict[str, Arr]:
    out = {
        "attitude": np.asarray(
            attitude_error_angle(quat_from_sigma_bn(a.sigma_BN), quat_from_sigma_bn(b.sigma_BN)),
            dtype=float,
        ),
        "rate": np.linalg.norm(a.omega_BN_B - b.omega_BN_B, axis=1),
        "wheel_speed": np.max(np.abs(a.extras["wheel_speeds"] - b.extras["wheel_speeds"]), axis=1),
    }
    if "gimbal_angles" in a.extras:
        for key, name in (("gimbal_angle", "gimbal_angles"), ("gimbal_rate", "gimbal_rates")):
            out[key] = np.max(np.abs(a.extras[name] - b.extras[name]), axis=1)
    return out


def attitude_rate_differences(sc: VscmgSpacecraft, X: Arr, Y: Arr) -> dict[str, Arr]:
    """Per-sample attitude angle [rad] and body-rate [rad/s] differences of two project runs
    (the "effect" column: how much a modelled term changes the result)."""
    sl = sc.state_slices
    return {
        "attitude": np.asarray(
            attitude_error_angle(X[:, sl["q_wxyz"]], Y[:, sl["q_wxyz"]]), dtype=float
        ),
        "rate": np.linalg.norm(X[:, sl["omega"]] - Y[:, sl["omega"]], axis=1),
    }


_QUANTITIES = {
    "attitude": ("attitude error angle of R_ours^T R_bsk", "rad"),
    "rate": ("body rate |Om - omega_BN_B|", "rad/s"),
    "wheel_speed": ("wheel speed max_i |gamma'_i - Omega_i|", "rad/s"),
    "gimbal_angle": ("gimbal angle max_i |alpha_i - gamma_i(bsk)|", "rad"),
    "gimbal_rate": ("gimbal rate max_i |alpha'_i - gammaDot_i(bsk)|", "rad/s"),
}


def compare_with_basilisk(
    setup: ActuatorSetup,
    run: BasiliskRun,
    tolerances: dict[str, tuple[float, str]],
    effects: dict[str, Arr] | None = None,
) -> tuple[list[Comparison], Arr]:
    """Compare ``setup`` flown by the project and by Basilisk on ``run``'s grid.

    Returns the comparisons (one per quantity with its tolerance and reason, and Basilisk's
    own error estimated from a run at twice the step) and the sample times [s].
    """
    setup.schedule.check_grid(run.sample_s)
    traj = setup.basilisk(run)
    coarse = setup.basilisk(run.with_step(2.0 * run.step_s))
    X = setup.ours(traj.t)
    diff = _differences(setup.sc, X, traj)
    est = _bsk_differences(coarse, traj)
    comps = basilisk_comparisons(traj.t, diff, est, tolerances, _QUANTITIES, effects)
    return comps, traj.t


def setup_lines(setup: ActuatorSetup, run: BasiliskRun, basilisk_model: str) -> list[str]:
    """The report's description of a case: spacecraft, unit, initial state, torques, run."""
    sc = setup.sc
    u = sc.units[0]
    sch = setup.schedule
    seg = "; ".join(
        f"from {t0:g} s: {fmt_vec(v)}" for t0, v in zip(sch.times, sch.values, strict=True)
    )
    lines = [
        f"hub mass {sc.hub_mass:g} kg, hub inertia J_b {fmt_mat(sc.hub_inertia)} kg m^2; "
        f"{sc.n} units, mode `{sc.mode.value}`",
        f"unit: I_s = {u.rotor_spin_inertia:g}, I_t = {u.rotor_transverse_inertia:g} kg m^2, "
        f"J_g^G = {fmt_mat(u.gimbal_inertia)} kg m^2 in [g, β, g×β], m_g = {u.gimbal_mass:g} "
        f"kg, m_r = {u.rotor_mass:g} kg, ℓ = 0, |ρ_g| = "
        f"{float(np.linalg.norm(u.gimbal_position)):g} m",
        f"initial `sigma_BN` = {fmt_vec(setup.sigma_BN)}, `omega_BN_B` = "
        f"{fmt_vec(setup.omega_BN_B)} rad/s, wheel speeds {fmt_vec(setup.wheel_speeds)} rad/s"
        + (
            f", gimbal angles {fmt_vec(setup.gimbal_angles)} rad, gimbal rates "
            f"{fmt_vec(setup.gimbal_rates)} rad/s"
            if sc.mode is VscmgMode.VSCMG
            else ""
        ),
        f"internal torques [N m] (piecewise constant, our control layout): {seg}",
        f"duration {run.stop_ns / 1e9:g} s, samples every {run.sample_s:g} s",
        f"Basilisk: `{basilisk_model}` (balanced), RK4 at h = {run.step_s:g} s (estimate from "
        "a second run at 2h); torques written by a Python module each step (zero-order hold)",
        f"project: `VscmgSpacecraft` (quaternion), CVODES Adams, reltol {DEFAULT_RELTOL:g}, "
        f"abstol {DEFAULT_ABSTOL:g}, one run per torque segment",
    ]
    return lines
