"""``arpo nmpc`` with ``[closed_loop.nmpc] model = "vscmg"``: the NMPC on the VSCMG chaser
model flown on the VSCMG truth plant commanded at its units (way (a); the default
``"ideal_torque"`` is way (b): the body torque realised by the steering law and the gimbal
servo, :mod:`guidance.apps.missions.vscmg`).

- :func:`build_unit_plant`: :class:`~guidance.plant.vscmg_unit_truth.VscmgUnitTruthPlant`
  with the scenario's chaser, units and drive limits, its on-board loop the computed-torque
  servo of the commanded accelerations
  (:func:`~guidance.control.vscmg_nmpc.servo_acceleration_law`, bandwidth
  ``SERVO_BANDWIDTH_RAD_S`` of the steering loop's servo);
- :func:`unit_nmpc_controller`: :class:`~guidance.control.vscmg_nmpc.VscmgNmpcController`
  on :class:`~ocp.problems.docking.vscmg_nmpc.VscmgDockingNmpc` built from the scenario's
  VSCMG docking specification (:func:`~guidance.apps.solve.vscmg_docking.vscmg_docking_spec`:
  the units of the docking OCP and their limits) and the controller's mismatched docking
  model, the units read by the plant's sensors.
"""

from __future__ import annotations

import numpy as np

from dynamics.errors import ScenarioError
from guidance.apps.missions.vscmg import SERVO_BANDWIDTH_RAD_S, vscmg_truth_setup
from guidance.apps.solve.vscmg_docking import vscmg_docking_spec
from guidance.control.nmpc import docking_model_for_plant
from guidance.control.steering import GimbalRateServo
from guidance.control.vscmg_nmpc import VscmgNmpcController, servo_acceleration_law
from guidance.plant.vscmg_unit_truth import VscmgUnitTruthPlant
from guidance.scenario import Scenario
from guidance.scenario.actuators import MomentumActuators
from guidance.scenario.closed_loop import ClosedLoopConfig
from ocp.problems.docking.vscmg_nmpc import VscmgDockingNmpc

__all__ = ["build_unit_plant", "unit_nmpc_controller"]


def build_unit_plant(config: ClosedLoopConfig, scenario: Scenario,
                     units: MomentumActuators) -> VscmgUnitTruthPlant:  # fmt: skip
    """The truth plant of the VSCMG chaser commanded at its units (module docstring)."""
    cfg, limits = vscmg_truth_setup(config, scenario, units)
    sc = units.spacecraft
    law = servo_acceleration_law(GimbalRateServo(sc, bandwidth_rad_s=SERVO_BANDWIDTH_RAD_S))
    internal0 = np.concatenate([units.gimbal0_rad, np.zeros(sc.n), units.wheel_speed0_rad_s])
    return VscmgUnitTruthPlant(cfg, config.initial, sc, internal0, limits, law,
                               config.sensors.seed or 0)  # fmt: skip


def unit_nmpc_controller(
    scenario: Scenario, config: ClosedLoopConfig, plant: VscmgUnitTruthPlant
) -> tuple[VscmgNmpcController, tuple[str, ...]]:
    """The VSCMG NMPC controller of a scenario (module docstring) and its setup note."""
    units = scenario.actuators
    if not isinstance(units, MomentumActuators):  # closed_loop_config refused it already
        raise ScenarioError(
            "[closed_loop.nmpc] model = \"vscmg\" needs [actuators] type = \"vscmg\""
        )
    pc, pt = config.ports
    model = docking_model_for_plant(plant, pc, pt)
    vspec = vscmg_docking_spec(scenario, units)
    cfg = config.nmpc.config
    nmpc = VscmgDockingNmpc(model, vspec, cfg)
    ctrl = VscmgNmpcController(nmpc, plant.measure_units, pc, pt, config.nmpc.plan,
                               model.chaser)  # fmt: skip
    note = (f"NMPC {cfg.mode.value} on the VSCMG model ({nmpc.n} units: states alpha, "
            f"alpha', Omega; controls thrust and servo accelerations; N = {cfg.N} x "
            f"{cfg.sample_time_s:g} s), hold point {config.nmpc.plan.hold_standoff_m:g} m "
            f"out on the port axis, built in {nmpc.build_time_s:.1f} s")  # fmt: skip
    return ctrl, (note,)
