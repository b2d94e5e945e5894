"""do-mpc's EKF and MHE on the navigation models of the toolkit, for
``benchmarks/bench_navigation.py``.

How they are made comparable:

* **EKF**: a ``discrete`` do-mpc model whose state is the toolkit's nominal navigation
  state (20: the quaternions as plain 4-vectors, do-mpc's EKF is additive) and whose
  ``x+`` is the toolkit's own discrete step (``NavigationModel.step``: CW translation,
  the torque-free target, the gyro-driven chaser, RK4), its measurement the same pose
  (``r_c``, ``q_tc``: 7 outputs), in one ``make_step`` per sample (the toolkit: predict and
  pose update with the multiplicative error state). The star tracker is left out of both:
  do-mpc's EKF inverts the innovation covariance with ``casadi.inv_minor`` (cofactor
  expansion, factorial in the outputs), and with its 3 more outputs (11) one
  ``make_step`` did not finish in 190 s. Its Q and R carry the same variances per block
  (a quaternion component's ``sigma / 2``).
* **MHE**: a ``discrete`` do-mpc model of the torque-free target, ``x = [q (4), Om (3)]``,
  the estimated parameters ``eta`` (2, log inertia ratios), ``x+`` RK4 with the same
  substeps and sample time, the measured quaternion with weight ``(2 / sigma)^2``, arrival
  weights like the toolkit's (none on the state, ``1 / prior_sigma_log^2`` on ``eta``), no
  process noise (the toolkit's window is single shooting on the exact dynamics; do-mpc
  multiple-shoots it), ``n_horizon`` the toolkit's window. Both solve one window per
  sample warm-started from the previous one (do-mpc's own ``make_step``), both from the
  first full window on: do-mpc is handed the window's measurements (``set_y_fun``), not
  its default history padded with the first sample, which drove ``eta`` to its bounds
  before the window was full.
"""

from __future__ import annotations

import io
import math
import warnings
from contextlib import redirect_stdout
from typing import Any

import casadi as ca
import numpy as np

from dynamics.quaternion import quat_mul
from guidance.navigation.models import STATE_SIZE, NavigationModel


def _import() -> Any:
    with warnings.catch_warnings(), redirect_stdout(io.StringIO()):
        warnings.simplefilter("ignore")
        import do_mpc
    return do_mpc


def available() -> str | None:
    """``None`` if do-mpc imports, else why not."""
    try:
        _import()
    except ImportError as exc:
        return f"do-mpc is not installed ({exc}); pip install 'do-mpc==5.1.2'"
    return None


def dompc_ekf(model: NavigationModel, x0: np.ndarray, P0_diag: np.ndarray) -> Any:
    """A do-mpc EKF on ``model``'s discrete step (module docstring), started at ``x0``
    with the diagonal covariance ``P0_diag`` (20)."""
    do_mpc = _import()
    m = do_mpc.model.Model("discrete", "SX")
    x = m.set_variable("_x", "x", (STATE_SIZE, 1))
    u = m.set_variable("_u", "u", (9, 1))
    x_next, _ = model.step(x, u, 1.0)
    m.set_rhs("x", x_next)
    r_c, q_tc, _ = model.pose(x)
    m.set_meas("y", ca.vertcat(r_c, q_tc), meas_noise=True)
    m.setup()
    ekf = do_mpc.estimator.EKF(m)
    ekf.settings.t_step = 1.0
    ekf.x0 = np.asarray(x0, dtype=float)
    ekf.P0 = np.diag(P0_diag)
    with redirect_stdout(io.StringIO()):
        ekf.setup()
        ekf.set_initial_guess()
    return ekf


def _torque_free_rk4(q: ca.SX, om: ca.SX, eta: ca.SX, dt: float, substeps: int
                     ) -> tuple[ca.SX, ca.SX]:
    J = ca.vertcat(ca.exp(eta[0]), ca.exp(eta[1]), 1.0)

    def f(q: ca.SX, om: ca.SX) -> tuple[ca.SX, ca.SX]:
        return 0.5 * quat_mul(q, ca.vertcat(0, om)), ca.cross(J * om, om) / J  # thesis eq. 6

    h = dt / substeps
    for _ in range(substeps):
        k1 = f(q, om)
        k2 = f(q + 0.5 * h * k1[0], om + 0.5 * h * k1[1])
        k3 = f(q + 0.5 * h * k2[0], om + 0.5 * h * k2[1])
        k4 = f(q + h * k3[0], om + h * k3[1])
        q = q + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        om = om + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return q / ca.norm_2(q), om


def dompc_mhe(window: int, dt: float, sigma_rad: float, substeps: int,
              prior_ratios: tuple[float, float], prior_sigma_log: float,
              x0: np.ndarray) -> Any:
    """A do-mpc MHE of the torque-free target's attitude, rate and log inertia ratios
    (module docstring), started at ``x0 = [q (4), Om (3)]``."""
    do_mpc = _import()
    m = do_mpc.model.Model("discrete", "SX")
    q = m.set_variable("_x", "q", (4, 1))
    om = m.set_variable("_x", "om", (3, 1))
    eta = m.set_variable("_p", "eta", (2, 1))
    q1, om1 = _torque_free_rk4(q, om, eta, dt, substeps)
    m.set_rhs("q", q1)
    m.set_rhs("om", om1)
    m.set_meas("q_meas", q, meas_noise=True)
    m.setup()
    mhe = do_mpc.estimator.MHE(m, p_est_list=["eta"])
    mhe.settings.n_horizon = window
    mhe.settings.t_step = dt
    mhe.settings.meas_from_data = True
    mhe.settings.nlpsol_opts = {"ipopt.print_level": 0, "ipopt.sb": "yes",
                                "print_time": False, "ipopt.tol": 1e-8,
                                "ipopt.mu_strategy": "adaptive"}
    mhe.set_default_objective(P_x=np.diag([1e-6] * 7),
                              P_v=np.eye(4) * (2.0 / sigma_rad) ** 2,
                              P_p=np.eye(2) / prior_sigma_log**2)
    mhe.bounds["lower", "_p_est", "eta"] = -3.0
    mhe.bounds["upper", "_p_est", "eta"] = 3.0
    y_template = mhe.get_y_template()
    mhe.window_samples = np.zeros((window, 4))  # set by the caller before each make_step

    def y_fun(t_now: float) -> Any:
        for k in range(window):
            y_template["y_meas", k] = mhe.window_samples[k]
        return y_template

    mhe.set_y_fun(y_fun)
    with redirect_stdout(io.StringIO()):
        mhe.setup()
    mhe.x0 = np.asarray(x0, dtype=float)
    mhe.p_est0 = np.log(np.asarray(prior_ratios, dtype=float))
    mhe.set_initial_guess()
    return mhe


def mhe_ratios(mhe: Any) -> tuple[float, float]:
    """do-mpc's current inertia-ratio estimate."""
    eta = np.asarray(mhe._p_est0.master).reshape(-1)
    return float(math.exp(eta[0])), float(math.exp(eta[1]))
