"""PD hold of a pose in the target's LVLH frame (the closed loop's simple controller and
the NMPC's safe fallback).

* :class:`HoldPose` / :class:`HoldFrame`: a chaser pose fixed in LVLH or in the target body;
  :func:`docking_hold_pose` gives the pose at which the docking ports are mated;
* :class:`PDRegulator`: position/attitude PD towards a hold pose, with Clohessy-Wiltshire
  compensation (equations.md §4) and gyroscopic cancellation (equations.md §2), built on
  the controller's (mismatched) mass properties; implements
  :class:`guidance.control.base.Controller`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any

import numpy as np

from dynamics.batched import quat_conj, quat_log, quat_mul, quat_to_rot, rot_to_quat
from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from dynamics.rigid_body import RigidBodyParams
from dynamics.validation import as_vector, check_nonnegative, check_positive, check_unit_quaternion
from guidance.control.base import MEASUREMENT_SIZE, ControlDecision, ControlStatus
from guidance.plant.ports import DockingPort
from guidance.plant.state import RelativeState

__all__ = ["HoldFrame", "HoldPose", "PDGains", "PDRegulator", "docking_hold_pose"]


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
