"""Tests of dynamics.integrators: RK tableaux, RK maps, CVODES wrapper, propagate."""

from __future__ import annotations

import itertools
from typing import Any

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import expm

from dynamics.errors import DimensionError, ModelParameterError
from dynamics.integrators import (
    INTEGRATOR_INPUTS,
    INTEGRATOR_OUTPUTS,
    ButcherTableau,
    RKMethod,
    check_ode,
    cvodes_integrator,
    explicit_rk_step,
    propagate,
    rk_integrator,
)

# ----------------------------------------------------------------------------- models


def linear_ode(A: np.ndarray) -> ca.Function:
    """x' = A x (no control, no parameter)."""
    x = ca.SX.sym("x", A.shape[0])
    return ca.Function(
        "lin",
        [x, ca.SX.sym("u", 0), ca.SX.sym("p", 0)],
        [ca.DM(A) @ x],
        ["x", "u", "p"],
        ["xdot"],
    )


def cw_matrix(n: float) -> np.ndarray:
    """Clohessy–Wiltshire in-plane + out-of-plane system matrix (equations.md §4)."""
    A = np.zeros((6, 6))
    A[0:3, 3:6] = np.eye(3)
    A[3, 0] = 3.0 * n**2
    A[3, 4] = 2.0 * n
    A[4, 3] = -2.0 * n
    A[5, 2] = -(n**2)
    return A


def double_integrator() -> ca.Function:
    """x = (position, velocity), u = acceleration: x' = (v, a)."""
    x = ca.SX.sym("x", 2)
    u = ca.SX.sym("u", 1)
    return ca.Function(
        "di", [x, u, ca.SX.sym("p", 0)], [ca.vertcat(x[1], u)], ["x", "u", "p"], ["xdot"]
    )


def forced_pendulum() -> ca.Function:
    """Damped pendulum th'' = -(g/l) sin th - c th' + u with p = (g/l, c): nonlinear, u, p."""
    x = ca.SX.sym("x", 2)
    u = ca.SX.sym("u", 1)
    p = ca.SX.sym("p", 2)
    xdot = ca.vertcat(x[1], -p[0] * ca.sin(x[0]) - p[1] * x[1] + u)
    return ca.Function("pend", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"])


# ----------------------------------------------------------------------------- tableaux


def _order_conditions(t: ButcherTableau) -> dict[int, list[float]]:
    """Residuals of the order conditions for the rooted trees up to order 5.

    Butcher (2016), Table 312(I) / Hairer–Nørsett–Wanner (1993) Table II.2.1.
    """
    A = np.array(t.a)
    b = np.array(t.b)
    c = np.array(t.c)
    return {
        1: [b.sum() - 1.0],
        2: [b @ c - 1 / 2],
        3: [b @ c**2 - 1 / 3, b @ A @ c - 1 / 6],
        4: [
            b @ c**3 - 1 / 4,
            b @ (c * (A @ c)) - 1 / 8,
            b @ A @ c**2 - 1 / 12,
            b @ A @ A @ c - 1 / 24,
        ],
        5: [
            b @ c**4 - 1 / 5,
            b @ (c**2 * (A @ c)) - 1 / 10,
            b @ ((A @ c) ** 2) - 1 / 20,
            b @ (c * (A @ c**2)) - 1 / 15,
            b @ (c * (A @ A @ c)) - 1 / 30,
            b @ A @ c**3 - 1 / 20,
            b @ A @ (c * (A @ c)) - 1 / 40,
            b @ A @ A @ c**2 - 1 / 60,
            b @ A @ A @ A @ c - 1 / 120,
        ],
    }


@pytest.mark.parametrize("method", list(RKMethod))
def test_tableau_order_conditions(method: RKMethod) -> None:
    """Each tableau satisfies all order conditions up to its stated order p and violates at
    least one of order p + 1 (Butcher 2016, Thm 315A), so the order is exact."""
    t = method.tableau
    res = _order_conditions(t)
    for q in range(1, t.order + 1):
        assert np.max(np.abs(res[q])) < 1e-14, (method, q)
    assert np.max(np.abs(res[t.order + 1])) > 1e-3


def test_method_parse_and_aliases() -> None:
    """Names are case-insensitive, aliases map to members, unknown names list the options."""
    assert RKMethod.parse("RK4") is RKMethod.RK4
    assert RKMethod.parse("rk2") is RKMethod.MIDPOINT
    assert RKMethod.parse("3/8") is RKMethod.RK38
    assert RKMethod.parse(RKMethod.HEUN) is RKMethod.HEUN
    with pytest.raises(ModelParameterError, match="unknown Runge-Kutta method 'rk5'.*'rk4'"):
        RKMethod.parse("rk5")


def test_tableau_validation() -> None:
    """Implicit or inconsistent tableaux are rejected at construction."""
    with pytest.raises(ModelParameterError, match="strictly lower"):
        ButcherTableau("implicit Euler", ((1.0,),), (1.0,), (1.0,), 1)
    with pytest.raises(ModelParameterError, match="row-sum"):
        ButcherTableau("bad c", ((0.0, 0.0), (1.0, 0.0)), (0.5, 0.5), (0.0, 0.5), 2)
    with pytest.raises(ModelParameterError, match="sum\\(b\\)"):
        ButcherTableau("bad b", ((0.0,),), (0.9,), (0.0,), 1)
    with pytest.raises(DimensionError, match="must be 2x2"):
        ButcherTableau("bad shape", ((0.0,),), (0.5, 0.5), (0.0, 1.0), 2)


def test_explicit_rk_step_on_numpy_matches_taylor() -> None:
    """For x' = a x one RK4 step multiplies by the degree-4 Taylor polynomial of e^{ha}
    (Hairer et al. 1993, sec. IV.2, stability function)."""
    a, h = -0.7, 0.3
    z = a * h
    got = explicit_rk_step(lambda x: a * x, np.array([1.0]), h, RKMethod.RK4.tableau)
    assert got[0] == pytest.approx(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24, abs=1e-15)
    got = explicit_rk_step(lambda x: a * x, np.array([1.0]), h, RKMethod.RK3.tableau)
    assert got[0] == pytest.approx(1 + z + z**2 / 2 + z**3 / 6, abs=1e-15)


# ----------------------------------------------------------------------------- RK maps


@pytest.mark.parametrize("method", list(RKMethod))
def test_convergence_order_on_cw(method: RKMethod) -> None:
    """Global error at T = 2 for x' = A x (CW matrix, n = 1, equations.md §4) against the
    exact solution expm(A T) x0 has log-log slope equal to the order p within +-0.2
    (Hairer et al. 1993, Thm II.3.6)."""
    A = cw_matrix(1.0)
    ode = linear_ode(A)
    x0 = np.array([1.0, -0.5, 0.3, 0.2, -1.0, 0.4])
    T = 2.0
    exact = expm(A * T) @ x0
    steps = np.array([16, 32, 64, 128])
    errs = []
    for n in steps:
        F = rk_integrator("F", ode, T, n_steps=int(n), method=method)
        xf = np.asarray(F(x0=x0)["xf"]).ravel()
        errs.append(np.linalg.norm(xf - exact))
    slope = np.polyfit(np.log(T / steps), np.log(errs), 1)[0]
    assert abs(slope - method.tableau.order) < 0.2, (method, slope, errs)


def test_signature_matches_casadi_integrator() -> None:
    """rk_integrator and cvodes_integrator have the names and sizes of casadi.integrator
    (CasADi 3.8 integrator API), so they swap by keyword."""
    ode = forced_pendulum()
    x = ca.SX.sym("x", 2)
    u = ca.SX.sym("u", 1)
    p = ca.SX.sym("p", 2)
    ref = ca.integrator("ref", "rk", {"x": x, "u": u, "p": p, "ode": ode(x, u, p)}, 0.0, 1.0)
    assert tuple(ref.name_in()) == INTEGRATOR_INPUTS
    assert tuple(ref.name_out()) == INTEGRATOR_OUTPUTS
    for F in (rk_integrator("F", ode, 1.0, 4), cvodes_integrator("G", ode, 1.0)):
        assert F.name_in() == ref.name_in()
        assert F.name_out() == ref.name_out()
        for i in range(ref.n_in()):
            assert F.size_in(i) == ref.size_in(i), (F.name_in(i), F.size_in(i))
        for i in range(ref.n_out()):
            assert F.size_out(i) == ref.size_out(i), (F.name_out(i), F.size_out(i))


def test_rk_and_cvodes_swap_numerically_and_symbolically() -> None:
    """On a nonlinear forced pendulum the same keyword call gives the same xf (RK4 with 400
    steps: measured difference 3e-9, of which ~5e-10 is CVODES's own error at tol 1e-12),
    and the RK map's SX Jacobian
    d xf / d (x0, u, p) equals the CVODES forward sensitivity (MX) to 1e-7."""
    ode = forced_pendulum()
    T = 2.0
    F = rk_integrator("F", ode, T, n_steps=400)
    G = cvodes_integrator("G", ode, T, abstol=1e-12, reltol=1e-12)
    args: dict[str, Any] = {"x0": [2.5, -0.3], "u": 0.4, "p": [9.81, 0.1]}
    xf_rk = np.asarray(F(**args)["xf"]).ravel()
    xf_cv = np.asarray(G(**args)["xf"]).ravel()
    assert np.max(np.abs(xf_rk - xf_cv)) < 1e-8

    # symbolic: SX call of the RK map, MX call of CVODES, Jacobians agree.
    xs, us, ps = ca.SX.sym("x", 2), ca.SX.sym("u", 1), ca.SX.sym("p", 2)
    zs = ca.vertcat(xs, us, ps)
    Jrk = ca.Function("Jrk", [zs], [ca.jacobian(F(x0=xs, u=us, p=ps)["xf"], zs)])
    xm, um, pm = ca.MX.sym("x", 2), ca.MX.sym("u", 1), ca.MX.sym("p", 2)
    zm = ca.vertcat(xm, um, pm)
    Jcv = ca.Function("Jcv", [zm], [ca.jacobian(G(x0=xm, u=um, p=pm)["xf"], zm)])
    z = np.array([2.5, -0.3, 0.4, 9.81, 0.1])
    assert np.max(np.abs(np.asarray(Jrk(z)) - np.asarray(Jcv(z)))) < 1e-7
    # the RK map also accepts MX arguments
    xf_mx = ca.Function("f", [zm], [F(x0=xm, u=um, p=pm)["xf"]])(z)
    assert np.max(np.abs(np.asarray(xf_mx).ravel() - xf_rk)) < 1e-14


def test_rk_map_inside_nlp() -> None:
    """Single shooting with the RK map inside an IPOPT NLP: the constant acceleration that
    takes a double integrator from rest to x = 1 in T = 2 s is u = 2 x / T^2 = 0.5 m/s^2
    (RK4 is exact on this polynomial solution)."""
    F = rk_integrator("F", double_integrator(), 2.0, n_steps=3)
    u = ca.SX.sym("u")
    xf = F(x0=ca.DM([0.0, 0.0]), u=u)["xf"]
    solver = ca.nlpsol(
        "s",
        "ipopt",
        {"x": u, "f": (xf[0] - 1.0) ** 2},
        {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"},
    )
    sol = solver(x0=0.0)
    assert float(sol["x"]) == pytest.approx(0.5, abs=1e-7)


def test_free_final_time_input() -> None:
    """tf=None adds an input 'tf'; at tf = T it reproduces the fixed-T map, and
    d xf / d tf = f(xf, u, p) (the flow property d/dt phi_t(x0) = f(phi_t(x0)))."""
    ode = forced_pendulum()
    args: dict[str, Any] = {"x0": [1.0, 0.2], "u": -0.1, "p": [4.0, 0.05]}
    T = 1.3
    F_free = rk_integrator("Ff", ode, None, n_steps=100)
    G_free = cvodes_integrator("Gf", ode, None, abstol=1e-12, reltol=1e-12)
    assert F_free.name_in()[-1] == "tf" and G_free.name_in()[-1] == "tf"
    a = np.asarray(F_free(**args, tf=T)["xf"]).ravel()
    b = np.asarray(rk_integrator("F", ode, T, n_steps=100)(**args)["xf"]).ravel()
    c = np.asarray(G_free(**args, tf=T)["xf"]).ravel()
    assert np.max(np.abs(a - b)) < 1e-14
    assert np.max(np.abs(a - c)) < 1e-8
    sym: Any
    for Fn, sym in ((F_free, ca.SX), (G_free, ca.MX)):
        tf = sym.sym("tf")
        xf = Fn(**args, tf=tf)["xf"]
        dxf = ca.Function("d", [tf], [ca.jacobian(xf, tf), xf])
        d, x_end = dxf(T)
        f_end = np.asarray(ode(x_end, args["u"], args["p"])).ravel()
        assert np.max(np.abs(np.asarray(d).ravel() - f_end)) < 1e-6


def test_cvodes_grid_output() -> None:
    """With a time grid xf has one column per t_1..t_N, and u is held per interval:
    harmonic oscillator x(t) = (cos t, -sin t) on a nonuniform grid."""
    ode = linear_ode(np.array([[0.0, 1.0], [-1.0, 0.0]]))
    grid = np.array([0.0, 0.3, 1.0, 2.5])
    G = cvodes_integrator("G", ode, grid, abstol=1e-12, reltol=1e-12)
    xf = np.asarray(G(x0=[1.0, 0.0])["xf"])
    assert xf.shape == (2, 3)
    assert np.max(np.abs(xf - np.vstack([np.cos(grid[1:]), -np.sin(grid[1:])]))) < 1e-9


def test_input_validation() -> None:
    """Bad models, options, horizons and step counts raise the project's errors."""
    ode = double_integrator()
    x = ca.SX.sym("x", 2)
    bad = ca.Function("bad", [x], [x], ["x"], ["xdot"])
    with pytest.raises(ModelParameterError, match="ode\\(x, u, p\\) -> xdot"):
        rk_integrator("F", bad, 1.0)
    with pytest.raises(ModelParameterError, match="must be a casadi.Function"):
        check_ode(lambda x, u, p: x)
    wrong = ca.Function(
        "w", [x, ca.SX.sym("u", 0), ca.SX.sym("p", 0)], [x[0]], ["x", "u", "p"], ["xdot"]
    )
    with pytest.raises(DimensionError, match="size of x"):
        check_ode(wrong)
    with pytest.raises(ModelParameterError, match="tf = -1.*> 0"):
        rk_integrator("F", ode, -1.0)
    with pytest.raises(ModelParameterError, match="tf=None"):
        rk_integrator("F", ode, ca.SX.sym("T"))  # type: ignore[arg-type]
    with pytest.raises(ModelParameterError, match="n_steps"):
        rk_integrator("F", ode, 1.0, n_steps=0)
    with pytest.raises(ModelParameterError, match="abstol"):
        cvodes_integrator("G", ode, 1.0, abstol=0.0)
    with pytest.raises(ModelParameterError, match="set by cvodes_integrator"):
        cvodes_integrator("G", ode, 1.0, grid=[0, 1])
    with pytest.raises(ModelParameterError, match="Unknown option"):
        cvodes_integrator("G", ode, 1.0, bogus_option=1)
    with pytest.raises(ModelParameterError, match="strictly increasing"):
        cvodes_integrator("G", ode, [0.0, 1.0, 1.0])


# ----------------------------------------------------------------------------- propagate


def _double_integrator_exact(x0: np.ndarray, t: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Exact sample-and-hold solution: x+ = x + v dt + a dt^2/2, v+ = v + a dt."""
    X = [np.asarray(x0, float)]
    for k, dt in enumerate(np.diff(t)):
        r, v = X[-1]
        X.append(np.array([r + v * dt + 0.5 * a[k] * dt**2, v + a[k] * dt]))
    return np.array(X)


def test_propagate_piecewise_constant_matches_analytic() -> None:
    """Double integrator under piecewise-constant acceleration on a nonuniform grid matches
    the closed-form solution to 1e-9 relative to the state's size (CVODES tol 1e-11; the
    measured maximum is 3.2e-9 m on positions up to 11.5 m, velocities to 2e-14)."""
    rng = np.random.default_rng(0)
    t = np.cumsum(np.concatenate([[0.0], rng.uniform(0.1, 2.0, 20)]))
    a = rng.uniform(-1.0, 1.0, 20)
    x0 = np.array([0.3, -0.2])
    tt, X = propagate(double_integrator(), x0, t, u=a[:, None], abstol=1e-11, reltol=1e-11)
    assert X.shape == (21, 2)
    assert np.array_equal(tt, t)
    assert np.max(np.abs(X - _double_integrator_exact(x0, t, a))) < 1e-9 * np.max(np.abs(X))
    # constant control given as a vector, and zero control by default
    _, Xc = propagate(double_integrator(), x0, t[:4], u=[0.5])
    assert np.max(np.abs(Xc - _double_integrator_exact(x0, t[:4], np.full(3, 0.5)))) < 1e-8
    _, X0 = propagate(double_integrator(), x0, t[:4])
    assert np.max(np.abs(X0 - _double_integrator_exact(x0, t[:4], np.zeros(3)))) < 1e-8


def test_propagate_feedback_sample_and_hold() -> None:
    """A callable control is sampled at t_k with x_k and held: for u = -k1 r - k2 v the
    result equals the exact zero-order-hold recursion of the double integrator."""
    t = np.linspace(0.0, 5.0, 26)
    x0 = np.array([1.0, 0.0])

    def law(tk: float, x: np.ndarray) -> list[float]:
        return [-2.0 * x[0] - 1.5 * x[1]]

    _, X = propagate(double_integrator(), x0, t, u=law, abstol=1e-11, reltol=1e-11)
    Xe = [x0]
    for dt in np.diff(t):
        r, v = Xe[-1]
        a = law(0.0, Xe[-1])[0]
        Xe.append(np.array([r + v * dt + 0.5 * a * dt**2, v + a * dt]))
    assert np.max(np.abs(X - np.array(Xe))) < 1e-9


@pytest.mark.parametrize(
    ("kwargs", "err", "match"),
    [
        ({"x0": [0.0]}, DimensionError, "x0: expected a vector of length 2"),
        ({"t_grid": [0.0, 1.0, 0.5]}, ModelParameterError, "strictly increasing"),
        ({"t_grid": [0.0]}, DimensionError, "at least 2 times"),
        ({"u": np.zeros((3, 2))}, DimensionError, "one row per interval"),
        ({"u": lambda t, x: [0.0, 1.0]}, DimensionError, "u\\(t=0, x\\)"),
        ({"abstol": -1.0}, ModelParameterError, "abstol"),
        ({"p": [1.0]}, DimensionError, "p: expected a vector of length 0"),
    ],
)
def test_propagate_validation(kwargs: dict, err: type, match: str) -> None:
    """propagate rejects wrong sizes, non-increasing grids and non-positive tolerances."""
    args = {"x0": [0.0, 0.0], "t_grid": [0.0, 1.0, 2.0]} | kwargs
    with pytest.raises(err, match=match):
        propagate(double_integrator(), **args)


def test_rk_maps_compose_with_mapaccum() -> None:
    """F.mapaccum chains N intervals (x0 -> xf accumulated, u per interval): RK4 with 1 step
    per interval of the double integrator is exact for piecewise-constant u."""
    F = rk_integrator("F", double_integrator(), 0.5)
    N = 8
    traj = F.mapaccum("traj", N)
    a = np.array([1.0, -1.0, 0.5, 0.0, 0.2, -0.3, 0.1, 0.4])
    X = np.asarray(traj(x0=[0.0, 1.0], u=a[None, :])["xf"]).T
    t = np.arange(N + 1) * 0.5
    exact = _double_integrator_exact(np.array([0.0, 1.0]), t, a)[1:]
    assert np.max(np.abs(X - exact)) < 1e-13


def test_all_methods_build_for_sx_and_mx_models() -> None:
    """Every method builds an SX map from an SX model and an MX map from an MX model, and the
    two agree (same arithmetic)."""
    x = ca.MX.sym("x", 2)
    ode_mx = ca.Function(
        "m",
        [x, ca.MX.sym("u", 0), ca.MX.sym("p", 0)],
        [ca.vertcat(x[1], -x[0])],
        ["x", "u", "p"],
        ["xdot"],
    )
    ode_sx = linear_ode(np.array([[0.0, 1.0], [-1.0, 0.0]]))
    for method, n in itertools.product(RKMethod, (1, 3)):
        Fm = rk_integrator("Fm", ode_mx, 0.7, n, method)
        Fs = rk_integrator("Fs", ode_sx, 0.7, n, method)
        assert Fm.is_a("MXFunction") and Fs.is_a("SXFunction")
        a = np.asarray(Fm(x0=[1.0, 0.5])["xf"])
        b = np.asarray(Fs(x0=[1.0, 0.5])["xf"])
        assert np.max(np.abs(a - b)) < 1e-15


def test_propagate_switching_controls_at_tight_tolerance() -> None:
    """Sample-and-hold thrust that switches on and off every interval, CVODES at 1e-12:
    the position is the exact piecewise parabola (b += v h + a h^2 / 2, v += a h) to
    ~1e-9 m over 100 s. One CVODES call with several output times failed or lost 1e-5 m
    here (casadi/casadi#3189); propagate restarts the integrator at every switch."""
    from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams

    m = RigidBody6DOF(RigidBodyParams(100.0, [10.0, 12.0, 14.0]), disturbance=False)
    x0 = m.state_from([0.0, 0.0, 0.0], q_wxyz=[1.0, 0.0, 0.0, 0.0])
    t = np.linspace(0.0, 100.0, 11)
    U = np.zeros((10, 6))
    U[::2, 0] = 1.0
    _, X = propagate(m.ode(), x0, t, u=U, abstol=1e-12, reltol=1e-12)
    b = v = 0.0
    for k in range(10):
        a = U[k, 0] / 100.0
        b += v * 10.0 + 0.5 * a * 100.0
        v += a * 10.0
    assert abs(X[-1, 0] - b) < 1e-8
    assert abs(X[-1, 7] - v) < 1e-12
