"""Tests of dynamics.lie_integrators: RKMK on SO(3)/unit quaternions and the LGVI.

The rigid-body models here are written out independently of dynamics.rigid_body (thesis
eqs. 2 and 4, equations.md §2): ``R' = R Om^`` (or ``q' = 1/2 q ⊗ (0, Om)``),
``J Om' = (J Om) x Om + tau``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from dynamics.errors import DimensionError, ModelParameterError
from dynamics.integrators import (
    INTEGRATOR_INPUTS,
    INTEGRATOR_OUTPUTS,
    RKMethod,
    cvodes_integrator,
    rk_integrator,
)
from dynamics.lie_integrators import lgvi_rigid_body, rkmk_integrator
from dynamics.quaternion import quat_exp, quat_kinematics, quat_to_rot
from dynamics.so3 import exp_so3, hat, log_so3

J_DIAG = np.diag([10.0, 15.0, 20.0])  # kg m^2, asymmetric (the drift test)
OM0 = np.array([0.3, -0.2, 0.5])  # rad/s
W0 = np.array([0.1, 0.2, -0.3])  # rotation vector of R0 [rad]
TAU = np.array([0.4, -0.3, 0.2])  # constant body torque of the convergence tests [N m]


def rigid_body_ode(J: np.ndarray, attitude: str, extra: bool = False) -> ca.Function:
    """Torque-controlled rigid body, u = tau [N m] body frame (thesis eqs. 2, 4).

    ``extra`` prepends a 2-state vector block (position-like, y' = (y1, -y0) + Om[:2]) so the
    attitude block sits inside the state, not at index 0.
    """
    na = 9 if attitude == "rotation_matrix" else 4
    ne = 2 if extra else 0
    x = ca.SX.sym("x", ne + na + 3)
    u = ca.SX.sym("u", 3)
    att, Om = x[ne : ne + na], x[ne + na :]
    if attitude == "rotation_matrix":
        att_dot = ca.vec(ca.mtimes(ca.reshape(att, 3, 3), hat(Om)))
    else:
        att_dot = quat_kinematics(att, Om)
    Jm = ca.DM(J)
    Om_dot = ca.solve(Jm, ca.cross(ca.mtimes(Jm, Om), Om) + u)
    parts = [att_dot, Om_dot]
    if extra:
        parts.insert(0, ca.vertcat(x[1], -x[0]) + Om[:2])
    return ca.Function(
        "rb", [x, u, ca.SX.sym("p", 0)], [ca.vertcat(*parts)], ["x", "u", "p"], ["xdot"]
    )


def x0_of(attitude: str, Om0: np.ndarray = OM0) -> np.ndarray:
    if attitude == "rotation_matrix":
        return np.concatenate([exp_so3(W0).flatten(order="F"), Om0])
    return np.concatenate([quat_exp(W0), Om0])


def rotations(X: np.ndarray, attitude: str) -> np.ndarray:
    """(N, 3, 3) rotation matrices of the rows of X (attitude block first)."""
    if attitude == "rotation_matrix":
        return X[:, :9].reshape(-1, 3, 3).transpose(0, 2, 1)  # column-major vec(R)
    q = X[:, :4]
    w, x, y, z = q.T
    return np.stack(  # quat_to_rot, vectorised (equations.md §0 convention)
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        1,
    )


def trajectory(F: ca.Function, x0: np.ndarray, n1: int, n2: int, u: np.ndarray) -> np.ndarray:
    """n1 * n2 steps of F chained by nested Function.mapaccum (no Python loop); rows = states
    at steps 0..N (constant u)."""
    xm = ca.MX.sym("x", x0.size)
    step = ca.Function("step", [xm], [F(x0=xm, u=ca.DM(u))["xf"]])
    block = step.mapaccum("block", n1)(xm)
    outer = ca.Function("blk", [xm], [block[:, -1], block]).mapaccum("traj", n2)
    X = np.asarray(outer(x0)[1]).T
    return np.vstack([x0, X])


# ----------------------------------------------------------------------------- signature


def test_signature_matches_casadi_integrator() -> None:
    """RKMK (both attitudes) and LGVI maps carry the casadi.integrator names (CasADi 3.8), so
    they swap with rk_integrator and CVODES by keyword."""
    maps = [
        rkmk_integrator("a", rigid_body_ode(J_DIAG, "rotation_matrix"), 0.1),
        rkmk_integrator("b", rigid_body_ode(J_DIAG, "quaternion"), 0.1, attitude="quaternion"),
        lgvi_rigid_body("c", J_DIAG, 0.1),
    ]
    for F in maps:
        assert tuple(F.name_in()) == INTEGRATOR_INPUTS
        assert tuple(F.name_out()) == INTEGRATOR_OUTPUTS
        assert F.is_a("SXFunction")
    assert rkmk_integrator("d", rigid_body_ode(J_DIAG, "quaternion"), None, 2, "quaternion")
    assert lgvi_rigid_body("e", J_DIAG, None).name_in()[-1] == "tf"


@pytest.mark.parametrize("method", list(RKMethod))
@pytest.mark.parametrize("attitude", ["rotation_matrix", "quaternion"])
def test_constant_rate_rotation_is_exact(method: RKMethod, attitude: str) -> None:
    """Spherical body (J = 5 I): Om is constant and R(T) = R0 exp(T Om^) (equations.md §1).
    Along theta = s Om, J_r(theta)^-1 Om = Om, so every RKMK tableau is exact to round-off,
    where RK4 on the matrix entries is not."""
    ode = rigid_body_ode(5.0 * np.eye(3), attitude)
    Om = np.array([0.8, -1.1, 0.4])
    T = 3.0
    x0 = x0_of(attitude, Om)
    F = rkmk_integrator("F", ode, T, n_steps=7, attitude=attitude, method=method)
    xf = np.asarray(F(x0=x0, u=np.zeros(3))["xf"]).ravel()
    exact = exp_so3(W0) @ exp_so3(T * Om)
    assert np.max(np.abs(rotations(xf[None, :], attitude)[0] - exact)) < 1e-14
    assert np.max(np.abs(xf[-3:] - Om)) < 1e-15


# ----------------------------------------------------------------------------- drift


@pytest.fixture(scope="module")
def drift() -> dict[str, dict[str, float]]:
    """10^5 steps of dt = 0.05 s (5000 s) of the torque-free body J = diag(10, 15, 20) kg m^2,
    Om0 = (0.3, -0.2, 0.5) rad/s, with five integrators; returns per integrator the max over
    the run of ||R^T R - I||_F (or ||q| - 1|), the relative energy error and the relative
    error of the inertial angular momentum R J Om."""
    dt, n1, n2 = 0.05, 250, 400
    zero = np.zeros(3)
    odeR = rigid_body_ode(J_DIAG, "rotation_matrix")
    odeq = rigid_body_ode(J_DIAG, "quaternion")
    runs = {
        "rkmk_R": (rkmk_integrator("F", odeR, dt), "rotation_matrix"),
        "rkmk_q": (rkmk_integrator("F", odeq, dt, attitude="quaternion"), "quaternion"),
        "rk4_R": (rk_integrator("F", odeR, dt), "rotation_matrix"),
        "rk4_q": (rk_integrator("F", odeq, dt), "quaternion"),
        "lgvi_R": (lgvi_rigid_body("F", J_DIAG, dt), "rotation_matrix"),
    }
    out: dict[str, dict[str, float]] = {}
    for key, (F, att) in runs.items():
        X = trajectory(F, x0_of(att), n1, n2, zero)
        assert X.shape[0] == n1 * n2 + 1
        if att == "rotation_matrix":
            R = rotations(X, att)
            RtR = np.einsum("nji,njk->nik", R, R)
            unit = np.max(np.linalg.norm(RtR - np.eye(3), axis=(1, 2)))
        else:
            unit = np.max(np.abs(np.linalg.norm(X[:, :4], axis=1) - 1.0))
            Xn = X.copy()
            Xn[:, :4] /= np.linalg.norm(X[:, :4], axis=1)[:, None]
            R = rotations(Xn, att)
        Om = X[:, -3:]
        E = 0.5 * np.einsum("ni,ij,nj->n", Om, J_DIAG, Om)
        H = np.einsum("nij,jk,nk->ni", R, J_DIAG, Om)
        out[key] = {
            "unit": float(unit),
            "energy": float(np.max(np.abs(E - E[0])) / E[0]),
            "momentum": float(np.max(np.linalg.norm(H - H[0], axis=1)) / np.linalg.norm(H[0])),
        }
    for key, m in out.items():
        print(f"{key}: unit {m['unit']:.2e}  dE/E {m['energy']:.2e}  dH/H {m['momentum']:.2e}")
    return out


def test_drift_rotation_matrix(drift: dict[str, dict[str, float]]) -> None:
    """The issue's drift test (Munthe-Kaas 1998; Iserles et al. 2000, sec. 1): over 10^5
    steps RKMK keeps max ||R^T R - I||_F at round-off (measured 7.1e-14) while RK4 on the 9
    entries of R drifts (measured 1.7e-6, > 10^7 x larger). At dt = 0.01 s the same run gives
    1.0e-13 vs 1.1e-10."""
    assert drift["rkmk_R"]["unit"] < 1e-11
    assert drift["rk4_R"]["unit"] > 1e4 * drift["rkmk_R"]["unit"]
    assert drift["rk4_R"]["unit"] > 1e-7


def test_drift_quaternion(drift: dict[str, dict[str, float]]) -> None:
    """Quaternion RKMK (q_{n+1} = q_n ⊗ quat_exp(theta)) keeps ||q| - 1| at round-off
    (measured 3.2e-14) while RK4 on the unnormalised quaternion drifts (measured 9.5e-9; at
    dt = 0.01 s: 2.4e-14 vs 6.4e-13)."""
    assert drift["rkmk_q"]["unit"] < 1e-12
    assert drift["rk4_q"]["unit"] > 1e4 * drift["rkmk_q"]["unit"]


def test_drift_energy_and_momentum(drift: dict[str, dict[str, float]]) -> None:
    """Energy / momentum over the same 10^5 steps. For the free body Om' does not depend on
    R, so RKMK and RK4 integrate Om identically: same energy error (measured 3.3e-9) and a
    momentum error of the RK4 truncation (2.3e-9 RKMK). The LGVI (Lee, Leok, McClamroch
    2005) conserves R J Om to round-off (measured 2.6e-12) and, symplectic, keeps the
    energy error bounded (5.1e-12) with orthogonality at round-off (1.2e-13)."""
    assert drift["rkmk_R"]["energy"] == pytest.approx(drift["rk4_R"]["energy"], rel=1e-3)
    assert drift["rkmk_R"]["energy"] < 1e-7
    assert drift["rkmk_R"]["momentum"] < 1e-7
    assert drift["lgvi_R"]["momentum"] < 1e-10
    assert drift["lgvi_R"]["energy"] < 1e-9
    assert drift["lgvi_R"]["unit"] < 1e-11
    assert drift["lgvi_R"]["momentum"] < 1e-2 * drift["rkmk_R"]["momentum"]


# ----------------------------------------------------------------------------- order


@pytest.fixture(scope="module")
def reference() -> tuple[np.ndarray, np.ndarray]:
    """CVODES reference (tol 1e-13) at T = 4 s for the body under a constant torque."""
    ode = rigid_body_ode(J_DIAG, "rotation_matrix")
    G = cvodes_integrator("G", ode, 4.0, abstol=1e-13, reltol=1e-13)
    xf = np.asarray(G(x0=x0_of("rotation_matrix", 3 * OM0), u=TAU)["xf"]).ravel()
    return rotations(xf[None, :], "rotation_matrix")[0], xf[-3:]


def _error(xf: np.ndarray, attitude: str, ref: tuple[np.ndarray, np.ndarray]) -> float:
    R = rotations(xf[None, :], attitude)[0]
    return float(np.linalg.norm(log_so3(ref[0].T @ R)) + np.linalg.norm(xf[-3:] - ref[1]))


@pytest.mark.parametrize("method", list(RKMethod))
@pytest.mark.parametrize("attitude", ["rotation_matrix", "quaternion"])
def test_rkmk_convergence_order(
    method: RKMethod, attitude: str, reference: tuple[np.ndarray, np.ndarray]
) -> None:
    """RKMK keeps the order p of its tableau on SO(3) x R^3 (Munthe-Kaas 1998, Thm 4.1):
    error |log(R_ref^T R)| + |Om - Om_ref| vs a CVODES reference (tol 1e-13) at T = 4 s,
    Om0 = (0.9, -0.6, 1.5) rad/s, tau = (0.4, -0.3, 0.2) N m, slope in log-log = p +- 0.2."""
    ode = rigid_body_ode(J_DIAG, attitude)
    x0 = x0_of(attitude, 3 * OM0)
    steps = np.array([40, 80, 160, 320])
    errs = []
    for n in steps:
        F = rkmk_integrator("F", ode, 4.0, int(n), attitude=attitude, method=method)
        errs.append(_error(np.asarray(F(x0=x0, u=TAU)["xf"]).ravel(), attitude, reference))
    slope = np.polyfit(np.log(4.0 / steps), np.log(errs), 1)[0]
    assert abs(slope - method.tableau.order) < 0.2, (slope, errs)


def test_lgvi_second_order(reference: tuple[np.ndarray, np.ndarray]) -> None:
    """The forced LGVI (Lee, Leok, McClamroch 2007, eqs. 21-23, constant moment) is second
    order: log-log slope 2 +- 0.2 against the CVODES reference."""
    steps = np.array([40, 80, 160, 320])
    errs = []
    x0 = x0_of("rotation_matrix", 3 * OM0)
    for n in steps:
        F = lgvi_rigid_body("F", J_DIAG, 4.0, int(n))
        errs.append(_error(np.asarray(F(x0=x0, u=TAU)["xf"]).ravel(), "rotation_matrix", reference))
    slope = np.polyfit(np.log(4.0 / steps), np.log(errs), 1)[0]
    assert abs(slope - 2.0) < 0.2, (slope, errs)


# ----------------------------------------------------------------------------- API


def test_quaternion_and_matrix_rkmk_agree() -> None:
    """The same RKMK scheme on the two representations gives the same rotation
    (quat_to_rot(q_n ⊗ quat_exp(theta)) = R_n exp(theta), equations.md §1) to round-off."""
    Fr = rkmk_integrator("Fr", rigid_body_ode(J_DIAG, "rotation_matrix"), 2.0, 20)
    Fq = rkmk_integrator("Fq", rigid_body_ode(J_DIAG, "quaternion"), 2.0, 20, "quaternion")
    xr = np.asarray(Fr(x0=x0_of("rotation_matrix", 3 * OM0), u=TAU)["xf"]).ravel()
    xq = np.asarray(Fq(x0=x0_of("quaternion", 3 * OM0), u=TAU)["xf"]).ravel()
    assert np.max(np.abs(rotations(xr[None], "rotation_matrix") - quat_to_rot(xq[:4]))) < 1e-13
    assert np.max(np.abs(xr[-3:] - xq[-3:])) < 1e-13


def test_attitude_block_inside_state_and_omega_override() -> None:
    """An attitude block at index 2 (attitude_at as int or slice) integrates like a CVODES
    reference (RK4-RKMK, 200 steps over 2 s: error < 1e-8), and an explicit omega(x, u, p)
    gives the same map as reading Om off the ODE; a norm-stabilising term k (1 - |q|^2) q
    in q' is ignored by the quaternion RKMK."""
    for att, na in (("rotation_matrix", 9), ("quaternion", 4)):
        ode = rigid_body_ode(J_DIAG, att, extra=True)
        x0 = np.concatenate([[0.5, -0.2], x0_of(att, 3 * OM0)])
        F = rkmk_integrator("F", ode, 2.0, 200, attitude=att, attitude_at=2)
        G = cvodes_integrator("G", ode, 2.0, abstol=1e-13, reltol=1e-13)
        xf = np.asarray(F(x0=x0, u=TAU)["xf"]).ravel()
        xg = np.asarray(G(x0=x0, u=TAU)["xf"]).ravel()
        assert np.max(np.abs(xf - xg)) < 1e-8
        x = ca.SX.sym("x", 2 + na + 3)
        om = ca.Function(
            "om", [x, ca.SX.sym("u", 3), ca.SX.sym("p", 0)], [x[-3:]], ["x", "u", "p"], ["Om"]
        )
        F2 = rkmk_integrator("F2", ode, 2.0, 200, att, slice(2, 2 + na), omega=om)
        assert np.max(np.abs(np.asarray(F2(x0=x0, u=TAU)["xf"]).ravel() - xf)) < 1e-13
    # norm-stabilisation term (as in dynamics.rigid_body's quaternion_norm_gain)
    xq = ca.SX.sym("x", 7)
    uq = ca.SX.sym("u", 3)
    base = rigid_body_ode(J_DIAG, "quaternion")(xq, uq, ca.SX(0, 1))
    q = xq[:4]
    stab = ca.vertcat(base[:4] + 3.0 * (1 - ca.dot(q, q)) * q, base[4:])
    ode_s = ca.Function("s", [xq, uq, ca.SX.sym("p", 0)], [stab], ["x", "u", "p"], ["xdot"])
    a = rkmk_integrator("a", ode_s, 1.0, 10, "quaternion")(x0=x0_of("quaternion"), u=TAU)
    b = rkmk_integrator("b", rigid_body_ode(J_DIAG, "quaternion"), 1.0, 10, "quaternion")(
        x0=x0_of("quaternion"), u=TAU
    )
    assert np.max(np.abs(np.asarray(a["xf"]) - np.asarray(b["xf"]))) < 1e-15


def test_symbolic_use_jacobian_and_free_time() -> None:
    """RKMK is usable symbolically: the SX Jacobian d xf / d (x0, u) matches the CVODES
    forward sensitivity (MX) to 1e-6 along every direction tangent to SO(3) x R^3 x R^3
    (dR = R0 e_i^, dOm, du). With omega given, the map is linear in R like the exact flow
    R(t) = R0 Phi(t), so the full 12 x 15 Jacobian matches too (the default reading of
    Om = vee(R^T R') also responds to non-orthogonal perturbations of R). It accepts MX
    arguments, and with tf=None d xf / d tf = f(xf) (flow property) to 1e-6."""
    ode = rigid_body_ode(J_DIAG, "rotation_matrix")
    x = ca.SX.sym("x", 12)
    om = ca.Function(
        "om", [x, ca.SX.sym("u", 3), ca.SX.sym("p", 0)], [x[9:]], ["x", "u", "p"], ["Om"]
    )
    F = rkmk_integrator("F", ode, 1.0, 50)
    F_om = rkmk_integrator("F", ode, 1.0, 50, omega=om)
    G = cvodes_integrator("G", ode, 1.0, abstol=1e-12, reltol=1e-12)
    x0 = x0_of("rotation_matrix", 3 * OM0)
    xs, us = ca.SX.sym("x", 12), ca.SX.sym("u", 3)
    zs = ca.vertcat(xs, us)
    Jrk = ca.Function("j", [zs], [ca.jacobian(F(x0=xs, u=us)["xf"], zs)])
    Jrk_om = ca.Function("j", [zs], [ca.jacobian(F_om(x0=xs, u=us)["xf"], zs)])
    xm, um = ca.MX.sym("x", 12), ca.MX.sym("u", 3)
    zm = ca.vertcat(xm, um)
    Jcv = ca.Function("j", [zm], [ca.jacobian(G(x0=xm, u=um)["xf"], zm)])
    z = np.concatenate([x0, TAU])
    R0 = exp_so3(W0)
    tangent = np.zeros((15, 9))
    for i in range(3):
        tangent[:9, i] = (R0 @ hat(np.eye(3)[i])).flatten(order="F")
    tangent[9:, 3:] = np.eye(6)
    A, B, C = (np.asarray(Jf(z)) for Jf in (Jrk, Jrk_om, Jcv))
    assert np.max(np.abs((A - C) @ tangent)) < 1e-6
    assert np.max(np.abs(B - C)) < 1e-6
    mx_val = ca.Function("f", [zm], [F(x0=xm, u=um)["xf"]])(z)
    assert np.max(np.abs(np.asarray(mx_val) - np.asarray(F(x0=x0, u=TAU)["xf"]))) < 1e-14

    Ff = rkmk_integrator("Ff", ode, None, 50)
    tf = ca.SX.sym("tf")
    xf = Ff(x0=x0, u=TAU, tf=tf)["xf"]
    d, x_end = ca.Function("d", [tf], [ca.jacobian(xf, tf), xf])(1.0)
    assert np.max(np.abs(np.asarray(d) - np.asarray(ode(x_end, TAU, ca.DM(0, 1))))) < 1e-6


def test_lgvi_free_body_momentum_per_step_and_validation() -> None:
    """Uncontrolled LGVI (u of size 0): one large step (h |Om| ~ 0.9) still conserves R J Om
    and |J Om| to round-off (Lee et al. 2005, Prop. 1), and bad arguments are rejected."""
    F = lgvi_rigid_body("F", J_DIAG, 0.5, controlled=False)
    assert F.size_in("u") == (0, 1)
    x0 = x0_of("rotation_matrix", 3 * OM0)
    xf = np.asarray(F(x0=x0)["xf"]).ravel()
    R0, Rf = rotations(np.vstack([x0, xf]), "rotation_matrix")
    H0, Hf = R0 @ J_DIAG @ x0[-3:], Rf @ J_DIAG @ xf[-3:]
    assert np.max(np.abs(Hf - H0)) < 1e-13
    with pytest.raises(ModelParameterError, match="not positive definite"):
        lgvi_rigid_body("F", np.diag([1.0, -1.0, 1.0]), 0.1)
    with pytest.raises(ModelParameterError, match="n_steps"):
        lgvi_rigid_body("F", J_DIAG, 0.1, newton_iterations=0)


def test_rkmk_validation() -> None:
    """Wrong attitude names, blocks that do not fit and malformed omega are rejected."""
    ode = rigid_body_ode(J_DIAG, "rotation_matrix")
    with pytest.raises(ModelParameterError, match="'rotation_matrix'.*'quaternion'"):
        rkmk_integrator("F", ode, 0.1, attitude="euler321")
    with pytest.raises(DimensionError, match="does not fit"):
        rkmk_integrator("F", ode, 0.1, attitude_at=4)
    with pytest.raises(DimensionError, match="9 contiguous entries"):
        rkmk_integrator("F", ode, 0.1, attitude_at=slice(0, 4))
    with pytest.raises(ModelParameterError, match="index of the first attitude entry"):
        rkmk_integrator("F", ode, 0.1, attitude_at=1.5)  # type: ignore[arg-type]
    x = ca.SX.sym("x", 12)
    bad = ca.Function(
        "om", [x, ca.SX.sym("u", 3), ca.SX.sym("p", 0)], [x[:2]], ["x", "u", "p"], ["Om"]
    )
    with pytest.raises(DimensionError, match="3x1 output"):
        rkmk_integrator("F", ode, 0.1, omega=bad)
    with pytest.raises(ModelParameterError, match="omega must be a casadi.Function"):
        rkmk_integrator("F", ode, 0.1, omega=lambda x, u, p: x)  # type: ignore[arg-type]


@pytest.mark.parametrize("attitude", ["rotation_matrix", "quaternion"])
def test_rkmk_on_rigid_body_6dof_model(attitude: str) -> None:
    """RKMK drives dynamics.rigid_body.RigidBody6DOF (thesis eqs. 1-6, full-body gravity with
    gravity-gradient moment, equations.md §3) through its ODE contract and state slices:
    600 steps of 1 s in LEO (mapaccum) agree with CVODES (tol 1e-12) to 1e-9 relative
    (measured 8e-11), keep the attitude on SO(3) to 1e-13 (measured 7e-15) and conserve the
    total energy to 1e-10 relative (measured 2e-12)."""
    from dynamics.gravity import GravityModel
    from dynamics.rigid_body import Attitude, RigidBody6DOF, RigidBodyParams

    model = RigidBody6DOF(
        RigidBodyParams(500.0, np.diag([40.0, 60.0, 80.0])),
        attitude=Attitude(attitude),
        gravity=GravityModel.FULL_BODY,
        controlled=False,
        disturbance=False,
    )
    att_key = "R" if attitude == "rotation_matrix" else "q_wxyz"
    r0 = 6778e3
    v0 = np.sqrt(3.986004418e14 / r0)
    x0 = model.state_from(
        b=[r0, 0.0, 0.0], R=exp_so3(W0), nu=exp_so3(W0).T @ [0.0, v0, 0.0], Om=0.01 * OM0
    )
    ode = model.ode()
    F = rkmk_integrator(
        "F", ode, 1.0, attitude=model.attitude, attitude_at=model.state_slices[att_key]
    )
    X = trajectory(F, x0, 30, 20, np.zeros(0))
    G = cvodes_integrator("G", ode, 600.0, abstol=1e-12, reltol=1e-12)
    xg = np.asarray(G(x0=x0)["xf"]).ravel()
    scale = np.abs(xg) + np.r_[np.full(3, r0), np.ones(model.nx - 3)]
    assert np.max(np.abs(X[-1] - xg) / scale) < 1e-9
    if attitude == "rotation_matrix":
        R = X[:, 3:12].reshape(-1, 3, 3).transpose(0, 2, 1)
        unit = np.max(np.linalg.norm(np.einsum("nji,njk->nik", R, R) - np.eye(3), axis=(1, 2)))
    else:
        unit = np.max(np.abs(np.linalg.norm(X[:, 3:7], axis=1) - 1.0))
    E = np.asarray(model.energy().map(X.shape[0])(X.T)[0]).ravel()
    assert unit < 1e-13
    assert np.max(np.abs(E - E[0])) / abs(E[0]) < 1e-10


def test_two_attitude_blocks_each_follow_their_exact_flow() -> None:
    """Several blocks (the product group SO(3) x SO(3), e.g. a chaser's and a target's
    quaternion): with constant body rates each block's exact flow is ``q0 (x) exp(w t)``,
    which RKMK reproduces to round-off whatever the step (the Lie-algebra ODE is
    ``theta' = J_r(theta)^-1 w`` with the solution ``theta = w t``: every stage is exact);
    the vector state between the blocks (a harmonic oscillator, RK4 order 4) and after them
    (constant) follow as for one block. Overlapping blocks are refused."""
    x = ca.SX.sym("x", 11)
    w1, w2 = ca.DM([0.3, -0.2, 0.5]), ca.DM([-0.1, 0.4, 0.2])
    xdot = ca.vertcat(quat_kinematics(x[0:4], w1), x[5], -x[4],
                      quat_kinematics(x[6:10], w2 + x[10]), 0.0)  # fmt: skip
    f = ca.Function("two", [x, ca.SX.sym("u", 0), ca.SX.sym("p", 0)], [xdot],
                    ["x", "u", "p"], ["xdot"])  # fmt: skip
    x0 = np.array([1.0, 0, 0, 0, 1.0, 0.0, 1.0, 0, 0, 0, 0.1])
    for steps in (3, 24):
        F = rkmk_integrator("two", f, 2.0, steps, "quaternion", (6, 0))
        xf = np.asarray(F(x0=x0)["xf"], dtype=float).reshape(-1)
        np.testing.assert_allclose(xf[0:4], np.asarray(quat_exp(w1 * 2.0)).reshape(-1),
                                   atol=1e-15)  # fmt: skip
        np.testing.assert_allclose(xf[6:10], np.asarray(quat_exp((w2 + 0.1) * 2.0)).reshape(-1),
                                   atol=1e-15)  # fmt: skip
        assert xf[10] == 0.1
    # RK4 on the oscillator: error ~ h^4 (3 -> 24 steps: 8^4 smaller)
    e3 = abs(np.asarray(rkmk_integrator("a", f, 2.0, 3, "quaternion", (0, 6))(x0=x0)["xf"])
             .reshape(-1)[4] - np.cos(2.0))  # fmt: skip
    e24 = abs(xf[4] - np.cos(2.0))
    assert 8.0**4 / 2 < e3 / e24 < 8.0**4 * 2
    with pytest.raises(DimensionError, match="overlap"):
        rkmk_integrator("bad", f, 1.0, 1, "quaternion", (0, 2))
