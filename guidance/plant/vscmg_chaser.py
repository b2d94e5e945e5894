"""Truth model of a chaser steered by a VSCMG cluster: full dynamics, drive limits, sensors.

The dynamics are :class:`dynamics.vscmg_chaser.VscmgChaser`: thesis-form translation of the
composite under body-fixed thrust, and the Euler-Poincare equations of the hub with its
gimbals and wheels (thesis eqs. 61-69: rotor offset ``ell``, gimbal positions, bearing
friction of eq. 69), nothing re-derived here. This module adds what the hardware does to
a command before the dynamics see it (:meth:`VscmgChaserTruth.apply_limits`, evaluated at
each sample instant, where the drive electronics read their sensors):

- thrust clipped per body axis to ``thrust_max_N``;
- gimbal and wheel motor torques clipped to ``gimbal_torque_max_Nm`` /
  ``wheel_torque_max_Nm``;
- **wheel-speed saturation**: a wheel at or beyond a speed bound receives no motor torque
  that would drive it further out (its speed controller's limiter); friction still acts;
- **gimbal-rate limit**: a gimbal at or beyond ``gimbal_rate_max_rad_s`` receives no motor
  torque that would speed it up further;

and the gimbal-angle sensors (:meth:`VscmgChaserTruth.measure`): the state with zero-mean
Gaussian noise of ``gimbal_angle_sigma_rad`` on every gimbal angle (resolver noise), drawn
from the caller's generator.

Invariants: with zero thrust, no disturbance and no gravity the motor torques are internal,
so the Euler-Poincare equations have the first integrals ``R Pi`` (the inertial angular
momentum of hub + gimbals + wheels, thesis eq. 66: the reduced Lagrangian is invariant under
SO(3), Noether) and the linear momentum ``M R nu``; :meth:`VscmgChaserTruth.momenta`
returns them (``VscmgChaser.momenta``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr, frozen_array
from dynamics.validation import as_vector, check_nonnegative, check_positive
from dynamics.vscmg import VscmgMode
from dynamics.vscmg_chaser import VscmgChaser

__all__ = [
    "DriveOutput",
    "VscmgChaserTruth",
    "VscmgDriveLimits",
    "apply_drive_limits",
    "limited_motor_torques",
]


@dataclass(frozen=True)
class VscmgDriveLimits:
    """What the thrusters and the unit drives can deliver (module docstring), SI.

    Attributes:
        thrust_max_N: per-axis thrust limit, body axes (one number or 3) [N].
        gimbal_torque_max_Nm: gimbal motor torque limit [N m].
        wheel_torque_max_Nm: wheel motor torque limit [N m].
        gimbal_rate_max_rad_s: gimbal rate limit [rad/s].
        wheel_speed_bounds_rad_s: ``(min, max)`` wheel speed [rad/s].
        gimbal_angle_sigma_rad: gimbal-angle sensor noise, 1 sigma [rad] (0: exact).
    """

    thrust_max_N: Any
    gimbal_torque_max_Nm: float
    wheel_torque_max_Nm: float
    gimbal_rate_max_rad_s: float
    wheel_speed_bounds_rad_s: tuple[float, float]
    gimbal_angle_sigma_rad: float = 0.0

    def __post_init__(self) -> None:
        thrust = np.broadcast_to(np.asarray(self.thrust_max_N, dtype=float), (3,))
        for i, v in enumerate(thrust):
            check_positive(float(v), f"VscmgDriveLimits.thrust_max_N[{i}]", "N")
        object.__setattr__(self, "thrust_max_N", frozen_array(thrust))
        for name, unit in (("gimbal_torque_max_Nm", "N m"), ("wheel_torque_max_Nm", "N m"),
                           ("gimbal_rate_max_rad_s", "rad/s")):  # fmt: skip
            object.__setattr__(self, name, check_positive(getattr(self, name),
                                                          f"VscmgDriveLimits.{name}", unit))
        lo, hi = (float(v) for v in self.wheel_speed_bounds_rad_s)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ModelParameterError(
                f"VscmgDriveLimits.wheel_speed_bounds_rad_s = {self.wheel_speed_bounds_rad_s!r}"
                " is invalid: give finite (min, max) with min < max [rad/s]"
            )
        object.__setattr__(self, "wheel_speed_bounds_rad_s", (lo, hi))
        object.__setattr__(self, "gimbal_angle_sigma_rad", check_nonnegative(
            self.gimbal_angle_sigma_rad, "VscmgDriveLimits.gimbal_angle_sigma_rad", "rad"))


@dataclass(frozen=True)
class DriveOutput:
    """A command after the limits.

    Attributes:
        u_applied: ``[phi_c (3) N, tau_gimbal (n), tau_rotor (n) N m]`` integrated.
        thrust_clipped, gimbal_torque_clipped, wheel_torque_clipped: per-entry flags.
        wheel_speed_limited: wheels whose torque the speed limiter removed (n).
        gimbal_rate_limited: gimbals whose torque the rate limit removed (n).
    """

    u_applied: Arr
    thrust_clipped: NDArray[np.bool_]
    gimbal_torque_clipped: NDArray[np.bool_]
    wheel_torque_clipped: NDArray[np.bool_]
    wheel_speed_limited: NDArray[np.bool_]
    gimbal_rate_limited: NDArray[np.bool_]


def limited_motor_torques(
    limits: VscmgDriveLimits, alpha_dot: Any, gamma_dot: Any, tau_gimbal: Any, tau_rotor: Any
) -> tuple[Any, Any]:
    """The motor torques after the drive limits (module docstring), elementwise on SX or
    numbers: clipped to the torque limits, then zeroed where a wheel at a speed bound or a
    gimbal at its rate limit would be driven further out."""
    lim = limits
    lo, hi = lim.wheel_speed_bounds_rad_s
    gr = lim.gimbal_rate_max_rad_s
    tg = ca.fmin(ca.fmax(tau_gimbal, -lim.gimbal_torque_max_Nm), lim.gimbal_torque_max_Nm)
    tr = ca.fmin(ca.fmax(tau_rotor, -lim.wheel_torque_max_Nm), lim.wheel_torque_max_Nm)
    wheel_out = ca.logic_or(ca.logic_and(gamma_dot >= hi, tr > 0.0),
                            ca.logic_and(gamma_dot <= lo, tr < 0.0))  # fmt: skip
    rate_out = ca.logic_or(ca.logic_and(alpha_dot >= gr, tg > 0.0),
                           ca.logic_and(alpha_dot <= -gr, tg < 0.0))  # fmt: skip
    return ca.if_else(rate_out, 0.0, tg), ca.if_else(wheel_out, 0.0, tr)


def apply_drive_limits(
    limits: VscmgDriveLimits, alpha_dot: Arr, gamma_dot: Arr, command: ArrayLike
) -> DriveOutput:
    """``command = [phi_c (3), tau_gimbal (n), tau_rotor (n)]`` after the limits (module
    docstring) at the gimbal rates ``alpha_dot`` and wheel speeds ``gamma_dot`` [rad/s]."""
    lim = limits
    n = int(np.size(alpha_dot))
    u = as_vector(command, 3 + 2 * n, "command")
    phi, tg, tr = u[0:3], u[3 : 3 + n], u[3 + n :]
    ad, w = np.asarray(alpha_dot, dtype=float), np.asarray(gamma_dot, dtype=float)
    limited = limited_motor_torques(lim, ca.DM(ad), ca.DM(w), ca.DM(tg), ca.DM(tr))
    tg_l, tr_l = (np.asarray(ca.DM(v), dtype=float).reshape(-1) for v in limited)
    gt_clip = np.abs(tg) > lim.gimbal_torque_max_Nm
    wt_clip = np.abs(tr) > lim.wheel_torque_max_Nm
    rate_lim = (tg_l == 0.0) & (np.clip(tg, -lim.gimbal_torque_max_Nm,
                                        lim.gimbal_torque_max_Nm) != 0.0)  # fmt: skip
    wheel_lim = (tr_l == 0.0) & (np.clip(tr, -lim.wheel_torque_max_Nm,
                                         lim.wheel_torque_max_Nm) != 0.0)  # fmt: skip
    return DriveOutput(
        np.concatenate([np.clip(phi, -lim.thrust_max_N, lim.thrust_max_N), tg_l, tr_l]),
        np.abs(phi) > lim.thrust_max_N, gt_clip, wt_clip, wheel_lim, rate_lim,
    )  # fmt: skip


class VscmgChaserTruth:
    """The VSCMG chaser as the hardware sees its commands (module docstring).

    Args:
        chaser: the full model (``VscmgMode.VSCMG``).
        limits: the thruster and drive limits, the gimbal-angle sensor noise.

    Raises:
        ModelParameterError: a mode other than VSCMG (the drives of this module have a
            gimbal and a wheel motor per unit).
    """

    def __init__(self, chaser: VscmgChaser, limits: VscmgDriveLimits) -> None:
        if not isinstance(chaser, VscmgChaser) or chaser.mode is not VscmgMode.VSCMG:
            raise ModelParameterError(
                "VscmgChaserTruth needs a VscmgChaser in VscmgMode.VSCMG (a gimbal and a wheel "
                f"motor per unit), got {type(chaser).__name__}"
                + (f" in mode {chaser.mode.value}" if isinstance(chaser, VscmgChaser) else "")
            )
        if not isinstance(limits, VscmgDriveLimits):
            raise ModelParameterError(
                f"limits must be a VscmgDriveLimits, got {type(limits).__name__}"
            )
        self.chaser = chaser
        self.limits = limits
        sl = chaser.state_slices
        self._alpha = sl["alpha"]
        self._alpha_dot = sl["alpha_dot"]
        self._gamma_dot = sl["gamma_dot"]

    @property
    def n(self) -> int:
        """Number of units."""
        return self.chaser.n

    def apply_limits(self, x: ArrayLike, command: ArrayLike) -> DriveOutput:
        """The command ``[phi_c, tau_gimbal, tau_rotor]`` the dynamics receive at state
        ``x`` (module docstring)."""
        xv = as_vector(x, self.chaser.nx, "x")
        return apply_drive_limits(self.limits, xv[self._alpha_dot], xv[self._gamma_dot],
                                  command)  # fmt: skip

    def measure(self, x: ArrayLike, rng: np.random.Generator) -> Arr:
        """The state with gimbal-angle sensor noise (module docstring)."""
        xv = as_vector(x, self.chaser.nx, "x").copy()
        sigma = self.limits.gimbal_angle_sigma_rad
        if sigma > 0.0:
            xv[self._alpha] += rng.normal(0.0, sigma, self.n)
        return xv

    @cached_property
    def _momenta(self) -> ca.Function:
        return self.chaser.momenta

    def momenta(self, x: ArrayLike, p: ArrayLike | None = None) -> tuple[Arr, Arr]:
        """``(linear momentum M R nu [N s], angular momentum R Pi [N m s])``, inertial:
        hub + gimbals + wheels about the (hub) centre of mass (thesis eq. 66)."""
        xv = as_vector(x, self.chaser.nx, "x")
        pv = np.zeros(self.chaser.np) if p is None else as_vector(p, self.chaser.np, "p")
        out = self._momenta(xv, pv)
        return (np.asarray(out[0], dtype=float).reshape(3),
                np.asarray(out[2], dtype=float).reshape(3))  # fmt: skip
