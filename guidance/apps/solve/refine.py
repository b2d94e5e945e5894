"""``arpo solve`` with ``[refinement] enabled = true``: refine the mesh, report and export it.

After the solve of any family the CLI solves (docking, transfer, slew) the mesh is refined
by :mod:`ocp.refinement`: the docking by :func:`ocp.problems.docking.refined.solve_refined`
(with ``roll_starts > 1`` the guessed docked rolls are solved first and the best refined,
otherwise the solve's own result), the transfer and the slews by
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
from ocp.problems.docking.phased import PhasedGrid
from ocp.problems.docking.refined import solve_refined
from ocp.problems.fuel import fuel_check
from ocp.refinement import RefinedSolution, RefinementOptions, refine_mesh, refine_result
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


def _refine_phased(problem: DockingProblem, grid: PhasedGrid, opts: RefinementOptions
                   ) -> RefinedSolution:  # fmt: skip
    """The two phases' single-grid solve refined with the junction held at its horizon
    fraction (the keep-out on the nodes before it, the cone from it)."""
    f_s = float(grid.mesh.fractions[grid.switch_node])
    x0 = grid.result.X[0]

    def parameters(mesh: Mesh) -> dict[str, Any]:
        ko, cone = problem._switches(mesh.N, switch_node_of(mesh, f_s))
        return {"x0": x0, "keep_out_active": ko, "cone_active": cone}

    return refine_mesh(lambda: problem.declare(False, name="docking_phased_refined"),
                       problem.nlp.transcription, parameters, grid.result,
                       solver=problem.solver, options=opts, mesh=grid.mesh)  # fmt: skip


def _refine(problem: Any, result: OcpResult, scenario: Scenario,
            phased: PhasedGrid | None = None) -> tuple[RefinedSolution, dict[str, Any]]:
    if scenario.refinement is None:
        raise ValueError("refine_and_report: the scenario has no enabled [refinement]")
    opts, rolls = scenario.refinement
    if phased is not None:
        return _refine_phased(problem, phased, opts), {}
    if isinstance(problem, DockingProblem):
        out = solve_refined(problem, opts, roll_starts=rolls,
                            start=result if rolls == 1 else None,
                            per_interval=scenario.verification.per_interval)  # fmt: skip
        v = out.verification
        return out.refined, {
            "roll_starts": [dataclasses.asdict(s) for s in out.starts],
            "verification": {
                "keep_out_margin_m": v.keep_out_margin_m, "cone_margin_m": v.cone_margin_m,
                "thrust_margin_N": v.thrust_margin_N, "torque_margin_Nm": v.torque_margin_Nm,
                "terminal_position_error_m": v.terminal_position_error_m,
                "terminal_velocity_error_m_s": v.terminal_velocity_error_m_s,
            },
        }  # fmt: skip
    return refine_result(result, opts, solver=problem.nlp.solver_config), {}


def refine_and_report(problem: Any, result: OcpResult, scenario: Scenario,
                      progress: Callable[[str], Any],
                      phased: PhasedGrid | None = None) -> RefinementRun:  # fmt: skip
    """Refine ``result`` of ``problem`` (any family of :func:`guidance.apps.solve.pipeline.
    build_problem`) as ``scenario``'s ``[refinement]`` says; print the history. ``phased``:
    the docking's two phases on one grid (``[approach_cone] switch = "free"``), refined
    from their mesh with the junction held at its fraction of the horizon."""
    t0 = time.perf_counter()
    ref, extra = _refine(problem, result, scenario, phased)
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


def record_of(refined: RefinedSolution) -> RefinementRecord:
    """The :class:`~guidance.io.export.refinement.RefinementRecord` of a refinement."""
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
    return RefinementRecord(refined.mesh.fractions, refined.T, refined.defects,
                            first_mesh.fractions, first_d, refined.converged, cols)  # fmt: skip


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
    ax3.set_ylabel("largest defect", color="tab:blue")
    ax2.grid(True, alpha=0.3)
    state = "converged" if rec.converged else "not converged"
    fig.suptitle(f"{title}: mesh refinement {state}")
    return save_figure(fig, path)


def write_refinement_files(refined: RefinedSolution, out: Path, title: str,
                           plots: bool) -> dict[str, Path]:  # fmt: skip
    """``refinement.npz``, ``.csv``, ``.md`` (and ``.png`` when ``plots``) in ``out``."""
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
