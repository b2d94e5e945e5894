"""ARPOS ground simulator: a rigid body on a spherical air bearing atop a planar base
(thesis ch. 3, eqs. 10-13; equations.md §6).

Frames and conventions
----------------------
- Lab frame (treated as inertial): ``e3 = (0, 0, 1)`` is the **direction of gravity** (it
  points *down*, as in the thesis: "e3 ... the direction of gravity in inertial frame").
  The gravity force on the supported body is ``+m_b g e3``. The heading ``psi`` of the
  mobile base is a right-handed rotation about ``e3``, ``R_psi = Rz(psi)``.
- Base frame: rotated by ``R_psi`` from the lab; its origin is the centre of support of the
  spherical air bearing, at lab position ``b_g``.
- Body frame of the supported spacecraft model: ``R_g`` maps body -> base, so the attitude
  in the lab is ``R = R_psi R_g``; ``Om_g`` is the body's angular velocity *relative to the
  base*, in the body frame (thesis eq. 10: ``R_g' = R_g Om_g^``).

Attitude (thesis eq. 11). With ``Gamma = R_g^T e3 = R^T e3`` (gravity direction in the
body frame) and the body's total angular velocity w.r.t. the lab ``w = Om_g + psi' Gamma``
(``R' = R w^``, which follows from ``R_psi' = psi' e3^ R_psi``)::

    Gamma' = Gamma x Om_g
    Pi_g   = J_b w                       (angular momentum about the centre of support)
    Pi_g'  = Pi_g x w + m_b g rho x Gamma + tau_u  [ - m_b rho x R^T a_s ]

``rho`` [m] (body frame) goes from the centre of support to the body's centre of mass and is
*not* assumed zero. The bracket is the inertial moment of the base acceleration ``a_s``
(lab) on the offset CM; the thesis omits it (eq. 11); it is included only with
``ArposModel(base_acceleration_torque=True)``. The bearing is frictionless, so turning the
base does not torque the body: ``psi`` enters only kinematically. The state keeps
``Om_g`` (thesis variable), so ``Om_g' = w' - psi'' Gamma - psi' Gamma x Om_g``.

**Meaning of J_b.** ``J_b`` is the inertia of the supported body about the *centre of
support* (the fixed point of the spherical bearing), body frame: Euler's equation above is
taken about that point, where the bearing's reaction has no moment. It is related to the
inertia about the body's own CM by the parallel-axis theorem
``J_b = J_cm + m_b (|rho|^2 I - rho rho^T)`` (``ArposParams.from_cm_inertia``). To mimic a
spacecraft of CM inertia ``J_s`` with the same dynamics (thesis Theorem 1, ``J_b = J_s``) it
is the support-point inertia that must equal ``J_s``.

Energy and invariants (derived here; tested). Without control, disturbance and base
acceleration, ``E = 1/2 w^T J_b w - m_b g rho . Gamma`` (the potential of ``+m_b g e3``
acting at ``R rho``) and the vertical angular momentum ``e3 . (R Pi_g)`` are conserved for
any heading motion ``psi(t)``; with ``rho = 0`` the whole lab-frame angular momentum
``R Pi_g`` is. The stable equilibrium has ``rho`` along ``Gamma`` (CM below the support).

Translation (thesis eqs. 12-13). ``b_g`` [m] is the lab position of the centre of support
(3 components: planar ``x, y`` from the base's fans, vertical ``z`` from the vertical
traversing stage), ``nu_g`` [m/s] its velocity in the base frame, ``v_g = R_psi nu_g`` in
the lab. The base is a point mass moved by the base-frame force ``f`` [N]::

    M v_g' = R_psi f,   M = diag(m_xy, m_xy, m_z)
    nu_g'  = M^-1 f - psi' e3 x nu_g

with ``m_xy = base_mass + m_b`` (everything floats on the planar bearings) and
``m_z = vertical_stage_mass + m_b`` (what the vertical stage lifts). ``f_z`` is the vertical
force *beyond* static weight support (the linear actuators carry the weight). The reaction
of the body's CM motion about the support on the base translation is neglected (order
``m_b |rho| |w|^2``), as in the thesis. The heading obeys ``I_psi psi'' = tau_psi`` (base yaw
inertia, the supported body excluded).

State and input layout (``ArposModel``)::

    x = [q_g (4, scalar-first, body -> base), Om_g (3) rad/s, psi (1) rad,
         psi_dot (1) rad/s, b_g (3) m lab, nu_g (3) m/s base frame]           15 states
    u = [tau_u (3) N m body, f (3) N base frame, tau_psi (1) N m]               7 inputs
    p = [tau_ud (3) N m body, f_d (3) N base frame]   (disturbance=True; else size 0)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from dynamics.layout import Layout, LayoutMixin
from dynamics.quaternion import quat_kinematics, quat_to_rot
from dynamics.validation import (
    as_vector,
    check_inertia,
    check_nonnegative,
    check_positive,
    check_unit_quaternion,
)

#: Standard gravity [m/s^2].
STANDARD_GRAVITY = 9.80665

_E3 = ca.DM([0.0, 0.0, 1.0])


def parallel_axis_term(mass_kg: float, offset_m: ArrayLike) -> Arr:
    """``m (|r|^2 I - r r^T)`` [kg m^2]: inertia of a point mass ``m`` at ``r`` about the origin."""
    r = as_vector(offset_m, 3, "offset_m")
    return float(mass_kg) * (float(r @ r) * np.eye(3) - np.outer(r, r))


def heading_rotation(psi: Any) -> Any:
    """``R_psi = Rz(psi)`` (thesis, before eq. 12): base frame -> lab, rotation about ``e3``."""
    c, s = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


@dataclass(frozen=True, eq=False)
class ArposParams:
    """Mass properties of one ARPOS simulator (SI units).

    Attributes:
        inertia_support_kgm2: ``J_b``, inertia of the supported body about the **centre of
            support**, body frame [kg m^2] (3x3 SPD or 3 principal moments). See the module
            docstring; build it from the CM inertia with :meth:`from_cm_inertia`.
        body_mass_kg: ``m_b`` [kg] > 0, mass of the supported body.
        base_mass_kg: mass of the mobile base [kg] > 0: everything that floats on the
            planar bearings except the supported body (air tanks, fans, vertical stage,
            spherical bearing).
        base_yaw_inertia_kgm2: ``I_psi`` [kg m^2] > 0, yaw inertia of the base about its
            vertical axis (the supported body is excluded: the bearing is frictionless).
        cm_offset_m: ``rho`` [m], body frame, from the centre of support to the body's CM.
        vertical_stage_mass_kg: part of ``base_mass_kg`` lifted by the vertical stage with
            the body (bearing, dampers, actuator carriage) [kg], ``0 <= . <= base_mass_kg``.
        gravity_m_s2: ``g`` [m/s^2] >= 0.
        name: label used in messages.
    """

    inertia_support_kgm2: Any
    body_mass_kg: float
    base_mass_kg: float
    base_yaw_inertia_kgm2: float
    cm_offset_m: Any = (0.0, 0.0, 0.0)
    vertical_stage_mass_kg: float = 0.0
    gravity_m_s2: float = STANDARD_GRAVITY
    name: str = "ARPOS"

    def __post_init__(self) -> None:
        n = self.name
        J = check_inertia(self.inertia_support_kgm2, f"{n}: inertia_support_kgm2").copy()
        mb = check_positive(self.body_mass_kg, f"{n}: body_mass_kg", "kg")
        mbase = check_positive(self.base_mass_kg, f"{n}: base_mass_kg", "kg")
        Iz = check_positive(self.base_yaw_inertia_kgm2, f"{n}: base_yaw_inertia_kgm2", "kg m^2")
        rho = as_vector(self.cm_offset_m, 3, f"{n}: cm_offset_m").copy()
        mv = check_nonnegative(self.vertical_stage_mass_kg, f"{n}: vertical_stage_mass_kg", "kg")
        if mv > mbase:
            raise ModelParameterError(
                f"{n}: vertical_stage_mass_kg = {mv!r} kg exceeds base_mass_kg = {mbase!r} kg; "
                "the vertical stage is part of the base"
            )
        g = check_nonnegative(self.gravity_m_s2, f"{n}: gravity_m_s2", "m/s^2")
        J_cm = J - parallel_axis_term(mb, rho)
        try:
            check_inertia(J_cm, f"{n}: J_b - m_b(|rho|^2 I - rho rho^T)")
        except ModelParameterError as exc:
            raise ModelParameterError(
                f"{n}: inertia_support_kgm2 is inconsistent with body_mass_kg = {mb!r} and "
                f"cm_offset_m = {rho.tolist()}: the inertia about the CM it implies is not a "
                f"rigid-body inertia ({exc}). J_b is about the centre of support; if you have "
                "the inertia about the CM use ArposParams.from_cm_inertia"
            ) from None
        J.setflags(write=False)
        rho.setflags(write=False)
        for key, val in (
            ("inertia_support_kgm2", J),
            ("body_mass_kg", mb),
            ("base_mass_kg", mbase),
            ("base_yaw_inertia_kgm2", Iz),
            ("cm_offset_m", rho),
            ("vertical_stage_mass_kg", mv),
            ("gravity_m_s2", g),
        ):
            object.__setattr__(self, key, val)

    @classmethod
    def from_cm_inertia(
        cls,
        inertia_cm_kgm2: Any,
        body_mass_kg: float,
        cm_offset_m: ArrayLike,
        base_mass_kg: float,
        base_yaw_inertia_kgm2: float,
        **kwargs: Any,
    ) -> ArposParams:
        """Build from the inertia about the body's CM (parallel-axis theorem):
        ``J_b = J_cm + m_b (|rho|^2 I - rho rho^T)``."""
        J_cm = check_inertia(inertia_cm_kgm2, "inertia_cm_kgm2")
        mb = check_positive(body_mass_kg, "body_mass_kg", "kg")
        J_b = J_cm + parallel_axis_term(mb, cm_offset_m)
        return cls(
            inertia_support_kgm2=J_b,
            body_mass_kg=mb,
            base_mass_kg=base_mass_kg,
            base_yaw_inertia_kgm2=base_yaw_inertia_kgm2,
            cm_offset_m=cm_offset_m,
            **kwargs,
        )

    @property
    def inertia_cm_kgm2(self) -> Arr:
        """Inertia about the body's own CM [kg m^2] (parallel-axis theorem)."""
        return np.asarray(self.inertia_support_kgm2) - parallel_axis_term(
            self.body_mass_kg, self.cm_offset_m
        )

    @property
    def translational_mass_kg(self) -> Arr:
        """Diagonal of ``M = diag(m_xy, m_xy, m_z)`` [kg] (module docstring)."""
        mxy = self.base_mass_kg + self.body_mass_kg
        mz = self.vertical_stage_mass_kg + self.body_mass_kg
        return np.array([mxy, mxy, mz])


class ArposState(NamedTuple):
    """Numeric ARPOS state, unpacked (module docstring for frames and units)."""

    q_g: Arr
    R_g: Arr
    Om_g: Arr
    psi: float
    psi_dot: float
    b_g: Arr
    nu_g: Arr


@dataclass(frozen=True)
class ArposModel(LayoutMixin):
    """Attitude and translation of one ARPOS simulator (thesis eqs. 10-13, equations.md §6).

    Attributes:
        params: mass properties.
        base_acceleration_torque: include the moment ``-m_b rho x R^T a_s`` of the base
            acceleration ``a_s = R_psi M^-1 (f + f_d)`` on the offset CM (omitted by the
            thesis' eq. 11; default False).
        disturbance: if True, ``p = [tau_ud (3) body, f_d (3) base]``; else ``p`` has size 0.
        quaternion_norm_gain: ``k`` [1/s] >= 0 of the norm-stabilising term
            ``k (1 - q^T q) q`` added to ``q_g'`` (0: exact kinematics).
    """

    params: ArposParams
    base_acceleration_torque: bool = False
    disturbance: bool = False
    quaternion_norm_gain: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.params, ArposParams):
            raise ModelParameterError(
                f"params must be an ArposParams, got {type(self.params).__name__}"
            )
        object.__setattr__(
            self,
            "quaternion_norm_gain",
            check_nonnegative(self.quaternion_norm_gain, "quaternion_norm_gain", "1/s"),
        )

    # ------------------------------------------------------------------ layout
    @property
    def state_layout(self) -> Layout:
        """``(name, size)`` of the state blocks (module docstring)."""
        return (("q_g", 4), ("Om_g", 3), ("psi", 1), ("psi_dot", 1), ("b_g", 3), ("nu_g", 3))

    @property
    def control_layout(self) -> Layout:
        """``(name, size)`` of the inputs: tau_u [N m] body, f [N] base, tau_psi [N m]."""
        return (("tau_u", 3), ("f", 3), ("tau_psi", 1))

    @property
    def parameter_layout(self) -> Layout:
        """``(name, size)`` of ``p``: tau_ud [N m] body, f_d [N] base (or empty)."""
        return (("tau_ud", 3), ("f_d", 3)) if self.disturbance else ()

    @property
    def state_names(self) -> tuple[str, ...]:
        """One label per state entry."""
        xyz = ("x", "y", "z")
        return (
            tuple(f"q_g_{c}" for c in "wxyz")
            + tuple(f"Om_g_{c}" for c in xyz)
            + ("psi", "psi_dot")
            + tuple(f"b_g_{c}" for c in xyz)
            + tuple(f"nu_g_{c}" for c in xyz)
        )

    # ------------------------------------------------------------------ symbolic pieces
    def parts(self, x: Any) -> dict[str, Any]:
        """Split a (symbolic or DM) state into named blocks."""
        return {k: x[s] for k, s in self.state_slices.items()}

    def attitude_base(self, x: Any) -> Any:
        """``R_g`` (body -> base) of state ``x``."""
        return quat_to_rot(x[self.state_slices["q_g"]])

    def attitude_lab(self, x: Any) -> Any:
        """``R = R_psi R_g`` (body -> lab) of state ``x``."""
        return ca.mtimes(heading_rotation(x[self.state_slices["psi"]]), self.attitude_base(x))

    def gravity_direction(self, x: Any) -> Any:
        """``Gamma = R_g^T e3`` (thesis eq. 11): gravity direction in the body frame."""
        return ca.mtimes(self.attitude_base(x).T, _E3)

    def total_rate(self, x: Any) -> Any:
        """``w = Om_g + psi' Gamma`` [rad/s], body angular velocity w.r.t. the lab (thesis 17)."""
        sl = self.state_slices
        return x[sl["Om_g"]] + x[sl["psi_dot"]] * self.gravity_direction(x)

    def lab_velocity(self, x: Any) -> Any:
        """``v_g = R_psi nu_g`` [m/s] (thesis eq. 12), lab frame."""
        sl = self.state_slices
        return ca.mtimes(heading_rotation(x[sl["psi"]]), x[sl["nu_g"]])

    def support_acceleration_lab(self, x: Any, f: Any) -> Any:
        """``a_s = v_g' = R_psi M^-1 f`` [m/s^2], lab frame, for the total base force ``f``."""
        Minv = ca.DM(1.0 / self.params.translational_mass_kg)
        return ca.mtimes(heading_rotation(x[self.state_slices["psi"]]), Minv * f)

    def gravity_torque(self, x: Any) -> Any:
        """``m_b g rho x Gamma`` [N m], body frame (thesis eq. 11)."""
        P = self.params
        rho = ca.DM(np.asarray(P.cm_offset_m))
        return P.body_mass_kg * P.gravity_m_s2 * ca.cross(rho, self.gravity_direction(x))

    def base_acceleration_moment(self, x: Any, f: Any) -> Any:
        """``-m_b rho x R^T a_s`` [N m], body frame: moment of the base acceleration on the
        offset CM for the total base-frame force ``f`` (zero when the option is off)."""
        if not self.base_acceleration_torque:
            return ca.DM.zeros(3, 1)
        P = self.params
        rho = ca.DM(np.asarray(P.cm_offset_m))
        a_body = ca.mtimes(self.attitude_lab(x).T, self.support_acceleration_lab(x, f))
        return -P.body_mass_kg * ca.cross(rho, a_body)

    def xdot(self, x: Any, u: Any, p: Any) -> Any:
        """Right-hand side ``x'`` (module docstring) of SX/MX ``x``, ``u``, ``p``."""
        P = self.params
        sl, cs = self.state_slices, self.control_slices
        q, Om_g, psi_dot, nu_g = x[sl["q_g"]], x[sl["Om_g"]], x[sl["psi_dot"]], x[sl["nu_g"]]
        tau_u, f, tau_psi = u[cs["tau_u"]], u[cs["f"]], u[cs["tau_psi"]]
        if self.disturbance:
            ps = self.parameter_slices
            tau_u = tau_u + p[ps["tau_ud"]]
            f = f + p[ps["f_d"]]
        J = ca.DM(np.asarray(P.inertia_support_kgm2))
        Jinv = ca.DM(np.linalg.inv(P.inertia_support_kgm2))
        Gam = self.gravity_direction(x)
        w = Om_g + psi_dot * Gam
        moment = (
            ca.cross(ca.mtimes(J, w), w)
            + self.gravity_torque(x)
            + tau_u
            + self.base_acceleration_moment(x, f)
        )
        w_dot = ca.mtimes(Jinv, moment)
        psi_ddot = tau_psi / P.base_yaw_inertia_kgm2
        Gam_dot = ca.cross(Gam, Om_g)
        Om_g_dot = w_dot - psi_ddot * Gam - psi_dot * Gam_dot
        q_dot = quat_kinematics(q, Om_g)
        if self.quaternion_norm_gain > 0.0:
            q_dot = q_dot + self.quaternion_norm_gain * (1.0 - ca.dot(q, q)) * q
        Minv = ca.DM(1.0 / P.translational_mass_kg)
        b_dot = self.lab_velocity(x)
        nu_dot = Minv * f - psi_dot * ca.cross(_E3, nu_g)
        return ca.vertcat(q_dot, Om_g_dot, psi_dot, psi_ddot, b_dot, nu_dot)

    # ------------------------------------------------------------------ Functions
    def _symbols(self, sym: str) -> tuple[Any, Any, Any]:
        s = str(sym).upper()
        if s not in ("SX", "MX"):
            raise ModelParameterError(f"sym = {sym!r} is invalid: use 'SX' (default) or 'MX'")
        S = ca.SX if s == "SX" else ca.MX
        return S.sym("x", self.nx), S.sym("u", self.nu), S.sym("p", self.np)

    def ode(self, sym: str = "SX") -> ca.Function:
        """``ode(x, u, p) -> xdot`` (equations.md §0)."""
        x, u, p = self._symbols(sym)
        return ca.Function("arpos_ode", [x, u, p], [self.xdot(x, u, p)], ["x", "u", "p"], ["xdot"])

    def invariants(self, sym: str = "SX") -> ca.Function:
        """``invariants(x) -> (E, Pi_lab, Gamma, w)``.

        ``E = 1/2 w^T J_b w - m_b g rho . Gamma`` [J] (attitude energy, conserved without
        torques for any heading motion), ``Pi_lab = R J_b w`` [N m s] (lab-frame angular
        momentum about the centre of support; its ``e3`` component is conserved, all of it
        when ``rho = 0``), ``Gamma = R_g^T e3`` (unit) and ``w = Om_g + psi' Gamma``.
        """
        x, _, _ = self._symbols(sym)
        P = self.params
        J = ca.DM(np.asarray(P.inertia_support_kgm2))
        w = self.total_rate(x)
        Gam = self.gravity_direction(x)
        rho = ca.DM(np.asarray(P.cm_offset_m))
        E = 0.5 * ca.mtimes([w.T, J, w]) - P.body_mass_kg * P.gravity_m_s2 * ca.dot(rho, Gam)
        Pi_lab = ca.mtimes([self.attitude_lab(x), J, w])
        return ca.Function(
            "arpos_invariants", [x], [E, Pi_lab, Gam, w], ["x"], ["E", "Pi_lab", "Gamma", "w"]
        )

    # ------------------------------------------------------------------ numeric helpers
    def state_from(
        self,
        q_g: ArrayLike = (1.0, 0.0, 0.0, 0.0),
        Om_g: ArrayLike = (0.0, 0.0, 0.0),
        psi: float = 0.0,
        psi_dot: float = 0.0,
        b_g: ArrayLike = (0.0, 0.0, 0.0),
        nu_g: ArrayLike = (0.0, 0.0, 0.0),
    ) -> Arr:
        """Stack a validated numeric state (units and frames: module docstring).

        Raises:
            StateError: non-unit quaternion or non-finite entries.
            DimensionError: wrong sizes.
        """
        q = check_unit_quaternion(q_g, "q_g")
        return np.concatenate(
            [
                q,
                as_vector(Om_g, 3, "Om_g"),
                as_vector(psi, 1, "psi"),
                as_vector(psi_dot, 1, "psi_dot"),
                as_vector(b_g, 3, "b_g"),
                as_vector(nu_g, 3, "nu_g"),
            ]
        )

    def unpack(self, x: ArrayLike) -> ArposState:
        """Split a numeric state into ``ArposState`` (no attitude checks)."""
        xv = as_vector(x, self.nx, "x")
        sl = self.state_slices
        q = xv[sl["q_g"]].copy()
        R_g = np.array(ca.DM(quat_to_rot(q)), dtype=float)
        return ArposState(
            q,
            R_g,
            xv[sl["Om_g"]].copy(),
            float(xv[sl["psi"]][0]),
            float(xv[sl["psi_dot"]][0]),
            xv[sl["b_g"]].copy(),
            xv[sl["nu_g"]].copy(),
        )
