"""Moving-horizon estimation of a tumbling target's attitude, rate and inertia ratios.

Over a window of ``K + 1`` attitude samples ``R_m,k`` (target body -> inertial, e.g. the
pose sensor's attitude composed with the chaser's) taken every ``dt``, the torque-free
Euler equations (thesis eq. 6 with no moment)

    J Om' = (J Om) x Om,     R' = R Om^

depend on the inertia only through its ratios, so ``J = diag(p_1, p_2, 1)`` (principal
axes, ``J_3`` as the unit). The estimator is one CasADi NLP (built once, IPOPT) in the
window's initial state and the log ratios,

    z = [dth_0 (3), Om_0 (3), eta (2)],   R_0 = R_m,0 exp(dth_0^),   p = exp(eta),

    min_z  sum_k w_k |r_k(z)|^2 / sigma^2 + (z - z_a)^T W_a (z - z_a),
    r_k = vee(R_m,k^T R_k - R_k^T R_m,k) / 2       (~ the rotation-vector error),

``w_k`` 1 for a sample, 0 for a missing one (a dropout or a gated-out outlier: its column
of ``R_m`` only fills the slot, ``R_m,0`` then still anchors ``dth_0``),

single shooting with RK4 substeps; the second term is the arrival cost (the prior of the
window: the previous window's estimate and its information). The window's Gauss-Newton
information on ``eta`` after eliminating the state (Schur complement of ``J_r^T J_r /
sigma^2``) gives the ratios' 1-sigma: under a spin about a principal axis the Euler
term vanishes for every ``J`` and the information on the ratios is zero, so the ratios are
reported unobservable (:attr:`InertiaEstimate.observable`) rather than estimated.

In the loop (:mod:`guidance.navigation.mhe_loop`) the NLP is solved every few samples,
warm-started from the previous window's solution shifted to the new window's start
(:meth:`InertiaMhe.shifted_guess`) and its bound multipliers.
"""

from __future__ import annotations

import math
import time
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
        z: the solution ``[dth_0, Om_0, eta]`` (the next window's warm start).
        lam_x: its bound multipliers.
        iterations: IPOPT iterations.
        solve_time_s: wall time of the solve [s].
        sigma_log_total: 1-sigma of the log ratios with the arrival cost's information
            added (the next window's prior).
    """

    ratios: tuple[float, float]
    sigma_log_ratios: tuple[float, float]
    observable: bool
    rate_rad_s: Arr
    R_end: Arr
    cost: float
    z: Arr = field(default_factory=lambda: np.zeros(8))
    lam_x: Arr = field(default_factory=lambda: np.zeros(8))
    iterations: int = 0
    solve_time_s: float = 0.0
    sigma_log_total: tuple[float, float] = (math.inf, math.inf)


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
    _traj: ca.Function = field(init=False, repr=False)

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
        wk = ca.MX.sym("w", self.window + 1)
        res, R_end, Om_end, Rs, Oms = self._residuals(z, Rm)
        w_rows = ca.vec(ca.repmat(wk.T, 3, 1))  # [w_0, w_0, w_0, w_1, ...]
        s2 = self.sigma_rad**2
        cost = ca.dot(w_rows, res**2) / s2 + ca.mtimes([(z - za).T, Wa, z - za])
        P = ca.vertcat(ca.vec(Rm), za, ca.vec(Wa), wk)
        nlp: dict[str, Any] = {"x": z, "p": P, "f": cost}
        # Gauss-Newton Hessian of the least squares: 2 J^T W J / sigma^2 + 2 W_a (the
        # exact one's second derivatives of the shooting cost most of the solve time)
        Jr = ca.jacobian(res, z)
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", 0)
        H = lam_f * (2.0 * ca.mtimes([Jr.T, ca.diag(w_rows), Jr]) / s2 + 2.0 * Wa)
        opts: dict[str, Any] = {
            "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.max_iter": 200, "ipopt.tol": 1e-8, "ipopt.mu_strategy": "adaptive",
            "expand": True,
            "hess_lag": ca.Function("mhe_hess_lag", [z, P, lam_f, lam_g], [ca.triu(H)],
                                    ["x", "p", "lam_f", "lam_g"],
                                    ["triu_hess_gamma_x_x"]).expand(),
        }
        object.__setattr__(self, "_solver", ca.nlpsol("inertia_mhe", "ipopt", nlp, opts))
        object.__setattr__(self, "_resid", ca.Function(
            "mhe_residuals", [z, Rm], [res, ca.jacobian(res, z), R_end, Om_end],
            ["z", "Rm"], ["r", "J", "R_end", "Om_end"]))
        object.__setattr__(self, "_traj", ca.Function(
            "mhe_trajectory", [z, Rm], [Rs, Oms], ["z", "Rm"], ["R", "Om"]))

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

    def _residuals(self, z: ca.MX, Rm: ca.MX) -> tuple[ca.MX, ca.MX, ca.MX, ca.MX, ca.MX]:
        """The stacked residuals, the window's last attitude and rate, and every sample's
        (``(9, K + 1)`` column-major attitudes, ``(3, K + 1)`` rates): single shooting
        through one interval Function."""
        step = self._interval()
        w = ca.SX.sym("w", 3)
        expf = ca.Function("exp_so3", [w], [ca.vec(sx_exp_so3(w))])
        R = ca.mtimes(ca.reshape(Rm[:, 0], 3, 3), ca.reshape(expf(z[0:3]), 3, 3))
        Om, eta = z[3:6], z[6:8]
        out, Rs, Oms = [], [], []
        for k in range(self.window + 1):
            Rk = ca.reshape(Rm[:, k], 3, 3)
            out.append(_vee_skew(ca.mtimes(Rk.T, R) - ca.mtimes(R.T, Rk)))
            Rs.append(ca.vec(R))
            Oms.append(Om)
            if k < self.window:
                R9, Om = step(ca.vec(R), Om, eta)
                R = ca.reshape(R9, 3, 3)
        return ca.vertcat(*out), R, Om, ca.horzcat(*Rs), ca.horzcat(*Oms)

    @staticmethod
    def _rotations(q_samples: Arr) -> list[Arr]:
        return [quat_to_rot(qk / np.linalg.norm(qk)) for qk in np.asarray(q_samples, float)]

    def shifted_guess(self, previous: InertiaEstimate, q_previous: Arr, q_new: Arr,
                      shift: int) -> Arr:
        """The warm start of a window that starts ``shift`` samples after the window
        ``q_previous`` solved as ``previous``: its trajectory at that sample, re-expressed
        about the new window's first sample (``dth_0 = log(R_m,0^T R)``), and the same log
        ratios. A shift beyond the old window propagates its last state."""
        Rm_old = np.column_stack([R.reshape(-1, order="F") for R in self._rotations(q_previous)])
        Rs, Oms = (np.asarray(a) for a in self._traj(previous.z, Rm_old))
        j = min(int(shift), self.window)
        R, om = Rs[:, j].reshape(3, 3, order="F"), Oms[:, j]
        R0 = self._rotations(np.asarray(q_new)[0:1])[0]
        return np.concatenate([log_so3(R0.T @ R), om, previous.z[6:8]])

    def estimate(self, q_samples: Arr, prior_ratios: tuple[float, float] = (1.0, 1.0),
                 prior_sigma_log: float | tuple[float, float] = 1.0,
                 rate_guess: Arr | None = None, weights: Arr | None = None,
                 guess: Arr | None = None, lam_x: Arr | None = None) -> InertiaEstimate:
        """Solve one window.

        Args:
            q_samples: ``(K + 1, 4)`` unit quaternions body -> frame (scalar first).
            prior_ratios, prior_sigma_log: arrival cost on the log ratios (one sigma for
                both, or one each; ``inf``: no prior on that ratio).
            rate_guess: initial guess of the body rate at the window's start [rad/s]
                (default: from the first two samples, ``log(R_0^T R_1) / dt``); its
                arrival weight is nil.
            weights: ``(K + 1,)`` 1 for a sample, 0 for a missing one (default: all 1).
            guess, lam_x: warm start: the initial ``z`` (8; e.g.
                :meth:`shifted_guess`) and bound multipliers (default: the arrival
                values, zero multipliers).

        Raises:
            DimensionError: not ``window + 1`` quaternions or weights.
            ModelParameterError: the first sample's weight is 0, or fewer than three
                weighted samples.
            SolverError: IPOPT did not converge.
        """
        q = np.asarray(q_samples, dtype=float)
        if q.shape != (self.window + 1, 4):
            raise DimensionError(f"q_samples must be ({self.window + 1}, 4), got {q.shape}")
        w = np.ones(self.window + 1) if weights is None else np.asarray(weights, dtype=float)
        if w.shape != (self.window + 1,):
            raise DimensionError(f"weights must be ({self.window + 1},), got {w.shape}")
        if np.count_nonzero(w) < 3:
            raise ModelParameterError(
                f"inertia MHE: {np.count_nonzero(w)} weighted samples in the window; at "
                "least 3 are needed (a window of mostly dropouts: wait for samples)")
        Rs = self._rotations(q)
        Rm = np.column_stack([R.reshape(-1, order="F") for R in Rs])
        om = (np.asarray(rate_guess, dtype=float) if rate_guess is not None
              else log_so3(Rs[0].T @ Rs[1]) / self.dt)
        eta_a = np.log(np.asarray(prior_ratios, dtype=float))
        sig_a = np.broadcast_to(np.asarray(prior_sigma_log, dtype=float), (2,))
        za = np.concatenate([np.zeros(3), om, eta_a])
        Wa = np.diag(np.concatenate([np.zeros(6), 1.0 / sig_a**2]))
        p = np.concatenate([Rm.reshape(-1, order="F"), za, Wa.reshape(-1, order="F"), w])
        lb = np.concatenate([np.full(6, -np.inf), np.full(2, -LOG_RATIO_BOUND)])
        x0 = za if guess is None else np.asarray(guess, dtype=float)
        x0 = np.clip(x0, lb + 1e-9 * (lb > -np.inf), -lb - 1e-9 * (lb > -np.inf))
        lam0 = np.zeros(8) if lam_x is None else np.asarray(lam_x, dtype=float)
        t0 = time.perf_counter()
        sol = self._solver(x0=x0, p=p, lbx=lb, ubx=-lb, lam_x0=lam0)
        wall = time.perf_counter() - t0
        stats = self._solver.stats()
        if not stats["success"]:
            raise SolverError(f"inertia MHE: IPOPT did not converge "
                              f"({stats['return_status']})")
        z = np.asarray(sol["x"]).reshape(-1)
        _, Jr, R_end, Om_end = self._resid(z, Rm)
        Jw = np.repeat(np.sqrt(w), 3)[:, None] * np.asarray(Jr)
        F = Jw.T @ Jw / self.sigma_rad**2
        Fxx, Fxe, Fee = F[0:6, 0:6], F[0:6, 6:8], F[6:8, 6:8]
        info = Fee - Fxe.T @ np.linalg.solve(Fxx, Fxe)
        info = 0.5 * (info + info.T)
        sig = _sigmas(info)
        ratios = (float(math.exp(z[6])), float(math.exp(z[7])))
        return InertiaEstimate(ratios, sig, max(sig) < self.observable_sigma,
                               np.asarray(Om_end).reshape(-1), np.asarray(R_end),
                               float(sol["f"]), z, np.asarray(sol["lam_x"]).reshape(-1),
                               int(stats.get("iter_count", 0)), wall,
                               _sigmas(info + np.diag(1.0 / sig_a**2)))


def _sigmas(info: Arr) -> tuple[float, float]:
    """1-sigmas of the 2x2 information ``info`` (``inf`` when it is singular)."""
    w = np.linalg.eigvalsh(info)
    if w[0] <= 1e-12 * max(w[-1], 1e-300):
        return (math.inf, math.inf)
    cov = np.linalg.inv(info)
    return (float(math.sqrt(cov[0, 0])), float(math.sqrt(cov[1, 1])))
