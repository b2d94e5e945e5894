"""The open-loop minimum-fuel docking for a closed-loop run: plan and optimality gap.

The optimality gap of a closed-loop docking is its delta-v against the smallest delta-v any
control could have spent on the same docking, from the same start, in the same time:

    gap = dv_closed / dv_opt(T_dock)

with ``dv_opt(T)`` the optimum of the scenario's docking OCP (keep-out, approach cone,
port alignment and rate synchronisation at the end; TRUE mass properties of ``[chaser]`` /
``[target]``; full ``[actuators]`` limits) with the objective replaced by the Euclidean
minimum fuel on the fixed horizon ``T`` (:func:`minimum_fuel_spec`):

    dv = int |F(t)|_2 dt / m_chaser         (the delta-v of one steerable thruster)

It is solved from minimum energy at the fixed horizon, then the fuel NLP (``u = s d``,
:mod:`ocp.problems.fuel`) started from that optimum at ``eps = 0``; only if that fails,
through Bertrand & Epenoy's quadratic smoothing, ``(1 - eps) s + eps |u|^2`` with ``eps``
= 1, 0.1, 0.01, 0 on the same NLP with warm starts
(:func:`ocp.problems.fuel.solve_fuel_homotopy`; Bertrand, R. and Epenoy, R., Optimal
Control Appl. Methods 23 (2002) 171-197). Measured on the shipped scenario (T = 200 s,
N = 20, interpreted stages): the direct step 68 iterations, the path (0.1, 0) 136, the
same delta-v to 2e-4. The delta-v reported is the fuel
term of the solved NLP (the slack ``s = |F| / F_max``, integrated, times ``F_max / m``);
:attr:`MinimumFuelReference.delta_v_controls_m_s` recomputes it from the returned
controls and the two must agree (:func:`ocp.problems.fuel.fuel_check` holds them to
1e-5 relative).

The same solve is the plan of the propellant-aware tracker (``[closed_loop.track]
objective = "minimum_fuel"``, :mod:`guidance.apps.missions.track`): a fixed-time
minimum-fuel reference instead of the minimum-time one.

The discrete optimum is an upper bound of the continuous one (piecewise-constant thrust
on ``N`` intervals): measured on the shipped scenario at T = 228 s without the CM row,
1.0595 m/s at N = 40 and 1.0564 m/s at N = 80 (0.3 %); with it 1.118 m/s at N = 40.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from dynamics.errors import ScenarioError, SolverError
from dynamics.hints import Arr
from guidance.scenario import Scenario
from ocp.initial_guess import InitialGuess
from ocp.problems import DockingSpec
from ocp.problems._common import Horizon
from ocp.problems.docking.problem import DockingProblem
from ocp.problems.docking.spec import DockingObjective
from ocp.problems.fuel import (
    DEFAULT_SCHEDULE,
    FuelHomotopy,
    FuelNorm,
    HomotopyStep,
    require_fuel_check,
    solve_fuel_homotopy,
)
from ocp.result import OcpResult

__all__ = [
    "DEFAULT_OPTIMAL_N",
    "FUEL_REGULARISATION",
    "MinimumFuelReference",
    "minimum_fuel_reference",
    "minimum_fuel_spec",
    "optimality_ratio",
    "solve_minimum_fuel",
]

#: Intervals of the reference OCP by default (0.3 % above N = 80 on the shipped scenario,
#: half the solve time).
DEFAULT_OPTIMAL_N = 40
#: Energy regularisation of the minimum-fuel objective (attitude: the torque carries no
#: fuel; :meth:`DockingObjective.minimum_fuel`); the delta-v excludes it.
FUEL_REGULARISATION = 0.01


def minimum_fuel_spec(spec: DockingSpec, docking_time_s: float, N: int) -> DockingSpec:
    """``spec`` with the Euclidean minimum-fuel objective on the fixed horizon
    ``docking_time_s`` [s] and ``N`` intervals, and its approach cone holding the chaser's
    centre of mass as well as its port (``PathConstraints.cone_holds_cm``: the closed
    loop's safety corridor is on the CM; without it the fuel optimum turns the chaser
    late and brings its CM 30 deg off the port axis 3 m from the target, measured).

    Raises:
        ScenarioError: ``docking_time_s`` not finite and > 0, or ``N`` not an int >= 2.
    """
    if isinstance(docking_time_s, bool) or not isinstance(docking_time_s, int | float) or not (
        math.isfinite(docking_time_s) and docking_time_s > 0.0
    ):
        raise ScenarioError(
            f"minimum-fuel reference: docking time = {docking_time_s!r} s must be a finite "
            "number > 0 (the achieved docking time of a docked run)"
        )
    if isinstance(N, bool) or not isinstance(N, int | np.integer) or N < 2:
        raise ScenarioError(f"minimum-fuel reference: N = {N!r} must be an integer >= 2")
    cons = spec.constraints
    if cons.approach_cone is not None:  # the CM in the cone too: the closed loop's corridor
        cons = replace(cons, cone_holds_cm=True)
    return replace(
        spec,
        constraints=cons,
        objective=DockingObjective.minimum_fuel(FUEL_REGULARISATION, FuelNorm.EUCLIDEAN),
        horizon=Horizon.fixed(float(docking_time_s)),
        discretisation=replace(spec.discretisation, N=int(N)),
    )


def solve_minimum_fuel(problem: DockingProblem, x0: Arr | None = None, *,
                       smoothing_path: bool = False) -> tuple[OcpResult, int]:  # fmt: skip
    """Minimum energy at the fixed horizon, then the fuel NLP (module docstring: straight
    to ``eps = 0``, the smoothing path if that fails; ``smoothing_path``: the path at
    once, which may end at another local optimum); returns the solution and the solver
    iterations of every stage.

    Raises:
        SolverError: the energy stage or the last homotopy step did not converge, or the
            reported fuel differs from the controls' (the solver's status in the message).
    """
    hz = problem.spec.horizon
    if problem.homotopy_nlp is None or hz.fixed_s is None or problem.fuel_term is None:
        raise SolverError("solve_minimum_fuel needs a fixed-horizon minimum-fuel DockingProblem "
                          "(minimum_fuel_spec)")  # fmt: skip
    T = float(hz.fixed_s)
    x = problem.initial_state() if x0 is None else np.asarray(x0, dtype=float).reshape(-1)
    energy = problem.homotopy_nlp.solve(problem.parameters(x, T), guess=problem.guess(x, T),
                                        allow_failure=True)  # fmt: skip
    if not energy.success:
        raise SolverError(
            f"minimum-fuel reference at T = {T:g} s: the minimum-energy stage did not converge "
            f"({energy.status}, {energy.iterations} iterations); the docking may not be "
            "feasible in that time (give a longer docking time)"
        )
    g = energy.as_guess()
    U = g.controls if g.controls is not None else np.asarray(energy.U, dtype=float)
    guess = InitialGuess(g.t, g.states, U, problem.fuel_term.aux_guess(U))
    # straight to eps = 0 from the energy optimum; the smoothing path only if that fails
    hom = solve_fuel_homotopy(problem.nlp, problem.parameters(x), guess,
                              schedule=DEFAULT_SCHEDULE if smoothing_path else (0.0,),
                              allow_failure=True)  # fmt: skip
    if not hom.result.success and not smoothing_path:
        first = hom.iterations
        hom = solve_fuel_homotopy(problem.nlp, problem.parameters(x), guess,
                                  allow_failure=True)  # fmt: skip
        hom = FuelHomotopy(hom.result, (HomotopyStep(0.0, first, False, "direct", math.nan),
                                        *hom.steps))  # fmt: skip
    res = hom.result
    problem.last_stages = (energy, res)
    if not res.success:
        raise SolverError(
            f"minimum-fuel reference at T = {T:g} s did not converge ({res.status}, "
            f"{hom.iterations} iterations over the homotopy)"
        )
    require_fuel_check(problem.fuel_term, res)  # OcpSolveError (a SolverError) if not tight
    return res, energy.iterations + hom.iterations


@dataclass(frozen=True, eq=False)
class MinimumFuelReference:
    """The open-loop minimum-fuel docking at a fixed time (module docstring).

    Attributes:
        docking_time_s: the fixed horizon [s].
        N: its control intervals.
        delta_v_m_s: the solved NLP's fuel term as delta-v [m/s].
        delta_v_controls_m_s: ``sum_k h |F_k| / m`` of the returned controls [m/s].
        mass_kg: the (true) chaser mass of the OCP [kg].
        solve_time_s: build and solve wall time [s].
        iterations: solver iterations, energy stage and homotopy.
        result: the OCP solution (``U`` ``(N, 6)``, body-frame thrust [N] and torque).
    """

    docking_time_s: float
    N: int
    delta_v_m_s: float
    delta_v_controls_m_s: float
    mass_kg: float
    solve_time_s: float
    iterations: int
    result: OcpResult

    def as_dict(self) -> dict[str, float]:
        """The scalar figures (for ``summary.json``)."""
        return {"docking_time_s": self.docking_time_s, "N": self.N,
                "delta_v_m_s": self.delta_v_m_s,
                "delta_v_controls_m_s": self.delta_v_controls_m_s,
                "solve_time_s": self.solve_time_s, "iterations": self.iterations}  # fmt: skip


def _docking_spec(scenario: Scenario) -> DockingSpec:
    spec: Any = scenario.spec
    if not isinstance(spec, DockingSpec):
        raise ScenarioError(
            f"{scenario.source or scenario.name}: the minimum-fuel reference needs a docking "
            f"scenario, got a {type(spec).__name__}"
        )
    return spec


def minimum_fuel_reference(
    scenario: Scenario, docking_time_s: float, N: int = DEFAULT_OPTIMAL_N
) -> MinimumFuelReference:
    """The open-loop minimum-fuel docking of ``scenario`` (its start, its TRUE mass
    properties, its full actuator limits) in ``docking_time_s`` [s] on ``N`` intervals.

    Raises:
        ScenarioError: not a docking scenario, a bad time or ``N``.
        SolverError: the OCP did not converge in that time (:func:`solve_minimum_fuel`).
    """
    spec = minimum_fuel_spec(_docking_spec(scenario), docking_time_s, N)
    t0 = time.perf_counter()
    problem = DockingProblem(spec, scenario.solver)
    res, iterations = solve_minimum_fuel(problem)
    term = problem.fuel_term
    if term is None:  # pragma: no cover - minimum_fuel_spec always declares it
        raise SolverError("minimum-fuel reference: the OCP has no fuel term")
    m = float(spec.chaser.mass_kg)
    scale = float(term.per_axis_scale[0])  # Euclidean: F_max of the largest axis [N]
    dv_reported = float(res.cost_terms[term.name]) / term.weight * scale / m
    U = np.asarray(res.U, dtype=float)[:, 0:3]
    dv_controls = float(np.sum(np.linalg.norm(U, axis=1)) * res.T / U.shape[0] / m)
    return MinimumFuelReference(float(res.T), int(N), dv_reported, dv_controls, m,
                                time.perf_counter() - t0, int(iterations), res)


def optimality_ratio(delta_v_m_s: float, reference: MinimumFuelReference | None) -> float:
    """``delta_v_m_s / reference.delta_v_m_s`` (NaN without a reference)."""
    if reference is None or not reference.delta_v_m_s > 0.0:
        return math.nan
    return float(delta_v_m_s) / reference.delta_v_m_s
