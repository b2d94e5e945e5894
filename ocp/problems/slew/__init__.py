"""Attitude slews: a rigid body with per-axis torques, and a spacecraft with VSCMGs.

- :mod:`ocp.problems.slew.common` — what both share: :class:`SlewObjective`, the attitude
  error, :class:`SlewVerification` and the solve / CVODES re-simulation steps
  (:class:`~ocp.problems.slew.common.SlewProblem`);
- :mod:`ocp.problems.slew.rigid` — :class:`RigidSlewSpec`, :class:`RigidBodySlew`
  (``q' = 1/2 q (x) (0, Om)``, ``J Om' = (J Om) x Om + tau``, equations.md §2);
- :mod:`ocp.problems.slew.vscmg_model` — the compact VSCMG dynamics driven by gimbal and
  rotor accelerations, the same map from the generic Euler-Poincare model, and the
  singularity measure ``m(alpha) = det(C C^T)``;
- :mod:`ocp.problems.slew.vscmg` — :class:`VscmgSlewSpec`, :class:`VscmgSlew`.
"""

from __future__ import annotations

from ocp.problems.slew.common import (
    SlewObjective,
    SlewVerification,
    attitude_error,
    rotation_angle,
)
from ocp.problems.slew.rigid import RigidBodySlew, RigidSlewSpec, rigid_attitude_ode
from ocp.problems.slew.vscmg import VscmgSlew, VscmgSlewSpec
from ocp.problems.slew.vscmg_model import (
    vscmg_servo_model,
    vscmg_servo_model_full,
    vscmg_singularity_measure,
)

__all__ = [
    "RigidBodySlew",
    "RigidSlewSpec",
    "SlewObjective",
    "SlewVerification",
    "VscmgSlew",
    "VscmgSlewSpec",
    "attitude_error",
    "rigid_attitude_ode",
    "rotation_angle",
    "vscmg_servo_model",
    "vscmg_servo_model_full",
    "vscmg_singularity_measure",
]
