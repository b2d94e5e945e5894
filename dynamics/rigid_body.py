"""Rigid-body 6-DOF dynamics with body-frame velocities (thesis eqs. 1-6, equations.md §2).

    b'  = R nu              R'  = R Om^                        (thesis 1-2)
    m nu' = m nu x Om + F_g(b, R) + phi_c + phi_d               (thesis 3, 5)
    J Om' = (J Om) x Om + M_g(b, R) + tau_c + tau_d             (thesis 4, 6)

``b`` is the centre-of-mass position [m] (inertial, from the attracting centre), ``R`` the
attitude (body -> inertial), ``nu`` [m/s] and ``Om`` [rad/s] the translational and angular
velocities in the body frame; ``F_g``/``M_g`` are the body-frame gravity force and
gravity-gradient moment of ``dynamics.gravity``. The chaser is controlled; the tumbling
target (thesis 5-6) is the same model without control (``TumblingTarget``).

Two attitude representations of the same equations:

- ``Attitude.ROTATION_MATRIX``: ``x = [b(3), vec(R)(9), nu(3), Om(3)]`` (18 states) with
  ``vec(R)`` the *column-major* flattening ``[R_00, R_10, R_20, R_01, ...]`` (CasADi
  ``vec``/``reshape``, numpy ``R.flatten(order="F")``).
- ``Attitude.QUATERNION``: ``x = [b(3), q_wxyz(4), nu(3), Om(3)]`` (13 states), scalar-first
  Hamilton unit quaternion with ``q' = 1/2 q (x) (0, Om)``.

Inputs of every ODE (contract of equations.md §0, ``ode(x, u, p) -> xdot``):

- ``u = [phi_c(3) N, tau_c(3) N m]``, body frame (size 0 when ``controlled=False``);
- ``p = [phi_d(3) N, tau_d(3) N m]``, body-frame disturbance force and moment (size 0 when
  ``disturbance=False``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynamics.attitude import Attitude
from dynamics.errors import DimensionError, ModelParameterError
from dynamics.gravity import (
    EARTH,
    CentralBody,
    GravityModel,
    full_body_gravity_body_frame,
    j2_acceleration,
    j2_potential,
    point_mass_acceleration,
    point_mass_potential,
)
from dynamics.hints import Arr
from dynamics.layout import Layout, LayoutMixin
from dynamics.quaternion import quat_kinematics, quat_to_rot, rot_to_quat
from dynamics.so3 import hat
from dynamics.validation import (
    as_vector,
    check_inertia,
    check_nonnegative,
    check_positive,
    check_rotation,
    check_unit_quaternion,
)

#: Numeric float array (module-level alias: the models' ``np`` property would shadow ``np``
#: inside class bodies for the type checker).


def sym_class(sym: str) -> Any:
    """Return ``casadi.SX`` or ``casadi.MX`` for ``sym = "SX" | "MX"``."""
    s = str(sym).upper()
    if s == "SX":
        return ca.SX
    if s == "MX":
        return ca.MX
    raise ModelParameterError(f"sym = {sym!r} is invalid: use 'SX' (default) or 'MX'")


def _np(value: Any) -> NDArray[np.float64]:
    return np.array(ca.DM(value), dtype=float)


def gravity_body_frame(
    gravity: GravityModel, central_body: CentralBody, b: Any, R: Any, m: Any, J: Any
) -> tuple[Any, Any, Any]:
    """``(F_body [N], M_body [N m], V [J])`` of a gravity option on a body at ``(b, R)``.

    ``b`` is the centre-of-mass position [m] (inertial, from the attracting centre), ``R``
    the attitude (body -> inertial), ``m`` the mass [kg] and ``J`` the inertia about the
    centre of mass in the body frame [kg m^2] (used only by the full-body options; ``m``
    and ``J`` may be symbolic). ``F_body`` and ``M_body`` are body-frame (thesis eqs. 3-4,
    equations.md §3); ``M_body`` is zero unless ``gravity.has_moment``.
    """
    mu = central_body.mu
    if gravity is GravityModel.NONE:
        return ca.DM.zeros(3, 1), ca.DM.zeros(3, 1), ca.DM(0.0)
    if gravity.has_moment:
        F_body, M, V = full_body_gravity_body_frame(b, R, m, J, mu)
    else:
        F_body = ca.mtimes(R.T, m * point_mass_acceleration(b, mu))
        M = ca.DM.zeros(3, 1)
        V = point_mass_potential(b, mu, m)
    if gravity.has_j2:
        F_body = F_body + ca.mtimes(R.T, m * j2_acceleration(b, central_body))
        V = V + j2_potential(b, central_body, m)
    return F_body, M, V


def translational_rates(R: Any, nu: Any, Om: Any, force_body: Any, m: Any) -> tuple[Any, Any]:
    """``(b', nu')`` of thesis eqs. 1 and 3: ``b' = R nu``, ``m nu' = m nu x Om + F``.

    ``nu`` [m/s] and ``Om`` [rad/s] are body-frame velocities, ``force_body`` [N] the total
    body-frame force on the centre of mass, ``m`` the mass [kg].
    """
    return ca.mtimes(R, nu), ca.cross(nu, Om) + force_body / m


@dataclass(frozen=True, eq=False)
class RigidBodyParams:
    """Mass properties of a rigid body.

    Attributes:
        mass_kg: mass [kg], > 0.
        inertia_kgm2: inertia about the centre of mass in the body frame [kg m^2]: a 3x3
            symmetric positive-definite matrix satisfying the triangle inequality, or its 3
            principal moments (stored as a read-only 3x3 array).
        name: human-readable name ("chaser", "target", ...).
    """

    mass_kg: float
    inertia_kgm2: Any
    name: str = "rigid body"

    def __post_init__(self) -> None:
        m = check_positive(self.mass_kg, f"{self.name}: mass_kg", "kg")
        J = check_inertia(self.inertia_kgm2, f"{self.name}: inertia_kgm2").copy()
        J.setflags(write=False)
        object.__setattr__(self, "mass_kg", m)
        object.__setattr__(self, "inertia_kgm2", J)

    @property
    def inertia_inv(self) -> NDArray[np.float64]:
        """Inverse of the inertia matrix [1/(kg m^2)]."""
        return np.linalg.inv(self.inertia_kgm2)


class RigidBodyState(NamedTuple):
    """Numeric state of a rigid body, unpacked (SI, frames as in the module docstring)."""

    b: Arr
    R: Arr
    q_wxyz: Arr
    nu: Arr
    Om: Arr


@dataclass(frozen=True)
class RigidBody6DOF(LayoutMixin):
    """Thesis-form 6-DOF rigid body (thesis eqs. 1-6; equations.md §2).

    Attributes:
        params: mass and inertia.
        attitude: ``Attitude.QUATERNION`` (13 states) or ``Attitude.ROTATION_MATRIX``
            (18 states, column-major ``vec(R)``); strings accepted.
        gravity: ``GravityModel`` (none, point mass, J2, full-body with gravity-gradient
            moment, full-body + J2); strings accepted.
        central_body: attracting body (used unless ``gravity`` is none).
        controlled: if False, ``u`` has size 0 (uncontrolled tumbling target, thesis 5-6).
        disturbance: if True, ``p = [phi_d, tau_d]`` (body frame); else ``p`` has size 0.
        quaternion_norm_gain: ``k`` [1/s] >= 0 of the optional norm-stabilising term
            ``k (1 - q^T q) q`` added to ``q'`` (0: exact kinematics; the unit sphere is
            invariant either way).

    Build the Functions with ``ode(sym="SX" | "MX")`` and the invariants with
    ``energy()``, ``linear_momentum_inertial()``, ``spin_angular_momentum_inertial()``,
    ``inertial_angular_momentum()``.
    """

    params: RigidBodyParams
    attitude: Attitude = Attitude.QUATERNION
    gravity: GravityModel = GravityModel.NONE
    central_body: CentralBody = EARTH
    controlled: bool = True
    disturbance: bool = True
    quaternion_norm_gain: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.params, RigidBodyParams):
            raise ModelParameterError(
                f"params must be a RigidBodyParams, got {type(self.params).__name__}"
            )
        if not isinstance(self.central_body, CentralBody):
            raise ModelParameterError(
                f"central_body must be a CentralBody (e.g. EARTH), got {self.central_body!r}"
            )
        object.__setattr__(self, "attitude", Attitude.parse(self.attitude))
        object.__setattr__(self, "gravity", GravityModel.parse(self.gravity))
        object.__setattr__(
            self,
            "quaternion_norm_gain",
            check_nonnegative(self.quaternion_norm_gain, "quaternion_norm_gain", "1/s"),
        )

    # ------------------------------------------------------------------ layout
    @property
    def state_layout(self) -> Layout:
        """``(name, size)`` of the state blocks: b, R or q_wxyz, nu, Om."""
        att = ("R", 9) if self.attitude is Attitude.ROTATION_MATRIX else ("q_wxyz", 4)
        return (("b", 3), att, ("nu", 3), ("Om", 3))

    @property
    def control_layout(self) -> Layout:
        """``(name, size)`` of the control blocks (body frame): phi_c [N], tau_c [N m]."""
        return (("phi_c", 3), ("tau_c", 3)) if self.controlled else ()

    @property
    def parameter_layout(self) -> Layout:
        """``(name, size)`` of ``p``: disturbance phi_d [N], tau_d [N m], body frame."""
        return (("phi_d", 3), ("tau_d", 3)) if self.disturbance else ()

    @property
    def state_names(self) -> tuple[str, ...]:
        """One label per state entry, e.g. ``b_x``, ``q_w``, ``R_10`` (row, column)."""
        xyz = ("x", "y", "z")
        names = [f"b_{c}" for c in xyz]
        if self.attitude is Attitude.ROTATION_MATRIX:
            names += [f"R_{i}{j}" for j in range(3) for i in range(3)]  # column-major
        else:
            names += [f"q_{c}" for c in "wxyz"]
        names += [f"nu_{c}" for c in xyz] + [f"Om_{c}" for c in xyz]
        return tuple(names)

    # ------------------------------------------------------------------ symbolic pieces
    def rotation(self, x: Any) -> Any:
        """Rotation matrix (body -> inertial) of a (symbolic or numeric) state ``x``."""
        att = x[self.state_slices[self.state_layout[1][0]]]
        if self.attitude is Attitude.ROTATION_MATRIX:
            return ca.reshape(att, 3, 3)
        return quat_to_rot(att)

    def gravity_terms(self, b: Any, R: Any) -> tuple[Any, Any, Any]:
        """``(F_body [N], M_body [N m], V [J])`` of the gravity option at ``(b, R)``."""
        return gravity_body_frame(
            self.gravity,
            self.central_body,
            b,
            R,
            self.params.mass_kg,
            ca.DM(self.params.inertia_kgm2),
        )

    def gravity_function(self) -> ca.Function:
        """``gravity(b, R) -> (F_body, M_body, V)`` of the chosen option (SX)."""
        b = ca.SX.sym("b", 3)
        R = ca.SX.sym("R", 3, 3)
        F, M, V = self.gravity_terms(b, R)
        return ca.Function("gravity", [b, R], [F, M, V], ["b", "R"], ["F_body", "M_body", "V"])

    def _symbols(self, sym: str) -> tuple[Any, Any, Any]:
        S = sym_class(sym)
        return S.sym("x", self.nx), S.sym("u", self.nu), S.sym("p", self.np)

    def xdot(self, x: Any, u: Any, p: Any) -> Any:
        """Right-hand side ``x'`` as an expression of (SX or MX) ``x``, ``u``, ``p``."""
        sl = self.state_slices
        b, nu, Om = x[sl["b"]], x[sl["nu"]], x[sl["Om"]]
        R = self.rotation(x)
        m = self.params.mass_kg
        J = ca.DM(self.params.inertia_kgm2)
        Jinv = ca.DM(self.params.inertia_inv)
        F, M, _ = self.gravity_terms(b, R)
        force, moment = F, M
        if self.controlled:
            cs = self.control_slices
            force = force + u[cs["phi_c"]]
            moment = moment + u[cs["tau_c"]]
        if self.disturbance:
            ps = self.parameter_slices
            force = force + p[ps["phi_d"]]
            moment = moment + p[ps["tau_d"]]
        b_dot, nu_dot = translational_rates(R, nu, Om, force, m)
        Om_dot = ca.mtimes(Jinv, ca.cross(ca.mtimes(J, Om), Om) + moment)
        if self.attitude is Attitude.ROTATION_MATRIX:
            att_dot = ca.vec(ca.mtimes(R, hat(Om)))
        else:
            q = x[sl["q_wxyz"]]
            att_dot = quat_kinematics(q, Om)
            if self.quaternion_norm_gain > 0.0:
                att_dot = att_dot + self.quaternion_norm_gain * (1.0 - ca.dot(q, q)) * q
        return ca.vertcat(b_dot, att_dot, nu_dot, Om_dot)

    # ------------------------------------------------------------------ Functions
    def ode(self, sym: str = "SX") -> ca.Function:
        """``ode(x, u, p) -> xdot`` (equations.md §0), built from ``sym = "SX" | "MX"``."""
        x, u, p = self._symbols(sym)
        return ca.Function("ode", [x, u, p], [self.xdot(x, u, p)], ["x", "u", "p"], ["xdot"])

    def energy(self, sym: str = "SX") -> ca.Function:
        """``energy(x) -> (E, T, V)`` [J]: total, kinetic ``1/2 m |nu|^2 + 1/2 Om^T J Om``
        and potential energy of the gravity option (0 without gravity)."""
        x, _, _ = self._symbols(sym)
        sl = self.state_slices
        nu, Om = x[sl["nu"]], x[sl["Om"]]
        J = ca.DM(self.params.inertia_kgm2)
        T = 0.5 * self.params.mass_kg * ca.dot(nu, nu) + 0.5 * ca.mtimes([Om.T, J, Om])
        _, _, V = self.gravity_terms(x[sl["b"]], self.rotation(x))
        return ca.Function("energy", [x], [T + V, T, V], ["x"], ["E", "T", "V"])

    def linear_momentum_inertial(self, sym: str = "SX") -> ca.Function:
        """``linear_momentum(x) -> p_inertial = m R nu`` [N s], inertial frame."""
        x, _, _ = self._symbols(sym)
        p = self.params.mass_kg * ca.mtimes(self.rotation(x), x[self.state_slices["nu"]])
        return ca.Function("linear_momentum", [x], [p], ["x"], ["p_inertial"])

    def spin_angular_momentum_inertial(self, sym: str = "SX") -> ca.Function:
        """``spin_angular_momentum(x) -> H_spin = R J Om`` [N m s], inertial frame, about
        the centre of mass (conserved for a torque-free body)."""
        x, _, _ = self._symbols(sym)
        H = ca.mtimes(
            [self.rotation(x), ca.DM(self.params.inertia_kgm2), x[self.state_slices["Om"]]]
        )
        return ca.Function("spin_angular_momentum", [x], [H], ["x"], ["H_spin"])

    def inertial_angular_momentum(self, sym: str = "SX") -> ca.Function:
        """``angular_momentum(x) -> H_inertial = b x m R nu + R J Om`` [N m s]: total
        angular momentum about the inertial origin (conserved under any gravity option that
        is rotationally symmetric about the origin: none, point mass, full body)."""
        x, _, _ = self._symbols(sym)
        sl = self.state_slices
        R = self.rotation(x)
        b = x[sl["b"]]
        p = self.params.mass_kg * ca.mtimes(R, x[sl["nu"]])
        H = ca.cross(b, p) + ca.mtimes([R, ca.DM(self.params.inertia_kgm2), x[sl["Om"]]])
        return ca.Function("angular_momentum", [x], [H], ["x"], ["H_inertial"])

    # ------------------------------------------------------------------ numeric helpers
    def state_from(
        self,
        b: ArrayLike,
        R: ArrayLike | None = None,
        q_wxyz: ArrayLike | None = None,
        nu: ArrayLike = (0.0, 0.0, 0.0),
        Om: ArrayLike = (0.0, 0.0, 0.0),
    ) -> Arr:
        """Stack a validated numeric state. Give exactly one of ``R`` or ``q_wxyz``.

        Args:
            b: position [m], inertial. R: rotation body -> inertial. q_wxyz: unit
            quaternion (scalar first). nu: body velocity [m/s]. Om: body rate [rad/s].

        Raises:
            StateError: non-orthogonal ``R`` or non-unit ``q`` (or non-finite entries).
            DimensionError: wrong sizes, or neither/both attitudes given.
        """
        if (R is None) == (q_wxyz is None):
            raise DimensionError("state_from: give exactly one of R (3x3) or q_wxyz (4)")
        bv = as_vector(b, 3, "b")
        nuv = as_vector(nu, 3, "nu")
        Omv = as_vector(Om, 3, "Om")
        if R is not None:
            Rm = check_rotation(R, "R")
            q = check_unit_quaternion(_np(rot_to_quat(Rm)).reshape(-1), "q_wxyz")
        else:
            q = check_unit_quaternion(q_wxyz, "q_wxyz")
            Rm = _np(quat_to_rot(q))
        if self.attitude is Attitude.ROTATION_MATRIX:
            att = Rm.flatten(order="F")
        else:
            att = q
        return np.concatenate([bv, att, nuv, Omv])

    def unpack(self, x: ArrayLike) -> RigidBodyState:
        """Split a numeric state into ``RigidBodyState(b, R, q_wxyz, nu, Om)`` (no checks
        on the attitude, so drifted integrator output can be inspected)."""
        xv = as_vector(x, self.nx, "x")
        sl = self.state_slices
        if self.attitude is Attitude.ROTATION_MATRIX:
            R = xv[sl["R"]].reshape(3, 3, order="F")
            q = _np(rot_to_quat(R)).reshape(-1)
        else:
            q = xv[sl["q_wxyz"]].copy()
            R = _np(quat_to_rot(q))
        return RigidBodyState(xv[sl["b"]].copy(), R, q, xv[sl["nu"]].copy(), xv[sl["Om"]].copy())


@dataclass(frozen=True)
class TumblingTarget(RigidBody6DOF):
    """Uncontrolled, non-cooperative tumbling target (thesis eqs. 5-6): ``u`` has size 0.

    Same fields as ``RigidBody6DOF`` with ``controlled=False`` (setting it True is an
    error); disturbances ``p = [phi_d0, tau_d0]`` remain available.
    """

    controlled: bool = False

    def __post_init__(self) -> None:
        if self.controlled:
            raise ModelParameterError(
                "TumblingTarget is uncontrolled (thesis eqs. 5-6): controlled must be False; "
                "use RigidBody6DOF for a controlled body"
            )
        super().__post_init__()
