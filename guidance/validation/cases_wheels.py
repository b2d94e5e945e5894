"""Reaction-wheel case against Basilisk: three orthogonal wheels (``VscmgMode.REACTION_WHEEL``,
``orthogonal_wheels``) under a piecewise-constant schedule of motor torques (needs ``bsk``;
registered by :mod:`guidance.validation.cases_actuators`)."""

from __future__ import annotations

import numpy as np

from dynamics.vscmg import VscmgMode, VscmgSpacecraft
from dynamics.vscmg_geometry import orthogonal_wheels
from guidance.validation.actuator_basilisk import TorqueSchedule
from guidance.validation.actuator_mapping import ACTUATOR_UNIT, reaction_wheel_mapping
from guidance.validation.actuator_setup import (
    ActuatorSetup,
    attitude_rate_differences,
    compare_with_basilisk,
    setup_lines,
)
from guidance.validation.basilisk_sim import BasiliskRun
from guidance.validation.registry import CaseResult
from guidance.validation.setups import TUMBLE_INERTIA, fmt_mat

__all__ = [
    "case_reaction_wheels",
    "rw_setup",
]


def rw_setup() -> ActuatorSetup:
    """Three orthogonal wheels on the tumble-case hub, spinning, under a 4-segment schedule."""
    sc = VscmgSpacecraft(
        100.0, TUMBLE_INERTIA, orthogonal_wheels(ACTUATOR_UNIT), mode=VscmgMode.REACTION_WHEEL
    )
    schedule = TorqueSchedule(
        np.array([0.0, 20.0, 60.0, 90.0]),
        1e-3 * np.array([[8.0, -5.0, 6.0], [-10.0, 6.0, -4.0], [4.0, -2.0, 9.0], [0.0, 3.0, -6.0]]),
    )
    return ActuatorSetup(
        sc=sc,
        sigma_BN=np.array([0.1, 0.2, -0.3]),
        omega_BN_B=np.array([0.05, -0.03, 0.02]),
        gimbal_angles=np.zeros(3),
        gimbal_rates=np.zeros(3),
        wheel_speeds=np.array([150.0, -100.0, 80.0]),
        schedule=schedule,
    )


def case_reaction_wheels(quick: bool = False) -> CaseResult:
    """Three orthogonal reaction wheels under a schedule of motor torques (120 s)."""
    setup = rw_setup()
    run = BasiliskRun(duration_s=40.0 if quick else 120.0, step_s=0.01, sample_s=1.0)
    t = run.sample_times
    X = setup.ours(t)
    Y = setup.ours(t, TorqueSchedule.constant(np.zeros(setup.sc.nu)))
    effects = attitude_rate_differences(setup.sc, X, Y)
    sl = setup.sc.state_slices
    effects["wheel_speed"] = np.max(np.abs(X[:, sl["gamma_dot"]] - Y[:, sl["gamma_dot"]]), axis=1)
    rk4 = (
        "Basilisk RK4 at h = 0.01 s; the fastest motions are the body rate and the "
        "rotor-hub coupling |h_w| / J ~ 0.3 rad/s: global error ~ T w (w h)^4 / 120 ~ 2e-11 "
        "rad a priori (measured 1e-12, step-halving estimate in the table); CVODES Adams at "
        "reltol 1e-14 ~1e-13 per rad; tolerance 1e-10 rad and 1e-10 rad/s (rates ~0.1 rad/s)"
    )
    wheel = (
        "wheel speeds ~150 rad/s: CVODES reltol 1e-14 gives ~1e-12 rad/s, Basilisk's RK4 "
        "the same order (measured 2e-12): tolerance 1e-10 rad/s (7e-13 relative)"
    )
    tol = {"attitude": (1e-10, rk4), "rate": (1e-10, rk4), "wheel_speed": (1e-10, wheel)}
    comps, _ = compare_with_basilisk(setup, run, tol, effects)
    return CaseResult(
        name="reaction_wheels",
        title="Spacecraft with 3 orthogonal reaction wheels under motor torques",
        setup=setup_lines(setup, run, "reactionWheelStateEffector")
        + [
            "mapping: Basilisk hub inertia = J_b + the three locked gimbal structures "
            f"{fmt_mat(reaction_wheel_mapping(setup.sc)[0])} kg m^2; Js = I_s, Jt = Jg = I_t",
            "effect column: the project's model with the motor torques off",
        ],
        comparisons=comps,
    ).finalize()
