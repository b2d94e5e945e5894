"""Tests of guidance.control: the geometric SE(3) tracker on the thesis-form rigid body.

Every closed-loop run integrates the plant ``RigidBody6DOF`` (thesis eqs. 1-6) with the
tracker's law substituted (continuous time, CVODES), against analytic references with
exact twists (``AnalyticReference``: closed-form pose, twists by AD, thesis eqs. 7-8).
Rates are *measured* from the runs (log-slope of the error over the tail, and the bound
``|e(t)| <= M e^{-lambda t} |e(0)|`` of lecture eq. 40 with ``M`` fitted on the first part
of the run and checked on the rest) and compared with the stated ones; the translational
error is compared with the closed-form solution of ``x'' + k_v x' + k_x x = 0`` and the
attitude error with an independent integration of ``Q' = Q omega^``, ``omega' = -k_R e_R -
k_omega omega`` (the claimed closed-loop error dynamics).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from scipy.signal import impulse

from dynamics.errors import DimensionError, ModelParameterError, StateError
from dynamics.gravity import EARTH, GravityModel
from dynamics.integrators import propagate
from dynamics.rigid_body import Attitude, RigidBody6DOF, RigidBodyParams
from dynamics.so3 import exp_so3, hat, log_so3
from guidance.control.se3_analysis import impulse_l1_norms, second_order_rate
from guidance.control.se3_tracker import (
    ActuatorLimits,
    SE3Tracker,
    SE3TrackerGains,
    TranslationErrorFrame,
)
from guidance.reference.analytic import AnalyticReference
from guidance.reference.protocol import ReferenceSample
from guidance.sim.continuous import closed_loop_ode, simulate_closed_loop

MASS = 200.0
INERTIA = np.array([[80.0, 2.0, -1.0], [2.0, 100.0, 3.0], [-1.0, 3.0, 120.0]])
GAINS = SE3TrackerGains.from_natural_frequencies(0.3, 0.8, 0.6, 0.7)  # lam_t .24, lam_a .42
R_ORBIT = 7.0e6
N_ORBIT = float(np.sqrt(EARTH.mu / R_ORBIT**3))


def _model(gravity: str = "none", attitude: str = "quaternion") -> RigidBody6DOF:
    return RigidBody6DOF(RigidBodyParams(MASS, INERTIA), attitude=Attitude.parse(attitude),
                         gravity=GravityModel.parse(gravity), disturbance=True)


def _rz(a: Any) -> Any:
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def _pose_free(t: Any) -> tuple[Any, Any]:
    """Tumbling, accelerating reference (time-varying Om_r, nu_r, both derivatives != 0)."""
    w = ca.vertcat(0.3 * ca.sin(0.2 * t), 0.2 * ca.cos(0.15 * t), 0.1 * t)
    b = ca.vertcat(2 * t + 5 * ca.sin(0.1 * t), 10 * ca.cos(0.07 * t), 0.5 * t)
    return exp_so3(w), b


def _pose_orbit(t: Any) -> tuple[Any, Any]:
    """Near-circular LEO reference (r = 7000 km) with an attitude wobble about LVLH-like axes."""
    w = ca.vertcat(0.2 * ca.sin(0.05 * t), 0.1 * ca.cos(0.03 * t), 0.1)
    b = R_ORBIT * ca.vertcat(ca.cos(N_ORBIT * t), ca.sin(N_ORBIT * t), 0) + ca.vertcat(
        20 * ca.sin(0.01 * t), 0, 5 * ca.cos(0.02 * t))
    return _rz(N_ORBIT * t) @ exp_so3(w), b


def _initial_state(model: RigidBody6DOF, s: ReferenceSample, x_e: Any, Q0: Any, ups0: Any,
                   om0: Any) -> np.ndarray:
    """Plant state with prescribed thesis Table 3 errors (x, Q, upsilon, omega)."""
    x_e, ups0, om0 = (np.asarray(v, dtype=float) for v in (x_e, ups0, om0))
    b = s.b_r + s.R_r @ x_e
    R = s.R_r @ Q0
    nu = Q0.T @ (s.nu_r + np.cross(s.Om_r, x_e)) + ups0
    Om = Q0.T @ s.Om_r + om0
    return model.state_from(b, R=R, nu=nu, Om=Om)


def _errors_along(tracker: SE3Tracker, ref: AnalyticReference, t: np.ndarray,
                  X: np.ndarray) -> dict[str, np.ndarray]:
    """Tracking errors (thesis Table 3, e_R, rotation angle theta) at every sample."""
    out: dict[str, list[Any]] = {k: [] for k in ("x_err", "Q", "upsilon", "omega", "e_R")}
    for k, tk in enumerate(t):
        e = tracker.errors(X[k], ref.sample_at(float(tk)))
        for name in out:
            out[name].append(e[name])
    res = {k: np.array(v) for k, v in out.items()}
    res["theta"] = np.array([np.linalg.norm(np.asarray(log_so3(Q)).ravel()) for Q in res["Q"]])
    return res


def _rate(t: np.ndarray, e: np.ndarray, lo: float, hi: float) -> float:
    """Measured exponential rate: minus the least-squares slope of log e over [lo, hi]."""
    k = (t >= lo) & (t <= hi)
    return float(-np.polyfit(t[k], np.log(e[k]), 1)[0])


def _check_bound(t: np.ndarray, e: np.ndarray, lam: float, t_fit: float,
                 t_end: float) -> float:
    """Fit M on [0, t_fit] so that e(t) <= M e^{-lam t} e(0) there, check it on
    [t_fit, t_end]; returns M."""
    r = e * np.exp(lam * t) / e[0]
    M = float(np.max(r[t <= t_fit]))
    tail = (t > t_fit) & (t <= t_end)
    assert np.max(r[tail]) <= 1.02 * M, (np.max(r[tail]), M)
    return M


# --------------------------------------------------------------------------- analysis


def test_stated_rates_and_impulse_norms_match_independent_computations() -> None:
    """lambda = min(-Re s) of s^2 + d s + k (roots by numpy), and ||h||_1, ||h'||_1 of
    1/(s^2 + d s + k) against scipy.signal.impulse + quadrature (under/over-damped)."""
    for k, d in ((0.09, 0.48), (0.04, 1.0), (1.0, 0.2)):
        roots = np.roots([1.0, d, k])
        assert second_order_rate(k, d) == pytest.approx(float(np.min(-roots.real)), rel=1e-12)
        T = np.linspace(0, 60 / second_order_rate(k, d), 60_001)
        _, h = impulse(([1.0], [1.0, d, k]), T=T)
        _, hd = impulse(([1.0, 0.0], [1.0, d, k]), T=T)
        l1, l1d = impulse_l1_norms(k, d)
        assert l1 == pytest.approx(np.trapezoid(np.abs(h), T), rel=1e-5)
        assert l1d == pytest.approx(np.trapezoid(np.abs(hd), T), rel=1e-4)
    rates = SE3Tracker(_model(), GAINS).rates()
    assert rates.translational == pytest.approx(0.24)
    assert rates.attitude_local == pytest.approx(0.42)
    assert SE3Tracker(_model(), GAINS).convergence_rate() == pytest.approx(0.24)


def test_analytic_reference_is_dynamically_consistent() -> None:
    """g_r' = g_r xi_r (thesis eqs. 7-8) by central differences, and xi_r' likewise."""
    ref = AnalyticReference(_pose_free, _model())
    h = 1e-5
    for t in (0.0, 3.7, 11.0):
        s, sp, sm = ref.sample_at(t), ref.sample_at(t + h), ref.sample_at(t - h)
        np.testing.assert_allclose((sp.R_r - sm.R_r) / (2 * h), s.R_r @ hat(s.Om_r), atol=1e-8)
        np.testing.assert_allclose((sp.b_r - sm.b_r) / (2 * h), s.R_r @ s.nu_r, atol=1e-7)
        np.testing.assert_allclose((sp.Om_r - sm.Om_r) / (2 * h), s.Om_r_dot, atol=1e-8)
        np.testing.assert_allclose((sp.nu_r - sm.nu_r) / (2 * h), s.nu_r_dot, atol=1e-7)


# --------------------------------------------------------------------------- convergence


@pytest.mark.parametrize(("gravity", "frame"), [("none", "reference_body"),
                                               ("point_mass", "reference_body"),
                                               ("none", "inertial")])
def test_exponential_convergence_with_measured_rate(gravity: str, frame: str) -> None:
    """From 5 m / 0.6 m/s / 45 deg / 0.07 rad/s errors the errors decay with the stated rates
    (lecture eq. 40): translation exactly as x'' + k_v x' + k_x x = 0 (reference-body loop;
    a = R_r x for the inertial loop) by the closed form (matrix exponential), attitude as
    the reduced error system (independent solve_ivp), tail slopes >= 0.95 lambda, and
    |e| <= M e^{-lambda t} |e(0)| with M fitted on [0, T/2] holding on [T/2, T]. With
    point-mass gravity about the Earth (r = 7000 km) the controller cancels it exactly."""
    model = _model(gravity)
    ref = AnalyticReference(_pose_orbit if gravity != "none" else _pose_free, model)
    trk = SE3Tracker(model, GAINS, reference=ref, translation_frame=TranslationErrorFrame(frame))
    s0 = ref.sample_at(0.0)
    x_e0, ups0, om0 = np.array([3.0, -4.0, 2.0]), np.array([0.3, 0.5, -0.2]), \
        np.array([0.05, -0.03, 0.04])
    Q0 = np.asarray(exp_so3(np.deg2rad(45.0) * np.array([0.6, -0.48, 0.64])))
    x0 = _initial_state(model, s0, x_e0, Q0, ups0, om0)
    t, X = simulate_closed_loop(closed_loop_ode(trk, ref), x0, np.linspace(0, 60, 601),
                                abstol=1e-9, reltol=1e-13)
    e = _errors_along(trk, ref, t, X)
    # Translation: closed form of the linear error system (x' = Q upsilon; a = R_r x).
    A = np.array([[0.0, 1.0], [-GAINS.k_x, -GAINS.k_v]])
    if frame == "inertial":
        z0 = s0.R_r @ np.vstack([x_e0, Q0 @ ups0 + np.cross(s0.Om_r, x_e0)]).T
        a = np.array([ref.sample_at(tk).R_r @ xk for tk, xk in zip(t, e["x_err"], strict=True)])
        err = a - np.array([(expm(A * tk) @ z0.T)[0] for tk in t])
    else:
        z0 = np.vstack([x_e0, Q0 @ ups0])
        err = e["x_err"] - np.array([(expm(A * tk) @ z0)[0] for tk in t])
    assert np.max(np.abs(err)) < 1e-5
    # Attitude: the reduced closed-loop error system, integrated independently.
    def reduced(_t: float, y: np.ndarray) -> np.ndarray:
        Q, w = y[:9].reshape(3, 3), y[9:]
        S = 0.5 * (Q - Q.T)
        e_R = np.array([S[2, 1], S[0, 2], S[1, 0]])
        return np.concatenate([(Q @ hat(w)).ravel(), -GAINS.k_R * e_R - GAINS.k_omega * w])
    sol = solve_ivp(reduced, (0, 60), np.concatenate([Q0.ravel(), om0]), t_eval=t,
                    rtol=1e-12, atol=1e-12, method="DOP853")
    np.testing.assert_allclose(e["Q"].reshape(t.size, 9), sol.y[:9].T, atol=1e-7)
    np.testing.assert_allclose(e["omega"], sol.y[9:].T, atol=1e-7)
    # Measured rates vs stated.
    rates = trk.rates()
    e_t = np.hypot(np.linalg.norm(e["x_err"], axis=1), np.linalg.norm(e["upsilon"], axis=1))
    e_a = np.hypot(e["theta"], np.linalg.norm(e["omega"], axis=1))
    lam_t, lam_a = _rate(t, e_t, 20, 55), _rate(t, e_a, 10, 35)
    assert lam_t >= 0.95 * rates.translational
    assert lam_a >= 0.95 * rates.attitude_local
    e_all = np.sqrt(e_t**2 + e_a**2)
    M = _check_bound(t, e_all, trk.convergence_rate(), 30.0, 60.0)
    assert M < 10.0
    print(f"[{gravity}, {frame}] stated lambda_t={rates.translational:.4f} measured {lam_t:.4f}; "
          f"stated lambda_a={rates.attitude_local:.4f} measured {lam_a:.4f}; M={M:.3f}")


@pytest.mark.parametrize("angle_deg", [170.0, 179.9])
def test_large_attitude_error_converges(angle_deg: float) -> None:
    """Almost-global convergence on SO(3) (e_R = 1/2 vee(Q - Q^T), no Euler angles): from
    170 deg and 179.9 deg about a skew axis, with a rate error, the attitude converges and
    the tail rate is the local lambda_a."""
    model = _model()
    ref = AnalyticReference(_pose_free, model)
    trk = SE3Tracker(model, GAINS, reference=ref)
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    Q0 = np.asarray(exp_so3(np.deg2rad(angle_deg) * axis))
    x0 = _initial_state(model, ref.sample_at(0.0), [1.0, 0, 0], Q0, [0, 0, 0],
                        [0.02, -0.01, 0.0])
    t, X = simulate_closed_loop(closed_loop_ode(trk, ref), x0, np.linspace(0, 80, 801),
                                abstol=1e-12, reltol=1e-12)
    e = _errors_along(trk, ref, t, X)
    assert e["theta"][0] == pytest.approx(np.deg2rad(angle_deg), rel=1e-9)
    assert e["theta"][-1] < 1e-7
    k_small = int(np.argmax(e["theta"] < 1e-1))
    e_a = np.hypot(e["theta"], np.linalg.norm(e["omega"], axis=1))
    lam = _rate(t, e_a, t[k_small], t[k_small] + 25.0)
    assert lam >= 0.95 * trk.rates().attitude_local
    print(f"[{angle_deg} deg] below 0.1 rad after {t[k_small]:.1f} s, tail rate {lam:.4f} "
          f"(stated local {trk.rates().attitude_local:.4f})")


def test_attitude_lyapunov_certificate_holds_from_t0() -> None:
    """The certified attitude bound |(e_R, omega)|(t) <= M_L e^{-lambda_L t} |(e_R, omega)|(0)
    (Lee-Leok-McClamroch Lyapunov function, region Psi < 1, i.e. < 90 deg) holds along the
    whole run from 70 deg, with no fitted constant; V is non-increasing."""
    model = _model()
    ref = AnalyticReference(_pose_free, model)
    trk = SE3Tracker(model, GAINS, reference=ref)
    cert = trk.attitude_certificate(psi_max=1.0)
    assert 0.0 < cert.rate < trk.rates().attitude_local
    Q0 = np.asarray(exp_so3(np.deg2rad(70.0) * np.array([0.0, 0.6, 0.8])))
    om0 = np.array([0.05, 0.05, -0.05])
    assert cert.contains(Q0, om0)
    x0 = _initial_state(model, ref.sample_at(0.0), [0, 0, 0], Q0, [0, 0, 0], om0)
    t, X = simulate_closed_loop(closed_loop_ode(trk, ref), x0, np.linspace(0, 60, 601),
                                abstol=1e-12, reltol=1e-12)
    e = _errors_along(trk, ref, t, X)
    z = np.hypot(np.linalg.norm(e["e_R"], axis=1), np.linalg.norm(e["omega"], axis=1))
    bound = cert.overshoot * np.exp(-cert.rate * t) * z[0]
    assert np.all(z <= bound)
    V = np.array([cert.lyapunov(Q, w) for Q, w in zip(e["Q"], e["omega"], strict=True)])
    assert np.all(np.diff(V) <= 1e-12)
    print(f"certified lambda_L={cert.rate:.4f}, M_L={cert.overshoot:.3f}; "
          f"max z/bound = {np.max(z / bound):.3f}")


def test_rotation_matrix_plant_converges_like_quaternion_plant() -> None:
    """Same law on the rotation-matrix layout (18 states): identical errors."""
    out = []
    for att in ("quaternion", "rotation_matrix"):
        model = _model(attitude=att)
        ref = AnalyticReference(_pose_free, model)
        trk = SE3Tracker(model, GAINS, reference=ref)
        Q0 = np.asarray(exp_so3(np.array([0.4, 0.2, -0.3])))
        x0 = _initial_state(model, ref.sample_at(0.0), [1, 2, 3], Q0, [0.1, 0, 0], [0, 0, 0.02])
        t, X = simulate_closed_loop(closed_loop_ode(trk, ref), x0, np.linspace(0, 20, 21))
        e = _errors_along(trk, ref, t, X)
        out.append(np.hstack([e["x_err"], e["theta"][:, None]]))
    np.testing.assert_allclose(out[0], out[1], atol=1e-7)


# --------------------------------------------------------------------------- on the reference


@pytest.mark.parametrize("gravity", ["none", "point_mass", "full_body"])
def test_zero_error_outputs_feedforward_and_stays_on_reference(gravity: str) -> None:
    """On the reference the law is exactly the feed-forward of thesis eqs. 3-4 (the
    reference's own wrench, here with gravity force and, for full-body gravity, the
    gravity-gradient moment), and the closed loop started on it stays on it to integrator
    tolerance."""
    model = _model(gravity)
    ref = AnalyticReference(_pose_orbit if gravity != "none" else _pose_free, model)
    trk = SE3Tracker(model, GAINS, reference=ref)
    for tk in (0.0, 7.3, 21.0):
        s = ref.sample_at(tk)
        u = trk(tk, trk.reference_state(s))
        scale = max(1.0, float(np.max(np.abs(np.concatenate([s.force_ff, s.moment_ff])))))
        np.testing.assert_allclose(u, np.concatenate([s.force_ff, s.moment_ff]),
                                   atol=1e-9 * scale)
        np.testing.assert_allclose(trk.feedforward(s), u, atol=1e-12 * scale)
    x0 = trk.reference_state(ref.sample_at(0.0))
    t, X = simulate_closed_loop(closed_loop_ode(trk, ref), x0, np.linspace(0, 60, 61),
                                abstol=1e-9 if gravity != "none" else 1e-12, reltol=1e-13)
    e = _errors_along(trk, ref, t, X)
    assert np.max(np.linalg.norm(e["x_err"], axis=1)) < 1e-5
    assert np.max(np.linalg.norm(e["upsilon"], axis=1)) < 1e-6
    assert np.max(e["theta"]) < 1e-9
    assert np.max(np.linalg.norm(e["omega"], axis=1)) < 1e-10


# --------------------------------------------------------------------------- disturbances


def test_constant_disturbance_settles_at_the_stated_offsets() -> None:
    """Constant body-frame phi_d, tau_d: the errors stay bounded and settle at the exact
    equilibrium |x| = |phi_d| / (m k_x), |e_R| = |J^-1 tau_d| / k_R."""
    model = _model()
    ref = AnalyticReference(_pose_free, model)
    trk = SE3Tracker(model, GAINS, reference=ref)
    p = np.array([2.0, -1.0, 1.5, 0.5, -0.3, 0.8])
    x0 = _initial_state(model, ref.sample_at(0.0), [2, -1, 0], np.eye(3), [0, 0, 0],
                        [0, 0, 0])
    t, X = simulate_closed_loop(closed_loop_ode(trk, ref), x0, np.linspace(0, 100, 201), p=p)
    e = _errors_along(trk, ref, t, X)
    x_ss, eR_ss = trk.steady_state_errors(p[:3], p[3:])
    assert np.linalg.norm(e["x_err"][-1]) == pytest.approx(x_ss, rel=1e-6)
    assert np.linalg.norm(e["e_R"][-1]) == pytest.approx(eR_ss, rel=1e-6)
    assert np.max(np.linalg.norm(e["x_err"], axis=1)) < 2.5
    print(f"steady |x| = {np.linalg.norm(e['x_err'][-1]):.6f} m (stated {x_ss:.6f}), "
          f"|e_R| = {np.linalg.norm(e['e_R'][-1]):.3e} (stated {eR_ss:.3e})")


def test_bounded_time_varying_disturbance_is_ultimately_bounded() -> None:
    """|phi_d(t)| <= 3 N, |tau_d(t)| <= 0.8 N m (rotating directions): limsup |x| <=
    ||h||_1 phi_max / m, limsup |upsilon| <= ||h'||_1 phi_max / m (exact linear loop) and
    limsup |(e_R, omega)| <= the Lyapunov ultimate bound."""
    model = _model()
    ref = AnalyticReference(_pose_free, model)
    trk = SE3Tracker(model, GAINS, reference=ref)
    f_max, t_max = 3.0, 0.8

    def dist(t: Any) -> tuple[Any, Any]:
        a = ca.vertcat(ca.cos(0.4 * t) * ca.cos(0.23 * t), ca.sin(0.4 * t) * ca.cos(0.23 * t),
                       ca.sin(0.23 * t))
        b = ca.vertcat(ca.cos(0.9 * t), ca.sin(0.9 * t) * ca.cos(0.31 * t),
                       ca.sin(0.9 * t) * ca.sin(0.31 * t))
        return f_max * a, t_max * b  # unit directions: |phi_d| = f_max, |tau_d| = t_max

    x0 = trk.reference_state(ref.sample_at(0.0))
    t, X = simulate_closed_loop(closed_loop_ode(trk, ref, disturbance=dist), x0,
                                np.linspace(0, 150, 751))
    e = _errors_along(trk, ref, t, X)
    bounds = trk.disturbance_bounds(f_max, t_max)
    tail = t >= 50.0
    x_sup = np.max(np.linalg.norm(e["x_err"][tail], axis=1))
    v_sup = np.max(np.linalg.norm(e["upsilon"][tail], axis=1))
    z_sup = np.max(np.hypot(np.linalg.norm(e["e_R"][tail], axis=1),
                            np.linalg.norm(e["omega"][tail], axis=1)))
    assert x_sup <= bounds.position_m
    assert v_sup <= bounds.velocity_mps
    assert z_sup <= bounds.attitude
    assert x_sup > 0.2 * bounds.position_m  # the bound is not vacuous
    print(f"sup|x|={x_sup:.4f} <= {bounds.position_m:.4f} m, sup|ups|={v_sup:.4f} <= "
          f"{bounds.velocity_mps:.4f} m/s, sup|z|={z_sup:.2e} <= {bounds.attitude:.2e}")


# --------------------------------------------------------------------------- numpy callable


def test_numpy_callable_sample_and_hold_converges_to_continuous_loop() -> None:
    """u = tracker(t, x) (equal to the casadi.Function form) in dynamics.integrators.propagate:
    the sample-and-hold loop converges to the continuous-time closed loop at first order
    in the hold time (zero-order hold)."""
    model = _model()
    ref = AnalyticReference(_pose_free, model)
    trk = SE3Tracker(model, GAINS, reference=ref)
    Q0 = np.asarray(exp_so3(np.array([0.3, -0.5, 0.2])))
    x0 = _initial_state(model, ref.sample_at(0.0), [4, 0, -3], Q0, [0.2, 0, 0], [0, 0.03, 0])
    s = ref.sample_at(0.0)
    np.testing.assert_array_equal(
        trk(0.0, x0),
        np.asarray(trk.law_function(x0, s.R_r, s.b_r, s.Om_r, s.nu_r, s.Om_r_dot,
                                    s.nu_r_dot)).ravel())
    _, Xc = simulate_closed_loop(closed_loop_ode(trk, ref), x0, np.arange(0, 30.0001, 0.1),
                                 abstol=1e-12, reltol=1e-12)
    dev = []
    for dt in (0.1, 0.05):
        _, X = propagate(model.ode(), x0, np.arange(0, 30.0001, dt), u=trk, p=np.zeros(6))
        dev.append(np.max(np.abs(X[:: round(0.1 / dt)] - Xc)))
    assert dev[0] < 0.05  # 0.1 s hold: within centimetres of the continuous loop
    assert dev[0] / dev[1] == pytest.approx(2.0, rel=0.1)  # first order in the hold time
    print(f"sample-and-hold vs continuous: max|dX| = {dev[0]:.2e} (0.1 s), {dev[1]:.2e} (0.05 s)")


def test_safe_output_saturates_to_actuator_limits_and_still_converges() -> None:
    """safe_output clips each component to its per-axis limit; from a 20 m error, with the
    limits active for the first ~60 s, the inertial-frame loop recovers (the reference-body
    loop needs |Om_r|^2 |x| of extra effort and does not, see the module docstring)."""
    model = _model()
    ref = AnalyticReference(_pose_free, model)
    lim = ActuatorLimits(force_max_N=[40.0, 40.0, 40.0], moment_max_Nm=5.0)
    trk = SE3Tracker(model, GAINS, reference=ref, limits=lim, safe_output=True,
                     translation_frame=TranslationErrorFrame.INERTIAL)
    free = SE3Tracker(model, GAINS, reference=ref, translation_frame=TranslationErrorFrame.INERTIAL)
    x0 = _initial_state(model, ref.sample_at(0.0), [20, -10, 5],
                        np.asarray(exp_so3(np.array([1.0, 0.5, 0.0]))), [1, 0, 0], [0, 0, 0])
    u_free, u_sat = free(0.0, x0), trk(0.0, x0)
    np.testing.assert_array_equal(u_sat, np.clip(u_free, -lim.u_max, lim.u_max))
    assert np.any(np.abs(u_free) > lim.u_max)
    t, X = simulate_closed_loop(closed_loop_ode(trk, ref), x0, np.linspace(0, 150, 151))
    U = np.array([trk(tk, xk) for tk, xk in zip(t, X, strict=True)])
    assert np.all(np.abs(U) <= lim.u_max + 1e-12)
    assert np.any(np.all(np.abs(U[:30]) >= lim.u_max * (1 - 1e-9), axis=0))  # saturated
    e = trk.errors(X[-1], ref.sample_at(150.0))
    assert np.linalg.norm(e["x_err"]) < 1e-4 and e["Psi"] < 1e-10


# --------------------------------------------------------------------------- bad input


def test_bad_inputs_raise_named_errors() -> None:
    """NaN measurement, NaN reference, wrong sizes, non-unit quaternion, missing reference."""
    model = _model()
    ref = AnalyticReference(_pose_free, model)
    trk = SE3Tracker(model, GAINS, reference=ref)
    x = trk.reference_state(ref.sample_at(0.0))
    bad = x.copy()
    bad[8] = np.nan
    with pytest.raises(StateError, match="measured state x: contains NaN"):
        trk(0.0, bad)
    with pytest.raises(DimensionError, match="length 13"):
        trk(0.0, x[:12])
    q_off = x.copy()
    q_off[3:7] *= 1.1
    with pytest.raises(StateError, match="unit quaternion"):
        trk(0.0, q_off)
    s = ref.sample_at(0.0)
    with pytest.raises(StateError, match="Om_r: contains NaN"):
        trk.control(x, s._replace(Om_r=np.array([np.nan, 0, 0])))
    with pytest.raises(StateError, match="R_r is not a rotation"):
        trk.control(x, s._replace(R_r=2 * s.R_r))
    with pytest.raises(StateError, match="not finite"):
        trk(float("nan"), x)
    with pytest.raises(ModelParameterError, match="no reference"):
        SE3Tracker(model, GAINS)(0.0, x)


@pytest.mark.parametrize("field", ["k_x", "k_v", "k_R", "k_omega"])
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan")])
def test_non_positive_gains_rejected(field: str, value: float) -> None:
    """Every gain must be finite and > 0 (else no exponential convergence)."""
    kw = {"k_x": 1.0, "k_v": 1.0, "k_R": 1.0, "k_omega": 1.0, field: value}
    with pytest.raises(ModelParameterError, match=f"SE3TrackerGains.{field}"):
        SE3TrackerGains(**kw)


def test_bad_configuration_rejected() -> None:
    """safe_output without limits, non-positive limits, wrong plant layout, bad psi_max."""
    model = _model()
    with pytest.raises(ModelParameterError, match="needs actuator limits"):
        SE3Tracker(model, GAINS, safe_output=True)
    with pytest.raises(ModelParameterError, match="force_max_N"):
        ActuatorLimits(force_max_N=[1.0, 0.0, 1.0], moment_max_Nm=1.0)
    with pytest.raises(ModelParameterError, match="moment_max_Nm"):
        ActuatorLimits(force_max_N=1.0, moment_max_Nm=-2.0)
    ref = AnalyticReference(_pose_free, model)
    with pytest.raises(DimensionError, match="same state layout"):
        closed_loop_ode(SE3Tracker(model, GAINS), ref, plant=_model(attitude="rotation_matrix"))
    with pytest.raises(ModelParameterError, match="translation_frame = 'lvlh'"):
        TranslationErrorFrame.parse("lvlh")
    with pytest.raises(ModelParameterError, match="sample_symbolic"):
        closed_loop_ode(SE3Tracker(model, GAINS), object())  # type: ignore[arg-type]
    with pytest.raises(ModelParameterError, match="psi_max"):
        SE3Tracker(model, GAINS).attitude_certificate(psi_max=2.0)
    with pytest.raises(ModelParameterError, match="raise k_R"):
        SE3Tracker(model, GAINS).steady_state_errors([0, 0, 0], [100.0, 0, 0])

