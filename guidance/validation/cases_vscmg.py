"""VSCMG cases against Basilisk: a 4-unit pyramid with free gimbals and no internal
torque, and the same pyramid under piecewise-constant gimbal and wheel torques (needs
``bsk``; registered by :mod:`guidance.validation.cases_actuators`)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dynamics.hints import Arr
from dynamics.vscmg import VscmgMode, VscmgSpacecraft
from dynamics.vscmg_geometry import pyramid_array
from guidance.validation.actuator_basilisk import TorqueSchedule, propagate_schedule
from guidance.validation.actuator_mapping import ACTUATOR_UNIT, vscmg_mapping
from guidance.validation.actuator_setup import ActuatorSetup, compare_with_basilisk, setup_lines
from guidance.validation.basilisk_sim import BasiliskRun
from guidance.validation.conventions import attitude_error_angle
from guidance.validation.registry import CaseResult
from guidance.validation.setups import TUMBLE_INERTIA, fmt_vec

__all__ = [
    "case_vscmg_torque_free",
    "case_vscmg_torqued",
    "vscmg_setup",
]


def vscmg_setup(schedule: TorqueSchedule | None) -> ActuatorSetup:
    """The 4-unit pyramid (mount radius 0.3 m) with gyroscopically stable rotor speeds;
    ``schedule`` of ``[tau_gimbal, tau_rotor]`` [N m], or none (torque-free)."""
    units = pyramid_array(ACTUATOR_UNIT, mount_radius_m=0.3)
    sc = VscmgSpacecraft(100.0, TUMBLE_INERTIA, units, mode=VscmgMode.VSCMG)
    Om0 = np.array([0.05, -0.03, 0.02])
    alpha0 = np.array([0.1, -0.2, 0.3, 0.05])
    beta = np.array(
        [
            np.asarray(u.spin_axis(a), dtype=float).reshape(3)
            for u, a in zip(units, alpha0, strict=True)
        ]
    )
    # Free gimbals on a rotating hub behave as gyrocompasses: unit i is stable when its rotor
    # momentum I_s gamma'_i beta_i points along Om (gamma'_i Om . beta_i > 0) and diverges at
    # ~sqrt(I_s |gamma'_i Om . beta_i| / J_gg) ~ 1/s otherwise; the signs below keep every
    # unit stable, so the comparison measures the models, not a chaotic amplification.
    gd0 = 50.0 * np.sign(beta @ Om0) * np.array([1.0, 0.9, 1.1, 0.95])
    zero = TorqueSchedule.constant(np.zeros(2 * sc.n))
    return ActuatorSetup(
        sc=sc,
        sigma_BN=np.array([0.1, 0.2, -0.3]),
        omega_BN_B=Om0,
        gimbal_angles=alpha0,
        gimbal_rates=np.array([0.01, -0.02, 0.0, 0.015]),
        wheel_speeds=gd0,
        schedule=zero if schedule is None else schedule,
    )


def _vscmg_tolerances() -> dict[str, tuple[float, str]]:
    rk4 = (
        "Basilisk RK4 at h = 0.0025 s; the fastest modes are the gimbal-rotor oscillations "
        "(linearisation: up to 2.8 rad/s), so RK4's global error is ~ T w (w h)^4 / 120 ~ "
        "7e-9 in the fast coordinates and less in the attitude; the measured differences "
        "equal Basilisk's step-halving estimate (table) to a few per cent, i.e. they are "
        "Basilisk's integration error (CVODES Adams at reltol 1e-14 is ~1e-12); tolerance "
        "1e-9 rad and 1e-9 rad/s (4x above the measured 2.5e-10 over 120 s)"
    )
    gimbal = (
        "gimbal angles swing by ~1 rad at rates up to ~0.5 rad/s: the same RK4 error, in "
        "the fast coordinates (a priori ~7e-9, measured 6e-9 over 120 s): tolerance 3e-8 "
        "rad and 3e-8 rad/s"
    )
    wheel = (
        "wheel speeds ~50 rad/s, changed only by the wheel torques and the coupling "
        "gs . Om': error of the body-rate size; tolerance 1e-9 rad/s"
    )
    return {
        "attitude": (1e-9, rk4),
        "rate": (1e-9, rk4),
        "gimbal_angle": (3e-8, gimbal),
        "gimbal_rate": (3e-8, gimbal),
        "wheel_speed": (1e-9, wheel),
    }


def _vscmg_effects(setup: ActuatorSetup, t: Arr) -> dict[str, Arr]:
    """Locked gimbals (reaction-wheel mode, same rotor speeds and torques) vs free gimbals."""
    X = setup.ours(t)
    rw = VscmgSpacecraft(
        setup.sc.hub_mass, setup.sc.hub_inertia, setup.sc.units, mode=VscmgMode.REACTION_WHEEL
    )
    n = setup.sc.n
    locked_units = tuple(
        replace(u, spin_axis0=np.asarray(u.spin_axis(a), dtype=float).reshape(3))
        for u, a in zip(setup.sc.units, setup.gimbal_angles, strict=True)
    )
    rw = replace(rw, units=locked_units)
    x0 = rw.state(q_wxyz=setup.q0, omega=setup.omega_BN_B, gamma_dot=setup.wheel_speeds)
    sched = TorqueSchedule(setup.schedule.times, setup.schedule.values[:, n:])
    Y = propagate_schedule(rw, x0, t, sched)
    sx, sy = setup.sc.state_slices, rw.state_slices
    return {
        "attitude": np.asarray(
            attitude_error_angle(X[:, sx["q_wxyz"]], Y[:, sy["q_wxyz"]]), dtype=float
        ),
        "rate": np.linalg.norm(X[:, sx["omega"]] - Y[:, sy["omega"]], axis=1),
    }


def _vscmg_case(name: str, title: str, setup: ActuatorSetup, quick: bool, note: str) -> CaseResult:
    run = BasiliskRun(duration_s=30.0 if quick else 120.0, step_s=0.0025, sample_s=1.0)
    t = run.sample_times
    comps, _ = compare_with_basilisk(setup, run, _vscmg_tolerances(), _vscmg_effects(setup, t))
    hub, units = vscmg_mapping(setup.sc)
    u0 = units[0]
    return CaseResult(
        name=name,
        title=title,
        setup=setup_lines(setup, run, "vscmgStateEffector")
        + [
            "pyramid (`pyramid_array`, skew 54.74 deg, mount radius 0.3 m, so Σ m ρ_g = 0 and "
            "the parallel-axis terms are exercised); mapping of unit 0: gsHat0 = β0 = "
            f"{fmt_vec(u0.gsHat0_B)}, gtHat0 = g × β0 = {fmt_vec(u0.gtHat0_B)}, ggHat = g = "
            f"{fmt_vec(u0.ggHat_B)}, IG1..3 = ({u0.IG1:g}, {u0.IG2:g}, {u0.IG3:g}), "
            f"IW1..3 = ({u0.IW1:g}, {u0.IW2:g}, {u0.IW3:g}) kg m^2",
            "rotor speed signs chosen so that every free gimbal is gyroscopically stable "
            "(gamma'_i Om . beta_i > 0); with the opposite signs the linearisation has "
            "eigenvalues ~ +1/s and any two integrators part exponentially",
            note,
        ],
        comparisons=comps,
    ).finalize()


def case_vscmg_torque_free(quick: bool = False) -> CaseResult:
    """Four-unit VSCMG pyramid with free gimbals and no internal torque (120 s)."""
    return _vscmg_case(
        "vscmg_torque_free",
        "Spacecraft with a 4-VSCMG pyramid, free gimbals, torque-free",
        vscmg_setup(None),
        quick,
        "effect column: the same rotors with the gimbals locked at their initial angles "
        "(reaction-wheel mode)",
    )


def _vscmg_schedule() -> TorqueSchedule:
    g = 1e-3 * np.array([1.0, -2.0, 1.5, 0.5])
    w = 2e-3 * np.array([1.0, -0.5, 0.75, -1.0])
    times = np.array([0.0, 10.0, 30.0, 50.0, 60.0])
    values = np.array(
        [np.r_[g, w], np.r_[-g, 0.5 * w], np.r_[g, -w], np.r_[-g, w], np.r_[0 * g, -0.5 * w]]
    )
    return TorqueSchedule(times, values)


def case_vscmg_torqued(quick: bool = False) -> CaseResult:
    """Four-unit VSCMG pyramid under piecewise-constant gimbal and wheel torques."""
    return _vscmg_case(
        "vscmg_torqued",
        "Spacecraft with a 4-VSCMG pyramid under gimbal and wheel torques",
        vscmg_setup(_vscmg_schedule()),
        quick,
        "effect column: the same rotors and wheel torques with the gimbals locked at their "
        "initial angles (reaction-wheel mode), i.e. without the gimbal dynamics and torques",
    )
