"""``arpo solve`` of a docking scenario with ``[actuators] type = "vscmg"`` (the shipped
scenarios/docking_vscmg.toml): the pipeline builds the VSCMG docking OCP, not the
ideal-torque one (which ``arpo track`` still plans with), from the scenario's units (the
NLP's without mounting offsets, the verification's with the 2 mm rotor offset and
friction), and the new keys are validated
with one-line errors. The solve itself is tests/ocp/problems/test_docking_vscmg.py (small
case) and benchmarks/bench_vscmg_docking.py (the shipped scenario).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dynamics.errors import ScenarioError
from guidance.apps.solve import pipeline
from guidance.apps.solve.vscmg_docking import vscmg_docking_spec
from guidance.scenario import load_scenario, read_toml, scenario_from_dict
from guidance.scenario.shipped import shipped_names
from ocp.problems import VscmgDockingSpec

ROOT = Path(__file__).resolve().parents[3]
SCENARIO = ROOT / "scenarios" / "docking_vscmg.toml"


def test_shipped_vscmg_docking_builds_the_vscmg_ocp(monkeypatch: pytest.MonkeyPatch) -> None:
    assert "docking_vscmg" in shipped_names()
    sc = load_scenario(SCENARIO)
    built: list[VscmgDockingSpec] = []

    class Recorder:  # stands in for the NLP build (tested in test_docking_vscmg)
        def __init__(self, spec: VscmgDockingSpec, solver: object) -> None:
            built.append(spec)

    monkeypatch.setattr(pipeline, "VscmgDockingProblem", Recorder)
    monkeypatch.setattr(pipeline, "DockingProblem", lambda spec, solver: ("ideal", spec))
    assert isinstance(pipeline.build_problem(sc, vscmg_docking=True), Recorder)
    # the closed loops' plan (arpo track) stays the ideal-torque docking OCP
    assert pipeline.build_problem(sc) == ("ideal", sc.spec)
    vs = built[0]
    # the plan's share of the units (plan_limit_fraction) and of the body torque
    f = sc.actuators.plan_limit_fraction
    assert 0.0 < f < 1.0
    np.testing.assert_allclose(vs.docking.actuators.torque_max_Nm,
                               f * np.asarray(sc.spec.actuators.torque_max_Nm))
    np.testing.assert_allclose(vs.docking.actuators.thrust_max_N, sc.spec.actuators.thrust_max_N)
    assert vscmg_docking_spec(sc, sc.actuators).spacecraft.n == 4
    assert np.allclose(vs.gimbal0_rad, 0.0) and np.allclose(vs.wheel_speed0_rad_s, 300.0,
                                                             rtol=1e-3)  # fmt: skip
    assert vs.truth_spacecraft is not None and vs.truth_spacecraft.units[0].rotor_offset == 0.002
    assert all(u.rotor_offset == 0.0 for u in vs.spacecraft.units)
    assert vs.momentum_capacity_Nms == 12.0
    assert vs.gimbal_rate_max_rad_s == pytest.approx(f * 0.05, rel=1e-3)
    assert vs.gimbal_torque_max_Nm == pytest.approx(f * sc.actuators.gimbal_torque_max_Nm)
    assert vs.wheel_speed_bounds_rad_s == sc.actuators.wheel_speed_bounds_rad_s
    # the whole vehicle's inertia at alpha_0 is the [chaser] one (the hub is what remains)
    J_lock = np.asarray(vs.spacecraft.mass_matrix(vs.gimbal0_rad), dtype=float)[:3, :3]
    assert np.allclose(J_lock, np.diag([30.0, 35.0, 25.0]), atol=1e-9)


def test_stored_momentum_bound_is_validated() -> None:
    raw = read_toml(SCENARIO)
    raw["actuators"]["stored_momentum_max_Nms"] = -1.0
    with pytest.raises(ScenarioError, match=r"\[actuators\] stored_momentum_max_Nms"):
        scenario_from_dict(raw, "bad.toml")
