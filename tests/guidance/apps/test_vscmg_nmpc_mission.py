"""``arpo nmpc`` with ``[closed_loop.nmpc] model = "vscmg"``: the NMPC on the VSCMG chaser
model flown on the VSCMG truth plant commanded at its units
(guidance.apps.missions.vscmg_nmpc, guidance.plant.vscmg_unit_truth,
guidance.sim.vscmg_unit_loop).

The shipped docking_vscmg scenario for the first 6 s (N = 40): the truth plant is the full
Euler-Poincare chaser (rotor offset 2 mm, bearing friction) whose on-board computed-torque
servo imposes the commanded accelerations. Physical check: while no motor torque is
clipped and no gimbal-rate limit acts the servo is exact, so the gimbal rates and wheel
speeds at the end are the start's plus the sum of the commanded accelerations times the
sample time (a servo that lagged or a wrong sign in the realisation would miss it), within
the drift the shipped 0.01 deg gimbal-angle sensor noise causes through the gyroscopic term
of the servo's computed torque (bound derived in the test). The
gimbals moved (the torque came from the units), the singularity measure stayed above its
floor, every sample was the NMPC's own command, and the log's stats hold the
accelerations sent.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dynamics.errors import ScenarioError
from guidance.apps.missions.run import run_closed_loop_scenario
from guidance.control.vscmg_nmpc import unit_command_stat_names
from guidance.plant.vscmg_unit_truth import VscmgUnitTruthPlant
from guidance.scenario import read_toml, scenario_from_dict
from guidance.scenario.closed_loop import with_closed_loop_values

ROOT = Path(__file__).resolve().parents[3]


def test_vscmg_nmpc_flies_the_units_on_the_truth_plant() -> None:
    raw = read_toml(ROOT / "scenarios" / "docking_vscmg.toml")
    sc = with_closed_loop_values(scenario_from_dict(raw, "docking_vscmg.toml"),
                                 {"nmpc.model": "vscmg"})  # fmt: skip
    out = run_closed_loop_scenario(sc, None, "nmpc", t_final_s=6.0, progress=False,
                                   compare_optimal=False)  # fmt: skip
    plant = out.plant
    assert isinstance(plant, VscmgUnitTruthPlant)
    m = out.metrics()
    assert m["fallback_count"] == 0 and m["guard_count"] == 0
    units = sc.actuators
    assert units is not None
    n = plant.units.n
    log = out.result.log
    acc = np.column_stack([log.stat(k) for k in unit_command_stat_names(n)])[log.commanded_rows]
    dt = out.result.sample_time
    assert acc.shape == (out.result.steps, 2 * n) and np.all(np.isfinite(acc))
    np.testing.assert_array_equal(acc[-1], plant.last_unit_command)
    internal = plant.internal
    rate_end = dt * acc[:, :n].sum(axis=0)
    speed_end = units.wheel_speed0_rad_s + dt * acc[:, n:].sum(axis=0)
    assert np.max(np.abs(rate_end)) > 1e-3  # the gimbals were driven
    # The gimbal-angle sensor noise (0.01 deg, drawn per sample and held) is physics, not a
    # servo defect: the computed-torque servo inverts the gimbal row of the Euler-Poincare
    # equations on the SENSED angle, whose gyroscopic term -I_s Omega_i (Om . t_i) (t_i =
    # g_i x beta_i; Schaub & Junkins, Analytical Mechanics of Space Systems, sec. 4.8.3)
    # has d/d alpha_i = I_s Omega_i (Om . beta_i). An angle error e_i therefore misplaces
    # the gimbal torque by I_s Omega_i (Om . beta_i) e_i and the gimbal acceleration by that
    # over the gimbal-axis inertia J_ax = J_g[g] + I_t (the hub, 25-35 kg m^2, absorbs the
    # reaction). The rate loop is open on board (its rate command is the tachometer's rate;
    # the NMPC closes it at 1 Hz on the measured rates), so the errors of the N samples,
    # independent, add: std(delta alpha'_i) <= sigma dt I_s |Omega_i| / J_ax
    # sqrt(sum_k |Om|_k^2) (|Om . beta_i| <= |Om|; |Om|_k over sample k: the larger of its
    # ends). Checked at 4 sigma. Without the noise the servo is exact (2e-7 rad/s measured);
    # a noise in degrees read as radians (57x), or one entering the dynamics rather than the
    # sensor, would break the bound. A servo without the feed-forward would lag by
    # alpha'' / k ~ 2e-3 rad/s per sample (k = 20 rad/s).
    sigma = np.deg2rad(raw["actuators"]["gimbal_angle_sigma_deg"])
    assert plant.limits.gimbal_angle_sigma_rad == pytest.approx(sigma)
    unit = units.spacecraft.units[0]
    j_ax = unit.gimbal_inertia[0, 0] + unit.rotor_transverse_inertia
    om = log["x_truth"][:, 10:13]
    om_norm = np.linalg.norm(om, axis=1)
    om_sample = np.maximum(om_norm[:-1], om_norm[1:])  # |Om| over each sample, its ends
    h_wheel = unit.rotor_spin_inertia * np.max(np.abs(internal[2 * n :]))
    bound = 4.0 * sigma * dt * h_wheel / j_ax * float(np.sqrt(np.sum(om_sample**2)))
    # the chaser turned (Om != 0) and the bound is well inside the rate range: not vacuous
    assert 1e-4 < bound < 0.5 * units.gimbal_rate_max_rad_s
    np.testing.assert_allclose(internal[n : 2 * n], rate_end, rtol=0.0, atol=bound)
    # the wheel row I_s (Omega' + beta . Om') = tau_r sees the error through d(beta . Om')
    # / d alpha = t . Om' (and alpha' Om . beta, 1e-3 smaller): |delta Omega'| <= e |Om'|,
    # |Om'| taken as twice the largest sampled change of Om over a sample
    om_dot_max = 2.0 * float(np.max(np.linalg.norm(np.diff(om, axis=0), axis=1))) / dt
    wheel_bound = 4.0 * sigma * dt * np.sqrt(out.result.steps) * om_dot_max
    np.testing.assert_allclose(internal[2 * n :], speed_end, rtol=0.0, atol=wheel_bound)
    assert np.max(np.abs(internal[:n] - units.gimbal0_rad)) > 1e-4
    assert plant.singularity_min >= units.singularity_floor
    assert any("VSCMG units: smallest singularity measure" in note for note in out.notes)
    torque = np.asarray(log["u_command"], dtype=float)[log.commanded_rows][:, 3:]
    assert np.all(torque == 0.0)  # no body torque is commanded: the units are


def test_the_vscmg_model_is_refused_where_it_cannot_fly() -> None:
    """One-line errors naming the key: without VSCMG units, with the thruster desaturation
    (the plan keeps the momentum itself) and with thruster faults (the fault-tolerant hold
    commands a body torque)."""
    raw = read_toml(ROOT / "scenarios" / "docking_vscmg.toml")
    base = scenario_from_dict(raw, "docking_vscmg.toml")
    raw_ideal = read_toml(ROOT / "scenarios" / "docking_tumbling.toml")
    cases = (
        (scenario_from_dict(raw_ideal, "docking_tumbling.toml"), {}, "needs [actuators] type"),
        (scenario_from_dict({**raw, "actuators": {**raw["actuators"], "desaturation": True}},
                            "d.toml"), {}, "desaturation = false"),
        (base, {"faults.stuck_thruster": [{"axis": "y", "t_start_s": 80.0, "force_N": 0.0}]},
         "thruster faults"),
    )  # fmt: skip
    for sc, extra, words in cases:
        with pytest.raises(ScenarioError, match=r"\[closed_loop\.nmpc\] model = \"vscmg\"") as e:
            with_closed_loop_values(sc, {"nmpc.model": "vscmg", **extra})
        assert words in str(e.value) and "\n" not in str(e.value)
