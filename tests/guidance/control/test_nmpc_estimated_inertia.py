"""The NMPC's tumble prediction on the navigation estimate's target inertia
(guidance.control.nmpc ``target_inertia``, ocp.problems.docking.nmpc
``DockingNmpc.set_target_inertia``): with a wrong scenario (prior) inertia and
``[navigation] mode = "mhe"``, the predicted target attitude at the end of the horizon is
the torque-free propagation (thesis eq. 6) with the estimated inertia, not with the prior."""

from __future__ import annotations

import copy
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dynamics.batched import quat_conj, quat_log, quat_mul, quat_to_rot
from guidance.apps.missions.run import _attach_inertia, build_plant
from guidance.control.base import ControlDecision
from guidance.control.nmpc import NmpcDockingController
from guidance.navigation.config import MheSettings
from guidance.navigation.estimator import NavigationEstimator
from guidance.scenario import load_scenario, scenario_from_dict
from guidance.scenario.closed_loop import closed_loop_config
from ocp.errors import OcpDefinitionError

SCENARIO = Path(__file__).resolve().parents[3] / "scenarios" / "docking_tumbling.toml"
#: The prior's target inertia factors: J1/J3 1.5 and J2/J3 1.28 against the true 1.2, 1.6.
WRONG = [1.25, 0.8, 1.0]


def _propagate(q0: np.ndarray, om0: np.ndarray, J: np.ndarray, n: float, T: float
               ) -> np.ndarray:  # fmt: skip
    """Target quaternion (body -> LVLH) after ``T`` [s]: torque-free Euler equations with
    ``J`` and the kinematics relative to the LVLH frame rotating at ``n`` about z (an
    independent integration, DOP853 at 1e-12)."""
    w_L = np.array([0.0, 0.0, n])

    def f(_t: float, y: np.ndarray) -> np.ndarray:
        q, om = y[0:4] / np.linalg.norm(y[0:4]), y[4:7]
        w = om - quat_to_rot(q).T @ w_L
        dq = 0.5 * quat_mul(q, np.concatenate([[0.0], w]))
        return np.concatenate([dq, np.linalg.solve(J, np.cross(J @ om, om))])

    y = solve_ivp(f, (0.0, T), np.concatenate([q0, om0]), method="DOP853", rtol=1e-12,
                  atol=1e-12).y[:, -1]  # fmt: skip
    return y[0:4] / np.linalg.norm(y[0:4])


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(quat_log(quat_mul(quat_conj(a), b))))


@pytest.fixture(scope="module")
def flown() -> tuple[NmpcDockingController, NavigationEstimator, ControlDecision]:
    """The shipped scenario with the wrong prior, ``mode = "mhe"``: 75 s of the estimator
    on the drifting truth (the MHE's ratios observable and handed to the EKF), then the
    scenario's NMPC wired to the estimator as ``run_closed_loop_scenario`` wires it, reset
    and stepped once on the estimate."""
    raw = copy.deepcopy(load_scenario(SCENARIO).raw)
    raw["navigation"]["mode"] = "mhe"
    raw["closed_loop"]["mismatch"]["target_inertia_factor"] = WRONG
    sc = scenario_from_dict(raw, "wrong_prior.toml")
    config = closed_loop_config(sc)
    plant = build_plant(config, sc)
    est = NavigationEstimator.for_plant(
        dataclasses.replace(config.navigation, mhe=MheSettings(window=30, every=10)), plant,
        1.0, 5)  # fmt: skip
    for k in range(75):
        truth = plant.relative_state()
        est.estimate(k, est.measure(k, truth), truth)
        est.record_command(np.zeros(6))
        plant.step(np.zeros(6), 1.0)
    pc, pt = config.ports
    ctrl = NmpcDockingController.for_plant(plant, pc, pt, sc.spec.actuators,
                                           sc.spec.constraints, config.nmpc.config,
                                           config.nmpc.plan)  # fmt: skip
    assert _attach_inertia(ctrl, est)
    t = 75.0
    truth = plant.relative_state()
    m = est.estimate(75, est.measure(75, truth), truth)
    ctrl.reset(t, m)
    return ctrl, est, ctrl.step(t, m)


def test_prediction_follows_the_estimated_inertia_not_the_prior(
        flown: tuple[NmpcDockingController, NavigationEstimator, ControlDecision]) -> None:
    """The MHE's ratios (within 5 % of the true 1.2 / 1.6) replace the prior's 1.5 / 1.28
    in the NMPC: its inertia is the estimator's, its prediction of the target attitude 40 s
    (the horizon) ahead matches an independent propagation with that inertia within
    1e-8 rad and is more than 5 deg from the propagation with the prior. The change is
    logged as an event. Measured: ratios 1.216 / 1.632, 1.3e-11 rad against 18.8 deg."""
    ctrl, est, decision = flown
    nmpc = ctrl.nmpc
    J_est = est.target_inertia_kgm2()
    J_prior = np.asarray(nmpc.model.target.inertia_kgm2, dtype=float)
    assert np.allclose(nmpc.target_inertia_kgm2, J_est, rtol=1e-12)
    r_est = np.diag(J_est)[0:2] / J_est[2, 2]
    assert np.all(np.abs(r_est / np.array([1.2, 1.6]) - 1.0) < 0.05)
    assert np.all(np.abs(np.diag(J_prior)[0:2] / J_prior[2, 2] / r_est - 1.0) > 0.1)
    XT = nmpc.plan_target
    assert XT is not None
    T = nmpc.N * nmpc.sample_time_s
    n = nmpc.model.mean_motion
    q_est = _propagate(XT[0, 0:4], XT[0, 4:7], J_est, n, T)
    q_prior = _propagate(XT[0, 0:4], XT[0, 4:7], J_prior, n, T)
    e_est, e_prior = _angle(XT[-1, 0:4], q_est), _angle(XT[-1, 0:4], q_prior)
    assert e_est < 1e-8
    assert e_prior > math.radians(5.0)
    assert ctrl.last_solution is not None and ctrl.last_solution.success
    assert [e for e in decision.events if e.startswith(
        "tumble prediction: estimated target inertia ratios")]


def test_default_inertia_reproduces_the_model_and_a_foreign_one_is_refused(
        flown: tuple[NmpcDockingController, NavigationEstimator, ControlDecision]) -> None:
    """At the model's inertia (scale 1, the ``ekf`` mode's nominal) the prediction is the
    unscaled one to the last bit; an inertia that is not the model's with rescaled principal
    moments (other axes), or not positive, is refused with the form it must have."""
    ctrl, est, _ = flown
    nmpc, sf = ctrl.nmpc, ctrl.nmpc.sf
    xt = est.current(0.0)
    x = np.concatenate([xt.q_target_to_lvlh, xt.Om_target])
    assert np.array_equal(np.asarray(sf.target_prediction(x)),
                          np.asarray(sf.scaled_target_prediction(x, np.ones(3))))
    J0 = np.asarray(nmpc.model.target.inertia_kgm2, dtype=float)
    with pytest.raises(OcpDefinitionError, match="principal moments rescaled"):
        nmpc.set_target_inertia(J0 + np.array([[0.0, 5.0, 0.0], [5.0, 0.0, 0.0],
                                               [0.0, 0.0, 0.0]]))  # fmt: skip
    with pytest.raises(OcpDefinitionError, match="positive diagonal"):
        nmpc.set_target_inertia([600.0, -1.0, 500.0])
    before = nmpc.target_inertia_scale.copy()
    nmpc.set_target_inertia(np.diag(J0) * np.array([1.0, 2.0, 1.0]))
    assert np.allclose(nmpc.target_inertia_scale, [1.0, 2.0, 1.0])
    assert np.array_equal(nmpc.predict_target(x)[0], x)
    nmpc.target_inertia_scale = before
