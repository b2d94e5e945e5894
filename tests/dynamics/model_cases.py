"""The models of ``dynamics/`` with an ``ode``, for ``test_model_properties.py``.

One :class:`Case` per model configuration (attitude form, mode, gravity option): the model,
how to draw a valid random state, control and parameter vector, and the first integrals
of its free flow (``model_invariants.py``). A new model gets every property test by
adding one row to :data:`CASES`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import casadi as ca
import numpy as np
from model_invariants import (
    ENERGY_EULER,
    MOMENTUM_H,
    MOMENTUM_P,
    Invariant,
    arpos_lab_velocity,
    block,
    circular_jacobi,
    cw_jacobi,
    elliptic_angular_momentum,
    elliptic_energy,
    function_output,
)
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from dynamics.arpos import ArposModel, ArposParams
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
