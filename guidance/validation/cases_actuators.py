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

**Timing.** The internal torques follow a :class:`TorqueSchedule`, piecewise constant with
switch times on the sample grid. A Python module writes the command message each task
step; it and the effector run after the spacecraft in the task (same priority, added
later), so the command written at ``t_k`` is the one Basilisk integrates over ``[t_k,
t_k+1]`` (a zero-order hold without delay), as the project side does segment by segment.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import DimensionError, ModelParameterError
from dynamics.hints import Arr
from dynamics.quaternion import quat_to_rot
from dynamics.vscmg import VscmgMode, VscmgSpacecraft
from dynamics.vscmg_geometry import SMALLSAT_UNIT, orthogonal_wheels, pyramid_array
from guidance.validation.basilisk_sim import (
    BasiliskRun,
    BasiliskSpacecraft,
    BasiliskTrajectory,
    run_basilisk,
)
from guidance.validation.conventions import (
    attitude_error_angle,
    quat_from_sigma_bn,
    sigma_bn_from_quat,
)
from guidance.validation.propagation import DEFAULT_ABSTOL, DEFAULT_RELTOL, propagate_adams
from guidance.validation.registry import (
    Case,
    CaseResult,
    Comparison,
    basilisk_comparisons,
    register,
)
from guidance.validation.setups import TUMBLE_INERTIA, fmt_mat, fmt_vec

__all__ = [
    "ACTUATOR_UNIT",
    "BasiliskVscmgUnit",
    "BasiliskWheel",
    "ReactionWheelAttachment",
    "TorqueSchedule",
    "VscmgAttachment",
    "basilisk_energy_momentum",
    "case_actuator_conventions",
    "case_reaction_wheels",
    "case_vscmg_torque_free",
    "case_vscmg_torqued",
    "propagate_schedule",
    "reaction_wheel_mapping",
    "vscmg_mapping",
]

_NS = 1_000_000_000
#: Basilisk's message arrays hold up to 36 devices (``MAX_EFF_CNT``).
_MAX_EFF = 36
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


# --------------------------------------------------------------------------- torque schedule


@dataclass(frozen=True, eq=False)
class TorqueSchedule:
    """Piecewise-constant internal torques [N m]: ``values[k]`` on ``[times[k], times[k+1])``.

    ``times[0] = 0``, strictly increasing; ``values`` has one row per segment and one column
    per torque (the model's control layout: RW ``tau_rotor``; VSCMG ``[tau_gimbal,
    tau_rotor]``). The last segment lasts to the end of the run.
    """

    times: Arr
    values: Arr

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=float).reshape(-1)
        v = np.asarray(self.values, dtype=float)
        if v.ndim == 1:
            v = v.reshape(1, -1)
        if v.ndim != 2 or v.shape[0] != t.size or t.size == 0:
            raise DimensionError(
                f"TorqueSchedule: values must have one row per segment start ({t.size}), "
                f"got shape {v.shape}"
            )
        if t[0] != 0.0 or np.any(np.diff(t) <= 0.0) or not np.all(np.isfinite(v)):
            raise ModelParameterError(
                f"TorqueSchedule: times {t} must start at 0 and increase strictly, values "
                "must be finite"
            )
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "values", v)

    @classmethod
    def constant(cls, values: ArrayLike) -> TorqueSchedule:
        """One segment for the whole run."""
        return cls(np.zeros(1), np.asarray(values, dtype=float).reshape(1, -1))

    @property
    def size(self) -> int:
        """Number of torques per row."""
        return int(self.values.shape[1])

    def at(self, t: float) -> Arr:
        """Torques [N m] holding at time ``t`` [s] (the segment that starts at or before)."""
        k = int(np.searchsorted(self.times, float(t) + 1e-9, side="right")) - 1
        return np.asarray(self.values[max(k, 0)], dtype=float)

    def check_grid(self, step_s: float) -> None:
        """Raise unless every switch time is a whole number of ``step_s``."""
        n = self.times / step_s
        if np.any(np.abs(n - np.round(n)) > 1e-6):
            raise ModelParameterError(
                f"TorqueSchedule: switch times {self.times} s must be whole multiples of "
                f"{step_s:g} s (the sample and task grid)"
            )


def propagate_schedule(
    sc: VscmgSpacecraft, x0: ArrayLike, t: ArrayLike, schedule: TorqueSchedule
) -> Arr:
    """Project side: ``sc.ode`` from ``x0`` on the grid ``t`` [s], segment by segment.

    Each segment of ``schedule`` is one CVODES (Adams) run with constant ``u``; switch times
    must lie on ``t``. ``p = tau_ext = 0``. Returns ``(len(t), nx)``.
    """
    tt = np.asarray(t, dtype=float)
    if schedule.size != sc.nu:
        raise DimensionError(f"propagate_schedule: {schedule.size} torques for nu = {sc.nu}")
    inside = schedule.times[schedule.times < tt[-1] - 1e-9]
    starts = [int(np.argmin(np.abs(tt - s))) for s in inside]
    if any(abs(tt[k] - s) > 1e-9 for k, s in zip(starts, inside, strict=True)):
        raise ModelParameterError(
            f"propagate_schedule: switch times {inside} s must lie on the time grid"
        )
    bounds = starts + [tt.size - 1]
    X = [np.asarray(x0, dtype=float).reshape(1, -1)]
    for k0, k1, u in zip(bounds[:-1], bounds[1:], schedule.values, strict=False):
        seg = propagate_adams(sc.ode, X[-1][-1], tt[k0 : k1 + 1], u=u)
        X.append(seg[1:])
    return np.vstack(X)


# --------------------------------------------------------------------------- Basilisk side


def _col(v: ArrayLike) -> list[list[float]]:
    return [[float(a)] for a in np.asarray(v, dtype=float).reshape(3)]


def _command_module(write: Callable[[float, int], None]) -> Any:
    """A Basilisk Python module calling ``write(t [s], t [ns])`` each task step."""
    from Basilisk.architecture import sysModel

    class _ScheduleModule(sysModel.SysModel):
        def __init__(self) -> None:
            super().__init__()
            self.ModelTag = "torque_schedule"

        def Reset(self, CurrentSimNanos: int) -> None:  # noqa: N802,N803 (Basilisk API)
            write(CurrentSimNanos / _NS, int(CurrentSimNanos))

        def UpdateState(self, CurrentSimNanos: int) -> None:  # noqa: N802,N803
            write(CurrentSimNanos / _NS, int(CurrentSimNanos))

    return _ScheduleModule()


def _padded(values: Arr) -> list[float]:
    out = [0.0] * _MAX_EFF
    out[: values.size] = [float(a) for a in values]
    return out


@dataclass(eq=False)
class ReactionWheelAttachment:
    """Basilisk ``reactionWheelStateEffector`` with a motor-torque schedule and a recorder.

    Implements ``basilisk_sim.BasiliskAttachment``. ``wheel_speeds`` [rad/s] are the initial
    ``Omega`` (wheel relative to the body); ``collect()`` returns ``{"wheel_speeds": (N,
    n)}`` sampled every ``sample_ns``.
    """

    wheels: tuple[BasiliskWheel, ...]
    wheel_speeds: Arr
    schedule: TorqueSchedule
    sample_ns: int
    _keep: list[Any] = field(default_factory=list, repr=False)
    _rec: Any = field(default=None, repr=False)

    def attach(self, sim: Any, spacecraft: Any, task_name: str) -> None:
        """Create the effector, the command module and the speed recorder."""
        from Basilisk.architecture import messaging
        from Basilisk.simulation import reactionWheelStateEffector as rwse

        n = len(self.wheels)
        if self.schedule.size != n or np.size(self.wheel_speeds) != n:
            raise DimensionError("ReactionWheelAttachment: one torque and speed per wheel")
        eff = rwse.ReactionWheelStateEffector()
        eff.ModelTag = "reaction_wheels"
        if hasattr(eff, "includeWheelMassProperties"):  # bsk > 2.12: keep the lumped hub
            eff.includeWheelMassProperties = False
        for w, om in zip(self.wheels, np.asarray(self.wheel_speeds, dtype=float), strict=True):
            c = rwse.RWConfigPayload()
            c.gsHat_B = _col(w.gsHat_B)
            c.w2Hat0_B = _col(w.w2Hat0_B)
            c.w3Hat0_B = _col(w.w3Hat0_B)
            c.rWB_B = _col(w.rWB_B)
            c.Js, c.Jt, c.Jg, c.mass = w.Js, w.Jt, w.Jg, w.mass
            c.Omega = float(om)
            c.RWModel = rwse.BalancedWheels
            c.u_max, c.u_min, c.Omega_max, c.P_max = -1.0, 0.0, -1.0, -1.0
            c.fCoulomb, c.fStatic, c.cViscous, c.betaStatic = 0.0, 0.0, 0.0, -1.0
            eff.addReactionWheel(c)
            self._keep.append(c)
        msg = messaging.ArrayMotorTorqueMsg()
        payload = messaging.ArrayMotorTorqueMsgPayload()

        def write(t: float, t_ns: int) -> None:
            payload.motorTorque = _padded(self.schedule.at(t))
            msg.write(payload, t_ns)

        module = _command_module(write)
        eff.rwMotorCmdInMsg.subscribeTo(msg)
        spacecraft.addStateEffector(eff)
        sim.AddModelToTask(task_name, module)
        sim.AddModelToTask(task_name, eff)
        self._rec = eff.rwSpeedOutMsg.recorder(self.sample_ns)
        sim.AddModelToTask(task_name, self._rec)
        self._keep += [eff, msg, payload, module, write]

    def collect(self) -> dict[str, Arr]:
        """``{"wheel_speeds": (N, n)}`` [rad/s]."""
        n = len(self.wheels)
        return {"wheel_speeds": np.asarray(self._rec.wheelSpeeds, dtype=float)[:, :n]}


@dataclass(eq=False)
class VscmgAttachment:
    """Basilisk ``vscmgStateEffector`` (balanced) with a gimbal/wheel torque schedule.

    Implements ``basilisk_sim.BasiliskAttachment``. Initial ``gimbal_angles`` (= ``α``) [rad],
    ``gimbal_rates`` (= ``α'``) and ``wheel_speeds`` (= ``γ'``) [rad/s]; ``schedule`` rows are
    ``[tau_gimbal (n), tau_rotor (n)]`` as in our control layout. ``collect()`` returns
    ``gimbal_angles``, ``gimbal_rates``, ``wheel_speeds`` (each ``(N, n)``).
    """

    units: tuple[BasiliskVscmgUnit, ...]
    gimbal_angles: Arr
    gimbal_rates: Arr
    wheel_speeds: Arr
    schedule: TorqueSchedule
    sample_ns: int
    _keep: list[Any] = field(default_factory=list, repr=False)
    _rec: Any = field(default=None, repr=False)
    effector: Any = field(default=None, repr=False)
    """The ``VSCMGStateEffector`` once attached (e.g. to read ``VSCMGData``)."""

    def attach(self, sim: Any, spacecraft: Any, task_name: str) -> None:
        """Create the effector, the command module and the state recorder."""
        from Basilisk.architecture import messaging
        from Basilisk.simulation import vscmgStateEffector as vse

        n = len(self.units)
        if self.schedule.size != 2 * n:
            raise DimensionError("VscmgAttachment: schedule rows are [tau_gimbal, tau_rotor]")
        eff = vse.VSCMGStateEffector()
        eff.ModelTag = "vscmgs"
        init = zip(
            self.units,
            np.asarray(self.gimbal_angles, dtype=float).reshape(n),
            np.asarray(self.gimbal_rates, dtype=float).reshape(n),
            np.asarray(self.wheel_speeds, dtype=float).reshape(n),
            strict=True,
        )
        for u, gam, gam_dot, om in init:
            c = messaging.VSCMGConfigMsgPayload()
            c.gsHat0_B = _col(u.gsHat0_B)
            c.gtHat0_B = _col(u.gtHat0_B)
            c.ggHat_B = _col(u.ggHat_B)
            c.rGB_B = _col(u.rGB_B)
            c.IG1, c.IG2, c.IG3 = u.IG1, u.IG2, u.IG3
            c.IW1, c.IW2, c.IW3 = u.IW1, u.IW2, u.IW3
            c.massG, c.massW = u.massG, u.massW
            c.gamma, c.gammaDot, c.Omega = float(gam), float(gam_dot), float(om)
            c.VSCMGModel = vse.vscmgBalancedWheels
            c.u_s_max, c.u_s_min, c.u_s_f, c.wheelLinearFrictionRatio = -1.0, -1.0, 0.0, -1.0
            c.u_g_max, c.u_g_min, c.u_g_f, c.gimbalLinearFrictionRatio = -1.0, -1.0, 0.0, -1.0
            c.Omega_max, c.gammaDot_max = -1.0, -1.0
            eff.AddVSCMG(c)
            self._keep.append(c)
        msg = messaging.VSCMGArrayTorqueMsg()
        payload = messaging.VSCMGArrayTorqueMsgPayload()

        def write(t: float, t_ns: int) -> None:
            u = self.schedule.at(t)
            payload.gimbalTorque = _padded(u[:n])
            payload.wheelTorque = _padded(u[n:])
            msg.write(payload, t_ns)

        module = _command_module(write)
        eff.cmdsInMsg.subscribeTo(msg)
        spacecraft.addStateEffector(eff)
        sim.AddModelToTask(task_name, module)
        sim.AddModelToTask(task_name, eff)
        self._rec = eff.speedOutMsg.recorder(self.sample_ns)
        sim.AddModelToTask(task_name, self._rec)
        self.effector = eff
        self._keep += [eff, msg, payload, module, write]

    def collect(self) -> dict[str, Arr]:
        """``gimbal_angles`` [rad], ``gimbal_rates``, ``wheel_speeds`` [rad/s], ``(N, n)``."""
        n = len(self.units)
        r = self._rec
        return {
            "gimbal_angles": np.asarray(r.gimbalAngles, dtype=float)[:, :n],
            "gimbal_rates": np.asarray(r.gimbalRates, dtype=float)[:, :n],
            "wheel_speeds": np.asarray(r.wheelSpeeds, dtype=float)[:, :n],
        }


# --------------------------------------------------------------------------- one spacecraft


@dataclass(frozen=True, eq=False)
class _Setup:
    """One case's spacecraft, initial state and torques, with both sides' builders."""

    sc: VscmgSpacecraft
    sigma_BN: Arr
    omega_BN_B: Arr
    gimbal_angles: Arr
    gimbal_rates: Arr
    wheel_speeds: Arr
    schedule: TorqueSchedule

    @property
    def q0(self) -> Arr:
        return np.asarray(quat_from_sigma_bn(self.sigma_BN), dtype=float)

    def x0(self) -> Arr:
        kw: dict[str, Any] = {"q_wxyz": self.q0, "omega": self.omega_BN_B}
        kw["gamma_dot"] = self.wheel_speeds
        if self.sc.mode is VscmgMode.VSCMG:
            kw["alpha"] = self.gimbal_angles
            kw["alpha_dot"] = self.gimbal_rates
        return self.sc.state(**kw)

    def hub_and_attachment(self, sample_ns: int) -> tuple[float, Arr, Any]:
        """Basilisk hub mass [kg], inertia [kg m^2] and the effector attachment."""
        if self.sc.mode is VscmgMode.REACTION_WHEEL:
            hub, wheels = reaction_wheel_mapping(self.sc)
            att: Any = ReactionWheelAttachment(wheels, self.wheel_speeds, self.schedule, sample_ns)
            return self.sc.total_mass, hub, att
        hub, units = vscmg_mapping(self.sc)
        att = VscmgAttachment(
            units,
            self.gimbal_angles,
            self.gimbal_rates,
            self.wheel_speeds,
            self.schedule,
            sample_ns,
        )
        return self.sc.hub_mass, hub, att

    def basilisk(self, run: BasiliskRun) -> BasiliskTrajectory:
        mass, hub, att = self.hub_and_attachment(run.sample_ns)
        craft = BasiliskSpacecraft(mass, hub, sigma_BN=self.sigma_BN, omega_BN_B=self.omega_BN_B)
        return run_basilisk(craft, run, [att])

    def ours(self, t: Arr, schedule: TorqueSchedule | None = None) -> Arr:
        return propagate_schedule(
            self.sc, self.x0(), t, self.schedule if schedule is None else schedule
        )


def _differences(sc: VscmgSpacecraft, X: Arr, traj: BasiliskTrajectory) -> dict[str, Arr]:
    """Per-sample differences between project states ``X`` and a Basilisk run."""
    sl = sc.state_slices
    q_bsk = quat_from_sigma_bn(traj.sigma_BN)
    out = {
        "attitude": np.asarray(attitude_error_angle(X[:, sl["q_wxyz"]], q_bsk), dtype=float),
        "rate": np.linalg.norm(X[:, sl["omega"]] - traj.omega_BN_B, axis=1),
        "wheel_speed": np.max(np.abs(X[:, sl["gamma_dot"]] - traj.extras["wheel_speeds"]), axis=1),
    }
    if "alpha" in sl:
        out["gimbal_angle"] = np.max(
            np.abs(X[:, sl["alpha"]] - traj.extras["gimbal_angles"]), axis=1
        )
        out["gimbal_rate"] = np.max(
            np.abs(X[:, sl["alpha_dot"]] - traj.extras["gimbal_rates"]), axis=1
        )
    return out


def _bsk_differences(a: BasiliskTrajectory, b: BasiliskTrajectory) -> dict[str, Arr]:
    out = {
        "attitude": np.asarray(
            attitude_error_angle(quat_from_sigma_bn(a.sigma_BN), quat_from_sigma_bn(b.sigma_BN)),
            dtype=float,
        ),
        "rate": np.linalg.norm(a.omega_BN_B - b.omega_BN_B, axis=1),
        "wheel_speed": np.max(np.abs(a.extras["wheel_speeds"] - b.extras["wheel_speeds"]), axis=1),
    }
    if "gimbal_angles" in a.extras:
        for key, name in (("gimbal_angle", "gimbal_angles"), ("gimbal_rate", "gimbal_rates")):
            out[key] = np.max(np.abs(a.extras[name] - b.extras[name]), axis=1)
    return out


def _ours_vs_ours(sc: VscmgSpacecraft, X: Arr, Y: Arr) -> dict[str, Arr]:
    sl = sc.state_slices
    return {
        "attitude": np.asarray(
            attitude_error_angle(X[:, sl["q_wxyz"]], Y[:, sl["q_wxyz"]]), dtype=float
        ),
        "rate": np.linalg.norm(X[:, sl["omega"]] - Y[:, sl["omega"]], axis=1),
    }


_QUANTITIES = {
    "attitude": ("attitude error angle of R_ours^T R_bsk", "rad"),
    "rate": ("body rate |Om - omega_BN_B|", "rad/s"),
    "wheel_speed": ("wheel speed max_i |gamma'_i - Omega_i|", "rad/s"),
    "gimbal_angle": ("gimbal angle max_i |alpha_i - gamma_i(bsk)|", "rad"),
    "gimbal_rate": ("gimbal rate max_i |alpha'_i - gammaDot_i(bsk)|", "rad/s"),
}


def _compare(
    setup: _Setup,
    run: BasiliskRun,
    tolerances: dict[str, tuple[float, str]],
    effects: dict[str, Arr] | None = None,
) -> tuple[list[Comparison], Arr]:
    setup.schedule.check_grid(run.sample_s)
    traj = setup.basilisk(run)
    coarse = setup.basilisk(run.with_step(2.0 * run.step_s))
    X = setup.ours(traj.t)
    diff = _differences(setup.sc, X, traj)
    est = _bsk_differences(coarse, traj)
    comps = basilisk_comparisons(traj.t, diff, est, tolerances, _QUANTITIES, effects)
    return comps, traj.t


def _setup_lines(setup: _Setup, run: BasiliskRun, basilisk_model: str) -> list[str]:
    sc = setup.sc
    u = sc.units[0]
    sch = setup.schedule
    seg = "; ".join(
        f"from {t0:g} s: {fmt_vec(v)}" for t0, v in zip(sch.times, sch.values, strict=True)
    )
    lines = [
        f"hub mass {sc.hub_mass:g} kg, hub inertia J_b {fmt_mat(sc.hub_inertia)} kg m^2; "
        f"{sc.n} units, mode `{sc.mode.value}`",
        f"unit: I_s = {u.rotor_spin_inertia:g}, I_t = {u.rotor_transverse_inertia:g} kg m^2, "
        f"J_g^G = {fmt_mat(u.gimbal_inertia)} kg m^2 in [g, β, g×β], m_g = {u.gimbal_mass:g} "
        f"kg, m_r = {u.rotor_mass:g} kg, ℓ = 0, |ρ_g| = "
        f"{float(np.linalg.norm(u.gimbal_position)):g} m",
        f"initial `sigma_BN` = {fmt_vec(setup.sigma_BN)}, `omega_BN_B` = "
        f"{fmt_vec(setup.omega_BN_B)} rad/s, wheel speeds {fmt_vec(setup.wheel_speeds)} rad/s"
        + (
            f", gimbal angles {fmt_vec(setup.gimbal_angles)} rad, gimbal rates "
            f"{fmt_vec(setup.gimbal_rates)} rad/s"
            if sc.mode is VscmgMode.VSCMG
            else ""
        ),
        f"internal torques [N m] (piecewise constant, our control layout): {seg}",
        f"duration {run.stop_ns / 1e9:g} s, samples every {run.sample_s:g} s",
        f"Basilisk: `{basilisk_model}` (balanced), RK4 at h = {run.step_s:g} s (estimate from "
        "a second run at 2h); torques written by a Python module each step (zero-order hold)",
        f"project: `VscmgSpacecraft` (quaternion), CVODES Adams, reltol {DEFAULT_RELTOL:g}, "
        f"abstol {DEFAULT_ABSTOL:g}, one run per torque segment",
    ]
    return lines


# --------------------------------------------------------------------------- cases


def _rw_setup() -> _Setup:
    sc = VscmgSpacecraft(
        100.0, TUMBLE_INERTIA, orthogonal_wheels(ACTUATOR_UNIT), mode=VscmgMode.REACTION_WHEEL
    )
    schedule = TorqueSchedule(
        np.array([0.0, 20.0, 60.0, 90.0]),
        1e-3 * np.array([[8.0, -5.0, 6.0], [-10.0, 6.0, -4.0], [4.0, -2.0, 9.0], [0.0, 3.0, -6.0]]),
    )
    return _Setup(
        sc=sc,
        sigma_BN=np.array([0.1, 0.2, -0.3]),
        omega_BN_B=np.array([0.05, -0.03, 0.02]),
        gimbal_angles=np.zeros(3),
        gimbal_rates=np.zeros(3),
        wheel_speeds=np.array([150.0, -100.0, 80.0]),
        schedule=schedule,
    )


def case_reaction_wheels(quick: bool = False) -> CaseResult:
    """Three orthogonal reaction wheels under a schedule of motor torques (120 s)."""
    setup = _rw_setup()
    run = BasiliskRun(duration_s=40.0 if quick else 120.0, step_s=0.01, sample_s=1.0)
    t = np.arange(0.0, run.stop_ns / 1e9 + 1e-9, run.sample_s, dtype=np.float64)
    X = setup.ours(t)
    Y = setup.ours(t, TorqueSchedule.constant(np.zeros(setup.sc.nu)))
    effects = _ours_vs_ours(setup.sc, X, Y)
    sl = setup.sc.state_slices
    effects["wheel_speed"] = np.max(np.abs(X[:, sl["gamma_dot"]] - Y[:, sl["gamma_dot"]]), axis=1)
    rk4 = (
        "Basilisk RK4 at h = 0.01 s; the fastest motions are the body rate and the "
        "rotor-hub coupling |h_w| / J ~ 0.3 rad/s: global error ~ T w (w h)^4 / 120 ~ 2e-11 "
        "rad a priori (measured 1e-12, step-halving estimate in the table); CVODES Adams at "
        "reltol 1e-14 ~1e-13 per rad; tolerance 1e-10 rad and 1e-10 rad/s (rates ~0.1 rad/s)"
    )
    wheel = (
        "wheel speeds ~150 rad/s: CVODES reltol 1e-14 gives ~1e-12 rad/s, Basilisk's RK4 "
        "the same order (measured 2e-12): tolerance 1e-10 rad/s (7e-13 relative)"
    )
    tol = {"attitude": (1e-10, rk4), "rate": (1e-10, rk4), "wheel_speed": (1e-10, wheel)}
    comps, _ = _compare(setup, run, tol, effects)
    return CaseResult(
        name="reaction_wheels",
        title="Spacecraft with 3 orthogonal reaction wheels under motor torques",
        setup=_setup_lines(setup, run, "reactionWheelStateEffector")
        + [
            "mapping: Basilisk hub inertia = J_b + the three locked gimbal structures "
            f"{fmt_mat(reaction_wheel_mapping(setup.sc)[0])} kg m^2; Js = I_s, Jt = Jg = I_t",
            "effect column: the project's model with the motor torques off",
        ],
        comparisons=comps,
    ).finalize()


def _vscmg_setup(schedule: TorqueSchedule | None) -> _Setup:
    units = pyramid_array(ACTUATOR_UNIT, mount_radius_m=0.3)
    sc = VscmgSpacecraft(100.0, TUMBLE_INERTIA, units, mode=VscmgMode.VSCMG)
    Om0 = np.array([0.05, -0.03, 0.02])
    alpha0 = np.array([0.1, -0.2, 0.3, 0.05])
    beta = np.array(
        [
            np.asarray(u.spin_axis(a), dtype=float).reshape(3)
            for u, a in zip(units, alpha0, strict=True)
        ]
    )
    # Free gimbals on a rotating hub behave as gyrocompasses: unit i is stable when its rotor
    # momentum I_s gamma'_i beta_i points along Om (gamma'_i Om . beta_i > 0) and diverges at
    # ~sqrt(I_s |gamma'_i Om . beta_i| / J_gg) ~ 1/s otherwise; the signs below keep every
    # unit stable, so the comparison measures the models, not a chaotic amplification.
    gd0 = 50.0 * np.sign(beta @ Om0) * np.array([1.0, 0.9, 1.1, 0.95])
    zero = TorqueSchedule.constant(np.zeros(2 * sc.n))
    return _Setup(
        sc=sc,
        sigma_BN=np.array([0.1, 0.2, -0.3]),
        omega_BN_B=Om0,
        gimbal_angles=alpha0,
        gimbal_rates=np.array([0.01, -0.02, 0.0, 0.015]),
        wheel_speeds=gd0,
        schedule=zero if schedule is None else schedule,
    )


def _vscmg_tolerances() -> dict[str, tuple[float, str]]:
    rk4 = (
        "Basilisk RK4 at h = 0.0025 s; the fastest modes are the gimbal-rotor oscillations "
        "(linearisation: up to 2.8 rad/s), so RK4's global error is ~ T w (w h)^4 / 120 ~ "
        "7e-9 in the fast coordinates and less in the attitude; the measured differences "
        "equal Basilisk's step-halving estimate (table) to a few per cent, i.e. they are "
        "Basilisk's integration error (CVODES Adams at reltol 1e-14 is ~1e-12); tolerance "
        "1e-9 rad and 1e-9 rad/s (4x above the measured 2.5e-10 over 120 s)"
    )
    gimbal = (
        "gimbal angles swing by ~1 rad at rates up to ~0.5 rad/s: the same RK4 error, in "
        "the fast coordinates (a priori ~7e-9, measured 6e-9 over 120 s): tolerance 3e-8 "
        "rad and 3e-8 rad/s"
    )
    wheel = (
        "wheel speeds ~50 rad/s, changed only by the wheel torques and the coupling "
        "gs . Om': error of the body-rate size; tolerance 1e-9 rad/s"
    )
    return {
        "attitude": (1e-9, rk4),
        "rate": (1e-9, rk4),
        "gimbal_angle": (3e-8, gimbal),
        "gimbal_rate": (3e-8, gimbal),
        "wheel_speed": (1e-9, wheel),
    }


def _vscmg_effects(setup: _Setup, t: Arr) -> dict[str, Arr]:
    """Locked gimbals (reaction-wheel mode, same rotor speeds and torques) vs free gimbals."""
    X = setup.ours(t)
    rw = VscmgSpacecraft(
        setup.sc.hub_mass, setup.sc.hub_inertia, setup.sc.units, mode=VscmgMode.REACTION_WHEEL
    )
    n = setup.sc.n
    locked_units = tuple(
        replace(u, spin_axis0=np.asarray(u.spin_axis(a), dtype=float).reshape(3))
        for u, a in zip(setup.sc.units, setup.gimbal_angles, strict=True)
    )
    rw = replace(rw, units=locked_units)
    x0 = rw.state(q_wxyz=setup.q0, omega=setup.omega_BN_B, gamma_dot=setup.wheel_speeds)
    sched = TorqueSchedule(setup.schedule.times, setup.schedule.values[:, n:])
    Y = propagate_schedule(rw, x0, t, sched)
    sx, sy = setup.sc.state_slices, rw.state_slices
    return {
        "attitude": np.asarray(
            attitude_error_angle(X[:, sx["q_wxyz"]], Y[:, sy["q_wxyz"]]), dtype=float
        ),
        "rate": np.linalg.norm(X[:, sx["omega"]] - Y[:, sy["omega"]], axis=1),
    }


def _vscmg_case(name: str, title: str, setup: _Setup, quick: bool, note: str) -> CaseResult:
    run = BasiliskRun(duration_s=30.0 if quick else 120.0, step_s=0.0025, sample_s=1.0)
    t = np.arange(0.0, run.stop_ns / 1e9 + 1e-9, run.sample_s, dtype=np.float64)
    comps, _ = _compare(setup, run, _vscmg_tolerances(), _vscmg_effects(setup, t))
    hub, units = vscmg_mapping(setup.sc)
    u0 = units[0]
    return CaseResult(
        name=name,
        title=title,
        setup=_setup_lines(setup, run, "vscmgStateEffector")
        + [
            "pyramid (`pyramid_array`, skew 54.74 deg, mount radius 0.3 m, so Σ m ρ_g = 0 and "
            "the parallel-axis terms are exercised); mapping of unit 0: gsHat0 = β0 = "
            f"{fmt_vec(u0.gsHat0_B)}, gtHat0 = g × β0 = {fmt_vec(u0.gtHat0_B)}, ggHat = g = "
            f"{fmt_vec(u0.ggHat_B)}, IG1..3 = ({u0.IG1:g}, {u0.IG2:g}, {u0.IG3:g}), "
            f"IW1..3 = ({u0.IW1:g}, {u0.IW2:g}, {u0.IW3:g}) kg m^2",
            "rotor speed signs chosen so that every free gimbal is gyroscopically stable "
            "(gamma'_i Om . beta_i > 0); with the opposite signs the linearisation has "
            "eigenvalues ~ +1/s and any two integrators part exponentially",
            note,
        ],
        comparisons=comps,
    ).finalize()


def case_vscmg_torque_free(quick: bool = False) -> CaseResult:
    """Four-unit VSCMG pyramid with free gimbals and no internal torque (120 s)."""
    return _vscmg_case(
        "vscmg_torque_free",
        "Spacecraft with a 4-VSCMG pyramid, free gimbals, torque-free",
        _vscmg_setup(None),
        quick,
        "effect column: the same rotors with the gimbals locked at their initial angles "
        "(reaction-wheel mode)",
    )


def _vscmg_schedule() -> TorqueSchedule:
    g = 1e-3 * np.array([1.0, -2.0, 1.5, 0.5])
    w = 2e-3 * np.array([1.0, -0.5, 0.75, -1.0])
    times = np.array([0.0, 10.0, 30.0, 50.0, 60.0])
    values = np.array(
        [np.r_[g, w], np.r_[-g, 0.5 * w], np.r_[g, -w], np.r_[-g, w], np.r_[0 * g, -0.5 * w]]
    )
    return TorqueSchedule(times, values)


def case_vscmg_torqued(quick: bool = False) -> CaseResult:
    """Four-unit VSCMG pyramid under piecewise-constant gimbal and wheel torques."""
    return _vscmg_case(
        "vscmg_torqued",
        "Spacecraft with a 4-VSCMG pyramid under gimbal and wheel torques",
        _vscmg_setup(_vscmg_schedule()),
        quick,
        "effect column: the same rotors and wheel torques with the gimbals locked at their "
        "initial angles (reaction-wheel mode), i.e. without the gimbal dynamics and torques",
    )


# --------------------------------------------------------------------------- conventions


def basilisk_energy_momentum(setup: _Setup) -> tuple[float, Arr, list[tuple[Arr, Arr]]]:
    """Basilisk's ``totRotEnergy`` [J] and ``totRotAngMomPntC_N`` [N m s] at ``setup``'s state.

    One 1 ns run without internal torque (both quantities are then conserved, so the value
    at 1 ns is the initial one to ~1e-18 relative). Also returns, for a VSCMG spacecraft,
    each unit's ``(gsHat_B, gtHat_B)`` as Basilisk's ``Reset`` computes them from the
    initial gimbal angle (empty for reaction wheels).
    """
    from Basilisk.simulation import spacecraft as bsk_spacecraft
    from Basilisk.utilities import SimulationBaseClass

    quiet = replace(setup, schedule=TorqueSchedule.constant(np.zeros(setup.sc.nu)))
    mass, hub, att = quiet.hub_and_attachment(1)
    sim = SimulationBaseClass.SimBaseClass()
    proc = sim.CreateNewProcess("energy_process")
    proc.addTask(sim.CreateNewTask("energy_task", 1))
    sc = bsk_spacecraft.Spacecraft()
    sc.hub.mHub = mass
    sc.hub.r_BcB_B = _col((0.0, 0.0, 0.0))
    sc.hub.IHubPntBc_B = hub.tolist()
    sc.hub.sigma_BNInit = _col(setup.sigma_BN)
    sc.hub.omega_BN_BInit = _col(setup.omega_BN_B)
    sim.AddModelToTask("energy_task", sc)
    att.attach(sim, sc, "energy_task")
    sim.InitializeSimulation()
    frames = []
    if isinstance(att, VscmgAttachment):
        frames = [
            (
                np.asarray(d.gsHat_B, dtype=float).reshape(3),
                np.asarray(d.gtHat_B, dtype=float).reshape(3),
            )
            for d in att.effector.VSCMGData
        ]
    sim.ConfigureStopTime(1)
    sim.ExecuteSimulation()
    energy = float(sc.totRotEnergy)
    return energy, np.asarray(sc.totRotAngMomPntC_N, dtype=float).reshape(3), frames


def _random_setups(rng: np.random.Generator, n: int) -> list[_Setup]:
    out = []
    vs = _vscmg_setup(None)
    rw = _rw_setup()
    for k in range(n):
        base = vs if k % 2 == 0 else rw
        m = base.sc.n
        sig = rng.normal(size=3)
        sig *= rng.uniform(0.05, 0.95) / np.linalg.norm(sig)
        out.append(
            replace(
                base,
                sigma_BN=sig,
                omega_BN_B=rng.normal(size=3) * 0.1,
                gimbal_angles=rng.uniform(-math.pi, math.pi, m),
                gimbal_rates=rng.normal(size=m) * 0.2,
                wheel_speeds=rng.normal(size=m) * 100.0,
            )
        )
    return out


def case_actuator_conventions(quick: bool = False) -> CaseResult:
    """The RW/VSCMG mapping on its own: gimbal frames, energy and angular momentum."""
    rng = np.random.default_rng(20240614)
    setups = _random_setups(rng, 6 if quick else 20)
    e_err = h_err = frame_err = 0.0
    for s in setups:
        energy, h_n, frames = basilisk_energy_momentum(s)
        x0 = s.x0()
        p0 = s.sc.parameters()
        T = float(np.asarray(s.sc.kinetic_energy(x0, p0)).item())
        H = np.asarray(s.sc.momenta(x0, p0)[1], dtype=float).reshape(3)
        e_err = max(e_err, abs(energy - T) / T)
        h_err = max(h_err, float(np.linalg.norm(h_n - H) / np.linalg.norm(H)))
        for u, a, (gs, gt) in zip(s.sc.units, s.gimbal_angles, frames, strict=False):
            beta = np.asarray(u.spin_axis(a), dtype=float).reshape(3)
            frame_err = max(
                frame_err,
                float(np.max(np.abs(gs - beta))),
                float(np.max(np.abs(gt - np.cross(u.gimbal_axis, beta)))),
            )
    # The MRP round trip of the initial attitude (used to start both sides identically).
    rnd = "exact identity; tolerance = round-off (a few hundred ulps)"
    q_err = max(
        float(
            np.max(
                np.abs(
                    np.asarray(quat_to_rot(quat_from_sigma_bn(sigma_bn_from_quat(s.q0))))
                    - np.asarray(quat_to_rot(s.q0))
                )
            )
        )
        for s in setups
    )
    comps = [
        Comparison(
            "VSCMG frame: max |gsHat_B(gamma) - β(α)|, |gtHat_B(gamma) - g × β(α)| (Basilisk "
            "Reset) at gamma = α",
            "-",
            frame_err,
            1e-14,
            rnd,
        ),
        Comparison(
            "rotational energy |totRotEnergy - T| / T (hub + units, random states)",
            "-",
            e_err,
            1e-13,
            "the same kinetic energy summed in two orders (Basilisk: hub + per-device "
            "energies; ours: T of thesis eq. 41 by CasADi); energies ~1e3 J built from "
            "terms up to 1e3 J: round-off ~1e-15 relative; tolerance 1e-13",
        ),
        Comparison(
            "angular momentum |totRotAngMomPntC_N - R Π| / |R Π| (random states)",
            "-",
            h_err,
            1e-13,
            "Basilisk sums I ω + m r × v per body about the system centre of mass (= hub's); "
            "ours Π = ∂T/∂Om rotated by R: round-off, tolerance 1e-13",
        ),
        Comparison("MRP round trip of the initial attitude, max |ΔR|", "-", q_err, 1e-14, rnd),
    ]
    return CaseResult(
        name="actuator_conventions",
        title="Reaction-wheel and VSCMG mapping (frames, energy, angular momentum)",
        setup=[
            f"{len(setups)} random states (alternately the VSCMG pyramid and the reaction-wheel "
            "spacecraft of the dynamics cases): |sigma| in 0.05..0.95, |omega| ~ 0.1 rad/s, "
            "gimbal angles in (-pi, pi), gimbal rates ~ 0.2 rad/s, wheel speeds ~ 100 rad/s",
            "Basilisk: one 1 ns run of `Spacecraft` + effector; `totRotEnergy`, "
            "`totRotAngMomPntC_N`, and `VSCMGData[i].gsHat_B`, `gtHat_B` after Reset",
            "project: `VscmgSpacecraft.kinetic_energy` and `momenta` (Pi_inertial)",
        ],
        comparisons=comps,
    ).finalize()


_BSK = ("Basilisk",)
#: Same family as cases_basilisk: the runner and the report treat "basilisk" cases as needing
#: bsk (skipped, not failed, without it).
_GROUP = "basilisk"
register(Case("actuator_conventions", "RW/VSCMG mapping", case_actuator_conventions, _BSK, _GROUP))
register(Case("reaction_wheels", "Reaction wheels", case_reaction_wheels, _BSK, _GROUP))
register(
    Case("vscmg_torque_free", "VSCMG pyramid, torque-free", case_vscmg_torque_free, _BSK, _GROUP)
)
register(Case("vscmg_torqued", "VSCMG pyramid, torqued", case_vscmg_torqued, _BSK, _GROUP))
