"""The VSCMG docking plan of ``arpo solve`` leaves the tracking feedback its share of the
units (``[actuators] plan_limit_fraction``, guidance.apps.solve.vscmg_docking.plan_scenario).

The shipped docking_vscmg scenario's plan on a coarse grid (N = 10, one RK4 step per
interval) and, to keep the test short, on a fixed 120 s horizon at minimum energy (the
shipped minimum time is 107.4 s, so the plan needs most of its share): at every node the
gimbal rates are within ``f`` times the drives' limit, the units' equivalent body torque
within ``(1 - b_L) f torque_max_Nm`` (``b_L`` the NLP's torque back-off), the motor
torques within ``(1 - b) f`` times theirs (``b`` the motor-torque back-off), and the wheel
speeds inside their (unscaled) bounds; the gimbal rates reach their share, so the margin
left to the feedback is the fraction's, not slack of the plan. The ``arpo track`` plan
goes through the same function with its ``ocp_limit_fraction``. The full shipped
minimum-time plan (N = 30) is benchmarks/bench_bridge.py's figure.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from dynamics.errors import ScenarioError
from guidance.apps.solve.pipeline import build_problem
from guidance.apps.solve.vscmg_docking import plan_scenario
from guidance.scenario import read_toml, scenario_from_dict
from ocp.problems.docking.vscmg import VscmgDockingProblem

ROOT = Path(__file__).resolve().parents[3]
SCENARIO = ROOT / "scenarios" / "docking_vscmg.toml"
RTOL = 1e-6  # IPOPT's bound tolerance, relative


def test_shipped_plan_leaves_the_stated_margin_on_every_node() -> None:
    raw = copy.deepcopy(read_toml(SCENARIO))
    f = float(raw["actuators"]["plan_limit_fraction"])
    assert 0.0 < f < 1.0  # the shipped plan leaves a margin
    raw["discretisation"].update(N=10, n_substeps=1)
    raw["objective"] = {"type": "minimum_energy"}
    raw["horizon"] = {"fixed_s": 120.0}
    sc = scenario_from_dict(raw, "docking_vscmg_coarse.toml")
    units = sc.actuators
    assert units is not None
    problem = build_problem(sc, vscmg_docking=True)
    assert isinstance(problem, VscmgDockingProblem)
    res = problem.solve()
    assert res.success
    n, nxd = problem.n, problem.model.nx
    X, U = res.X, res.U
    rates = X[:, nxd + n : nxd + 2 * n]
    speeds = X[:, nxd + 2 * n :]
    assert np.max(np.abs(rates)) <= f * units.gimbal_rate_max_rad_s * (1.0 + RTOL)
    lo, hi = units.wheel_speed_bounds_rad_s
    assert np.all(speeds >= lo * (1.0 - RTOL)) and np.all(speeds <= hi * (1.0 + RTOL))
    L = problem.body_torque(X[:-1], U)
    tau_plan = (1.0 - units.torque_backoff) * f * np.asarray(sc.spec.actuators.torque_max_Nm)
    assert np.all(np.abs(L) <= tau_plan * (1.0 + RTOL))
    assert np.max(np.abs(rates)) > 0.99 * f * units.gimbal_rate_max_rad_s  # its share binds
    spec = problem.vspec
    tau_motor = np.asarray(problem.functions.outputs.map(U.shape[0])(X[:-1].T, U.T)[0]).T
    kb = 1.0 - units.limit_backoff
    assert np.max(np.abs(tau_motor[:, :n])) <= kb * f * units.gimbal_torque_max_Nm * (1 + RTOL)
    assert np.max(np.abs(tau_motor[:, n:])) <= kb * f * units.wheel_torque_max_Nm * (1 + RTOL)
    assert spec.gimbal_torque_max_Nm == pytest.approx(f * units.gimbal_torque_max_Nm)
    assert spec.wheel_torque_max_Nm == pytest.approx(f * units.wheel_torque_max_Nm)
    assert spec.wheel_speed_bounds_rad_s == units.wheel_speed_bounds_rad_s


def test_plan_share_is_validated_and_leaves_the_states_bounds() -> None:
    sc = scenario_from_dict(read_toml(SCENARIO), "docking_vscmg.toml")
    assert plan_scenario(sc, 1.0) is sc
    half = plan_scenario(sc, 0.5, thrust=True)
    assert half.actuators is not None and sc.actuators is not None
    assert half.actuators.gimbal_rate_max_rad_s == pytest.approx(
        0.5 * sc.actuators.gimbal_rate_max_rad_s)
    assert half.actuators.singularity_floor == sc.actuators.singularity_floor
    assert half.actuators.momentum_capacity_Nms == sc.actuators.momentum_capacity_Nms
    np.testing.assert_allclose(half.spec.actuators.thrust_max_N,  # type: ignore[union-attr]
                               0.5 * np.asarray(sc.spec.actuators.thrust_max_N))  # type: ignore[union-attr]
    for bad in (0.0, 1.5, float("nan")):
        with pytest.raises(ScenarioError, match=r"plan_limit_fraction") as e:
            plan_scenario(sc, bad)
        assert "\n" not in str(e.value)
    raw = read_toml(SCENARIO)
    raw["actuators"]["plan_limit_fraction"] = 0.0
    with pytest.raises(ScenarioError, match=r"\[actuators\] plan_limit_fraction") as e:
        scenario_from_dict(raw, "bad.toml")
    assert "\n" not in str(e.value)
