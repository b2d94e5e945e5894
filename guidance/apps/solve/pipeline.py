"""``arpo solve``: build, solve, verify, export and plot one scenario.

:func:`solve_scenario` runs the phases of a scenario's problem family and prints ONE line
per phase (what was done, how long it took, the figures that matter):

1. ``build``: the transcribed NLP(s) (:class:`~ocp.problems.DockingProblem`,
   :class:`~ocp.problems.TransferProblem` or :class:`~ocp.problems.RigidBodySlew`), each
   solver "built in X s" or "loaded from cache in Y s" (the build cache of
   :mod:`ocp.nlp_cache`; ``cache=False`` bypasses it);
2. ``solve``: every NLP solved (the docking homotopy has several), iterations, cost and
   its terms, the horizon. A failed solve prints the solver's report on one line (status,
   iterations, the most violated constraint groups by name and a hint), writes
   ``manifest.json`` recording the failure and NO reference, and the outcome's
   :attr:`SolveOutcome.exit_code` is 1;
2b. ``refine`` (with ``[refinement] enabled = true``, every family): the mesh refined by
   :mod:`guidance.apps.solve.refine`; from here on the refined solution, on its
   non-uniform mesh, is the one verified, exported and plotted, and
   ``refinement.npz`` / ``.csv`` / ``.md`` / ``.png`` record the mesh and the history;
3. ``verify``: the optimal controls re-simulated with CVODES between the nodes; every
   margin (keep-out, approach cone, actuator limits, terminal errors) against the
   scenario's ``[verification]`` tolerances (exit code 1 if one fails; the files are
   written anyway so the failure can be inspected);
4. ``export``: ``reference.npz``, ``reference.csv`` and, with ``[scenario] epoch_utc``,
   ``chaser.oem`` (docking, transfer) and ``chaser.aem`` (docking, slew), sampled so
   that their stated two-point Hermite interpolation reproduces the reference within the
   default :class:`~guidance.io.export.ExportTolerance` (recorded under ``ccsds`` in the
   manifest with the GM and the sampling);
5. ``plots``: the PNGs of :mod:`guidance.apps.solve.plots`;

then ``manifest.json`` (scenario, versions, solver statistics, cost breakdown,
verification margins, files). What CasADi / IPOPT / CVODES write to standard error during
the build, solve and verification (warnings such as "NaN detected for output g") goes to
``solver.log`` (:mod:`guidance.apps.solve.solver_log`), counted under ``solver_output``
in the manifest, and the console shows one ``[warnings] N solver warnings, see FILE``
line. Every file is written atomically. Outputs of an earlier run
in the same folder with these names are removed first, so a failed run never leaves an
old reference behind.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dynamics.errors import ArpoError
from guidance.apps.solve.export_result import (
    ccsds_manifest,
    interval_consistency,
    reference_from_result,
    target_attitude_from_docking_result,
)
from guidance.apps.solve.refine import (
    REFINEMENT_FILES,
    RefinementRun,
    refine_and_report,
    switch_node_of,
    write_refinement_files,
)
from guidance.apps.solve.solver_log import SOLVER_LOG_NAME, SolverLog, capture_solver_output
from guidance.apps.solve.vscmg_docking import (
    plan_scenario,
    vscmg_docking_checks,
    vscmg_docking_control_limits,
    vscmg_docking_spec,
)
from guidance.apps.solve.vscmg_slew import vscmg_control_limits, vscmg_slew_checks
from guidance.io.atomic import atomic_path
from guidance.io.export import (
    ExportTolerance,
    export_grid,
    write_aem,
    write_csv,
    write_manifest,
    write_npz,
    write_oem,
)
from guidance.io.folders import file_records, prepare_output_folder
from guidance.reference.trajectory import Reference
from guidance.scenario import Scenario, ScenarioKind
from ocp.cache import cache_enabled, caching
from ocp.errors import OcpSolveError
from ocp.mesh import Mesh
from ocp.nlp_cache import BuildReport
from ocp.problems import (
    DockingProblem,
    RigidBodySlew,
    TerminalSet,
    ToleranceShape,
    TransferProblem,
    VscmgSlew,
)
from ocp.problems._common import LimitKind
from ocp.problems.bounds import ControlLimit, binding_limits
from ocp.problems.docking.phased import PhasedDocking, PhasedGrid
from ocp.problems.docking.sequence import PhaseSequenceDocking, SequenceSolution
from ocp.problems.docking.vscmg import VscmgDockingProblem
from ocp.problems.slew import VscmgSlewSpec
from ocp.result import OcpResult

__all__ = ["OUTPUT_NAMES", "Check", "SolveOutcome", "solve_scenario"]

Problem = DockingProblem | TransferProblem | RigidBodySlew | VscmgSlew
Progress = Callable[[str], None]

#: File names ``arpo solve`` writes (removed at the start of a run in the same folder).
OUTPUT_NAMES = (
    "manifest.json", "reference.npz", "reference.csv", "target_attitude.npz", "chaser.oem",
    "chaser.aem",
    "approach.png", "controls.png", "docking_errors.png", "margins.png", "trajectory.png",
    "thrust.png", "slew.png", SOLVER_LOG_NAME, "vscmg.png", *REFINEMENT_FILES.values(),
)  # fmt: skip


@dataclass(frozen=True)
class Check:
    """One verification figure against its pass criterion.

    Attributes:
        value: the measured value (SI, unit in :attr:`unit`).
        bound: the criterion's bound.
        kind: ``'margin'`` (pass if ``value >= bound``) or ``'error'`` (pass if
            ``value <= bound``).
        unit: the unit of ``value`` and ``bound``.
    """

    value: float
    bound: float
    kind: str
    unit: str

    @property
    def ok(self) -> bool:
        """Whether the criterion holds."""
        if self.kind == "margin":
            return self.value >= self.bound
        return self.value <= self.bound

    def as_dict(self) -> dict[str, Any]:
        """JSON-able form for the manifest."""
        return {"value": self.value, "bound": self.bound, "kind": self.kind, "unit": self.unit,
                "ok": self.ok}  # fmt: skip


@dataclass(frozen=True, eq=False)
class SolveOutcome:
    """What :func:`solve_scenario` did.

    Attributes:
        scenario: the scenario solved.
        problem: the problem object (its NLPs, ``verify``).
        out_dir: the output folder.
        success: the (last) NLP converged.
        verified: every verification check passed (``False`` when not solved).
        result: the final OCP result (``None`` if the solve raised before returning one).
        stages: every NLP solve of the run, in order.
        verification: the problem's verification object (``None`` if not solved).
        checks: verification figures by name.
        reference: the exported reference (``None`` if not solved).
        files: written files by role (``'npz'``, ``'csv'``, ``'oem'``, ``'aem'``,
            ``'manifest'``, plot names).
        failure: the solver's one-line failure report, or ``None``.
        timings: seconds per phase.
        manifest: the manifest as written.
    """

    scenario: Scenario
    problem: Problem
    out_dir: Path
    success: bool
    verified: bool
    result: OcpResult | None
    stages: tuple[OcpResult, ...]
    verification: Any
    checks: dict[str, Check]
    reference: Reference | None
    files: dict[str, Path]
    failure: str | None
    timings: dict[str, float]
    manifest: dict[str, Any] = field(repr=False)

    @property
    def exit_code(self) -> int:
        """The ``arpo solve`` exit status: 0 solved and verified, 1 solved but a
        verification check failed, 3 the solve failed (``guidance.apps.cli.EXIT_CODES``)."""
        if not self.success:
            return 3
        return 0 if self.verified else 1


# ------------------------------------------------------------------------------ phases
def build_problem(scenario: Scenario, vscmg_docking: bool = False,
                  plan_fraction: float | None = None) -> Problem:  # fmt: skip
    """The problem object of the scenario's family (transcribes its NLP(s)).

    ``vscmg_docking``: a docking scenario with VSCMG units (``[actuators] type = "vscmg"``)
    becomes the VSCMG docking OCP (what ``arpo solve`` solves) on ``plan_fraction`` of the
    units' authority (:func:`~guidance.apps.solve.vscmg_docking.plan_scenario`; ``None``:
    ``[actuators] plan_limit_fraction``; a caller that scaled the limits itself passes 1);
    without it, the ideal-torque docking OCP with ``torque_max_Nm`` (the plan the closed
    loops track, whose torque the units realise on board)."""
    spec: Any = scenario.spec
    if scenario.kind is ScenarioKind.DOCKING:
        if vscmg_docking and scenario.actuators is not None:
            share = (scenario.actuators.plan_limit_fraction if plan_fraction is None
                     else plan_fraction)  # fmt: skip
            plan = plan_scenario(scenario, share)
            units = scenario.actuators if plan.actuators is None else plan.actuators
            return VscmgDockingProblem(vscmg_docking_spec(plan, units), scenario.solver)
        return DockingProblem(spec, scenario.solver)
    if scenario.kind is ScenarioKind.TRANSFER:
        return TransferProblem(spec, scenario.solver)
    if isinstance(spec, VscmgSlewSpec):
        return VscmgSlew(spec, scenario.solver)
    return RigidBodySlew(spec, scenario.solver)


def _describe_build(problem: Problem) -> str:
    tr = problem.nlp.transcription.describe()
    if isinstance(problem, VscmgDockingProblem):
        extra = " + the minimum-energy homotopy NLP" if problem.homotopy_nlp is not None else ""
        return (f"VSCMG docking NLP ({tr}, {problem.nx} states, {problem.nu} controls: "
                f"thrust and the servo accelerations of {problem.n} units){extra}")
    if isinstance(problem, DockingProblem):
        extra = " + the minimum-energy homotopy NLP" if problem.homotopy_nlp is not None else ""
        return f"docking NLP ({tr}, {problem.model.nx} states, 6 controls){extra}"
    if isinstance(problem, TransferProblem):
        return f"transfer NLP ({tr}, {problem.spec.model} relative motion)"
    if isinstance(problem, VscmgSlew):
        return f"VSCMG slew NLP ({tr}, {problem.n} units, {problem.spec.spacecraft.nx} states)"
    return f"rigid-body slew NLP ({tr})"


def _build_reports(problem: Problem) -> list[BuildReport]:
    """How each NLP solver of ``problem`` was obtained (built or loaded from the cache)."""
    nlps = [problem.nlp, getattr(problem, "homotopy_nlp", None)]
    return [n.build_report for n in nlps if n is not None]


def _stage_label(problem: Problem, k: int, n: int, last_name: str = "") -> str:
    if last_name == "docking_phased_grid" and n > 1:  # a free switch's stages
        if k == n - 1:
            return "two phases on one grid"
        n -= 1  # the single-grid solve's own stages come first
        if k == n - 1:
            return "single grid"
    if isinstance(problem, DockingProblem) and problem.homotopy_nlp is not None and k < n - 1:
        return "homotopy (minimum energy, fixed T)"
    return "final" if n > 1 else "NLP"


def _stages_text(problem: Problem, stages: tuple[OcpResult, ...]) -> str:
    parts = []
    last = stages[-1].nlp.problem.name if stages else ""
    for k, r in enumerate(stages):
        label = _stage_label(problem, k, len(stages), last)
        parts.append(f"{label}: {r.iterations} it, {r.solve_time:.2f} s, T = {r.T:.4g} s"
                     + ("" if r.success else f" ({r.status})"))  # fmt: skip
    return "; ".join(parts)


def _control_limits(problem: Problem) -> tuple[ControlLimit, ...]:
    """The scenario's control limits, by key, on the columns of ``OcpResult.U``."""
    if isinstance(problem, VscmgDockingProblem):
        return vscmg_docking_control_limits(problem)
    if isinstance(problem, DockingProblem):
        act = problem.spec.actuators
        return (
            ControlLimit("[actuators] thrust_max_N", slice(0, 3), np.asarray(act.thrust_max_N),
                         act.thrust_limit is LimitKind.NORM),
            ControlLimit("[actuators] torque_max_Nm", slice(3, 6),
                         np.asarray(act.torque_max_Nm), act.torque_limit is LimitKind.NORM),
        )  # fmt: skip
    if isinstance(problem, TransferProblem):
        a = problem.spec.accel_max_m_s2
        if a is None:
            return ()
        return (ControlLimit("[actuators] thrust_max_N", slice(0, 3), np.asarray(a),
                             problem.spec.accel_limit is LimitKind.NORM),)  # fmt: skip
    if isinstance(problem, VscmgSlew):
        return vscmg_control_limits(problem)
    return (ControlLimit("[actuators] torque_max_Nm", slice(0, 3),
                         np.asarray(problem.spec.torque_max_Nm)),)  # fmt: skip


def _binding_text(problem: Problem, result: OcpResult | None) -> str:
    """``'; at the last iterate KEY binds (...)'``: the user-changeable limits the failed
    iterate presses against (:func:`ocp.problems.bounds.binding_limits`)."""
    if result is None:
        return ""
    found = binding_limits(result.U, result.T, _control_limits(problem), problem.spec.horizon)
    if not found:
        return "; at the last iterate no actuator limit or horizon bound binds"
    return f"; at the last iterate {', '.join(found)}: raise it first"


def _solve(problem: Problem) -> tuple[OcpResult | None, tuple[OcpResult, ...], str | None]:
    """Run the solve; ``(result, stages, failure report)``; a failure names the worst
    constraint group and the scenario limits that bind at the last iterate."""
    try:
        result = problem.solve(allow_failure=True)
    except OcpSolveError as exc:
        stages = tuple(getattr(problem, "last_stages", ()))
        last = stages[-1] if stages else None
        return last, stages, str(exc) + _binding_text(problem, last)
    stages = tuple(getattr(problem, "last_stages", ())) or (result,)
    if not result.success:
        try:
            result.raise_if_failed()
        except OcpSolveError as exc:
            return result, stages, str(exc) + _binding_text(problem, result)
    return result, stages, None


def _solve_free_switch(problem: DockingProblem, progress: Progress,
                       phased: PhasedDocking) -> tuple[OcpResult | None,
                                                       tuple[OcpResult, ...], str | None,
                                                       PhasedGrid | None]:  # fmt: skip
    """``[approach_cone] switch = "free"``: the single-grid solve, the two phases of free
    durations from it (``phased``), and that solution on one grid (its mesh: the phases'
    nodes)."""
    try:
        sol = phased.solve(allow_failure=True)
    except OcpSolveError as exc:
        stages = tuple(problem.last_stages)
        last = stages[-1] if stages else None
        return last, stages, str(exc) + _binding_text(problem, last), None
    stages = tuple(problem.last_stages)
    two = sol.result
    if not two.success:
        try:
            two.raise_if_failed()
        except OcpSolveError as exc:
            return sol.start, stages, f"two-phase solve: {exc}", None
    grid = phased.single_grid(sol, allow_failure=True)
    stages = (*stages, grid.result)
    if not grid.result.success:
        try:
            grid.result.raise_if_failed()
        except OcpSolveError as exc:
            return grid.result, stages, f"two-phase solution on one grid: {exc}", None
    progress(f"[phases] approach and final approach as two phases of free durations: switch "
             f"at {sol.switch_time_s:.4g} s of {two.T:.4g} s (the single grid's at "
             f"{sol.start.t[problem.k_switch]:.4g} s), cost {sol.start.cost:.6g} -> "
             f"{two.cost:.6g}; on one grid of {grid.mesh.N} intervals in "
             f"{grid.result.iterations} iterations")  # fmt: skip
    return grid.result, stages, None, grid


def _hold_checks(spec: Any, v: Any) -> dict[str, Check]:
    """A hold's largest position and velocity errors between the nodes, against twice its
    tolerances (the NLP holds them at the nodes; between them the held thrust lets the
    port drift by at most the interval's share, measured well inside a factor 2)."""
    holds = [p.hold for p in spec.phases if p.hold is not None]
    if not holds:
        return {}
    tol_p = max(h.position_tolerance_m for h in holds)
    tol_v = max(h.velocity_tolerance_m_s for h in holds)
    return {"hold_position_error": Check(v.hold_position_error_m, 2.0 * tol_p, "error", "m"),
            "hold_velocity_error": Check(v.hold_velocity_error_m_s, 2.0 * tol_v, "error",
                                         "m/s")}  # fmt: skip


def _solve_sequence(problem: DockingProblem, progress: Progress
                    ) -> tuple[OcpResult | None, tuple[OcpResult, ...], str | None,
                               tuple[PhaseSequenceDocking, SequenceSolution] | None
                               ]:  # fmt: skip
    """``[[phases]]``: the single-grid solve, the phases of free durations from it, and
    that solution on one grid (its mesh: the phases' nodes)."""
    seq = PhaseSequenceDocking(problem.spec, solver=problem.solver, single=problem)
    try:
        sol = seq.solve(allow_failure=True)
    except OcpSolveError as exc:
        stages = tuple(problem.last_stages)
        last = stages[-1] if stages else None
        return last, stages, str(exc) + _binding_text(problem, last), None
    stages = tuple(problem.last_stages)
    grid = sol.grid
    if not sol.phased.success or grid is None:
        try:
            sol.phased.raise_if_failed()
        except OcpSolveError as exc:
            return sol.start, stages, f"phased solve: {exc}", None
        return sol.start, stages, "phased solve: no solution on one grid", None
    stages = (*stages, grid)
    if not grid.success:
        try:
            grid.raise_if_failed()
        except OcpSolveError as exc:
            return grid, stages, f"phased solution on one grid: {exc}", None
    text = ", ".join(f"{k} {v:.4g} s" for k, v in sol.durations_s.items())
    progress(f"[phases] {len(sol.durations_s)} phases of free durations: {text} (T = "
             f"{sol.phased.T:.5g} s; the single grid's {sol.start.T:.5g} s); on one grid of "
             f"{problem.N} intervals in {grid.iterations} iterations")  # fmt: skip
    return grid, stages, None, (seq, sol)


def _limit_check(margin: float, limit: float, tol: float, unit: str) -> Check:
    return Check(margin, -tol * limit, "margin", unit)


def _docking_checks(problem: DockingProblem, v: Any, scenario: Scenario) -> dict[str, Check]:
    crit = scenario.verification
    tol = crit.constraint_tolerance
    spec = problem.spec
    G = problem.model.geometry_function
    nx = problem.model.nx
    dist = np.array([float(np.linalg.norm(np.asarray(G(x=xk[:nx])["d"]))) for xk in v.X])
    far = dist > crit.capture_radius_m
    out: dict[str, Check] = {}
    cons = spec.constraints
    if cons.has_keep_out:
        out["keep_out_margin"] = Check(v.keep_out_margin_m, -tol, "margin", "m")
    for zone in cons.keep_out_ellipsoids:
        out[f"keep_out_margin_{zone.name}"] = Check(v.keep_out_margins_m[zone.name], -tol,
                                                    "margin", "m")  # fmt: skip
    if cons.approach_cone is not None:
        cone = v.cone_margin_t[far & np.isfinite(v.cone_margin_t)]
        out["cone_margin"] = Check(float(np.min(cone)) if cone.size else math.inf, -tol,
                                   "margin", "m")  # fmt: skip
    act = spec.actuators
    out["thrust_margin"] = _limit_check(v.thrust_margin_N, float(np.max(act.thrust_max_N)),
                                        tol, "N")  # fmt: skip
    out["torque_margin"] = _limit_check(v.torque_margin_Nm, float(np.max(act.torque_max_Nm)),
                                        tol, "N m")  # fmt: skip
    for name, limit, peak in (
        ("body_rate_margin", cons.body_rate_max_rad_s, v.max_body_rate_rad_s),
        ("relative_rate_margin", cons.relative_rate_max_rad_s, v.max_relative_rate_rad_s),
    ):  # fmt: skip
        if limit is not None:
            out[name] = _limit_check(limit - peak, limit, tol, "rad/s")
    if cons.plume_half_angle_rad is not None:
        out["plume_margin"] = _limit_check(v.plume_margin_rad, cons.plume_half_angle_rad, tol,
                                           "rad")  # fmt: skip
    if cons.line_of_sight_half_angle_rad is not None:
        out["line_of_sight_margin"] = _limit_check(v.line_of_sight_margin_rad,
                                                   cons.line_of_sight_half_angle_rad, tol,
                                                   "rad")  # fmt: skip
    if cons.attitude_error_max_rad is not None:
        out["attitude_error_margin"] = _limit_check(v.attitude_error_margin_rad,
                                                    cons.attitude_error_max_rad, tol, "rad")
    out.update(_hold_checks(spec, v))
    # the terminal set says which errors are docking conditions; a capture envelope
    # widens each by its tolerance (a box's corner: sqrt(3) x the per-axis tolerance)
    term = spec.terminal
    env = term.tolerances
    corner = math.sqrt(3.0) if env.shape is ToleranceShape.BOX else 1.0
    rank = TerminalSet(term.set).rank
    out["terminal_position_error"] = Check(v.terminal_position_error_m,
                                           crit.position_tolerance_m + corner * env.position_m,
                                           "error", "m")  # fmt: skip
    out["terminal_velocity_error"] = Check(v.terminal_velocity_error_m_s,
                                           crit.velocity_tolerance_m_s
                                           + corner * env.velocity_m_s, "error", "m/s")  # fmt: skip
    if rank >= TerminalSet.PORT_AXIS.rank:
        out["terminal_axis_error"] = Check(v.terminal_axis_error_rad,
                                           crit.angle_tolerance_rad + env.angle_rad,
                                           "error", "rad")  # fmt: skip
    if rank >= TerminalSet.PORT_ROLL.rank:
        out["terminal_roll_error"] = Check(v.terminal_roll_error_rad,
                                           crit.angle_tolerance_rad + env.angle_rad,
                                           "error", "rad")  # fmt: skip
    return out


def _transfer_checks(problem: TransferProblem, v: Any, scenario: Scenario) -> dict[str, Check]:
    crit = scenario.verification
    out: dict[str, Check] = {}
    amax = problem.spec.accel_max_m_s2
    if amax is not None:
        mass = scenario.chaser_mass_kg or 1.0
        out["thrust_margin"] = _limit_check(v.thrust_margin_m_s2 * mass,
                                            float(np.max(amax)) * mass,
                                            crit.constraint_tolerance, "N")  # fmt: skip
    out["terminal_position_error"] = Check(v.terminal_position_error_m,
                                           crit.position_tolerance_m, "error", "m")
    out["terminal_velocity_error"] = Check(v.terminal_velocity_error_m_s,
                                           crit.velocity_tolerance_m_s, "error", "m/s")
    return out


def _slew_checks(problem: RigidBodySlew, v: Any, scenario: Scenario) -> dict[str, Check]:
    crit = scenario.verification
    tm = float(np.max(problem.spec.torque_max_Nm))
    return {
        "torque_margin": _limit_check(v.torque_margin, tm, crit.constraint_tolerance, "N m"),
        "terminal_attitude_error": Check(v.attitude_error_rad, crit.angle_tolerance_rad,
                                         "error", "rad"),
        "terminal_rate_error": Check(v.rate_error_rad_s, crit.rate_tolerance_rad_s, "error",
                                     "rad/s"),
    }  # fmt: skip


def _verify(
    problem: Problem, result: OcpResult, scenario: Scenario, t_nodes: Any = None,
    switch_node: int | None = None, phase_intervals: tuple[int, ...] | None = None,
) -> tuple[Any, dict[str, Check]]:
    """CVODES verification; ``t_nodes``: the node times [s] of a refined mesh;
    ``switch_node``: the docking's final-phase node of a free switch; ``phase_intervals``:
    the ``[[phases]]``' intervals on a mesh refined per phase."""
    n = scenario.verification.per_interval
    if isinstance(problem, DockingProblem) and phase_intervals is not None:
        v = problem.verify_phases(result, phase_intervals, n, t_nodes=t_nodes)
        return v, _docking_checks(problem, v, scenario)
    if isinstance(problem, DockingProblem):
        v = problem.verify(result, per_interval=n, t_nodes=t_nodes, switch_node=switch_node)
        checks = _docking_checks(problem, v, scenario)
        if isinstance(problem, VscmgDockingProblem):
            checks.update(vscmg_docking_checks(problem, problem.unit_margins(v, result),
                                               scenario, Check))  # fmt: skip
        return v, checks
    if isinstance(problem, TransferProblem):
        vt = problem.verify(result, per_interval=n, t_nodes=t_nodes)
        return vt, _transfer_checks(problem, vt, scenario)
    if isinstance(problem, VscmgSlew):
        vv = problem.verify(result, per_interval=n, t_nodes=t_nodes)
        return vv, vscmg_slew_checks(problem, vv, scenario, Check)
    vs = problem.verify(result, per_interval=n, t_nodes=t_nodes)
    return vs, _slew_checks(problem, vs, scenario)


_LABELS = {
    "keep_out_margin": "keep-out", "cone_margin": "cone",
    "thrust_margin": "thrust", "torque_margin": "torque",
    "terminal_position_error": "terminal position", "terminal_velocity_error": "velocity",
    "terminal_axis_error": "axis", "terminal_roll_error": "roll",
    "terminal_attitude_error": "terminal attitude", "terminal_rate_error": "rate",
    "gimbal_rate_margin": "gimbal rate", "wheel_speed_margin": "wheel speed",
    "singularity_margin": "singularity", "momentum_drift": "momentum drift",
    "gimbal_torque_margin": "gimbal torque", "wheel_torque_margin": "wheel torque",
    "stored_momentum_margin": "stored momentum",
    "body_rate_margin": "body rate", "relative_rate_margin": "relative rate",
    "line_of_sight_margin": "line of sight", "plume_margin": "plume",
    "attitude_error_margin": "attitude error", "hold_position_error": "hold position",
    "hold_velocity_error": "hold velocity",
}  # fmt: skip


def _label(name: str) -> str:
    """The check's name in the ``[verify]`` line (an appendage: ``keep-out <name>``)."""
    if name.startswith("keep_out_margin_"):
        return f"keep-out {name[len('keep_out_margin_'):]}"
    return _LABELS.get(name, name)


def _fmt_check(name: str, c: Check) -> str:
    value, unit = c.value, c.unit
    if unit == "rad":
        value, unit = math.degrees(value), "deg"
    elif unit == "rad/s":
        value, unit = math.degrees(value), "deg/s"
    sign = "+" if c.kind == "margin" and value >= 0 else ""
    flag = "" if c.ok else " (FAIL)"
    return f"{_label(name)} {sign}{value:.3g} {unit}{flag}"


def _checks_text(checks: dict[str, Check], scenario: Scenario) -> str:
    margins = [f for n, c in checks.items() if c.kind == "margin" for f in [_fmt_check(n, c)]]
    errors = [f for n, c in checks.items() if c.kind == "error" for f in [_fmt_check(n, c)]]
    cone_note = ""
    if "cone_margin" in checks:
        cap = scenario.verification.capture_radius_m
        cone_note = f" (cone until the ports are {cap:g} m apart)"
    return f"margins {', '.join(margins)}{cone_note}; errors {', '.join(errors)}"


def _stage_stats(problem: Problem, stages: tuple[OcpResult, ...]) -> list[dict[str, Any]]:
    out = []
    last = stages[-1].nlp.problem.name if stages else ""
    for k, r in enumerate(stages):
        worst, val = r.worst_violation
        out.append({
            "stage": _stage_label(problem, k, len(stages), last), "status": r.status,
            "success": r.success, "iterations": r.iterations, "solve_time_s": r.solve_time,
            "horizon_s": r.T, "cost": r.cost, "cost_terms": r.cost_terms,
            "worst_violation": {"group": worst, "value": val},
        })  # fmt: skip
    return out


def _clean(out: Path) -> None:
    for name in OUTPUT_NAMES:
        p = out / name
        if p.is_file():
            p.unlink()


def _manifest_head(scenario: Scenario) -> dict[str, Any]:
    return {
        "kind": "solve",
        "scenario": {
            "name": scenario.name, "kind": scenario.kind.value,
            "description": scenario.description, "source": scenario.source,
            "epoch_utc": scenario.epoch_utc,
        },
        "scenario_table": scenario.raw,
        "solver": {"name": scenario.solver_name, "plugin": scenario.solver.plugin,
                   "options": dict(scenario.solver.options)},
    }  # fmt: skip


# ------------------------------------------------------------------------------ driver
def _write_target_attitude(
    path: Path, problem: Any, result: Any, scenario: Scenario, mesh: Any = None
) -> Path:
    """``target_attitude.npz``: ``t_s``, ``q_lvlh_wxyz`` (target body -> LVLH) and
    ``omega_body_rad_s`` (inertial rate, target axes) at the reference's knots."""
    t, q, om = target_attitude_from_docking_result(problem, result, scenario, mesh=mesh)
    with atomic_path(path) as tmp:
        np.savez(tmp, t_s=t, q_lvlh_wxyz=q, omega_body_rad_s=om)
    return path


def solve_scenario(
    scenario: Scenario,
    out_dir: str | Path,
    progress: Progress = print,
    plots: bool | None = None,
    cache: bool | None = None,
) -> SolveOutcome:
    """Build, solve, verify, export and plot ``scenario`` into ``out_dir`` (module docstring).

    ``plots`` overrides ``[output] plots``; ``cache=False`` builds every NLP solver afresh
    (no load from, no store to the build cache), ``True`` uses the cache, ``None`` follows
    :func:`ocp.cache.cache_enabled` (on unless ``$ARPO_NO_CACHE`` is set). Returns the
    :class:`SolveOutcome`; a failed solve does not raise (its report is in
    :attr:`SolveOutcome.failure` and the manifest).
    """
    out = prepare_output_folder(out_dir, "solve")
    _clean(out)
    timings: dict[str, float] = {}
    files: dict[str, Path] = {}
    manifest: dict[str, Any] = _manifest_head(scenario)

    t0 = time.perf_counter()
    use_cache = cache_enabled() if cache is None else cache
    log = SolverLog(out / SOLVER_LOG_NAME)
    with caching(use_cache), capture_solver_output(log, "build"):
        problem = build_problem(scenario, vscmg_docking=True)
    timings["build"] = time.perf_counter() - t0
    reports = _build_reports(problem)
    progress(f"[build] {_describe_build(problem)}: {timings['build']:.1f} s "
             f"({'; '.join(f'{r.name} {r.describe()}' for r in reports)})")  # fmt: skip

    t0 = time.perf_counter()
    phased: PhasedGrid | None = None
    seq_run: tuple[PhaseSequenceDocking, SequenceSolution] | None = None
    two_phase: PhasedDocking | None = None
    with capture_solver_output(log, "solve"):
        if (isinstance(problem, DockingProblem) and problem.spec.phases
                and not isinstance(problem, VscmgDockingProblem)):  # fmt: skip
            result, stages, failure, seq_run = _solve_sequence(problem, progress)
        elif (isinstance(problem, DockingProblem) and problem.spec.constraints.free_switch
                and not isinstance(problem, VscmgDockingProblem)):  # fmt: skip
            two_phase = PhasedDocking(problem.spec, solver=problem.solver, single=problem)
            result, stages, failure, phased = _solve_free_switch(problem, progress, two_phase)
        else:
            result, stages, failure = _solve(problem)
    timings["solve"] = time.perf_counter() - t0
    manifest["solver_stats"] = _stage_stats(problem, stages)
    manifest["build_time_s"] = timings["build"]
    manifest["build"] = {"cache": use_cache, "solvers": [r.as_dict() for r in reports]}

    def finish(outcome_kw: dict[str, Any]) -> SolveOutcome:
        log_path = log.write()
        if log_path is not None:
            files["solver_log"] = log_path
        manifest["solver_output"] = log.as_dict()
        if (line := log.summary()) is not None:
            progress(f"[warnings] {line}")
        manifest["timings_s"] = timings
        manifest["files"] = {k: p.name for k, p in files.items()}
        manifest["checksums"] = file_records(out, [p.name for p in files.values()])
        path = out / "manifest.json"
        doc = write_manifest(path, manifest)
        files["manifest"] = path
        return SolveOutcome(scenario=scenario, problem=problem, out_dir=out, files=files,
                            timings=timings, manifest=doc, stages=stages,
                            **outcome_kw)  # fmt: skip

    if failure is not None or result is None:
        report = failure or "the solver returned no result"
        manifest.update(success=False, verified=False, failure=report)
        progress(f"[solve] FAILED after {timings['solve']:.1f} s: {report}")
        oc = finish(dict(success=False, verified=False, result=result, verification=None,
                         checks={}, reference=None, failure=report))  # fmt: skip
        progress(f"[done] no reference written; the failure is recorded in "
                 f"{oc.files['manifest']}")  # fmt: skip
        return oc
    iters = sum(r.iterations for r in stages)
    terms = ", ".join(f"{k} {v:.6g}" for k, v in result.cost_terms.items())
    detail = f" ({_stages_text(problem, stages)})" if len(stages) > 1 else ""
    progress(f"[solve] converged in {timings['solve']:.1f} s, {iters} iterations{detail}; "
             f"cost {result.cost:.6g} [{terms}]; T = {result.T:.5g} s")  # fmt: skip
    manifest["costs"] = {"total": result.cost, "terms": result.cost_terms}
    manifest["horizon_s"] = result.T
    manifest["violations"] = result.violations
    run: RefinementRun | None = None
    t_nodes = None
    mesh: Mesh | None = None
    switch_node: int | None = None
    if phased is not None:  # the two phases on their mesh, like a refined solve
        t_nodes, mesh, switch_node = phased.t_nodes, phased.mesh, phased.switch_node
        two = phased.phased
        manifest["phases"] = {
            "switch_time_s": two.switch_time_s, "durations_s": two.result.durations.tolist(),
            "N_approach": switch_node, "N_final": mesh.N - switch_node,
            "single_grid_cost": two.start.cost, "two_phase_cost": two.result.cost,
            "node_fractions": mesh.fractions.tolist(),
        }  # fmt: skip
    sequence = seq_run[1] if seq_run is not None else None
    phase_intervals: tuple[int, ...] | None = None
    if sequence is not None and sequence.mesh is not None:  # the phases on their mesh
        t_nodes, mesh = sequence.t_nodes, sequence.mesh
        manifest["phases"] = {
            "names": list(sequence.durations_s), "durations_s": list(
                sequence.durations_s.values()),
            "N": [p.N for p in problem.spec.phases],  # type: ignore[union-attr]
            "single_grid_cost": sequence.start.cost, "phased_cost": sequence.phased.cost,
            "node_fractions": sequence.mesh.fractions.tolist(),
        }  # fmt: skip
    if scenario.refinement is not None:
        t0 = time.perf_counter()
        with capture_solver_output(log, "refine"):
            run = refine_and_report(problem, result, scenario, progress, phased, two_phase,
                                    seq_run)  # fmt: skip
        timings["refine"] = time.perf_counter() - t0
        manifest["refinement"] = run.record
        # what follows (verification, reference, plots) is the refined solution's
        result, t_nodes, mesh = run.result, run.refined.t, run.mesh
        if seq_run is not None:  # the [[phases]] refined on their own meshes
            phase_intervals = run.refined.phase_intervals
        elif run.refined.phase_intervals:  # the phases refined on their own meshes
            switch_node = run.refined.phase_intervals[0]
        elif switch_node is not None and phased is not None:  # the junction, on the new mesh
            switch_node = switch_node_of(run.mesh, float(phased.mesh.fractions[switch_node]))
        manifest["costs"] = {"total": result.cost, "terms": result.cost_terms}
        manifest["horizon_s"] = result.T
        manifest["violations"] = result.violations

    t0 = time.perf_counter()
    with capture_solver_output(log, "verify"):
        verification, checks = _verify(problem, result, scenario, t_nodes, switch_node,
                                       phase_intervals)  # fmt: skip
    timings["verify"] = time.perf_counter() - t0
    verified = all(c.ok for c in checks.values())
    progress(f"[verify] CVODES, {scenario.verification.per_interval} points per interval: "
             f"{_checks_text(checks, scenario)}: {'PASS' if verified else 'FAIL'} "
             f"({timings['verify']:.1f} s)")  # fmt: skip
    manifest["verification"] = {
        "per_interval": scenario.verification.per_interval,
        "passed": verified,
        "checks": {k: c.as_dict() for k, c in checks.items()},
    }

    t0 = time.perf_counter()
    ref = reference_from_result(problem, result, scenario, mesh=mesh)
    files["npz"] = write_npz(out / "reference.npz", ref)
    files["csv"] = write_csv(out / "reference.csv", ref)
    if scenario.kind is ScenarioKind.DOCKING:
        files["target"] = _write_target_attitude(out / "target_attitude.npz", problem, result,
                                                 scenario, mesh)  # fmt: skip
    do_plots = scenario.output.plots if plots is None else plots
    if run is not None:
        files.update(write_refinement_files(run.refined, out, scenario.name, do_plots))
    notes = ""
    if scenario.output.ccsds and scenario.epoch_utc is not None:
        grid = export_grid(ref, ExportTolerance())
        if scenario.kind is not ScenarioKind.SLEW:
            files["oem"] = write_oem(out / "chaser.oem", ref, grid=grid)
        if scenario.kind is not ScenarioKind.TRANSFER:
            files["aem"] = write_aem(out / "chaser.aem", ref, grid=grid)
        manifest["ccsds"] = ccsds_manifest(ref, grid)
    elif scenario.output.ccsds:
        notes = " (no CCSDS files: [scenario] epoch_utc is not set)"
    timings["export"] = time.perf_counter() - t0
    cons = ref.consistency_error()
    manifest["reference"] = {
        "frame": ref.frame.value, "knots": len(ref), "t_span_s": list(ref.t_span),
        "knots_per_interval": scenario.output.knots_per_interval,
        "consistency_within_intervals": interval_consistency(
            ref, scenario.output.knots_per_interval),
        "consistency_all_knots": {"Om_rad_s": cons.Om_rad_s, "nu_m_s": cons.nu_m_s,
                                  "Om_dot_rad_s2": cons.Om_dot_rad_s2,
                                  "nu_dot_m_s2": cons.nu_dot_m_s2},
        "consistency_note": "finite-difference residuals of g' = g xi and of xi' at the "
        "knots (Reference.consistency_error); within an interval (constant control) they "
        "are O(h^2) truncation, across the control switches O(h x jump)",
    }  # fmt: skip
    written = ", ".join(files[k].name for k in ("npz", "csv", "oem", "aem", "refinement_npz",
                                                "refinement_csv", "refinement_md",
                                                "refinement_png") if k in files)
    progress(f"[export] {written}: {len(ref)} knots over {ref.t_span[1]:.4g} s"
             f"{notes} ({timings['export']:.1f} s)")  # fmt: skip

    if do_plots:
        from guidance.apps.solve.plots import phase_marks, plot_solution

        t0 = time.perf_counter()
        shown = result if t_nodes is None else dataclasses.replace(result, t=np.asarray(t_nodes))
        try:
            marks = (phase_marks(problem, shown, phase_intervals=phase_intervals,
                                 switch_node=switch_node)
                     if isinstance(problem, DockingProblem) else None)  # fmt: skip
            if marks:
                manifest["phase_marks_s"] = dict(marks)
            pngs = plot_solution(problem, shown, verification, ref, scenario, out, marks)
        except (ArpoError, ValueError, RuntimeError) as exc:  # a plot must not lose the run
            pngs = {}
            progress(f"[plots] FAILED: {exc}")
        timings["plots"] = time.perf_counter() - t0
        files.update(pngs)
        if pngs:
            progress(f"[plots] {', '.join(p.name for p in pngs.values())} "
                     f"({timings['plots']:.1f} s)")  # fmt: skip

    manifest.update(success=True, verified=verified, failure=None)
    oc = finish(dict(success=True, verified=verified, result=result,
                     verification=verification, checks=checks, reference=ref, failure=None))
    progress(f"[done] {oc.files['manifest']}; verified: {'yes' if verified else 'NO'}")
    return oc
