"""Fly the project's guidance inside Basilisk (the Basilisk bridge; needs ``bsk`` to run).

- the tracker follows a :class:`~guidance.reference.adapter.ReferenceAdapter`: an exported
  ``Reference`` (inertial or target-LVLH frame) as a ``ReferenceSource`` (``sample_at(t)``).
- :func:`make_tracker_module`: a Basilisk Python module running ``SE3Tracker`` each task
  step (``SCStatesMsg`` in, ``CmdForceBodyMsg`` / ``CmdTorqueBodyMsg`` out, for an
  ``extForceTorque`` effector); :class:`TrackerAttachment` wires it into
  ``guidance.validation.basilisk_sim.run_basilisk``; :func:`run_tracker_in_basilisk`
  runs it and returns a :class:`BridgeRun` with the tracking errors.
- :func:`stated_bound` / :class:`TrackingBound`: the error the tracker guarantees inside
  Basilisk from its disturbance bounds (uncompensated gravity such as J2, reference
  interpolation, zero-order hold).
- :class:`BridgeScenario`, :class:`ApproachSlew`: the LEO approach-and-slew example and its
  TOML scenario (``scenarios/basilisk_bridge.toml``; ``python -m guidance.apps.bridge FILE``).
- :func:`load_solved_docking` / :class:`SolvedDocking`: the reference of an ``arpo solve``
  docking folder and the scenario it was solved from (``[reference] solve_dir``).
- :class:`BridgeVscmg` and :func:`run_vscmg_tracker_in_basilisk`: the VSCMG chaser on
  Basilisk's ``vscmgStateEffector``, the toolkit's steering law and gimbal servo as the
  torque allocation of the module (``[chaser] attitude_actuator = "vscmg"``).
- :func:`fly_own_loop` and :func:`compare_loops`: the same reference flown by the
  toolkit's own loop (the tracker on our plant model, CVODES) and the two flights compared.

Basilisk is imported lazily (inside the functions that run it).
"""

from guidance.apps.bridge.basilisk_tracker import (
    BridgeRun,
    TrackerAttachment,
    make_tracker_module,
    run_tracker_in_basilisk,
    spacecraft_on_reference,
)
from guidance.apps.bridge.basilisk_vscmg import run_vscmg_tracker_in_basilisk
from guidance.apps.bridge.bounds import TrackingBound, gravity_acceleration, stated_bound
from guidance.apps.bridge.comparison import LoopComparison, compare_loops
from guidance.apps.bridge.own_loop import OwnLoopRun, fly_own_loop
from guidance.apps.bridge.scenario import (
    ApproachSlew,
    AttitudeActuator,
    BridgeResult,
    BridgeScenario,
    leo_orbit,
)
from guidance.apps.bridge.solved import SolvedDocking, load_solved_docking
from guidance.apps.bridge.vscmg_actuation import BridgeVscmg

__all__ = [
    "ApproachSlew",
    "AttitudeActuator",
    "BridgeResult",
    "BridgeRun",
    "BridgeScenario",
    "BridgeVscmg",
    "LoopComparison",
    "OwnLoopRun",
    "SolvedDocking",
    "TrackerAttachment",
    "TrackingBound",
    "compare_loops",
    "fly_own_loop",
    "gravity_acceleration",
    "leo_orbit",
    "load_solved_docking",
    "make_tracker_module",
    "run_tracker_in_basilisk",
    "run_vscmg_tracker_in_basilisk",
    "spacecraft_on_reference",
    "stated_bound",
]
