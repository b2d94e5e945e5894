"""6-DOF chaser with a VSCMG cluster: body-fixed thrusters translate, VSCMGs rotate.

Composition of two models that already exist, nothing re-derived (equations.md §2, §3, §7):

- translation: thesis eqs. 1 and 3 (``dynamics.rigid_body.translational_rates``) with the
  total mass ``M`` of hub, gimbals and rotors,

      b' = R nu,      M nu' = M nu × Om + F_g + phi_c + phi_d;

- rotation and the internal degrees of freedom: the Euler–Poincaré equations of
  ``VscmgSpacecraft`` (thesis eqs. 61–69, 87–92), called with the external moment
  ``tau_ext = M_g + tau_d`` and the gimbal torques ``tau_gimbal + Q_alpha``;
- gravity (``GravityModel``, via ``dynamics.rigid_body.gravity_body_frame``) on the composite:
  ``V(b, R, α)`` is the point-mass / J2 / full-body (MacCullagh) potential of the whole body
  with the composite inertia ``J_cm(α)`` about its centre of mass at the current gimbal
  angles. From this one potential come the force ``F_g = -Rᵀ ∂V/∂b``, the gravity-gradient
  moment about the centre of mass ``M_g = (3 μ / r³) e_b × (J_cm(α) e_b)`` (thesis eq. 49,
  rotation of the whole composite at fixed α) and the generalised force on the gimbal
  angles ``Q_alpha = -∂V/∂α`` (the rotors are axisymmetric, so ``V`` does not depend on the
  rotor angles). With all three, ``E = ½ M |nu|² + T_vscmg + V`` is an exact first integral
  of the model when the internal torques vanish, and ``b × M R nu + R Π`` when the potential
  is rotation invariant (none, point mass, full body).

What is exact and what is not. ``b`` is the position of the centre of mass of the whole
composite and ``nu = Rᵀ b'`` its velocity in body axes, so the translational equation is
Newton's law for the centre of mass and holds exactly whatever the gimbals and rotors do.
``VscmgSpacecraft`` takes the *hub* centre of mass as the reference point of the rotational
kinetic energy ``T_vscmg``. Let ``c(α) = Σ_i [(m_g,i + m_r,i) ρ_g,i + m_r,i ℓ_i β_i(α_i)] / M``
be the system centre of mass seen from the hub centre of mass (``cm_offset``). By König's
theorem the exact Lagrangian of the free composite is

    ½ M |b'|² + T_vscmg(Om, α, α', γ') − ½ M |Om × c(α) + (∂c/∂α) α'|² − V(b, R, α);

the model omits the last kinetic term. It vanishes identically iff ``c(α) ≡ 0``, i.e.
``Σ_i (m_g,i + m_r,i) ρ_g,i = 0`` and ``m_r,i ℓ_i = 0`` for every unit (``balanced``): then
the model is exact (within the rigid-hub, axisymmetric-rotor model of ``VscmgSpacecraft``).
Otherwise the rotational dynamics use the inertia about the hub centre of mass instead of
the system's, a relative error of order ``M |c|² / λ_min(J_cm)`` (``max_cm_offset_m`` bounds
``|c|``), while the gravity-gradient moment and ``V`` use ``J_cm(α)`` about the system centre
of mass. The model stays self-consistent either way (its energy and momenta are conserved
exactly as stated above).

The thruster force ``phi_c`` is body-fixed and acts through the centre of mass (no moment);
a thruster moment (offset or misalignment) goes into ``tau_d``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from dynamics.attitude import Attitude
from dynamics.errors import DimensionError, ModelParameterError
from dynamics.gravity import EARTH, CentralBody, GravityModel
from dynamics.hints import Arr
from dynamics.layout import Layout, LayoutMixin
from dynamics.quaternion import quat_to_rot, rot_to_quat
from dynamics.rigid_body import gravity_body_frame, translational_rates
from dynamics.validation import as_vector, check_rotation, check_unit_quaternion
from dynamics.vscmg import VscmgMode, VscmgSpacecraft

__all__ = ["BALANCE_TOL_M", "VscmgChaser"]

#: Bound on ``|c(α)|`` [m] below which the units count as balanced (``VscmgChaser.balanced``).
BALANCE_TOL_M = 1e-9

#: Numeric float array (module alias: the models' ``np`` property shadows ``np`` in class
#: bodies for the type checker).


def _sx(v: Any) -> ca.SX:
    return v if isinstance(v, ca.SX) else ca.SX(v)


@dataclass(frozen=True, eq=False)
class VscmgChaser(LayoutMixin):
    """6-DOF chaser: ``VscmgSpacecraft`` attitude dynamics plus thesis-form translation.

    State (``state_layout``): ``[b (3), q_wxyz (4) | R (9), nu (3), Om (3), <internal>]``
    where ``<internal>`` is exactly ``spacecraft.state_layout[2:]`` (``alpha``, ``gamma``,
    ``alpha_dot``, ``gamma_dot`` as the mode keeps them). ``b`` [m] is the composite centre
    of mass, inertial, from the attracting centre; the attitude maps body -> inertial;
    ``nu`` [m/s] and ``Om`` [rad/s] are body-frame velocities (equations.md §0, §2).

    Control ``u`` (``control_layout``): ``phi_c`` (3) [N], body-fixed thruster force through
    the centre of mass, then ``spacecraft.control_layout`` (``tau_gimbal``/``tau_rotor`` [N m]).
    Parameters ``p`` (``parameter_layout``): ``phi_d`` (3) [N] and ``tau_d`` (3) [N m],
    body-frame disturbance force and moment (if ``disturbance``), then ``rotor_speed`` (n)
    [rad/s] in ``CONSTANT_SPEED_CMG`` mode.

    Attributes:
        spacecraft: hub and VSCMG cluster (mode, attitude parameterisation, friction).
        gravity: ``GravityModel`` (strings accepted); the full-body options use the composite
            inertia ``J_cm(α)`` and add the gravity-gradient moment and ``Q_alpha``.
        central_body: attracting body (used unless ``gravity`` is none).
        disturbance: if True, ``p`` starts with ``[phi_d, tau_d]``.

    Functions (``casadi.Function``, SX, named inputs/outputs): ``ode`` ``(x, u, p) -> xdot``;
    ``energy`` ``(x, p) -> (E, T, V)``; ``momenta`` ``(x, p) -> (p_inertial, Pi_body,
    Pi_inertial, H_inertial)``; ``gravity_function`` ``(b, R, alpha) -> (F_body, M_body,
    Q_alpha, V)``; ``composite_inertia`` ``(alpha) -> (J_cm, J_hub, c)``.
    """

    spacecraft: VscmgSpacecraft
    gravity: GravityModel = GravityModel.NONE
    central_body: CentralBody = EARTH
    disturbance: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.spacecraft, VscmgSpacecraft):
            raise ModelParameterError(
                f"VscmgChaser.spacecraft must be a VscmgSpacecraft, got "
                f"{type(self.spacecraft).__name__}; build the hub and units with "
                "VscmgSpacecraft(hub_mass=..., hub_inertia=..., units=...)"
            )
        if not isinstance(self.central_body, CentralBody):
            raise ModelParameterError(
                f"VscmgChaser.central_body must be a CentralBody (e.g. EARTH), got "
                f"{self.central_body!r}"
            )
        object.__setattr__(self, "gravity", GravityModel.parse(self.gravity))
        if not isinstance(self.disturbance, bool):
            raise ModelParameterError(
                f"VscmgChaser.disturbance = {self.disturbance!r} must be True or False"
            )

    # ------------------------------------------------------------------ layout
    @property
    def attitude(self) -> Attitude:
        """Attitude parameterisation (that of ``spacecraft``)."""
        return self.spacecraft.attitude

    @property
    def mode(self) -> VscmgMode:
        """Which unit degrees of freedom are free (that of ``spacecraft``)."""
        return self.spacecraft.mode

    @property
    def n(self) -> int:
        """Number of VSCMG units."""
        return self.spacecraft.n

    @property
    def total_mass(self) -> float:
        """Hub plus gimbal and rotor masses [kg]: the mass of the translational equation."""
        return self.spacecraft.total_mass

    @property
    def internal_layout(self) -> Layout:
        """``(name, size)`` of the VSCMG internal blocks, in ``VscmgSpacecraft`` order."""
        return tuple(self.spacecraft.state_layout[2:])

    @property
    def state_layout(self) -> Layout:
        """``(name, size)`` of the state blocks: b, attitude, nu, Om, internal blocks."""
        att = (self.attitude.state_name, self.attitude.size)
        return (("b", 3), att, ("nu", 3), ("Om", 3), *self.internal_layout)

    @property
    def control_layout(self) -> Layout:
        """``(name, size)`` of the control blocks: phi_c [N], then the unit torques [N m]."""
        return (("phi_c", 3), *self.spacecraft.control_layout)

    @property
    def parameter_layout(self) -> Layout:
        """``(name, size)`` of ``p``: phi_d [N], tau_d [N m] (if ``disturbance``), then
        ``rotor_speed`` [rad/s] in ``CONSTANT_SPEED_CMG`` mode."""
        lay: list[tuple[str, int]] = []
        if self.disturbance:
            lay += [("phi_d", 3), ("tau_d", 3)]
        lay += [kv for kv in self.spacecraft.parameter_layout if kv[0] != "tau_ext"]
        return tuple(lay)

    # ------------------------------------------------------------------ mass geometry
    @property
    def max_cm_offset_m(self) -> float:
        """Upper bound over all gimbal angles of ``|c(α)|`` [m], the distance from the hub
        centre of mass to the system centre of mass (0 for balanced units)."""
        units = self.spacecraft.units
        first = sum(
            ((u.gimbal_mass + u.rotor_mass) * u.gimbal_position for u in units), np.zeros(3)
        )
        spin = sum(abs(u.rotor_mass * u.rotor_offset) for u in units)
        return float((np.linalg.norm(first) + spin) / self.total_mass)

    @property
    def balanced(self) -> bool:
        """True when the system centre of mass stays at the hub centre of mass for every
        gimbal angle (``max_cm_offset_m <= BALANCE_TOL_M``): the composition is then exact."""
        return self.max_cm_offset_m <= BALANCE_TOL_M

    def cm_offset(self, alpha: Any) -> Any:
        """``c(α) = Σ_i [(m_g,i + m_r,i) ρ_g,i + m_r,i ℓ_i β_i(α_i)] / M`` [m], body frame:
        the system centre of mass seen from the hub centre of mass (thesis eq. 33 positions).
        ``alpha`` (n) [rad], symbolic or numeric."""
        first: Any = ca.DM.zeros(3, 1)
        for i, u in enumerate(self.spacecraft.units):
            first = first + (u.gimbal_mass + u.rotor_mass) * ca.DM(u.gimbal_position)
            if u.rotor_mass * u.rotor_offset != 0.0:
                first = first + u.rotor_mass * u.rotor_offset * u.spin_axis(alpha[i])
        return first / self.total_mass

    @cached_property
    def composite_inertia(self) -> ca.Function:
        """``composite_inertia(alpha) -> (J_cm, J_hub, c)`` [kg m^2, m], body frame.

        ``J_hub(α)`` is the locked inertia of hub, gimbals and rotors about the hub centre
        of mass, the ``Om``-block of ``VscmgSpacecraft.mass_matrix`` (thesis eq. 87);
        ``J_cm = J_hub − M (|c|² 1 − c cᵀ)`` is the same about the system centre of mass
        (parallel-axis theorem) and ``c = cm_offset(α)``. ``alpha`` has n entries (ignored,
        i.e. the locked ``α = 0``, in ``REACTION_WHEEL`` mode).
        """
        alpha = ca.SX.sym("alpha", self.n)
        a = alpha if self.mode is not VscmgMode.REACTION_WHEEL else ca.SX.zeros(self.n)
        J_hub = self.spacecraft.mass_matrix(a)[:3, :3]
        c = _sx(self.cm_offset(a))
        J_cm = J_hub - self.total_mass * (ca.dot(c, c) * ca.SX.eye(3) - ca.mtimes(c, c.T))
        return ca.Function(
            "composite_inertia", [alpha], [J_cm, J_hub, c], ["alpha"], ["J_cm", "J_hub", "c"]
        )

    # ------------------------------------------------------------------ gravity
    @cached_property
    def gravity_function(self) -> ca.Function:
        """``gravity(b, R, alpha) -> (F_body [N], M_body [N m], Q_alpha [N m], V [J])``.

        ``V(b, R, α)`` is the chosen potential of the composite (mass ``M``, inertia
        ``J_cm(α)`` about the centre of mass ``b``; equations.md §3); ``F_body = −Rᵀ ∂V/∂b``,
        ``M_body`` the gravity-gradient moment about the centre of mass (thesis eq. 49, zero
        without a full-body option), ``Q_alpha = −∂V/∂α`` the generalised force on the gimbal
        angles (n; zero without a full-body option).
        """
        b = ca.SX.sym("b", 3)
        R = ca.SX.sym("R", 3, 3)
        alpha = ca.SX.sym("alpha", self.n)
        J_cm = self.composite_inertia(alpha)[0]
        F, M, V = gravity_body_frame(self.gravity, self.central_body, b, R, self.total_mass, J_cm)
        V = _sx(V)
        Q = -ca.gradient(V, alpha)
        return ca.Function(
            "gravity",
            [b, R, alpha],
            [_sx(F), _sx(M), Q, V],
            ["b", "R", "alpha"],
            ["F_body", "M_body", "Q_alpha", "V"],
        )

    # ------------------------------------------------------------------ composition
    def vscmg_state(self, x: Any) -> Any:
        """The ``VscmgSpacecraft`` state ``[attitude, Om, internal]`` of a chaser state
        ``x`` (symbolic or numeric)."""
        sl = self.state_slices
        att = x[sl[self.attitude.state_name]]
        tail = x[sl["Om"].start :]
        if isinstance(x, ca.SX | ca.MX | ca.DM):
            return ca.vertcat(att, tail)
        return np.concatenate([np.asarray(att, dtype=float), np.asarray(tail, dtype=float)])

    def _alpha(self, x: Any) -> Any:
        if self.mode is VscmgMode.REACTION_WHEEL:
            return ca.DM.zeros(self.n, 1)
        return x[self.state_slices["alpha"]]

    def _vscmg_parameters(self, p: Any, tau_ext: Any) -> Any:
        parts = [tau_ext]
        if self.mode is VscmgMode.CONSTANT_SPEED_CMG:
            parts.append(p[self.parameter_slices["rotor_speed"]])
        return ca.vertcat(*parts)

    def _rotation(self, x: Any) -> Any:
        return self.spacecraft.system.rotation_matrix(self.vscmg_state(x))

    def xdot(self, x: ca.SX, u: ca.SX, p: ca.SX) -> ca.SX:
        """Right-hand side ``x'`` as an SX expression of ``x``, ``u``, ``p`` (module docstring:
        thesis eqs. 1, 3 with mass ``M``; ``VscmgSpacecraft`` eqs. 61–69 with
        ``tau_ext = M_g + tau_d`` and gimbal torque ``tau_gimbal + Q_alpha``)."""
        sc = self.spacecraft
        sl = self.state_slices
        cs = self.control_slices
        b, nu, Om = x[sl["b"]], x[sl["nu"]], x[sl["Om"]]
        xv = self.vscmg_state(x)
        R = sc.system.rotation_matrix(xv)
        F, M_g, Q_alpha, _ = self.gravity_function(b, R, self._alpha(x))
        force = F + u[cs["phi_c"]]
        moment = M_g
        if self.disturbance:
            ps = self.parameter_slices
            force = force + p[ps["phi_d"]]
            moment = moment + p[ps["tau_d"]]
        uv = []
        for name, _ in sc.control_layout:
            uv.append(u[cs[name]] + (Q_alpha if name == "tau_gimbal" else 0.0))
        xv_dot = sc.ode(xv, ca.vertcat(*uv), self._vscmg_parameters(p, moment))
        b_dot, nu_dot = translational_rates(R, nu, Om, force, self.total_mass)
        na = self.attitude.size
        return ca.vertcat(b_dot, xv_dot[:na], nu_dot, xv_dot[na:])

    def _symbols(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        return ca.SX.sym("x", self.nx), ca.SX.sym("u", self.nu), ca.SX.sym("p", self.np)

    @cached_property
    def ode(self) -> ca.Function:
        """``ode(x, u, p) -> xdot`` (equations.md §0; see ``xdot``)."""
        x, u, p = self._symbols()
        return ca.Function("ode", [x, u, p], [self.xdot(x, u, p)], ["x", "u", "p"], ["xdot"])

    @cached_property
    def energy(self) -> ca.Function:
        """``energy(x, p) -> (E, T, V)`` [J]: ``T = ½ M |nu|² + T_vscmg`` (thesis eq. 41 for
        the rotational part), ``V`` the gravity potential of ``gravity_function``,
        ``E = T + V``. A first integral without internal torques and friction (not in
        ``CONSTANT_SPEED_CMG`` mode, whose speed loop does work)."""
        x, _, p = self._symbols()
        sl = self.state_slices
        nu = x[sl["nu"]]
        pv = self._vscmg_parameters(p, ca.SX.zeros(3))
        T = 0.5 * self.total_mass * ca.dot(nu, nu) + self.spacecraft.kinetic_energy(
            self.vscmg_state(x), pv
        )
        V = self.gravity_function(x[sl["b"]], self._rotation(x), self._alpha(x))[3]
        return ca.Function("energy", [x, p], [T + V, T, V], ["x", "p"], ["E", "T", "V"])

    @cached_property
    def momenta(self) -> ca.Function:
        """``momenta(x, p) -> (p_inertial, Pi_body, Pi_inertial, H_inertial)``.

        ``p_inertial = M R nu`` [N s]; ``Pi_body = ∂T/∂Om`` [N m s] the angular momentum of
        hub, gimbals and rotors about the (hub) centre of mass in body axes (thesis eq. 66),
        ``Pi_inertial = R Π``; ``H_inertial = b × p_inertial + R Π`` the total angular
        momentum about the inertial origin (orbital + spin including the rotor and gimbal
        momentum). Inertial frame unless named ``_body``.
        """
        x, _, p = self._symbols()
        sl = self.state_slices
        xv = self.vscmg_state(x)
        pv = self._vscmg_parameters(p, ca.SX.zeros(3))
        mom = self.spacecraft.momenta(xv, pv)
        Pi_body, Pi_in = mom[0], mom[1]
        R = self._rotation(x)
        lin = self.total_mass * ca.mtimes(R, x[sl["nu"]])
        H = ca.cross(x[sl["b"]], lin) + Pi_in
        return ca.Function(
            "momenta",
            [x, p],
            [lin, Pi_body, Pi_in, H],
            ["x", "p"],
            ["p_inertial", "Pi_body", "Pi_inertial", "H_inertial"],
        )

    # ------------------------------------------------------------------ numeric helpers
    def state(
        self,
        b: ArrayLike = (0.0, 0.0, 0.0),
        nu: ArrayLike | None = None,
        Om: ArrayLike = (0.0, 0.0, 0.0),
        *,
        R: ArrayLike | None = None,
        q_wxyz: ArrayLike | None = None,
        v: ArrayLike | None = None,
        **internal: Any,
    ) -> Arr:
        """Validated numeric state from named blocks.

        Args:
            b: centre-of-mass position [m], inertial.
            nu: body-frame velocity [m/s]; or give ``v`` instead (not both).
            Om: body angular velocity [rad/s].
            R: attitude as a rotation matrix (body -> inertial); or ``q_wxyz`` (unit,
                scalar first); at most one of them, identity if neither. Either is accepted
                whatever ``attitude`` the state stores.
            v: inertial velocity [m/s] (``nu = Rᵀ v``).
            **internal: the VSCMG blocks of ``internal_layout`` (``alpha``, ``alpha_dot``,
                ``gamma_dot``, ``gamma``) in rad and rad/s; missing ones are zero, a scalar
                fills a per-unit block.

        Raises:
            DimensionError: wrong sizes, unknown block names, conflicting arguments.
            StateError: non-unit quaternion, non-orthogonal ``R``, non-finite entries.
        """
        if R is not None and q_wxyz is not None:
            raise DimensionError("state: give at most one of R (3x3) or q_wxyz (4)")
        if nu is not None and v is not None:
            raise DimensionError(
                "state: give the velocity once, as nu (body frame) or v (inertial)"
            )
        valid = [k for k, _ in self.internal_layout]
        unknown = [k for k in internal if k not in valid]
        if unknown:
            hint = " (the body rate is Om)" if "omega" in unknown else ""
            raise DimensionError(
                f"state: unknown blocks {unknown}{hint}; valid: "
                f"{['b', 'R', 'q_wxyz', 'nu', 'v', 'Om', *valid]}"
            )
        if q_wxyz is not None:
            q = check_unit_quaternion(q_wxyz, "state.q_wxyz")
            Rm = np.array(quat_to_rot(ca.DM(q)), dtype=float)
        else:
            Rm = np.eye(3) if R is None else check_rotation(R, "state.R")
            q = np.array(rot_to_quat(ca.DM(Rm)), dtype=float).reshape(-1)
        if self.attitude is Attitude.QUATERNION:
            internal[self.attitude.state_name] = q
        else:
            internal[self.attitude.state_name] = Rm
        bv = as_vector(b, 3, "state.b")
        if v is not None:
            nuv = Rm.T @ as_vector(v, 3, "state.v")
        else:
            nuv = as_vector((0.0, 0.0, 0.0) if nu is None else nu, 3, "state.nu")
        xv = self.spacecraft.state(omega=as_vector(Om, 3, "state.Om"), **internal)
        na = self.attitude.size
        return np.concatenate([bv, xv[:na], nuv, xv[na:]])

    def control(self, phi_c: ArrayLike = (0.0, 0.0, 0.0), **torques: Any) -> Arr:
        """Numeric ``u`` from ``phi_c`` [N] (body frame) and ``tau_gimbal``/``tau_rotor``
        [N m] as the mode has them (missing: zero; a scalar fills every unit)."""
        valid = [k for k, _ in self.spacecraft.control_layout]
        unknown = [k for k in torques if k not in valid]
        if unknown:
            raise DimensionError(
                f"control: unknown blocks {unknown} for mode {self.mode.value}; valid: "
                f"{['phi_c', *valid]}"
            )
        return np.concatenate(
            [as_vector(phi_c, 3, "control.phi_c"), self.spacecraft.control(**torques)]
        )

    def parameters(self, **values: Any) -> Arr:
        """Numeric ``p`` from ``phi_d`` [N], ``tau_d`` [N m] (body frame) and, in
        ``CONSTANT_SPEED_CMG`` mode, ``rotor_speed`` [rad/s] (missing: zero)."""
        names = [k for k, _ in self.parameter_layout]
        unknown = [k for k in values if k not in names]
        if unknown:
            hint = "" if self.disturbance else " (built with disturbance=False)"
            raise DimensionError(f"parameters: unknown blocks {unknown}{hint}; valid: {names}")
        parts = []
        for name, size in self.parameter_layout:
            if name == "rotor_speed":
                sp = self.spacecraft.parameters(rotor_speed=values.get(name, 0.0))
                parts.append(sp[self.spacecraft.parameter_slices["rotor_speed"]])
            else:
                value = values.get(name, np.zeros(size))
                parts.append(as_vector(value, size, f"parameters.{name}"))
        return np.concatenate(parts) if parts else np.zeros(0)

    def split(self, x: ArrayLike) -> dict[str, Arr]:
        """Named blocks of a numeric state (``state_layout`` names, ``R`` as 3x3), plus
        ``R`` (3x3) and ``v = R nu`` (inertial velocity); no attitude checks."""
        xv = as_vector(x, self.nx, "x")
        out = {k: xv[s].copy() for k, s in self.state_slices.items()}
        R = np.array(self._rotation(xv), dtype=float)
        out["R"] = R
        out["v"] = R @ out["nu"]
        return out
