"""Moving-horizon estimation of a tumbling target's attitude, rate and inertia ratios.

Over a window of ``K + 1`` attitude samples ``R_m,k`` (target body -> inertial, e.g. the
pose sensor's attitude composed with the chaser's) taken every ``dt``, the torque-free
Euler equations (thesis eq. 6 with no moment)

    J Om' = (J Om) x Om,     R' = R Om^

depend on the inertia only through its ratios, so ``J = diag(p_1, p_2, 1)`` (principal
axes, ``J_3`` as the unit). The estimator is one CasADi NLP (built once, IPOPT) in the
window's initial state and the log ratios,

    z = [dth_0 (3), Om_0 (3), eta (2)],   R_0 = R_m,0 exp(dth_0^),   p = exp(eta),

    min_z  sum_k |r_k(z)|^2 / sigma^2 + (z - z_a)^T W_a (z - z_a),
    r_k = vee(R_m,k^T R_k - R_k^T R_m,k) / 2       (~ the rotation-vector error),

single shooting with RK4 substeps; the second term is the arrival cost (the prior of the
window: the previous window's estimate and its information). The window's Gauss-Newton
information on ``eta`` after eliminating the state (Schur complement of ``J_r^T J_r /
sigma^2``) gives the ratios' 1-sigma: under a spin about a principal axis the Euler
term vanishes for every ``J`` and the information on the ratios is zero, so the ratios are
reported unobservable (:attr:`InertiaEstimate.observable`) rather than estimated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from dynamics.batched import log_so3, quat_to_rot
from dynamics.errors import DimensionError, ModelParameterError, SolverError
from dynamics.hints import Arr
from dynamics.so3 import exp_so3 as sx_exp_so3

__all__ = ["LOG_RATIO_BOUND", "InertiaEstimate", "InertiaMhe"]

#: Bound on ``|log(J_i / J_3)|`` in the NLP (ratios within ``e^-3 .. e^3``, 0.05 .. 20).
LOG_RATIO_BOUND = 3.0


def _vee_skew(A: ca.MX) -> ca.MX:
    return ca.vertcat(A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1]) / 2


@dataclass(frozen=True)
class InertiaEstimate:
    """What one window gives.

    Attributes:
        ratios: ``(J_1 / J_3, J_2 / J_3)`` estimated.
        sigma_log_ratios: 1-sigma of ``log`` of each ratio from the window's measurements
            alone (``inf``: no information).
        observable: both sigmas below :attr:`InertiaMhe.observable_sigma`.
        rate_rad_s: body rate at the window's end [rad/s].
        R_end: attitude at the window's end (body -> frame of the samples).
        cost: the NLP's optimal cost.
    """

    ratios: tuple[float, float]
    sigma_log_ratios: tuple[float, float]
    observable: bool
    rate_rad_s: Arr
    R_end: Arr
    cost: float


@dataclass(frozen=True, eq=False)
class InertiaMhe:
    """The MHE NLP (module docstring), built on construction.

    Attributes:
        window: number of intervals ``K`` of the window.
        dt: sample time [s].
        sigma_rad: attitude noise of a sample (1 sigma, rotation vector) [rad].
        n_substeps: RK4 steps per interval.
        observable_sigma: a log-ratio 1-sigma above this is "unobservable" (0.1: 10 %).
    """

    window: int = 30
    dt: float = 1.0
    sigma_rad: float = 0.005
    n_substeps: int = 2
    observable_sigma: float = 0.1
    _solver: ca.Function = field(init=False, repr=False)
    _resid: ca.Function = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if isinstance(self.window, bool) or not isinstance(self.window, int) or not (
                2 <= self.window <= 1000):
            raise ModelParameterError(f"window = {self.window!r} must be an integer in [2, 1000]")
        for name in ("dt", "sigma_rad", "observable_sigma"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ModelParameterError(f"{name} = {v!r} must be a finite number > 0")
        z = ca.MX.sym("z", 8)
        Rm = ca.MX.sym("Rm", 9, self.window + 1)  # column-major R of each sample
        za = ca.MX.sym("za", 8)
        Wa = ca.MX.sym("Wa", 8, 8)
        res, R_end, Om_end = self._residuals(z, Rm)
        s2 = self.sigma_rad**2
        cost = ca.sumsqr(res) / s2 + ca.mtimes([(z - za).T, Wa, z - za])
        nlp: dict[str, Any] = {"x": z, "p": ca.vertcat(ca.vec(Rm), za, ca.vec(Wa)), "f": cost}
        opts: dict[str, Any] = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.max_iter": 200, "ipopt.tol": 1e-10}
        object.__setattr__(self, "_solver", ca.nlpsol("inertia_mhe", "ipopt", nlp, opts))
        object.__setattr__(self, "_resid", ca.Function(
            "mhe_residuals", [z, Rm], [res, ca.jacobian(res, z), R_end, Om_end],
            ["z", "Rm"], ["r", "J", "R_end", "Om_end"]))

    def _interval(self) -> ca.Function:
        """One sample interval of the torque-free rigid body, ``n_substeps`` RK4 steps
        (SX): ``(R (9, column-major), Om, eta) -> (R, Om)``."""
        R9, Om0, eta = ca.SX.sym("R", 9), ca.SX.sym("Om", 3), ca.SX.sym("eta", 2)
        R, Om = ca.reshape(R9, 3, 3), Om0
        J = ca.vertcat(ca.exp(eta[0]), ca.exp(eta[1]), 1.0)
        h = self.dt / self.n_substeps

        def f(R: ca.SX, Om: ca.SX) -> tuple[ca.SX, ca.SX]:
            return ca.mtimes(R, ca.skew(Om)), ca.cross(J * Om, Om) / J  # thesis eq. 6

        for _ in range(self.n_substeps):
            k1 = f(R, Om)
            k2 = f(R + 0.5 * h * k1[0], Om + 0.5 * h * k1[1])
            k3 = f(R + 0.5 * h * k2[0], Om + 0.5 * h * k2[1])
            k4 = f(R + h * k3[0], Om + h * k3[1])
            R = R + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            Om = Om + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        return ca.Function("mhe_interval", [R9, Om0, eta], [ca.vec(R), Om])

    def _residuals(self, z: ca.MX, Rm: ca.MX) -> tuple[ca.MX, ca.MX, ca.MX]:
        """The stacked residuals and the window's last attitude and rate (single shooting
        through one interval Function)."""
        step = self._interval()
        w = ca.SX.sym("w", 3)
        expf = ca.Function("exp_so3", [w], [ca.vec(sx_exp_so3(w))])
        R = ca.mtimes(ca.reshape(Rm[:, 0], 3, 3), ca.reshape(expf(z[0:3]), 3, 3))
        Om, eta = z[3:6], z[6:8]
        out = []
        for k in range(self.window + 1):
            Rk = ca.reshape(Rm[:, k], 3, 3)
            out.append(_vee_skew(ca.mtimes(Rk.T, R) - ca.mtimes(R.T, Rk)))
            if k < self.window:
                R9, Om = step(ca.vec(R), Om, eta)
                R = ca.reshape(R9, 3, 3)
        return ca.vertcat(*out), R, Om

    def estimate(self, q_samples: Arr, prior_ratios: tuple[float, float] = (1.0, 1.0),
                 prior_sigma_log: float = 1.0, rate_guess: Arr | None = None
                 ) -> InertiaEstimate:
        """Solve one window.

        Args:
            q_samples: ``(K + 1, 4)`` unit quaternions body -> frame (scalar first).
            prior_ratios, prior_sigma_log: arrival cost on the log ratios.
            rate_guess: initial guess of the body rate at the window's start [rad/s]
                (default: from the first two samples, ``log(R_0^T R_1) / dt``); its
                arrival weight is nil.

        Raises:
            DimensionError: not ``window + 1`` quaternions.
            SolverError: IPOPT did not converge.
        """
        q = np.asarray(q_samples, dtype=float)
        if q.shape != (self.window + 1, 4):
            raise DimensionError(f"q_samples must be ({self.window + 1}, 4), got {q.shape}")
        Rs = [quat_to_rot(qk / np.linalg.norm(qk)) for qk in q]
        Rm = np.column_stack([R.reshape(-1, order="F") for R in Rs])
        om = (np.asarray(rate_guess, dtype=float) if rate_guess is not None
              else log_so3(Rs[0].T @ Rs[1]) / self.dt)
        eta_a = np.log(np.asarray(prior_ratios, dtype=float))
        za = np.concatenate([np.zeros(3), om, eta_a])
        Wa = np.diag([0.0] * 6 + [1.0 / prior_sigma_log**2] * 2)
        p = np.concatenate([Rm.reshape(-1, order="F"), za, Wa.reshape(-1, order="F")])
        lb = np.concatenate([np.full(6, -np.inf), np.full(2, -LOG_RATIO_BOUND)])
        sol = self._solver(x0=za, p=p, lbx=lb, ubx=-lb)
        if not self._solver.stats()["success"]:
            raise SolverError(f"inertia MHE: IPOPT did not converge "
                              f"({self._solver.stats()['return_status']})")
        z = np.asarray(sol["x"]).reshape(-1)
        _, Jr, R_end, Om_end = self._resid(z, Rm)
        F = np.asarray(Jr).T @ np.asarray(Jr) / self.sigma_rad**2
        Fxx, Fxe, Fee = F[0:6, 0:6], F[0:6, 6:8], F[6:8, 6:8]
        info = Fee - Fxe.T @ np.linalg.solve(Fxx, Fxe)
        info = 0.5 * (info + info.T)
        w = np.linalg.eigvalsh(info)
        if w[0] <= 1e-12 * max(w[-1], 1e-300):
            sig = (math.inf, math.inf)
        else:
            cov = np.linalg.inv(info)
            sig = (float(math.sqrt(cov[0, 0])), float(math.sqrt(cov[1, 1])))
        ratios = (float(math.exp(z[6])), float(math.exp(z[7])))
        return InertiaEstimate(ratios, sig, max(sig) < self.observable_sigma,
                               np.asarray(Om_end).reshape(-1), np.asarray(R_end),
                               float(sol["f"]))
