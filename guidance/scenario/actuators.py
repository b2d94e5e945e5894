"""The attitude actuation of a scenario (``[actuators] type`` and the momentum-exchange units).

``type = "ideal_torque"`` (the default) is a body torque bounded per axis by
``torque_max_Nm``: no units, :func:`read_attitude_actuators` returns ``None``. The other
types build a :class:`~dynamics.vscmg.VscmgSpacecraft` from the geometry of
:mod:`dynamics.vscmg_geometry` (nothing re-derived):

- ``reaction_wheels``: ``VscmgMode.REACTION_WHEEL`` (gimbals locked at ``alpha = 0``);
- ``cmg``: ``VscmgMode.CONSTANT_SPEED_CMG`` (wheel speeds held by an ideal loop);
- ``vscmg``: ``VscmgMode.VSCMG`` (gimbal and wheel motors).

:class:`MomentumActuators` keeps two models of the same units: ``spacecraft``, the full
Euler-Poincare model (rotor offset ``ell``, gimbal positions, bearing friction; thesis
eqs. 61-69), and ``nlp_spacecraft``, the same units without the mounting offsets (the
classical VSCMG the compact slew NLP of :mod:`ocp.problems.slew.vscmg_model` holds for).
Values are SI; every error is one :class:`~dynamics.errors.ScenarioError` line naming the
``[actuators]`` key.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from dynamics.errors import ArpoError, ScenarioError
from dynamics.hints import Arr, ParseableEnum, format_array
from dynamics.vscmg import Friction, VscmgMode, VscmgSpacecraft, VscmgUnit
from dynamics.vscmg_geometry import orthogonal_wheels, pyramid_array, rooftop_array
from guidance.plant.desaturation import DesaturationSettings
from ocp.problems.docking.vscmg_model import wheel_momentum_capacity
from ocp.problems.slew import vscmg_singularity_measure

__all__ = [
    "AttitudeActuation",
    "MomentumActuators",
    "read_attitude_actuators",
    "read_vehicle_actuators",
]


class AttitudeActuation(ParseableEnum, error=ScenarioError, label="[actuators] type"):
    """``[actuators] type``."""

    IDEAL_TORQUE = "ideal_torque"
    REACTION_WHEELS = "reaction_wheels"
    CMG = "cmg"
    VSCMG = "vscmg"


_MODES = {
    AttitudeActuation.REACTION_WHEELS: VscmgMode.REACTION_WHEEL,
    AttitudeActuation.CMG: VscmgMode.CONSTANT_SPEED_CMG,
    AttitudeActuation.VSCMG: VscmgMode.VSCMG,
}


@dataclass(frozen=True, eq=False)
class MomentumActuators:
    """Momentum-exchange units of a scenario, SI (the ``[actuators]`` keys, schema).

    Attributes:
        type: the actuation (not ``IDEAL_TORQUE``).
        spacecraft: hub and units, full model (rotor offset, gimbal positions, friction).
        nlp_spacecraft: the same without mounting offsets (``rotor_offset = 0``, gimbal
            centres of mass at the hub's): the model of the compact slew NLP.
        gimbal0_rad: initial gimbal angles (n) [rad].
        wheel_speed0_rad_s: initial wheel speeds (n) [rad/s].
        wheel_speed_bounds_rad_s: ``(min, max)`` wheel speed [rad/s].
        wheel_torque_max_Nm, gimbal_torque_max_Nm: motor torque limits [N m].
        gimbal_rate_max_rad_s: gimbal rate limit [rad/s].
        gimbal_accel_max_rad_s2, wheel_accel_max_rad_s2: servo acceleration limits.
        singularity_floor: lower bound on ``m = det(C C^T)`` (dimensionless).
        singularity_weight: slew cost weight of ``int 1 / (m + 0.01) dt``.
        limit_backoff: slew NLP tightening fraction of the torque limits and the floor.
        gimbal_angle_sigma_rad: closed loop: gimbal-angle sensor noise, 1 sigma [rad].
        stored_momentum_max_Nms: docking: bound of the stored momentum ``|h|`` [N m s], or
            ``None`` (the wheels' summed capacity).
        torque_backoff: docking NLP: tightening fraction of the body-torque bound.
        plan_limit_fraction: docking plan (``arpo solve``): the share of the body-torque,
            gimbal-rate and motor-torque limits the VSCMG docking OCP may use, in ``(0, 1]``
            (:meth:`plan_share`).
        desaturation: closed loop: the momentum management's settings
            (:class:`~guidance.plant.desaturation.DesaturationSettings`), or ``None``.
    """

    type: AttitudeActuation
    spacecraft: VscmgSpacecraft
    nlp_spacecraft: VscmgSpacecraft
    gimbal0_rad: Arr
    wheel_speed0_rad_s: Arr
    wheel_speed_bounds_rad_s: tuple[float, float]
    wheel_torque_max_Nm: float
    gimbal_torque_max_Nm: float
    gimbal_rate_max_rad_s: float
    gimbal_accel_max_rad_s2: float
    wheel_accel_max_rad_s2: float
    singularity_floor: float
    singularity_weight: float
    limit_backoff: float
    gimbal_angle_sigma_rad: float = 0.0
    stored_momentum_max_Nms: float | None = None
    desaturation: DesaturationSettings | None = None
    torque_backoff: float = 0.03
    plan_limit_fraction: float = 1.0

    @property
    def momentum_capacity_Nms(self) -> float:
        """``stored_momentum_max_Nms``, or the wheels' summed capacity
        ``sum_i I_s,i max|Omega|`` [N m s]."""
        if self.stored_momentum_max_Nms is not None:
            return float(self.stored_momentum_max_Nms)
        return wheel_momentum_capacity(self.spacecraft, self.wheel_speed_bounds_rad_s)

    @property
    def n(self) -> int:
        """Number of units."""
        return self.spacecraft.n

    def plan_share(self, fraction: float) -> MomentumActuators:
        """These units with the gimbal-rate and the gimbal and wheel motor-torque limits
        multiplied by ``fraction`` in ``(0, 1]``: a plan's share of their authority, the rest
        left to the feedback that tracks it. The wheel-speed bounds, the stored-momentum
        bound and the singularity floor are kept (they bound states, not authority).

        Raises:
            ScenarioError: ``fraction`` outside ``(0, 1]``.
        """
        f = float(fraction)
        if not (math.isfinite(f) and 0.0 < f <= 1.0):
            raise ScenarioError(
                f"the plan's share of the units' limits is {fraction!r}; it must be in (0, 1] "
                "([actuators] plan_limit_fraction, [closed_loop.track] ocp_limit_fraction)"
            )
        return replace(self, gimbal_rate_max_rad_s=self.gimbal_rate_max_rad_s * f,
                       gimbal_torque_max_Nm=self.gimbal_torque_max_Nm * f,
                       wheel_torque_max_Nm=self.wheel_torque_max_Nm * f)  # fmt: skip


def _loc(source: str, key: str) -> str:
    where = f"[actuators] {key}"
    return f"{source}: {where}" if source else where


@contextmanager
def _at(source: str, key: str) -> Iterator[None]:
    try:
        yield
    except ScenarioError:
        raise
    except (ArpoError, ValueError) as exc:
        raise ScenarioError(f"{_loc(source, key)}: {exc}") from exc


def _template(d: dict[str, Any], source: str) -> VscmgUnit:
    """One unit's inertial properties (axes placeholders the array constructors replace)."""
    with _at(source, "wheel_spin_inertia_kgm2"):
        return VscmgUnit(
            gimbal_axis=np.array([0.0, 0.0, 1.0]), spin_axis0=np.array([1.0, 0.0, 0.0]),
            gimbal_inertia=np.diag(d["gimbal_inertia_kgm2"]),
            rotor_spin_inertia=d["wheel_spin_inertia_kgm2"],
            rotor_transverse_inertia=d["wheel_transverse_inertia_kgm2"],
            gimbal_mass=d["gimbal_mass_kg"], rotor_mass=d["wheel_mass_kg"],
            rotor_offset=d["rotor_offset_m"],
        )  # fmt: skip


def _custom_units(d: dict[str, Any], template: VscmgUnit, source: str) -> tuple[VscmgUnit, ...]:
    g, b = d["gimbal_axes"], d["spin_axes"]
    if g is None or b is None:
        missing = "gimbal_axes" if g is None else "spin_axes"
        raise ScenarioError(
            f"{_loc(source, missing)} is missing: geometry = 'custom' needs gimbal_axes and "
            "spin_axes, 3 numbers per unit (body axes)"
        )
    if g.size != b.size:
        raise ScenarioError(
            f"{_loc(source, 'spin_axes')} has {b.size // 3} units but gimbal_axes has "
            f"{g.size // 3}; give one spin axis per gimbal axis"
        )
    units = []
    for i in range(g.size // 3):
        gi, bi = g[3 * i : 3 * i + 3], b[3 * i : 3 * i + 3]
        for name, v in (("gimbal_axes", gi), ("spin_axes", bi)):
            if np.linalg.norm(v) <= 1e-12:
                raise ScenarioError(f"{_loc(source, name)}: unit {i} axis is zero; give a "
                                    "direction")  # fmt: skip
        gi, bi = gi / np.linalg.norm(gi), bi / np.linalg.norm(bi)
        if abs(float(gi @ bi)) > 1e-6:
            raise ScenarioError(
                f"{_loc(source, 'spin_axes')}: unit {i} spin axis {format_array(bi)} is not "
                f"perpendicular to its gimbal axis {format_array(gi)} (g . beta0 = "
                f"{float(gi @ bi):.3g}); remove its component along the gimbal axis"
            )
        units.append(replace(template, gimbal_axis=gi, spin_axis0=bi))
    return tuple(units)


def _units(d: dict[str, Any], kind: AttitudeActuation, source: str) -> tuple[VscmgUnit, ...]:
    geometry = d["geometry"]
    for key in ("gimbal_axes", "spin_axes"):
        if d[key] is not None and geometry != "custom":
            raise ScenarioError(
                f"{_loc(source, key)} is only used with geometry = 'custom' (geometry is "
                f"{geometry!r})"
            )
    if geometry == "orthogonal" and kind is not AttitudeActuation.REACTION_WHEELS:
        raise ScenarioError(
            f"{_loc(source, 'geometry')} = 'orthogonal' (3 wheels on the body axes) is for "
            f"type = 'reaction_wheels', not {kind.value!r}: three gimbals about the body axes "
            "cannot steer momentum in every direction; use 'pyramid' or 'rooftop'"
        )
    template = _template(d, source)
    r = d["mount_radius_m"]
    if geometry == "pyramid":
        return pyramid_array(template, d["skew_angle_deg"], r)
    if geometry == "rooftop":
        return rooftop_array(template, d["roof_angle_deg"], r)
    if geometry == "orthogonal":
        return orthogonal_wheels(template, r)
    return _custom_units(d, template, source)


def _per_unit(value: Arr, n: int, source: str, key: str, unit: str) -> Arr:
    if value.size == 1:
        return np.full(n, float(value[0]))
    if value.size != n:
        raise ScenarioError(
            f"{_loc(source, key)} has {value.size} entries but the array has {n} units; give "
            f"one number (every unit) or {n} [{unit}]"
        )
    return np.asarray(value, dtype=float)


def read_attitude_actuators(
    d: dict[str, Any], hub_mass_kg: float, hub_inertia_kgm2: Arr, source: str = ""
) -> MomentumActuators | None:
    """The momentum-exchange units of a read ``[actuators]`` table (``None`` for
    ``ideal_torque``). ``d`` is :func:`~guidance.scenario.schema.read_section`'s output
    (SI); ``hub_inertia_kgm2`` (3x3, body axes, about the hub centre of mass) and
    ``hub_mass_kg`` describe the hub without the units.

    Raises:
        ScenarioError: one line naming the key (missing wheel speeds, axes not
            perpendicular, wheel speeds outside their bounds, a start below the
            singularity floor, ...).
    """
    kind = AttitudeActuation.parse(d["type"])
    if kind is AttitudeActuation.IDEAL_TORQUE:
        return None
    units = _units(d, kind, source)
    n = len(units)
    with _at(source, "gimbal_viscous_Nms_rad"):
        friction = Friction(d["gimbal_viscous_Nms_rad"], d["gimbal_coulomb_Nm"],
                            d["wheel_viscous_Nms_rad"], d["wheel_coulomb_Nm"],
                            d["friction_smoothing_rad_s"])  # fmt: skip
    with _at(source, "type"):
        full = VscmgSpacecraft(hub_mass_kg, hub_inertia_kgm2, units, friction, _MODES[kind])
        bare = tuple(replace(u, rotor_offset=0.0, gimbal_position=np.zeros(3)) for u in units)
        nlp = VscmgSpacecraft(hub_mass_kg, hub_inertia_kgm2, bare, friction, _MODES[kind])
    if d["wheel_speeds_rpm"] is None:
        raise ScenarioError(
            f"{_loc(source, 'wheel_speeds_rpm')} is missing: type = {kind.value!r} needs the "
            "initial wheel speeds, one number or one per unit [rpm]"
        )
    w0 = _per_unit(d["wheel_speeds_rpm"], n, source, "wheel_speeds_rpm", "rpm")
    a0 = _per_unit(d["gimbal_angles_deg"], n, source, "gimbal_angles_deg", "deg")
    hi = float(d["wheel_speed_max_rpm"])
    lo = -hi if d["wheel_speed_min_rpm"] is None else float(d["wheel_speed_min_rpm"])
    if not lo < hi:
        raise ScenarioError(
            f"{_loc(source, 'wheel_speed_min_rpm')} = {lo * 60 / (2 * math.pi):g} rpm is not "
            f"below wheel_speed_max_rpm = {hi * 60 / (2 * math.pi):g} rpm"
        )
    if np.any(w0 < lo) or np.any(w0 > hi):
        rpm = 60.0 / (2.0 * math.pi)
        raise ScenarioError(
            f"{_loc(source, 'wheel_speeds_rpm')} = {format_array(w0 * rpm)} rpm is outside "
            f"[wheel_speed_min_rpm, wheel_speed_max_rpm] = [{lo * rpm:g}, {hi * rpm:g}] rpm"
        )
    floor = float(d["singularity_floor"])
    if kind is not AttitudeActuation.REACTION_WHEELS:
        m0 = float(vscmg_singularity_measure(full)(a0))
        if m0 < floor:
            raise ScenarioError(
                f"{_loc(source, 'gimbal_angles_deg')}: the singularity measure det(C C^T) = "
                f"{m0:.4g} at the initial gimbal angles is below singularity_floor = "
                f"{floor:g} (geometry {d['geometry']!r}); start away from the singular "
                "configuration (other gimbal_angles_deg) or lower singularity_floor"
            )
    out = MomentumActuators(
        type=kind, spacecraft=full, nlp_spacecraft=nlp, gimbal0_rad=a0,
        wheel_speed0_rad_s=w0, wheel_speed_bounds_rad_s=(lo, hi),
        wheel_torque_max_Nm=d["wheel_torque_max_Nm"],
        gimbal_torque_max_Nm=d["gimbal_torque_max_Nm"],
        gimbal_rate_max_rad_s=d["gimbal_rate_max_deg_s"],
        gimbal_accel_max_rad_s2=d.get("gimbal_accel_max_deg_s2", 10.0),
        wheel_accel_max_rad_s2=d.get("wheel_accel_max_rpm_s", 100.0), singularity_floor=floor,
        singularity_weight=d.get("singularity_weight", 0.0),
        limit_backoff=d.get("limit_backoff_fraction", 0.0),
        gimbal_angle_sigma_rad=d.get("gimbal_angle_sigma_deg", 0.0),
        stored_momentum_max_Nms=d.get("stored_momentum_max_Nms"),
        torque_backoff=d.get("torque_backoff_fraction", 0.03),
        plan_limit_fraction=d.get("plan_limit_fraction", 1.0),
    )  # fmt: skip
    if not d.get("desaturation", False):
        return out
    if d["desaturation_stop_fraction"] >= d["desaturation_start_fraction"]:
        raise ScenarioError(
            f"{_loc(source, 'desaturation_stop_fraction')} = "
            f"{d['desaturation_stop_fraction']:g} is not below desaturation_start_fraction = "
            f"{d['desaturation_start_fraction']:g}: firing must stop below where it starts "
            "(hysteresis); lower it"
        )
    with _at(source, "desaturation"):
        settings = DesaturationSettings(
            out.momentum_capacity_Nms, d["desaturation_start_fraction"],
            d["desaturation_stop_fraction"], d["desaturation_gain_1_s"],
            d["desaturation_torque_max_Nm"],
        )  # fmt: skip
    return replace(out, desaturation=settings)


def read_vehicle_actuators(
    d: dict[str, Any], mass_kg: float, inertia_kgm2: Arr, source: str = ""
) -> MomentumActuators | None:
    """As :func:`read_attitude_actuators`, for a vehicle whose ``[chaser]`` mass and inertia
    are the WHOLE vehicle's (units included, gimbals at their initial angles): the hub is
    what remains, ``m_hub = M - sum (m_g + m_r)``, ``J_hub = J - (J_lock(alpha_0) - J_hub)``
    (the units' locked inertia about the hub centre of mass, thesis eq. 87).

    Raises:
        ScenarioError: as :func:`read_attitude_actuators`, or a vehicle lighter or less
            inertial than its units (naming ``[chaser] mass_kg`` / ``inertia_kgm2``).
    """
    first = read_attitude_actuators(d, mass_kg, inertia_kgm2, source)
    if first is None:
        return None
    sc = first.spacecraft
    m_units = sc.total_mass - sc.hub_mass
    J_lock = np.asarray(sc.mass_matrix(first.gimbal0_rad), dtype=float)[:3, :3]
    J_units = J_lock - np.asarray(sc.hub_inertia, dtype=float)
    where = f"{source}: [chaser]" if source else "[chaser]"
    if mass_kg <= m_units:
        raise ScenarioError(
            f"{where} mass_kg = {mass_kg:g} kg is not above the units' mass {m_units:g} kg: "
            "with [actuators] units, [chaser] mass_kg is the whole vehicle's; raise it"
        )
    J_hub = np.asarray(inertia_kgm2, dtype=float) - J_units
    if np.min(np.linalg.eigvalsh(0.5 * (J_hub + J_hub.T))) <= 0.0:
        raise ScenarioError(
            f"{where} inertia_kgm2 minus the units' locked inertia {format_array(J_units)} "
            "kg m^2 is not positive definite: with [actuators] units, [chaser] inertia_kgm2 "
            "is the whole vehicle's; raise it"
        )
    return read_attitude_actuators(d, mass_kg - m_units, J_hub, source)
