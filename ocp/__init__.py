"""Optimal control: transcription of ``dynamics`` models into parametric NLPs and their solution.

Declare -> transcribe -> solve::

    from ocp import OptimalControlProblem, MultipleShooting
    prob = OptimalControlProblem(ode)          # ode(x, u, p) -> xdot
    ...                                        # horizon, bounds, constraints, costs
    nlp = MultipleShooting(N=40).transcribe(prob)
    result = nlp.solve(parameters={...})
"""

from __future__ import annotations

from ocp.collocation import CollocationScheme, DirectCollocation, collocation_coefficients
from ocp.errors import OcpDefinitionError, OcpSolveError, SolverOptionError
from ocp.initial_guess import InitialGuess, constant_guess, guess_from_functions, linear_guess
from ocp.multiple_shooting import MultipleShooting
from ocp.phases import Link, MultiPhaseProblem, MultiPhaseResult, Phase
from ocp.problem import (
    ConstraintGroup,
    ConstraintKind,
    CostKind,
    CostTerm,
    FixedHorizon,
    FreeHorizon,
    OptimalControlProblem,
    Parameter,
    Scaling,
)
from ocp.result import OcpResult, SampledTrajectory
from ocp.solvers import QpSolver, SolverConfig, SolverKind
from ocp.transcription import IntervalPieces, TranscribedOcp, Transcription

__all__ = [
    "CollocationScheme",
    "ConstraintGroup",
    "ConstraintKind",
    "CostKind",
    "CostTerm",
    "DirectCollocation",
    "FixedHorizon",
    "FreeHorizon",
    "InitialGuess",
    "IntervalPieces",
    "Link",
    "MultiPhaseProblem",
    "MultiPhaseResult",
    "MultipleShooting",
    "OcpDefinitionError",
    "OcpResult",
    "OcpSolveError",
    "OptimalControlProblem",
    "Parameter",
    "Phase",
    "QpSolver",
    "SampledTrajectory",
    "Scaling",
    "SolverConfig",
    "SolverKind",
    "SolverOptionError",
    "TranscribedOcp",
    "Transcription",
    "collocation_coefficients",
    "constant_guess",
    "guess_from_functions",
    "linear_guess",
]
