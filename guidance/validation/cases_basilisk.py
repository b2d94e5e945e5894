"""Cases that cross-check the project's models against Basilisk (needs ``bsk``).

Each builds one spacecraft identically on both sides (same mass, inertia, initial state,
``mu``, ``Re``, ``J2``), propagates it with the project's ``RigidBody6DOF`` (CVODES Adams,
reltol 1e-14) and with Basilisk (RK4 at a fine fixed step), and compares the recorded
states sample by sample after mapping Basilisk's conventions (``conventions.py``):

- ``conventions``: the mapping itself (DCMs, Euler parameters, MRP kinematics, gravity
  field and gravity-gradient torque at single states), no propagation;
- ``torque_free``: asymmetric tumbling body, no gravity (thesis eqs. 1-4, Euler's equations);
- ``gravity_gradient``: the same body on a LEO orbit, point-mass gravity + gravity-gradient
  torque (equations.md §3, ``full_body`` model);
- ``j2_orbit``: the chaser under two-body + J2 gravity over a few orbits.

Every Basilisk run is repeated at twice the step: RK4's global error is ``O(h^4)``, so the
Richardson estimate ``|x(2h) - x(h)| / 15`` of Basilisk's own integration error is reported
beside each difference (column "integrator estimate").
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from dynamics.gravity import (
    EARTH,
    GravityModel,
    full_body_force_moment,
    j2_acceleration,
    point_mass_acceleration,
)
from dynamics.hints import Arr
from dynamics.orbits import elements_to_cartesian, orbital_period
from dynamics.quaternion import quat_kinematics, quat_to_mrp, quat_to_rot
from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams
from guidance.validation.basilisk_sim import (
    BasiliskGravity,
    BasiliskRun,
    BasiliskSpacecraft,
    BasiliskTrajectory,
    basilisk_gravity_acceleration,
    basilisk_gravity_gradient_torque,
    run_basilisk,
)
from guidance.validation.conventions import attitude_error_angle, quat_from_sigma_bn
from guidance.validation.propagation import DEFAULT_ABSTOL, DEFAULT_RELTOL, propagate_adams
from guidance.validation.registry import (
    Case,
    CaseResult,
    Comparison,
    basilisk_comparisons,
    register,
)
from guidance.validation.setups import GG_INERTIA, LEO, TUMBLE_INERTIA, fmt_mat, fmt_vec

__all__ = [
    "case_conventions",
    "case_gravity_gradient",
    "case_j2_orbit",
    "case_torque_free",
    "rigid_body_differences",
]

_RUN_NOTE = (
    f"project: `RigidBody6DOF` (quaternion), CVODES Adams, reltol {DEFAULT_RELTOL:g}, "
    f"abstol {DEFAULT_ABSTOL:g}"
)


def rigid_body_differences(X: Arr, traj: BasiliskTrajectory) -> dict[str, Arr]:
    """Per-sample differences between project states ``X`` (N, 13) and a Basilisk run.

    Returns arrays of length N: ``attitude`` (angle of ``R_ours^T R_bsk`` [rad]), ``rate``
    (``|Om - omega_BN_B|`` [rad/s]), ``position`` (``|b - r_BN_N|`` [m]), ``velocity``
    (``|R nu - v_BN_N|`` [m/s]).
    """
    q_bsk = quat_from_sigma_bn(traj.sigma_BN)
    v_ours = np.array([np.asarray(quat_to_rot(x[3:7]), dtype=float) @ x[7:10] for x in X])
    return {
        "attitude": np.asarray(attitude_error_angle(X[:, 3:7], q_bsk), dtype=float),
        "rate": np.linalg.norm(X[:, 10:13] - traj.omega_BN_B, axis=1),
        "position": np.linalg.norm(X[:, 0:3] - traj.r_BN_N, axis=1),
        "velocity": np.linalg.norm(v_ours - traj.v_BN_N, axis=1),
    }


def _bsk_differences(a: BasiliskTrajectory, b: BasiliskTrajectory) -> dict[str, Arr]:
    qa = quat_from_sigma_bn(a.sigma_BN)
    qb = quat_from_sigma_bn(b.sigma_BN)
    return {
        "attitude": np.asarray(attitude_error_angle(qa, qb), dtype=float),
        "rate": np.linalg.norm(a.omega_BN_B - b.omega_BN_B, axis=1),
        "position": np.linalg.norm(a.r_BN_N - b.r_BN_N, axis=1),
        "velocity": np.linalg.norm(a.v_BN_N - b.v_BN_N, axis=1),
    }


_QUANTITIES = {
    "attitude": ("attitude error angle of R_ours^T R_bsk", "rad"),
    "rate": ("body rate |Om - omega_BN_B|", "rad/s"),
    "position": ("position |b - r_BN_N|", "m"),
    "velocity": ("inertial velocity |R nu - v_BN_N|", "m/s"),
}


def _ours(craft: BasiliskSpacecraft, gravity: GravityModel, t: Arr) -> tuple[RigidBody6DOF, Arr]:
    """Build the project's model of ``craft`` and propagate it on ``t``."""
    model = RigidBody6DOF(
        RigidBodyParams(craft.mass_kg, craft.inertia_kgm2, name="validation body"),
        gravity=gravity,
        central_body=craft.central_body,
        controlled=False,
        disturbance=False,
    )
    q0 = quat_from_sigma_bn(craft.sigma_BN)
    R0 = np.asarray(quat_to_rot(q0), dtype=float)
    x0 = model.state_from(craft.r_BN_N, q_wxyz=q0, nu=R0.T @ craft.v_BN_N, Om=craft.omega_BN_B)
    return model, propagate_adams(model.ode(), x0, t)


def _compare_run(
    craft: BasiliskSpacecraft,
    run: BasiliskRun,
    gravity: GravityModel,
    tolerances: dict[str, tuple[float, str]],
    effects: dict[str, Arr] | None = None,
) -> tuple[list[Comparison], Arr, BasiliskTrajectory]:
    """Run both sides (and Basilisk at 2h); one Comparison per entry of ``tolerances``."""
    traj = run_basilisk(craft, run)
    coarse = run_basilisk(craft, run.with_step(2.0 * run.step_s))
    _, X = _ours(craft, gravity, traj.t)
    diff = rigid_body_differences(X, traj)
    est = _bsk_differences(coarse, traj)
    out = basilisk_comparisons(traj.t, diff, est, tolerances, _QUANTITIES, effects)
    return out, X, traj


def _craft_setup(craft: BasiliskSpacecraft, run: BasiliskRun) -> list[str]:
    body = craft.central_body
    return [
        f"mass {craft.mass_kg:g} kg, inertia about the CM (body) {fmt_mat(craft.inertia_kgm2)}"
        " kg m^2",
        f"initial `r_BN_N` = {fmt_vec(craft.r_BN_N)} m, `v_BN_N` = {fmt_vec(craft.v_BN_N)} m/s",
        f"initial `sigma_BN` = {fmt_vec(craft.sigma_BN)}, `omega_BN_B` = "
        f"{fmt_vec(craft.omega_BN_B)} rad/s",
        f"gravity: {craft.gravity.value}"
        + (" + gravity-gradient torque" if craft.gravity_gradient else "")
        + (
            f" (mu = {body.mu:.10g} m^3/s^2, Re = {body.radius:.10g} m, J2 = {body.j2:.10g})"
            if craft.gravity is BasiliskGravity.J2
            else f" (mu = {body.mu:.10g} m^3/s^2)"
            if craft.gravity is BasiliskGravity.POINT_MASS
            else ""
        ),
        f"duration {run.stop_ns / 1e9:g} s, samples every {run.sample_s:g} s",
        f"Basilisk: `spacecraft.Spacecraft` hub, {run.integrator.name} at h = {run.step_s:g} s "
        f"(estimate from a second run at 2h)",
        _RUN_NOTE,
    ]


# --------------------------------------------------------------------------- conventions


def case_conventions(quick: bool = False) -> CaseResult:
    """The convention mapping on its own, against Basilisk's ``RigidBodyKinematics``.

    Random MRPs (inside and outside the unit ball) and random rates/positions; every check
    is exact up to round-off, so the tolerances are a few hundred ulps.
    """
    from Basilisk.utilities import RigidBodyKinematics as rbk

    rng = np.random.default_rng(20240613)
    n = 40 if quick else 200
    sig = rng.normal(size=(n, 3)) * rng.uniform(0.05, 1.6, size=(n, 1))
    q_ours = quat_from_sigma_bn(sig)
    dcm = max(
        float(np.max(np.abs(np.asarray(quat_to_rot(q), dtype=float) - np.asarray(rbk.MRP2C(s)).T)))
        for s, q in zip(sig, q_ours, strict=True)
    )
    ep = 0.0
    for s, q in zip(sig, q_ours, strict=True):
        beta = np.asarray(rbk.MRP2EP(s), dtype=float)
        ep = max(ep, float(min(np.max(np.abs(beta - q)), np.max(np.abs(beta + q)))))
    inv = 0.0
    for q in q_ours:
        R = np.asarray(quat_to_rot(q), dtype=float)
        s_bsk = np.asarray(rbk.C2MRP(R.T), dtype=float)
        inv = max(inv, float(np.max(np.abs(np.asarray(quat_to_mrp(q)).reshape(3) - s_bsk))))
    # MRP kinematics: d/dt quat_to_mrp(q(t)) with q' = q (x) (0, Om)/2 vs Basilisk's dMRP.
    qs = ca.SX.sym("q", 4)
    ws = ca.SX.sym("w", 3)
    sdot = ca.Function("sdot", [qs, ws], [ca.jtimes(quat_to_mrp(qs), qs, quat_kinematics(qs, ws))])
    kin = 0.0
    for q in q_ours[: max(10, n // 4)]:
        w = rng.normal(size=3) * 0.3
        s = np.asarray(quat_to_mrp(q), dtype=float).reshape(3)
        ours = np.asarray(sdot(q, w), dtype=float).reshape(3)
        kin = max(kin, float(np.max(np.abs(ours - np.asarray(rbk.dMRP(s, w))))) / np.linalg.norm(w))
    # Gravity field: Basilisk's computeField vs dynamics.gravity (relative to |a_J2|).
    pts = rng.normal(size=(n, 3))
    pts = pts / np.linalg.norm(pts, axis=1, keepdims=True)
    pts = pts * rng.uniform(EARTH.radius + 200e3, 4 * EARTH.radius, size=(n, 1))
    grav_j2 = grav_pm = 0.0
    for r in pts:
        a_pm = np.asarray(point_mass_acceleration(r, EARTH.mu), dtype=float).reshape(3)
        a_j2 = np.asarray(j2_acceleration(r, EARTH), dtype=float).reshape(3)
        b_j2 = basilisk_gravity_acceleration(r, BasiliskGravity.J2, EARTH)
        b_pm = basilisk_gravity_acceleration(r, BasiliskGravity.POINT_MASS, EARTH)
        grav_j2 = max(grav_j2, float(np.linalg.norm(b_j2 - a_pm - a_j2) / np.linalg.norm(a_j2)))
        grav_pm = max(grav_pm, float(np.linalg.norm(b_pm - a_pm) / np.linalg.norm(a_pm)))
    # Gravity-gradient torque at single states vs the moment of the full-body potential (AD).
    gg = 0.0
    for k in range(3 if quick else 8):
        craft = BasiliskSpacecraft(
            100.0,
            GG_INERTIA,
            r_BN_N=pts[k],
            v_BN_N=(0.0, 7000.0, 0.0),
            sigma_BN=sig[k] / max(1.0, float(np.linalg.norm(sig[k]))),
            gravity=BasiliskGravity.POINT_MASS,
            gravity_gradient=True,
        )
        tau = basilisk_gravity_gradient_torque(craft)
        R = np.asarray(quat_to_rot(quat_from_sigma_bn(craft.sigma_BN)), dtype=float)
        M = full_body_force_moment(craft.r_BN_N, R, 100.0, GG_INERTIA, EARTH.mu)[1]
        gg = max(gg, float(np.linalg.norm(np.asarray(M).reshape(3) - tau) / np.linalg.norm(tau)))
    rnd = "exact identity; tolerance = round-off (a few hundred ulps of entries <= 1)"
    comps = [
        Comparison("max |R(mrp_to_quat(s)) - MRP2C(s)^T| (entries)", "-", dcm, 1e-13, rnd),
        Comparison("max |MRP2EP(s) -+ mrp_to_quat(s)| (sign-free)", "-", ep, 1e-13, rnd),
        Comparison("max |quat_to_mrp(q) - C2MRP(R(q)^T)| (shadow set)", "-", inv, 1e-13, rnd),
        Comparison(
            "MRP rate: d/dt quat_to_mrp(q) (AD, q' = q (x) (0, Om)/2) vs dMRP(s, Om), per |Om|",
            "-",
            kin,
            1e-13,
            rnd,
        ),
        Comparison(
            "J2 field: |a_bsk - a_pm - a_J2| / |a_J2| (cBar20 = -J2/sqrt(5))",
            "-",
            grav_j2,
            1e-10,
            "same closed form in two algorithms (Pines recursion vs equations.md §3); the J2 "
            "part is 1e-3 of the total, so 1e-10 of it is 1e-13 of |a|: round-off",
        ),
        Comparison(
            "point-mass field |a_bsk - a_pm| / |a_pm|",
            "-",
            grav_pm,
            1e-13,
            rnd,
        ),
        Comparison(
            "GG torque: |M_g(AD of V) - gravityGradientTorque_B| / |M_g|",
            "-",
            gg,
            1e-12,
            "the project's moment is the AD derivative of the MacCullagh potential (split "
            "form without cancellation, dynamics.gravity), Basilisk's the closed form "
            "3 mu / r^5 r_B x (J r_B): equal in exact arithmetic, round-off ~1e-15",
        ),
    ]
    return CaseResult(
        name="conventions",
        title="Convention mapping (MRP / DCM / quaternion, rates, gravity, GG torque)",
        setup=[
            f"{n} random MRPs (|sigma| in 0.05..1.6, inside and outside the unit ball), "
            "Basilisk `RigidBodyKinematics` (MRP2C, MRP2EP, C2MRP, dMRP)",
            f"{n} random positions at 200 km .. 4 Re, Basilisk `SphericalHarmonicsGravityModel` "
            "(degree 2) and `PointMassGravityModel`, `computeField`",
            "gravity-gradient torque: one-step Basilisk runs with `GravityGradientEffector`, "
            "torque message at t = 0 vs `dynamics.gravity.full_body_force_moment`",
        ],
        comparisons=comps,
    ).finalize()


# --------------------------------------------------------------------------- dynamics


def case_torque_free(quick: bool = False) -> CaseResult:
    """Torque-free asymmetric tumbling body (Euler's equations), no gravity."""
    craft = BasiliskSpacecraft(
        mass_kg=100.0,
        inertia_kgm2=TUMBLE_INERTIA,
        r_BN_N=(100.0, -50.0, 20.0),
        v_BN_N=(0.1, 0.2, -0.1),
        sigma_BN=(0.1, 0.2, -0.3),
        omega_BN_B=(0.1, 0.3, -0.05),
    )
    run = BasiliskRun(duration_s=200.0 if quick else 600.0, step_s=0.01, sample_s=1.0)
    rk4 = (
        "Basilisk RK4 at h = 0.01 s, |Om| h = 3e-3: global error ~ T |Om| (|Om| h)^4 / 100 "
        "~ 1e-10 rad a priori (step-halving estimate in the table); the project side "
        "(Adams, reltol 1e-14, ~200 rad of rotation) ~1e-12; tolerance 1e-10 rad, and "
        "1e-10 rad/s for rates of 0.32 rad/s"
    )
    tol = {
        "attitude": (1e-10, rk4),
        "rate": (1e-10, rk4),
        "position": (
            1e-8,
            "b' = R nu (body-frame velocity rotating at 0.32 rad/s) accumulates the CVODES "
            "error of R nu over 600 s: ~1e-13 x 0.24 m/s x 600 s x 100 rad ~ 1e-9 m",
        ),
        "velocity": (1e-11, "|v| = 0.24 m/s: attitude tolerance times |v|"),
    }
    comps, _, _ = _compare_run(craft, run, GravityModel.NONE, tol)
    return CaseResult(
        name="torque_free",
        title="Torque-free tumbling rigid body (asymmetric inertia)",
        setup=_craft_setup(craft, run),
        comparisons=comps,
    ).finalize()


def _leo_state() -> tuple[Arr, Arr]:
    r, v = elements_to_cartesian(LEO, EARTH.mu)
    return r, v


def case_gravity_gradient(quick: bool = False) -> CaseResult:
    """Rigid body on a LEO orbit: point-mass gravity plus the gravity-gradient torque."""
    r0, v0 = _leo_state()
    period = orbital_period(LEO.a, EARTH.mu)
    craft = BasiliskSpacecraft(
        mass_kg=100.0,
        inertia_kgm2=GG_INERTIA,
        r_BN_N=r0,
        v_BN_N=v0,
        sigma_BN=(0.1, 0.2, -0.3),
        omega_BN_B=(0.001, -0.002, 0.0015),
        gravity=BasiliskGravity.POINT_MASS,
        gravity_gradient=True,
    )
    duration = 0.25 * period if quick else period
    run = BasiliskRun(duration_s=duration, step_s=0.1, sample_s=10.0)
    # Size of the effect under test: the same body without the GG torque (point mass).
    traj_t = run.sample_times
    _, X_gg = _ours(craft, GravityModel.FULL_BODY, traj_t)
    _, X_pm = _ours(craft, GravityModel.POINT_MASS, traj_t)
    effects = {
        "attitude": np.asarray(attitude_error_angle(X_gg[:, 3:7], X_pm[:, 3:7]), dtype=float),
        "rate": np.linalg.norm(X_gg[:, 10:13] - X_pm[:, 10:13], axis=1),
    }
    orbit = (
        "orbit radius 6.9e6 m: CVODES reltol 1e-14 accumulates ~1e-5 m per orbit (tolerance "
        "sweeps: x10 tighter tolerance, x3-10 smaller difference); Basilisk RK4 at h = 0.1 s "
        "(n h = 1e-4) is far below; the project's full-body force adds the second-order, "
        "attitude-dependent term (~4e-13 m/s^2, < 1e-5 m per orbit) that Basilisk's "
        "point-mass field omits; tolerance 1e-3 m and 1e-6 m/s (1.4e-10 relative)"
    )
    att = (
        "slow tumble (|Om| = 3e-3 rad/s), RK4 error negligible; both GG torques are the same "
        "closed form (conventions case: 1e-15 relative); the torque depends on the position "
        "direction only, whose 1e-5 m error is 1e-12 rad: tolerance 1e-10 rad, 1e-13 rad/s"
    )
    tol = {
        "attitude": (1e-10, att),
        "rate": (1e-13, att),
        "position": (1e-3, orbit),
        "velocity": (1e-6, orbit),
    }
    comps, _, _ = _compare_run(craft, run, GravityModel.FULL_BODY, tol, effects)
    return CaseResult(
        name="gravity_gradient",
        title="Rigid body in LEO with the gravity-gradient torque (point-mass orbit + GG)",
        setup=_craft_setup(craft, run)
        + [
            "project gravity `full_body` (MacCullagh potential; force and moment by AD); "
            "Basilisk point-mass `GravBodyData` + `GravityGradientEffector`",
            "effect column: the project's model without the GG torque (`point_mass`) vs with it",
        ],
        comparisons=comps,
    ).finalize()


def case_j2_orbit(quick: bool = False) -> CaseResult:
    """The chaser under two-body + J2 gravity over a few orbits."""
    r0, v0 = _leo_state()
    period = orbital_period(LEO.a, EARTH.mu)
    craft = BasiliskSpacecraft(
        mass_kg=150.0,
        inertia_kgm2=np.diag([12.0, 15.0, 18.0]),
        r_BN_N=r0,
        v_BN_N=v0,
        sigma_BN=(-0.2, 0.1, 0.4),
        omega_BN_B=(0.01, -0.02, 0.015),
        gravity=BasiliskGravity.J2,
    )
    n_orbits = 0.5 if quick else 3.0
    run = BasiliskRun(duration_s=n_orbits * period, step_s=0.5, sample_s=10.0)
    traj_t = run.sample_times
    _, X_j2 = _ours(craft, GravityModel.J2, traj_t)
    _, X_pm = _ours(craft, GravityModel.POINT_MASS, traj_t)
    effects = {
        "position": np.linalg.norm(X_j2[:, 0:3] - X_pm[:, 0:3], axis=1),
        "velocity": np.linalg.norm(
            np.array([np.asarray(quat_to_rot(a[3:7])) @ a[7:10] for a in X_j2])
            - np.array([np.asarray(quat_to_rot(a[3:7])) @ a[7:10] for a in X_pm]),
            axis=1,
        ),
    }
    orbit = (
        "3 orbits at 6.9e6 m: CVODES Adams at reltol 1e-14 gives ~5e-4 m (tolerance sweep: "
        "BDF at 1e-14 gave 1e-2 m), Basilisk RK4 at h = 0.5 s (n h = 5.5e-4) ~1e-7 m; the "
        "project integrates the body-frame velocity nu, which rotates with the 0.027 rad/s "
        "spin; tolerance 1e-2 m and 1e-5 m/s (1.5e-9 relative)"
    )
    spin = (
        "torque-free spin of 0.027 rad/s over 17000 s (460 rad): Basilisk RK4 at h = 0.5 s "
        "~1e-9 rad (step-halving estimate); tolerance 1e-8 rad, 1e-10 rad/s"
    )
    tol = {
        "position": (1e-2, orbit),
        "velocity": (1e-5, orbit),
        "attitude": (1e-8, spin),
        "rate": (1e-10, spin),
    }
    comps, _, _ = _compare_run(craft, run, GravityModel.J2, tol, effects)
    return CaseResult(
        name="j2_orbit",
        title="Chaser orbit under two-body + J2 gravity",
        setup=_craft_setup(craft, run)
        + [
            "project gravity `j2` (point mass + the closed-form J2 acceleration of "
            "equations.md §3); Basilisk degree-2 spherical harmonics with only cBar[2][0]",
            "effect column: the project's model without J2 (`point_mass`) vs with it",
        ],
        comparisons=comps,
    ).finalize()


_BSK = ("Basilisk",)
register(Case("conventions", "Convention mapping", case_conventions, _BSK, "basilisk"))
register(Case("torque_free", "Torque-free tumbling body", case_torque_free, _BSK, "basilisk"))
register(
    Case(
        "gravity_gradient", "LEO + gravity-gradient torque", case_gravity_gradient, _BSK, "basilisk"
    )
)
register(Case("j2_orbit", "Two-body + J2 orbit", case_j2_orbit, _BSK, "basilisk"))
