"""Monte-Carlo consistency of the MEKF (Bar-Shalom, Li & Kirubarajan 2001, §5.4).

:func:`monte_carlo` flies ``runs`` independent runs of ``steps`` samples: the truth is the
filter's own nonlinear discrete model (:mod:`guidance.navigation.models`) with the
discretised process noise added on the error state (white noise on the second derivatives
of the translation and of the target's attitude, the gyro-bias random walk; the gyro's
white noise enters through the measured rate instead), thrusting and torquing; the filter
starts from a draw of its initial covariance and processes a star-tracker sample and a pose
sample every step. It returns the NEES (18 dof) and the NIS of the pose updates (6 dof)
per run and step, whose averages are tested against their chi-square regions:

* NIS: innovations of a consistent filter are white, so the ``runs * steps`` values are
  independent: the mean lies in ``chi2.ppf([0.025, 0.975], R K 6) / (R K)``;
* NEES: the estimation errors are correlated in time, so the per-step R-run mean lies in
  ``chi2.ppf([0.025, 0.975], R 18) / R`` (95 % of the steps), and so does its time mean.

``benchmarks/bench_navigation.py`` prints the figures of a long campaign; the tests
run a short one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from dynamics.batched import quat_exp, quat_mul
from dynamics.hints import Arr
from guidance.navigation.config import EstimatorSettings, GyroModel
from guidance.navigation.ekf import MultiplicativeEkf
from guidance.navigation.models import DX, ERROR_SIZE, NavigationModel, X, boxminus, boxplus

__all__ = ["ConsistencyCase", "ConsistencyResult", "monte_carlo", "nominal_state"]


@dataclass(frozen=True)
class ConsistencyCase:
    """One Monte-Carlo set-up (SI; defaults: the shipped scenario's sensors at 61 m).

    Attributes:
        x0: true initial nominal state (20).
        command: force and moment ``[phi_c (3) N, tau_c (3) N m]`` over every step.
        chaser_rate_rad_s: true chaser body rate (constant in the inputs).
        pose_sigma_m, pose_sigma_rad, star_sigma_rad: measurement noises (1 sigma).
        target_rate_sigma_rad_s: initial target-rate uncertainty (the settings' other
            initial sigmas apply; position and attitudes start at twice the sensors').
        dt: sample time [s].
    """

    x0: Arr
    command: Arr
    chaser_rate_rad_s: Arr
    pose_sigma_m: float = 0.01
    pose_sigma_rad: float = 0.005
    star_sigma_rad: float = 1e-4
    target_rate_sigma_rad_s: float = math.radians(1.0)
    dt: float = 1.0


def nominal_state() -> Arr:
    """The shipped docking scenario's start as a navigation state (:data:`~guidance.
    navigation.models.X` layout): chaser 61 m out, target tumbling at 2.3 deg/s off its
    principal axes, chaser slightly rotated, a gyro bias of 1e-4 rad/s."""
    x = np.zeros(20)
    x[X["rho"]] = [10.0, -60.0, 5.0]
    x[X["v"]] = [0.01, 0.05, -0.002]
    q_t = np.array([0.98006658, 0.11920160, 0.0, 0.15893546])
    x[X["q_t"]] = q_t / np.linalg.norm(q_t)
    axis = np.array([0.5, 2.0, 1.0])
    x[X["Om_t"]] = np.radians(2.3) * axis / np.linalg.norm(axis)
    q_c = np.array([0.99, 0.05, -0.1, 0.02])
    x[X["q_c"]] = q_c / np.linalg.norm(q_c)
    x[X["b_g"]] = [1e-4, -1e-4, 5e-5]
    return x


@dataclass(frozen=True)
class ConsistencyResult:
    """NEES and NIS of every run and step (``(runs, steps)``) and their tests.

    Attributes:
        nees, nis: the statistics.
    """

    nees: Arr
    nis: Arr

    def nis_region(self) -> tuple[float, float]:
        """Two-sided 95 % region of the run- and time-averaged NIS (6 dof)."""
        n = self.nis.size
        lo, hi = chi2.ppf([0.025, 0.975], n * 6)
        return float(lo / n), float(hi / n)

    def nees_region(self) -> tuple[float, float]:
        """Two-sided 95 % region of the per-step run-averaged NEES (18 dof)."""
        r = self.nees.shape[0]
        lo, hi = chi2.ppf([0.025, 0.975], r * ERROR_SIZE)
        return float(lo / r), float(hi / r)

    def nees_fraction_inside(self) -> float:
        """Fraction of steps whose run-averaged NEES lies in :meth:`nees_region`."""
        lo, hi = self.nees_region()
        per_step = self.nees.mean(axis=0)
        return float(np.mean((per_step >= lo) & (per_step <= hi)))


def _initial_covariance(ekf: MultiplicativeEkf, case: ConsistencyCase) -> Arr:
    P0 = ekf.initial_covariance()
    for block, var in (("rho", (2 * case.pose_sigma_m) ** 2),
                       ("th_t", (2 * case.pose_sigma_rad) ** 2),
                       ("th_c", (2 * case.star_sigma_rad) ** 2),
                       ("Om_t", case.target_rate_sigma_rad_s**2)):  # fmt: skip
        P0[DX[block], DX[block]] = np.eye(3) * var
    return P0


def _run(model: NavigationModel, settings: EstimatorSettings, gyro: GyroModel,
         case: ConsistencyCase, seed: int, steps: int) -> tuple[Arr, Arr]:
    rng = np.random.default_rng(seed)
    truth_q = MultiplicativeEkf(model, settings, GyroModel(0.0, gyro.bias_rw_rad_s2_sqrt_hz))
    Lq = np.linalg.cholesky(truth_q.process_noise(case.dt) + 1e-30 * np.eye(ERROR_SIZE))
    ekf = MultiplicativeEkf(model, settings, gyro)
    x_true = np.array(case.x0, dtype=float)
    P0 = _initial_covariance(ekf, case)
    ekf.initialize(boxplus(x_true, np.linalg.cholesky(P0) @ rng.standard_normal(ERROR_SIZE)), P0)
    cmd = np.asarray(case.command, dtype=float)
    nees, nis = np.empty(steps), np.empty(steps)
    for k in range(steps):
        g_true = np.asarray(case.chaser_rate_rad_s) + x_true[X["b_g"]]
        g_meas = g_true + gyro.arw_rad_s_sqrt_hz / math.sqrt(case.dt) * rng.standard_normal(3)
        ekf.predict(np.concatenate([g_meas, cmd]), case.dt)
        x_true = np.asarray(model.step(x_true, np.concatenate([g_true, cmd]), case.dt)[0])
        x_true = boxplus(x_true.reshape(-1), Lq @ rng.standard_normal(ERROR_SIZE))
        q_st = quat_mul(x_true[X["q_c"]], quat_exp(case.star_sigma_rad * rng.standard_normal(3)))
        ekf.update_star(q_st, case.star_sigma_rad)
        r, q, _ = model.pose(x_true)
        r_m = np.asarray(r).reshape(-1) + case.pose_sigma_m * rng.standard_normal(3)
        q_m = quat_mul(np.asarray(q).reshape(-1),
                       quat_exp(case.pose_sigma_rad * rng.standard_normal(3)))
        nis[k] = ekf.update_pose(r_m, q_m, case.pose_sigma_m, case.pose_sigma_rad).nis
        e = boxminus(x_true, ekf.x)
        nees[k] = float(e @ np.linalg.solve(ekf.P, e))
    return nees, nis


def monte_carlo(model: NavigationModel, settings: EstimatorSettings, gyro: GyroModel,
                case: ConsistencyCase, runs: int, steps: int,
                seed: int = 1000) -> ConsistencyResult:
    """``runs`` runs of ``steps`` samples (module docstring); run ``r`` is seeded
    ``seed + r``."""
    nees = np.empty((runs, steps))
    nis = np.empty((runs, steps))
    for r in range(runs):
        nees[r], nis[r] = _run(model, settings, gyro, case, seed + r, steps)
    return ConsistencyResult(nees, nis)
