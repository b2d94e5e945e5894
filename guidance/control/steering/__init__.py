"""VSCMG steering: weighted minimum-norm steering law with singularity blending, the inner
gimbal-rate servo through the full dynamics (the closed loop is :mod:`guidance.sim.steering_loop`)
(Schaub, Vadali & Junkins 1998; equations.md §7)."""

from guidance.control.steering.gimbal_servo import GimbalRateServo, ServoCommand
from guidance.control.steering.vscmg_steering import (
    SteeringCommand,
    SteeringLaw,
    VscmgSteering,
    torque_jacobians,
)

__all__ = [
    "GimbalRateServo",
    "ServoCommand",
    "SteeringCommand",
    "SteeringLaw",
    "VscmgSteering",
    "torque_jacobians",
]
