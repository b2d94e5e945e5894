"""The VSCMG attitude controller as one sampled controller: torque law → steering → servo.

At every sampling instant ``t_k`` the torque law gives ``L_r(t_k, x_k)`` [N m] (body
frame), the steering law (:mod:`guidance.control.steering.vscmg_steering`) turns it into
``(α'_cmd, γ''_cmd)`` with its singularity measure ``δ``, and the gimbal-rate servo
(:mod:`guidance.control.steering.gimbal_servo`) turns those into the unit torques ``u_k``
through the model's own mass matrix (Schaub, Vadali & Junkins 1998; equations.md §7).
With feed-forward the servo is given ``α''_ff = (α'_cmd,k − α'_cmd,k−1) / (t_k − t_{k−1})``
(backward difference, zero at the first step).

:class:`SteeringChain` implements :class:`guidance.control.base.SampledController`: its
measurement is the full VSCMG state ``x`` (``dynamics.vscmg`` layout), its command the
unit torques ``u`` (``model.nu``); the closed loop is :mod:`guidance.sim.steering_loop`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynamics.errors import ModelParameterError
from dynamics.validation import as_vector
from guidance.control.attitude import TorqueLaw
from guidance.control.base import ControlDecision
from guidance.control.steering.gimbal_servo import GimbalRateServo
from guidance.control.steering.vscmg_steering import VscmgSteering, default_parameters

__all__ = ["SteeringChain"]


class SteeringChain:
    """Torque law → VSCMG steering → gimbal servo (module docstring).

    Each decision's ``stats`` carry the chain's intermediate commands: ``torque_command_Nm``
    (3, body frame), ``gimbal_rate_cmd_rad_s`` (n), ``rotor_accel_cmd_rad_s2`` (n) and the
    singularity measure ``singularity``. A non-finite servo command or ``δ`` is returned as
    a NaN command, which the closed loop's guard never passes to the plant.

    Args:
        steering, servo: built on the same ``VscmgSpacecraft`` object.
        torque_law: ``L_r(t, x)`` [N m], body frame (e.g.
            :class:`~guidance.control.attitude.QuaternionPD`).
        p: model parameters (``tau_ext`` [N m], and rotor speeds in CONSTANT_SPEED_CMG mode).
        feedforward: give the servo the backward-difference gimbal acceleration.

    Raises:
        ModelParameterError: steering and servo on different models.
        DimensionError: ``p`` of the wrong size (or missing rotor speeds).
    """

    sample_time: float | None = None

    def __init__(self, steering: VscmgSteering, servo: GimbalRateServo, torque_law: TorqueLaw,
                 p: ArrayLike | None = None, feedforward: bool = True) -> None:
        if servo.model is not steering.model:
            raise ModelParameterError(
                "simulate_steering: steering.model and servo.model must be the same "
                "VscmgSpacecraft object"
            )
        self.steering = steering
        self.servo = servo
        self.torque_law = torque_law
        self.model = steering.model
        self.parameters = default_parameters(self.model, p)
        self.feedforward = bool(feedforward)
        self._prev: tuple[float, NDArray[np.float64]] | None = None

    @property
    def measurement_size(self) -> int:
        """``model.nx``: the full state is measured."""
        return int(self.model.nx)

    @property
    def control_size(self) -> int:
        """``model.nu``: the unit torques."""
        return int(self.model.nu)

    def reset(self, t0: float, measurement: NDArray[np.float64]) -> None:
        """Forget the previous gimbal-rate command (no feed-forward at the first step)."""
        self._prev = None

    def step(self, t: float, measurement: NDArray[np.float64]) -> ControlDecision:
        """Unit torques ``u`` to hold over the next interval, given the state at ``t`` [s]."""
        x = np.asarray(measurement, dtype=float)
        L = as_vector(self.torque_law(float(t), x.copy()), 3, f"torque_law(t={t:g}, x)")
        pv = self.parameters
        cmd = self.steering.command(x, L, pv)
        n = self.model.n
        if self._prev is None or not self.feedforward:
            ff = np.zeros(n)
        else:
            t_prev, rate_prev = self._prev
            ff = (cmd.gimbal_rate - rate_prev) / (t - t_prev)
        self._prev = (float(t), cmd.gimbal_rate)
        sc = self.servo.command(x, cmd.gimbal_rate, cmd.rotor_acceleration, pv, ff)
        u = np.asarray(sc.u, dtype=float)
        if not math.isfinite(float(cmd.singularity)):
            u = np.full(u.size, np.nan)
        stats = {
            "torque_command_Nm": L,
            "gimbal_rate_cmd_rad_s": np.asarray(cmd.gimbal_rate, dtype=float),
            "rotor_accel_cmd_rad_s2": np.asarray(cmd.rotor_acceleration, dtype=float),
            "singularity": float(cmd.singularity),
        }
        return ControlDecision(u, stats=stats, control_size=self.control_size)
