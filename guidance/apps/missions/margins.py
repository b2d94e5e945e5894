"""Keep-out margins of a docking trajectory under the closed loop's safety rule.

The safety monitor (:class:`~guidance.sim.safety.SafetyMonitor`) aborts a run when the
chaser's centre of mass is inside the keep-out sphere and outside the approach corridor
(a cone about the target port axis, in the target body frame). :func:`keep_out_margins`
measures that rule on any sequence of relative states: the closed loop's TRUE log
(:meth:`guidance.apps.missions.run.MissionOutcome.metrics`) and a plan before it is flown
(:func:`plan_keep_out_margin`).
"""

from __future__ import annotations

import math

import numpy as np

from dynamics.batched import quat_to_rot
from guidance.scenario.closed_loop import ClosedLoopConfig
from ocp.problems.docking.problem import DockingProblem
from ocp.result import OcpResult

__all__ = ["keep_out_margins", "plan_keep_out_margin"]


def keep_out_margins(rel_truth: np.ndarray, config: ClosedLoopConfig) -> np.ndarray:
    """Per logged row: ``|rho| - R_keep_out`` [m] where the keep-out rule applies (the
    chaser's CM outside the safety corridor), ``+inf`` inside the corridor, NaN for rows
    without a finite state; all ``+inf`` without a keep-out check. Recomputed from the
    logged TRUE relative state (``rel_truth``: rho = [0:3], q_target_to_lvlh = [10:14])."""
    rel = np.asarray(rel_truth, dtype=float)
    out = np.full(rel.shape[0], np.inf)
    s = config.safety
    if s is None or s.keep_out_radius_m is None:
        return out
    for i, row in enumerate(rel):
        rho, q_t = row[0:3], row[10:14]
        if not (np.all(np.isfinite(rho)) and np.all(np.isfinite(q_t))):
            out[i] = np.nan
            continue
        r = quat_to_rot(q_t / np.linalg.norm(q_t)).T @ rho
        if s.approach_cone is not None and s.approach_cone.contains(r):
            continue
        out[i] = float(np.linalg.norm(rho)) - s.keep_out_radius_m
    return out


def plan_keep_out_margin(problem: DockingProblem, result: OcpResult, config: ClosedLoopConfig,
                         per_interval: int = 20) -> float:  # fmt: skip
    """Smallest ``|rho| - R_keep_out`` [m] of the plan's chaser CM where the safety
    monitor's keep-out rule applies (outside the corridor), on ``per_interval`` points
    per interval of the OCP's own interpolation (:func:`~guidance.apps.missions.margins.
    keep_out_margins`, the rule the closed loop is aborted by); ``+inf`` if it never
    applies."""
    n = int(np.asarray(result.U).shape[0]) * per_interval
    t = np.linspace(0.0, float(result.T), n + 1)
    X = np.asarray(result.sample(t).states, dtype=float)
    sl = problem.model.slices
    rows = np.zeros((t.size, 14))
    rows[:, 0:3] = X[:, sl["rho"]]
    rows[:, 10:14] = X[:, sl["q_t"]]
    m = keep_out_margins(rows, config)
    finite = m[np.isfinite(m)]
    return float(np.min(finite)) if finite.size else math.inf
