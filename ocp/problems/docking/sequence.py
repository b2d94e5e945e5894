"""Docking as any number of phases (approach, hold, final approach, ...) of free durations,
each with its own constraint set (:class:`~ocp.problems.docking.spec.DockingPhase`).

The spec's ``phases`` put phase ``i`` on ``N_i`` intervals; the constraints it lists (keep-out
zones, cone, line of sight, plume, rate limits, attitude-error limit) and its hold station
hold on its nodes (:mod:`ocp.problems.docking.schedule`). :class:`PhaseSequenceDocking`
solves it in three steps:

1. the single grid: :class:`~ocp.problems.docking.problem.DockingProblem` of the spec, its
   ``N = sum N_i`` nodes split among the phases in proportion (each phase's duration is
   ``T N_i / N``) with the phases' masks (its homotopy: minimum energy, then the objective);
2. the phases: one :class:`~ocp.phases.Phase` per phase (the same declaration with that
   phase's masks, the initial state in the first, the terminal set in the last, the free
   duration within ``duration_s``; the spec keeps the sums of the phases' bounds within
   its horizon) and state continuity at every junction (:class:`~ocp.phases.Link`), one
   NLP started from
   step 1 split at the phases' nodes (Betts 2010, sec. 4.7; Patterson & Rao 2014);
3. that solution on ONE non-uniform grid (the phases' nodes as a mesh, :mod:`ocp.mesh`):
   the single-grid NLP time-warped onto it with the same masks and its horizon pinned to
   the phased total is the phased NLP with its durations fixed, so the phased solution is
   feasible and optimal for it and the solve stays there; everything that takes a
   single-grid result on a mesh (the CVODES verification with ``t_nodes``, the reference
   export, the plots) takes it.

Objectives with a fuel term are not supported (their slack controls are per phase), as in
:mod:`ocp.problems.docking.phased`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dynamics.hints import Arr
from ocp.errors import OcpDefinitionError
from ocp.mesh import Mesh
from ocp.phases import Link, MultiPhaseProblem, MultiPhaseResult, Phase, TranscribedMultiPhase
from ocp.problems._common import Discretisation
from ocp.problems.docking.phased import _segment, phases_mesh, solve_on_one_grid
from ocp.problems.docking.problem import DockingProblem, DockingVerification
from ocp.problems.docking.schedule import node_masks, phase_node_masks, phase_offsets
from ocp.problems.docking.spec import DockingSpec
from ocp.refinement_phases import PhaseParameters, RefinedPhases
from ocp.result import OcpResult
from ocp.solvers import SolverConfig


@dataclass(frozen=True, eq=False)
class SequenceSolution:
    """A solve of :class:`PhaseSequenceDocking`.

    Attributes:
        phased: the multi-phase result (``phase(name)`` per phase, ``durations`` [s]).
        start: the single-grid solve it started from (step 1).
        grid: the phased solution on one non-uniform grid (step 3; its ``t`` is the
            warped uniform time: physical node times :attr:`t_nodes`), ``None`` when not
            asked or when the phased solve failed.
        mesh: the phases' nodes as fractions of the horizon (with ``grid``).
    """

    phased: MultiPhaseResult
    start: OcpResult
    grid: OcpResult | None
    mesh: Mesh | None

    @property
    def t_nodes(self) -> Arr:
        """Physical node times of :attr:`grid` [s]."""
        if self.grid is None or self.mesh is None:
            raise OcpDefinitionError("this solution has no single grid (solve(one_grid=True))")
        return self.mesh.times(self.grid.T)

    @property
    def durations_s(self) -> dict[str, float]:
        """Each phase's duration by name [s]."""
        names = [p.name for p in self.phased.nlp.problem.phases]
        return dict(zip(names, (float(d) for d in self.phased.durations), strict=True))


class PhaseSequenceDocking:
    """The spec's phases as one multi-phase NLP (module docstring).

    Args:
        spec: a docking spec with ``phases``.
        solver: the NLP solver (the family's default IPOPT).
        single: the single-grid :class:`DockingProblem` of ``spec`` when already built.

    Raises:
        OcpDefinitionError: a spec without phases, or an objective with a fuel term.
    """

    def __init__(self, spec: DockingSpec, solver: SolverConfig | None = None,
                 single: DockingProblem | None = None) -> None:  # fmt: skip
        if not spec.phases:
            raise OcpDefinitionError(
                "PhaseSequenceDocking needs a spec with phases (DockingSpec.phases, the "
                "scenario's [[phases]]); use DockingProblem without them"
            )
        if spec.objective.fuel_weight > 0.0:
            raise OcpDefinitionError(
                "PhaseSequenceDocking: objectives with a fuel term are not supported yet (the "
                "fuel slacks are per phase); use a time or energy objective"
            )
        self.spec = spec
        self.single = single if single is not None else DockingProblem(spec, solver)
        d = spec.discretisation
        m = len(spec.phases)
        phases = []
        for i, ph in enumerate(spec.phases):
            prob = self.single.declare(name=f"docking_{ph.name}", initial_state=i == 0,
                                       terminal=i == m - 1)  # fmt: skip
            lo, hi = ph.duration_s
            if ph.is_fixed:
                prob.set_horizon(lo)
            else:
                T_g = self.single._homotopy_horizon() * ph.N / self.single.N
                prob.set_free_horizon(lo, hi, float(np.clip(T_g, lo, hi)))
            tr = Discretisation(ph.N, d.method, d.n_substeps, d.rk_method, d.degree, d.scheme,
                                integrator=d.integrator)  # fmt: skip
            phases.append(Phase(prob, tr.transcription(self.single.lie_attitude(prob)), ph.name))
        nx = self.single.model.nx
        # the spec keeps sum(lower_i) >= [horizon] lower_s and sum(upper_i) <= upper_s,
        # so the phases' own bounds keep the total within the horizon
        links = [Link.continuity(i, i + 1, (nx, nx)) for i in range(m - 1)]
        self.problem = MultiPhaseProblem(phases, links, name="docking_sequence")
        self.nlp: TranscribedMultiPhase = self.problem.transcribe(self.single.solver)

    def parameters(self, x0: Arr, intervals: Sequence[int] | None = None
                   ) -> dict[str, dict[str, Arr]]:  # fmt: skip
        """Per-phase parameters: the initial state in the first phase, each phase's masks
        (:func:`~ocp.problems.docking.schedule.phase_node_masks`; ``intervals``: each
        phase's intervals on refined meshes, default the spec's)."""
        out: dict[str, dict[str, Arr]] = {}
        for i, ph in enumerate(self.spec.phases):
            vals: dict[str, Arr] = dict(self.single.mask_parameters(
                phase_node_masks(self.spec.phases, i, intervals)))  # fmt: skip
            if i == 0:
                vals["x0"] = x0
            out[ph.name] = vals
        return out

    def phase_parameters(self, x0: Arr) -> PhaseParameters:
        """``parameters(i, mesh)`` of :func:`ocp.refinement_phases.refine_phases`: phase
        ``i``'s masks with one row per node of its (refined) ``mesh`` (a phase's rows
        depend on its own intervals and on which constraints its neighbours apply at the
        junctions, not on their intervals) and the initial state in the first phase."""
        sizes = [p.N for p in self.spec.phases]
        names = [p.name for p in self.spec.phases]

        def parameters(i: int, mesh: Mesh) -> dict[str, Arr]:
            n = list(sizes)
            n[i] = mesh.N
            return self.parameters(x0, n)[names[i]]

        return parameters

    def solve(self, *, allow_failure: bool = False, one_grid: bool = True) -> SequenceSolution:
        """Steps 1-3 of the module docstring (``one_grid=False``: steps 1-2 only, and
        :attr:`SequenceSolution.grid` is ``None``)."""
        start = self.single.solve()
        off = phase_offsets(self.spec.phases)
        guess = [_segment(start, int(off[i]), int(off[i + 1]))
                 for i in range(len(self.spec.phases))]  # fmt: skip
        res = self.nlp.solve(self.parameters(start.X[0]), guess=guess,
                             allow_failure=allow_failure)  # fmt: skip
        if not one_grid or not res.success:
            return SequenceSolution(res, start, None, None)
        grid, mesh = self._on_one_grid(res, allow_failure)
        return SequenceSolution(res, start, grid, mesh)

    def _on_one_grid(self, res: MultiPhaseResult, allow_failure: bool
                     ) -> tuple[OcpResult, Mesh]:  # fmt: skip
        """Step 3: the phased solution as one solve of the single-grid NLP on its mesh
        (:func:`~ocp.problems.docking.phased.solve_on_one_grid`, the horizon pinned to the
        phased one)."""
        mesh = phases_mesh(res)
        out = self.one_grid(res, mesh, res.phases[0].X[0], allow_failure=allow_failure)
        return out, mesh

    def one_grid(self, res: MultiPhaseResult | RefinedPhases, mesh: Mesh, x0: Arr, *,
                 intervals: Sequence[int] | None = None, solver: SolverConfig | None = None,
                 allow_failure: bool = False) -> OcpResult:  # fmt: skip
        """The phases ``res`` (solved, or refined on their own meshes) as one solve of the
        single-grid NLP on ``mesh`` (their nodes end to end; ``intervals``: each phase's
        intervals on it, default the spec's), the phases' masks on its nodes and the
        horizon pinned to ``res.T``."""
        vals = {"x0": x0, **self.single.mask_parameters(node_masks(self.spec.phases,
                                                                   intervals))}  # fmt: skip
        return solve_on_one_grid(self.single, res, mesh, res.T, vals, solver=solver,
                                 pin_horizon=True, allow_failure=allow_failure,
                                 name="docking_sequence_grid")  # fmt: skip

    def verify(self, sol: SequenceSolution, per_interval: int = 20) -> DockingVerification:
        """The CVODES verification of :attr:`SequenceSolution.grid` on its mesh (every
        phase's constraints on its own samples)."""
        if sol.grid is None:
            raise OcpDefinitionError("this solution has no single grid (solve(one_grid=True))")
        return self.single.verify(sol.grid, per_interval, t_nodes=sol.t_nodes)


__all__ = ["PhaseSequenceDocking", "SequenceSolution"]
