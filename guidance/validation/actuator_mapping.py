"""Spacecraft with reaction wheels and with VSCMGs against Basilisk (needs ``bsk``).

The project's ``dynamics.vscmg.VscmgSpacecraft`` (Euler-Poincare equations built by AD from
the Lagrangian, thesis eqs. 37-69, equations.md §7) is cross-checked against Basilisk's
``reactionWheelStateEffector`` and ``vscmgStateEffector`` in their *balanced* models
(no static or dynamic imbalance), built identically:

- ``actuator_conventions``: the mapping on its own, no propagation: gimbal frames, and the
  total rotational energy and angular momentum that Basilisk's spacecraft reports at random
  states against the project's ``kinetic_energy`` and ``momenta`` (round-off);
- ``reaction_wheels``: 3 orthogonal wheels (``VscmgMode.REACTION_WHEEL``,
  ``orthogonal_wheels``) under a piecewise-constant schedule of motor torques;
- ``vscmg_torque_free``: a 4-unit pyramid with free gimbals, no internal torque;
- ``vscmg_torqued``: the same pyramid under piecewise-constant gimbal and wheel torques.

**Mapping** (also in the report's conventions table, ``conventions.CONVERSIONS``). Our unit
frame is ``[g, β, g × β]`` (gimbal axis, spin axis, transverse); Basilisk's VSCMG frame is
``{gs, gt, gg}`` = (spin, transverse, gimbal) with ``gs(γ) = cos γ gs0 + sin γ gt0``, so
``gsHat0_B = β0``, ``gtHat0_B = g × β0``, ``ggHat_B = g``, Basilisk's gimbal angle
``gamma = α`` and rate ``gammaDot = α'``, wheel speed ``Omega = γ'`` (both relative to the
gimbal). Inertias: ``IW1 = I_s``, ``IW2 = IW3 = I_t``; the gimbal structure's principal
inertias in our frame ``J_g^G = diag(J_gg, J_ββ, J_tt)`` become ``IG1 = J_ββ``,
``IG2 = J_tt``, ``IG3 = J_gg`` (Basilisk's balanced model has no products of inertia).
Basilisk's balanced model puts the whole unit mass ``massV = massG + massW`` at ``rGB_B``
(points W, G, Wc, Gc coincide), which is our model with ``ℓ = 0`` and ``ρ_r = ρ_g``: no
lumping is needed. Basilisk's *balanced reaction wheel* is different: it contributes no
mass properties (bsk 2.12; later versions add ``includeWheelMassProperties``, left off
here), its equations take the hub inertia as the total one (``matrixD -= Js gs gs^T``,
``vecRot -= gs u_s + Js Ω Om × gs``). So in ``REACTION_WHEEL`` mode the locked gimbal
structures and the wheels are lumped into Basilisk's hub: ``IHubPntBc_B = J_b + Σ_i
[R_gim(0) J_g^G R_gim(0)^T + I_t 1 + (I_s - I_t) β0 β0^T + (m_g + m_r)(|ρ_g|² 1 - ρ_g
ρ_g^T)]``, ``mHub = `` total mass, and ``Js = I_s`` (``Jt = Jg = I_t``, ``mass``,
``rWB_B`` are carried along but unused by that model).

The project's model refers everything to the hub centre of mass and does not model the
translation of the system's centre of mass relative to it (thesis §6); Basilisk does. The
two agree exactly when the system centre of mass is the hub's, ``Σ (m_g + m_r) ρ_g = 0``
(the mapping refuses other layouts): the symmetric pyramid with a mount radius satisfies it
and so tests the parallel-axis terms ``½ m |Om × ρ|²``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from dynamics.vscmg import VscmgMode, VscmgSpacecraft
from dynamics.vscmg_geometry import SMALLSAT_UNIT
from guidance.validation.setups import fmt_mat, fmt_vec

__all__ = [
    "ACTUATOR_UNIT",
    "BasiliskVscmgUnit",
    "BasiliskWheel",
    "reaction_wheel_mapping",
    "vscmg_mapping",
]

#: Relative tolerance of the mapping's checks (diagonal gimbal inertia, centre of mass).
_MAP_TOL = 1e-12

#: Unit of the cases: the small-satellite VSCMG with distinct gimbal principal inertias
#: (``J_gg = 0.010``, ``J_ββ = 0.006``, ``J_tt = 0.008`` kg m^2), so that a swapped axis in
#: the mapping (``IG1 != IG2``) changes the result.
ACTUATOR_UNIT = replace(SMALLSAT_UNIT, gimbal_inertia=np.diag([0.010, 0.006, 0.008]))


# --------------------------------------------------------------------------- mapping


@dataclass(frozen=True, eq=False)
class BasiliskWheel:
    """One Basilisk ``RWConfigPayload`` (``BalancedWheels``), SI, body frame."""

    gsHat_B: Arr
    """Spin axis (= our ``β0``)."""
    w2Hat0_B: Arr
    """First transverse axis (any unit vector ``⊥ gsHat_B``; inertia is axisymmetric)."""
    w3Hat0_B: Arr
    """``gsHat_B × w2Hat0_B``."""
    Js: float
    """Spin inertia [kg m^2] (= ``I_s``)."""
    Jt: float
    """Transverse inertia [kg m^2] (= ``I_t``)."""
    Jg: float
    """Second transverse inertia [kg m^2] (= ``I_t``)."""
    mass: float
    """Wheel mass [kg] (= ``m_g + m_r``; unused by the balanced model, lumped into the hub)."""
    rWB_B: Arr
    """Wheel position from the hub centre of mass [m] (= ``ρ_g``; unused likewise)."""


@dataclass(frozen=True, eq=False)
class BasiliskVscmgUnit:
    """One Basilisk ``VSCMGConfigMsgPayload`` (``vscmgBalancedWheels``), SI, body frame."""

    gsHat0_B: Arr
    """Spin axis at ``gamma = 0`` (= ``β0``)."""
    gtHat0_B: Arr
    """Transverse axis at ``gamma = 0`` (= ``g × β0``)."""
    ggHat_B: Arr
    """Gimbal axis (= ``g``)."""
    IG1: float
    """Gimbal inertia about ``gs`` [kg m^2] (= ``J_g^G[β, β]``)."""
    IG2: float
    """Gimbal inertia about ``gt`` [kg m^2] (= ``J_g^G[g×β, g×β]``)."""
    IG3: float
    """Gimbal inertia about ``gg`` [kg m^2] (= ``J_g^G[g, g]``)."""
    IW1: float
    """Wheel spin inertia [kg m^2] (= ``I_s``)."""
    IW2: float
    """Wheel transverse inertia [kg m^2] (= ``I_t``)."""
    IW3: float
    """Wheel transverse inertia [kg m^2] (= ``I_t``)."""
    massG: float
    """Gimbal mass [kg]."""
    massW: float
    """Wheel mass [kg]."""
    rGB_B: Arr
    """Unit centre of mass (gimbal = wheel, balanced model) from the hub's [m] (= ``ρ_g``)."""


def _check_common(sc: VscmgSpacecraft, mode: VscmgMode, what: str) -> None:
    if not isinstance(sc, VscmgSpacecraft):
        raise ModelParameterError(f"{what}: expected a VscmgSpacecraft, got {type(sc).__name__}")
    if sc.mode is not mode:
        raise ModelParameterError(
            f"{what}: the spacecraft is in mode {sc.mode.value!r}; this mapping needs "
            f"VscmgMode.{mode.name}"
        )
    fr = sc.friction
    if any((fr.gimbal_viscous, fr.gimbal_coulomb, fr.rotor_viscous, fr.rotor_coulomb)):
        raise ModelParameterError(
            f"{what}: bearing friction is not mapped (Basilisk's friction models differ); "
            "use Friction() (no friction) for the cross-check"
        )
    scale = max(1.0, max(float(np.linalg.norm(u.gimbal_position)) for u in sc.units))
    for i, u in enumerate(sc.units):
        if u.rotor_offset != 0.0:
            raise ModelParameterError(
                f"{what}: unit {i} has rotor_offset = {u.rotor_offset:g} m; Basilisk's balanced "
                "model has the rotor and gimbal centres of mass at the same point (ℓ = 0)"
            )
    mom = sum(((u.gimbal_mass + u.rotor_mass) * u.gimbal_position for u in sc.units), np.zeros(3))
    mtot = sum(u.gimbal_mass + u.rotor_mass for u in sc.units)
    if float(np.linalg.norm(mom)) > _MAP_TOL * scale * max(mtot, 1.0):
        raise ModelParameterError(
            f"{what}: the units move the system centre of mass off the hub's "
            f"(Σ m ρ_g = {fmt_vec(mom)} kg m); the project's model refers to the hub centre "
            "of mass and Basilisk to the system's: mount the units symmetrically "
            "(e.g. pyramid_array) or at the hub centre of mass"
        )


def reaction_wheel_mapping(sc: VscmgSpacecraft) -> tuple[Arr, tuple[BasiliskWheel, ...]]:
    """Basilisk hub inertia and wheels of a ``REACTION_WHEEL``-mode spacecraft (module doc).

    Returns ``(IHubPntBc_B, wheels)``: the total inertia about the (common) centre of mass
    [kg m^2], ``J_b`` plus every locked gimbal structure, rotor and the parallel-axis terms of
    their masses (Basilisk's balanced wheels carry no mass properties), and one
    :class:`BasiliskWheel` per unit.

    Raises:
        ModelParameterError: another mode, friction, ``ℓ != 0`` or a system centre of mass
            off the hub's.
    """
    _check_common(sc, VscmgMode.REACTION_WHEEL, "reaction_wheel_mapping")
    hub = np.array(sc.hub_inertia, dtype=float)
    wheels = []
    eye = np.eye(3)
    for u in sc.units:
        Rg = np.asarray(u.gimbal_frame(0.0), dtype=float)
        gs = np.array(u.spin_axis0, dtype=float)
        rho = np.array(u.gimbal_position, dtype=float)
        i_s, i_t = u.rotor_spin_inertia, u.rotor_transverse_inertia
        m = u.gimbal_mass + u.rotor_mass
        hub = hub + Rg @ u.gimbal_inertia @ Rg.T + i_t * eye + (i_s - i_t) * np.outer(gs, gs)
        hub = hub + m * (float(rho @ rho) * eye - np.outer(rho, rho))
        w2 = np.array(u.gimbal_axis, dtype=float)
        wheels.append(
            BasiliskWheel(
                gsHat_B=gs,
                w2Hat0_B=w2,
                w3Hat0_B=np.cross(gs, w2),
                Js=i_s,
                Jt=i_t,
                Jg=i_t,
                mass=m,
                rWB_B=rho,
            )
        )
    return 0.5 * (hub + hub.T), tuple(wheels)


def vscmg_mapping(sc: VscmgSpacecraft) -> tuple[Arr, tuple[BasiliskVscmgUnit, ...]]:
    """Basilisk hub inertia (``= J_b``) and VSCMG units of a ``VSCMG``-mode spacecraft.

    Raises:
        ModelParameterError: another mode, friction, ``ℓ != 0``, a system centre of mass
            off the hub's, or a gimbal inertia ``J_g^G`` with products of inertia (Basilisk's
            balanced model takes the principal inertias ``IG1..IG3`` in ``{gs, gt, gg}``).
    """
    _check_common(sc, VscmgMode.VSCMG, "vscmg_mapping")
    units = []
    for i, u in enumerate(sc.units):
        Jg = np.asarray(u.gimbal_inertia, dtype=float)
        off = Jg - np.diag(np.diag(Jg))
        if float(np.max(np.abs(off))) > _MAP_TOL * float(np.max(np.abs(Jg))):
            raise ModelParameterError(
                f"vscmg_mapping: unit {i} gimbal_inertia has products of inertia "
                f"{fmt_mat(Jg)} kg m^2 in [g, β, g×β]; Basilisk's balanced VSCMG takes "
                "principal inertias only"
            )
        g = np.array(u.gimbal_axis, dtype=float)
        b0 = np.array(u.spin_axis0, dtype=float)
        units.append(
            BasiliskVscmgUnit(
                gsHat0_B=b0,
                gtHat0_B=np.cross(g, b0),
                ggHat_B=g,
                IG1=float(Jg[1, 1]),
                IG2=float(Jg[2, 2]),
                IG3=float(Jg[0, 0]),
                IW1=u.rotor_spin_inertia,
                IW2=u.rotor_transverse_inertia,
                IW3=u.rotor_transverse_inertia,
                massG=u.gimbal_mass,
                massW=u.rotor_mass,
                rGB_B=np.array(u.gimbal_position, dtype=float),
            )
        )
    return np.array(sc.hub_inertia, dtype=float), tuple(units)
