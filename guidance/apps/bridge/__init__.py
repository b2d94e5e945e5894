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

Basilisk is imported lazily (inside the functions that run it).
"""

from guidance.apps.bridge.basilisk_tracker import (
    BridgeRun,
    TrackerAttachment,
    make_tracker_module,
    run_tracker_in_basilisk,
    spacecraft_on_reference,
)
from guidance.apps.bridge.bounds import TrackingBound, gravity_acceleration, stated_bound
from guidance.apps.bridge.scenario import ApproachSlew, BridgeResult, BridgeScenario, leo_orbit

__all__ = [
    "ApproachSlew",
    "BridgeResult",
    "BridgeRun",
    "BridgeScenario",
    "TrackerAttachment",
    "TrackingBound",
    "gravity_acceleration",
    "leo_orbit",
    "make_tracker_module",
    "run_tracker_in_basilisk",
    "spacecraft_on_reference",
    "stated_bound",
]
