"""VSCMG steering: weighted minimum-norm steering law with singularity blending, the inner
gimbal-rate servo through the full dynamics and a closed-loop simulation helper
(Schaub, Vadali & Junkins 1998; equations.md §7)."""

from guidance.steering.closed_loop import (
    QuaternionPD,
    SteeringRun,
    TorqueLaw,
    actuator_torque,
    simulate_steering,
)
from guidance.steering.gimbal_servo import GimbalRateServo, ServoCommand
from guidance.steering.vscmg_steering import (
    SteeringCommand,
    SteeringLaw,
    VscmgSteering,
    torque_jacobians,
)

__all__ = [
    "GimbalRateServo",
    "QuaternionPD",
    "ServoCommand",
    "SteeringCommand",
    "SteeringLaw",
    "SteeringRun",
    "TorqueLaw",
    "VscmgSteering",
    "actuator_torque",
    "simulate_steering",
    "torque_jacobians",
]
