"""Docking ports and the port-to-port errors used by docking success criteria.

A port is fixed in its body: position ``r`` [m] from the centre of mass, unit outward
axis ``a`` (the direction the port faces) and a unit roll reference ``e`` perpendicular to
``a`` (a marker on the port face), all in body axes. The chaser is docked when

    p_c = p_t,        a_c = -a_t,        e_c = e_t          (inertial)

with ``p = b + R r`` the port positions: the ports touch, face each other, and their roll
markers are parallel (the chaser's port is the target's turned 180 deg about ``e``). Errors:

- position ``d = p_c - p_t``, in LVLH (``C^T d``) and the target body frame (``R_t^T d``);
- velocity of ``d`` as seen in each rotating frame (transport theorem):
  ``d'_F = F^T (v_pc - v_pt) - w_F x d_F`` with the port-point velocities
  ``v_p = v + R (Om x r)`` and ``w_F`` the frame's rate (``omega_lvlh`` or ``Om_t``);
- axis misalignment ``angle(a_c, -a_t)`` in [0, pi];
- roll error: the signed angle about ``a_t`` from ``e_t`` to the projection of ``e_c`` on
  the plane normal to ``a_t``, in (-pi, pi] (undefined, returned as the atan2 of two
  near-zero numbers, when ``e_c`` is nearly along ``a_t``);
- relative angular velocity ``R_t^T R_c Om_c - Om_t`` (chaser w.r.t. target, target axes).

All frame-independent scalars are also given as norms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from dynamics.validation import as_vector, check_unit_vector
from guidance.plant.state import BodyState

__all__ = ["DockingErrors", "DockingPort", "docking_errors"]

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class DockingPort:
    """A docking port fixed in a body (body frame).

    Attributes:
        position_m: port centre relative to the centre of mass [m].
        axis: unit outward axis of the port.
        roll_reference: unit vector on the port face, perpendicular to ``axis``.
        name: label.
    """

    position_m: Any
    axis: Any
    roll_reference: Any
    name: str = "port"

    def __post_init__(self) -> None:
        p = as_vector(self.position_m, 3, f"{self.name}: position_m")
        a = check_unit_vector(self.axis, f"{self.name}: axis")
        e = check_unit_vector(self.roll_reference, f"{self.name}: roll_reference")
        if abs(float(a @ e)) > 1e-6:
            raise ModelParameterError(
                f"{self.name}: roll_reference {e} is not perpendicular to axis {a} "
                f"(dot = {float(a @ e):.3g}); give a vector on the port face"
            )
        for field, val in (("position_m", p), ("axis", a), ("roll_reference", e)):
            object.__setattr__(self, field, (float(val[0]), float(val[1]), float(val[2])))


@dataclass(frozen=True, eq=False)
class DockingErrors:
    """Port-to-port errors (module docstring). Vectors in the frame their name says."""

    position_lvlh_m: Arr
    """``d = p_c - p_t`` in LVLH [m]."""
    position_target_m: Arr
    """``d`` in the target body frame [m]."""
    velocity_lvlh_m_s: Arr
    """Rate of ``d`` seen in the rotating LVLH frame [m/s], LVLH components."""
    velocity_target_m_s: Arr
    """Rate of ``d`` seen in the target body frame [m/s], target components."""
    angular_rate_target_rad_s: Arr
    """Chaser angular velocity relative to the target [rad/s], target body frame."""
    axis_misalignment_rad: float
    """Angle between the chaser port axis and the reversed target port axis [rad]."""
    roll_error_rad: float
    """Signed roll of the chaser's marker about the target port axis [rad]."""

    @property
    def position_error_m(self) -> float:
        """``|d|`` [m]."""
        return float(np.linalg.norm(self.position_target_m))

    @property
    def relative_speed_m_s(self) -> float:
        """Closing speed ``|d'|`` seen from the target [m/s]."""
        return float(np.linalg.norm(self.velocity_target_m_s))

    @property
    def angular_rate_rad_s(self) -> float:
        """``|relative angular velocity|`` [rad/s]."""
        return float(np.linalg.norm(self.angular_rate_target_rad_s))


def _angle(u: Arr, v: Arr) -> float:
    return math.atan2(float(np.linalg.norm(np.cross(u, v))), float(u @ v))


def docking_errors(
    chaser: BodyState,
    target: BodyState,
    port_chaser: DockingPort,
    port_target: DockingPort,
    C_lvlh: Arr,
    omega_lvlh: Arr,
) -> DockingErrors:
    """Port-to-port errors of two bodies (module docstring).

    Args:
        chaser, target: body states (inertial position/velocity, attitude, body rates).
        port_chaser, port_target: the ports, in their own body frames.
        C_lvlh: LVLH -> inertial rotation of the target (``dynamics.frames.lvlh_rotation``).
        omega_lvlh: LVLH angular velocity w.r.t. inertial [rad/s], LVLH components.
    """
    rc, rt = np.asarray(port_chaser.position_m), np.asarray(port_target.position_m)
    p_c = chaser.b + chaser.R @ rc
    p_t = target.b + target.R @ rt
    v_c = chaser.v + chaser.R @ np.cross(chaser.Om, rc)
    v_t = target.v + target.R @ np.cross(target.Om, rt)
    d, dv = p_c - p_t, v_c - v_t
    d_l = C_lvlh.T @ d
    d_t = target.R.T @ d
    a_c = chaser.R @ np.asarray(port_chaser.axis)
    a_t = target.R @ np.asarray(port_target.axis)
    e_c = chaser.R @ np.asarray(port_chaser.roll_reference)
    e_t = target.R @ np.asarray(port_target.roll_reference)
    e_cp = e_c - float(e_c @ a_t) * a_t
    roll = math.atan2(float(np.cross(e_t, e_cp) @ a_t), float(e_t @ e_cp))
    return DockingErrors(
        position_lvlh_m=d_l,
        position_target_m=d_t,
        velocity_lvlh_m_s=C_lvlh.T @ dv - np.cross(omega_lvlh, d_l),
        velocity_target_m_s=target.R.T @ dv - np.cross(target.Om, d_t),
        angular_rate_target_rad_s=target.R.T @ (chaser.R @ chaser.Om) - target.Om,
        axis_misalignment_rad=_angle(a_c, -a_t),
        roll_error_rad=roll,
    )
