"""Properties every model's ``ode(x, u, p) -> xdot`` must have, written once, run over all.

Each property is one test parametrised over the table :data:`CASES` (every model of
``dynamics/`` with an ``ode``, in each of its attitude forms and modes): a new model gets
every check by adding one row.

1. Contract (equations.md §0): the Function takes ``x, u, p`` and returns ``xdot``, with the
   sizes its declared layouts (or ``state_names``/``control_names``) add up to.
2. Finite right-hand side on random valid states, controls and parameters (hypothesis
   draws the seeds; deterministic under ``CI``, see ``tests/conftest.py``).
3. Attitude manifolds are invariant: at ``|q| = 1``, ``d/dt |q|^2 = 2 q . q' = 0`` for
   ``q' = 1/2 q (x) (0, Om)``; at ``R in SO(3)``, ``d/dt (R^T R) = R'^T R + R^T R' = 0``
   for ``R' = R Om^`` (equations.md §1). Checked on the vector field itself, pointwise.
4. First integrals of the free flow (no input, no disturbance; the vehicle models without
   orbital gravity), integrated with CVODES (Adams, ``abstol = reltol = 1e-12``): energy
   (or the Jacobi integral of the relative-motion models), angular momentum and linear
   momentum where the physics conserves them, and the attitude constraint along the flow.
   Each invariant names its law.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from propagation import truth
from scipy.spatial.transform import Rotation

import dynamics
from dynamics.arpos import ArposModel, ArposParams, heading_rotation
from dynamics.attitude import Attitude
from dynamics.cw import ClohessyWiltshire
from dynamics.gravity import EARTH, GravityModel
from dynamics.lagrange import LagrangianSystem
from dynamics.layout import Layout
from dynamics.relative_nonlinear import CircularRelativeMotion, EllipticRelativeMotion
from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams, TumblingTarget
from dynamics.rigid_body_euler import EulerRigidBody
from dynamics.vscmg import VscmgMode, VscmgSpacecraft, VscmgUnit
from dynamics.vscmg_chaser import VscmgChaser
from dynamics.yamanaka_ankersen import YamanakaAnkersen

Arr = NDArray[np.float64]
Sampler = Callable[[np.random.Generator, int], Arr]

# ------------------------------------------------------------------------------ samplers


def normal(scale: float) -> Sampler:
    """Entries ``N(0, scale^2)``."""
    return lambda rng, n: scale * rng.normal(size=n)


def uniform(lo: float, hi: float) -> Sampler:
    """Entries uniform on ``[lo, hi)``."""
    return lambda rng, n: rng.uniform(lo, hi, n)


def unit_quaternion(rng: np.random.Generator, n: int) -> Arr:
    """Uniform on the unit sphere S^3 (a normalised Gaussian)."""
    q = rng.normal(size=n)
    return q / np.linalg.norm(q)


def rotation_matrix(rng: np.random.Generator, n: int) -> Arr:
    """Uniform on SO(3) (Haar), column-major ``vec(R)``."""
    del n
    return Rotation.random(random_state=rng).as_matrix().reshape(-1, order="F")


def euler321(rng: np.random.Generator, n: int) -> Arr:
    """Roll and yaw anywhere, pitch well inside (-90, 90) deg (away from gimbal lock)."""
    del n
    return np.array(
        [rng.uniform(-np.pi, np.pi), rng.uniform(-0.8, 0.8), rng.uniform(-np.pi, np.pi)]
    )


def orbit_position(radius_m: float) -> Sampler:
    """A point at ``radius_m`` [m] from the attracting centre, random direction."""
    return lambda rng, n: radius_m * unit_quaternion(rng, n)


#: How each named block is drawn unless a case overrides it (SI units).
BLOCKS: dict[str, Sampler] = {
    "q_wxyz": unit_quaternion,
    "q_g": unit_quaternion,
    "R": rotation_matrix,
    "Theta": euler321,
    "b": normal(10.0),
    "r": normal(10.0),
    "nu": normal(0.5),
    "v": normal(0.5),
    "Om": normal(0.3),
    "omega": normal(0.3),
    "Om_g": normal(0.3),
    "alpha": uniform(-np.pi, np.pi),
    "gamma": uniform(-np.pi, np.pi),
    "alpha_dot": normal(0.3),
    "gamma_dot": uniform(40.0, 60.0),
    "rotor_speed": uniform(40.0, 60.0),
    "psi": uniform(-np.pi, np.pi),
    "psi_dot": normal(0.3),
    "b_g": normal(1.0),
    "nu_g": normal(0.2),
}
#: Relative-motion states (LVLH, m and m/s) and the target's true anomaly [rad].
RELATIVE: dict[str, Sampler] = {
    **{c: normal(500.0) for c in ("x", "y", "z")},
    **{c: normal(0.5) for c in ("vx", "vy", "vz")},
    "nu": uniform(0.0, 2 * np.pi),
}
#: Inputs (controls and parameters) not named above: forces [N], torques [N m], ...
INPUT_SCALE = 0.5


def draw(layout: Layout, rng: np.random.Generator, blocks: dict[str, Sampler]) -> Arr:
    """Stack one random vector of ``layout``; unnamed blocks are inputs ``N(0, 0.5^2)``."""
    parts = [blocks.get(name, normal(INPUT_SCALE))(rng, size) for name, size in layout]
    return np.concatenate(parts) if parts else np.zeros(0)


# ------------------------------------------------------------------------------ invariants


def rows(f: ca.Function, X: Arr, p: Arr | None = None, out: str | None = None) -> Arr:
    """Output ``out`` (default the first) of ``f(x[, p])`` at every row of ``X``, one row per
    time, ``(N, size)``."""
    F = f.map(X.shape[0])
    args = {"x": X.T}
    if p is not None and "p" in f.name_in():
        args["p"] = np.tile(np.reshape(p, (-1, 1)), (1, X.shape[0]))
    res = F(**args)
    return np.asarray(res[out or f.name_out(0)], dtype=float).reshape(-1, X.shape[0]).T


@dataclass(frozen=True)
class Invariant:
    """A first integral of a case's free flow: ``value(model, X, p) -> (N, k)``."""

    name: str
    law: str
    value: Callable[[Any, Arr, Arr], Arr]


def function_output(method: str, out: str | None = None) -> Callable[[Any, Arr, Arr], Arr]:
    """The invariant is output ``out`` of the model's Function ``method`` (called when it is
    a method, as ``RigidBody6DOF.energy()``, or read when a cached property)."""

    def value(model: Any, X: Arr, p: Arr) -> Arr:
        f = getattr(model, method)
        f = f if isinstance(f, ca.Function) else f()
        return rows(f, X, p, out)

    return value


def block(name: str, scale: float = 1.0) -> Callable[[Any, Arr, Arr], Arr]:
    """The invariant is ``scale`` times a state block (e.g. ``m v`` for ``v``)."""
    return lambda model, X, p: scale * X[:, model.state_slice(name)]


def attitude_constraint(name: str) -> Invariant:
    """``|q|^2`` (unit sphere) or ``R^T R`` (orthogonality) of the state block ``name``."""
    if name == "R":

        def gram(model: Any, X: Arr, p: Arr) -> Arr:
            R = X[:, model.state_slice("R")].reshape(-1, 3, 3).transpose(0, 2, 1)  # column-major
            return np.einsum("nki,nkj->nij", R, R).reshape(-1, 9)

        return Invariant("R^T R", "R' = R Om^ keeps R in SO(3) (equations.md §1)", gram)
    return Invariant(
        f"|{name}|^2",
        "q' = 1/2 q (x) (0, Om) keeps |q| = 1 (equations.md §1)",
        lambda model, X, p: np.sum(X[:, model.state_slice(name)] ** 2, axis=1, keepdims=True),
    )


ENERGY_EULER = (
    "torque-free rigid body: T = 1/2 Om^T J Om + 1/2 m |v|^2 constant (Euler's equations)"
)
MOMENTUM_H = "no external moment or force: total angular momentum constant (Euler's second law)"
MOMENTUM_P = "no external force: linear momentum m v constant (Newton's first law)"


def cw_jacobi(model: ClohessyWiltshire, X: Arr, p: Arr) -> Arr:
    """``J = 1/2 |v|^2 - 3/2 n^2 x^2 + 1/2 n^2 z^2``: ``dJ/dt = v . (a - (3 n^2 x, 0, -n^2 z))
    = v . (2 n vy, -2 n vx, 0) = 0`` along ``x'' = 3n^2 x + 2n y', y'' = -2n x', z'' = -n^2 z``."""
    n = model.n
    v = X[:, 3:6]
    J = 0.5 * np.sum(v**2, axis=1) - 1.5 * n**2 * X[:, 0] ** 2 + 0.5 * n**2 * X[:, 2] ** 2
    return J[:, None]


def circular_jacobi(model: CircularRelativeMotion, X: Arr, p: Arr) -> Arr:
    """``J = 1/2 |rho'|^2 - mu / |R| - 1/2 n^2 (R_x^2 + R_y^2)``, ``R = (a + x, y, z)`` the
    chaser from the Earth's centre in the LVLH frame, which rotates uniformly at ``n`` about
    ``z``: the Jacobi integral of a particle in a uniformly rotating frame.

    Returned minus its value at the target (``-3/2 mu / a``), written without cancellation,
    so that the drift is measured against the relative motion and not against the orbit's
    own energy: ``J + 3/2 mu/a = 1/2 |rho'|^2 + (mu/a - mu/|R|) - 1/2 n^2 (2 a x + x^2 +
    y^2)`` with ``mu/a - mu/|R| = mu s / (a |R| (|R| + a))``, ``s = |R|^2 - a^2 = 2 a x +
    |rho|^2``."""
    a, n2 = model.a, model.n**2
    x, y = X[:, 0], X[:, 1]
    rho2 = np.sum(X[:, 0:3] ** 2, axis=1)
    R = np.sqrt((a + x) ** 2 + y**2 + X[:, 2] ** 2)
    well = model.mu * (2 * a * x + rho2) / (a * R * (R + a))
    J = 0.5 * np.sum(X[:, 3:6] ** 2, axis=1) + well - 0.5 * n2 * (2 * a * x + x**2 + y**2)
    return J[:, None]


def _chaser_inertial(model: EllipticRelativeMotion, X: Arr) -> tuple[Arr, Arr]:
    """Chaser position and inertial velocity from the Earth's centre, LVLH components:
    ``r = r_t e_x + rho``, ``v = r_t' e_x + rho' + nu' e_z x r``."""
    tm = model.target_motion().map(X.shape[0])(nu=X[:, 6])
    r_t, r_t_dot, nu_dot = (
        np.asarray(tm[k], dtype=float).ravel() for k in ("r_t", "r_t_dot", "nu_dot")
    )
    r = X[:, 0:3].copy()
    r[:, 0] += r_t
    w = np.zeros_like(r)
    w[:, 2] = nu_dot
    v = X[:, 3:6] + np.cross(w, r)
    v[:, 0] += r_t_dot
    return r, v


def elliptic_energy(model: EllipticRelativeMotion, X: Arr, p: Arr) -> Arr:
    """Two-body energy of the chaser ``|v|^2 / 2 - mu / |r|`` minus the target's
    ``-mu / (2 a)`` (the drift is measured against the difference of the two orbits)."""
    r, v = _chaser_inertial(model, X)
    E = 0.5 * np.sum(v**2, axis=1) - model.mu / np.linalg.norm(r, axis=1)
    return E[:, None] + model.mu / (2.0 * model.a)


def elliptic_angular_momentum(model: EllipticRelativeMotion, X: Arr, p: Arr) -> Arr:
    """Chaser angular momentum about the Earth's centre, ``|r x v|`` and its component along
    the target's orbit normal ``e_z`` (fixed in inertial space for a Keplerian target),
    each minus the target's ``sqrt(mu p)``."""
    r, v = _chaser_inertial(model, X)
    h = np.cross(r, v)
    return np.column_stack([np.linalg.norm(h, axis=1), h[:, 2]]) - np.sqrt(model.mu * model.p)


def arpos_lab_velocity(model: ArposModel, X: Arr, p: Arr) -> Arr:
    """Base velocity in the lab ``v_g = R_psi nu_g`` (thesis eq. 12)."""
    sl = model.state_slices
    return np.array(
        [np.asarray(heading_rotation(x[sl["psi"]][0]), dtype=float) @ x[sl["nu_g"]] for x in X]
    )


# ------------------------------------------------------------------------------ the models

J_ASYM = np.array([[10.0, 1.2, -0.8], [1.2, 20.0, 0.5], [-0.8, 0.5, 26.0]])
BODY = RigidBodyParams(mass_kg=150.0, inertia_kgm2=J_ASYM, name="chaser")
HUB_J = np.array([[12.0, 0.3, -0.2], [0.3, 14.0, 0.4], [-0.2, 0.4, 10.0]])
GIMBAL_J = np.array([[0.012, 0.001, -0.0008], [0.001, 0.009, 0.0005], [-0.0008, 0.0005, 0.008]])


def _units() -> tuple[VscmgUnit, ...]:
    """Two units with none of the classical simplifications (gimbal off the hub centre of
    mass, products of inertia, rotor offset along its spin axis)."""
    common: dict[str, Any] = dict(
        gimbal_inertia=GIMBAL_J,
        rotor_spin_inertia=0.02,
        rotor_transverse_inertia=0.012,
        gimbal_mass=1.5,
        rotor_mass=2.5,
    )
    return (
        VscmgUnit(
            np.array([0.0, 0.0, 1.0]),
            np.array([1.0, 0.0, 0.0]),
            gimbal_position=np.array([0.0, 0.2, 0.3]),
            rotor_offset=0.03,
            **common,
        ),
        VscmgUnit(
            np.array([1.0, 0.0, 0.0]),
            np.array([0.0, 1.0, 0.0]),
            gimbal_position=np.array([0.25, 0.0, -0.1]),
            **common,
        ),
    )


def vscmg(mode: VscmgMode, attitude: Attitude) -> VscmgSpacecraft:
    return VscmgSpacecraft(
        hub_mass=80.0, hub_inertia=HUB_J, units=_units(), mode=mode, attitude=attitude
    )


def _double_pendulum() -> LagrangianSystem:
    """Point masses 1.3 and 0.7 kg on rods of 0.9 and 0.6 m, angles from the vertical."""
    q, qd = ca.SX.sym("th", 2), ca.SX.sym("thd", 2)
    p1 = ca.vertcat(0.9 * ca.sin(q[0]), -0.9 * ca.cos(q[0]))
    p2 = p1 + ca.vertcat(0.6 * ca.sin(q[1]), -0.6 * ca.cos(q[1]))
    v1, v2 = ca.jtimes(p1, q, qd), ca.jtimes(p2, q, qd)
    T = 0.5 * 1.3 * ca.dot(v1, v1) + 0.5 * 0.7 * ca.dot(v2, v2)
    V = 9.81 * (1.3 * p1[1] + 0.7 * p2[1])
    return LagrangianSystem(q=q, qdot=qd, lagrangian=T - V, coordinate_names=("th1", "th2"))


ARPOS_J = np.array([[1.2, 0.05, -0.02], [0.05, 1.5, 0.03], [-0.02, 0.03, 1.8]])


@dataclass(frozen=True)
class Case:
    """One model configuration and what its free flow conserves.

    Attributes:
        name: test id.
        model: the model (anything with ``ode``).
        blocks: samplers overriding :data:`BLOCKS` for this model.
        invariants: first integrals of the flow with ``u = 0`` and ``p = free_p`` (empty:
            the configuration has gravity or an input that does work; checks 1-3 only).
        free_p: parameters of the free flow (default zeros).
        horizon_s: length of the conservation run [s].
    """

    name: str
    model: Any
    blocks: dict[str, Sampler] = field(default_factory=dict)
    invariants: tuple[Invariant, ...] = ()
    free_p: Callable[[Any, np.random.Generator], Arr] | None = None
    horizon_s: float = 10.0

    def ode(self) -> ca.Function:
        return _ode(self.name)

    def layouts(self) -> tuple[Layout, Layout, Layout]:
        """Declared ``(state, control, parameter)`` layouts; models that only name their
        entries (relative motion) declare one-entry blocks and no parameters."""
        m = self.model
        if hasattr(m, "state_layout"):
            if isinstance(m, LagrangianSystem):
                return m.state_layout, (("u", m.u.numel()),), (("p", m.p.numel()),)
            return m.state_layout, m.control_layout, m.parameter_layout
        return (tuple((s, 1) for s in m.state_names), tuple((c, 1) for c in m.control_names), ())

    def sample(self, rng: np.random.Generator) -> tuple[Arr, Arr, Arr]:
        """Random valid ``(x, u, p)``."""
        blocks = {**BLOCKS, **self.blocks}
        xs, us, ps = self.layouts()
        return draw(xs, rng, blocks), draw(us, rng, blocks), draw(ps, rng, blocks)

    def attitude_blocks(self) -> list[str]:
        return [name for name, _ in self.layouts()[0] if name in ("q_wxyz", "q_g", "R")]


RIGID_FREE = (
    Invariant("E", ENERGY_EULER, function_output("energy", "E")),
    Invariant("H_inertial", MOMENTUM_H, function_output("inertial_angular_momentum")),
    Invariant("p_inertial", MOMENTUM_P, function_output("linear_momentum_inertial")),
)
VSCMG_ENERGY = Invariant(
    "T",
    "no torques, no friction: the Lagrangian T is autonomous, its Jacobi integral is T "
    "(thesis eq. 41; Goldstein §2.7)",
    function_output("kinetic_energy"),
)
VSCMG_MOMENTUM = Invariant(
    "Pi_inertial",
    "gimbal and rotor torques are internal: R Pi is constant without external moment "
    "(thesis eq. 66)",
    function_output("momenta", "Pi_inertial"),
)
CHASER_FREE = (
    Invariant(
        "E",
        ENERGY_EULER + " with the units' kinetic energy (thesis eq. 41)",
        function_output("energy", "E"),
    ),
    Invariant("H_inertial", MOMENTUM_H, function_output("momenta", "H_inertial")),
    Invariant("p_inertial", MOMENTUM_P, function_output("momenta", "p_inertial")),
)
ARPOS_ENERGY = Invariant(
    "E",
    "frictionless bearing, no torque: E = 1/2 w^T J_b w - m_b g rho . Gamma constant "
    "(heavy-top energy, thesis eq. 11)",
    function_output("invariants", "E"),
)
ARPOS_FREE = (
    ARPOS_ENERGY,
    Invariant(
        "Pi_lab_z",
        "gravity and the bearing reaction have no moment about the vertical: e3 . Pi_lab "
        "constant (Lagrange top; thesis eq. 11)",
        lambda m, X, p: function_output("invariants", "Pi_lab")(m, X, p)[:, 2:3],
    ),
    Invariant(
        "psi_dot",
        "no yaw torque on the base: I_psi psi' constant (thesis eq. 13)",
        block("psi_dot"),
    ),
    Invariant(
        "v_g",
        "no planar force on the base: lab velocity constant (thesis eq. 12)",
        arpos_lab_velocity,
    ),
)
ORBIT = {"b": orbit_position(7.0e6), "nu": normal(7.5e3 / np.sqrt(3.0))}

CASES: list[Case] = [
    *(
        Case(
            f"rigid_body_{att.value}",
            RigidBody6DOF(BODY, attitude=att, disturbance=False),
            invariants=RIGID_FREE,
        )
        for att in (Attitude.QUATERNION, Attitude.ROTATION_MATRIX)
    ),
    Case(
        "rigid_body_full_body_j2",
        RigidBody6DOF(BODY, gravity=GravityModel.FULL_BODY_J2),
        blocks=ORBIT,
    ),
    Case("tumbling_target", TumblingTarget(BODY), invariants=RIGID_FREE),
    Case(
        "tumbling_target_point_mass",
        TumblingTarget(BODY, attitude=Attitude.ROTATION_MATRIX, gravity=GravityModel.POINT_MASS),
        blocks=ORBIT,
    ),
    Case(
        "euler_lecture",
        EulerRigidBody(BODY, gms=(), positions_m=()),
        blocks={"omega": normal(0.05)},
        invariants=(
            Invariant("E", ENERGY_EULER, function_output("energy", "E")),
            Invariant("H_inertial", MOMENTUM_H, function_output("inertial_angular_momentum")),
            Invariant("m v", MOMENTUM_P, block("v", BODY.mass_kg)),
        ),
    ),
    Case(
        "euler_lecture_earth_moon",
        EulerRigidBody(BODY, gms=(EARTH.mu, 4.9028e12), positions_m=None),
        blocks={
            "r": orbit_position(7.0e6),
            "v": normal(4.3e3),
            "r_1": normal(1e3),
            "r_2": orbit_position(3.844e8),
        },
    ),
    *(
        Case(
            f"vscmg_{mode.value}_{att.value}",
            vscmg(mode, att),
            invariants=(VSCMG_MOMENTUM,)
            if mode is VscmgMode.CONSTANT_SPEED_CMG
            else (VSCMG_ENERGY, VSCMG_MOMENTUM),
            free_p=(lambda m, rng: m.parameters(rotor_speed=rng.uniform(40.0, 60.0, m.n)))
            if mode is VscmgMode.CONSTANT_SPEED_CMG
            else None,
            horizon_s=5.0,
        )
        for mode, att in (
            (VscmgMode.VSCMG, Attitude.QUATERNION),
            (VscmgMode.VSCMG, Attitude.ROTATION_MATRIX),
            (VscmgMode.REACTION_WHEEL, Attitude.QUATERNION),
            (VscmgMode.CONSTANT_SPEED_CMG, Attitude.ROTATION_MATRIX),
        )
    ),
    Case(
        "vscmg_chaser_vscmg",
        VscmgChaser(vscmg(VscmgMode.VSCMG, Attitude.QUATERNION)),
        invariants=CHASER_FREE,
        horizon_s=5.0,
    ),
    Case(
        "vscmg_chaser_reaction_wheel",
        VscmgChaser(vscmg(VscmgMode.REACTION_WHEEL, Attitude.ROTATION_MATRIX)),
        invariants=CHASER_FREE,
        horizon_s=5.0,
    ),
    Case(
        "vscmg_chaser_full_body",
        VscmgChaser(vscmg(VscmgMode.VSCMG, Attitude.QUATERNION), gravity=GravityModel.FULL_BODY),
        blocks=ORBIT,
    ),
    Case(
        "arpos",
        ArposModel(
            ArposParams.from_cm_inertia(ARPOS_J, 20.0, np.array([0.003, -0.002, 0.012]), 50.0, 5.0)
        ),
        invariants=ARPOS_FREE,
    ),
    Case(
        "arpos_balanced",
        ArposModel(ArposParams.from_cm_inertia(ARPOS_J, 20.0, np.zeros(3), 50.0, 5.0)),
        invariants=(
            ARPOS_ENERGY,
            Invariant(
                "Pi_lab",
                "rho = 0: no gravity moment about the centre of support, all "
                "of Pi_lab constant (Euler top; thesis eq. 11)",
                function_output("invariants", "Pi_lab"),
            ),
        ),
    ),
    Case(
        "arpos_base_acceleration_disturbed",
        ArposModel(
            ArposParams.from_cm_inertia(ARPOS_J, 20.0, np.array([0.003, -0.002, 0.012]), 50.0, 5.0),
            base_acceleration_torque=True,
            disturbance=True,
        ),
    ),
    Case(
        "clohessy_wiltshire",
        ClohessyWiltshire.from_radius(7.0e6),
        blocks=RELATIVE,
        invariants=(Invariant("J", "Jacobi integral of Hill's equations (Hill 1878)", cw_jacobi),),
        horizon_s=3000.0,
    ),
    Case(
        "relative_circular",
        CircularRelativeMotion(a=7.0e6),
        blocks=RELATIVE,
        invariants=(
            Invariant(
                "J",
                "Jacobi integral in the uniformly rotating LVLH frame "
                "(Szebehely, Theory of Orbits, 1967)",
                circular_jacobi,
            ),
        ),
        horizon_s=3000.0,
    ),
    Case(
        "relative_elliptic",
        EllipticRelativeMotion(a=8.0e6, e=0.3),
        blocks=RELATIVE,
        invariants=(
            Invariant(
                "E_chaser",
                "two-body energy integral of the chaser (Curtis, Orbital Mechanics, §2.5)",
                elliptic_energy,
            ),
            Invariant(
                "h_chaser",
                "two-body angular-momentum integral of the chaser, the "
                "target orbit normal fixed (Curtis, Orbital Mechanics, §2.4)",
                elliptic_angular_momentum,
            ),
        ),
        horizon_s=3000.0,
    ),
    Case("yamanaka_ankersen", YamanakaAnkersen(a=8.0e6, e=0.3), blocks=RELATIVE),
    Case(
        "lagrangian_double_pendulum",
        _double_pendulum(),
        blocks={"q": uniform(-np.pi, np.pi), "qdot": normal(1.0)},
        invariants=(
            Invariant(
                "E",
                "L = T - V autonomous: Jacobi integral E = T + V constant "
                "(Goldstein, Classical Mechanics, §2.7)",
                function_output("energy", "E"),
            ),
        ),
        horizon_s=5.0,
    ),
]
BY_NAME = {c.name: c for c in CASES}
IDS = [c.name for c in CASES]


@cache
def _ode(name: str) -> ca.Function:
    f = BY_NAME[name].model.ode
    return f if isinstance(f, ca.Function) else f()


SEEDS = st.integers(min_value=0, max_value=2**32 - 1)


# ------------------------------------------------------------------------------ properties


def test_every_model_with_an_ode_is_in_the_table() -> None:
    """Every class of ``dynamics/`` that defines ``ode`` has a case (``EulerPoincareSystem``
    through the VSCMG spacecraft, whose equations it builds): a new model cannot skip the
    properties."""
    defined = [
        cls
        for info in pkgutil.iter_modules(dynamics.__path__)
        for _, cls in inspect.getmembers(
            importlib.import_module(f"dynamics.{info.name}"), inspect.isclass
        )
        if cls.__module__ == f"dynamics.{info.name}" and "ode" in vars(cls)
    ]
    assert len(defined) >= 10
    models = [c.model for c in CASES] + [getattr(c.model, "system", None) for c in CASES]
    missing = [cls.__name__ for cls in defined if not any(isinstance(m, cls) for m in models)]
    assert not missing, f"models with an ode() but no case in CASES: {missing}"


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_ode_signature_matches_declared_layouts(case: Case) -> None:
    """``ode(x, u, p) -> xdot``: names and column sizes from the declared layouts; the
    state names (where the model has them) label every state entry."""
    f = case.ode()
    xs, us, ps = case.layouts()
    nx, nu, n_p = (sum(n for _, n in lay) for lay in (xs, us, ps))
    assert f.name_in() == ["x", "u", "p"]
    assert f.name_out() == ["xdot"]
    assert f.size_in("x") == (nx, 1)
    assert f.size_in("u") == (nu, 1)
    assert f.size_in("p") == (n_p, 1)
    assert f.size_out("xdot") == (nx, 1)
    for attr, size in (("nx", nx), ("nu", nu), ("np", n_p)):
        if hasattr(case.model, attr) and not isinstance(case.model, LagrangianSystem):
            assert getattr(case.model, attr) == size, attr
    names = getattr(case.model, "state_names", None)
    if names is not None:
        assert len(names) == nx and len(set(names)) == nx


@pytest.mark.parametrize("case", CASES, ids=IDS)
@settings(max_examples=15, deadline=None)
@given(seed=SEEDS)
def test_ode_is_finite_on_random_valid_inputs(case: Case, seed: int) -> None:
    """A valid state (unit quaternion, rotation matrix, pitch off gimbal lock, positions at
    orbit radius where there is gravity) and any bounded input give a finite ``xdot``."""
    x, u, p = case.sample(np.random.default_rng(seed))
    xdot = np.asarray(case.ode()(x, u, p), dtype=float)
    assert np.all(np.isfinite(xdot)), (x, u, p, xdot)


ATTITUDE_CASES = [c for c in CASES if c.attitude_blocks()]


@pytest.mark.parametrize("case", ATTITUDE_CASES, ids=[c.name for c in ATTITUDE_CASES])
@settings(max_examples=15, deadline=None)
@given(seed=SEEDS)
def test_vector_field_is_tangent_to_the_attitude_manifold(case: Case, seed: int) -> None:
    """At ``|q| = 1``: ``d/dt |q|^2 = 2 q . q' = 0``; at ``R in SO(3)``:
    ``d/dt (R^T R) = R'^T R + R^T R' = 0`` (equations.md §1), so the flow stays on S^3 and
    SO(3) exactly; rounding only (``1e-13`` relative to the rate)."""
    x, u, p = case.sample(np.random.default_rng(seed))
    xdot = np.asarray(case.ode()(x, u, p), dtype=float).ravel()
    for name in case.attitude_blocks():
        sl = case.model.state_slice(name)
        a, a_dot = x[sl], xdot[sl]
        if name == "R":
            R, R_dot = a.reshape(3, 3, order="F"), a_dot.reshape(3, 3, order="F")
            err = np.linalg.norm(R_dot.T @ R + R.T @ R_dot)
        else:
            err = abs(2.0 * a @ a_dot)
        assert err <= 1e-13 * (1.0 + np.linalg.norm(a_dot)), (name, err)


FREE = [
    (c, inv)
    for c in CASES
    for inv in (*c.invariants, *(attitude_constraint(b) for b in c.attitude_blocks()))
    if c.invariants
]


@cache
def _free_flow(name: str) -> tuple[Arr, Arr]:
    """States of the free flow of a case (u = 0, p = free_p) from a seeded random state,
    CVODES Adams at 1e-12, 21 samples; and the parameters used."""
    case = BY_NAME[name]
    rng = np.random.default_rng(20261222)
    x0, _, _ = case.sample(rng)
    n_p = case.ode().size1_in("p")
    p = case.free_p(case.model, rng) if case.free_p else np.zeros(n_p)
    X = truth(case.ode(), x0, np.linspace(0.0, case.horizon_s, 21), p=p)
    return X, p


#: Relative drift allowed on a first integral over a free run at CVODES 1e-12.
DRIFT = 1e-8


@pytest.mark.parametrize(("case", "invariant"), FREE, ids=[f"{c.name}-{i.name}" for c, i in FREE])
def test_free_flow_conserves_first_integrals(case: Case, invariant: Invariant) -> None:
    """Each law of ``invariant.law`` holds along the free flow: ``max_t |I(t) - I(0)|`` is
    below ``1e-8`` of ``|I(0)|`` (CVODES at 1e-12); and the flow is not trivial (the state
    moves by more than 1 % of its size), so the test could fail."""
    X, p = _free_flow(case.name)
    values = invariant.value(case.model, X, p)
    scale = np.linalg.norm(values[0])
    assert scale > 0.0, f"{invariant.name} is zero at t = 0: nothing to conserve"
    drift = float(np.max(np.linalg.norm(values - values[0], axis=1)) / scale)
    assert drift < DRIFT, f"{case.name}: {invariant.name} drifts by {drift:.2e} ({invariant.law})"
    assert np.max(np.abs(X - X[0])) > 0.01 * np.max(np.abs(X[0]))
