"""``arpo solve`` with ``[refinement] enabled = true``: refine the docking mesh, report it.

After the docking solve the mesh is refined (:func:`ocp.problems.docking.refined.solve_refined`:
with ``roll_starts > 1`` the guessed docked rolls are solved first and the best refined,
otherwise the solve's own result). The console gets one ``[refine]`` line, the history
table (one row per solve: intervals, degree, largest CVODES defect, constraint violation
between the nodes, objective, horizon, iterations, what was done next) and the CVODES
verification on the refined mesh; the manifest gets the same under ``refinement``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from guidance.scenario.loader import Scenario
from ocp.problems import DockingProblem
from ocp.problems.docking.refined import solve_refined
from ocp.result import OcpResult


def refine_and_report(problem: DockingProblem, result: OcpResult, scenario: Scenario,
                      progress: Callable[[str], Any]) -> dict[str, Any]:  # fmt: skip
    """Refine ``result`` as ``scenario``'s ``[refinement]`` says; print and return the record."""
    if scenario.refinement is None:
        raise ValueError("refine_and_report: the scenario has no enabled [refinement]")
    opts, rolls = scenario.refinement
    out = solve_refined(problem, opts, roll_starts=rolls,
                        start=result if rolls == 1 else None,
                        per_interval=scenario.verification.per_interval)  # fmt: skip
    ref = out.refined
    v = out.verification
    state = "converged" if ref.converged else "NOT converged"
    progress(f"[refine] {state} in {out.time_s:.1f} s: N {ref.history[0].N} -> {ref.mesh.N}, "
             f"cost {ref.history[0].objective:.8g} -> {ref.cost:.8g}, T = {ref.T:.6g} s; "
             f"CVODES on the refined mesh: keep-out {v.keep_out_margin_m:+.3g} m, terminal "
             f"position {v.terminal_position_error_m:.3g} m")  # fmt: skip
    for line in out.summary().splitlines():
        progress(f"[refine]   {line}")
    return {
        "converged": ref.converged, "time_s": out.time_s, "N": ref.mesh.N,
        "node_fractions": ref.mesh.fractions.tolist(), "horizon_s": ref.T, "cost": ref.cost,
        "history": [dataclasses.asdict(s) for s in ref.history],
        "roll_starts": [dataclasses.asdict(s) for s in out.starts],
        "verification": {
            "keep_out_margin_m": v.keep_out_margin_m, "cone_margin_m": v.cone_margin_m,
            "thrust_margin_N": v.thrust_margin_N, "torque_margin_Nm": v.torque_margin_Nm,
            "terminal_position_error_m": v.terminal_position_error_m,
            "terminal_velocity_error_m_s": v.terminal_velocity_error_m_s,
        },
    }  # fmt: skip
