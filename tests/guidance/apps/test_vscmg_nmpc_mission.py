"""``arpo nmpc`` with ``[closed_loop.nmpc] model = "vscmg"``: the NMPC on the VSCMG chaser
model flown on the VSCMG truth plant commanded at its units
(guidance.apps.missions.vscmg_nmpc, guidance.plant.vscmg_unit_truth,
guidance.sim.vscmg_unit_loop).

The shipped docking_vscmg scenario for the first 6 s (N = 40): the truth plant is the full
Euler-Poincare chaser (rotor offset 2 mm, bearing friction) whose on-board computed-torque
servo imposes the commanded accelerations. Physical check: while no motor torque is
clipped and no gimbal-rate limit acts the servo is exact, so the gimbal rates and wheel
speeds at the end are the start's plus the sum of the commanded accelerations times the
sample time (a servo that lagged or a wrong sign in the realisation would miss it). The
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
    # the servo's computed torque is evaluated on the SENSED gimbal angles: with the shipped
    # 0.01 deg gimbal-angle noise the realised rates were measured 3.9e-3 rad/s off the
    # commanded ones after 6 s (2e-7 without it); this checks the servo itself
    raw["actuators"]["gimbal_angle_sigma_deg"] = 0.0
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
    # a servo without the feed-forward would lag by alpha'' / k ~ 2e-3 rad/s (k = 20 rad/s)
    np.testing.assert_allclose(internal[n : 2 * n], rate_end, atol=1e-6)
    np.testing.assert_allclose(internal[2 * n :], speed_end, atol=1e-6)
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
