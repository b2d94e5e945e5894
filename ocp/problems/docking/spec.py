"""The docking problem's specification: frozen, validated dataclasses (SI units).

One :class:`DockingSpec` says everything :class:`~ocp.problems.docking.DockingProblem`
needs: the target orbit, both bodies' mass properties, the initial states, the docking
ports, the actuator limits, the path constraints, the objective, the horizon, the
discretisation and the model options. The guidance layer fills these from TOML scenario
files (degrees and km converted at that boundary). Every check raises a project exception
(``OcpDefinitionError`` for problem data, ``ModelParameterError`` / ``StateError`` from
:mod:`dynamics.validation` for vectors and quaternions; all subclass ``ValueError``) whose
message names the offending field.

Frames: LVLH of the target (equations.md §0), target body, chaser body. Attitudes are
quaternions body -> LVLH (scalar first); angular velocities are in the body's own axes,
w.r.t. INERTIAL space unless an initial state says ``rates_frame='lvlh'`` (see
:mod:`ocp.problems.docking.model`).

Terminal sets (:class:`TerminalConditions`): ``port`` (port position and velocity),
``port_axis`` (and the port axes anti-parallel), ``port_roll`` (and the roll references
aligned: the full relative attitude), ``synchronised`` (and equal inertial rates; the
default), each as equalities or within a capture envelope (:class:`CaptureTolerances`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr, ParseableEnum, frozen_array
from dynamics.quaternion import quat_to_rot
from dynamics.rigid_body import RigidBodyParams
from dynamics.validation import as_vector, check_unit_quaternion, check_unit_vector
from ocp.errors import OcpDefinitionError
from ocp.problems._common import Discretisation, Horizon, LimitKind, TargetOrbit
from ocp.problems.docking.model import PrescribedTarget, RatesFrame, RelativeMotionModel
from ocp.problems.fuel import FuelNorm

#: Tolerance on ``|axis . roll_reference|`` for a port's roll reference to count as ⟂.
PORT_ORTHOGONALITY_TOL = 1e-6


class KeepOutFrame(ParseableEnum, error=OcpDefinitionError, label="KeepOutZone.frame"):
    """Frame in which the keep-out ellipsoid's semi-axes are fixed."""

    TARGET_BODY = "target_body"  #: rotates with the tumbling target
    LVLH = "lvlh"  #: fixed in the orbital frame


@dataclass(frozen=True, eq=False)
class TargetInitialState:
    """The target's attitude and tumble at ``t = 0``.

    Attributes:
        q_lvlh_wxyz: attitude, target body -> LVLH, unit quaternion (scalar first).
        omega_body_rad_s: angular velocity, target body axes [rad/s], relative to
            ``rates_frame``.
        rates_frame: ``'inertial'`` (default) or ``'lvlh'``: what the rate is relative to.
    """

    q_lvlh_wxyz: Any
    omega_body_rad_s: Any
    rates_frame: RatesFrame | str = RatesFrame.INERTIAL

    def __post_init__(self) -> None:
        q = check_unit_quaternion(self.q_lvlh_wxyz, "TargetInitialState.q_lvlh_wxyz")
        w = as_vector(self.omega_body_rad_s, 3, "TargetInitialState.omega_body_rad_s")
        object.__setattr__(self, "rates_frame", RatesFrame.parse(self.rates_frame))
        object.__setattr__(self, "q_lvlh_wxyz", frozen_array(q))
        object.__setattr__(self, "omega_body_rad_s", frozen_array(w))


@dataclass(frozen=True, eq=False)
class ChaserInitialState:
    """The chaser's state at ``t = 0``, relative to the target.

    Attributes:
        position_lvlh_m: centre of mass relative to the target's, LVLH [m].
        velocity_lvlh_m_s: its rate as seen in the rotating LVLH frame, LVLH [m/s].
        q_lvlh_wxyz: attitude, chaser body -> LVLH, unit quaternion (scalar first).
        omega_body_rad_s: angular velocity, chaser body axes [rad/s], relative to
            ``rates_frame``.
        rates_frame: ``'inertial'`` (default) or ``'lvlh'``: what the rate is relative to.
    """

    position_lvlh_m: Any
    velocity_lvlh_m_s: Any = field(default_factory=lambda: np.zeros(3))
    q_lvlh_wxyz: Any = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    omega_body_rad_s: Any = field(default_factory=lambda: np.zeros(3))
    rates_frame: RatesFrame | str = RatesFrame.INERTIAL

    def __post_init__(self) -> None:
        object.__setattr__(self, "rates_frame", RatesFrame.parse(self.rates_frame))
        r = as_vector(self.position_lvlh_m, 3, "ChaserInitialState.position_lvlh_m")
        v = as_vector(self.velocity_lvlh_m_s, 3, "ChaserInitialState.velocity_lvlh_m_s")
        q = check_unit_quaternion(self.q_lvlh_wxyz, "ChaserInitialState.q_lvlh_wxyz")
        w = as_vector(self.omega_body_rad_s, 3, "ChaserInitialState.omega_body_rad_s")
        for name, val in (("position_lvlh_m", r), ("velocity_lvlh_m_s", v), ("q_lvlh_wxyz", q),
                          ("omega_body_rad_s", w)):  # fmt: skip
            object.__setattr__(self, name, frozen_array(val))


@dataclass(frozen=True, eq=False)
class PortGeometry:
    """A docking port fixed in its body (body axes; convention of ``guidance.plant.ports``).

    Attributes:
        position_m: port centre relative to the body's centre of mass [m].
        axis: unit outward axis (the direction the port faces).
        roll_reference: unit vector on the port face, perpendicular to ``axis``; ``None``
            when no terminal set uses the roll (``port``, ``port_axis``).
        label: name used in error messages (``'chaser_port'``, ``'target_port'``).
    """

    position_m: Any
    axis: Any
    roll_reference: Any = None
    label: str = "port"

    def __post_init__(self) -> None:
        p = as_vector(self.position_m, 3, f"{self.label}.position_m")
        a = check_unit_vector(self.axis, f"{self.label}.axis")
        if self.roll_reference is None:
            object.__setattr__(self, "position_m", frozen_array(p))
            object.__setattr__(self, "axis", frozen_array(a))
            return
        e = check_unit_vector(self.roll_reference, f"{self.label}.roll_reference")
        dot = float(a @ e)
        if abs(dot) > PORT_ORTHOGONALITY_TOL:
            raise ModelParameterError(
                f"{self.label}.roll_reference = {e.tolist()} is not perpendicular to "
                f"{self.label}.axis = {a.tolist()} (dot = {dot:.3g}, tolerance "
                f"{PORT_ORTHOGONALITY_TOL:g}); give a vector on the port face (remove its "
                "component along the axis)"
            )
        e = e - dot * a
        e = e / np.linalg.norm(e)
        for name, val in (("position_m", p), ("axis", a), ("roll_reference", e)):
            object.__setattr__(self, name, frozen_array(val))

    @property
    def has_roll_reference(self) -> bool:
        """Whether a roll reference was given."""
        return self.roll_reference is not None

    def face_reference(self) -> Arr:
        """The roll reference, or without one a fixed unit vector on the port face (the
        axis's cross product with the body axis least aligned with it): what the model's
        docked attitude and the guesses use when the roll is free."""
        if self.roll_reference is not None:
            return np.array(self.roll_reference)
        a = np.asarray(self.axis, dtype=float)
        e = np.cross(a, np.eye(3)[int(np.argmin(np.abs(a)))])
        return np.asarray(e / np.linalg.norm(e), dtype=float)

    def as_tuple(self) -> tuple[Arr, Arr, Arr]:
        """``(position_m, axis, roll_reference or face_reference())``."""
        return (np.array(self.position_m), np.array(self.axis), self.face_reference())


def _limit_vector(value: Any, kind: LimitKind, label: str, unit: str) -> Arr:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if kind is LimitKind.NORM and arr.size != 1:
        raise OcpDefinitionError(
            f"{label} = {value!r}: a 'norm' limit is one number [{unit}], got {arr.size}"
        )
    if arr.size == 1:
        arr = np.full(3, float(arr[0]))
    if arr.size != 3 or np.any(~np.isfinite(arr)) or np.any(arr <= 0.0):
        raise OcpDefinitionError(
            f"{label} = {value!r} is invalid: give one number or 3 per-axis values, each "
            f"finite and > 0 [{unit}]"
        )
    return arr


@dataclass(frozen=True, eq=False)
class ActuatorLimits:
    """Chaser actuator limits, body axes.

    Attributes:
        thrust_max_N: body-fixed thrust limit [N]: one number or 3 per-axis values
            (``thrust_limit='per_axis'``), one number for ``'norm'``.
        torque_max_Nm: body torque limit [N m], same convention.
        thrust_limit: ``'per_axis'`` (box) or ``'norm'`` (ball).
        torque_limit: ``'per_axis'`` or ``'norm'``.
    """

    thrust_max_N: Any
    torque_max_Nm: Any
    thrust_limit: LimitKind | str = LimitKind.PER_AXIS
    torque_limit: LimitKind | str = LimitKind.PER_AXIS

    def __post_init__(self) -> None:
        tk = LimitKind.parse(self.thrust_limit, "ActuatorLimits.thrust_limit")
        qk = LimitKind.parse(self.torque_limit, "ActuatorLimits.torque_limit")
        object.__setattr__(self, "thrust_limit", tk)
        object.__setattr__(self, "torque_limit", qk)
        F = _limit_vector(self.thrust_max_N, tk, "ActuatorLimits.thrust_max_N", "N")
        tau = _limit_vector(self.torque_max_Nm, qk, "ActuatorLimits.torque_max_Nm", "N m")
        object.__setattr__(self, "thrust_max_N", frozen_array(F))
        object.__setattr__(self, "torque_max_Nm", frozen_array(tau))


@dataclass(frozen=True, eq=False)
class KeepOutZone:
    """Keep-out ellipsoid (or sphere) for the chaser's centre of mass, centred at
    ``centre_m`` from the target's centre of mass (the target's body, or an appendage
    such as a solar array: an elongated ellipsoid offset from the CM).

    The chaser's centre of mass ``c`` (in ``frame``) must satisfy
    ``sum_i ((c_i - o_i) / s_i)^2 >= 1`` (``o = centre_m``) wherever the keep-out applies
    (choose ``s`` to include the chaser's own size). The NLP enforces it with the
    semi-axes inflated by ``1 + margin_fraction`` so that the re-simulated motion BETWEEN
    the nodes keeps out of the true ellipsoid.

    Attributes:
        semi_axes_m: one radius (sphere) or 3 semi-axes [m], > 0.
        frame: ``'target_body'`` (rotates with the tumble) or ``'lvlh'``.
        margin_fraction: NLP inflation of the semi-axes, in ``[0, 0.5]``.
        centre_m: the ellipsoid's centre relative to the target's centre of mass, in
            ``frame`` axes [m] (default: the CM).
        name: identifier in the NLP's groups and the reported margins (``keep_out`` for
            the zone of ``[keep_out]``; an appendage's constraint group is
            ``keep_out_<name>``); letters, digits and ``_``.
    """

    semi_axes_m: Any
    frame: KeepOutFrame | str = KeepOutFrame.TARGET_BODY
    margin_fraction: float = 0.03
    centre_m: Any = (0.0, 0.0, 0.0)
    name: str = "keep_out"

    def __post_init__(self) -> None:
        label = f"keep_out {self.name!r}"
        if not (isinstance(self.name, str) and self.name.isidentifier()):
            raise OcpDefinitionError(
                f"keep-out zone name = {self.name!r} is invalid: give a name of letters, "
                "digits and '_' (e.g. 'solar_array')"
            )
        c = np.asarray(self.centre_m, dtype=float).reshape(-1)
        if c.size != 3 or np.any(~np.isfinite(c)):
            raise OcpDefinitionError(
                f"{label}.centre_m = {self.centre_m!r} is invalid: give 3 finite numbers [m]"
            )
        object.__setattr__(self, "centre_m", frozen_array(c))
        arr = np.asarray(self.semi_axes_m, dtype=float).reshape(-1)
        if arr.size == 1:
            arr = np.full(3, float(arr[0]))
        if arr.size != 3 or np.any(~np.isfinite(arr)) or np.any(arr <= 0.0):
            raise OcpDefinitionError(
                f"keep_out.semi_axes_m = {self.semi_axes_m!r} is invalid: give one radius or 3 "
                "semi-axes, each finite and > 0 [m]"
            )
        object.__setattr__(self, "semi_axes_m", frozen_array(arr))
        object.__setattr__(self, "frame", KeepOutFrame.parse(self.frame))
        mf = float(self.margin_fraction)
        if not math.isfinite(mf) or not 0.0 <= mf <= 0.5:
            raise OcpDefinitionError(
                f"keep_out.margin_fraction = {self.margin_fraction!r} is invalid: use [0, 0.5]"
            )
        object.__setattr__(self, "margin_fraction", mf)

    @property
    def is_sphere(self) -> bool:
        """All semi-axes equal."""
        return bool(np.ptp(self.semi_axes_m) == 0.0)

    @property
    def is_centred(self) -> bool:
        """Centred at the target's centre of mass."""
        return bool(np.all(self.centre_m == 0.0))

    @property
    def group(self) -> str:
        """The NLP's constraint group: ``keep_out``, or ``keep_out_<name>``."""
        return "keep_out" if self.name == "keep_out" else f"keep_out_{self.name}"

    @property
    def bounding_radius_m(self) -> float:
        """Radius of a sphere about the target's CM that contains the inflated zone [m]."""
        return float(np.linalg.norm(self.centre_m) + np.max(self.semi_axes_m)
                     * (1.0 + self.margin_fraction))  # fmt: skip


@dataclass(frozen=True)
class ApproachCone:
    """Approach cone about the target port's (rotating) axis, for the final phase.

    The chaser's port ``P_c`` must lie in the cone with apex at the target port ``P_t``,
    axis ``R_t a_t`` and half-angle ``half_angle_rad``. The NLP uses the half-angle
    reduced by ``margin_rad`` (so that the motion between nodes stays inside) and the
    smooth inner form ``a.d >= cos(theta') sqrt(|d|^2 + eps^2)``, ``eps = smoothing_m``
    (inside the true cone; it excludes a cap of ``~eps / tan(theta')`` at the apex, so the
    last node before docking must be at least that far from the target port).

    Attributes:
        half_angle_rad: in ``(0, pi/2)`` [rad].
        margin_rad: NLP tightening in ``[0, half_angle_rad)`` [rad].
        smoothing_m: ``eps`` [m], > 0.
    """

    half_angle_rad: float
    margin_rad: float = math.radians(1.0)
    smoothing_m: float = 1e-3

    def __post_init__(self) -> None:
        th = float(self.half_angle_rad)
        if not math.isfinite(th) or not 0.0 < th < math.pi / 2:
            raise OcpDefinitionError(
                f"approach_cone.half_angle_rad = {self.half_angle_rad!r} rad "
                f"({math.degrees(th) if math.isfinite(th) else th:.6g} deg) is invalid: it "
                "must lie in (0, 90 deg) exclusive (give radians)"
            )
        mr = float(self.margin_rad)
        if not math.isfinite(mr) or not 0.0 <= mr < th:
            raise OcpDefinitionError(
                f"approach_cone.margin_rad = {self.margin_rad!r} rad is invalid: it must be in "
                f"[0, half_angle_rad = {th:.6g})"
            )
        eps = float(self.smoothing_m)
        if not math.isfinite(eps) or eps <= 0.0:
            raise OcpDefinitionError(
                f"approach_cone.smoothing_m = {self.smoothing_m!r} m must be finite and > 0"
            )
        object.__setattr__(self, "half_angle_rad", th)
        object.__setattr__(self, "margin_rad", mr)
        object.__setattr__(self, "smoothing_m", eps)


@dataclass(frozen=True)
class PathConstraints:
    """Keep-out region (first phase) and approach cone (final phase).

    The horizon's nodes are split into two phases by ``final_phase_fraction``: with
    ``k_s = round((1 - f) N)`` the keep-out is enforced at nodes ``1 .. k_s`` and the
    cone at nodes ``k_s .. N - 1`` (node ``N`` is the docking point, fixed by the terminal
    constraints). Both hold at the switch node ``k_s``: the chaser enters the corridor
    before it enters the keep-out region, so "outside the keep-out OR inside the cone"
    holds over the whole horizon, the switch included. With a free horizon the switching
    time scales with ``T``. The switches
    are per-node NLP parameters, so they can change between solves without rebuilding.

    Attributes:
        keep_out: the keep-out region, or ``None``.
        approach_cone: the cone, or ``None``.
        final_phase_fraction: fraction of the nodes in the final phase, in ``[0, 1)``; 0:
            no final phase, the keep-out on nodes ``1 .. N - 1`` (what a scenario without a
            cone gets).
        cone_holds_cm: the cone also holds the chaser's centre of mass (apex at the
            target port), as a closed loop's safety corridor does: without it only the
            chaser's port is in the cone, and a plan that turns the chaser late (minimum
            fuel) brings its CM inside the keep-out region off the axis.
        body_rate_max_rad_s: bound on the chaser's angular speed ``|Om_c|`` w.r.t.
            inertial space [rad/s] at every node, or ``None``.
        relative_rate_max_rad_s: bound on the chaser's angular speed relative to the
            target, ``|R_c Om_c - R_t Om_t|`` [rad/s], at every node, or ``None``.
        line_of_sight_half_angle_rad: the target port stays within this angle [rad] of
            the chaser port's outward axis (a sensor boresighted along it) at the nodes of
            the final phase (the cone's nodes ``k_s .. N - 1``), or ``None``; in
            ``(0, pi/2)``.
        plume_half_angle_rad, plume_range_m: plume impingement: within ``plume_range_m``
            [m] of the target's centre of mass, the chaser's thrust exhaust (``-R_c F``)
            points at least ``plume_half_angle_rad`` [rad] away from the target (both or
            neither; the angle in ``(0, pi/2)``).
        free_switch: ``arpo solve`` flies the approach and the final approach as two
            phases of free durations (:mod:`ocp.problems.docking.phased`: the switching
            time optimised, ``final_phase_fraction`` only places the first guess).
        keep_out_ellipsoids: further keep-out zones (appendages: a solar array, an
            antenna), each enforced wherever ``keep_out`` is (the first phase, or the
            phases that list ``keep_out``); distinct names, none ``keep_out``.
        attitude_error_max_rad: bound on the angle between the chaser port's axis
            ``R_c a_c`` and the docked direction ``-R_t a_t`` (anti-parallel to the target
            port's axis: the axis error the terminal set ``port_axis`` drives to zero),
            ``-a_c . a_t >= cos(limit)``, at the nodes of the final phase (as the line of
            sight), or of the phases that list ``attitude_error``; in ``(0, pi)`` [rad].
        attitude_error_margin_rad: NLP tightening of that limit (so the motion between
            the nodes stays within it), in ``[0, attitude_error_max_rad)`` [rad].
    """

    keep_out: KeepOutZone | None = None
    approach_cone: ApproachCone | None = None
    final_phase_fraction: float = 0.3
    cone_holds_cm: bool = False
    body_rate_max_rad_s: float | None = None
    relative_rate_max_rad_s: float | None = None
    line_of_sight_half_angle_rad: float | None = None
    free_switch: bool = False
    plume_half_angle_rad: float | None = None
    plume_range_m: float | None = None
    keep_out_ellipsoids: tuple[KeepOutZone, ...] = ()
    attitude_error_max_rad: float | None = None
    attitude_error_margin_rad: float = math.radians(1.0)

    def __post_init__(self) -> None:
        self._check_zones()
        att = self.attitude_error_max_rad
        if att is not None:
            a = float(att)
            if not (math.isfinite(a) and 0.0 < a < math.pi):
                raise OcpDefinitionError(
                    f"constraints.attitude_error_max_rad = {att!r} is invalid: give an angle "
                    "in (0, pi) rad or None (no attitude-error limit)"
                )
            object.__setattr__(self, "attitude_error_max_rad", a)
            m = float(self.attitude_error_margin_rad)
            if not (math.isfinite(m) and 0.0 <= m < a):
                raise OcpDefinitionError(
                    f"constraints.attitude_error_margin_rad = {self.attitude_error_margin_rad!r}"
                    f" is invalid: it must lie in [0, attitude_error_max_rad = {a:.6g}) rad"
                )
            object.__setattr__(self, "attitude_error_margin_rad", m)
        f = float(self.final_phase_fraction)
        if not math.isfinite(f) or not 0.0 <= f < 1.0:
            raise OcpDefinitionError(
                f"constraints.final_phase_fraction = {self.final_phase_fraction!r} is "
                "invalid: it must lie in [0, 1) (0: no final phase)"
            )
        object.__setattr__(self, "final_phase_fraction", f)
        if self.keep_out is not None and not isinstance(self.keep_out, KeepOutZone):
            raise OcpDefinitionError("constraints.keep_out must be a KeepOutZone or None")
        if self.approach_cone is not None and not isinstance(self.approach_cone, ApproachCone):
            raise OcpDefinitionError("constraints.approach_cone must be an ApproachCone or None")
        if not isinstance(self.cone_holds_cm, bool):
            raise OcpDefinitionError(
                f"constraints.cone_holds_cm = {self.cone_holds_cm!r} must be True or False"
            )
        for name in ("body_rate_max_rad_s", "relative_rate_max_rad_s"):
            v = getattr(self, name)
            if v is None:
                continue
            w = float(v)
            if not (math.isfinite(w) and w > 0.0):
                raise OcpDefinitionError(
                    f"constraints.{name} = {v!r} rad/s is invalid: give a finite bound > 0 "
                    "or None (no limit)"
                )
            object.__setattr__(self, name, w)
        plume = (self.plume_half_angle_rad, self.plume_range_m)
        if (plume[0] is None) != (plume[1] is None):
            raise OcpDefinitionError(
                f"constraints.plume_half_angle_rad = {plume[0]!r} and plume_range_m = "
                f"{plume[1]!r}: give both (a plume cone and the range it applies in) or neither"
            )
        if plume[0] is not None and plume[1] is not None:
            a, r = float(plume[0]), float(plume[1])
            if not (math.isfinite(a) and 0.0 < a < 0.5 * math.pi and math.isfinite(r)
                    and r > 0.0):  # fmt: skip
                raise OcpDefinitionError(
                    f"constraints.plume_half_angle_rad = {plume[0]!r} rad must lie in (0, pi/2) "
                    f"and plume_range_m = {plume[1]!r} m be finite and > 0"
                )
            object.__setattr__(self, "plume_half_angle_rad", a)
            object.__setattr__(self, "plume_range_m", r)
        if not isinstance(self.free_switch, bool):
            raise OcpDefinitionError(
                f"constraints.free_switch = {self.free_switch!r} must be True or False"
            )
        los = self.line_of_sight_half_angle_rad
        if los is not None:
            a = float(los)
            if not (math.isfinite(a) and 0.0 < a < 0.5 * math.pi):
                raise OcpDefinitionError(
                    f"constraints.line_of_sight_half_angle_rad = {los!r} is invalid: give an "
                    "angle in (0, pi/2) rad or None (no line-of-sight constraint)"
                )
            object.__setattr__(self, "line_of_sight_half_angle_rad", a)

    def _check_zones(self) -> None:
        zones = tuple(self.keep_out_ellipsoids)
        object.__setattr__(self, "keep_out_ellipsoids", zones)
        names: set[str] = set()
        for i, z in enumerate(zones):
            if not isinstance(z, KeepOutZone):
                raise OcpDefinitionError(
                    f"constraints.keep_out_ellipsoids[{i}] must be a KeepOutZone, got "
                    f"{type(z).__name__}"
                )
            if z.name == "keep_out" or z.name in names:
                raise OcpDefinitionError(
                    f"constraints.keep_out_ellipsoids[{i}].name = {z.name!r} is "
                    f"{'reserved' if z.name == 'keep_out' else 'repeated'}: give each "
                    "appendage its own name other than 'keep_out'"
                )
            names.add(z.name)

    @property
    def keep_out_zones(self) -> tuple[KeepOutZone, ...]:
        """Every keep-out zone: ``keep_out`` (when given), then the appendages."""
        main = () if self.keep_out is None else (self.keep_out,)
        return main + self.keep_out_ellipsoids

    @property
    def has_keep_out(self) -> bool:
        """Any keep-out zone."""
        return bool(self.keep_out_zones)


class PhaseConstraint(ParseableEnum, error=OcpDefinitionError, label="DockingPhase.constraints"):
    """A constraint a docking phase may apply (its parameters come from
    :class:`PathConstraints`)."""

    KEEP_OUT = "keep_out"  #: every keep-out zone (``keep_out`` and the appendages)
    CONE = "cone"  #: the approach cone
    LINE_OF_SIGHT = "line_of_sight"  #: the target port in the chaser sensor's cone
    PLUME = "plume"  #: no exhaust at the target within the plume range
    RATE_LIMITS = "rate_limits"  #: body-rate and relative-rate limits
    ATTITUDE_ERROR = "attitude_error"  #: the port-axis error limit


@dataclass(frozen=True, eq=False)
class HoldStation:
    """A hold: the chaser's port kept at a station fixed in the target's port frame.

    With ``d = P_c - P_t`` (LVLH) and ``R_t`` the target's attitude, the station in target
    body axes is ``d_t = R_t^T d``, and its rate seen in the rotating target frame is
    ``d_t' = R_t^T d' - w_t x d_t`` (``w_t`` the target's rate relative to LVLH in its
    body axes, ``d'`` the LVLH rate: the transport theorem, equations.md §0). The hold
    is ``|d_t - s| <= position_tolerance_m`` and ``|d_t'| <= velocity_tolerance_m_s``
    at every node of the phase: the chaser's port rides with the tumbling port (for a
    target spinning at ``w`` about a principal axis, its port on a circle: a centripetal
    acceleration ``w^2 r`` to be supplied by the thrust).

    Attributes:
        station_m: ``s``, the chaser port relative to the target port in target body axes
            [m] (e.g. ``h a_t``: ``h`` metres out along the target port's axis).
        position_tolerance_m: ``> 0`` [m].
        velocity_tolerance_m_s: ``> 0`` [m/s].
    """

    station_m: Any
    position_tolerance_m: float = 0.05
    velocity_tolerance_m_s: float = 0.005

    def __post_init__(self) -> None:
        s = np.asarray(self.station_m, dtype=float).reshape(-1)
        if s.size != 3 or np.any(~np.isfinite(s)):
            raise OcpDefinitionError(
                f"hold.station_m = {self.station_m!r} is invalid: give 3 finite numbers [m] "
                "(target body axes, from the target port)"
            )
        object.__setattr__(self, "station_m", frozen_array(s))
        for name, unit in (("position_tolerance_m", "m"), ("velocity_tolerance_m_s", "m/s")):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0.0):
                raise OcpDefinitionError(
                    f"hold.{name} = {getattr(self, name)!r} {unit} is invalid: give a finite "
                    "tolerance > 0"
                )
            object.__setattr__(self, name, v)


@dataclass(frozen=True, eq=False)
class DockingPhase:
    """One phase of a docking flown as a sequence of phases
    (:mod:`ocp.problems.docking.sequence`).

    Attributes:
        name: identifier (letters, digits, ``_``).
        N: control intervals of the phase, >= 1.
        duration_s: ``(lower, upper)`` bounds of its free duration [s] (equal: fixed).
        constraints: the path constraints it applies (:class:`PhaseConstraint`, by value or
            name); their parameters come from :class:`PathConstraints`.
        hold: a station to hold during the whole phase, or ``None``.
    """

    name: str
    N: int
    duration_s: tuple[float, float]
    constraints: frozenset[PhaseConstraint] | Any = frozenset()
    hold: HoldStation | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.name, str) and self.name.isidentifier()):
            raise OcpDefinitionError(
                f"phase name = {self.name!r} is invalid: give letters, digits and '_'"
            )
        if isinstance(self.N, bool) or not isinstance(self.N, (int, np.integer)) or self.N < 1:
            raise OcpDefinitionError(
                f"phase {self.name!r}: N = {self.N!r} is invalid: give an integer >= 1"
            )
        lo, hi = (float(v) for v in np.asarray(self.duration_s, dtype=float).reshape(2))
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
            raise OcpDefinitionError(
                f"phase {self.name!r}: duration_s = {self.duration_s!r} is invalid: give "
                "(lower, upper) with 0 < lower <= upper [s] (equal for a fixed duration)"
            )
        object.__setattr__(self, "N", int(self.N))
        object.__setattr__(self, "duration_s", (lo, hi))
        cons = frozenset(PhaseConstraint.parse(c) for c in self.constraints)
        object.__setattr__(self, "constraints", cons)
        if self.hold is not None and not isinstance(self.hold, HoldStation):
            raise OcpDefinitionError(f"phase {self.name!r}: hold must be a HoldStation or None")

    @property
    def is_fixed(self) -> bool:
        """Fixed duration (equal bounds)."""
        return self.duration_s[0] == self.duration_s[1]

    def applies(self, c: PhaseConstraint) -> bool:
        """Whether the phase applies constraint ``c``."""
        return c in self.constraints


@dataclass(frozen=True)
class DockingObjective:
    """Weighted objective; every term is in seconds so the weights are pure numbers.

    ``J = time_weight T + fuel_weight int sum_i |F_i| / F_max_i dt
    + energy_weight int (sum_i (F_i / F_max_i)^2 + sum_i (tau_i / tau_max_i)^2) dt``.

    The fuel term is, with ``fuel_norm = 'per_axis'`` (the default: body-fixed thruster
    pairs), the per-axis impulse normalised by the limits ``sum_i |F_i| / F_max_i``; with
    ``'euclidean'`` the thrust magnitude over the largest limit ``|F|_2 / max_i F_max_i``
    (one steerable thruster); multiply by ``F_max`` for N s. Slacks and the check of the
    reported fuel against the controls: :mod:`ocp.problems.fuel`. Use the factories for the
    pure objectives.

    Attributes:
        time_weight, fuel_weight, energy_weight: >= 0, at least one > 0.
        fuel_norm: ``'per_axis'`` or ``'euclidean'`` (the former ``'l1'`` / ``'l2'`` are
            refused naming these).
    """

    time_weight: float = 0.0
    fuel_weight: float = 0.0
    energy_weight: float = 1.0
    fuel_norm: FuelNorm | str = FuelNorm.PER_AXIS

    def __post_init__(self) -> None:
        for name in ("time_weight", "fuel_weight", "energy_weight"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v < 0.0:
                raise OcpDefinitionError(
                    f"objective.{name} = {getattr(self, name)!r} is invalid: it must be "
                    "finite and >= 0"
                )
            object.__setattr__(self, name, v)
        if self.time_weight == self.fuel_weight == self.energy_weight == 0.0:
            raise OcpDefinitionError(
                "objective: all weights are 0; set time_weight, fuel_weight or energy_weight"
            )
        object.__setattr__(self, "fuel_norm", FuelNorm.of(self.fuel_norm, "objective.fuel_norm"))

    @classmethod
    def minimum_time(cls, regularisation: float = 0.0) -> DockingObjective:
        """``T`` (+ ``regularisation`` x energy)."""
        return cls(time_weight=1.0, energy_weight=regularisation)

    @classmethod
    def minimum_fuel(
        cls, regularisation: float = 0.01, norm: FuelNorm | str = FuelNorm.PER_AXIS
    ) -> DockingObjective:
        """Thrust impulse (``norm``: per axis or Euclidean) + ``regularisation`` x energy.

        The torque does not enter the fuel, so without a small energy term the attitude
        motion is unpenalised (non-unique, fast rotations): on the tests' case IPOPT then
        needs 351 iterations instead of 51 and RK4 with 2 substeps loses accuracy (4 cm
        terminal error against CVODES instead of 4 mm). 0.01 changes the fuel by ~1 %.
        """
        return cls(fuel_weight=1.0, energy_weight=regularisation, fuel_norm=norm)

    @classmethod
    def minimum_energy(cls) -> DockingObjective:
        """Normalised control energy."""
        return cls(energy_weight=1.0)

    @property
    def is_pure_energy(self) -> bool:
        """Only the energy term."""
        return self.time_weight == 0.0 and self.fuel_weight == 0.0


class TerminalSet(ParseableEnum, error=OcpDefinitionError, label="TerminalConditions.set"):
    """What "docked" requires at ``t = T`` (each set adds to the previous one)."""

    PORT = "port"  #: port positions coincide and move together (Michael et al. 2013)
    PORT_AXIS = "port_axis"  #: ... and the port axes are anti-parallel
    PORT_ROLL = "port_roll"  #: ... and the roll references are aligned (full attitude)
    SYNCHRONISED = "synchronised"  #: ... and equal inertial angular velocities

    @property
    def rank(self) -> int:
        """0 .. 3 in the order above."""
        return list(TerminalSet).index(self)


class ToleranceShape(ParseableEnum, error=OcpDefinitionError, label="CaptureTolerances.shape"):
    """Shape of a capture envelope."""

    BALL = "ball"  #: the error's Euclidean norm within the tolerance
    BOX = "box"  #: each component (target body axes) within the tolerance


@dataclass(frozen=True)
class CaptureTolerances:
    """Capture envelope: how far from docked the end state may be (0: an equality).

    Position and velocity are the chaser port's relative to the target port's (``d``,
    its LVLH rate); a box takes their components in target body axes. The angle is the
    axis misalignment for ``port_axis``, the rotation angle of the relative-attitude error
    for ``port_roll`` / ``synchronised`` (a box: each component of the error's vector
    part within ``sin(angle / 2)``); the rate is ``|R_c Om_c - R_t Om_t|`` (box: per
    target body axis).

    Attributes:
        position_m, velocity_m_s, angle_rad, rate_rad_s: >= 0 [m, m/s, rad, rad/s];
            ``angle_rad < pi``.
        shape: ``'ball'`` (default) or ``'box'``.
    """

    position_m: float = 0.0
    velocity_m_s: float = 0.0
    angle_rad: float = 0.0
    rate_rad_s: float = 0.0
    shape: ToleranceShape | str = ToleranceShape.BALL

    def __post_init__(self) -> None:
        for name, hi in (("position_m", math.inf), ("velocity_m_s", math.inf),
                         ("angle_rad", math.pi), ("rate_rad_s", math.inf)):  # fmt: skip
            v = float(getattr(self, name))
            if not math.isfinite(v) or v < 0.0 or v >= hi:
                raise OcpDefinitionError(
                    f"CaptureTolerances.{name} = {getattr(self, name)!r} is invalid: it must "
                    f"be finite, >= 0{' and < pi (180 deg)' if hi < math.inf else ''} "
                    "(0 makes that condition an equality)"
                )
            object.__setattr__(self, name, v)
        object.__setattr__(self, "shape", ToleranceShape.parse(self.shape))


@dataclass(frozen=True)
class TerminalConditions:
    """The terminal set and its capture envelope.

    Attributes:
        set: ``'port'``, ``'port_axis'``, ``'port_roll'`` or ``'synchronised'`` (default:
            everything, equalities).
        tolerances: the capture envelope (default: all equalities).
    """

    set: TerminalSet | str = TerminalSet.SYNCHRONISED
    tolerances: CaptureTolerances = field(default_factory=CaptureTolerances)

    def __post_init__(self) -> None:
        ts = TerminalSet.parse(self.set)
        object.__setattr__(self, "set", ts)
        if not isinstance(self.tolerances, CaptureTolerances):
            raise OcpDefinitionError(
                f"TerminalConditions.tolerances must be CaptureTolerances, got "
                f"{type(self.tolerances).__name__}"
            )
        tol = self.tolerances
        if tol.angle_rad > 0.0 and ts.rank < TerminalSet.PORT_AXIS.rank:
            raise OcpDefinitionError(
                f"TerminalConditions: an angle tolerance ({math.degrees(tol.angle_rad):g} "
                f"deg) needs an attitude condition, but set = {ts.value!r}: use 'port_axis' "
                "or a larger set, or remove the tolerance"
            )
        if tol.rate_rad_s > 0.0 and ts is not TerminalSet.SYNCHRONISED:
            raise OcpDefinitionError(
                f"TerminalConditions: a rate tolerance needs set = 'synchronised', got "
                f"{ts.value!r}; remove the tolerance or synchronise the rates"
            )

    @property
    def needs_roll(self) -> bool:
        """Whether the set constrains the roll (a roll reference is then required)."""
        return TerminalSet(self.set).rank >= TerminalSet.PORT_ROLL.rank


def phases_outside_horizon(phases: Sequence[DockingPhase], horizon: Horizon
                           ) -> tuple[float, float, float, float] | None:  # fmt: skip
    """``(lo, hi, h_lo, h_hi)`` [s] when the phases' summed duration bounds ``[lo, hi]``
    leave the horizon's range ``[h_lo, h_hi]`` (its bounds, or the fixed value twice),
    else ``None``: every total duration the phases allow must be a valid horizon."""
    lo = sum(p.duration_s[0] for p in phases)
    hi = sum(p.duration_s[1] for p in phases)
    h_lo = float(horizon.lower_s if horizon.is_free else horizon.fixed_s)  # type: ignore[arg-type]
    h_hi = float(horizon.upper_s if horizon.is_free else horizon.fixed_s)  # type: ignore[arg-type]
    if lo < h_lo * (1.0 - 1e-12) or hi > h_hi * (1.0 + 1e-12):
        return lo, hi, h_lo, h_hi
    return None


@dataclass(frozen=True, eq=False)
class DockingSpec:
    """Complete specification of a docking problem (module docstring; SI units).

    Attributes:
        orbit: the target's orbit.
        chaser, target: mass properties (mass [kg], inertia about the CM in body axes
            [kg m^2]); the target may be a :class:`PrescribedTarget` (mass optional).
        chaser_state, target_state: initial states.
        chaser_port, target_port: the docking ports.
        actuators: chaser thrust/torque limits.
        horizon: fixed or free horizon.
        objective: the weighted objective.
        constraints: keep-out region and approach cone.
        discretisation: N, transcription method, substeps/degree.
        model: ``'nonlinear'`` (default, exact two-body) or ``'cw'`` (circular only).
        target_gravity_gradient: gravity-gradient moment on the target's tumble.
        chaser_gravity_gradient: gravity-gradient moment on the chaser.
        terminal: the terminal set and capture envelope (:class:`TerminalConditions`).
        attitude_frame_rotation: ``False`` propagates both attitudes as if LVLH were
            inertial (rates relative to LVLH; :class:`~ocp.problems.docking.model.DockingModel`).
    """

    orbit: TargetOrbit
    chaser: RigidBodyParams
    target: RigidBodyParams | PrescribedTarget
    chaser_state: ChaserInitialState
    target_state: TargetInitialState
    chaser_port: PortGeometry
    target_port: PortGeometry
    actuators: ActuatorLimits
    horizon: Horizon
    objective: DockingObjective = field(default_factory=DockingObjective.minimum_energy)
    constraints: PathConstraints = field(default_factory=PathConstraints)
    discretisation: Discretisation = field(default_factory=Discretisation)
    model: RelativeMotionModel | str = RelativeMotionModel.NONLINEAR
    target_gravity_gradient: bool = False
    chaser_gravity_gradient: bool = False
    terminal: TerminalConditions = field(default_factory=TerminalConditions)
    attitude_frame_rotation: bool = True
    phases: tuple[DockingPhase, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.target, (RigidBodyParams, PrescribedTarget)):
            raise OcpDefinitionError(
                f"DockingSpec.target must be a RigidBodyParams or a PrescribedTarget, got "
                f"{type(self.target).__name__}"
            )
        checks: tuple[tuple[str, type], ...] = (
            ("orbit", TargetOrbit), ("chaser", RigidBodyParams),
            ("chaser_state", ChaserInitialState), ("target_state", TargetInitialState),
            ("chaser_port", PortGeometry), ("target_port", PortGeometry),
            ("actuators", ActuatorLimits), ("horizon", Horizon),
            ("objective", DockingObjective), ("constraints", PathConstraints),
            ("discretisation", Discretisation), ("terminal", TerminalConditions),
        )  # fmt: skip
        for name, cls in checks:
            if not isinstance(getattr(self, name), cls):
                raise OcpDefinitionError(
                    f"DockingSpec.{name} must be a {cls.__name__}, got "
                    f"{type(getattr(self, name)).__name__}"
                )
        model = RelativeMotionModel.parse(self.model)
        object.__setattr__(self, "model", model)
        if model is RelativeMotionModel.CW and self.orbit.eccentricity > 0.0:
            raise OcpDefinitionError(
                f"DockingSpec.model = 'cw' needs a circular orbit, but orbit.eccentricity = "
                f"{self.orbit.eccentricity:g}; use model='nonlinear'"
            )
        if self.objective.time_weight > 0.0 and not self.horizon.is_free:
            raise OcpDefinitionError(
                "DockingSpec.objective has a time term but the horizon is fixed: use "
                "Horizon.free(lower_s, upper_s)"
            )
        for ko in self.constraints.keep_out_zones:
            self._check_keep_out(ko)
        self._check_phases()
        if self.terminal.needs_roll:
            missing = [p.label for p in (self.chaser_port, self.target_port)
                       if not p.has_roll_reference]  # fmt: skip
            if missing:
                raise OcpDefinitionError(
                    f"DockingSpec.terminal.set = {TerminalSet(self.terminal.set).value!r} "
                    f"aligns the roll, but {' and '.join(missing)} has no roll_reference: "
                    "give one (a unit vector on the port face) or use set = 'port_axis'"
                )

    def _check_keep_out(self, ko: KeepOutZone) -> None:
        rho = np.asarray(self.chaser_state.position_lvlh_m, dtype=float)
        if ko.frame is KeepOutFrame.TARGET_BODY:
            Rt = np.asarray(quat_to_rot(self.target_state.q_lvlh_wxyz), dtype=float)
            c = Rt.T @ rho
        else:
            c = rho
        level = float(np.sqrt(np.sum(((c - ko.centre_m) / ko.semi_axes_m) ** 2)))
        if level * (1.0 - 1e-12) <= 1.0 + ko.margin_fraction:
            sep = float(np.linalg.norm(rho))
            where = "keep_out" if ko.name == "keep_out" else f"keep_out {ko.name!r}"
            raise OcpDefinitionError(
                f"{where}.semi_axes_m = {ko.semi_axes_m.tolist()} m is too large: the "
                f"chaser starts {sep:.6g} m from the target, inside the keep-out region "
                f"(inflated by margin_fraction = {ko.margin_fraction:g}); the keep-out zone "
                "must not contain the initial position (about the CM: smaller than the "
                "initial separation)"
            )

    def _check_phases(self) -> None:
        """The phases (when given) cover the grid and apply only constraints the spec
        has."""
        phases = tuple(self.phases)
        object.__setattr__(self, "phases", phases)
        if not phases:
            return
        names = [p.name for p in phases if isinstance(p, DockingPhase)]
        if len(names) != len(phases):
            raise OcpDefinitionError("DockingSpec.phases must hold DockingPhase objects")
        if len(set(names)) != len(names):
            raise OcpDefinitionError(f"DockingSpec.phases: the names {names} repeat; give "
                                     "each phase its own name")
        total = sum(p.N for p in phases)
        if total != self.discretisation.N:
            raise OcpDefinitionError(
                f"DockingSpec.phases have {total} intervals in all but discretisation.N = "
                f"{self.discretisation.N}: make N the sum of the phases' N"
            )
        bad = phases_outside_horizon(phases, self.horizon)
        if bad is not None:
            lo, hi, h_lo, h_hi = bad
            raise OcpDefinitionError(
                f"DockingSpec.phases: their duration bounds add up to [{lo:g}, {hi:g}] s, "
                f"not within the horizon [{h_lo:g}, {h_hi:g}] s "
                "(every total the phases allow must be a valid horizon): narrow the phases' "
                "duration_s or widen the horizon"
            )
        cons = self.constraints
        present = {
            PhaseConstraint.KEEP_OUT: cons.has_keep_out,
            PhaseConstraint.CONE: cons.approach_cone is not None,
            PhaseConstraint.LINE_OF_SIGHT: cons.line_of_sight_half_angle_rad is not None,
            PhaseConstraint.PLUME: cons.plume_half_angle_rad is not None,
            PhaseConstraint.RATE_LIMITS: (cons.body_rate_max_rad_s is not None
                                          or cons.relative_rate_max_rad_s is not None),
            PhaseConstraint.ATTITUDE_ERROR: cons.attitude_error_max_rad is not None,
        }  # fmt: skip
        for p in phases:
            for c in sorted(p.constraints, key=lambda c: c.value):
                if not present[c]:
                    raise OcpDefinitionError(
                        f"phase {p.name!r} applies {c.value!r} but the spec has no such "
                        "constraint: define it (its table) or remove it from the phase"
                    )

    @property
    def initial_separation_m(self) -> float:
        """``|rho(0)|`` [m]."""
        return float(np.linalg.norm(self.chaser_state.position_lvlh_m))


__all__ = [
    "ActuatorLimits",
    "ApproachCone",
    "CaptureTolerances",
    "ChaserInitialState",
    "DockingObjective",
    "DockingPhase",
    "DockingSpec",
    "HoldStation",
    "KeepOutFrame",
    "KeepOutZone",
    "LimitKind",
    "PathConstraints",
    "PhaseConstraint",
    "PortGeometry",
    "PrescribedTarget",
    "RatesFrame",
    "TargetInitialState",
    "TargetOrbit",
    "TerminalConditions",
    "TerminalSet",
    "ToleranceShape",
]
