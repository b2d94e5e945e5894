"""A docking solve with a multi-start over the free docked roll and mesh refinement.

Minimum-time docking is non-convex: distinct local minima differ in how the chaser turns
(measured on Michael et al. 2013's problem: t_f between 171.8 s and 175.6 s). With a
terminal set that leaves the roll about the port axis free (``port``, ``port_axis``), the
guess's docked attitude can be turned by any angle about the target port's axis; each turn
(``roll_starts`` equally spaced angles, :func:`ocp.problems.guesses.docking_guess`) starts
the requested objective directly on the spec's (coarse) mesh, and the best converged one
(lowest objective) is refined by :func:`ocp.refinement.refine_mesh` until the CVODES defect
per interval, the path constraints between the nodes and the objective change are within
the tolerances. ``roll_starts = 1`` starts from :meth:`DockingProblem.solve` (its homotopy)
instead. A coarse mesh makes the exploration cheap; the refinement carries the chosen
basin to the accuracy asked for.

The two phases of a free switch (:class:`~ocp.problems.docking.phased.PhasedDocking`) are
refined as a multi-phase problem (:func:`solve_refined_phased`, through
:func:`ocp.refinement_phases.refine_phases`): each phase on its own mesh, the durations
free, the re-solves of the two-phase NLP; the result is then put on one grid (the phases'
meshes end to end) and verified with CVODES. The same holds for any number of phases
(:class:`~ocp.problems.docking.sequence.PhaseSequenceDocking`, :func:`solve_refined_sequence`):
each phase's per-node masks follow its refined mesh.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from dynamics.hints import Arr
from ocp.errors import OcpDefinitionError, OcpSolveError
from ocp.mesh import Mesh
from ocp.problems.docking.phased import PhasedDocking, PhasedGrid, PhasedSolution
from ocp.problems.docking.problem import DockingProblem, DockingVerification
from ocp.problems.docking.sequence import PhaseSequenceDocking, SequenceSolution
from ocp.problems.docking.spec import TerminalSet
from ocp.refinement import STAY_IPOPT, RefinedSolution, RefinementOptions, refine_mesh
from ocp.refinement_phases import RefinedPhases, refine_phases
from ocp.result import OcpResult
from ocp.solvers import SolverKind


@dataclass(frozen=True)
class RollStart:
    """One start of the multi-start: the guessed roll [rad], the solve's outcome."""

    roll_rad: float
    success: bool
    objective: float
    T: float
    iterations: int
    solve_time_s: float

    def line(self) -> str:
        """One row of :meth:`RefinedDocking.summary`."""
        state = "ok" if self.success else "failed"
        return (f"  roll {math.degrees(self.roll_rad):6.1f} deg: {state}, objective "
                f"{self.objective:.8g}, T = {self.T:.6f} s, {self.iterations} iterations, "
                f"{self.solve_time_s:.1f} s")  # fmt: skip


@dataclass(frozen=True, eq=False)
class RefinedDocking:
    """The refined docking solution, its starts and its CVODES verification.

    Attributes:
        refined: the mesh refinement's result (history, mesh, last solve).
        starts: the multi-start's solves (empty when it started from the homotopy).
        verification: CVODES margins on the refined mesh (:meth:`DockingProblem.verify`).
        time_s: wall time of the whole solve [s].
    """

    refined: RefinedSolution
    starts: tuple[RollStart, ...]
    verification: DockingVerification
    time_s: float

    @property
    def T(self) -> float:
        """Horizon [s]."""
        return self.refined.T

    def summary(self) -> str:
        """The starts, the refinement history and the verification, as text."""
        head = [f"multi-start over the docked roll ({len(self.starts)} starts):"] + [
            s.line() for s in self.starts] if self.starts else []  # fmt: skip
        return "\n".join(head + [self.refined.summary(), "verification (CVODES): "
                                 + self.verification.summary()])  # fmt: skip


def solve_refined(
    problem: DockingProblem,
    options: RefinementOptions | None = None,
    *,
    roll_starts: int = 1,
    x0: Arr | None = None,
    per_interval: int = 8,
    start: OcpResult | None = None,
) -> RefinedDocking:
    """Solve ``problem`` (module docstring) and refine its mesh; verify with CVODES.

    Args:
        problem: the docking problem; its spec's mesh is the coarse one.
        options: refinement tolerances and limits.
        roll_starts: number of guessed docked rolls (>= 1; > 1 needs a terminal set
            without roll: ``port`` or ``port_axis``).
        x0: initial state (default: the spec's).
        per_interval: CVODES output points per interval of the verification.
        start: a solution of :attr:`DockingProblem.nlp` to refine (no starts are solved).

    Raises:
        OcpSolveError: when no start converges.
    """
    if isinstance(roll_starts, bool) or not isinstance(roll_starts, (int, np.integer)) or (
            roll_starts < 1):  # fmt: skip
        raise OcpDefinitionError(f"roll_starts = {roll_starts!r} must be an integer >= 1")
    ts = TerminalSet(problem.spec.terminal.set)
    if roll_starts > 1 and ts.rank >= TerminalSet.PORT_ROLL.rank:
        raise OcpDefinitionError(
            f"roll_starts = {roll_starts} explores the docked roll, which the terminal set "
            f"{ts.value!r} fixes: use roll_starts = 1, or the terminal set 'port' or "
            "'port_axis'"
        )
    t0 = time.perf_counter()
    x = problem.initial_state() if x0 is None else np.asarray(x0, dtype=float).reshape(-1)
    starts: list[RollStart] = []
    if start is not None:
        best: OcpResult | None = start
    elif roll_starts == 1:
        best = problem.solve(x0=x)
    else:
        best = None
        statuses: set[str] = set()
        T_g = problem._homotopy_horizon()
        for j in range(roll_starts):
            roll = 2.0 * math.pi * j / roll_starts
            g = problem._with_fuel_slacks(problem.guess(x, T_g, roll_rad=roll))
            r = problem.nlp.solve(problem.parameters(x), guess=g, allow_failure=True)
            starts.append(RollStart(roll, r.success, r.cost, r.T, r.iterations, r.solve_time))
            statuses.add(r.status)
            if r.success and (best is None or r.cost < best.cost):
                best = r
        if best is None:
            raise OcpSolveError(
                f"none of the {roll_starts} roll starts converged (statuses: "
                f"{sorted(statuses)}); raise [discretisation] N or use "
                "roll_starts = 1 (the homotopy)",
                status="no_start", iterations=0, worst_group=None,
                worst_violation=float("nan"),
            )  # fmt: skip
    if best is None:  # roll_starts == 1 raised already; here for the type checker
        raise OcpSolveError("no start converged", status="no_start", iterations=0,
                            worst_group=None, worst_violation=float("nan"))  # fmt: skip
    refined = refine_mesh(
        lambda: problem.declare(False, name="docking_refined"),
        problem.nlp.transcription,
        lambda mesh: problem.mesh_parameters(x, mesh.fractions),
        best, solver=problem.solver, options=options, mesh=Mesh.uniform(problem.N),
    )  # fmt: skip
    v = problem.verify(refined.result, per_interval=per_interval, t_nodes=refined.t)
    return RefinedDocking(refined, tuple(starts), v, time.perf_counter() - t0)


#: IPOPT options of the single-grid solve started at the refined phases' solution
#: (:func:`solve_refined_phased`): :data:`ocp.refinement.STAY_IPOPT` with a monotone barrier
#: from 1e-7, so that IPOPT converges where it starts.
GRID_IPOPT: dict[str, object] = {**STAY_IPOPT, "mu_strategy": "monotone", "mu_init": 1e-7}


@dataclass(frozen=True, eq=False)
class RefinedPhasedDocking:
    """The two docking phases refined on their own meshes, on one grid, verified.

    Attributes:
        phases: the multi-phase refinement (per-phase meshes, history, defects).
        grid: its solution as one solve of the single-grid NLP on the phases' meshes end
            to end (:meth:`~ocp.problems.docking.phased.PhasedDocking.single_grid`).
        refined: :meth:`~ocp.refinement_phases.RefinedPhases.on_one_grid` of it (what the
            exports take).
        verification: CVODES margins on that grid, the switch at the junction.
        time_s: wall time of the refinement and the grid solve [s].
    """

    phases: RefinedPhases
    grid: PhasedGrid
    refined: RefinedSolution
    verification: DockingVerification
    time_s: float


def solve_refined_phased(
    phased: PhasedDocking,
    sol: PhasedSolution,
    options: RefinementOptions | None = None,
    *,
    per_interval: int = 8,
) -> RefinedPhasedDocking:
    """Refine the two phases of ``sol`` (a :meth:`PhasedDocking.solve`) on their own meshes
    (:func:`ocp.refinement_phases.refine_phases`: the keep-out and cone switches of each
    phase follow its mesh), then solve the single-grid NLP on the refined meshes end to end
    and verify it with CVODES (the switch at the junction).

    Raises:
        OcpSolveError: the single-grid solve on the refined mesh fails.
    """
    t0 = time.perf_counter()
    x0 = sol.result.phase(0).X[0]
    names = [p.name for p in phased.problem.phases]

    def parameters(i: int, mesh: Mesh) -> dict[str, Arr]:
        sizes = [phased.N_approach, phased.N_final]
        sizes[i] = mesh.N
        return phased.parameters(x0, *sizes)[names[i]]

    ref = refine_phases(phased.problem, parameters, sol.result, solver=phased.single.solver,
                        options=options)  # fmt: skip
    # the grid NLP is the two-phase one with the durations' ratio fixed, so the refined
    # solution is its optimum: started there (primal only) with a small monotone barrier,
    # IPOPT stays (from the default barrier, or the adaptive one, it left for another
    # local minimum of the non-convex problem: measured 98.22 s -> 98.76 s)
    cfg = phased.single.solver
    stay = replace(cfg, options={**dict(cfg.options), **GRID_IPOPT}) if (
        cfg.kind is SolverKind.IPOPT) else cfg  # fmt: skip
    grid = phased.single_grid(sol, refined=ref, allow_failure=True, solver=stay)
    grid.result.raise_if_failed()
    v = phased.single.verify(grid.result, per_interval=per_interval, t_nodes=grid.t_nodes,
                             switch_node=grid.switch_node)  # fmt: skip
    return RefinedPhasedDocking(ref, grid, ref.on_one_grid(grid.result), v,
                                time.perf_counter() - t0)  # fmt: skip


@dataclass(frozen=True, eq=False)
class RefinedSequenceDocking:
    """The phases of a :class:`PhaseSequenceDocking` refined on their own meshes, on one
    grid, verified.

    Attributes:
        phases: the multi-phase refinement (per-phase meshes, history, defects).
        grid: its solution as one solve of the single-grid NLP on the phases' meshes end
            to end (:meth:`PhaseSequenceDocking.one_grid`).
        refined: :meth:`~ocp.refinement_phases.RefinedPhases.on_one_grid` of it (what the
            exports take; its ``phase_intervals`` say where the phases lie).
        verification: CVODES margins on that grid, each phase's constraints on its own
            intervals (:meth:`DockingProblem.verify_phases`).
        time_s: wall time of the refinement and the grid solve [s].
    """

    phases: RefinedPhases
    grid: OcpResult
    refined: RefinedSolution
    verification: DockingVerification
    time_s: float


def solve_refined_sequence(
    sequence: PhaseSequenceDocking,
    sol: SequenceSolution,
    options: RefinementOptions | None = None,
    *,
    per_interval: int = 8,
) -> RefinedSequenceDocking:
    """Refine every phase of ``sol`` (a :meth:`PhaseSequenceDocking.solve`) on its own mesh
    (:func:`ocp.refinement_phases.refine_phases` with
    :meth:`PhaseSequenceDocking.phase_parameters`: each phase's masks and hold follow its
    mesh), then solve the single-grid NLP on the refined meshes end to end (the horizon
    pinned to the refined total, started there with :data:`GRID_IPOPT`) and verify it with
    CVODES, each phase's constraints between its own nodes.

    Raises:
        OcpSolveError: the single-grid solve on the refined mesh fails.
    """
    t0 = time.perf_counter()
    x0 = sol.phased.phases[0].X[0]
    single = sequence.single
    ref = refine_phases(sequence.problem, sequence.phase_parameters(x0), sol.phased,
                        solver=single.solver, options=options)  # fmt: skip
    cfg = single.solver
    stay = replace(cfg, options={**dict(cfg.options), **GRID_IPOPT}) if (
        cfg.kind is SolverKind.IPOPT) else cfg  # fmt: skip
    sizes = ref.phase_intervals
    grid = sequence.one_grid(ref, ref.mesh, x0, intervals=sizes, solver=stay,
                             allow_failure=True)  # fmt: skip
    grid.raise_if_failed()
    v = single.verify_phases(grid, sizes, per_interval, t_nodes=ref.t)
    return RefinedSequenceDocking(ref, grid, ref.on_one_grid(grid), v,
                                  time.perf_counter() - t0)  # fmt: skip


__all__ = ["GRID_IPOPT", "RefinedDocking", "RefinedPhasedDocking", "RefinedSequenceDocking",
           "RollStart", "solve_refined", "solve_refined_phased", "solve_refined_sequence"]
