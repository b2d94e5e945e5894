"""Docking as two phases of free durations: the approach (keep-out) and the final approach
(cone), joined at a switching time the optimiser chooses (:mod:`ocp.phases`).

:class:`~ocp.problems.docking.problem.DockingProblem` splits ONE grid at the fixed node
fraction ``final_phase_fraction`` (:class:`~ocp.problems.docking.spec.PathConstraints`),
so the switching time is that fraction of ``T``. Here the two phases are two
:class:`~ocp.phases.Phase` objects declared by :meth:`DockingProblem.declare` (the same
model, limits, objective and scaling): ``approach`` on ``N_approach`` intervals with the
initial state and the keep-out at its nodes ``1 .. N_approach``, ``final`` on
``N_final`` intervals with the cone at its nodes ``0 .. N_final - 1`` and the terminal set;
the state is continuous at the junction (both constraints hold there, as at the switch
node of the single grid) and a link bounds the total duration by the spec's horizon
(``T_1 + T_2`` in ``[lower_s, upper_s]``, or equal to the fixed one).

With ``N_approach = k_s`` and ``N_final = N - k_s`` (the defaults: the single grid's split)
the single-grid optimum is a feasible point of the two-phase NLP (both phases then have
its step ``T / N``), so the two-phase optimum started there can only be as good or better:
:meth:`PhasedDocking.solve` starts from :meth:`DockingProblem.solve` (its homotopy).
Objectives with a fuel term are not supported yet (their slack controls are per phase).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dynamics.hints import Arr
from ocp.errors import OcpDefinitionError
from ocp.initial_guess import InitialGuess
from ocp.phases import Link, MultiPhaseProblem, MultiPhaseResult, Phase, TranscribedMultiPhase
from ocp.problems._common import Discretisation
from ocp.problems.docking.problem import DockingProblem
from ocp.problems.docking.spec import DockingSpec
from ocp.result import OcpResult
from ocp.solvers import SolverConfig


@dataclass(frozen=True)
class PhasedSolution:
    """The two-phase result and the single-grid solve that started it.

    Attributes:
        result: the two-phase :class:`~ocp.phases.MultiPhaseResult` (``phase('approach')``,
            ``phase('final')``).
        start: the :class:`~ocp.result.OcpResult` of :meth:`DockingProblem.solve`.
    """

    result: MultiPhaseResult
    start: OcpResult

    @property
    def switch_time_s(self) -> float:
        """When the final approach starts [s]."""
        return float(self.result.durations[0])


def _segment(res: OcpResult, k0: int, k1: int) -> InitialGuess:
    """Nodes ``k0 .. k1`` of ``res`` as a guess starting at ``t = 0`` (controls held)."""
    t = res.t
    mid = 0.5 * (t[k0:k1] + t[k0 + 1 : k1 + 1])
    tt = np.concatenate([[t[k0]], mid, [t[k1]]])
    U = res.U[k0:k1]
    held = np.vstack([U[:1], U, U[-1:]])
    return InitialGuess(tt - t[k0], res.sample(tt).states, held)


class PhasedDocking:
    """Approach and final approach as two phases of free durations (module docstring).

    Args:
        spec: the docking specification (its keep-out and cone define the phases).
        N_approach, N_final: the phases' intervals (default: the single grid's split).
        solver: the NLP solver (the family's default IPOPT).

    Raises:
        OcpDefinitionError: an objective with a fuel term.
    """

    def __init__(
        self,
        spec: DockingSpec,
        N_approach: int | None = None,
        N_final: int | None = None,
        solver: SolverConfig | None = None,
    ) -> None:
        if spec.objective.fuel_weight > 0.0:
            raise OcpDefinitionError(
                "PhasedDocking: objectives with a fuel term are not supported yet (the fuel "
                "slacks are per phase); use DockingProblem, or a time / energy objective"
            )
        self.single = DockingProblem(spec, solver)
        ks, N = self.single.k_switch, self.single.N
        self.N_approach = ks if N_approach is None else int(N_approach)
        self.N_final = N - ks if N_final is None else int(N_final)
        d = spec.discretisation
        hz = spec.horizon
        upper = float(hz.upper_s if hz.is_free else hz.fixed_s)  # type: ignore[arg-type]
        lower = float(hz.lower_s if hz.is_free else hz.fixed_s)  # type: ignore[arg-type]
        phases = []
        for name, n, first in (("approach", self.N_approach, True),
                               ("final", self.N_final, False)):  # fmt: skip
            prob = self.single.declare(name=f"docking_{name}", initial_state=first,
                                       terminal=not first)  # fmt: skip
            T_g = self.single._homotopy_horizon() * n / N
            prob.set_free_horizon(1e-3 * upper, upper, min(T_g, upper))
            tr = Discretisation(n, d.method, d.n_substeps, d.rk_method, d.degree, d.scheme,
                                integrator=d.integrator)  # fmt: skip
            phases.append(Phase(prob, tr.transcription(self.single.lie_attitude(prob)), name))
        nx = self.single.model.nx
        total = Link.custom("total_duration", 0, 1, lambda xf, x0, Tf, T0: Tf + T0, (nx, nx),
                            lower, upper, scale=upper)  # fmt: skip
        self.problem = MultiPhaseProblem(
            phases, [Link.continuity(0, 1, (nx, nx)), total], name="docking_phased")
        self.nlp: TranscribedMultiPhase = self.problem.transcribe(self.single.solver)

    def parameters(self, x0: Arr) -> dict[str, dict[str, Arr]]:
        """Per-phase parameters: the initial state, the keep-out switched on in the
        approach (nodes ``1 ..``), the cone in the final approach (nodes ``.. N - 1``)."""
        n1, n2 = self.N_approach, self.N_final
        ko = np.ones((n1 + 1, 1))
        ko[0] = 0.0
        cone = np.ones((n2 + 1, 1))
        cone[-1] = 0.0
        return {
            "approach": {"x0": x0, "keep_out_active": ko, "cone_active": np.zeros((n1 + 1, 1))},
            "final": {"keep_out_active": np.zeros((n2 + 1, 1)), "cone_active": cone},
        }

    def solve(self, *, allow_failure: bool = False) -> PhasedSolution:
        """The single-grid solve (its homotopy), split at its switch node, then the
        two-phase NLP from there."""
        start = self.single.solve()
        ks = self.single.k_switch
        guess = [_segment(start, 0, ks), _segment(start, ks, self.single.N)]
        res = self.nlp.solve(self.parameters(start.X[0]), guess=guess,
                             allow_failure=allow_failure)  # fmt: skip
        return PhasedSolution(res, start)


__all__ = ["PhasedDocking", "PhasedSolution"]
