"""The closed loops' truth plant when a docking scenario's ``[actuators] type = "vscmg"``.

:func:`build_vscmg_plant` builds :class:`~guidance.plant.vscmg_truth.VscmgTruthPlant`: the
scenario's chaser (``[chaser]`` mass and inertia are the whole vehicle's) with the full
VSCMG dynamics of its units, the drive limits of ``[actuators]`` and the continuous
on-board loop that realises the controller's body torque: the singularity-robust steering
law (:class:`~guidance.control.steering.VscmgSteering`) and the gimbal servo
(:class:`~guidance.control.steering.GimbalRateServo`, bandwidth ``SERVO_BANDWIDTH_RAD_S``),
gimbal-rate commands scaled into the limit
(:func:`~guidance.control.vscmg_realisation.continuous_motor_law`), and, with
``[actuators] desaturation``, the momentum management of
:mod:`guidance.plant.desaturation`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dynamics.vscmg_chaser import VscmgChaser
from guidance.control.steering import GimbalRateServo, VscmgSteering
from guidance.control.vscmg_realisation import VscmgTorqueRealisation, continuous_motor_law
from guidance.plant import TruthPlantConfig
from guidance.plant.desaturation import Desaturation
from guidance.plant.vscmg_chaser import VscmgDriveLimits
from guidance.plant.vscmg_truth import VscmgTruthPlant
from guidance.scenario import Scenario
from guidance.scenario.actuators import MomentumActuators
from guidance.scenario.closed_loop import ClosedLoopConfig

__all__ = ["SERVO_BANDWIDTH_RAD_S", "build_vscmg_plant"]

#: Gimbal-rate loop gain of the on-board servo [rad/s] (time constant 0.05 s).
SERVO_BANDWIDTH_RAD_S = 20.0


def build_vscmg_plant(config: ClosedLoopConfig, scenario: Scenario,
                      units: MomentumActuators) -> VscmgTruthPlant:  # fmt: skip
    """The truth plant with the scenario's VSCMG chaser (module docstring)."""
    spec: Any = scenario.spec
    cfg = TruthPlantConfig(spec.chaser, spec.target, gravity=config.gravity,
                           actuators=config.actuators, sensors=config.sensors,
                           mismatch=config.mismatch)  # fmt: skip
    sc = units.spacecraft
    limits = VscmgDriveLimits(
        thrust_max_N=np.asarray(spec.actuators.thrust_max_N, dtype=float),
        gimbal_torque_max_Nm=units.gimbal_torque_max_Nm,
        wheel_torque_max_Nm=units.wheel_torque_max_Nm,
        gimbal_rate_max_rad_s=units.gimbal_rate_max_rad_s,
        wheel_speed_bounds_rad_s=units.wheel_speed_bounds_rad_s,
        gimbal_angle_sigma_rad=units.gimbal_angle_sigma_rad,
    )  # fmt: skip
    realisation = VscmgTorqueRealisation(
        VscmgChaser(sc), VscmgSteering(sc),
        GimbalRateServo(sc, bandwidth_rad_s=SERVO_BANDWIDTH_RAD_S), units.gimbal_rate_max_rad_s,
    )  # fmt: skip
    internal0 = np.concatenate([units.gimbal0_rad, np.zeros(sc.n), units.wheel_speed0_rad_s])
    desat = Desaturation(units.desaturation) if units.desaturation is not None else None
    return VscmgTruthPlant(cfg, config.initial, sc, internal0, limits,
                           continuous_motor_law(realisation), config.sensors.seed or 0,
                           desaturation=desat)  # fmt: skip
