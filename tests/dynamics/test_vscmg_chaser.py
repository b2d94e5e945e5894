"""6-DOF chaser with a VSCMG cluster (dynamics.vscmg_chaser; equations.md §2, §3, §7).

Physics checks of the composition: translation against the rigid body of the total mass
(thesis eqs. 1, 3), Newton/Noether balances integrated with CVODES (Adams,
abstol = reltol = 1e-12) under internal torques and body-fixed thrust, coupled
orbit-attitude-gimbal conservation under the full-body potential of the composite, the
gravity terms against closed forms and finite differences, and an analytic spin-up.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
import pytest
from propagation import truth

from dynamics.attitude import Attitude
from dynamics.errors import DimensionError, ModelParameterError, StateError
from dynamics.gravity import EARTH, CentralBody, GravityModel
from dynamics.quaternion import quat_to_rot
from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams
from dynamics.vscmg import VscmgMode, VscmgSpacecraft, VscmgUnit
from dynamics.vscmg_chaser import VscmgChaser
from dynamics.vscmg_geometry import pyramid_array

HUB_J = np.array([[12.0, 0.3, -0.2], [0.3, 14.0, 0.4], [-0.2, 0.4, 10.0]])


def _unit(scale: float = 1.0, **kw: Any) -> VscmgUnit:
    """A unit whose composite inertia changes with α (I_s ≠ I_t, gimbal inertia with
    products of inertia); ``scale`` multiplies masses and inertias."""
    args: dict[str, Any] = dict(
        gimbal_axis=np.array([0.0, 0.0, 1.0]),
        spin_axis0=np.array([1.0, 0.0, 0.0]),
        gimbal_inertia=scale
        * np.array([[0.012, 0.001, -0.0008], [0.001, 0.009, 0.0005], [-0.0008, 0.0005, 0.008]]),
        rotor_spin_inertia=scale * 0.02,
        rotor_transverse_inertia=scale * 0.012,
        gimbal_mass=scale * 1.5,
        rotor_mass=scale * 2.5,
    )
    args.update(kw)
    return VscmgUnit(**args)


def _pyramid_chaser(**kw: Any) -> VscmgChaser:
    """Balanced pyramid (four equal units at ±0.3 m, ℓ = 0): system CM = hub CM."""
    sc = VscmgSpacecraft(
        hub_mass=80.0, hub_inertia=HUB_J, units=pyramid_array(_unit(), mount_radius_m=0.3)
    )
    return VscmgChaser(sc, **kw)


def _run(ode: ca.Function, x0: np.ndarray, grid: np.ndarray, U: np.ndarray) -> np.ndarray:
    """truth (CVODES Adams, 1e-12) with row k of U held on [t_k, t_k+1]; through the
    callable path (one integrator call per interval): a single multi-point CVODES call with
    discontinuous u fails or loses accuracy at 1e-12 (casadi/casadi#3189)."""

    def law(t: float, _x: np.ndarray) -> np.ndarray:
        return U[int(np.searchsorted(grid, t, side="right")) - 1]

    return truth(ode, x0, grid, u=law)


def _series(f: ca.Function, X: np.ndarray, p: np.ndarray, out: str) -> np.ndarray:
    res = f.map(X.shape[0])(x=X.T, p=np.tile(p.reshape(-1, 1), (1, X.shape[0])))
    return np.asarray(res[out]).T


def _drift(series: np.ndarray, scale: Any = None) -> float:
    s = float(np.linalg.norm(series[0])) if scale is None else float(scale)
    return float(np.max(np.linalg.norm(np.atleast_2d(series - series[0]), axis=-1)) / s)


def _augmented(ch: VscmgChaser) -> ca.Function:
    """ode plus the impulse I' = R phi_c, its moment L' = b × R phi_c about the origin and
    the work W' = τ_gᵀ α' + τ_rᵀ γ' + phi_c · nu of the controls (R from q/|q|)."""
    x, u, p = ca.SX.sym("x", ch.nx), ca.SX.sym("u", ch.nu), ca.SX.sym("p", ch.np)
    xa = ca.SX.sym("xa", 7)
    sl, cs = ch.state_slices, ch.control_slices
    q = x[sl["q_wxyz"]]
    R = quat_to_rot(q / ca.norm_2(q))
    phi = u[cs["phi_c"]]
    f = ca.mtimes(R, phi)
    W = (
        ca.dot(u[cs["tau_gimbal"]], x[sl["alpha_dot"]])
        + ca.dot(u[cs["tau_rotor"]], x[sl["gamma_dot"]])
        + ca.dot(phi, x[sl["nu"]])
    )
    rhs = ca.vertcat(ch.ode(x, u, p), f, ca.cross(x[sl["b"]], f), W)
    return ca.Function("ode", [ca.vertcat(x, xa), u, p], [rhs], ["x", "u", "p"], ["xdot"])


def _torques(
    rng: np.random.Generator, ch: VscmgChaser, n_int: int, gimbal: float, rotor: float
) -> np.ndarray:
    """Piecewise-constant random gimbal and rotor torques, one row per interval."""
    U = np.zeros((n_int, ch.nu))
    U[:, ch.control_slices["tau_gimbal"]] = gimbal * rng.uniform(-1, 1, (n_int, ch.n))
    U[:, ch.control_slices["tau_rotor"]] = rotor * rng.uniform(-1, 1, (n_int, ch.n))
    return U


# --------------------------------------------------------------------------- composition
def test_layout_composes_vscmg_and_rigid_body() -> None:
    """State = [b, attitude, nu, Om] + the VscmgSpacecraft internal blocks in its order,
    u = [phi_c] + its torques, p = [phi_d, tau_d] (+ rotor_speed), in every mode; without
    gravity the rotational part of the ODE is VscmgSpacecraft's (thesis eqs. 61–69) with
    tau_ext = tau_d, and nu' = nu × Om + (phi_c + phi_d)/M (thesis eq. 3)."""
    rng = np.random.default_rng(1)
    for mode in VscmgMode:
        sc = VscmgSpacecraft(hub_mass=80.0, hub_inertia=HUB_J, units=(_unit(),), mode=mode)
        ch = VscmgChaser(sc)
        assert ch.state_layout[:4] == (("b", 3), ("q_wxyz", 4), ("nu", 3), ("Om", 3))
        assert ch.state_layout[4:] == sc.state_layout[2:]
        assert ch.control_layout == (("phi_c", 3), *sc.control_layout)
        extra = (("rotor_speed", 1),) if mode is VscmgMode.CONSTANT_SPEED_CMG else ()
        assert ch.parameter_layout == (("phi_d", 3), ("tau_d", 3), *extra)
        assert ch.nx == sc.nx + 6 and ch.nu == sc.nu + 3
        kw = {k: rng.normal(size=s) for k, s in sc.state_layout[2:]}
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        Om, nu = rng.normal(size=3), rng.normal(size=3)
        x = ch.state(b=[1.0, 2.0, 3.0], nu=nu, Om=Om, q_wxyz=q, **kw)
        tq = {k: rng.normal(size=s) for k, s in sc.control_layout}
        phi, phi_d, tau_d = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        speed = {"rotor_speed": 300.0} if extra else {}
        xd = np.array(
            ch.ode(x, ch.control(phi_c=phi, **tq), ch.parameters(phi_d=phi_d, tau_d=tau_d, **speed))
        ).ravel()
        xv = sc.state(q_wxyz=q, omega=Om, **kw)
        xvd = np.array(sc.ode(xv, sc.control(**tq), sc.parameters(tau_ext=tau_d, **speed)))
        sl = ch.state_slices
        np.testing.assert_allclose(xd[sl["q_wxyz"]], xvd[:4].ravel(), rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(xd[sl["Om"].start :], xvd[4:].ravel(), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(
            xd[sl["nu"]], np.cross(nu, Om) + (phi + phi_d) / sc.total_mass, rtol=1e-13
        )
        Rq = np.array(quat_to_rot(q))
        np.testing.assert_allclose(xd[sl["b"]], Rq @ nu, rtol=1e-13)
        # the rotation-matrix chaser has the same rates and R' = R Om^
        scr = VscmgSpacecraft(
            hub_mass=80.0,
            hub_inertia=HUB_J,
            units=(_unit(),),
            mode=mode,
            attitude=Attitude.ROTATION_MATRIX,
        )
        chr_ = VscmgChaser(scr)
        xr = chr_.state(b=[1.0, 2.0, 3.0], nu=nu, Om=Om, q_wxyz=q, **kw)
        xdr = np.array(
            chr_.ode(
                xr,
                chr_.control(phi_c=phi, **tq),
                chr_.parameters(phi_d=phi_d, tau_d=tau_d, **speed),
            )
        ).ravel()
        slr = chr_.state_slices
        for name in ("b", "nu", "Om"):
            np.testing.assert_allclose(xdr[slr[name]], xd[sl[name]], rtol=1e-10, atol=1e-13)
        np.testing.assert_allclose(
            xdr[slr["Om"].stop :], xd[sl["Om"].stop :], rtol=1e-10, atol=1e-12
        )
        np.testing.assert_allclose(
            xdr[slr["R"]].reshape(3, 3, order="F"),
            Rq @ np.cross(Om, np.eye(3), axisb=0, axisc=0),
            atol=1e-13,
        )


@pytest.mark.parametrize("gravity", [GravityModel.NONE, GravityModel.POINT_MASS, GravityModel.J2])
def test_translation_with_fixed_attitude_matches_rigid_body(gravity: GravityModel) -> None:
    """Attitude held fixed (Om = 0, gimbals still, rotors storing momentum: an equilibrium
    of thesis eqs. 63–65): the centre of mass follows thesis eqs. 1, 3 of RigidBody6DOF with
    the total mass under the same piecewise-constant thrust history; without gravity it is
    the exact parabola of each interval, b = b_k + v_k h + ½ (R phi_k / M) h².

    Observed (CVODES Adams 1e-12, 1500 s, 15 thrust segments): in LEO |Δb| to the rigid
    body 4.9e-5 m point mass / 3.6e-5 m J2 (7e-12 / 5e-12 of |b|), |Δv| 7.5e-8 / 5.7e-8 m/s
    (1e-11 relative); without gravity 8e-12 (b) and 1e-11 (v) relative to the parabola;
    |Om| stays below 4e-11 rad/s, |Δq| below 6e-12 (round-off seeding the gimbal modes).
    Asserted 1e-10 relative, 1e-9 rad/s, 1e-10."""
    rng = np.random.default_rng(2)
    ch = _pyramid_chaser(gravity=gravity, disturbance=False)
    alpha0 = rng.uniform(-np.pi, np.pi, 4)
    q0 = np.array([0.8, 0.2, -0.4, 0.4]) / np.linalg.norm([0.8, 0.2, -0.4, 0.4])
    R0 = np.array(quat_to_rot(ca.DM(q0)))
    r = EARTH.radius + 600e3
    v0 = np.sqrt(EARTH.mu / r) * np.array([0.0, np.cos(0.7), np.sin(0.7)])
    b0 = np.array([r, 0.0, 0.0]) if gravity is not GravityModel.NONE else np.array([5, -3, 1.0])
    if gravity is GravityModel.NONE:
        v0 = np.array([0.2, -0.1, 0.05])
    x0 = ch.state(b=b0, v=v0, R=R0, alpha=alpha0, gamma_dot=[300.0, -200.0, 250.0, 100.0])
    n_int = 15
    grid = np.linspace(0.0, 1500.0, n_int + 1)
    U = np.zeros((n_int, ch.nu))
    U[:, :3] = 5.0 * rng.uniform(-1, 1, (n_int, 3))
    X = _run(ch.ode, x0, grid, U)
    sl = ch.state_slices
    assert np.max(np.abs(X[:, sl["Om"]])) < 1e-9
    np.testing.assert_allclose(
        X[:, sl["q_wxyz"]], np.tile(x0[sl["q_wxyz"]], (n_int + 1, 1)), atol=1e-10
    )
    M = ch.total_mass
    v_ch = np.array([ch.split(xk)["v"] for xk in X])
    if gravity is GravityModel.NONE:
        b, v = b0.copy(), v0.copy()
        for k in range(n_int):
            h = grid[k + 1] - grid[k]
            a = R0 @ U[k, :3] / M
            b, v = b + v * h + 0.5 * a * h**2, v + a * h
            assert np.linalg.norm(X[k + 1, sl["b"]] - b) < 1e-10 * np.linalg.norm(b)
            assert np.linalg.norm(v_ch[k + 1] - v) < 1e-10 * np.linalg.norm(v)
        return
    J_cm = np.array(ch.composite_inertia(alpha0)[0])
    rb = RigidBody6DOF(RigidBodyParams(M, J_cm), gravity=gravity, disturbance=False)
    xr0 = rb.state_from(b0, R=R0, nu=R0.T @ v0)
    Ur = np.hstack([U[:, :3], np.zeros((n_int, 3))])
    Xr = _run(rb.ode(), xr0, grid, Ur)
    vr = np.array([rb.unpack(xk).R @ rb.unpack(xk).nu for xk in Xr])
    assert np.max(np.linalg.norm(X[:, sl["b"]] - Xr[:, :3], axis=1)) < 1e-10 * r
    assert np.max(np.linalg.norm(v_ch - vr, axis=1)) < 1e-10 * np.linalg.norm(v0)
    # the thrust did move the orbit: the unforced rigid body ends far away
    X0 = truth(rb.ode(), xr0, grid)
    assert np.linalg.norm(X0[-1, :3] - Xr[-1, :3]) > 100.0


def test_free_chaser_momentum_balances_under_internal_torques_and_thrust() -> None:
    """No gravity, no disturbance: under arbitrary gimbal and rotor torques (internal) the
    spin momentum R Π (thesis eqs. 63, 66) is conserved, also while the body-fixed thrust
    acts (through the centre of mass: no moment). Newton: M R nu − ∫ R phi_c dt and
    b × M R nu + R Π − ∫ b × R phi_c dt are constant, M R nu is constant while the
    thrusters are off; the energy changes by exactly the work of the controls.

    Observed (CVODES Adams 1e-12, 60 s, 30 segments, gimbal rates up to 1.2 rad/s, rotors
    ~400 rad/s): relative drift of R Π 2.3e-11, of M R nu − I 2.6e-13, of H − L 1.0e-12,
    of M R nu while coasting 6e-14; |E − W − E0| 4.6e-12 of max |W| (47 J). Asserted 5e-10
    (E − W: 1e-9)."""
    rng = np.random.default_rng(3)
    ch = _pyramid_chaser(disturbance=False)
    x0 = ch.state(
        b=[10.0, -4.0, 2.0],
        nu=[0.3, -0.1, 0.2],
        Om=[0.02, -0.03, 0.01],
        q_wxyz=np.array([0.9, 0.1, -0.3, 0.3]) / np.linalg.norm([0.9, 0.1, -0.3, 0.3]),
        alpha=rng.uniform(-1, 1, 4),
        alpha_dot=rng.uniform(-0.5, 0.5, 4),
        gamma_dot=[400.0, -380.0, 410.0, -390.0],
    )
    n_int = 30
    grid = np.linspace(0.0, 60.0, n_int + 1)
    U = _torques(rng, ch, n_int, gimbal=0.01, rotor=0.02)
    U[: n_int // 2, :3] = 20.0 * rng.uniform(-1, 1, (n_int // 2, 3))  # thrust, then coast
    Xa = _run(_augmented(ch), np.r_[x0, np.zeros(7)], grid, U)
    X, I, L, W = Xa[:, : ch.nx], Xa[:, ch.nx : ch.nx + 3], Xa[:, -4:-1], Xa[:, -1]
    p = ch.parameters()
    lin = _series(ch.momenta, X, p, "p_inertial")
    RPi = _series(ch.momenta, X, p, "Pi_inertial")
    H = _series(ch.momenta, X, p, "H_inertial")
    E = _series(ch.energy, X, p, "E").ravel()
    assert _drift(RPi) < 5e-10
    assert _drift(lin - I, np.linalg.norm(lin[0])) < 5e-10
    assert _drift(H - L, np.linalg.norm(H[0])) < 5e-10
    assert _drift(lin[n_int // 2 :], np.linalg.norm(lin[0])) < 5e-10
    assert np.max(np.abs(E - W - E[0])) < 1e-9 * np.max(np.abs(W))
    # the controls did something: momentum, attitude and gimbals moved
    assert np.linalg.norm(lin[-1] - lin[0]) > 0.5 * np.linalg.norm(lin[0])
    assert np.max(np.abs(X[:, ch.state_slices["alpha"]] - x0[ch.state_slices["alpha"]])) > 0.3
    Pi_b = _series(ch.momenta, X, p, "Pi_body")
    assert np.max(np.abs(Pi_b - Pi_b[0])) > 0.05 * np.linalg.norm(Pi_b[0])


# --------------------------------------------------------------------------- gravity
def _unit_body_chaser(units: tuple[VscmgUnit, ...]) -> VscmgChaser:
    """Non-dimensional (μ = 1, M ≈ 1, r ≈ 3, J ≈ 0.1–0.3) so that orbit, attitude and gimbals
    are strongly coupled (in LEO the spin–orbit exchange drowns in the round-off of b × M v)."""
    sc = VscmgSpacecraft(
        hub_mass=0.9,
        hub_inertia=np.array([[0.12, 0.02, 0.0], [0.02, 0.2, -0.01], [0.0, -0.01, 0.29]]),
        units=units,
    )
    return VscmgChaser(
        sc,
        gravity=GravityModel.FULL_BODY,
        central_body=CentralBody(mu=1.0, radius=0.1),
        disturbance=False,
    )


def _coupled_x0(ch: VscmgChaser) -> np.ndarray:
    q = np.array([0.8, 0.3, -0.4, 0.33])
    return ch.state(
        b=[3.0, 0.0, 0.0],
        v=[0.0, 0.55, 0.1],
        Om=[0.05, -0.1, 0.2],
        q_wxyz=q / np.linalg.norm(q),
        alpha=[0.3, -1.2, 2.0, 0.7],
        alpha_dot=[0.05, -0.02, 0.03, 0.0],
        gamma_dot=[2.0, -1.5, 1.0, 0.5],
    )


@pytest.mark.parametrize("balanced", [True, False])
def test_full_body_gravity_conservation(balanced: bool) -> None:
    """Point-mass gravity + gravity gradient of the composite (full-body potential with
    J_cm(α), equations.md §3): V is invariant under rotations about the centre, so
    H = b × M v + R Π is conserved under internal torques (Noether); with zero internal
    torques the energy ½ M|nu|² + T_vscmg + V(b, R, α) is conserved too — which needs the
    generalised force −∂V/∂α on the gimbals. Spin and orbital momentum are exchanged.
    The unbalanced variant (rotor offset ℓ ≠ 0, CM moving with α) checks that the model
    stays self-consistent where the composition is approximate (module docstring).

    Observed (CVODES Adams 1e-12, 40 time units ≈ 1.2 orbits), balanced / unbalanced:
    with internal torques H drifts 8.5e-12 / 1.5e-11 of |H|; without, H 3.8e-11 / 3.6e-11
    and E 7.6e-11 / 5.6e-11 relative; meanwhile R Π changes by 4.3e-2 of |H| and J_cm(α)
    by 2.1e-3 / 4.0e-3 of its norm. Asserted 1e-9."""
    rng = np.random.default_rng(4)
    template = _unit(scale=0.03) if balanced else _unit(scale=0.03, rotor_offset=0.03)
    ch = _unit_body_chaser(pyramid_array(template, mount_radius_m=0.1))
    assert ch.balanced is balanced
    x0 = _coupled_x0(ch)
    n_int = 20
    grid = np.linspace(0.0, 40.0, n_int + 1)
    p = ch.parameters()
    for torques in (True, False):
        U = _torques(rng, ch, n_int, 2e-4, 1e-4) if torques else np.zeros((n_int, ch.nu))
        X = _run(ch.ode, x0, grid, U)
        H = _series(ch.momenta, X, p, "H_inertial")
        RPi = _series(ch.momenta, X, p, "Pi_inertial")
        assert _drift(H) < 1e-9
        assert np.max(np.linalg.norm(RPi - RPi[0], axis=1)) > 1e-3 * np.linalg.norm(H[0])
        if not torques:
            E = _series(ch.energy, X, p, "E").ravel()
            assert np.max(np.abs(E - E[0])) < 1e-9 * abs(E[0])
            alpha = X[:, ch.state_slices["alpha"]]
            J = [np.array(ch.composite_inertia(a)[0]) for a in alpha]
            assert max(np.linalg.norm(Jk - J[0]) for Jk in J) > 1e-3 * np.linalg.norm(J[0])


def _independent_inertia(ch: VscmgChaser, alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """J about the system centre of mass from the parts (parallel-axis theorem): hub J_b at
    0, gimbal R_gim J^G R_gimᵀ at ρ_g, rotor I_t 1 + (I_s − I_t) β βᵀ at ρ_g + ℓ β."""
    sc = ch.spacecraft
    parts: list[tuple[float, np.ndarray, np.ndarray]] = [(sc.hub_mass, np.zeros(3), sc.hub_inertia)]
    for a, u in zip(alpha, sc.units, strict=True):
        g, b0 = u.gimbal_axis, u.spin_axis0
        beta = np.cos(a) * b0 + np.sin(a) * np.cross(g, b0)
        Rg = np.column_stack([g, beta, np.cross(g, beta)])
        parts.append((u.gimbal_mass, u.gimbal_position, Rg @ u.gimbal_inertia @ Rg.T))
        Jr = u.rotor_transverse_inertia * np.eye(3) + (
            u.rotor_spin_inertia - u.rotor_transverse_inertia
        ) * np.outer(beta, beta)
        parts.append((u.rotor_mass, u.gimbal_position + u.rotor_offset * beta, Jr))
    M = sum(m for m, _, _ in parts)
    c = sum((m * r for m, r, _ in parts), np.zeros(3)) / M
    J = sum(
        (Jk + m * ((r - c) @ (r - c) * np.eye(3) - np.outer(r - c, r - c)) for m, r, Jk in parts),
        np.zeros((3, 3)),
    )
    return J, c


def test_gravity_terms_of_the_composite() -> None:
    """J_cm(α) and c(α) equal the parallel-axis sum over hub, gimbals and rotors; the
    gravity-gradient moment equals the closed form (3μ/r³) e_b × (J_cm e_b) (equations.md §3);
    Q_alpha = −∂V/∂α and F_body = −Rᵀ ∂V/∂b match central finite differences of V (LEO,
    unbalanced units so that c ≠ 0). Observed: J_cm 4e-16, c 2e-15, M_g 4e-15, V 2e-16
    relative; Q_alpha 9e-11 (4th-order FD of the closed-form attitude term) and F_body 1e-9
    (central FD of V, h = 1 m) relative. Asserted 1e-13, 1e-12, 1e-9, 1e-15, 1e-8, 1e-8."""
    rng = np.random.default_rng(5)
    units = pyramid_array(_unit(rotor_offset=0.04), mount_radius_m=0.3)
    sc = VscmgSpacecraft(hub_mass=80.0, hub_inertia=HUB_J, units=units)
    ch = VscmgChaser(sc, gravity=GravityModel.FULL_BODY)
    assert not ch.balanced and ch.max_cm_offset_m > 0.0
    for _ in range(3):
        alpha = rng.uniform(-np.pi, np.pi, 4)
        J_cm, J_hub, c = (np.array(a) for a in ch.composite_inertia(alpha))
        J_ref, c_ref = _independent_inertia(ch, alpha)
        np.testing.assert_allclose(J_cm, J_ref, rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(c.ravel(), c_ref, rtol=1e-12, atol=1e-16)
        assert np.linalg.norm(c) <= ch.max_cm_offset_m
        assert np.linalg.norm(J_hub - J_cm) > 0.0
        R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        R *= np.linalg.det(R)
        b = (EARTH.radius + 500e3) * rng.normal(size=3) / np.sqrt(3.0)
        F, M_g, Q, V = (np.array(a).ravel() for a in ch.gravity_function(b, R, alpha))
        r = float(np.linalg.norm(b))
        e = R.T @ b / r
        M_ref = 3 * EARTH.mu / r**3 * np.cross(e, J_ref @ e)
        np.testing.assert_allclose(M_g, M_ref, rtol=1e-9, atol=1e-14 * np.linalg.norm(M_ref))

        def Vf(bb: np.ndarray, aa: np.ndarray, R: np.ndarray = R) -> float:
            return float(ch.gravity_function(bb, R, aa)[3])

        def W(aa: np.ndarray, r: float = r, e: np.ndarray = e) -> float:
            """Attitude part of V (equations.md §3) with J from the parts."""
            J = _independent_inertia(ch, aa)[0]
            return float(-EARTH.mu / (2 * r**3) * (np.trace(J) - 3 * e @ J @ e))

        M_tot = ch.total_mass
        assert abs(V - (-EARTH.mu * M_tot / r + W(alpha))) < 1e-15 * abs(V)
        h = 1e-3  # fourth-order central differences
        Q_fd = [
            -(
                8 * (W(alpha + h * ei) - W(alpha - h * ei))
                - (W(alpha + 2 * h * ei) - W(alpha - 2 * h * ei))
            )
            / (12 * h)
            for ei in np.eye(4)
        ]
        np.testing.assert_allclose(Q, Q_fd, rtol=1e-8, atol=1e-8 * np.max(np.abs(Q)))
        assert np.max(np.abs(Q)) > 0.0
        hb = 1.0
        g_fd = np.array(
            [(Vf(b + hb * ei, alpha) - Vf(b - hb * ei, alpha)) / (2 * hb) for ei in np.eye(3)]
        )
        np.testing.assert_allclose(F, -R.T @ g_fd, rtol=0, atol=1e-8 * np.linalg.norm(F))


# --------------------------------------------------------------------------- spin-up
def test_thrust_rotates_with_attitude_spun_up_by_vscmg() -> None:
    """One unit with spin axis z, gimbal axis x, symmetric hub: a constant rotor torque τ
    spins the hub about z (Π = 0 is conserved, p_γ = τ t, so Om_z = −τ t / J', J' = J_hub,zz
    + J^G_ββ: hub plus gimbal about the spin axis), ψ = −τ t²/(2J'); then, rotor torque
    off, the rate is constant and a thrust f e_x fixed in the body turns with it:
    v(t) = v1 + (f/(M ω)) [sin ψ − sin ψ1, cos ψ1 − cos ψ, 0] and b its integral.

    The gimbal is locked (REACTION_WHEEL mode of the same model): with a free gimbal the
    rotor momentum, anti-parallel to the hub rate, is an unstable equilibrium and the gimbal
    flips to α = π after ~45 s (observed in VSCMG mode) — physics, not a defect.
    Observed (CVODES Adams 1e-12, 20 s spin-up to 0.1 rad/s, 100 s = 1.6 turns of thrust):
    ψ to 5e-11 rad, v to 3e-11 m/s, b to 1.5e-9 m, Om_x,y stay 0 to 1e-26. Asserted 1e-9
    rad, 1e-9 m/s, 1e-8 m, 1e-12 rad/s."""
    unit = VscmgUnit(
        gimbal_axis=np.array([1.0, 0.0, 0.0]),
        spin_axis0=np.array([0.0, 0.0, 1.0]),
        gimbal_inertia=np.diag([0.012, 0.010, 0.009]),
        rotor_spin_inertia=0.02,
        rotor_transverse_inertia=0.012,
        gimbal_mass=1.5,
        rotor_mass=2.5,
    )
    Jh = np.diag([12.0, 14.0, 10.0])
    sc = VscmgSpacecraft(
        hub_mass=80.0, hub_inertia=Jh, units=(unit,), mode=VscmgMode.REACTION_WHEEL
    )
    ch = VscmgChaser(sc, disturbance=False)
    M, J_eff = ch.total_mass, Jh[2, 2] + unit.gimbal_inertia[1, 1]
    tau, t1, f = 0.05, 20.0, 3.0
    grid1 = np.linspace(0.0, t1, 11)
    grid2 = np.linspace(t1, 120.0, 26)
    b0, v0 = np.array([1.0, 2.0, -1.0]), np.array([0.1, 0.0, -0.05])
    x0 = ch.state(b=b0, v=v0)
    u1 = ch.control(tau_rotor=tau)
    X1 = truth(ch.ode, x0, grid1, u=u1)
    psi1_t = -tau * grid1**2 / (2 * J_eff)

    def psi(X: np.ndarray) -> np.ndarray:
        q = X[:, ch.state_slices["q_wxyz"]]
        return np.unwrap(2 * np.arctan2(q[:, 3], q[:, 0]))

    np.testing.assert_allclose(psi(X1), psi1_t, atol=1e-9)
    X2 = truth(ch.ode, X1[-1], grid2, u=ch.control(phi_c=[f, 0.0, 0.0]))
    w = -tau * t1 / J_eff
    ps1 = psi1_t[-1]
    s = grid2 - t1
    ps = ps1 + w * s
    np.testing.assert_allclose(psi(X2), ps, atol=1e-9)
    k = f / (M * w)
    b1 = b0 + v0 * t1
    v_ref = v0 + k * np.column_stack([np.sin(ps) - np.sin(ps1), np.cos(ps1) - np.cos(ps), 0 * s])
    b_ref = (
        b1
        + np.outer(s, v0)
        + k
        * np.column_stack(
            [
                -(np.cos(ps) - np.cos(ps1)) / w - np.sin(ps1) * s,
                -(np.sin(ps) - np.sin(ps1)) / w + np.cos(ps1) * s,
                0 * s,
            ]
        )
    )
    v_num = np.array([ch.split(xk)["v"] for xk in X2])
    np.testing.assert_allclose(v_num, v_ref, atol=1e-9)
    np.testing.assert_allclose(X2[:, ch.state_slices["b"]], b_ref, atol=1e-8)
    X = np.vstack([X1, X2])
    assert np.max(np.abs(X[:, ch.state_slices["Om"]][:, :2])) < 1e-12
    assert abs(w * (grid2[-1] - t1)) > 2 * np.pi  # more than one turn


# --------------------------------------------------------------------------- bad input
def test_bad_inputs_raise_named_errors() -> None:
    """Wrong types, sizes and names raise the project's errors naming the block."""
    ch = _pyramid_chaser()
    with pytest.raises(ModelParameterError, match="spacecraft must be a VscmgSpacecraft"):
        VscmgChaser(RigidBodyParams(10.0, [1.0, 1.0, 1.0]))  # type: ignore[arg-type]
    with pytest.raises(ModelParameterError, match="gravity = 'moon'"):
        VscmgChaser(ch.spacecraft, gravity="moon")  # type: ignore[arg-type]
    with pytest.raises(ModelParameterError, match="central_body"):
        VscmgChaser(ch.spacecraft, central_body=3.986e14)  # type: ignore[arg-type]
    with pytest.raises(DimensionError, match=r"state\.b: expected a vector of length 3"):
        ch.state(b=[1.0, 2.0])
    with pytest.raises(DimensionError, match=r"state\.nu"):
        ch.state(nu=np.zeros(4))
    with pytest.raises(DimensionError, match=r"alpha: expected a vector of length 4"):
        ch.state(alpha=np.zeros(3))
    with pytest.raises(DimensionError, match="the body rate is Om"):
        ch.state(omega=np.zeros(3))
    with pytest.raises(DimensionError, match="at most one of R"):
        ch.state(R=np.eye(3), q_wxyz=[1.0, 0, 0, 0])
    with pytest.raises(DimensionError, match="nu .body frame. or v"):
        ch.state(nu=np.zeros(3), v=np.zeros(3))
    with pytest.raises(StateError, match="unit quaternion"):
        ch.state(q_wxyz=[1.0, 1.0, 0.0, 0.0])
    with pytest.raises(StateError, match="not a rotation matrix"):
        ch.state(R=2 * np.eye(3))
    with pytest.raises(DimensionError, match=r"control\.phi_c"):
        ch.control(phi_c=[1.0, 2.0])
    with pytest.raises(DimensionError, match=r"tau_rotor: expected a vector of length 4"):
        ch.control(tau_rotor=np.zeros(3))
    with pytest.raises(DimensionError, match=r"unknown blocks \['tau_c'\]"):
        ch.control(tau_c=np.zeros(3))
    with pytest.raises(DimensionError, match=r"parameters\.tau_d"):
        ch.parameters(tau_d=np.zeros(2))
    quiet = _pyramid_chaser(disturbance=False)
    assert quiet.np == 0 and quiet.parameters().size == 0
    with pytest.raises(DimensionError, match="disturbance=False"):
        quiet.parameters(phi_d=np.zeros(3))
    with pytest.raises(DimensionError, match="x: expected a vector of length"):
        ch.split(np.zeros(ch.nx - 1))
    rw = VscmgChaser(
        VscmgSpacecraft(
            80.0,
            HUB_J,
            pyramid_array(),
            mode=VscmgMode.REACTION_WHEEL,
            attitude=Attitude.ROTATION_MATRIX,
        )
    )
    with pytest.raises(DimensionError, match=r"unknown blocks \['tau_gimbal'\].*reaction_wheel"):
        rw.control(tau_gimbal=np.zeros(4))
    with pytest.raises(DimensionError, match=r"unknown blocks \['alpha'\]"):
        rw.state(alpha=np.zeros(4))
    x = rw.state(q_wxyz=[0.0, 1.0, 0.0, 0.0])  # either attitude input is accepted
    np.testing.assert_allclose(rw.split(x)["R"], np.diag([1.0, -1.0, -1.0]), atol=1e-15)
