"""Symbolic CasADi models of spacecraft for rendezvous and proximity operations.

Layering: ``dynamics`` imports neither ``ocp`` nor ``guidance``. Conventions (equations.md
section 0): SI units, quaternions scalar-first ``(w, x, y, z)`` Hamilton product with
``R(q)`` mapping body to inertial, LVLH ``x`` radial, ``y`` along-track, ``z`` orbit normal.
Every model returns ``casadi.Function``s; ODEs follow ``ode(x, u, p) -> xdot``.

The most used names are re-exported here; each module documents the rest.
"""

from __future__ import annotations

from dynamics.attitude import Attitude
from dynamics.cw import ClohessyWiltshire
from dynamics.errors import (
    ArpoError,
    DimensionError,
    ModelParameterError,
    ScenarioError,
    SolverError,
    StateError,
)
from dynamics.frames import inertial_to_lvlh, lvlh_rotation, lvlh_to_inertial
from dynamics.gravity import EARTH, CentralBody, GravityModel
from dynamics.integrators import RKMethod, cvodes_integrator, propagate, rk_integrator
from dynamics.lagrange import EulerPoincareSystem, LagrangianSystem
from dynamics.lie_integrators import lgvi_rigid_body, rkmk_integrator
from dynamics.orbits import OrbitElements, elements_to_cartesian, kepler_propagate
from dynamics.quaternion import quat_mul, quat_to_rot, rot_to_quat
from dynamics.relative_nonlinear import CircularRelativeMotion, EllipticRelativeMotion
from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams, TumblingTarget
from dynamics.rigid_body_euler import EulerRigidBody
from dynamics.se3 import exp_se3, log_se3
from dynamics.so3 import exp_so3, hat, log_so3, vee
from dynamics.tracking_errors import tracking_errors
from dynamics.vscmg import VscmgMode, VscmgSpacecraft, VscmgUnit
from dynamics.vscmg_chaser import VscmgChaser
from dynamics.yamanaka_ankersen import YamanakaAnkersen

#: The toolkit's version, written only here: ``pyproject.toml`` reads it (setuptools
#: ``dynamic`` version, parsed without importing), ``arpo --version`` prints it and every
#: manifest records it, so a source checkout and the installed wheel report the same one.
__version__ = "0.2.0"

__all__ = [
    "EARTH",
    "ArpoError",
    "Attitude",
    "CentralBody",
    "CircularRelativeMotion",
    "ClohessyWiltshire",
    "DimensionError",
    "EllipticRelativeMotion",
    "EulerPoincareSystem",
    "EulerRigidBody",
    "GravityModel",
    "LagrangianSystem",
    "ModelParameterError",
    "OrbitElements",
    "RKMethod",
    "RigidBody6DOF",
    "RigidBodyParams",
    "ScenarioError",
    "SolverError",
    "StateError",
    "TumblingTarget",
    "VscmgChaser",
    "VscmgMode",
    "VscmgSpacecraft",
    "VscmgUnit",
    "YamanakaAnkersen",
    "__version__",
    "cvodes_integrator",
    "elements_to_cartesian",
    "exp_se3",
    "exp_so3",
    "hat",
    "inertial_to_lvlh",
    "kepler_propagate",
    "lgvi_rigid_body",
    "log_se3",
    "log_so3",
    "lvlh_rotation",
    "lvlh_to_inertial",
    "propagate",
    "quat_mul",
    "quat_to_rot",
    "rk_integrator",
    "rkmk_integrator",
    "rot_to_quat",
    "tracking_errors",
    "vee",
]
