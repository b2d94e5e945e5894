"""The controller interface of the closed loop, and two simple controllers.

Contract (what :func:`guidance.sim.run_closed_loop` relies on)
----------------------------------------------------------------------
A controller is any object with

* ``sample_time: float | None`` -- its design sample period [s] (a zero-order hold is
  assumed: the command is held constant over one period). ``None`` means the law is valid
  at any rate (continuous feedback evaluated at samples); the loop then needs an explicit
  sample time. An NMPC states the period its prediction model was discretised with.
* ``reset(t0, measurement) -> None`` -- called once before the run with the first
  measurement (build warm starts, clear memories). An exception here aborts the run before
  any step (the log records it).
* ``step(t, measurement) -> ControlDecision`` -- called at each sample ``t`` [s] (plant
  clock) with the measurement taken at ``t``; returns the command to hold over
  ``[t, t + sample_time)``.

and optionally ``measurement_size: int`` (the length of :func:`measurement_vector` the
controller's model expects; the loop checks it against the plant's measurement before the
run). The measurement is a :class:`guidance.plant.RelativeState`: the chaser relative to
the target in the target's LVLH frame (position, velocity seen in the rotating frame,
chaser and target attitudes relative to LVLH, chaser and target body rates w.r.t.
inertial), noisy as configured in the plant's sensor model.

The command ``u_body = [phi_c (3) N, tau_c (3) N m]`` is in the chaser BODY frame (thesis
eqs. 3-4, equations.md §2); the plant's actuator model saturates it. A controller should
never return NaN or raise, but if it does, the loop never passes that to the plant: it
substitutes a stated fallback (the fallback controller given to the loop, else zero
command = free drift) and logs the cause. A controller that wants the mission stopped
returns ``status=ControlStatus.ABORT``.

Controllers here
----------------
* :class:`ZeroController`: zero command (free drift) -- the loop's last-resort fallback.
* :class:`PDRegulator`: position/attitude PD in LVLH towards a hold pose (fixed in LVLH or
  fixed in the target body, e.g. the docking pose from :func:`docking_hold_pose`), with
  Clohessy-Wiltshire compensation (equations.md §4) and gyroscopic cancellation
  (equations.md §2), built on the controller's (mismatched) mass properties.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from dynamics.batched import quat_conj, quat_log, quat_mul, quat_to_rot, rot_to_quat
from dynamics.errors import DimensionError, ModelParameterError
from dynamics.hints import Arr
from dynamics.rigid_body import RigidBodyParams
from dynamics.validation import as_vector, check_nonnegative, check_positive, check_unit_quaternion
from guidance.plant.ports import DockingPort
from guidance.plant.state import RelativeState

__all__ = [
    "CONTROL_SIZE",
    "MEASUREMENT_FIELDS",
    "MEASUREMENT_SIZE",
    "ControlDecision",
    "ControlStatus",
    "Controller",
    "HoldFrame",
    "HoldPose",
    "PDGains",
    "PDRegulator",
    "ZeroController",
    "docking_hold_pose",
    "measurement_from_vector",
    "measurement_is_finite",
    "measurement_vector",
]


#: Size of a command ``[phi_c (3) N, tau_c (3) N m]``, chaser body frame.
CONTROL_SIZE = 6

#: Layout of :func:`measurement_vector`: ``(field of RelativeState, size)`` in order.
MEASUREMENT_FIELDS: tuple[tuple[str, int], ...] = (
    ("rho", 3),
    ("rho_dot", 3),
    ("q_chaser_to_lvlh", 4),
    ("q_target_to_lvlh", 4),
    ("Om_chaser", 3),
    ("Om_target", 3),
)

#: Length of :func:`measurement_vector` (20).
MEASUREMENT_SIZE = sum(n for _, n in MEASUREMENT_FIELDS)


def measurement_vector(m: RelativeState) -> Arr:
    """``[rho, rho_dot, q_chaser_to_lvlh, q_target_to_lvlh, Om_chaser, Om_target]`` (20):
    the relative state flattened in :data:`MEASUREMENT_FIELDS` order (SI, frames of
    :class:`~guidance.plant.RelativeState`)."""
    return np.concatenate([np.asarray(getattr(m, name), dtype=float).reshape(-1)
                           for name, _ in MEASUREMENT_FIELDS])


def measurement_from_vector(t: float, v: ArrayLike) -> RelativeState:
    """Inverse of :func:`measurement_vector` (NaN entries are kept: a dropout stays one)."""
    arr = np.asarray(v, dtype=float).reshape(-1)
    if arr.size != MEASUREMENT_SIZE:
        raise DimensionError(
            f"measurement vector: expected {MEASUREMENT_SIZE} entries "
            f"{[name for name, _ in MEASUREMENT_FIELDS]}, got {arr.size}"
        )
    parts: list[Arr] = []
    k = 0
    for _, n in MEASUREMENT_FIELDS:
        parts.append(arr[k : k + n].copy())
        k += n
    return RelativeState(float(t), *parts)


def measurement_is_finite(m: RelativeState) -> bool:
    """True when every entry of the measurement (and its time) is finite."""
    return math.isfinite(float(m.t)) and bool(np.all(np.isfinite(measurement_vector(m))))


class ControlStatus(enum.Enum):
    """What a controller says about the command it returns (logged every step)."""

    OK = "ok"
    """Nominal: e.g. the NMPC solve converged."""
    SUBOPTIMAL = "suboptimal"
    """Usable but not converged (iteration or time limit reached at a feasible point)."""
    FALLBACK_SHIFTED_PLAN = "fallback_shifted_plan"
    """The solve failed; the command comes from the previous plan, shifted by one sample."""
    FALLBACK_SAFE = "fallback_safe"
    """The controller switched to its own safe law (hold, retreat, free drift)."""
    ABORT = "abort"
    """The controller declares the mission aborted: the loop stops before applying it."""


@dataclass(frozen=True, eq=False)
class ControlDecision:
    """What a controller returns at one sample.

    Attributes:
        u_body: command ``[phi_c (3) N, tau_c (3) N m]``, chaser body frame, held over one
            sample period (6 entries; NaN is *representable* so a failing controller can be
            caught, but the loop never passes it to the plant).
        status: the controller's own verdict on the command.
        stats: scalar statistics, by name; conventional keys: ``solve_time_s`` (the
            controller's own timing), ``iterations``, ``cost``, ``constraint_violation``,
            margins (any name). Numbers are logged as columns of the NPZ snapshot; every
            value is written to the CSV as JSON.
        events: free-text notes for the event log (e.g. ``"warm start reset"``).
        prediction: optional predicted trajectory, a 2-D array ``(nodes, values)`` (a 1-D
            array is taken as one row) whose layout the controller documents; logged.
    """

    u_body: Any
    status: ControlStatus = ControlStatus.OK
    stats: Mapping[str, Any] = field(default_factory=dict)
    events: Sequence[str] = ()
    prediction: Any = None

    def __post_init__(self) -> None:
        try:
            u = np.array(self.u_body, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise DimensionError(
                f"ControlDecision.u_body: expected {CONTROL_SIZE} numbers "
                f"[phi_c (3) N, tau_c (3) N m], got {self.u_body!r}"
            ) from exc
        if u.size != CONTROL_SIZE:
            raise DimensionError(
                f"ControlDecision.u_body: expected {CONTROL_SIZE} entries "
                f"[phi_c (3) N, tau_c (3) N m] in the chaser body frame, got {u.size}"
            )
        u.setflags(write=False)
        s = object.__setattr__
        s(self, "u_body", u)
        if not isinstance(self.status, ControlStatus):
            raise ModelParameterError(
                f"ControlDecision.status must be a ControlStatus, got {self.status!r}"
            )
        if not isinstance(self.stats, Mapping):
            raise ModelParameterError(
                f"ControlDecision.stats must be a mapping name -> value, got "
                f"{type(self.stats).__name__}"
            )
        s(self, "stats", dict(self.stats))
        if isinstance(self.events, str):
            s(self, "events", (self.events,))
        else:
            s(self, "events", tuple(str(e) for e in self.events))
        if self.prediction is not None:
            p = np.array(self.prediction, dtype=float)
            if p.ndim == 1:
                p = p.reshape(1, -1)
            if p.ndim != 2:
                raise DimensionError(
                    f"ControlDecision.prediction must be 1-D or 2-D (nodes, values), got "
                    f"shape {p.shape}"
                )
            p.setflags(write=False)
            s(self, "prediction", p)

    @property
    def is_finite(self) -> bool:
        """True when every entry of :attr:`u_body` is finite."""
        return bool(np.all(np.isfinite(self.u_body)))


@runtime_checkable
class Controller(Protocol):
    """A sampled feedback law (module docstring gives the contract)."""

    @property
    def sample_time(self) -> float | None:
        """Design sample period [s], or ``None`` if the law is valid at any rate."""
        ...

    def reset(self, t0: float, measurement: RelativeState) -> None:
        """Prepare for a run starting at ``t0`` [s] with the first measurement."""
        ...

    def step(self, t: float, measurement: RelativeState) -> ControlDecision:
        """Command to hold over ``[t, t + sample_time)`` given the measurement at ``t``."""
        ...


@dataclass(frozen=True)
class ZeroController:
    """Zero command (free drift): the loop's last-resort fallback.

    Attributes:
        sample_time: ``None`` (valid at any rate).
    """

    sample_time: float | None = None

    def reset(self, t0: float, measurement: RelativeState) -> None:
        """Nothing to reset."""

    def step(self, t: float, measurement: RelativeState) -> ControlDecision:
        """Always ``u_body = 0``."""
        return ControlDecision(np.zeros(CONTROL_SIZE))


# ----------------------------------------------------------------------- PD regulator
class HoldFrame(enum.Enum):
    """Frame a :class:`HoldPose` is fixed in."""

    LVLH = "lvlh"
    """The target's LVLH frame (a station-keeping point, e.g. on V-bar)."""
    TARGET_BODY = "target_body"
    """The target's body frame (moves with the tumble; e.g. the docking pose)."""


@dataclass(frozen=True)
class HoldPose:
    """A chaser pose fixed in a frame.

    Attributes:
        position_m: chaser centre of mass relative to the target's centre of mass [m],
            components in ``frame``.
        q_wxyz: chaser attitude, unit quaternion chaser body -> ``frame``.
        frame: :class:`HoldFrame`.
    """

    position_m: Any
    q_wxyz: Any = (1.0, 0.0, 0.0, 0.0)
    frame: HoldFrame = HoldFrame.LVLH

    def __post_init__(self) -> None:
        s = object.__setattr__
        p = as_vector(self.position_m, 3, "HoldPose.position_m")
        q = check_unit_quaternion(self.q_wxyz, "HoldPose.q_wxyz")
        p.setflags(write=False)
        q.setflags(write=False)
        s(self, "position_m", p)
        s(self, "q_wxyz", q)
        if not isinstance(self.frame, HoldFrame):
            try:
                s(self, "frame", HoldFrame(str(self.frame).lower()))
            except ValueError:
                raise ModelParameterError(
                    f"HoldPose.frame = {self.frame!r}: use HoldFrame.LVLH or "
                    "HoldFrame.TARGET_BODY"
                ) from None


def docking_hold_pose(
    port_chaser: DockingPort, port_target: DockingPort, standoff_m: float = 0.0
) -> HoldPose:
    """The chaser pose, fixed in the target body, at which the ports are mated (or
    ``standoff_m`` [m] out along the target port axis, still facing it).

    Mated means (``guidance.plant.ports``): ``a_c = -a_t``, ``e_c = e_t`` and
    ``p_c = p_t + standoff a_t``. With the orthonormal triads ``B_c = [a_c, e_c, a_c x e_c]``
    (chaser body) and ``T = [-a_t, e_t, -a_t x e_t]`` (target body), the chaser-to-target
    rotation is ``R_ct = T B_c^T`` and the chaser centre of mass sits at
    ``r = r_t + standoff a_t - R_ct r_c`` (target body).
    """
    d = check_nonnegative(standoff_m, "standoff_m", "m")
    a_c, e_c = np.asarray(port_chaser.axis), np.asarray(port_chaser.roll_reference)
    a_t, e_t = np.asarray(port_target.axis), np.asarray(port_target.roll_reference)
    B_c = np.column_stack([a_c, e_c, np.cross(a_c, e_c)])
    T = np.column_stack([-a_t, e_t, np.cross(-a_t, e_t)])
    R_ct = T @ B_c.T
    r = np.asarray(port_target.position_m) + d * a_t - R_ct @ np.asarray(port_chaser.position_m)
    return HoldPose(r, rot_to_quat(R_ct), HoldFrame.TARGET_BODY)


@dataclass(frozen=True)
class PDGains:
    """Second-order PD gains: ``K_p = w_n^2``, ``K_d = 2 zeta w_n`` per channel (the error
    obeys ``e'' + K_d e' + K_p e = 0`` once the model terms are cancelled).

    Attributes:
        position_natural_frequency_rad_s: translational ``w_n`` [rad/s].
        position_damping: translational ``zeta``.
        attitude_natural_frequency_rad_s: rotational ``w_n`` [rad/s].
        attitude_damping: rotational ``zeta``.
    """

    position_natural_frequency_rad_s: float = 0.05
    position_damping: float = 1.0
    attitude_natural_frequency_rad_s: float = 0.2
    attitude_damping: float = 1.0

    def __post_init__(self) -> None:
        for name in ("position_natural_frequency_rad_s", "attitude_natural_frequency_rad_s"):
            object.__setattr__(self, name, check_positive(getattr(self, name), name, "rad/s"))
        for name in ("position_damping", "attitude_damping"):
            object.__setattr__(self, name, check_positive(getattr(self, name), name))

    @property
    def kp_position(self) -> float:
        """``K_p`` [1/s^2] of the position loop."""
        return self.position_natural_frequency_rad_s**2

    @property
    def kd_position(self) -> float:
        """``K_d`` [1/s] of the position loop."""
        return 2.0 * self.position_damping * self.position_natural_frequency_rad_s

    @property
    def kp_attitude(self) -> float:
        """``K_p`` [1/s^2] of the attitude loop."""
        return self.attitude_natural_frequency_rad_s**2

    @property
    def kd_attitude(self) -> float:
        """``K_d`` [1/s] of the attitude loop."""
        return 2.0 * self.attitude_damping * self.attitude_natural_frequency_rad_s


@dataclass(frozen=True)
class PDRegulator:
    """Position/attitude PD towards a :class:`HoldPose`, in the target's LVLH frame.

    Translation (LVLH, ``e = rho - rho_r``; Clohessy-Wiltshire terms of equations.md §4
    cancelled with the controller's mean motion ``n``):

        a = rho_r'' - K_p e - K_d e' - [3 n^2 x + 2 n y',  -2 n x',  -n^2 z]
        phi_c = m_ctrl R_cl^T a                                   (chaser body frame)

    Attitude (``R_e = R_r^T R_cl``, ``theta = log(R_e)``, ``w_e = Om_c - R_e^T Om_r``;
    thesis eq. 4 with the gyroscopic term cancelled):

        tau_c = J_ctrl (-K_p theta - K_d w_e) + Om_c x (J_ctrl Om_c)

    The reference: for a pose fixed in LVLH, ``rho_r`` constant and ``Om_r = R_r^T w_lvlh``
    with ``w_lvlh = (0, 0, n)`` (circular orbit); for a pose fixed in the target body
    (measured ``q_target_to_lvlh = R_tl``, ``Om_t``): ``rho_r = R_tl r``, ``rho_r' = w x rho_r``,
    ``rho_r'' = w x (w x rho_r)`` with ``w = R_tl Om_t - w_lvlh`` the target's rate relative to
    LVLH (its derivative neglected), ``R_r = R_tl R_ct``, ``Om_r = R_ct^T Om_t``. A regulator,
    not a tracker: with a tumbling target the neglected terms leave an error of order
    ``|w'| |r| / K_p``. With ``n = 0`` nothing is compensated (fine on V-bar, where the CW
    terms vanish at rest).

    Attributes:
        chaser: the controller's chaser mass properties (``plant.controller_params().chaser``,
            possibly mismatched from the truth).
        hold: the pose to reach and hold.
        gains: PD gains.
        mean_motion_rad_s: the controller's mean motion ``n`` of the target orbit [rad/s]
            (``>= 0``; 0 disables the CW compensation).
        sample_time: design period [s] or ``None`` (any rate).
    """

    chaser: RigidBodyParams
    hold: HoldPose
    gains: PDGains = PDGains()
    mean_motion_rad_s: float = 0.0
    sample_time: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.chaser, RigidBodyParams):
            raise ModelParameterError(
                f"PDRegulator.chaser must be RigidBodyParams (e.g. "
                f"plant.controller_params().chaser), got {type(self.chaser).__name__}"
            )
        if not isinstance(self.hold, HoldPose):
            raise ModelParameterError(
                f"PDRegulator.hold must be a HoldPose, got {type(self.hold).__name__}"
            )
        if not isinstance(self.gains, PDGains):
            raise ModelParameterError(
                f"PDRegulator.gains must be PDGains, got {type(self.gains).__name__}"
            )
        object.__setattr__(self, "mean_motion_rad_s",
                           check_nonnegative(self.mean_motion_rad_s, "mean_motion_rad_s", "rad/s"))
        if self.sample_time is not None:
            object.__setattr__(self, "sample_time",
                               check_positive(self.sample_time, "sample_time", "s"))

    @property
    def measurement_size(self) -> int:
        """Length of the measurement vector the law uses (:data:`MEASUREMENT_SIZE`)."""
        return MEASUREMENT_SIZE

    def reset(self, t0: float, measurement: RelativeState) -> None:
        """Stateless: nothing to reset."""

    def reference(self, m: RelativeState) -> tuple[Arr, Arr, Arr, Arr, Arr]:
        """``(rho_r, rho_r', rho_r'', q_r, Om_r)``: the hold pose in LVLH for measurement
        ``m`` (class docstring): position [m], velocity [m/s], acceleration [m/s^2] (LVLH),
        attitude (unit quaternion reference body -> LVLH), reference rate w.r.t. inertial
        [rad/s] (reference body axes)."""
        n = self.mean_motion_rad_s
        w_lvlh = np.array([0.0, 0.0, n])
        h = self.hold
        if h.frame is HoldFrame.LVLH:
            q_r = np.array(h.q_wxyz)
            zero = np.zeros(3)
            return h.position_m.copy(), zero, zero.copy(), q_r, quat_to_rot(q_r).T @ w_lvlh
        q_tl = np.asarray(m.q_target_to_lvlh, dtype=float)
        R_tl = quat_to_rot(q_tl)
        Om_t = np.asarray(m.Om_target, dtype=float)
        w = R_tl @ Om_t - w_lvlh
        rho_r = R_tl @ h.position_m
        rho_r_dot = np.cross(w, rho_r)
        q_r = quat_mul(q_tl, h.q_wxyz)
        return (rho_r, rho_r_dot, np.cross(w, rho_r_dot), q_r,
                quat_to_rot(h.q_wxyz).T @ Om_t)

    def step(self, t: float, measurement: RelativeState) -> ControlDecision:
        """The PD command for ``measurement`` (class docstring)."""
        m = measurement
        g = self.gains
        n = self.mean_motion_rad_s
        rho = np.asarray(m.rho, dtype=float)
        rho_dot = np.asarray(m.rho_dot, dtype=float)
        rho_r, rho_r_dot, rho_r_ddot, q_r, Om_r = self.reference(m)
        e, e_dot = rho - rho_r, rho_dot - rho_r_dot
        cw = np.array([3.0 * n * n * rho[0] + 2.0 * n * rho_dot[1], -2.0 * n * rho_dot[0],
                       -n * n * rho[2]])
        a = rho_r_ddot - g.kp_position * e - g.kd_position * e_dot - cw
        q_cl = np.asarray(m.q_chaser_to_lvlh, dtype=float)
        phi = self.chaser.mass_kg * (quat_to_rot(q_cl).T @ a)
        q_e = quat_mul(quat_conj(q_r), q_cl)  # R_e = R_r^T R_cl
        q_e = q_e / np.linalg.norm(q_e)
        theta = quat_log(q_e)
        Om_c = np.asarray(m.Om_chaser, dtype=float)
        w_e = Om_c - quat_to_rot(q_e).T @ Om_r
        J = np.asarray(self.chaser.inertia_kgm2)
        tau = J @ (-g.kp_attitude * theta - g.kd_attitude * w_e) + np.cross(Om_c, J @ Om_c)
        stats = {
            "position_error_m": float(np.linalg.norm(e)),
            "attitude_error_rad": float(np.linalg.norm(theta)),
        }
        return ControlDecision(np.concatenate([phi, tau]), ControlStatus.OK, stats)
