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

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from dynamics.hints import Arr
from ocp.errors import OcpDefinitionError
from ocp.initial_guess import InitialGuess
from ocp.mesh import Mesh, warp_time
from ocp.phases import Link, MultiPhaseProblem, MultiPhaseResult, Phase, TranscribedMultiPhase
from ocp.problems._common import Discretisation
from ocp.problems.docking.problem import DockingProblem
from ocp.problems.docking.spec import DockingSpec
from ocp.refinement import resized
from ocp.refinement_phases import RefinedPhases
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


class _Sampled(Protocol):
    """A solution sampled in physical time on ``[0, T]`` (a multi-phase result or its
    refinement)."""

    def sample(self, t: Any) -> Any: ...


def solve_on_one_grid(single: DockingProblem, res: _Sampled, mesh: Mesh, T: float,
                      values: Mapping[str, Any], *, solver: SolverConfig | None = None,
                      pin_horizon: bool = False, allow_failure: bool = False,
                      name: str = "docking_phased_grid") -> OcpResult:  # fmt: skip
    """Phases of a docking as ONE solve of the single-grid NLP on ``mesh`` (the phases'
    nodes end to end, fractions of the total ``T`` [s]), whatever their number.

    The single-grid problem time-warped onto ``mesh`` (:mod:`ocp.mesh`) with the phases'
    per-node masks on its nodes (``values``: the initial state ``x0`` and the masks, one
    row per node of ``mesh``) is the phased NLP with its durations fixed in ratio, so
    started from the phased solution ``res`` (states at the nodes and midpoints, each
    interval's control held from its midpoint) it converges at once to the same point.
    ``pin_horizon``: the horizon held within 1e-9 of ``T`` (the phased total); ``solver``:
    the grid NLP's (default: ``single``'s).
    """
    N = mesh.N
    tau = mesh.fractions
    prob = single.declare(False, name=name)
    if pin_horizon:  # a feasible, optimal start of the pinned problem: IPOPT only
        prob.set_free_horizon(T * (1.0 - 1e-9), T * (1.0 + 1e-9), T)  # restores its interior
    warp_time(prob)
    nlp = resized(single.nlp.transcription, N).transcribe(
        prob, solver or single.solver, build=single.spec.discretisation.build)  # fmt: skip
    vals: dict[str, Any] = {**values, **mesh.warp_parameters()}
    mid = 0.5 * (tau[:-1] + tau[1:])
    frac = np.sort(np.concatenate([tau, mid]))
    k = np.clip(np.searchsorted(tau, frac, side="right") - 1, 0, N - 1)
    held = res.sample(mid[k] * T)
    s = np.interp(frac, tau, np.linspace(0.0, 1.0, N + 1)) * T  # the warped NLP's time
    guess = InitialGuess(s, res.sample(frac * T).states, held.controls)
    return nlp.solve(vals, guess=guess, allow_failure=allow_failure)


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
        single: the single-grid :class:`DockingProblem` of ``spec`` when already built
            (reused: not built again).

    Raises:
        OcpDefinitionError: an objective with a fuel term.
    """

    def __init__(
        self,
        spec: DockingSpec,
        N_approach: int | None = None,
        N_final: int | None = None,
        solver: SolverConfig | None = None,
        single: DockingProblem | None = None,
    ) -> None:
        if spec.objective.fuel_weight > 0.0:
            raise OcpDefinitionError(
                "PhasedDocking: objectives with a fuel term are not supported yet (the fuel "
                "slacks are per phase); use DockingProblem, or a time / energy objective"
            )
        self.single = single if single is not None else DockingProblem(spec, solver)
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

    def parameters(self, x0: Arr, N_approach: int | None = None,
                   N_final: int | None = None) -> dict[str, dict[str, Arr]]:  # fmt: skip
        """Per-phase parameters: the initial state, the keep-out switched on in the
        approach (nodes ``1 ..``), the cone in the final approach (nodes ``.. N - 1``);
        ``N_approach``, ``N_final``: the phases' intervals on a refined mesh (default:
        the NLP's)."""
        n1 = self.N_approach if N_approach is None else int(N_approach)
        n2 = self.N_final if N_final is None else int(N_final)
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

    def single_grid(self, sol: PhasedSolution, *, allow_failure: bool = False,
                    refined: RefinedPhases | None = None,
                    solver: SolverConfig | None = None) -> PhasedGrid:  # fmt: skip
        """The two-phase solution as ONE solve of the single-grid NLP on its mesh
        (``refined``: the phases refined on their own meshes from ``sol``,
        :func:`ocp.refinement_phases.refine_phases`; their meshes end to end are then the
        grid's, sampled in physical time; ``solver``: the grid NLP's, default the
        problem's).

        The phases' nodes form a non-uniform mesh of ``N_approach + N_final`` intervals
        (``T_1 / N_approach`` then ``T_2 / N_final``); the single-grid problem time-warped
        onto it (:mod:`ocp.mesh`) with the keep-out on nodes ``1 .. N_approach`` and the
        cone on ``N_approach .. N - 1`` is the two-phase NLP with its durations fixed in
        ratio, so, started from the two-phase solution, it converges at once to the same
        point, and everything that takes a single-grid result on a mesh (CVODES
        verification with ``t_nodes``, the reference export, the plots) takes it.
        """
        res: MultiPhaseResult | RefinedPhases = sol.result
        N1 = self.N_approach
        if refined is None:
            mesh = phases_mesh(sol.result)
        else:
            res, mesh, N1 = refined, refined.mesh, refined.meshes[0].N
        ko, cone = self.single._switches(mesh.N, N1)
        vals = {"x0": sol.result.phase(0).X[0], "keep_out_active": ko, "cone_active": cone}
        out = solve_on_one_grid(self.single, res, mesh, res.T, vals, solver=solver,
                                allow_failure=allow_failure)  # fmt: skip
        return PhasedGrid(out, mesh, N1, sol)


def phases_mesh(res: MultiPhaseResult) -> Mesh:
    """The nodes of every phase of ``res`` end to end, as fractions of its total duration
    (each junction one node)."""
    T = res.T
    parts = [res.phases[0].t] + [t0 + r.t[1:] for t0, r in
                                 zip(res.t0[1:], res.phases[1:], strict=True)]  # fmt: skip
    tau = np.concatenate(parts) / T
    tau[0], tau[-1] = 0.0, 1.0
    return Mesh(tau)


@dataclass(frozen=True, eq=False)
class PhasedGrid:
    """:meth:`PhasedDocking.single_grid`: the two-phase solution on one non-uniform grid.

    Attributes:
        result: the single-grid NLP's solution, time-warped onto :attr:`mesh` (its ``t``
            is the uniform time; physical node times: ``mesh.times(result.T)``).
        mesh: the phases' nodes as node fractions of the horizon.
        switch_node: the node where the final approach starts (``N_approach``).
        phased: the two-phase solution it was started from.
    """

    result: OcpResult
    mesh: Mesh
    switch_node: int
    phased: PhasedSolution

    @property
    def t_nodes(self) -> Arr:
        """Physical node times [s]."""
        return self.mesh.times(self.result.T)


__all__ = ["PhasedDocking", "PhasedGrid", "PhasedSolution", "phases_mesh", "solve_on_one_grid"]
