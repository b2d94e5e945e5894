"""A body force and torque command realised on a VSCMG chaser: thrusters + steering + servo.

A tracker written for an ideal actuator commands ``[F (3) N, L (3) N m]`` in the chaser
body frame. On a chaser with a VSCMG cluster (:class:`dynamics.vscmg_chaser.VscmgChaser`)
``F`` goes to the body-fixed thrusters unchanged and ``L`` is realised by the
singularity-robust steering law (:class:`~guidance.control.steering.VscmgSteering`,
Schaub, Vadali & Junkins 1998: weighted minimum-norm ``(alpha'_cmd, gamma''_cmd)`` with the
wheels taking over as ``delta = det(C C^T)/h^6`` falls) and the gimbal-rate servo
(:class:`~guidance.control.steering.GimbalRateServo`: computed torque through the model's
own mass matrix). The steering's output is scaled down uniformly when a gimbal-rate
command exceeds the drive's limit, so the realised torque keeps the commanded direction
with a smaller magnitude (stats ``rate_scale``).

:class:`VscmgChaserController` wraps a force/torque law ``(t, x) -> (F, L)`` and this
realisation as one sampled controller whose measurement is the VscmgChaser state and whose
command is ``[phi_c (3), tau_gimbal (n), tau_rotor (n)]``
(:mod:`guidance.sim.vscmg_chaser_loop` closes the loop on the truth model).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from dynamics.validation import as_vector, check_positive
from dynamics.vscmg_chaser import VscmgChaser
from guidance.control.base import ControlDecision
from guidance.control.steering.gimbal_servo import GimbalRateServo
from guidance.control.steering.vscmg_steering import VscmgSteering

__all__ = [
    "RATE_LIMIT_MARGIN",
    "ForceTorqueLaw",
    "VscmgChaserController",
    "VscmgTorqueRealisation",
    "continuous_motor_law",
]

#: The continuous on-board loop scales the gimbal-rate commands into this fraction of the
#: drives' limit: AT the limit the drives' rate limiter switches the gimbal torque off
#: (:func:`guidance.plant.vscmg_chaser.limited_motor_torques`), and a command riding it made
#: the truth plant's ODE chatter: CVODES ran out of steps 12 s into ``arpo nmpc`` and 60 s
#: into ``arpo track`` on the shipped docking_vscmg with the commands scaled to the limit
#: itself (0.98 removed the first, 0.95 the second).
RATE_LIMIT_MARGIN = 0.95

#: ``(t [s], x) -> (F [N], L [N m])``, body frame, for a VscmgChaser state ``x``.
ForceTorqueLaw = Callable[[float, NDArray[np.float64]], tuple[ArrayLike, ArrayLike]]


class VscmgTorqueRealisation:
    """``[F, L]`` -> ``[phi_c, tau_gimbal, tau_rotor]`` (module docstring).

    Args:
        chaser: the controller's model of the chaser.
        steering, servo: built on ``chaser.spacecraft`` (the same object).
        gimbal_rate_max_rad_s: the drives' gimbal-rate limit [rad/s].

    Raises:
        ModelParameterError: steering or servo on another model.
    """

    def __init__(self, chaser: VscmgChaser, steering: VscmgSteering, servo: GimbalRateServo,
                 gimbal_rate_max_rad_s: float) -> None:  # fmt: skip
        if steering.model is not chaser.spacecraft or servo.model is not chaser.spacecraft:
            raise ModelParameterError(
                "VscmgTorqueRealisation: steering.model and servo.model must be the chaser's "
                "own spacecraft object (chaser.spacecraft)"
            )
        self.chaser = chaser
        self.steering = steering
        self.servo = servo
        self.gimbal_rate_max_rad_s = check_positive(gimbal_rate_max_rad_s,
                                                    "gimbal_rate_max_rad_s", "rad/s")
        self._p = np.zeros(chaser.spacecraft.np)

    def realise(
        self, x: ArrayLike, force_N: ArrayLike, torque_Nm: ArrayLike,
        previous: tuple[float, Arr] | None = None,
    ) -> tuple[Arr, dict[str, float | Arr]]:  # fmt: skip
        """``(u, stats)``: the command realising ``force_N`` and ``torque_Nm`` (body frame)
        at the chaser state ``x``; stats: ``singularity`` (delta), ``rate_scale``,
        ``gimbal_rate_cmd_rad_s``, ``rotor_accel_cmd_rad_s2``. ``previous`` is
        ``(dt [s], alpha'_cmd of the previous sample)``: the servo then gets the
        backward-difference gimbal acceleration as feed-forward."""
        c = self.chaser
        xv = as_vector(x, c.nx, "x")
        F = as_vector(force_N, 3, "force_N")
        xs = np.asarray(c.vscmg_state(xv), dtype=float).reshape(-1)
        motors, stats = self.motor_torques(xs, torque_Nm, previous)
        return np.concatenate([F, motors]), stats

    def motor_torques(
        self, x_spacecraft: ArrayLike, torque_Nm: ArrayLike,
        previous: tuple[float, Arr] | None = None,
    ) -> tuple[Arr, dict[str, float | Arr]]:  # fmt: skip
        """``(tau (2n), stats)``: the gimbal and wheel motor torques realising ``torque_Nm``
        (body frame) at the ``VscmgSpacecraft`` state ``x_spacecraft`` (see :meth:`realise`)."""
        c = self.chaser
        xs = as_vector(x_spacecraft, c.spacecraft.nx, "x_spacecraft")
        L = as_vector(torque_Nm, 3, "torque_Nm")
        cmd = self.steering.command(xs, L, self._p)
        peak = float(np.max(np.abs(cmd.gimbal_rate)))
        scale = 1.0 if peak <= self.gimbal_rate_max_rad_s else self.gimbal_rate_max_rad_s / peak
        rate, accel = scale * cmd.gimbal_rate, scale * cmd.rotor_acceleration
        ff = np.zeros(c.n) if previous is None else (rate - previous[1]) / previous[0]
        sc = self.servo.command(xs, rate, accel, self._p, ff)
        u = np.asarray(sc.u, dtype=float)
        if not math.isfinite(float(cmd.singularity)):
            u = np.full(u.size, np.nan)
        stats: dict[str, float | Arr] = {
            "singularity": float(cmd.singularity), "rate_scale": float(scale),
            "gimbal_rate_cmd_rad_s": rate, "rotor_accel_cmd_rad_s2": accel,
        }  # fmt: skip
        return u, stats


class VscmgChaserController:
    """A force/torque law realised on the VSCMG chaser (module docstring); a sampled
    controller (``reset``, ``step``) with the backward-difference gimbal-acceleration
    feed-forward of :class:`~guidance.control.steering_chain.SteeringChain`."""

    sample_time: float | None = None

    def __init__(self, law: ForceTorqueLaw, realisation: VscmgTorqueRealisation) -> None:
        self.law = law
        self.realisation = realisation
        self._prev: tuple[float, Arr] | None = None

    @property
    def measurement_size(self) -> int:
        """The VscmgChaser state."""
        return int(self.realisation.chaser.nx)

    @property
    def control_size(self) -> int:
        """``[phi_c (3), tau_gimbal (n), tau_rotor (n)]``."""
        return 3 + 2 * self.realisation.chaser.n

    def reset(self, t0: float, measurement: NDArray[np.float64]) -> None:
        """Forget the previous gimbal-rate command."""
        self._prev = None

    def step(self, t: float, measurement: NDArray[np.float64]) -> ControlDecision:
        """The command to hold over the next interval, given the measured state at ``t``."""
        x = np.asarray(measurement, dtype=float)
        F, L = self.law(float(t), x.copy())
        prev = None if self._prev is None else (float(t) - self._prev[0], self._prev[1])
        u, stats = self.realisation.realise(x, F, L, prev)
        self._prev = (float(t), np.asarray(stats["gimbal_rate_cmd_rad_s"]))
        full = {"force_command_N": np.asarray(F, dtype=float),
                "torque_command_Nm": np.asarray(L, dtype=float), **stats}  # fmt: skip
        return ControlDecision(u, stats=full, control_size=self.control_size)


def continuous_motor_law(realisation: VscmgTorqueRealisation,
                         rate_fraction: float = RATE_LIMIT_MARGIN) -> ca.Function:  # fmt: skip
    """The realisation as the spacecraft's on-board attitude actuator loop in continuous time
    (its rate far above the guidance rate): SX Function ``(x, torque, alpha_noise) ->
    tau`` with ``x`` the ``VscmgSpacecraft`` state, ``torque`` the commanded body torque
    ``L`` [N m] of a controller that models the vehicle as a rigid body, ``alpha_noise`` (n)
    the gimbal-angle sensor error [rad] and ``tau`` the gimbal and wheel motor torques (2n)
    [N m]: the steering law and the gimbal servo evaluated on the sensed state, the
    gimbal-rate command scaled into ``rate_fraction`` of the limit (default
    :data:`RATE_LIMIT_MARGIN`; module docstring), no feed-forward. A truth plant puts it
    inside its ODE (:mod:`guidance.plant.vscmg_truth`).

    The units are steered to ``L + Om x h`` with ``h = Pi - J_lock Om`` the momentum they
    store (body axes, relative to the hub; ``Pi`` the vehicle's body angular momentum,
    ``J_lock`` its inertia with the gimbals locked): the vehicle's Euler equation is
    ``J_lock Om' = -Om x (J_lock Om + h) - h'`` (thesis eq. 66; Schaub & Junkins,
    Analytical Mechanics of Space Systems, sec. 4.8), so the units' torque ``-h' = L +
    Om x h`` gives the rigid body's ``J_lock Om' = L - Om x J_lock Om`` the controller
    models. Without the term the stored momentum acts as an unmodelled torque ``-Om x h``:
    0.09 N m on a chaser turning with a 2.4 deg/s tumble with |h| = 2.1 N m s, which held
    the docking_vscmg campaign's two misses 3.9-4.0 deg off the port axis.

    ``rate_fraction`` in ``(0, 1]``: the commands are scaled into this fraction of the
    limit (1: into the limit itself). Below 1 the servo holds the rates strictly inside
    the limit, off the drive's hard stop (:func:`guidance.plant.vscmg_chaser.
    limited_motor_torques` switches the gimbal torque off AT the limit): a servo holding a
    gimbal at the stop switches its torque on and off there, a sliding mode on which CVODES
    exhausts its step budget."""
    rate_fraction = float(rate_fraction)
    if not (0.0 < rate_fraction <= 1.0):
        raise ModelParameterError(
            f"continuous_motor_law: rate_fraction = {rate_fraction!r} must be in (0, 1]"
        )
    sc = realisation.chaser.spacecraft
    n = sc.n
    x = ca.SX.sym("x", sc.nx)
    L = ca.SX.sym("torque", 3)
    e = ca.SX.sym("alpha_noise", n)
    a = sc.state_slices["alpha"]
    sensed = ca.vertcat(x[: a.start], x[a] + e, x[a.stop :])
    p0 = ca.DM.zeros(sc.np)
    Om = sensed[sc.state_slice("omega")]
    J_lock = sc.mass_matrix(sensed[a])[0:3, 0:3]
    h = sc.momenta(sensed, p0)[0] - ca.mtimes(J_lock, Om)
    out = realisation.steering.function(sensed, p0, L + ca.cross(Om, h))
    ad, gdd = out[0], out[1]
    peak = ca.mmax(ca.fabs(ad))
    gr = rate_fraction * realisation.gimbal_rate_max_rad_s
    scale = ca.if_else(peak > gr, gr / peak, 1.0)
    tau = realisation.servo.function(sensed, p0, scale * ad, scale * gdd, ca.DM.zeros(n))[0]
    return ca.Function("on_board_motor_law", [x, L, e], [tau], ["x", "torque", "alpha_noise"],
                       ["tau"])  # fmt: skip
