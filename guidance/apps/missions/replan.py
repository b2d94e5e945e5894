"""Low-rate re-planning of the minimum-fuel approach for the tracker of ``arpo track``.

The tracker of :mod:`guidance.apps.missions.track` follows ONE minimum-fuel plan solved at
``t = 0``; every deviation from it (sensor noise through the navigation, mass mismatch,
J2 and the gravity gradient the plan does not model, the target's tumble as it really
evolves) is pulled back onto that plan by feedback, which costs propellant the optimum
would not spend. A two-rate loop instead re-plans: every ``period`` seconds the
minimum-fuel OCP (:func:`guidance.apps.missions.optimal.minimum_fuel_spec`, same limits
fraction, same fixed ARRIVAL time ``t_arrive`` as the first plan: a shrinking horizon) is
solved again from the current ESTIMATED state, chaser and target alike (the latest tumble
estimate is the OCP's initial target attitude and rate), and the tracker follows the
newest plan.

Timing (a background-friendly design, simulated deterministically): the solve started at
``t_k`` uses the estimate at ``t_k`` and its plan (which starts at ``t_k``) is adopted at
``t_k + latency``; the sample-rate loop never waits for it, it keeps following the previous
plan meanwhile, and a solve that needs longer than ``latency`` of wall time is counted as an
overrun (:attr:`ReplanStats.overruns`; the simulation then assumes it finished in time, so
the figure says whether this machine could have flown it). The solve itself runs
synchronously here; its wall time is measured and reported, never added to the loop's
per-sample solve time.

Each re-plan is one NLP solve of the fuel problem (``u = s d``, :mod:`ocp.problems.fuel`),
warm-started from the previous plan shifted to the new start (states, controls and slacks
sampled at the new grid's points); the keep-out / cone switches are placed by ABSOLUTE time
(the first plan's switch time), not by node fraction, so the final phase does not move as
the horizon shrinks. A re-plan that fails to converge, or whose chaser CM breaks the
safety rule of the closed loop (:func:`guidance.apps.missions.margins.plan_keep_out_margin`),
is discarded and the current plan kept. No re-plan is started when less than
``stop_before`` seconds remain to the arrival (the final capture is the tracker's).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from dynamics.errors import ScenarioError
from dynamics.hints import Arr
from guidance.apps.missions.margins import plan_keep_out_margin
from guidance.plant import RelativeState
from guidance.reference.trajectory import Reference
from guidance.scenario import Scenario
from guidance.scenario.closed_loop import ClosedLoopConfig
from ocp.initial_guess import InitialGuess
from ocp.problems._common import Horizon
from ocp.problems.docking.problem import DockingProblem
from ocp.problems.docking.spec import ChaserInitialState, DockingSpec, TargetInitialState
from ocp.result import OcpResult

__all__ = ["MinimumFuelReplanner", "ReplanSettings", "ReplanStats", "estimate_initial_state"]


@dataclass(frozen=True)
class ReplanSettings:
    """When to re-plan (module docstring).

    Attributes:
        period_s: re-plan every this many seconds of simulated time [s], > 0.
        latency_s: a plan solved at ``t_k`` is flown from ``t_k + latency_s`` [s], >= 0.
        stop_before_s: no re-plan starts when fewer seconds than this remain to the
            arrival time [s], >= 0.
    """

    period_s: float
    latency_s: float = 1.0
    stop_before_s: float = 60.0

    def __post_init__(self) -> None:
        for name, low, strict in (("period_s", 0.0, True), ("latency_s", 0.0, False),
                                  ("stop_before_s", 0.0, False)):  # fmt: skip
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or (
                    v <= low if strict else v < low):
                raise ScenarioError(
                    f"ReplanSettings.{name} = {v!r} s must be a finite number "
                    f"{'>' if strict else '>='} {low:g} ([closed_loop.track] replan_period_s, "
                    "replan_latency_s, replan_stop_s)"
                )


@dataclass
class ReplanStats:
    """What the re-planner did in one run.

    Attributes:
        adopted: re-plans flown.
        rejected: re-plans discarded (did not converge, or broke the keep-out rule), with
            their causes in :attr:`causes`.
        overruns: re-plans whose solve wall time exceeded the latency.
        solve_times_s: wall time of every re-plan (build + solve) [s].
        iterations: solver iterations of every re-plan.
    """

    adopted: int = 0
    rejected: int = 0
    overruns: int = 0
    solve_times_s: list[float] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    causes: list[str] = field(default_factory=list)

    def summary(self) -> str:
        """One line for the run's notes."""
        if not self.solve_times_s:
            return "re-planning: no re-plan started"
        ts = np.asarray(self.solve_times_s)
        return (f"re-planning: {self.adopted} plans adopted, {self.rejected} discarded, "
                f"solve wall time median {np.median(ts):.2f} s, max {ts.max():.2f} s, "
                f"{int(np.median(self.iterations))} iterations median, {self.overruns} "
                "longer than the latency")  # fmt: skip


def estimate_initial_state(problem: DockingProblem, m: RelativeState) -> Arr:
    """The docking OCP's state vector from the relative estimate ``m`` (LVLH position and
    rotating-frame velocity [m, m/s], body -> LVLH quaternions, inertial body rates
    [rad/s] converted to the state's own by :meth:`DockingModel.state_rate`)."""
    model = problem.model
    q_c = np.asarray(m.q_chaser_to_lvlh, dtype=float)
    q_t = np.asarray(m.q_target_to_lvlh, dtype=float)
    q_c, q_t = q_c / np.linalg.norm(q_c), q_t / np.linalg.norm(q_t)
    w_c = model.state_rate(q_c, np.asarray(m.Om_chaser, dtype=float), "inertial")
    w_t = model.state_rate(q_t, np.asarray(m.Om_target, dtype=float), "inertial")
    return np.concatenate([np.asarray(m.rho, dtype=float), np.asarray(m.rho_dot, dtype=float),
                           q_c, w_c, q_t, w_t])  # fmt: skip


@dataclass
class _Pending:
    adopt_at: float
    reference: Reference
    t_start: float
    problem: DockingProblem
    result: OcpResult


class MinimumFuelReplanner:
    """Re-plans the minimum-fuel approach at a low rate (module docstring).

    Args:
        scenario: the scenario of the first plan (its spec: the minimum-fuel docking with
            the tracker's limit fraction; ``info['scenario']`` of
            :func:`guidance.apps.missions.track.solve_docking_reference`).
        problem: the first plan's :class:`DockingProblem`.
        result: the first plan (starting at ``t_start``).
        config: the closed loop (its safety rule checks every re-plan).
        settings: :class:`ReplanSettings`.
        t_start: simulated time at which the first plan starts [s].

    Raises:
        ScenarioError: an eccentric orbit (the OCP's true anomaly would have to follow the
            start time), or a spec without a fixed horizon.
    """

    def __init__(self, scenario: Scenario, problem: DockingProblem, result: OcpResult,
                 config: ClosedLoopConfig, settings: ReplanSettings,
                 t_start: float = 0.0) -> None:  # fmt: skip
        spec: Any = scenario.spec
        if not isinstance(spec, DockingSpec) or spec.horizon.fixed_s is None:
            raise ScenarioError("re-planning needs the fixed-time minimum-fuel plan "
                                "([closed_loop.track] minimum_fuel_time_s)")  # fmt: skip
        if problem.model.eccentric:
            raise ScenarioError(
                "[closed_loop.track] replan_period_s: re-planning flies circular target "
                f"orbits only (eccentricity {spec.orbit.eccentricity:g}); set [orbit] "
                "eccentricity = 0 or omit replan_period_s"
            )
        self.scenario = scenario
        self.config = config
        self.settings = settings
        self.problem = problem
        self.result = result
        self.t_plan = float(t_start)
        self.t_arrive = float(t_start) + float(result.T)
        # the first plan's switch from keep-out to cone, in absolute time
        self.t_switch = float(t_start) + problem.k_switch * float(result.T) / problem.N
        self.next_at = float(t_start) + settings.period_s
        self.pending: _Pending | None = None
        self.stats = ReplanStats()

    def reset(self, t0: float) -> None:
        """A new run from ``t0`` [s]: the schedule starts again (the plan is kept)."""
        self.next_at = float(t0) + self.settings.period_s
        self.pending = None
        self.stats = ReplanStats()

    def update(self, t: float, m: RelativeState) -> tuple[Reference | None, list[str]]:
        """Called at every sample ``t`` [s] with the estimate ``m``: ``(plan to adopt now or
        None, events)``. Starts a re-plan when one is due (module docstring)."""
        events: list[str] = []
        adopt: Reference | None = None
        if self.pending is not None and t >= self.pending.adopt_at - 1e-9:
            p, self.pending = self.pending, None
            self.problem, self.result, self.t_plan = p.problem, p.result, p.t_start
            adopt = p.reference
            self.stats.adopted += 1
            events.append(f"re-plan from t = {p.t_start:g} s adopted at t = {t:g} s "
                          f"(arrival {self.t_arrive:g} s)")  # fmt: skip
        remaining = self.t_arrive - t
        if t >= self.next_at - 1e-9 and self.pending is None:
            self.next_at = t + self.settings.period_s
            if remaining > self.settings.stop_before_s:
                events += self._start(t, m, remaining)
        return adopt, events

    def _switches(self, t: float, T: float, N: int) -> tuple[Arr, Arr]:
        k = np.arange(N + 1)
        tk = t + k * T / N
        ko = ((k >= 1) & (tk <= self.t_switch + 1e-9)).astype(float)
        cone = ((tk >= self.t_switch - 1e-9) & (k < N)).astype(float)
        if not np.any(cone[:N]):  # the last interval always holds the final phase
            cone[N - 1] = 1.0
        return ko.reshape(-1, 1), cone.reshape(-1, 1)

    def _guess(self, problem: DockingProblem, x0: Arr, t: float, T: float) -> InitialGuess:
        """The current plan shifted to start at ``t`` on the new grid's points."""
        N = problem.N
        s = np.concatenate([[0.0], (np.arange(N) + 0.5) * T / N, [T]])
        tau = np.clip(t - self.t_plan + s, 0.0, float(self.result.T))
        smp = self.result.sample(tau)
        X = np.asarray(smp.states, dtype=float).copy()
        X[0] = x0
        U = np.asarray(smp.controls, dtype=float)
        term = problem.fuel_term
        aux = term.aux_guess(U) if term is not None else None
        return InitialGuess(s, X, U, aux)

    def _start(self, t: float, m: RelativeState, remaining: float) -> list[str]:
        t0 = time.perf_counter()
        base: DockingSpec = self.scenario.spec  # type: ignore[assignment]
        T = float(remaining)
        try:  # a start the spec refuses (inside the keep-out sphere: the final phase) too
            x_now = estimate_initial_state(self.problem, m)
            sl = self.problem.model.slices
            cs = ChaserInitialState(x_now[sl["rho"]], x_now[sl["v"]], x_now[sl["q_c"]],
                                    np.asarray(m.Om_chaser, dtype=float), "inertial")
            ts = TargetInitialState(x_now[sl["q_t"]], np.asarray(m.Om_target, dtype=float),
                                    "inertial")  # fmt: skip
            spec = replace(base, chaser_state=cs, target_state=ts, horizon=Horizon.fixed(T))
            problem = DockingProblem(spec, self.scenario.solver)
            x0 = problem.initial_state()
            params = problem.parameters(x0)
            params["keep_out_active"], params["cone_active"] = self._switches(t, T, problem.N)
            res = problem.nlp.solve(params, guess=self._guess(problem, x0, t, T),
                                    allow_failure=True)  # fmt: skip
        except Exception as exc:  # a spec the pre-checks refuse, a failed build
            return self._reject(t, time.perf_counter() - t0, 0, f"{type(exc).__name__}: "
                                f"{str(exc).splitlines()[0]}")  # fmt: skip
        wall = time.perf_counter() - t0
        if not res.success:
            return self._reject(t, wall, res.iterations, f"did not converge ({res.status})")
        margin = plan_keep_out_margin(problem, res, self.config)
        if margin < 0.0:
            return self._reject(t, wall, res.iterations, f"its CM enters the keep-out sphere "
                                f"outside the corridor by {-margin:.2f} m")  # fmt: skip
        from guidance.apps.solve.export_result import reference_from_docking_result

        ref = reference_from_docking_result(problem, res, self.scenario, t_offset_s=t)
        self._record(wall, res.iterations)
        self.pending = _Pending(t + self.settings.latency_s, ref, t, problem, res)
        return [f"re-plan at t = {t:g} s: minimum fuel in the remaining {T:.1f} s solved in "
                f"{wall:.2f} s ({res.iterations} iterations), flown from t = "
                f"{t + self.settings.latency_s:g} s"]  # fmt: skip

    def _record(self, wall: float, iterations: int) -> None:
        self.stats.solve_times_s.append(wall)
        self.stats.iterations.append(int(iterations))
        if wall > self.settings.latency_s:
            self.stats.overruns += 1

    def _reject(self, t: float, wall: float, iterations: int, cause: str) -> list[str]:
        self._record(wall, iterations)
        self.stats.rejected += 1
        self.stats.causes.append(cause)
        return [f"re-plan at t = {t:g} s discarded ({cause}); the current plan is kept"]
