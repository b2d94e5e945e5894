"""``arpo solve`` with ``[refinement] enabled = true``: refine the mesh, report and export it.

After the solve of any family the CLI solves (docking, transfer, slew) the mesh is refined
by :mod:`ocp.refinement`: the docking by :func:`ocp.problems.docking.refined.solve_refined`
(with ``roll_starts > 1`` the guessed docked rolls are solved first and the best refined,
otherwise the solve's own result), the docking's two phases of a free switch as a
multi-phase problem, each phase on its own mesh
(:func:`ocp.problems.docking.refined.solve_refined_phased`), the docking's ``[[phases]]``
likewise, any number of them (:func:`ocp.problems.docking.refined.solve_refined_sequence`),
the transfer and the slews by
:func:`ocp.refinement.refine_result` on their own NLP. The console gets one ``[refine]``
line and the history table (one row per solve: intervals, degree, largest CVODES defect,
constraint violation between the nodes, objective, horizon, iterations, what was done
next); the manifest gets the same under ``refinement``. The refined solution, on its
non-uniform mesh, is what ``arpo solve`` then verifies, exports and plots
(:class:`RefinementRun`), and :func:`write_refinement_files` writes the mesh and the
history (:mod:`guidance.io.export.refinement`) with a figure: the defect per interval
before and after, and the objective and largest defect per solve.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from guidance.io.atomic import save_figure
from guidance.io.export.refinement import (
    RefinementRecord,
    write_history_csv,
    write_history_markdown,
    write_refinement_npz,
)
from guidance.scenario.loader import Scenario
from ocp.mesh import Mesh
from ocp.problems import DockingProblem
from ocp.problems.docking.phased import PhasedDocking, PhasedGrid
from ocp.problems.docking.problem import DockingVerification
from ocp.problems.docking.refined import (
    solve_refined,
    solve_refined_phased,
    solve_refined_sequence,
)
from ocp.problems.docking.sequence import PhaseSequenceDocking, SequenceSolution
from ocp.problems.fuel import fuel_check
from ocp.refinement import RefinedSolution, RefinementOptions, refine_result
from ocp.refinement_phases import RefinedPhases
from ocp.result import OcpResult

__all__ = [
    "REFINEMENT_FILES",
    "RefinementRun",
    "record_of",
    "refine_and_report",
    "switch_node_of",
    "write_refinement_files",
]

#: Files written by :func:`write_refinement_files`, by role.
REFINEMENT_FILES = {"refinement_npz": "refinement.npz", "refinement_csv": "refinement.csv",
                    "refinement_md": "refinement.md", "refinement_png": "refinement.png"}


@dataclass(frozen=True, eq=False)
class RefinementRun:
    """A refinement done by :func:`refine_and_report`.

    Attributes:
        refined: the loop's result (last solve, mesh, history, defects before and after).
        record: the manifest's ``refinement`` entry (JSON-able).
    """

    refined: RefinedSolution
    record: dict[str, Any]

    @property
    def result(self) -> OcpResult:
        """The refined solve (its NLP time-warped onto :attr:`mesh`: sample it at
        ``mesh.uniform_time(t)``; :attr:`OcpResult.t` is the uniform time)."""
        return self.refined.result

    @property
    def mesh(self) -> Mesh:
        """The refined mesh."""
        return self.refined.mesh

    def physical_result(self) -> OcpResult:
        """:attr:`result` with its node times ``t`` [s] physical (for plots and tables)."""
        return dataclasses.replace(self.refined.result, t=self.refined.t)


def switch_node_of(mesh: Mesh, fraction: float) -> int:
    """The node of ``mesh`` at the horizon ``fraction`` of a two-phase junction (a refined
    mesh keeps every node of the mesh it splits, so the junction stays a node)."""
    return int(np.argmin(np.abs(mesh.fractions - fraction)))


def _verification_record(v: DockingVerification) -> dict[str, float]:
    return {
        "keep_out_margin_m": v.keep_out_margin_m, "cone_margin_m": v.cone_margin_m,
        "thrust_margin_N": v.thrust_margin_N, "torque_margin_Nm": v.torque_margin_Nm,
        "terminal_position_error_m": v.terminal_position_error_m,
        "terminal_velocity_error_m_s": v.terminal_velocity_error_m_s,
    }  # fmt: skip


def _refine_phased(two_phase: PhasedDocking, grid: PhasedGrid, scenario: Scenario,
                   opts: RefinementOptions) -> tuple[RefinedSolution, dict[str, Any]]:  # fmt: skip
    """The two phases refined as a multi-phase problem, each on its own mesh with its
    duration free (:func:`ocp.problems.docking.refined.solve_refined_phased`), then on one
    grid (the phases' meshes end to end)."""
    out = solve_refined_phased(two_phase, grid.phased, opts,
                               per_interval=scenario.verification.per_interval)  # fmt: skip
    ph = out.phases
    return out.refined, {
        "phases": {
            "names": list(ph.phase_names), "intervals": list(ph.phase_intervals),
            "durations_s": ph.durations.tolist(), "switch_time_s": float(ph.durations[0]),
            "max_defects": [float(np.max(d)) for d in ph.phase_defects],
            "multi_phase_cost": ph.cost, "grid_cost": out.grid.result.cost,
        },
        "verification": _verification_record(out.verification),
    }  # fmt: skip


def _refine_sequence(sequence: tuple[PhaseSequenceDocking, SequenceSolution],
                     scenario: Scenario, opts: RefinementOptions
                     ) -> tuple[RefinedSolution, dict[str, Any]]:  # fmt: skip
    """The ``[[phases]]`` refined as a multi-phase problem, each on its own mesh with its
    duration free (:func:`ocp.problems.docking.refined.solve_refined_sequence`), then on
    one grid (the phases' meshes end to end)."""
    seq, sol = sequence
    out = solve_refined_sequence(seq, sol, opts,
                                 per_interval=scenario.verification.per_interval)  # fmt: skip
    ph = out.phases
    return out.refined, {
        "phases": {
            "names": list(ph.phase_names), "intervals": list(ph.phase_intervals),
            "durations_s": ph.durations.tolist(),
            "max_defects": [float(np.max(d)) for d in ph.phase_defects],
            "multi_phase_cost": ph.cost, "grid_cost": out.grid.cost,
        },
        "verification": _verification_record(out.verification),
    }  # fmt: skip


def _refine(problem: Any, result: OcpResult, scenario: Scenario,
            phased: PhasedGrid | None = None, two_phase: PhasedDocking | None = None,
            sequence: tuple[PhaseSequenceDocking, SequenceSolution] | None = None,
            ) -> tuple[RefinedSolution, dict[str, Any]]:  # fmt: skip
    if scenario.refinement is None:
        raise ValueError("refine_and_report: the scenario has no enabled [refinement]")
    opts, rolls = scenario.refinement
    if sequence is not None:
        return _refine_sequence(sequence, scenario, opts)
    if phased is not None:
        if two_phase is None:
            raise ValueError("refine_and_report: a free switch needs its PhasedDocking")
        return _refine_phased(two_phase, phased, scenario, opts)
    if isinstance(problem, DockingProblem):
        out = solve_refined(problem, opts, roll_starts=rolls,
                            start=result if rolls == 1 else None,
                            per_interval=scenario.verification.per_interval)  # fmt: skip
        return out.refined, {
            "roll_starts": [dataclasses.asdict(s) for s in out.starts],
            "verification": _verification_record(out.verification),
        }  # fmt: skip
    return refine_result(result, opts, solver=problem.nlp.solver_config), {}


def refine_and_report(problem: Any, result: OcpResult, scenario: Scenario,
                      progress: Callable[[str], Any], phased: PhasedGrid | None = None,
                      two_phase: PhasedDocking | None = None,
                      sequence: tuple[PhaseSequenceDocking, SequenceSolution] | None = None,
                      ) -> RefinementRun:  # fmt: skip
    """Refine ``result`` of ``problem`` (any family of :func:`guidance.apps.solve.pipeline.
    build_problem`) as ``scenario``'s ``[refinement]`` says; print the history. ``phased``:
    the docking's two phases on one grid (``[approach_cone] switch = "free"``) and
    ``two_phase`` the :class:`~ocp.problems.docking.phased.PhasedDocking` that solved
    them: the phases are refined as a multi-phase problem, each on its own mesh, their
    durations free (:func:`ocp.problems.docking.refined.solve_refined_phased`).
    ``sequence``: the ``[[phases]]``' :class:`~ocp.problems.docking.sequence.
    PhaseSequenceDocking` and its solution, refined the same way, any number of phases."""
    t0 = time.perf_counter()
    ref, extra = _refine(problem, result, scenario, phased, two_phase, sequence)
    wall = time.perf_counter() - t0
    state = "converged" if ref.converged else "NOT converged"
    first = ref.history[0]
    d0 = ref.initial_defects if ref.initial_defects is not None else np.array([first.max_defect])
    progress(f"[refine] {state} in {wall:.1f} s: N {first.N} -> {ref.mesh.N}, largest "
             f"defect {float(np.max(d0)):.3g} -> {float(np.max(ref.defects)):.3g}, cost "
             f"{first.objective:.8g} -> {ref.cost:.8g}, T = {ref.T:.6g} s")  # fmt: skip
    for line in ref.summary().splitlines():
        progress(f"[refine]   {line}")
    term = getattr(problem, "fuel_term", None)
    if term is not None:  # the refined solve's fuel against its controls, on its mesh
        chk = fuel_check(term, ref.result, ref.t)
        extra["fuel_check"] = {"reported": chk.reported, "recomputed": chk.recomputed,
                               "tolerance": chk.tolerance, "ok": chk.ok}  # fmt: skip
        progress(f"[refine] fuel {chk.reported:.9g}, from the controls on the refined mesh "
                 f"{chk.recomputed:.9g}: {'agree' if chk.ok else 'DISAGREE'}")
    record = {
        "converged": ref.converged, "time_s": wall, "N": ref.mesh.N,
        "node_fractions": ref.mesh.fractions.tolist(), "horizon_s": ref.T, "cost": ref.cost,
        "max_defect": float(np.max(ref.defects)),
        "initial_max_defect": float(np.max(d0)),
        "history": [dataclasses.asdict(s) for s in ref.history], **extra,
    }  # fmt: skip
    return RefinementRun(ref, record)


def record_of(refined: RefinedSolution | RefinedPhases) -> RefinementRecord:
    """The :class:`~guidance.io.export.refinement.RefinementRecord` of a refinement (of a
    multi-phase problem: its phases end to end, with the phases' fields)."""
    h = refined.history
    first_mesh = refined.initial_mesh if refined.initial_mesh is not None else Mesh.uniform(
        h[0].N)  # fmt: skip
    first_d = refined.initial_defects
    if first_d is None:  # not recorded: only the largest is known
        first_d = np.full(first_mesh.N, h[0].max_defect)
    cols: dict[str, np.ndarray] = {
        "iteration": np.array([s.iteration for s in h]), "N": np.array([s.N for s in h]),
        "degree": np.array([-1 if s.degree is None else s.degree for s in h]),
        "max_defect": np.array([s.max_defect for s in h]),
        "max_violation": np.array([s.max_violation for s in h]),
        "worst_interval": np.array([s.worst_interval for s in h]),
        "intervals_over": np.array([s.intervals_over for s in h]),
        "objective": np.array([s.objective for s in h]), "T_s": np.array([s.T for s in h]),
        "solver_iterations": np.array([s.solver_iterations for s in h]),
        "solve_time_s": np.array([s.solve_time_s for s in h]),
        "success": np.array([int(s.success) for s in h]),
        "action": np.array([s.action for s in h]),
    }  # fmt: skip
    phases: dict[str, Any] = {}
    if refined.phase_names:  # a multi-phase refinement: the phases' own history
        rows = [s.phases for s in h]
        phases = {
            "phase_names": refined.phase_names, "phase_intervals": refined.phase_intervals,
            "initial_phase_intervals": tuple(p.N for p in rows[0]),
            "phase_history": {
                "N": np.array([[p.N for p in r] for r in rows]),
                "max_defect": np.array([[p.max_defect for p in r] for r in rows]),
                "max_violation": np.array([[p.max_violation for p in r] for r in rows]),
                "objective": np.array([[p.objective for p in r] for r in rows]),
                "T_s": np.array([[p.T for p in r] for r in rows]),
            },
        }  # fmt: skip
    return RefinementRecord(refined.mesh.fractions, refined.T, refined.defects,
                            first_mesh.fractions, first_d, refined.converged, cols,
                            **phases)  # fmt: skip


def plot_refinement(rec: RefinementRecord, path: Path, title: str) -> Path:
    """``refinement.png``: the defect per interval against time before and after the
    refinement (log scale, with the intervals as steps), and the objective and largest
    defect per solve."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.0, 4.2))
    ax, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.6, 1.0]})
    T = rec.horizon_s
    T0 = float(np.asarray(rec.history["T_s"])[0])
    floor = 1e-16
    for frac, d, T_, label, color in (
        (rec.initial_node_fractions, rec.initial_defects, T0,
         f"first mesh (N = {rec.initial_defects.size})", "tab:red"),
        (rec.node_fractions, rec.defects, T, f"refined (N = {rec.defects.size})", "tab:blue"),
    ):  # fmt: skip
        ax.stairs(np.maximum(np.asarray(d, dtype=float), floor),
                  np.asarray(frac, dtype=float) * T_, label=label, color=color, lw=1.0,
                  baseline=None)  # fmt: skip
    if rec.phase_names:  # the junctions of the refined phases, and each phase's name
        edges = np.concatenate([[0], np.cumsum(rec.phase_intervals)])
        t_nodes = np.asarray(rec.node_fractions, dtype=float) * T
        for j, name in enumerate(rec.phase_names):
            if j:
                ax.axvline(t_nodes[edges[j]], color="0.4", ls=":", lw=1.0)
            ax.text(0.5 * (t_nodes[edges[j]] + t_nodes[edges[j + 1]]), 0.97, name,
                    transform=ax.get_xaxis_transform(), ha="center", va="top", fontsize=8)
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("CVODES defect per interval (scaled)")
    ax.set_xlim(0.0, max(T, T0))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    it = np.asarray(rec.history["iteration"])
    ax2.plot(it, np.asarray(rec.history["objective"], dtype=float), "o-", color="k")
    ax2.set_xlabel("solve")
    ax2.set_ylabel("objective (SI)")
    ax2.set_xticks(it)
    ax3 = ax2.twinx()
    ax3.semilogy(it, np.maximum(np.asarray(rec.history["max_defect"], dtype=float), floor),
                 "s--", color="tab:blue")  # fmt: skip
    for j, name in enumerate(rec.phase_names):  # each phase's largest defect per solve
        ax3.semilogy(it, np.maximum(np.asarray(rec.phase_history["max_defect"],
                                               dtype=float)[:, j], floor),
                     ".:", lw=1.0, label=f"phase {name}")  # fmt: skip
    if rec.phase_names:
        ax3.legend(loc="upper right", fontsize=7)
    ax3.set_ylabel("largest defect", color="tab:blue")
    ax2.grid(True, alpha=0.3)
    state = "converged" if rec.converged else "not converged"
    fig.suptitle(f"{title}: mesh refinement {state}")
    return save_figure(fig, path)


def write_refinement_files(refined: RefinedSolution | RefinedPhases, out: Path, title: str,
                           plots: bool) -> dict[str, Path]:  # fmt: skip
    """``refinement.npz``, ``.csv``, ``.md`` (and ``.png`` when ``plots``) in ``out``, of a
    single-phase or a multi-phase refinement."""
    rec = record_of(refined)
    names = REFINEMENT_FILES
    files = {
        "refinement_npz": write_refinement_npz(out / names["refinement_npz"], rec),
        "refinement_csv": write_history_csv(out / names["refinement_csv"], rec),
        "refinement_md": write_history_markdown(out / names["refinement_md"], rec),
    }
    if plots:
        files["refinement_png"] = plot_refinement(rec, out / names["refinement_png"], title)
    return files
