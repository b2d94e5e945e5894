"""Spacecraft with VSCMGs (thesis ch. 6, equations.md §7).

Physics checks of the model the Euler–Poincaré builder derives from the Lagrangian:
the mass matrix against an independent point-mass kinetic energy, Noether/energy/work
balances integrated with CVODES (abstol = reltol = 1e-12), the classical equations of
Schaub, Vadali & Junkins (1998) and of the reaction-wheel spacecraft, and the design
condition of thesis eqs. (79)-(86).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import casadi as ca
import numpy as np
import pytest
from propagation import truth

from dynamics.attitude import Attitude
from dynamics.errors import DimensionError, ModelParameterError, StateError
from dynamics.vscmg import Friction, VscmgMode, VscmgSpacecraft, VscmgUnit
from dynamics.vscmg_geometry import (
    PYRAMID_SKEW_ANGLE_RAD,
    orthogonal_wheels,
    pyramid_array,
    rooftop_array,
)

RNG = np.random.default_rng(7)
HUB_J = np.array([[12.0, 0.3, -0.2], [0.3, 14.0, 0.4], [-0.2, 0.4, 10.0]])


def _general_unit(**kw: object) -> VscmgUnit:
    """A unit with none of the classical simplifications: non-diagonal gimbal inertia,
    rotor offset ℓ ≠ 0 along the spin axis, gimbal away from the hub centre of mass."""
    g = np.array([0.2, -0.3, 0.9])
    g /= np.linalg.norm(g)
    b0 = np.cross(g, [1.0, 0.0, 0.0])
    b0 /= np.linalg.norm(b0)
    args: dict[str, object] = dict(
        gimbal_axis=g,
        spin_axis0=b0,
        gimbal_inertia=np.array([[0.012, 0.001, -0.0008], [0.001, 0.009, 0.0005],
                                 [-0.0008, 0.0005, 0.008]]),
        rotor_spin_inertia=0.02,
        rotor_transverse_inertia=0.012,
        gimbal_mass=1.5,
        rotor_mass=2.5,
        gimbal_position=np.array([0.25, -0.1, 0.3]),
        rotor_offset=0.04,
    )
    args.update(kw)
    return VscmgUnit(**args)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def single() -> VscmgSpacecraft:
    return VscmgSpacecraft(hub_mass=80.0, hub_inertia=HUB_J, units=(_general_unit(),))


@pytest.fixture(scope="module")
def pyramid() -> VscmgSpacecraft:
    units = pyramid_array(_general_unit(), mount_radius_m=0.3)
    return VscmgSpacecraft(hub_mass=80.0, hub_inertia=HUB_J, units=units)


# ----------------------------------------------------- independent point-mass kinetic energy
def _rodrigues(axis: np.ndarray, angle: ca.SX) -> ca.SX:
    K = ca.DM([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return ca.DM.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * ca.mtimes(K, K)


def _points(mass: float, inertia: np.ndarray) -> list[tuple[float, np.ndarray]]:
    """Six point masses with the body's mass, centre of mass and inertia: at ±a_i along the
    principal axes, (m/3) a_i² = tr(J)/2 − J_i (second moments S = tr(J)/2 I − J)."""
    Ji, Q = np.linalg.eigh(inertia)
    pts = []
    for i in range(3):
        a = np.sqrt(3.0 * max(np.trace(inertia) / 2 - Ji[i], 0.0) / mass)
        for s in (1.0, -1.0):
            pts.append((mass / 6.0, s * a * Q[:, i]))
    return pts


def _point_mass_kinetic_energy(sc: VscmgSpacecraft) -> tuple[ca.Function, int]:
    """T(Om, α, γ, α', γ') = Σ ½ m_k |v_k|² with v_k = Om × r_k + ∂r_k/∂α α' + ∂r_k/∂γ γ'
    (inertial velocity in body components): no angular velocities or inertia tensors of the
    parts are used. Gimbal frame R_gim = Rot(g, α) [g, β0, g × β0]; rotor frame
    R_gim exp(γ e2^) (thesis eqs. 27, 32), rotor inertia diag(I_t, I_s, I_t) in it."""
    n = sc.n
    om = ca.SX.sym("om", 3)
    al, ga = ca.SX.sym("al", n), ca.SX.sym("ga", n)
    ald, gad = ca.SX.sym("ald", n), ca.SX.sym("gad", n)
    qs, qd = ca.vertcat(al, ga), ca.vertcat(ald, gad)
    T = ca.SX(0)
    bodies: list[tuple[float, Any, Any, np.ndarray]] = [
        (sc.hub_mass, ca.DM.zeros(3), ca.DM.eye(3), sc.hub_inertia)
    ]
    for i, u in enumerate(sc.units):
        g, b0 = u.gimbal_axis, u.spin_axis0
        Rg = ca.mtimes(_rodrigues(g, al[i]), ca.DM(np.column_stack([g, b0, np.cross(g, b0)])))
        Rr = ca.mtimes(Rg, _rodrigues(np.array([0.0, 1.0, 0.0]), ga[i]))
        rho = ca.DM(u.gimbal_position)
        Jr = np.diag([u.rotor_transverse_inertia, u.rotor_spin_inertia,
                      u.rotor_transverse_inertia])
        bodies.append((u.gimbal_mass, rho, Rg, u.gimbal_inertia))
        bodies.append((u.rotor_mass, rho + u.rotor_offset * Rg[:, 1], Rr, Jr))
    for mass, c, Rb, J in bodies:
        for mk, d in _points(mass, J):
            r = c + ca.mtimes(Rb, ca.DM(d))
            v = ca.cross(om, r) + ca.jtimes(r, qs, qd)
            T += 0.5 * mk * ca.dot(v, v)
    vel = [om]
    for i in range(n):
        vel += [ald[i], gad[i]]
    H = ca.hessian(T, ca.vertcat(*vel))[0]
    return ca.Function("Tpm", [om, al, ga, ald, gad], [T, H]), n


@pytest.mark.parametrize("which", ["single", "pyramid"])
def test_mass_matrix_is_hessian_of_point_mass_energy(which: str, request: pytest.FixtureRequest)\
        -> None:
    """M(α) (thesis eqs. 78, 87) is symmetric positive definite, has no unit-to-unit blocks,
    and equals the Hessian in (Om, α'_i, γ'_i) of the kinetic energy of an equivalent
    point-mass model built here; that energy does not depend on the rotor angle γ."""
    sc: VscmgSpacecraft = request.getfixturevalue(which)
    Tpm, n = _point_mass_kinetic_energy(sc)
    for _ in range(4):
        al, ga = RNG.uniform(-np.pi, np.pi, n), RNG.uniform(-np.pi, np.pi, n)
        om, ald, gad = RNG.normal(size=3), RNG.normal(size=n), 50 * RNG.normal(size=n)
        M = np.array(sc.mass_matrix(al))
        assert M.shape == (3 + 2 * n, 3 + 2 * n)
        np.testing.assert_allclose(M, M.T, atol=0)
        assert np.linalg.eigvalsh(M)[0] > 0
        T_ref, H_ref = Tpm(om, al, ga, ald, gad)
        np.testing.assert_allclose(M, np.array(H_ref), rtol=1e-12, atol=1e-14)
        _, H_other = Tpm(om, al, ga + 1.0, ald, gad)
        np.testing.assert_allclose(np.array(H_other), np.array(H_ref), rtol=1e-12, atol=1e-14)
        x = sc.state(omega=om, alpha=al, alpha_dot=ald, gamma_dot=gad)
        assert abs(float(sc.kinetic_energy(x, sc.parameters())) - float(T_ref)) < 1e-11 * float(
            T_ref
        )
        for i in range(n):
            for j in range(n):
                if i != j:
                    assert np.all(M[3 + 2 * i : 5 + 2 * i, 3 + 2 * j : 5 + 2 * j] == 0)


def test_momentum_map_and_connection(pyramid: VscmgSpacecraft) -> None:
    """Π = K_T Om + 𝒜 P with K_T = M_ΩΩ − Bᵀ J_gr⁻¹ B, 𝒜 = Bᵀ J_gr⁻¹ (thesis eqs. 90-92),
    P the conjugate momenta p_α, p_γ of the units; K_T is the inertia felt at P = 0."""
    sc = pyramid
    for _ in range(3):
        al = RNG.uniform(-np.pi, np.pi, 4)
        x = sc.state(omega=RNG.normal(size=3), alpha=al, alpha_dot=RNG.normal(size=4),
                     gamma_dot=100 * RNG.normal(size=4))
        Pi, _, pa, pg = (np.array(a).ravel() for a in sc.momenta(x, sc.parameters()))
        KT, A = (np.array(a) for a in sc.momentum_map(al))
        P = np.column_stack([pa, pg]).ravel()  # (p_α1, p_γ1, …)
        om = x[sc.state_slice("omega")]
        np.testing.assert_allclose(KT @ om + A @ P, Pi, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(KT, KT.T, atol=1e-12)
        assert np.linalg.eigvalsh(KT)[0] > 0


# --------------------------------------------------------------- integrated conservation laws
def _run(
    sc: VscmgSpacecraft, x0: np.ndarray, t_end: float, torques: bool, n_out: int = 21
) -> dict[str, np.ndarray]:
    """Integrate with time-varying torques τ_g,i = a_i sin(w_i t + φ_i),
    τ_r,i = b_i cos(v_i t); the work W' = τ_gᵀ α' + τ_rᵀ γ' is integrated alongside."""
    n = sc.n
    x = ca.SX.sym("x", sc.nx)
    t = ca.SX.sym("t")
    W = ca.SX.sym("W")
    a = 0.02 * RNG.uniform(0.5, 1.0, n) if torques else np.zeros(n)
    b = 0.01 * RNG.uniform(0.5, 1.0, n) if torques else np.zeros(n)
    w, ph, v = RNG.uniform(1, 3, n), RNG.uniform(0, 6, n), RNG.uniform(0.5, 2, n)
    tg = ca.DM(a) * ca.sin(ca.DM(w) * t + ca.DM(ph))
    tr = ca.DM(b) * ca.cos(ca.DM(v) * t)
    parts = {"tau_gimbal": tg, "tau_rotor": tr}
    u = ca.vertcat(*[parts[name] for name, _ in sc.control_layout])
    xdot = sc.ode(x, u, sc.parameters())
    power = ca.SX(0)
    if sc.mode is not VscmgMode.REACTION_WHEEL:
        power += ca.dot(tg, x[sc.state_slice("alpha_dot")])
    if sc.mode is not VscmgMode.CONSTANT_SPEED_CMG:
        power += ca.dot(tr, x[sc.state_slice("gamma_dot")])
    # the state augmented with time and the work done, as an ode(x, u, p) without u and p
    z, u0, p0 = ca.vertcat(x, t, W), ca.SX.sym("u", 0), ca.SX.sym("p", 0)
    aug = ca.Function("aug", [z, u0, p0], [ca.vertcat(xdot, 1, power)], ["x", "u", "p"],
                      ["xdot"])
    grid = np.linspace(0.0, t_end, n_out)
    X = truth(aug, np.r_[x0, 0.0, 0.0], grid).T
    p = sc.parameters()
    out = {"X": X[: sc.nx], "W": X[-1]}
    mom = [sc.momenta(X[: sc.nx, k], p) for k in range(X.shape[1])]
    out["RPi"] = np.array([np.array(m[1]).ravel() for m in mom])
    out["p_gamma"] = np.array([np.array(m[3]).ravel() for m in mom])
    out["T"] = np.array([float(sc.kinetic_energy(X[: sc.nx, k], p)) for k in range(X.shape[1])])
    return out


def _x0(sc: VscmgSpacecraft) -> np.ndarray:
    q = RNG.normal(size=4)
    q /= np.linalg.norm(q)
    return sc.state(q_wxyz=q, omega=0.05 * RNG.normal(size=3),
                    alpha=RNG.uniform(-1, 1, sc.n), alpha_dot=0.2 * RNG.normal(size=sc.n),
                    gamma_dot=RNG.uniform(80, 120, sc.n))


@pytest.mark.parametrize("which", ["single", "pyramid"])
def test_inertial_momentum_and_work_balance_under_torques(
    which: str, request: pytest.FixtureRequest
) -> None:
    """Gimbal and rotor torques are internal: R Π stays constant (thesis §6.2.2, Noether for
    the SO(3) symmetry) while the energy changes by exactly their work,
    T(t) − T(0) = ∫ (τ_gᵀ α' + τ_rᵀ γ') dt (work as a quadrature). 5 s, CVODES 1e-12:
    |Δ(R Π)|/|Π| < 1e-8 (measured ≈ 1.3e-10 for n = 1, 1e-10 for the pyramid) and
    |ΔT − W|/T < 1e-10 (measured ≈ 4e-13); the work itself is ≈ 0.5 % of T."""
    sc: VscmgSpacecraft = request.getfixturevalue(which)
    r = _run(sc, _x0(sc), 5.0, torques=True)
    h0 = np.linalg.norm(r["RPi"][0])
    dPi = np.max(np.abs(r["RPi"] - r["RPi"][0])) / h0
    dW = np.max(np.abs(r["T"] - r["T"][0] - r["W"])) / r["T"][0]
    assert dPi < 1e-8, dPi
    assert dW < 1e-10, dW
    assert np.max(np.abs(r["W"])) > 1e-4 * r["T"][0]  # the torques did real work
    q = r["X"][:4]
    assert np.max(np.abs(np.linalg.norm(q, axis=0) - 1)) < 1e-9


def test_energy_and_rotor_momentum_conserved_without_torques(single: VscmgSpacecraft) -> None:
    """Zero internal torques, no friction: T constant (eq. 41) and, γ being cyclic, p_γ
    constant (eq. 65) although γ' itself varies (thesis §6.2.1). 10 s, CVODES 1e-12:
    < 1e-10 relative (measured ≈ 2e-12 in T, 5e-12 in p_γ)."""
    r = _run(single, _x0(single), 10.0, torques=False)
    assert np.max(np.abs(r["T"] - r["T"][0])) / r["T"][0] < 1e-10
    pg = r["p_gamma"][:, 0]
    assert np.max(np.abs(pg - pg[0])) / abs(pg[0]) < 1e-10
    gd = r["X"][single.state_slice("gamma_dot")][0]
    assert np.ptp(gd) > 1e-6  # the rotor rate relative to the hub does change


def test_rotor_momentum_conserved_under_gimbal_torque_only(pyramid: VscmgSpacecraft) -> None:
    """With τ_r = 0 (gimbal torques on), p_γ,i' = τ_r,i = 0 (eq. 68): every p_γ,i is
    constant; 5 s, CVODES 1e-12: < 1e-9 relative (measured ≈ 2.5e-13)."""
    sc = pyramid
    x = ca.SX.sym("x", sc.nx)
    t = ca.SX.sym("t")
    tg = 0.02 * ca.sin(ca.DM([1.0, 1.7, 2.3, 0.6]) * t)
    u = ca.vertcat(tg, ca.DM.zeros(4))
    dae = {"x": ca.vertcat(x, t), "ode": ca.vertcat(sc.ode(x, u, sc.parameters()), 1)}
    F = ca.integrator("F", "cvodes", dae, 0.0, [1.0, 2.5, 5.0],
                      {"abstol": 1e-12, "reltol": 1e-12})
    x0 = _x0(sc)
    X = np.array(F(x0=np.r_[x0, 0.0])["xf"])
    pg0 = np.array(sc.momenta(x0, sc.parameters())[3]).ravel()
    for k in range(X.shape[1]):
        pg = np.array(sc.momenta(X[: sc.nx, k], sc.parameters())[3]).ravel()
        assert np.max(np.abs(pg - pg0)) / np.max(np.abs(pg0)) < 1e-9


def test_friction_is_internal_and_dissipative() -> None:
    """Bearing friction (eq. 69) changes the internal motion only: R Π is conserved while
    the kinetic energy decreases monotonically. 5 s: |Δ(R Π)|/|Π| < 1e-8."""
    fr = Friction(gimbal_viscous=2e-3, gimbal_coulomb=1e-3, rotor_viscous=1e-5,
                  rotor_coulomb=1e-4, smoothing_rate=1e-2)
    sc = VscmgSpacecraft(hub_mass=80.0, hub_inertia=HUB_J, units=(_general_unit(),),
                         friction=fr)
    r = _run(sc, _x0(sc), 5.0, torques=False)
    assert np.max(np.abs(r["RPi"] - r["RPi"][0])) / np.linalg.norm(r["RPi"][0]) < 1e-8
    assert np.all(np.diff(r["T"]) < 0)


def test_rotation_matrix_attitude_conserves_inertial_momentum(single: VscmgSpacecraft) -> None:
    """Same model with R ∈ SO(3) in the state (R' = R Om^, thesis eq. 34): R Π conserved
    and R stays orthogonal to the integration tolerance (5 s: < 1e-8, < 1e-9)."""
    sc = dataclasses.replace(single, attitude=Attitude.ROTATION_MATRIX)
    x0q = _x0(single)
    R0 = np.array(single.system.rotation_matrix(x0q)).reshape(-1, order="F")
    x0 = np.r_[R0, x0q[4:]]
    r = _run(sc, x0, 5.0, torques=True, n_out=6)
    assert np.max(np.abs(r["RPi"] - r["RPi"][0])) / np.linalg.norm(r["RPi"][0]) < 1e-8
    R = r["X"][:9, -1].reshape(3, 3, order="F")
    assert np.max(np.abs(R.T @ R - np.eye(3))) < 1e-9


# ------------------------------------------------------------------- classical reductions
def _classical_rates(sc: VscmgSpacecraft, x: np.ndarray, tg: np.ndarray, tr: np.ndarray,
                     tau_ext: np.ndarray) -> np.ndarray:
    """Classical VSCMG equations (Schaub, Vadali & Junkins, J. Astronaut. Sci. 46(3), 1998;
    Schaub & Junkins, *Analytical Mechanics of Space Systems*, ch. 4), ℓ = 0 and gimbal
    inertia diagonal in the gimbal frame (g, s = β, t = g × β):

      J_s = I_Gs + I_s, J_t = I_Gt + I_t, J_g = I_Gg + I_t,  ω_s,t,g = s,t,gᵀ Om,
      h_i = J_s ω_s s + J_t ω_t t + J_g (ω_g + α') g + I_s γ' s,
      H = J_h Om + Σ h_i,  J_h = J_b + Σ (m_g + m_r) (|ρ|² 1 − ρ ρᵀ),
      [J_h + Σ (J_s s sᵀ + J_t t tᵀ + J_g g gᵀ)] Om' + Σ (J_g α'' g + I_s γ'' s)
          = −Om × H − Σ [(J_s − J_t) α' (ω_t s + ω_s t) + I_s γ' α' t] + τ_ext,
      J_g (gᵀ Om' + α'') = τ_g + (J_s − J_t) ω_s ω_t + I_s γ' ω_t,
      I_s (sᵀ Om' + γ'') = τ_r − I_s α' ω_t.

    Returns (Om', α'', γ'')."""
    n = sc.n
    om = x[sc.state_slice("omega")]
    al, ald = x[sc.state_slice("alpha")], x[sc.state_slice("alpha_dot")]
    gad = x[sc.state_slice("gamma_dot")]
    A = np.zeros((3 + 2 * n, 3 + 2 * n))
    rhs = np.zeros(3 + 2 * n)
    Jh = sc.hub_inertia.copy()
    H = np.zeros(3)
    body_rhs = tau_ext.astype(float).copy()
    for i, u in enumerate(sc.units):
        g, b0 = u.gimbal_axis, u.spin_axis0
        s = np.cos(al[i]) * b0 + np.sin(al[i]) * np.cross(g, b0)
        t = np.cross(g, s)
        rho = u.gimbal_position
        Jh = Jh + (u.gimbal_mass + u.rotor_mass) * (rho @ rho * np.eye(3) - np.outer(rho, rho))
        IGg, IGs, IGt = np.diag(u.gimbal_inertia)
        Is, It = u.rotor_spin_inertia, u.rotor_transverse_inertia
        Js, Jt, Jg = IGs + Is, IGt + It, IGg + It
        ws, wt, wg = s @ om, t @ om, g @ om
        H += Js * ws * s + Jt * wt * t + Jg * (wg + ald[i]) * g + Is * gad[i] * s
        A[:3, :3] += Js * np.outer(s, s) + Jt * np.outer(t, t) + Jg * np.outer(g, g)
        A[:3, 3 + i] = Jg * g
        A[:3, 3 + n + i] = Is * s
        body_rhs -= (Js - Jt) * ald[i] * (wt * s + ws * t) + Is * gad[i] * ald[i] * t
        A[3 + i, :3], A[3 + i, 3 + i] = Jg * g, Jg
        rhs[3 + i] = tg[i] + (Js - Jt) * ws * wt + Is * gad[i] * wt
        A[3 + n + i, :3], A[3 + n + i, 3 + n + i] = Is * s, Is
        rhs[3 + n + i] = tr[i] - Is * ald[i] * wt
    A[:3, :3] += Jh
    H += Jh @ om
    rhs[:3] = body_rhs - np.cross(om, H)
    return np.linalg.solve(A, rhs)


@pytest.mark.parametrize("symmetric_gimbal", [True, False])
def test_reduces_to_classical_vscmg_equations(symmetric_gimbal: bool) -> None:
    """ℓ = 0, gimbal inertia diagonal in (g, β, g×β) (and symmetric about g when
    ``symmetric_gimbal``): the model's Om', α'', γ'' equal the classical VSCMG equations of
    Schaub, Vadali & Junkins (1998) at random states, torques and external moments."""
    JG = np.diag([0.012, 0.009, 0.009]) if symmetric_gimbal else np.diag([0.012, 0.010, 0.007])
    base = _general_unit(gimbal_inertia=JG, rotor_offset=0.0)
    u2 = dataclasses.replace(base, gimbal_axis=np.array([1.0, 0.0, 0.0]),
                             spin_axis0=np.array([0.0, 0.6, 0.8]),
                             gimbal_position=np.array([-0.2, 0.1, 0.05]))
    sc = VscmgSpacecraft(hub_mass=80.0, hub_inertia=HUB_J, units=(base, u2))
    for _ in range(5):
        x = sc.state(omega=RNG.normal(size=3), alpha=RNG.uniform(-np.pi, np.pi, 2),
                     alpha_dot=RNG.normal(size=2), gamma_dot=200 * RNG.normal(size=2))
        tg, tr, te = RNG.normal(size=2), RNG.normal(size=2), RNG.normal(size=3)
        xd = np.array(sc.ode(x, np.r_[tg, tr], sc.parameters(tau_ext=te))).ravel()
        ref = _classical_rates(sc, x, tg, tr, te)
        model = np.r_[xd[sc.state_slice("omega")], xd[sc.state_slice("alpha_dot")],
                      xd[sc.state_slice("gamma_dot")]]
        np.testing.assert_allclose(model, ref, rtol=1e-10, atol=1e-10 * np.max(np.abs(ref)))


def test_reaction_wheel_mode_matches_textbook() -> None:
    """Gimbals locked (α ≡ 0): rigid body + wheels (Schaub & Junkins, *Analytical Mechanics
    of Space Systems*, §4.5; Hughes, *Spacecraft Attitude Dynamics*, ch. 7):

      J_tot = J_b + Σ [m_g ρ_g^ᵀρ_g^ + m_r ρ_r^ᵀρ_r^ + J_g(0) + J_r(0)],  ρ_r = ρ_g + ℓ a,
      (J_tot − Σ I_s a aᵀ) Om' = −Om × (J_tot Om + Σ I_s γ' a) − Σ a τ_r + τ_ext,
      γ'' = τ_r / I_s − aᵀ Om'."""
    template = _general_unit()
    units = orthogonal_wheels(template, mount_radius_m=0.4)
    sc = VscmgSpacecraft(hub_mass=80.0, hub_inertia=HUB_J, units=units,
                         mode=VscmgMode.REACTION_WHEEL)
    assert sc.state_layout == (("q_wxyz", 4), ("omega", 3), ("gamma_dot", 3))
    assert sc.mass_matrix(np.zeros(3)).shape == (9, 9)
    Jt = HUB_J.copy()
    for u in units:
        a = u.spin_axis0
        Rg = np.column_stack([u.gimbal_axis, a, np.cross(u.gimbal_axis, a)])
        Is, It = u.rotor_spin_inertia, u.rotor_transverse_inertia
        for m, r in ((u.gimbal_mass, u.gimbal_position),
                     (u.rotor_mass, u.gimbal_position + u.rotor_offset * a)):
            Jt += m * (r @ r * np.eye(3) - np.outer(r, r))
        Jt += Rg @ u.gimbal_inertia @ Rg.T + It * np.eye(3) + (Is - It) * np.outer(a, a)
    G = np.column_stack([u.spin_axis0 for u in units])
    Is = units[0].rotor_spin_inertia
    for _ in range(5):
        om, gd = RNG.normal(size=3), 300 * RNG.normal(size=3)
        tr, te = RNG.normal(size=3), RNG.normal(size=3)
        x = sc.state(omega=om, gamma_dot=gd)
        xd = np.array(sc.ode(x, tr, sc.parameters(tau_ext=te))).ravel()
        omd = np.linalg.solve(Jt - Is * G @ G.T,
                              -np.cross(om, Jt @ om + Is * G @ gd) - G @ tr + te)
        gdd = tr / Is - G.T @ omd
        np.testing.assert_allclose(xd[4:7], omd, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(xd[7:], gdd, rtol=1e-11, atol=1e-11)


def test_constant_speed_cmg_mode_is_the_vscmg_with_speed_loop(pyramid: VscmgSpacecraft) -> None:
    """Constant-speed SGCMG: holding γ' = Ω with the loop torque τ_r = dp_γ/dt (eq. 68) in the
    full VSCMG model gives γ'' = 0 and the same Om', α'' as the reduced mode; for ℓ = 0 the
    loop torque is the classical τ_r = I_s (βᵀ Om' + α' ω_t) (Schaub et al. 1998)."""
    cmg = dataclasses.replace(pyramid, mode=VscmgMode.CONSTANT_SPEED_CMG)
    assert cmg.control_layout == (("tau_gimbal", 4),)
    assert cmg.parameter_layout == (("tau_ext", 3), ("rotor_speed", 4))
    for _ in range(3):
        om, al, ald = RNG.normal(size=3), RNG.uniform(-3, 3, 4), RNG.normal(size=4)
        Om_r, tg, te = RNG.uniform(100, 200, 4), RNG.normal(size=4), RNG.normal(size=3)
        xc = cmg.state(omega=om, alpha=al, alpha_dot=ald)
        pc = cmg.parameters(tau_ext=te, rotor_speed=Om_r)
        xdc = np.array(cmg.ode(xc, tg, pc)).ravel()
        tr = np.array(cmg.rotor_loop_torque(xc, tg, pc)).ravel()
        xf = pyramid.state(omega=om, alpha=al, alpha_dot=ald, gamma_dot=Om_r)
        xdf = np.array(pyramid.ode(xf, np.r_[tg, tr], pyramid.parameters(tau_ext=te))).ravel()
        np.testing.assert_allclose(xdf[pyramid.state_slice("gamma_dot")], 0, atol=1e-9)
        np.testing.assert_allclose(xdf[:15], xdc, rtol=1e-10, atol=1e-10)
    # classical loop torque for ℓ = 0
    u0 = _general_unit(gimbal_inertia=np.diag([0.012, 0.009, 0.009]), rotor_offset=0.0)
    sc = VscmgSpacecraft(hub_mass=80.0, hub_inertia=HUB_J, units=(u0,),
                         mode=VscmgMode.CONSTANT_SPEED_CMG)
    x = sc.state(omega=RNG.normal(size=3), alpha=0.7, alpha_dot=0.3)
    p = sc.parameters(rotor_speed=150.0)
    xd = np.array(sc.ode(x, [0.1], p)).ravel()
    s = np.array(u0.spin_axis(0.7)).ravel()
    wt = np.cross(u0.gimbal_axis, s) @ x[4:7]
    tr_ref = u0.rotor_spin_inertia * (s @ xd[4:7] + 0.3 * wt)
    assert abs(float(sc.rotor_loop_torque(x, [0.1], p)) - tr_ref) < 1e-12


def test_constant_speed_cmg_energy_balance(pyramid: VscmgSpacecraft) -> None:
    """In CMG mode the speed loop also does work: T(t) − T(0) = ∫ (τ_gᵀ α' + τ_rᵀ Ω) dt with
    τ_r the loop torque, and R Π is conserved (internal torques). 4 s, CVODES 1e-12:
    |ΔT − W| < 1e-8 |W| (measured ≈ 3e-10 |W|), |Δ(R Π)|/|Π| < 1e-9 (measured ≈ 2e-11)."""
    cmg = dataclasses.replace(pyramid, mode=VscmgMode.CONSTANT_SPEED_CMG)
    Om_r = np.array([120.0, 110.0, 130.0, 100.0])
    p = cmg.parameters(rotor_speed=Om_r)
    x, t, W = ca.SX.sym("x", cmg.nx), ca.SX.sym("t"), ca.SX.sym("W")
    tg = 0.02 * ca.sin(ca.DM([1.0, 1.7, 2.3, 0.6]) * t)
    tr = cmg.rotor_loop_torque(x, tg, p)
    power = ca.dot(tg, x[cmg.state_slice("alpha_dot")]) + ca.dot(tr, ca.DM(Om_r))
    dae = {"x": ca.vertcat(x, t, W), "ode": ca.vertcat(cmg.ode(x, tg, p), 1, power)}
    F = ca.integrator("F", "cvodes", dae, 0.0, 4.0, {"abstol": 1e-12, "reltol": 1e-12})
    x0 = cmg.state(omega=[0.01, -0.02, 0.03], alpha=[0.1, -0.2, 0.3, 0.4])
    xf = np.array(F(x0=np.r_[x0, 0.0, 0.0])["xf"]).ravel()
    T0, T1 = float(cmg.kinetic_energy(x0, p)), float(cmg.kinetic_energy(xf[:-2], p))
    assert abs(T1 - T0 - xf[-1]) < 1e-8 * abs(xf[-1])  # measured ≈ 3e-10 of W
    assert abs(xf[-1]) > 1e-5 * T0
    h0 = np.array(cmg.momenta(x0, p)[1]).ravel()
    h1 = np.array(cmg.momenta(xf[:-2], p)[1]).ravel()
    assert np.max(np.abs(h1 - h0)) / np.linalg.norm(h0) < 1e-9


# ---------------------------------------------------------------------- design condition
def test_design_condition_null_space() -> None:
    """Thesis eqs. (79)-(86): with ℓ ≠ 0 and |ρ_g ⊥ g| large enough the rows of B(α) become
    dependent at the critical gimbal angles; the null vector κ of Bᵀ then gives unit rates
    that add no hub angular momentum (Π = Bᵀκ = 0 at Om = 0). The rotor component λ of κ
    (eq. 86) is non-zero iff m_r ℓ ρ_g·g ≠ J^G_βg, a condition on ρ_g."""
    JG = np.diag([0.01, 0.008, 0.008])
    g = np.array([0.0, 0.0, 1.0])
    for along_g, expect_86 in ((0.1, True), (0.0, False)):
        u = VscmgUnit(gimbal_axis=g, spin_axis0=np.array([1.0, 0.0, 0.0]), gimbal_inertia=JG,
                      rotor_spin_inertia=0.02, rotor_transverse_inertia=0.011, gimbal_mass=1.0,
                      rotor_mass=3.0, gimbal_position=np.array([0.24, -0.18, along_g]),
                      rotor_offset=0.1)
        sc = VscmgSpacecraft(hub_mass=50.0, hub_inertia=HUB_J, units=(u,))
        crit = u.critical_gimbal_angles()
        assert len(crit) == 2
        for a in crit:
            dc = sc.design_condition(0, a)
            assert dc.rows_dependent and dc.alignment < 1e-12
            assert dc.condition_86 is expect_86
            assert dc.null_vector is not None
            x = sc.state(alpha=a, alpha_dot=dc.null_vector[0], gamma_dot=dc.null_vector[1])
            Pi = np.array(sc.momenta(x, sc.parameters())[0]).ravel()
            assert np.linalg.norm(Pi) < 1e-14
            lam = u.spin_coupling()
            np.testing.assert_allclose(dc.null_vector, np.array([1, -lam]) / np.hypot(1, lam))
        off = sc.design_condition(0, crit[0] + 0.3)
        assert not off.rows_dependent and off.null_vector is None
    # classical CMG (ℓ = 0): the rows (J_g + J_r) g and I_s β are orthogonal, never dependent
    classical = _general_unit(gimbal_inertia=JG, rotor_offset=0.0)
    assert classical.critical_gimbal_angles() == ()
    sc = VscmgSpacecraft(hub_mass=50.0, hub_inertia=HUB_J, units=(classical,))
    assert abs(sc.design_condition(0, 0.4).alignment - 1.0) < 1e-12


# -------------------------------------------------------------------------- array geometry
def test_array_geometry() -> None:
    """Pyramid (Wie §7.7.2): gimbal axes at the skew angle from the pyramid axis z, spin axes
    cancelling at α = 0 (zero-momentum start); rooftop: two parallel pairs; wheels: e_x,y,z."""
    units = pyramid_array()
    for u in units:
        assert abs(u.gimbal_axis[2] - np.cos(PYRAMID_SKEW_ANGLE_RAD)) < 1e-15
    assert np.linalg.norm(sum(u.spin_axis0 for u in units)) < 1e-15
    assert np.isclose(np.rad2deg(PYRAMID_SKEW_ANGLE_RAD), 54.7356, atol=1e-4)
    roof = rooftop_array()
    np.testing.assert_allclose(roof[0].gimbal_axis, roof[1].gimbal_axis)
    np.testing.assert_allclose(roof[2].gimbal_axis, roof[3].gimbal_axis)
    assert abs(roof[0].gimbal_axis @ roof[2].gimbal_axis) < 1e-15  # 45° roof: orthogonal
    assert np.linalg.norm(sum(u.spin_axis0 for u in roof)) < 1e-15
    wheels = orthogonal_wheels()
    np.testing.assert_allclose(np.column_stack([u.spin_axis0 for u in wheels]), np.eye(3))
    with pytest.raises(ModelParameterError, match="skew_angle_rad = 54.74 rad"):
        pyramid_array(skew_angle_rad=54.74)


# ------------------------------------------------------------------------------ bad input
def test_unit_bad_inputs() -> None:
    """Each invalid unit parameter raises a named error that says what is wrong."""
    with pytest.raises(ModelParameterError, match="gimbal_axis .* has norm 1.1"):
        _general_unit(gimbal_axis=[0.0, 0.0, 1.1])
    with pytest.raises(ModelParameterError, match="not orthogonal to gimbal_axis"):
        _general_unit(gimbal_axis=[0.0, 0.0, 1.0], spin_axis0=[0.0, 0.6, 0.8])
    with pytest.raises(ModelParameterError, match="rotor_spin_inertia = 0.0 .*indefinite"):
        _general_unit(rotor_spin_inertia=0.0)
    with pytest.raises(ModelParameterError, match="rotor_spin_inertia = -0.02 .*indefinite"):
        _general_unit(rotor_spin_inertia=-0.02)
    with pytest.raises(ModelParameterError, match="rotor_transverse_inertia = -1"):
        _general_unit(rotor_transverse_inertia=-1)
    with pytest.raises(ModelParameterError, match=r"exceeds 2 \* rotor_transverse_inertia"):
        _general_unit(rotor_spin_inertia=0.05)
    with pytest.raises(ModelParameterError, match=r"gimbal_inertia = [\s\S]* not positive def"):
        _general_unit(gimbal_inertia=np.diag([0.01, -0.01, 0.01]))
    with pytest.raises(DimensionError, match=r"gimbal_inertia: expected a 3x3 matrix"):
        _general_unit(gimbal_inertia=np.eye(2))
    with pytest.raises(ModelParameterError, match="rotor_mass = -1"):
        _general_unit(rotor_mass=-1.0)
    with pytest.raises(DimensionError, match="gimbal_position: expected a vector of length 3"):
        _general_unit(gimbal_position=[0.0, 1.0])
    with pytest.raises(ModelParameterError, match="Friction.rotor_viscous = -0.1"):
        Friction(rotor_viscous=-0.1)


def test_spacecraft_bad_inputs(single: VscmgSpacecraft) -> None:
    """n = 0, a non-unit tuple, bad hub inertia, and mis-sized state/control/parameters."""
    with pytest.raises(DimensionError, match=r"units is empty: at least one .*n >= 1"):
        VscmgSpacecraft(hub_mass=10.0, hub_inertia=HUB_J, units=())
    with pytest.raises(DimensionError, match="wrap a single unit"):
        VscmgSpacecraft(hub_mass=10.0, hub_inertia=HUB_J, units=_general_unit())  # type: ignore[arg-type]
    with pytest.raises(ModelParameterError, match="hub_inertia .* triangle inequality"):
        VscmgSpacecraft(hub_mass=10.0, hub_inertia=np.diag([1.0, 1.0, 3.0]),
                        units=(_general_unit(),))
    with pytest.raises(ModelParameterError, match="hub_mass = 0"):
        VscmgSpacecraft(hub_mass=0, hub_inertia=HUB_J, units=(_general_unit(),))
    with pytest.raises(DimensionError, match=r"state.alpha: expected a vector of length 1"):
        single.state(alpha=[0.1, 0.2])
    with pytest.raises(DimensionError, match=r"unknown entries \['rotor_speed'\]"):
        single.parameters(rotor_speed=100.0)
    with pytest.raises(DimensionError, match="control.tau_rotor: expected a vector of length 1"):
        single.control(tau_rotor=[1.0, 2.0])
    with pytest.raises(StateError, match="unit quaternion"):
        single.state(q_wxyz=[1.0, 1.0, 0.0, 0.0])
    with pytest.raises(ModelParameterError, match="include_rotor_angles is not available"):
        dataclasses.replace(single, mode=VscmgMode.CONSTANT_SPEED_CMG, include_rotor_angles=True)
    with pytest.raises(ModelParameterError, match="only in VscmgMode.CONSTANT_SPEED_CMG"):
        _ = single.rotor_loop_torque


def test_rotor_angles_optional_state(single: VscmgSpacecraft) -> None:
    """γ is cyclic (thesis eq. 65): keeping it in the state changes nothing but adds γ' as
    its rate."""
    sc = dataclasses.replace(single, include_rotor_angles=True)
    assert [k for k, _ in sc.state_layout] == ["q_wxyz", "omega", "alpha", "gamma",
                                                "alpha_dot", "gamma_dot"]
    x = sc.state(omega=[0.1, 0.2, 0.3], alpha=0.4, gamma=1.2, alpha_dot=0.5, gamma_dot=90.0)
    xd = np.array(sc.ode(x, [0.1, 0.01], sc.parameters())).ravel()
    x1 = single.state(omega=[0.1, 0.2, 0.3], alpha=0.4, alpha_dot=0.5, gamma_dot=90.0)
    xd1 = np.array(single.ode(x1, [0.1, 0.01], single.parameters())).ravel()
    assert xd[sc.state_slice("gamma")][0] == 90.0
    np.testing.assert_allclose(np.delete(xd, sc.state_slice("gamma")), xd1, rtol=1e-14)
