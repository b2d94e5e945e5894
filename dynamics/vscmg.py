"""Spacecraft with n variable-speed control moment gyroscopes (thesis ch. 6, equations.md §7).

Each unit is a gimbal turning about an axis ``g`` fixed in the hub, carrying an axisymmetric
rotor that spins about ``β(α) = cos α β0 + sin α (g × β0)``; the rotor centre of mass may sit
at ``ℓ`` along the spin axis from the gimbal centre of mass (the thesis's generalisation).
The Lagrangian (thesis 37–42, with the α-dependent inertias of equations.md §7)

    T_b = ½ Omᵀ J_b Om
    T_g = ½ ωᵀ J_g(α) ω + ½ m_g |Om × ρ_g|²,                    ω = Om + α' g
    T_r = ½ (ω + γ' β)ᵀ J_r(α) (ω + γ' β) + ½ m_r |Om × ρ_g + ℓ ω × β|²

is built symbolically and handed to the generic Euler–Poincaré builder
(``dynamics.lagrange.EulerPoincareSystem``), which differentiates it: nothing of thesis
eqs. (54)–(60) is expanded by hand. The reference point is the hub centre of mass, as in the
thesis (the translation of the system centre of mass relative to it is not modelled).

Three modes come from the same kinetic energy (``VscmgMode``): the full VSCMG, the
reaction-wheel spacecraft (gimbals locked at ``α = 0``, ``α' ≡ 0``) and the constant-speed
single-gimbal CMG (``γ' = Ω`` held by an ideal rotor-speed loop; ``Ω`` is a parameter).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from dynamics.attitude import Attitude
from dynamics.errors import DimensionError, ModelParameterError
from dynamics.hints import format_array, frozen_array
from dynamics.lagrange import EulerPoincareSystem
from dynamics.layout import LayoutMixin
from dynamics.validation import (
    as_vector,
    check_inertia,
    check_nonnegative,
    check_positive,
    check_rotation,
    check_unit_quaternion,
    check_unit_vector,
)

__all__ = [
    "DesignCondition",
    "Friction",
    "VscmgMode",
    "VscmgSpacecraft",
    "VscmgUnit",
]

#: Per-unit blocks of the state, control and parameters (a scalar fills every unit).
_PER_UNIT = frozenset(
    ("alpha", "gamma", "alpha_dot", "gamma_dot", "tau_gimbal", "tau_rotor", "rotor_speed")
)

#: Tolerance on ``|g · β0|`` for the spin axis to count as orthogonal to the gimbal axis.
ORTHOGONALITY_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class VscmgUnit:
    """One single-gimbal variable-speed CMG (thesis Fig. 12, eqs. 27–36).

    Attributes:
        gimbal_axis: unit gimbal axis ``g``, body frame (fixed in the hub).
        spin_axis0: unit rotor spin axis ``β0 = β(α = 0)``, body frame, ``⊥ g``.
        gimbal_inertia: inertia ``J_g^G`` of the gimbal structure (without rotor) about its
            centre of mass, in the gimbal frame ``[g, β, g × β]`` [kg m^2].
        rotor_spin_inertia: rotor inertia ``I_s`` about its spin axis [kg m^2], > 0.
        rotor_transverse_inertia: rotor inertia ``I_t`` about a transverse axis through its
            centre of mass [kg m^2], > 0, with ``I_s <= 2 I_t`` (triangle inequality).
        gimbal_mass: gimbal mass ``m_g`` [kg], >= 0.
        rotor_mass: rotor mass ``m_r`` [kg], >= 0.
        gimbal_position: gimbal centre of mass ``ρ_g`` from the hub centre of mass, body
            frame [m]; it lies on the gimbal axis, so it is constant.
        rotor_offset: rotor centre-of-mass offset ``ℓ`` along ``β`` from the gimbal centre
            of mass [m] (``ρ_r = ρ_g + ℓ β``); 0 is the classical CMG.
    """

    gimbal_axis: NDArray[np.float64]
    spin_axis0: NDArray[np.float64]
    gimbal_inertia: NDArray[np.float64]
    rotor_spin_inertia: float
    rotor_transverse_inertia: float
    gimbal_mass: float = 0.0
    rotor_mass: float = 0.0
    gimbal_position: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    rotor_offset: float = 0.0

    def __post_init__(self) -> None:
        g = check_unit_vector(self.gimbal_axis, "VscmgUnit.gimbal_axis")
        b0 = check_unit_vector(self.spin_axis0, "VscmgUnit.spin_axis0")
        dot = float(g @ b0)
        if abs(dot) > ORTHOGONALITY_TOL:
            raise ModelParameterError(
                f"VscmgUnit.spin_axis0 = {format_array(b0)} is not orthogonal to gimbal_axis = "
                f"{format_array(g)} (g · β0 = {dot:.3g}, tolerance {ORTHOGONALITY_TOL:g}); the "
                "rotor spin axis must be perpendicular to the gimbal axis (thesis eq. 27): remove "
                "its component along g"
            )
        b0 = b0 - (g @ b0) * g
        b0 /= np.linalg.norm(b0)
        Jg = check_inertia(self.gimbal_inertia, "VscmgUnit.gimbal_inertia")
        i_s = float(self.rotor_spin_inertia)
        if not math.isfinite(i_s) or i_s <= 0.0:
            raise ModelParameterError(
                f"VscmgUnit.rotor_spin_inertia = {self.rotor_spin_inertia!r} kg m^2 is invalid: "
                "it must be a finite number > 0 (a non-positive spin inertia would make the "
                "mass matrix indefinite)"
            )
        i_t = float(self.rotor_transverse_inertia)
        if not math.isfinite(i_t) or i_t <= 0.0:
            raise ModelParameterError(
                f"VscmgUnit.rotor_transverse_inertia = {self.rotor_transverse_inertia!r} kg m^2"
                " is invalid: it must be a finite number > 0 (a non-positive transverse inertia"
                " would make the mass matrix indefinite)"
            )
        if i_s > 2.0 * i_t * (1.0 + 1e-9):
            raise ModelParameterError(
                f"VscmgUnit: rotor_spin_inertia I_s = {i_s:g} exceeds 2 * "
                f"rotor_transverse_inertia = {2 * i_t:g} kg m^2; an axisymmetric rigid rotor "
                "has I_s <= 2 I_t (triangle inequality, equality for a thin disc): check the "
                "units or swap the two values"
            )
        rho = as_vector(self.gimbal_position, 3, "VscmgUnit.gimbal_position")
        ell = float(self.rotor_offset)
        if not math.isfinite(ell):
            raise ModelParameterError(f"VscmgUnit.rotor_offset = {ell!r} m must be finite")
        object.__setattr__(self, "gimbal_axis", frozen_array(g))
        object.__setattr__(self, "spin_axis0", frozen_array(b0))
        object.__setattr__(self, "gimbal_inertia", frozen_array(Jg))
        object.__setattr__(self, "rotor_spin_inertia", i_s)
        object.__setattr__(self, "rotor_transverse_inertia", i_t)
        object.__setattr__(
            self, "gimbal_mass", check_nonnegative(self.gimbal_mass, "VscmgUnit.gimbal_mass", "kg")
        )
        object.__setattr__(
            self, "rotor_mass", check_nonnegative(self.rotor_mass, "VscmgUnit.rotor_mass", "kg")
        )
        object.__setattr__(self, "gimbal_position", frozen_array(rho))
        object.__setattr__(self, "rotor_offset", ell)

    # ------------------------------------------------------------- geometry
    def spin_axis(self, alpha: Any) -> Any:
        """``β(α) = cos α β0 + sin α (g × β0)``, body frame (thesis eqs. 27–28)."""
        t0 = np.cross(self.gimbal_axis, self.spin_axis0)
        return ca.cos(alpha) * ca.DM(self.spin_axis0) + ca.sin(alpha) * ca.DM(t0)

    def gimbal_frame(self, alpha: Any) -> Any:
        """``R_gim(α) = [g, β, g × β]``: gimbal frame → body frame (thesis eq. 27)."""
        g = ca.DM(self.gimbal_axis)
        b = self.spin_axis(alpha)
        return ca.horzcat(g, b, ca.cross(g, b))

    def kinetic_energy(self, omega: Any, alpha: Any, alpha_dot: Any, gamma_dot: Any) -> Any:
        """``T_g + T_r`` of this unit [J] (thesis eqs. 37–39, equations.md §7).

        ``omega`` is the hub angular velocity (body frame, rad/s), ``alpha`` the gimbal
        angle [rad], ``alpha_dot``/``gamma_dot`` gimbal and rotor rates [rad/s]. Works on SX
        symbols and on numbers.
        """
        g = ca.DM(self.gimbal_axis)
        rho = ca.DM(self.gimbal_position)
        Rg = self.gimbal_frame(alpha)
        b = Rg[:, 1]
        Jg = ca.mtimes([Rg, ca.DM(self.gimbal_inertia), Rg.T])
        i_s, i_t = self.rotor_spin_inertia, self.rotor_transverse_inertia
        Jr = i_t * ca.DM.eye(3) + (i_s - i_t) * ca.mtimes(b, b.T)
        w = omega + alpha_dot * g
        wr = w + gamma_dot * b
        v_g = ca.cross(omega, rho)
        v_r = v_g + self.rotor_offset * ca.cross(w, b)
        return (
            0.5 * ca.dot(w, ca.mtimes(Jg, w))
            + 0.5 * self.gimbal_mass * ca.dot(v_g, v_g)
            + 0.5 * ca.dot(wr, ca.mtimes(Jr, wr))
            + 0.5 * self.rotor_mass * ca.dot(v_r, v_r)
        )

    def critical_gimbal_angles(self) -> tuple[float, ...]:
        """Gimbal angles at which the two rows of ``B(α)`` are linearly dependent (79–86).

        Derived from the model's mass matrix in the gimbal frame ``(g, β, t = g × β)``: the
        gimbal row is ``b_α = (J_g + J_r) g + m_r ℓ [(ρ_g·β + ℓ) g − (ρ_g·g) β]`` and the
        rotor row is ``b_γ = I_s β``. They are parallel iff ``J^G_tg = 0`` and
        ``ρ_g · β(α) = −(J^G_gg + I_t + m_r ℓ²) / (m_r ℓ)``; returns the (0, 1 or 2) angles
        in ``(−π, π]`` that solve it. The classical CMG (``ℓ = 0``) has none.
        """
        m_l = self.rotor_mass * self.rotor_offset
        if m_l == 0.0 or abs(self.gimbal_inertia[2, 0]) > 1e-12 * np.max(self.gimbal_inertia):
            return ()
        c = -(
            self.gimbal_inertia[0, 0]
            + self.rotor_transverse_inertia
            + self.rotor_mass * self.rotor_offset**2
        ) / m_l
        t0 = np.cross(self.gimbal_axis, self.spin_axis0)
        a = float(self.gimbal_position @ self.spin_axis0)
        b = float(self.gimbal_position @ t0)
        r = math.hypot(a, b)
        if r == 0.0 or abs(c) > r:
            return ()
        phi, d = math.atan2(b, a), math.acos(max(-1.0, min(1.0, c / r)))
        wrap = [math.remainder(phi + s * d, 2 * math.pi) for s in (1.0, -1.0)]
        return tuple(sorted(set(wrap))) if d > 0.0 else (wrap[0],)

    def spin_coupling(self) -> float:
        """``λ = (J^G_βg − m_r ℓ ρ_g·g) / I_s``: the rotor component of the null vector
        ``κ = (1, −λ)`` of ``Bᵀ`` when the rows are dependent (the quantity of thesis eq. 86,
        a condition on ``ρ_g``). ``λ ≠ 0`` means the momentum-free motion involves the rotor.
        """
        return float(
            (
                self.gimbal_inertia[1, 0]
                - self.rotor_mass * self.rotor_offset * (self.gimbal_position @ self.gimbal_axis)
            )
            / self.rotor_spin_inertia
        )


@dataclass(frozen=True)
class Friction:
    """Internal bearing friction, the same for every unit (thesis eq. 69).

    The friction torque on a rate ``w`` is ``c w + f tanh(w / smoothing_rate)``
    (viscous plus smooth Coulomb).

    Attributes:
        gimbal_viscous: gimbal viscous coefficient ``c_g`` [N m s/rad], >= 0.
        gimbal_coulomb: gimbal Coulomb level ``f_g`` [N m], >= 0.
        rotor_viscous: rotor viscous coefficient ``c_r`` [N m s/rad], >= 0.
        rotor_coulomb: rotor Coulomb level ``f_r`` [N m], >= 0.
        smoothing_rate: rate scale of the tanh smoothing [rad/s], > 0.
    """

    gimbal_viscous: float = 0.0
    gimbal_coulomb: float = 0.0
    rotor_viscous: float = 0.0
    rotor_coulomb: float = 0.0
    smoothing_rate: float = 1e-2

    def __post_init__(self) -> None:
        for name, unit in (
            ("gimbal_viscous", "N m s/rad"),
            ("gimbal_coulomb", "N m"),
            ("rotor_viscous", "N m s/rad"),
            ("rotor_coulomb", "N m"),
        ):
            v = check_nonnegative(getattr(self, name), f"Friction.{name}", unit)
            object.__setattr__(self, name, v)
        object.__setattr__(
            self,
            "smoothing_rate",
            check_positive(self.smoothing_rate, "Friction.smoothing_rate", "rad/s"),
        )

    def gimbal_torque(self, rate: Any) -> Any:
        """Gimbal friction torque [N m] opposing the gimbal rate (subtract it)."""
        return self.gimbal_viscous * rate + self.gimbal_coulomb * ca.tanh(
            rate / self.smoothing_rate
        )

    def rotor_torque(self, rate: Any) -> Any:
        """Rotor friction torque [N m] opposing the rotor rate (subtract it)."""
        return self.rotor_viscous * rate + self.rotor_coulomb * ca.tanh(rate / self.smoothing_rate)


class VscmgMode(enum.Enum):
    """Which degrees of freedom of the units are free (equations.md §7, special cases)."""

    #: Gimbal and rotor both free: ``u = [τ_g (n), τ_r (n)]``.
    VSCMG = "vscmg"
    #: Gimbals locked at ``α = 0`` (``β = β0``, ``α' ≡ 0``): ``u = τ_r (n)``.
    REACTION_WHEEL = "reaction_wheel"
    #: Rotor speed ``γ' = Ω`` held by an ideal loop (``Ω`` in ``p``): ``u = τ_g (n)``.
    CONSTANT_SPEED_CMG = "constant_speed_cmg"


@dataclass(frozen=True)
class DesignCondition:
    """Rank check of the coupling block ``B_i(α)`` of one unit (thesis eqs. 79–86).

    Attributes:
        alignment: ``|b_α × b_γ| / (|b_α| |b_γ|)``, the sine of the angle between the two
            rows of ``B_i`` (0 when ``|b_α| <= tol |b_γ|``); 0 iff they are dependent
            (``B_iᵀ`` has a 1-D null space).
        rows_dependent: ``alignment <= tol``.
        null_vector: unit ``κ = (α', γ')`` with ``B_iᵀ κ = 0`` when the rows are dependent
            (such unit rates add no hub angular momentum at ``Om = 0``), else ``None``.
        spin_coupling: ``λ`` of ``VscmgUnit.spin_coupling`` (thesis eq. 86's quantity).
        condition_86: ``λ ≠ 0``: the null direction involves the rotor rate.
    """

    alignment: float
    rows_dependent: bool
    null_vector: NDArray[np.float64] | None
    spin_coupling: float
    condition_86: bool


@dataclass(frozen=True, eq=False)
class VscmgSpacecraft(LayoutMixin):
    """Rigid hub with ``n >= 1`` VSCMG units (thesis §6.5, equations.md §7).

    State (``state_layout``): ``[q_wxyz (4) | R (9), omega (3), alpha (n)?,
    gamma (n)?, alpha_dot (n)?, gamma_dot (n)?]``; ``alpha``/``alpha_dot`` are absent in
    ``REACTION_WHEEL`` mode, ``gamma_dot`` in ``CONSTANT_SPEED_CMG`` mode, ``gamma`` unless
    ``include_rotor_angles`` (it is cyclic, thesis eq. 65). ``omega`` is the hub angular
    velocity in the body frame [rad/s], angles in rad.

    Control ``u`` (``control_layout``): gimbal torques ``tau_gimbal`` (n) and/or rotor
    torques ``tau_rotor`` (n) [N m]. Parameters ``p`` (``parameter_layout``): external moment
    ``tau_ext`` on the spacecraft, body frame (3) [N m] (gravity gradient, disturbances), and in
    ``CONSTANT_SPEED_CMG`` mode the held rotor speeds ``rotor_speed`` (n) [rad/s].

    Attributes:
        hub_mass: hub mass [kg] (reported by ``total_mass``; the hub centre of mass is the
            reference point, so it does not enter the attitude dynamics).
        hub_inertia: hub inertia ``J_b`` about its centre of mass, body frame [kg m^2].
        units: the VSCMG units (at least one).
        friction: internal bearing friction (eq. 69), none by default.
        mode: which unit degrees of freedom are free.
        attitude: attitude parameterisation in the state.
        include_rotor_angles: keep the cyclic rotor angles ``γ`` in the state.
    """

    hub_mass: float
    hub_inertia: NDArray[np.float64]
    units: tuple[VscmgUnit, ...]
    friction: Friction = field(default_factory=Friction)
    mode: VscmgMode = VscmgMode.VSCMG
    attitude: Attitude = Attitude.QUATERNION
    include_rotor_angles: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "hub_mass", check_positive(self.hub_mass, "VscmgSpacecraft.hub_mass", "kg")
        )
        J = frozen_array(check_inertia(self.hub_inertia, "VscmgSpacecraft.hub_inertia"))
        object.__setattr__(self, "hub_inertia", J)
        if isinstance(self.units, VscmgUnit):
            raise DimensionError(
                "VscmgSpacecraft.units must be a sequence of VscmgUnit; wrap a single unit "
                "as (unit,)"
            )
        units = tuple(self.units)
        if len(units) == 0:
            raise DimensionError(
                "VscmgSpacecraft.units is empty: at least one VSCMG unit is required (n >= 1);"
                " for a spacecraft without actuators use the rigid-body model"
            )
        for i, unit in enumerate(units):
            if not isinstance(unit, VscmgUnit):
                raise ModelParameterError(
                    f"VscmgSpacecraft.units[{i}] is a {type(unit).__name__}, not a VscmgUnit"
                )
        object.__setattr__(self, "units", units)
        if not isinstance(self.friction, Friction):
            raise ModelParameterError("VscmgSpacecraft.friction must be a Friction instance")
        if not isinstance(self.mode, VscmgMode):
            raise ModelParameterError(f"mode = {self.mode!r}; use a VscmgMode member")
        if not isinstance(self.attitude, Attitude):
            raise ModelParameterError(f"attitude = {self.attitude!r}; use an Attitude member")
        if self.include_rotor_angles and self.mode is VscmgMode.CONSTANT_SPEED_CMG:
            raise ModelParameterError(
                "include_rotor_angles is not available in CONSTANT_SPEED_CMG mode (the rotor "
                "rate is a parameter, not a state); use VscmgMode.VSCMG to track rotor angles"
            )

    # ----------------------------------------------------------------- layout
    @property
    def n(self) -> int:
        """Number of units."""
        return len(self.units)

    @property
    def total_mass(self) -> float:
        """Hub plus gimbal and rotor masses [kg]."""
        return self.hub_mass + sum(u.gimbal_mass + u.rotor_mass for u in self.units)

    @property
    def _gimbals_free(self) -> bool:
        return self.mode is not VscmgMode.REACTION_WHEEL

    @property
    def _rotors_free(self) -> bool:
        return self.mode is not VscmgMode.CONSTANT_SPEED_CMG

    @property
    def state_layout(self) -> tuple[tuple[str, int], ...]:
        """``(name, size)`` of the state slices, in order."""
        n = self.n
        lay: list[tuple[str, int]] = [(self.attitude.state_name, self.attitude.size)]
        lay.append(("omega", 3))
        if self._gimbals_free:
            lay.append(("alpha", n))
        if self.include_rotor_angles:
            lay.append(("gamma", n))
        if self._gimbals_free:
            lay.append(("alpha_dot", n))
        if self._rotors_free:
            lay.append(("gamma_dot", n))
        return tuple(lay)

    @property
    def control_layout(self) -> tuple[tuple[str, int], ...]:
        """``(name, size)`` of the control slices."""
        lay = []
        if self._gimbals_free:
            lay.append(("tau_gimbal", self.n))
        if self._rotors_free:
            lay.append(("tau_rotor", self.n))
        return tuple(lay)

    @property
    def parameter_layout(self) -> tuple[tuple[str, int], ...]:
        """``(name, size)`` of the parameter slices."""
        lay = [("tau_ext", 3)]
        if self.mode is VscmgMode.CONSTANT_SPEED_CMG:
            lay.append(("rotor_speed", self.n))
        return tuple(lay)

    def _pack(
        self, layout: Sequence[tuple[str, int]], values: dict[str, Any], what: str
    ) -> NDArray[np.float64]:
        names = [k for k, _ in layout]
        unknown = [k for k in values if k not in names]
        if unknown:
            raise DimensionError(
                f"{what}: unknown entries {unknown} for mode {self.mode.value}; valid: {names}"
            )
        parts = []
        for name, size in layout:
            v = values.get(name)
            if v is None:
                parts.append(np.zeros(size))
                continue
            arr = np.asarray(v, dtype=float)
            if arr.ndim == 0 and name in _PER_UNIT:
                arr = np.full(size, float(arr))
            parts.append(as_vector(arr, size, f"{what}.{name}"))
        return np.concatenate(parts)

    def state(self, **values: Any) -> NDArray[np.float64]:
        """Numeric state from named blocks (see ``state_layout``): missing blocks are zero,
        the attitude defaults to the identity (``R`` accepts a 3x3 matrix), a scalar
        fills a per-unit block. Sizes, unit norm and orthogonality are checked."""
        att = self.attitude.state_name
        if att not in values:
            values[att] = (
                np.array([1.0, 0, 0, 0])
                if self.attitude is Attitude.QUATERNION
                else np.eye(3).reshape(-1, order="F")
            )
        elif self.attitude is Attitude.QUATERNION:
            values[att] = check_unit_quaternion(values[att], att)
        else:
            R = check_rotation(np.asarray(values[att], dtype=float).reshape(3, 3, order="F"))
            values[att] = R.reshape(-1, order="F")
        return self._pack(self.state_layout, values, "state")

    def control(self, **values: Any) -> NDArray[np.float64]:
        """Numeric control vector from ``tau_gimbal`` and/or ``tau_rotor`` [N m]."""
        return self._pack(self.control_layout, values, "control")

    def parameters(self, **values: Any) -> NDArray[np.float64]:
        """Numeric parameter vector from ``tau_ext`` [N m] and ``rotor_speed`` [rad/s]."""
        return self._pack(self.parameter_layout, values, "parameters")

    # ------------------------------------------------------------ symbolics
    @cached_property
    def _sym(self) -> dict[str, ca.SX]:
        n = self.n
        return {
            "omega": ca.SX.sym("omega", 3),
            "alpha": ca.SX.sym("alpha", n),
            "gamma": ca.SX.sym("gamma", n),
            "alpha_dot": ca.SX.sym("alpha_dot", n),
            "gamma_dot": ca.SX.sym("gamma_dot", n),
            "tau_gimbal": ca.SX.sym("tau_gimbal", n),
            "tau_rotor": ca.SX.sym("tau_rotor", n),
            "tau_ext": ca.SX.sym("tau_ext", 3),
            "rotor_speed": ca.SX.sym("rotor_speed", n),
        }

    def _kinetic_energy_expr(
        self, omega: Any, alpha: Any, alpha_dot: Any, gamma_dot: Any
    ) -> Any:
        """Total kinetic energy ``T = T_b + Σ_i (T_g,i + T_r,i)`` (thesis eqs. 37–41, 87)."""
        T = 0.5 * ca.dot(omega, ca.mtimes(ca.DM(self.hub_inertia), omega))
        for i, unit in enumerate(self.units):
            T += unit.kinetic_energy(omega, alpha[i], alpha_dot[i], gamma_dot[i])
        return T

    @cached_property
    def _full_T(self) -> ca.SX:
        s = self._sym
        return self._kinetic_energy_expr(s["omega"], s["alpha"], s["alpha_dot"], s["gamma_dot"])

    def _mode_substitution(self, expr: ca.SX) -> ca.SX:
        """Replace the coordinates a mode removes: locked gimbals or held rotor speed."""
        s = self._sym
        if self.mode is VscmgMode.REACTION_WHEEL:
            zero = ca.SX.zeros(self.n)
            return ca.substitute(
                [expr], [s["alpha"], s["alpha_dot"]], [zero, zero]
            )[0]
        if self.mode is VscmgMode.CONSTANT_SPEED_CMG:
            return ca.substitute(expr, s["gamma_dot"], s["rotor_speed"])
        return expr

    @cached_property
    def system(self) -> EulerPoincareSystem:
        """The Euler–Poincaré system that the generic builder derives (dynamics.lagrange)."""
        s = self._sym
        n = self.n
        fr = self.friction
        shape: list[ca.SX] = []
        rate: list[ca.SX] = []
        force: list[ca.SX] = []
        names: list[str] = []
        u: list[ca.SX] = []
        if self._gimbals_free:
            shape.append(s["alpha"])
            rate.append(s["alpha_dot"])
            force.append(s["tau_gimbal"] - fr.gimbal_torque(s["alpha_dot"]))
            names += [f"alpha{i}" for i in range(n)]
            u.append(s["tau_gimbal"])
        if self._rotors_free:
            shape.append(s["gamma"])
            rate.append(s["gamma_dot"])
            force.append(s["tau_rotor"] - fr.rotor_torque(s["gamma_dot"]))
            names += [f"gamma{i}" for i in range(n)]
            u.append(s["tau_rotor"])
        p = [s["tau_ext"]]
        if self.mode is VscmgMode.CONSTANT_SPEED_CMG:
            p.append(s["rotor_speed"])
        first_gamma = n if self._gimbals_free else 0
        cyclic = (
            ()
            if self.include_rotor_angles or not self._rotors_free
            else tuple(range(first_gamma, first_gamma + n))
        )
        return EulerPoincareSystem(
            omega=s["omega"],
            shape=ca.vertcat(*shape),
            shape_rate=ca.vertcat(*rate),
            lagrangian=self._mode_substitution(self._full_T),
            u=ca.vertcat(*u),
            p=ca.vertcat(*p),
            body_moment=s["tau_ext"],
            shape_force=ca.vertcat(*force),
            cyclic=cyclic,
            attitude=self.attitude,
            shape_names=tuple(names),
        )

    # --------------------------------------------------------------- functions
    @cached_property
    def ode(self) -> ca.Function:
        """``ode(x, u, p) -> xdot`` (thesis eqs. 63–69 with R' = R Om^, equations.md §7)."""
        return self.system.ode

    @cached_property
    def mass_matrix(self) -> ca.Function:
        """Full mass matrix ``M(α)`` (3+2n)x(3+2n) of thesis eq. (87), velocity ordering
        ``(Om, α'_1, γ'_1, …, α'_n, γ'_n)``; input ``alpha`` (n), output ``M``."""
        s = self._sym
        v = [s["omega"]]
        for i in range(self.n):
            v += [s["alpha_dot"][i], s["gamma_dot"][i]]
        M = ca.hessian(self._full_T, ca.vertcat(*v))[0]
        return ca.Function("mass_matrix", [s["alpha"]], [M], ["alpha"], ["M"])

    @cached_property
    def momentum_map(self) -> ca.Function:
        """``K_T(α)`` (3x3) and the connection ``𝒜(α)`` (3x2n) with ``Π = K_T Om + 𝒜 P``,
        ``P = (p_α1, p_γ1, …)`` (thesis eqs. 76–77, 91–92); input ``alpha``."""
        alpha = ca.SX.sym("alpha", self.n)
        M = self.mass_matrix(alpha)
        B = M[3:, :3]
        Jgr = M[3:, 3:]
        A = ca.solve(Jgr, B).T
        KT = M[:3, :3] - ca.mtimes(A, B)
        return ca.Function("momentum_map", [alpha], [KT, A], ["alpha"], ["K_T", "A"])

    @cached_property
    def momenta(self) -> ca.Function:
        """Angular momenta from the state: ``Pi_body = ∂T/∂Om`` (eq. 66), ``Pi_inertial =
        R Π``, and the unit momenta ``p_alpha = ∂T/∂α'``, ``p_gamma = ∂T/∂γ'`` (n each,
        eqs. 70–71); inputs ``x, p``."""
        s = self._sym
        T = self._full_T
        Pi = self._mode_substitution(ca.gradient(T, s["omega"]))
        pa = self._mode_substitution(ca.gradient(T, s["alpha_dot"]))
        pg = self._mode_substitution(ca.gradient(T, s["gamma_dot"]))
        sysm = self.system
        R = sysm.rotation_matrix(sysm.x)
        return ca.Function(
            "momenta",
            [sysm.x, sysm.p],
            [Pi, ca.mtimes(R, Pi), pa, pg],
            ["x", "p"],
            ["Pi_body", "Pi_inertial", "p_alpha", "p_gamma"],
        )

    @cached_property
    def kinetic_energy(self) -> ca.Function:
        """Kinetic energy ``T`` [J] (eq. 41) from ``x, p``."""
        sysm = self.system
        T = self._mode_substitution(self._full_T)
        return ca.Function("kinetic_energy", [sysm.x, sysm.p], [T], ["x", "p"], ["T"])

    @cached_property
    def rotor_loop_torque(self) -> ca.Function:
        """``CONSTANT_SPEED_CMG`` only: rotor torques ``τ_r = d p_γ/dt`` (eq. 68) the ideal
        speed loop applies to hold ``γ' = Ω``; inputs ``x, u, p``, output ``tau_rotor``."""
        if self.mode is not VscmgMode.CONSTANT_SPEED_CMG:
            raise ModelParameterError(
                "rotor_loop_torque exists only in VscmgMode.CONSTANT_SPEED_CMG; in the other "
                "modes the rotor torque is a control input"
            )
        sysm = self.system
        s = self._sym
        pg = self._mode_substitution(ca.gradient(self._full_T, s["gamma_dot"]))
        xdot = sysm.ode(sysm.x, sysm.u, sysm.p)
        tau = ca.jtimes(pg, sysm.x, xdot)
        return ca.Function(
            "rotor_loop_torque", [sysm.x, sysm.u, sysm.p], [tau], ["x", "u", "p"], ["tau_rotor"]
        )

    def design_condition(self, unit: int, alpha: float, tol: float = 1e-9) -> DesignCondition:
        """Check whether the rows of ``B_i(α)`` (thesis eq. 74) are linearly dependent.

        ``B_i`` is read off the automatically differentiated mass matrix (eq. 87); ``alpha``
        is the gimbal angle of unit ``unit`` [rad] (the other units do not enter ``B_i``).
        See ``VscmgUnit.critical_gimbal_angles`` for where it happens and
        ``VscmgUnit.spin_coupling`` for the quantity of eq. (86).
        """
        if not 0 <= unit < self.n:
            raise DimensionError(f"unit index {unit} out of range for {self.n} units")
        a = np.zeros(self.n)
        a[unit] = float(alpha)
        M = np.array(self.mass_matrix(a))
        B = M[3 + 2 * unit : 5 + 2 * unit, :3]
        ba, bg = B[0], B[1]
        na, ng = np.linalg.norm(ba), np.linalg.norm(bg)
        # b_α = 0 (up to round-off relative to b_γ = I_s β) counts as dependent rows
        align = float(np.linalg.norm(np.cross(ba, bg)) / (na * ng)) if na > tol * ng else 0.0
        dependent = align <= tol
        null = None
        if dependent:
            kappa = np.array([1.0, -(ba @ bg) / (bg @ bg)])
            null = kappa / np.linalg.norm(kappa)
        lam = self.units[unit].spin_coupling()
        return DesignCondition(
            alignment=align,
            rows_dependent=bool(dependent),
            null_vector=null,
            spin_coupling=lam,
            condition_86=bool(abs(lam) > tol),
        )
