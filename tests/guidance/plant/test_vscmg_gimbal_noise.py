"""How the gimbal-angle sensor noise reaches the VSCMG truth plant commanded at its units
(guidance.plant.vscmg_unit_truth with the on-board computed-torque servo,
guidance.control.vscmg_nmpc.servo_acceleration_law).

The noise is a measurement error: it enters only the servo, which inverts the
Euler-Poincare gimbal row on the sensed angle. That row's gyroscopic term is
``-I_s Omega_i (Om . t_i)`` with ``t_i = g_i x beta_i`` (Schaub & Junkins, Analytical
Mechanics of Space Systems, sec. 4.8.3); rotating ``beta_i`` about ``g_i`` gives
``d t_i / d alpha_i = -beta_i``, so an angle error ``e_i`` misplaces the gimbal torque by
``I_s Omega_i (Om . beta_i) e_i`` and the realised gimbal acceleration by

    d alpha''_i / d e_i = I_s Omega_i (Om . beta_i) / J_ax,   J_ax = J_g[g] + I_t,

the hub (25-35 kg m^2) absorbing the reaction. Checked against the plant's own ODE
Jacobian: the closed-form sensitivity to 1 %, under 1 % of it from the other units'
errors, and under 1 % of it on a hub at rest (no gyroscopic term; what remains is the
mass-matrix dependence on the angle), so the noise does not act through the servo's gains
nor, being a measurement error, directly on the dynamics.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from guidance.apps.missions.vscmg_nmpc import build_unit_plant
from guidance.scenario import read_toml, scenario_from_dict
from guidance.scenario.closed_loop import closed_loop_config, with_closed_loop_values

ROOT = Path(__file__).resolve().parents[3]


def test_gimbal_angle_noise_acts_through_the_gyroscopic_term_only() -> None:
    raw = read_toml(ROOT / "scenarios" / "docking_vscmg.toml")
    sc = with_closed_loop_values(scenario_from_dict(raw, "docking_vscmg.toml"),
                                 {"nmpc.model": "vscmg"})  # fmt: skip
    plant = build_unit_plant(closed_loop_config(sc), sc, sc.actuators)
    n = plant.units.n
    ode = plant._ode_ext
    x_sym = ca.SX.sym("x", 26 + 3 * n)
    p_sym = ca.SX.sym("p", 12 + 3 * n)
    acc = ode(x_sym, ca.DM.zeros(3), p_sym)[26 + n : 26 + 2 * n]  # alpha''
    sens = ca.Function("s", [x_sym, p_sym], [ca.jacobian(acc, p_sym[12 + 2 * n :])])
    x0 = np.concatenate([plant.state.x, plant.internal])
    p0 = np.zeros(12 + 3 * n)
    p0[12 : 12 + 2 * n] = 0.01 * np.array([1.0, -0.5, 0.3, -0.8, 0.2, 0.1, -0.3, 0.4])
    x0[26 + n : 26 + 2 * n] = [0.02, -0.01, 0.03, -0.02]  # gimbals moving

    x_rest = x0.copy()
    x_rest[10:13] = 0.0
    s_rest = np.asarray(sens(x_rest, p0), dtype=float)

    x_turn = x0.copy()
    om = 0.04 * np.array([0.3, 0.9, 0.3])  # the tumble rate, about 2.3 deg/s
    x_turn[10:13] = om
    s_turn = np.asarray(sens(x_turn, p0), dtype=float)
    predicted = np.array([
        u.rotor_spin_inertia * x_turn[26 + 2 * n + i] * float(om @ u.spin_axis0)
        / (u.gimbal_inertia[0, 0] + u.rotor_transverse_inertia)
        for i, u in enumerate(plant.units.units)  # alpha = 0: beta_i = beta0_i
    ])  # fmt: skip
    assert np.min(np.abs(predicted)) > 1.0  # 3.4 and 10.3 s^-2 here: not a vacuous check
    np.testing.assert_allclose(np.diag(s_turn), predicted, rtol=0.01)
    off = s_turn - np.diag(np.diag(s_turn))
    assert np.max(np.abs(off)) < 0.01 * np.max(np.abs(predicted))
    assert np.max(np.abs(s_rest)) < 0.01 * np.max(np.abs(predicted))
    assert plant.limits.gimbal_angle_sigma_rad == pytest.approx(np.deg2rad(0.01))
