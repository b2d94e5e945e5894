"""The multiplicative EKF (guidance.navigation.ekf): consistency by Monte Carlo (Bar-Shalom,
Li & Kirubarajan 2001, §5.4), chi-square gating of outliers, and the covariance through a
dropout."""

from __future__ import annotations

import numpy as np
import pytest
from nav_common import tumbling_state
from scipy.stats import chi2

from dynamics.batched import quat_conj, quat_exp, quat_mul
from guidance.navigation.config import EstimatorSettings, GyroModel
from guidance.navigation.consistency import ConsistencyCase, monte_carlo
from guidance.navigation.ekf import MultiplicativeEkf
from guidance.navigation.models import DX, NavigationModel, X

DT = 1.0
SIG_P, SIG_A, SIG_ST = 0.01, 0.005, 1e-4
GYRO = GyroModel(arw_rad_s_sqrt_hz=1e-5, bias_rw_rad_s2_sqrt_hz=1e-7)
SETTINGS = EstimatorSettings(accel_psd_m2_s3=1e-6, target_alpha_psd_rad2_s3=1e-8,
                             chaser_alpha_psd_rad2_s3=1e-8, n_substeps=2)
#: Commanded force and moment (chaser axes) over every step: the filter must carry them.
CMD = np.array([0.5, 1.0, -0.3, 0.01, -0.005, 0.002])


def _pose(model: NavigationModel, x: np.ndarray, rng: np.random.Generator
          ) -> tuple[np.ndarray, np.ndarray]:
    r, q, _ = model.pose(x)
    r_m = np.asarray(r).ravel() + SIG_P * rng.standard_normal(3)
    return r_m, quat_mul(np.asarray(q).ravel(), quat_exp(SIG_A * rng.standard_normal(3)))


def test_monte_carlo_nees_and_nis_are_consistent(model: NavigationModel) -> None:
    """50 Monte-Carlo runs of 20 s (Bar-Shalom, Li & Kirubarajan 2001, §5.4.2;
    ``guidance.navigation.consistency``): the time-averaged NIS of the pose updates (6 dof;
    innovations are white, so the N K samples are independent) lies in its two-sided 95 %
    region ``chi2.ppf([0.025, 0.975], N K m) / (N K)``; the N-run average NEES (18 dof) lies
    in ``chi2.ppf([0.025, 0.975], N n) / N`` at >= 90 % of the steps (95 % expected), and so
    does its time average (the estimation errors are correlated in time, so the N-run
    region, not the N K one, bounds it). The truth is the filter's own nonlinear model
    with the discretised process noise, so the test checks the linearisation, the
    multiplicative reset and the noise discretisation on a tumbling, thrusting case; the
    target rate starts known to 1 deg/s (a 3-sigma draw of the default 3 deg/s turns the
    target by 9 deg between two samples, where one run in ~150 diverged: acquisition, not
    consistency). Measured on three batches of 150 runs: NEES 17.9-18.4, NIS 6.00-6.09
    (``benchmarks/bench_navigation.py``)."""
    case = ConsistencyCase(tumbling_state(), CMD, np.array([0.002, -0.001, 0.003]),
                           SIG_P, SIG_A, SIG_ST)
    res = monte_carlo(model, SETTINGS, GYRO, case, runs=50, steps=20, seed=1000)
    lo, hi = res.nis_region()
    assert lo <= res.nis.mean() <= hi, (res.nis.mean(), lo, hi)
    lo_k, hi_k = res.nees_region()
    assert res.nees_fraction_inside() >= 0.9, (res.nees.mean(axis=0), lo_k, hi_k)
    mean = float(res.nees.mean())
    assert lo_k <= mean <= hi_k, (mean, lo_k, hi_k)
    # the same check refutes an over-confident filter: the NEES with P halved
    assert not lo_k <= 2.0 * mean <= hi_k


def _converged(model: NavigationModel, seed: int = 7) -> tuple[MultiplicativeEkf, np.ndarray,
                                                                np.random.Generator]:
    rng = np.random.default_rng(seed)
    ekf = MultiplicativeEkf(model, SETTINGS, GYRO)
    x_true = tumbling_state()
    ekf.initialize(x_true, ekf.initial_covariance())
    for _ in range(15):
        u = np.concatenate([x_true[X["b_g"]], CMD])
        ekf.predict(u, DT)
        x_true = np.asarray(model.step(x_true, u, DT)[0]).ravel()
        ekf.update_star(x_true[X["q_c"]], SIG_ST)
        ekf.update_pose(*_pose(model, x_true, rng), SIG_P, SIG_A)
    return ekf, x_true, rng


def test_gate_rejects_injected_outliers_and_keeps_good_samples(model: NavigationModel) -> None:
    """A 0.5 m position jump (50 sigma) or a 5 deg attitude jump is beyond the 99.73 %
    chi-square gate with 6 dof (NIS > 20.06): rejected and the state left as it was; of
    200 clean samples at most a few fall beyond the gate (0.27 % expected, Bar-Shalom et
    al. 2001 §5.4)."""
    ekf, x_true, rng = _converged(model)
    gate = chi2.ppf(0.9973, 6)
    for kind in ("position", "attitude"):
        r_m, q_m = _pose(model, x_true, rng)
        if kind == "position":
            r_m = r_m + np.array([0.0, 0.5, 0.0])
        else:
            q_m = quat_mul(q_m, quat_exp(np.radians([5.0, 0.0, 0.0])))
        x_before, P_before = ekf.x.copy(), ekf.P.copy()
        out = ekf.update_pose(r_m, q_m, SIG_P, SIG_A)
        assert not out.accepted and out.nis > gate and out.gate == pytest.approx(gate)
        assert np.array_equal(ekf.x, x_before) and np.array_equal(ekf.P, P_before)
    rejected = 0
    for _ in range(200):
        ekf.predict(np.concatenate([x_true[X["b_g"]], CMD]), DT)
        x_true = np.asarray(model.step(x_true, np.concatenate([x_true[X["b_g"]], CMD]),
                                       DT)[0]).ravel()
        ekf.update_star(x_true[X["q_c"]], SIG_ST)
        rejected += int(not ekf.update_pose(*_pose(model, x_true, rng), SIG_P, SIG_A).accepted)
    assert rejected <= 4


def test_covariance_grows_through_a_dropout_and_shrinks_after(model: NavigationModel) -> None:
    """Predict only (no pose for 10 s): the position and target-attitude variances grow
    every step (process noise, and the rate uncertainty integrated into the attitude);
    the first pose after the gap brings them back below their pre-gap values' double, and
    after five samples to within 20 % of the converged value."""
    ekf, x_true, rng = _converged(model)
    ref_p = np.trace(ekf.P[DX["rho"], DX["rho"]])
    ref_a = np.trace(ekf.P[DX["th_t"], DX["th_t"]])
    prev_p, prev_a = ref_p, ref_a
    for _ in range(10):
        u = np.concatenate([x_true[X["b_g"]], CMD])
        ekf.predict(u, DT)
        x_true = np.asarray(model.step(x_true, u, DT)[0]).ravel()
        ekf.update_star(x_true[X["q_c"]], SIG_ST)
        p, a = np.trace(ekf.P[DX["rho"], DX["rho"]]), np.trace(ekf.P[DX["th_t"], DX["th_t"]])
        assert p > prev_p and a > prev_a
        prev_p, prev_a = p, a
    assert prev_p > 3.0 * ref_p and prev_a > 3.0 * ref_a
    for i in range(5):
        u = np.concatenate([x_true[X["b_g"]], CMD])
        ekf.predict(u, DT)
        x_true = np.asarray(model.step(x_true, u, DT)[0]).ravel()
        ekf.update_star(x_true[X["q_c"]], SIG_ST)
        assert ekf.update_pose(*_pose(model, x_true, rng), SIG_P, SIG_A).accepted
        if i == 0:
            assert np.trace(ekf.P[DX["rho"], DX["rho"]]) < 0.5 * prev_p
    assert np.trace(ekf.P[DX["rho"], DX["rho"]]) < 1.2 * ref_p
    assert np.trace(ekf.P[DX["th_t"], DX["th_t"]]) < 1.2 * ref_a
    q_err = quat_mul(quat_conj(ekf.x[X["q_t"]]), x_true[X["q_t"]])
    assert 2 * np.linalg.norm(q_err[1:4]) < 5 * np.sqrt(ref_a)
