"""The inertia-ratio MHE in the loop (``[navigation] mode = "mhe"``): warm starts and
missing samples of the NLP (guidance.navigation.mhe), the tracker fed by the estimator on
the shipped scenario's truth plant (guidance.navigation.mhe_loop), its observability
report for a principal-axis spin, and the EKF's target model scaled by the ratios
(guidance.navigation.models: torque-free Euler equations, thesis eq. 6)."""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from test_mhe import J_TRUE, WINDOW, _samples

from dynamics.errors import ModelParameterError
from guidance.apps.missions.run import build_plant
from guidance.navigation.config import MheSettings, NavigationMode
from guidance.navigation.estimator import NavigationEstimator
from guidance.navigation.mhe import InertiaMhe
from guidance.navigation.mhe_loop import principal_ratios
from guidance.navigation.models import NavigationModel, X
from guidance.scenario import load_scenario, scenario_from_dict
from guidance.scenario.closed_loop import closed_loop_config

SCENARIO = Path(__file__).resolve().parents[3] / "scenarios" / "docking_tumbling.toml"
STEPS = 75
SETTINGS = MheSettings(window=30, every=10)


def test_missing_samples_and_a_warm_start(mhe: InertiaMhe) -> None:
    """A window with every third sample missing (weight 0, the slot filled with a wrong
    attitude) still finds the ratios within 5 %. The next window, 10 samples later (its
    last 10 samples not arrived yet: weight 0), warm-started from the first one's
    trajectory shifted to its start (``shifted_guess``) and its multipliers: the guess's
    start attitude is within 0.01 rad and its rate within 1e-3 rad/s of the new solution
    (the shift is right), the warm solve needs no more IPOPT iterations than the cold one
    from the arrival guess and finds the same solution. Measured: ratios 1.216 / 1.598;
    7 iterations cold, 6 warm; guess 4e-3 rad and 6e-4 rad/s off."""
    axis = np.array([0.5, 2.0, 1.0])
    q_all, _ = _samples(np.radians(2.3) * axis / np.linalg.norm(axis), seed=4)
    w = np.ones(WINDOW + 1)
    w[2::3] = 0.0
    q_bad = q_all.copy()
    q_bad[2::3] = [0.0, 1.0, 0.0, 0.0]  # fillers: ignored
    first = mhe.estimate(q_bad, weights=w)
    truth = J_TRUE[0:2] / J_TRUE[2]
    assert first.observable
    assert np.all(np.abs(np.asarray(first.ratios) / truth - 1.0) < 0.05)
    shift = 10
    q_new = np.vstack([q_all[shift:], np.repeat(q_all[-1:], shift, axis=0)])
    w2 = np.ones(WINDOW + 1)
    w2[WINDOW - shift + 1:] = 0.0
    cold = mhe.estimate(q_new, weights=w2)
    guess = mhe.shifted_guess(first, q_bad, q_new, shift)
    warm = mhe.estimate(q_new, weights=w2, guess=guess, lam_x=first.lam_x)
    assert np.linalg.norm(guess[0:3] - warm.z[0:3]) < 0.01
    assert np.linalg.norm(guess[3:6] - warm.z[3:6]) < 1e-3
    assert warm.iterations <= cold.iterations
    assert np.allclose(warm.z, cold.z, atol=1e-5)


def test_scaled_target_inertia_conserves_its_own_momentum(model: NavigationModel) -> None:
    """``step_scaled(s = 1)`` is ``step``; with ``s`` the step conserves the torque-free
    angular momentum ``|J_s Om|`` and energy ``Om^T J_s Om`` of the scaled inertia
    ``J_s = diag(s) J_0`` (and not the nominal one's), so the scale reaches the target's
    Euler equations (thesis eq. 6)."""
    from nav_common import tumbling_state

    x = tumbling_state()
    u = np.zeros(9)
    a, b = model.step(x, u, 1.0), model.step_scaled(x, u, 1.0, np.ones(3))
    assert np.allclose(np.asarray(a[0]), np.asarray(b[0]), atol=1e-14)
    assert np.allclose(np.asarray(a[1]), np.asarray(b[1]), atol=1e-12)
    s = np.array([0.8, 1.3, 1.0])
    J0 = np.diag(np.asarray(model.target.inertia_kgm2))
    xs, drift = x.copy(), []
    for _ in range(60):
        xs = np.asarray(model.step_scaled(xs, u, 1.0, s)[0]).ravel()
    for J in (s * J0, J0):
        om0, om1 = x[X["Om_t"]], xs[X["Om_t"]]
        drift.append((abs(np.linalg.norm(J * om1) / np.linalg.norm(J * om0) - 1.0),
                      abs(om1 @ (J * om1) / (om0 @ (J * om0)) - 1.0)))
    assert max(drift[0]) < 1e-6
    assert max(drift[1]) > 1e-3


def _fly(raw: dict, steps: int = STEPS) -> NavigationEstimator:
    """The estimator in ``mhe`` mode on the truth of the scenario ``raw``'s plant drifting
    (zero command), as the loop calls it."""
    raw = copy.deepcopy(raw)
    raw["navigation"]["mode"] = "mhe"
    sc = scenario_from_dict(raw, "mhe.toml")
    config = closed_loop_config(sc)
    nav_cfg = dataclasses.replace(config.navigation, mhe=SETTINGS)
    plant = build_plant(config, sc)
    est = NavigationEstimator.for_plant(nav_cfg, plant, 1.0, 5)
    for k in range(steps):
        truth = plant.relative_state()
        est.estimate(k, est.measure(k, truth), truth)
        est.record_command(np.zeros(6))
        plant.step(np.zeros(6), 1.0)
    return est


@pytest.fixture(scope="module")
def raw() -> dict:
    return load_scenario(SCENARIO).raw


def test_tracker_estimates_the_shipped_targets_ratios_and_the_ekf_uses_them(
        raw: dict) -> None:
    """The shipped tumble (2.3 deg/s off the principal axes): 75 s of 1 Hz pose samples,
    the nominal (controller) inertia 7 %, -5 %, 4 % off the truth. The windows' ratios
    J1/J3 = 1.2, J2/J3 = 1.6 come within 5 % of the TRUE ones (not the nominal 1.23, 1.46),
    the EKF's target model takes them (its inertia scale), and the summary says so.
    Measured: 5 solves, 1.198 / 1.608 (errors -0.2 %, 0.5 %)."""
    est = _fly(raw)
    s = est.summary()["mhe"]
    assert s["solves"] >= 4 and s["observable"]
    assert max(abs(e) for e in s["ratio_errors_percent"]) < 5.0
    nominal = np.asarray(s["nominal_ratios"])
    assert np.max(np.abs(nominal / np.asarray(s["truth_ratios"]) - 1.0)) > 0.08
    J0 = np.diag(est.ekf.model.target.inertia_kgm2)
    J = est.ekf.target_inertia_scale * J0
    assert np.allclose(J[0:2] / J[2], s["used_ratios"], rtol=1e-12)
    assert "observable" in s["report"] and "unobservable" not in s["report"]


def test_principal_axis_spin_is_reported_unobservable_and_not_used(raw: dict) -> None:
    """The target spinning about its body z principal axis: no window has information on
    the ratios (log-ratio sigma above 10 %), the report says unobservable and the EKF
    keeps the nominal inertia (scale 1)."""
    r = copy.deepcopy(raw)
    r["target"]["tumble_axis"] = [0.0, 0.0, 1.0]
    est = _fly(r, steps=45)
    s = est.summary()["mhe"]
    assert s["solves"] >= 1 and s["observable_solves"] == 0 and not s["observable"]
    assert "unobservable" in s["report"] and "nominal inertia" in s["report"]
    assert np.all(est.ekf.target_inertia_scale == 1.0)


def test_mhe_mode_needs_a_diagonal_target_inertia() -> None:
    with pytest.raises(ModelParameterError, match="must be diagonal"):
        principal_ratios(np.array([[600.0, 5.0, 0.0], [5.0, 800.0, 0.0], [0.0, 0.0, 500.0]]))
    assert NavigationMode.parse("mhe") is NavigationMode.MHE
