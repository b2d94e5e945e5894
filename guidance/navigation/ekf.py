"""Multiplicative (error-state) EKF of the relative navigation, with chi-square gating.

The variant: an error-state EKF with multiplicative quaternion errors (the "MEKF" of
Lefferts, Markley & Shuster 1982; Markley 2003, "Attitude error representations for Kalman
filtering"), for the target's attitude and the chaser's, over the nominal state and error
state of :mod:`guidance.navigation.models`. It is chosen because the quaternions keep
their unit norm exactly (the estimate is a rotation, the covariance a 3x3 block per
attitude of full rank), where an additive EKF on the four quaternion components has a
singular covariance and needs ad-hoc renormalisation. After each update the error
estimate is moved into the nominal state (``x <- x ⊞ dx``) and reset to zero; the
reset's covariance Jacobian differs from the identity by ``O(|dth|)`` and is taken as the
identity (Markley 2003, §IV).

Predict: ``x <- F(x, u)``, ``P <- Phi P Phi^T + Q_d`` with ``Phi`` by automatic
differentiation of the discrete step and ``Q_d`` the exact discretisation of white noise
on the second derivatives (continuous white-noise acceleration, Bar-Shalom, Li &
Kirubarajan 2001, eq. 6.2.2-12, per axis ``q [[dt^3/3, dt^2/2], [dt^2/2, dt]]``) for the
translation and the target's attitude, and Farrenkopf's gyro model for the chaser's
attitude and gyro bias (Markley & Crassidis 2014, eq. 6.93).

Update: residual ``nu`` (rotation vectors for attitudes), ``S = H P H^T + R``,
``NIS = nu^T S^-1 nu``; a gated measurement whose NIS exceeds the chi-square quantile
of :attr:`EstimatorSettings.gate_probability` with ``dim(nu)`` degrees of freedom is
rejected (Bar-Shalom et al. 2001, §5.4 and §7.4); otherwise the Joseph-form update.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from dynamics.batched import quat_conj, quat_log, quat_mul
from dynamics.errors import DimensionError, ModelParameterError, StateError
from dynamics.hints import Arr
from guidance.navigation.config import EstimatorSettings, GyroModel
from guidance.navigation.models import (
    DX,
    ERROR_SIZE,
    STATE_SIZE,
    NavigationModel,
    X,
    boxplus,
)

__all__ = ["MultiplicativeEkf", "UpdateOutcome", "chi2_gate"]


def chi2_gate(probability: float, dof: int) -> float:
    """The ``probability`` quantile of the chi-square law with ``dof`` degrees of freedom."""
    return float(chi2.ppf(probability, dof))


@dataclass(frozen=True)
class UpdateOutcome:
    """One measurement update.

    Attributes:
        nis: normalised innovation squared ``nu^T S^-1 nu``.
        dof: its degrees of freedom (``dim nu``).
        accepted: False when the gate rejected it (the state is then unchanged).
        gate: the threshold it was compared with (``inf``: not gated).
    """

    nis: float
    dof: int
    accepted: bool
    gate: float


def _rotvec(q_from: Arr, q_to: Arr) -> Arr:
    return quat_log(quat_mul(quat_conj(q_from), q_to))


class MultiplicativeEkf:
    """The relative-navigation MEKF (module docstring).

    Args:
        model: the process and measurement models (SX Functions).
        settings: process noise, gate, initial uncertainty.
        gyro: the gyro noise model the filter assumes (Farrenkopf).
    """

    def __init__(self, model: NavigationModel, settings: EstimatorSettings,
                 gyro: GyroModel) -> None:
        self.model = model
        self.settings = settings
        self.gyro = gyro
        self.x = np.zeros(STATE_SIZE)
        self.x[X["q_t"]] = self.x[X["q_c"]] = [1.0, 0.0, 0.0, 0.0]
        self.P = np.eye(ERROR_SIZE)
        self._gates: dict[int, float] = {}
        self.target_inertia_scale = np.ones(3)

    def set_target_inertia_scale(self, scale: Arr) -> None:
        """Predict the target's tumble with the principal moments of the nominal inertia
        scaled by ``scale`` (3, > 0; :meth:`NavigationModel.step_scaled`), e.g. by an
        estimate of its ratios. Only ratios matter: the motion is torque-free."""
        s = np.asarray(scale, dtype=float).reshape(-1)
        if s.size != 3 or not np.all(np.isfinite(s)) or np.any(s <= 0.0):
            raise ModelParameterError(
                f"target inertia scale = {s.tolist()} must be 3 finite numbers > 0")
        self.target_inertia_scale = s.copy()

    # ------------------------------------------------------------------ state
    def initialize(self, x0: Arr, P0: Arr) -> None:
        """Set the estimate ``x0`` (20) and its error covariance ``P0`` (18x18)."""
        x0 = np.asarray(x0, dtype=float).reshape(-1)
        P0 = np.asarray(P0, dtype=float)
        if x0.size != STATE_SIZE or P0.shape != (ERROR_SIZE, ERROR_SIZE):
            raise DimensionError(f"initialize: x0 must have {STATE_SIZE} entries and P0 be "
                                 f"{ERROR_SIZE}x{ERROR_SIZE}, got {x0.size} and {P0.shape}")
        if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(P0))):
            raise StateError("initialize: x0 and P0 must be finite")
        self.x = x0.copy()
        for sl in (X["q_t"], X["q_c"]):
            self.x[sl] = self.x[sl] / np.linalg.norm(self.x[sl])
        self.P = 0.5 * (P0 + P0.T)

    def initial_covariance(self) -> Arr:
        """``P0`` from the settings' initial sigmas (diagonal; the chaser attitude's from
        the star tracker is the caller's)."""
        s = self.settings
        sig = np.empty(ERROR_SIZE)
        sig[DX["rho"]] = s.initial_position_sigma_m
        sig[DX["v"]] = s.initial_velocity_sigma_m_s
        sig[DX["th_t"]] = s.initial_attitude_sigma_rad
        sig[DX["Om_t"]] = s.initial_rate_sigma_rad_s
        sig[DX["th_c"]] = s.initial_attitude_sigma_rad
        sig[DX["b_g"]] = s.initial_bias_sigma_rad_s
        return np.diag(sig**2)

    @property
    def sigma(self) -> Arr:
        """1-sigma of each error-state component (18)."""
        return np.sqrt(np.maximum(np.diag(self.P), 0.0))

    # ------------------------------------------------------------------ predict
    def process_noise(self, dt: float) -> Arr:
        """Discrete process noise ``Q_d`` (18x18) over ``dt`` [s] (module docstring)."""
        s, g = self.settings, self.gyro
        Q = np.zeros((ERROR_SIZE, ERROR_SIZE))
        eye = np.eye(3)

        def pair(a: slice, b: slice, q11: float, q12: float, q22: float) -> None:
            Q[a, a] += q11 * eye
            Q[a, b] += q12 * eye
            Q[b, a] += q12 * eye
            Q[b, b] += q22 * eye

        for (a, b), q in (((DX["rho"], DX["v"]), s.accel_psd_m2_s3),
                          ((DX["th_t"], DX["Om_t"]), s.target_alpha_psd_rad2_s3)):
            pair(a, b, q * dt**3 / 3.0, q * dt**2 / 2.0, q * dt)
        sv2, su2 = g.arw_rad_s_sqrt_hz**2, g.bias_rw_rad_s2_sqrt_hz**2
        pair(DX["th_c"], DX["b_g"],
             sv2 * dt + su2 * dt**3 / 3.0 + s.chaser_alpha_psd_rad2_s3 * dt**3 / 3.0,
             -su2 * dt**2 / 2.0, su2 * dt)
        return Q

    def predict(self, u: Arr, dt: float) -> None:
        """Propagate over ``dt`` [s] with the input ``u`` = ``[gyro (3) rad/s, phi_c (3) N,
        tau_c (3) N m]`` (chaser axes) held over the step."""
        x_next, Phi = self.model.step_scaled(self.x, np.asarray(u, dtype=float), float(dt),
                                             self.target_inertia_scale)
        Phi = np.asarray(Phi)
        self.x = np.asarray(x_next).reshape(-1)
        self.P = Phi @ self.P @ Phi.T + self.process_noise(float(dt))
        self.P = 0.5 * (self.P + self.P.T)

    # ------------------------------------------------------------------ update
    def _gate(self, dof: int) -> float:
        if dof not in self._gates:
            self._gates[dof] = chi2_gate(self.settings.gate_probability, dof)
        return self._gates[dof]

    def update(self, nu: Arr, H: Arr, R: Arr, gated: bool = True) -> UpdateOutcome:
        """Kalman update with residual ``nu``, Jacobian ``H`` (m x 18), noise ``R`` (m x m);
        rejected (state unchanged) when ``gated`` and the NIS exceeds the gate."""
        nu = np.asarray(nu, dtype=float).reshape(-1)
        H = np.asarray(H, dtype=float)
        S = H @ self.P @ H.T + R
        S = 0.5 * (S + S.T)
        Sinv_nu = np.linalg.solve(S, nu)
        nis = float(nu @ Sinv_nu)
        gate = self._gate(nu.size) if gated else math.inf
        if not math.isfinite(nis) or nis > gate:
            return UpdateOutcome(nis, nu.size, False, gate)
        K = np.linalg.solve(S, H @ self.P).T
        dx = K @ nu
        IKH = np.eye(ERROR_SIZE) - K @ H
        self.P = IKH @ self.P @ IKH.T + K @ R @ K.T
        self.P = 0.5 * (self.P + self.P.T)
        self.x = boxplus(self.x, dx)
        return UpdateOutcome(nis, nu.size, True, gate)

    def update_pose(self, r_c: Arr, q_tc: Arr, sigma_pos_m: float,
                    sigma_att_rad: float) -> UpdateOutcome:
        """Pose update: the target's position ``r_c`` [m] and attitude ``q_tc`` (target ->
        chaser) in chaser axes, with their 1-sigma noises."""
        r_hat, q_hat, H = self.model.pose(self.x)
        nu = np.concatenate([np.asarray(r_c) - np.asarray(r_hat).reshape(-1),
                             _rotvec(np.asarray(q_hat).reshape(-1), np.asarray(q_tc))])
        R = np.diag([sigma_pos_m**2] * 3 + [sigma_att_rad**2] * 3)
        return self.update(nu, np.asarray(H), R)

    def update_range_bearing(self, z: Arr, sigma_range_m: float,
                             sigma_bearing_rad: float) -> UpdateOutcome:
        """Range [m], azimuth and elevation [rad] of the target in chaser axes."""
        z_hat, H = self.model.range_bearing(self.x)
        nu = np.asarray(z, dtype=float) - np.asarray(z_hat).reshape(-1)
        nu[1] = (nu[1] + math.pi) % (2.0 * math.pi) - math.pi
        R = np.diag([sigma_range_m**2, sigma_bearing_rad**2, sigma_bearing_rad**2])
        return self.update(nu, np.asarray(H), R)

    def update_star(self, q_st: Arr, sigma_rad: float) -> UpdateOutcome:
        """Star-tracker update: chaser attitude ``q_st`` (chaser -> LVLH)."""
        H = np.asarray(self.model.star(self.x))
        nu = _rotvec(self.x[X["q_c"]], np.asarray(q_st, dtype=float))
        return self.update(nu, H, sigma_rad**2 * np.eye(3))
