"""The closed loops' truth plant when a docking scenario's ``[actuators] type = "vscmg"``.

:func:`build_vscmg_plant` builds :class:`~guidance.plant.vscmg_truth.VscmgTruthPlant`: the
scenario's chaser (``[chaser]`` mass and inertia are the whole vehicle's) with the full
VSCMG dynamics of its units, the drive limits of ``[actuators]`` and the continuous
on-board loop that realises the controller's body torque: the singularity-robust steering
law (:class:`~guidance.control.steering.VscmgSteering`) and the gimbal servo
(:class:`~guidance.control.steering.GimbalRateServo`, bandwidth ``SERVO_BANDWIDTH_RAD_S``),
gimbal-rate commands scaled into ``RATE_COMMAND_FRACTION`` of the limit
(:func:`~guidance.control.vscmg_realisation.continuous_motor_law`: at the limit itself
the drive's hard stop and the servo's holding torque chatter, measured on ``arpo track``
of the VSCMG plan: a gimbal held at -0.05 rad/s, CVODES exhausted its steps in one
sample), and, with
``[actuators] desaturation``, the momentum management of
:mod:`guidance.plant.desaturation`.

:func:`vscmg_metrics` are the run's figures of the units (:data:`VSCMG_METRIC_KEYS`: the
smallest singularity measure against its floor, the wheel-speed extremes against their
bounds, the stored momentum), :func:`vscmg_summary_line` their line of the run summary.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from dynamics.vscmg_chaser import VscmgChaser
from guidance.control.steering import GimbalRateServo, VscmgSteering
from guidance.control.vscmg_realisation import (
    RATE_LIMIT_MARGIN,
    VscmgTorqueRealisation,
    continuous_motor_law,
)
from guidance.plant import TruthPlantConfig
from guidance.plant.desaturation import Desaturation
from guidance.plant.vscmg_chaser import VscmgDriveLimits
from guidance.plant.vscmg_truth import VscmgTruthPlant
from guidance.scenario import Scenario
from guidance.scenario.actuators import MomentumActuators
from guidance.scenario.closed_loop import ClosedLoopConfig

__all__ = ["RATE_COMMAND_FRACTION", "SERVO_BANDWIDTH_RAD_S", "VSCMG_METRIC_KEYS",
           "build_vscmg_plant", "vscmg_metrics", "vscmg_summary_line",
           "vscmg_truth_setup"]  # fmt: skip

#: The VSCMG run's metrics (:func:`vscmg_metrics`), added to a mission's metrics when its
#: plant has VSCMG units.
VSCMG_METRIC_KEYS = ("min_singularity_measure", "singularity_floor", "peak_wheel_speed_rpm",
                     "min_wheel_speed_rpm", "wheel_speed_max_rpm", "wheel_speed_min_rpm",
                     "peak_stored_momentum_Nms", "initial_stored_momentum_Nms")  # fmt: skip

_RPM = 60.0 / (2.0 * math.pi)

#: Gimbal-rate loop gain of the on-board servo [rad/s] (time constant 0.05 s).
SERVO_BANDWIDTH_RAD_S = 20.0

#: The on-board steering's gimbal-rate commands are scaled into this fraction of the
#: drives' limit (module docstring; the realisation's own margin).
RATE_COMMAND_FRACTION = RATE_LIMIT_MARGIN


def vscmg_truth_setup(config: ClosedLoopConfig, scenario: Scenario,
                      units: MomentumActuators) -> tuple[TruthPlantConfig, VscmgDriveLimits]:
    """The truth plant's configuration (the scenario's chaser and target, the closed loop's
    gravity, actuator effects, sensors and mismatch) and the units' drive limits."""
    spec: Any = scenario.spec
    cfg = TruthPlantConfig(spec.chaser, spec.target, gravity=config.gravity,
                           actuators=config.actuators, sensors=config.sensors,
                           mismatch=config.mismatch)  # fmt: skip
    limits = VscmgDriveLimits(
        thrust_max_N=np.asarray(spec.actuators.thrust_max_N, dtype=float),
        gimbal_torque_max_Nm=units.gimbal_torque_max_Nm,
        wheel_torque_max_Nm=units.wheel_torque_max_Nm,
        gimbal_rate_max_rad_s=units.gimbal_rate_max_rad_s,
        wheel_speed_bounds_rad_s=units.wheel_speed_bounds_rad_s,
        gimbal_angle_sigma_rad=units.gimbal_angle_sigma_rad,
    )  # fmt: skip
    return cfg, limits


def build_vscmg_plant(config: ClosedLoopConfig, scenario: Scenario,
                      units: MomentumActuators) -> VscmgTruthPlant:  # fmt: skip
    """The truth plant with the scenario's VSCMG chaser (module docstring)."""
    cfg, limits = vscmg_truth_setup(config, scenario, units)
    sc = units.spacecraft
    realisation = VscmgTorqueRealisation(
        VscmgChaser(sc), VscmgSteering(sc),
        GimbalRateServo(sc, bandwidth_rad_s=SERVO_BANDWIDTH_RAD_S), units.gimbal_rate_max_rad_s,
    )  # fmt: skip
    internal0 = np.concatenate([units.gimbal0_rad, np.zeros(sc.n), units.wheel_speed0_rad_s])
    desat = Desaturation(units.desaturation) if units.desaturation is not None else None
    return VscmgTruthPlant(cfg, config.initial, sc, internal0, limits,
                           continuous_motor_law(realisation, RATE_COMMAND_FRACTION),
                           config.sensors.seed or 0,
                           desaturation=desat)  # fmt: skip


def vscmg_metrics(plant: VscmgTruthPlant, units: MomentumActuators) -> dict[str, float]:
    """The units' figures over the run (:data:`VSCMG_METRIC_KEYS`), from the plant's
    per-sample extremes: ``min_singularity_measure`` (smallest ``m = det(C C^T)``) and the
    ``[actuators] singularity_floor``; ``peak_wheel_speed_rpm`` / ``min_wheel_speed_rpm``
    (largest / smallest ``|Omega_i|`` of any unit) and the bounds ``wheel_speed_max_rpm`` /
    ``wheel_speed_min_rpm``; ``peak_stored_momentum_Nms`` (largest ``|h|``) and
    ``initial_stored_momentum_Nms`` (``|h|`` at the start)."""
    lo, hi = units.wheel_speed_bounds_rad_s
    h0 = plant.unit_history()[0, 1 + 3 * units.n : 4 + 3 * units.n]
    return {
        "min_singularity_measure": float(plant.singularity_min),
        "singularity_floor": float(units.singularity_floor),
        "peak_wheel_speed_rpm": float(plant.wheel_speed_peak) * _RPM,
        "min_wheel_speed_rpm": float(plant.wheel_speed_low) * _RPM,
        "wheel_speed_max_rpm": float(hi) * _RPM,
        "wheel_speed_min_rpm": float(lo) * _RPM,
        "peak_stored_momentum_Nms": float(plant.stored_momentum_max),
        "initial_stored_momentum_Nms": float(np.linalg.norm(h0)),
    }


def vscmg_summary_line(metrics: dict[str, float]) -> str:
    """The summary's line of the units (``metrics`` holds :data:`VSCMG_METRIC_KEYS`)."""
    m = metrics
    return (f"  VSCMG units       singularity measure min {m['min_singularity_measure']:.3g} "
            f"(floor {m['singularity_floor']:.3g}); wheel speeds "
            f"{m['min_wheel_speed_rpm']:.0f}-{m['peak_wheel_speed_rpm']:.0f} rpm (bounds "
            f"{m['wheel_speed_min_rpm']:.0f}-{m['wheel_speed_max_rpm']:.0f}); stored momentum "
            f"peak {m['peak_stored_momentum_Nms']:.3g} N m s (start "
            f"{m['initial_stored_momentum_Nms']:.3g})")
