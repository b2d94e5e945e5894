"""Problem families built on the OCP engine: docking to a tumbling target, attitude slews,
relative-motion transfers, and their initial guesses.

Each family is a frozen, validated ``*Spec`` (SI units) and a builder that transcribes ONE
parametric NLP at construction (initial states are NLP parameters, so re-solving for a new
state does not rebuild), with ``solve()`` returning an :class:`ocp.OcpResult` and
``verify()`` re-simulating the optimal controls with CVODES between the nodes:

- :mod:`ocp.problems.docking` — :class:`DockingProblem` (6-DOF, body-fixed thrust,
  tumbling target propagated in the OCP, keep-out region, approach cone, port alignment);
- :mod:`ocp.problems.slew` — :class:`RigidBodySlew`, :class:`VscmgSlew`;
- :mod:`ocp.problems.transfer` — :class:`TransferProblem` (CW / nonlinear relative motion);
- :mod:`ocp.problems.guesses` — SLERP, eigenaxis, CW and docking initial guesses.
"""

from __future__ import annotations

from ocp.problems._common import (
    Discretisation,
    Horizon,
    LimitKind,
    TargetOrbit,
    TranscriptionMethod,
    resimulate,
)
from ocp.problems.docking.model import (
    DockingModel,
    PrescribedTarget,
    RatesFrame,
    RelativeMotionModel,
)
from ocp.problems.docking.problem import DockingProblem, DockingVerification
from ocp.problems.docking.spec import (
    ActuatorLimits,
    ApproachCone,
    CaptureTolerances,
    ChaserInitialState,
    DockingObjective,
    DockingPhase,
    DockingSpec,
    HoldStation,
    KeepOutFrame,
    KeepOutZone,
    PathConstraints,
    PhaseConstraint,
    PortGeometry,
    TargetInitialState,
    TerminalConditions,
    TerminalSet,
    ToleranceShape,
)
from ocp.problems.docking.vscmg import VscmgDockingProblem, VscmgDockingSpec
from ocp.problems.guesses import (
    EigenaxisSlew,
    attitude_slerp_guess,
    cw_min_energy_guess,
    docking_guess,
    eigenaxis_slew,
)
from ocp.problems.slew import (
    RigidBodySlew,
    RigidSlewSpec,
    SlewObjective,
    SlewVerification,
    VscmgSlew,
    VscmgSlewSpec,
)
from ocp.problems.transfer import (
    TransferObjective,
    TransferProblem,
    TransferSpec,
    TransferVerification,
)

__all__ = [
    "ActuatorLimits",
    "ApproachCone",
    "CaptureTolerances",
    "ChaserInitialState",
    "Discretisation",
    "DockingModel",
    "DockingObjective",
    "DockingPhase",
    "DockingProblem",
    "DockingSpec",
    "DockingVerification",
    "EigenaxisSlew",
    "Horizon",
    "HoldStation",
    "KeepOutFrame",
    "KeepOutZone",
    "LimitKind",
    "PathConstraints",
    "PhaseConstraint",
    "PortGeometry",
    "PrescribedTarget",
    "RatesFrame",
    "RelativeMotionModel",
    "RigidBodySlew",
    "RigidSlewSpec",
    "SlewObjective",
    "SlewVerification",
    "TargetInitialState",
    "TargetOrbit",
    "TerminalConditions",
    "TerminalSet",
    "ToleranceShape",
    "TransferObjective",
    "TransferProblem",
    "TransferSpec",
    "TransferVerification",
    "TranscriptionMethod",
    "VscmgDockingProblem",
    "VscmgDockingSpec",
    "VscmgSlew",
    "VscmgSlewSpec",
    "attitude_slerp_guess",
    "cw_min_energy_guess",
    "docking_guess",
    "eigenaxis_slew",
    "resimulate",
]
