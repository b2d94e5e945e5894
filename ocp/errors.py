"""Exceptions raised by the optimal-control layer.

All derive from the project-wide classes in :mod:`dynamics.errors`, so a caller can catch
``ArpoError`` (everything), ``ValueError`` (bad declarations and options) or
``SolverError`` / ``RuntimeError`` (a failed solve).
"""

from __future__ import annotations

from dynamics.errors import ArpoError, SolverError


class OcpDefinitionError(ArpoError, ValueError):
    """An optimal-control problem or transcription is declared inconsistently.

    Raised on a non-positive horizon, ``N < 1``, wrong sizes, an expression that depends on
    a symbol it may not use (a terminal cost that depends on the control ...), duplicate
    names, or a problem that is incomplete when it is transcribed.
    """


class InfeasibleSpecError(OcpDefinitionError):
    """A problem specification that a cheap necessary condition refutes before any build.

    Raised by the problem families (:mod:`ocp.problems.bounds`) when no control within the
    limits can satisfy the specification: the horizon is shorter than the minimum time for
    the distance with the available acceleration, the thrust cannot follow the tumbling
    port, the torque cannot slew in time, or the geometry contradicts itself. The message
    names the keys involved, the bound with its number and unit, and the fix.

    Attributes:
        keys: the scenario keys (``'[horizon] upper_s'`` ...) the refusal involves.
    """

    def __init__(self, message: str, *, keys: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.keys = keys


class SolverOptionError(ArpoError, ValueError):
    """A solver option name or value is not accepted by the chosen solver plugin."""


class OcpSolveError(SolverError):
    """A solve did not converge; carries the solver status and the worst constraint group.

    Attributes:
        status: the solver's return status string (e.g. ``'Infeasible_Problem_Detected'``).
        iterations: iterations the solver ran.
        worst_group: name of the constraint group with the largest violation at the last
            iterate, or ``None`` if every group is satisfied.
        worst_violation: that violation, in the group's own (unscaled, SI) units.
    """

    def __init__(
        self,
        message: str,
        *,
        status: str,
        iterations: int,
        worst_group: str | None,
        worst_violation: float,
    ) -> None:
        super().__init__(message)
        self.status = status
        self.iterations = iterations
        self.worst_group = worst_group
        self.worst_violation = worst_violation
