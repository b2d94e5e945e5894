"""Weighted minimum-norm VSCMG steering with singularity blending (Schaub, Vadali & Junkins 1998).

The law maps a commanded body torque ``L_r`` to gimbal rates ``α'_cmd`` and rotor
accelerations ``γ''_cmd``. Its torque Jacobians are read off the model's own angular
momentum ``Π = ∂T/∂Om`` (equations.md §7, thesis eq. 66), so the law is consistent with the
full Lagrangian dynamics that ``VscmgSpacecraft.ode`` integrates.

Derivation (from equations.md §7, thesis eq. 63). ``Π(α, Om, α', γ')`` is linear in the
velocities, so along a motion

    Π' = J_lock Om' + C α' + G α'' + D γ''                     (total derivative)
    J_lock = ∂Π/∂Om,  C = ∂Π/∂α,  G = ∂Π/∂α',  D = ∂Π/∂γ'      (3x3, 3xn, 3xn, 3xn)

and with ``Π' = Π × Om + τ_ext`` (eq. 63)

    J_lock(α) Om' + Om × Π = τ_ext + L,      L = −(C α' + D γ'' + G α'')        (★)

``L`` is the torque the units exert on the spacecraft: what an attitude controller asks
for when it writes ``J Om' + Om × H = L_r`` (Schaub, Vadali & Junkins 1998, equations of motion, and
Schaub & Junkins, *Analytical Mechanics of Space Systems*, ch. "VSCMG"). For the classical
unit (gimbal inertia symmetric about ``g``, ``ρ_g = ℓ = 0``) ``D = [I_s β_i]`` (the
reaction-wheel Jacobian) and, at ``Om = 0``, ``C = [I_s γ'_i (g_i × β_i)]`` (the CMG
Jacobian, ``h_s,i × g_i`` up to sign); in general ``C`` also carries
``(∂J_lock/∂α) Om`` and the gimbal and offset-rotor terms, all by automatic
differentiation. The gimbal-acceleration term ``G α''`` is neglected by the steering law
(as in the paper); the servo (``gimbal_servo``) can hand it to the wheels.

Steering (Schaub et al. 1998, "velocity-based steering law"). With ``η = (γ'', α')`` (2n) and
``Q = [D, C]`` the law solves ``Q η = −L_r`` in the weighted minimum-norm sense

    η = W Qᵀ (Q W Qᵀ + λ 1)⁻¹ (−L_r),   W = diag(W_s,1..n, W_g,1..n)
    W_s,i = W_s,i⁰ exp(−μ δ),            δ = det(C Cᵀ) / h⁶

so the rotors (reaction-wheel mode) take over as the CMG singularity measure ``δ``
(dimensionless; ``h²`` is the mean squared column norm of ``C`` unless a reference momentum
is given, i.e. ``h`` is the rotor momentum ``I_s |γ'|`` of equal classical units) goes to
zero. ``λ = λ₀ exp(−μ_λ δ) tr(Q W Qᵀ)/3`` is an optional singularity-robust damping
(Nakamura & Hanafusa 1986; Bedrossian, Paradiso & Bergmann 1990, with the scale made
relative to ``Q W Qᵀ``); ``λ₀ = 0`` makes ``Q η = −L_r`` exact whenever ``Q W Qᵀ`` is
invertible. ``SteeringLaw.CMG`` uses ``Q = C`` (plain weighted Moore–Penrose inverse, or
the SR inverse with damping), ``SteeringLaw.REACTION_WHEEL`` uses ``Q = D``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynamics.errors import DimensionError, ModelParameterError
from dynamics.validation import as_vector, check_nonnegative, check_positive
from dynamics.vscmg import VscmgMode, VscmgSpacecraft

__all__ = [
    "SteeringCommand",
    "SteeringLaw",
    "VscmgSteering",
    "default_parameters",
    "torque_jacobians",
]

#: Floor on ``h²`` [(N m s)²] in the singularity measure (only reached with stopped rotors).
_H2_FLOOR = 1e-30


class SteeringLaw(enum.Enum):
    """Which unit rates the steering law uses (Schaub et al. 1998)."""

    #: Gimbal rates and rotor accelerations, rotor weights blended by ``δ``.
    VSCMG = "vscmg"
    #: Gimbal rates only: weighted Moore–Penrose (``damping = 0``) or SR inverse.
    CMG = "cmg"
    #: Rotor accelerations only (reaction-wheel mode), gimbals held.
    REACTION_WHEEL = "reaction_wheel"


def _require_model(model: Any, what: str) -> VscmgSpacecraft:
    if not isinstance(model, VscmgSpacecraft):
        raise ModelParameterError(
            f"{what}.model is a {type(model).__name__}; pass a dynamics.vscmg.VscmgSpacecraft"
        )
    return model


def default_parameters(model: VscmgSpacecraft, p: ArrayLike | None) -> NDArray[np.float64]:
    """``p`` as a checked vector; ``None`` means no external moment (only when the model has
    no other parameters, i.e. not in ``CONSTANT_SPEED_CMG`` mode)."""
    if p is None:
        if model.mode is VscmgMode.CONSTANT_SPEED_CMG:
            raise DimensionError(
                "p: a CONSTANT_SPEED_CMG model needs its rotor speeds in p; build it with "
                "model.parameters(rotor_speed=...)"
            )
        return np.zeros(model.np)
    return as_vector(p, model.np, "p")


def torque_jacobians(model: VscmgSpacecraft) -> ca.Function:
    """Torque Jacobians of the units from the model's angular momentum (module docstring ★).

    Returns the SX Function ``(x, p) -> (J_lock, C, D, G)``: ``J_lock = ∂Π/∂Om`` (3x3)
    [kg m^2], ``C = ∂Π/∂α`` (3xn) [N m s / rad], ``D = ∂Π/∂γ'`` (3xn) [kg m^2] and
    ``G = ∂Π/∂α'`` (3xn) [kg m^2], body frame, where ``Π`` is ``model.momenta``'s
    ``Pi_body`` (thesis eq. 66). A block whose coordinate the mode removes is zero, except
    ``D`` in ``CONSTANT_SPEED_CMG`` mode, taken with respect to the held ``rotor_speed``.
    """
    x = ca.SX.sym("x", model.nx)
    p = ca.SX.sym("p", model.np)
    Pi = model.momenta(x, p)[0]
    dPi_dx = ca.jacobian(Pi, x)
    layout = dict(model.state_layout)
    zero = ca.SX.zeros(3, model.n)

    def block(name: str) -> ca.SX:
        return dPi_dx[:, model.state_slice(name)] if name in layout else zero

    D = block("gamma_dot")
    if model.mode is VscmgMode.CONSTANT_SPEED_CMG:
        D = ca.jacobian(Pi, p)[:, 3 : 3 + model.n]  # p = (tau_ext, rotor_speed)
    return ca.Function(
        "torque_jacobians",
        [x, p],
        [block("omega"), block("alpha"), D, block("alpha_dot")],
        ["x", "p"],
        ["J_lock", "C", "D", "G"],
    )


def _per_unit(value: Any, n: int, name: str) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.ndim != 1 or arr.size != n:
        raise DimensionError(
            f"{name}: expected a scalar or one weight per unit ({n}), got shape {arr.shape}"
        )
    for i, v in enumerate(arr):
        check_nonnegative(v, f"{name}[{i}]")
    return arr


@dataclass(frozen=True)
class SteeringCommand:
    """One output of the steering law.

    Attributes:
        gimbal_rate: commanded gimbal rates ``α'_cmd`` (n) [rad/s].
        rotor_acceleration: commanded rotor accelerations ``γ''_cmd`` (n) [rad/s^2].
        singularity: CMG singularity measure ``δ = det(C Cᵀ)/h⁶`` (dimensionless, 0 at a
            singular gimbal configuration).
        rotor_weights: effective rotor weights ``W_s,i`` of this step (``W_s⁰ exp(−μ δ)``
            for ``VSCMG``, ``W_s⁰`` for ``REACTION_WHEEL``, zero for ``CMG``).
        torque: torque the command realises to first order, ``−(D γ'' + C α')`` (3) [N m],
            body frame (equals ``L_r`` without damping and away from rank loss).
    """

    gimbal_rate: NDArray[np.float64]
    rotor_acceleration: NDArray[np.float64]
    singularity: float
    rotor_weights: NDArray[np.float64]
    torque: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class VscmgSteering:
    """Weighted minimum-norm steering law with singularity blending (module docstring).

    Attributes:
        model: the spacecraft; ``SteeringLaw.VSCMG`` needs ``VscmgMode.VSCMG``, ``CMG``
            needs free gimbals, ``REACTION_WHEEL`` free rotors.
        law: which unit rates are used.
        rotor_weight: ``W_s⁰`` (scalar or n), >= 0: rotor weight at a CMG singularity
            (Schaub et al.: 2). ``η`` minimises ``ηᵀ W⁻¹ η``, so the weights set how
            rotor accelerations [rad/s^2] are traded against gimbal rates [rad/s].
        gimbal_weight: ``W_g`` (scalar or n), >= 0 (Schaub et al.: 1).
        singularity_gain: ``μ`` in ``W_s = W_s⁰ exp(−μ δ)``, >= 0 (Schaub et al.: 10).
        damping: ``λ₀`` of the singularity-robust inverse, >= 0 (dimensionless, relative
            to ``tr(Q W Qᵀ)/3``); 0 is the exact weighted minimum-norm inverse.
        damping_decay: ``μ_λ`` in ``λ = λ₀ exp(−μ_λ δ)``, >= 0.
        momentum_ref_Nms: reference momentum ``h`` [N m s] normalising ``δ``; ``None``
            takes ``h² = tr(C Cᵀ)/n`` at every step.
    """

    model: VscmgSpacecraft
    law: SteeringLaw = SteeringLaw.VSCMG
    rotor_weight: Any = 2.0
    gimbal_weight: Any = 1.0
    singularity_gain: float = 10.0
    damping: float = 0.0
    damping_decay: float = 10.0
    momentum_ref_Nms: float | None = None

    def __post_init__(self) -> None:
        model = _require_model(self.model, "VscmgSteering")
        if not isinstance(self.law, SteeringLaw):
            raise ModelParameterError(f"law = {self.law!r}; use a SteeringLaw member")
        need = {
            SteeringLaw.VSCMG: (VscmgMode.VSCMG,),
            SteeringLaw.CMG: (VscmgMode.VSCMG, VscmgMode.CONSTANT_SPEED_CMG),
            SteeringLaw.REACTION_WHEEL: (VscmgMode.VSCMG, VscmgMode.REACTION_WHEEL),
        }[self.law]
        if model.mode not in need:
            raise ModelParameterError(
                f"SteeringLaw.{self.law.name} cannot steer a model in mode "
                f"{model.mode.value}: it needs one of {[m.value for m in need]}"
            )
        n = model.n
        ws = _per_unit(self.rotor_weight, n, "VscmgSteering.rotor_weight")
        wg = _per_unit(self.gimbal_weight, n, "VscmgSteering.gimbal_weight")
        used = {
            SteeringLaw.VSCMG: np.concatenate([ws, wg]),
            SteeringLaw.CMG: wg,
            SteeringLaw.REACTION_WHEEL: ws,
        }[self.law]
        if not np.any(used > 0.0):
            raise ModelParameterError(
                f"VscmgSteering: every weight that SteeringLaw.{self.law.name} uses is zero; "
                "give at least one positive rotor_weight or gimbal_weight"
            )
        object.__setattr__(self, "rotor_weight", ws)
        object.__setattr__(self, "gimbal_weight", wg)
        for name in ("singularity_gain", "damping", "damping_decay"):
            object.__setattr__(
                self, name, check_nonnegative(getattr(self, name), f"VscmgSteering.{name}")
            )
        if self.momentum_ref_Nms is not None:
            object.__setattr__(
                self,
                "momentum_ref_Nms",
                check_positive(self.momentum_ref_Nms, "VscmgSteering.momentum_ref_Nms", "N m s"),
            )

    @property
    def n(self) -> int:
        """Number of units."""
        return self.model.n

    @cached_property
    def jacobians(self) -> ca.Function:
        """``torque_jacobians(model)``: ``(x, p) -> (J_lock, C, D, G)``."""
        return torque_jacobians(self.model)

    def _singularity_expr(self, C: ca.SX) -> ca.SX:
        CC = ca.mtimes(C, C.T)
        h2: Any = (
            ca.fmax(ca.trace(CC) / self.n, _H2_FLOOR)
            if self.momentum_ref_Nms is None
            else self.momentum_ref_Nms**2
        )
        return ca.det(CC) / h2**3

    @cached_property
    def function(self) -> ca.Function:
        """SX Function ``(x, p, torque) -> (alpha_dot_cmd, gamma_ddot_cmd, singularity,
        rotor_weights, torque_steered)``; ``torque`` is ``L_r`` [N m], body frame."""
        m = self.model
        x = ca.SX.sym("x", m.nx)
        p = ca.SX.sym("p", m.np)
        L = ca.SX.sym("torque", 3)
        _, C, D, _ = self.jacobians(x, p)
        delta = self._singularity_expr(C)
        n = self.n
        ws: Any = ca.DM(self.rotor_weight)
        if self.law is SteeringLaw.VSCMG:
            ws = ws * ca.exp(-self.singularity_gain * delta)  # Schaub et al. 1998 weights
            Q = ca.horzcat(D, C)
            w = ca.vertcat(ws, ca.DM(self.gimbal_weight))
        elif self.law is SteeringLaw.CMG:
            Q, w = C, ca.DM(self.gimbal_weight)
            ws = ca.DM.zeros(n)  # rotors unused
        else:
            Q, w = D, ws
        WQt = ca.mtimes(ca.diag(w), Q.T)
        A = ca.mtimes(Q, WQt)
        if self.damping > 0.0:
            lam = self.damping * ca.exp(-self.damping_decay * delta) * ca.trace(A) / 3.0
            A = A + lam * ca.SX.eye(3)
        eta = ca.mtimes(WQt, ca.solve(A, -L))
        zeros = ca.SX.zeros(n)
        if self.law is SteeringLaw.VSCMG:
            gdd, ad = eta[:n], eta[n:]
        elif self.law is SteeringLaw.CMG:
            gdd, ad = zeros, eta
        else:
            gdd, ad = eta, zeros
        steered = -(ca.mtimes(D, gdd) + ca.mtimes(C, ad))
        return ca.Function(
            "vscmg_steering",
            [x, p, L],
            [ad, gdd, delta, ws, steered],
            ["x", "p", "torque"],
            ["alpha_dot_cmd", "gamma_ddot_cmd", "singularity", "rotor_weights", "torque_steered"],
        )

    @cached_property
    def singularity(self) -> ca.Function:
        """SX Function ``(x, p) -> singularity``: ``δ = det(C Cᵀ)/h⁶`` (dimensionless)."""
        m = self.model
        x = ca.SX.sym("x", m.nx)
        p = ca.SX.sym("p", m.np)
        C = self.jacobians(x, p)[1]
        return ca.Function(
            "singularity", [x, p], [self._singularity_expr(C)], ["x", "p"], ["singularity"]
        )

    def command(
        self, x: ArrayLike, torque: ArrayLike, p: ArrayLike | None = None
    ) -> SteeringCommand:
        """Steer one commanded torque ``L_r`` [N m] (body frame) at state ``x``.

        Raises:
            DimensionError: ``x``, ``torque`` or ``p`` of the wrong size.
            StateError: non-finite entries.
        """
        xv = as_vector(x, self.model.nx, "x")
        Lv = as_vector(torque, 3, "torque")
        pv = default_parameters(self.model, p)
        ad, gdd, delta, ws, steered = self.function(xv, pv, Lv)
        return SteeringCommand(
            gimbal_rate=np.asarray(ad, dtype=float).reshape(-1),
            rotor_acceleration=np.asarray(gdd, dtype=float).reshape(-1),
            singularity=float(delta),
            rotor_weights=np.asarray(ws, dtype=float).reshape(-1),
            torque=np.asarray(steered, dtype=float).reshape(-1),
        )
