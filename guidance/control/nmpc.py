"""The docking NMPC as a closed-loop controller: measurement adapter, phases, fallbacks.

:class:`NmpcDockingController` implements the :class:`~guidance.sim.Controller`
contract around :class:`ocp.problems.docking.nmpc.DockingNmpc`:

* the measurement (:class:`~guidance.plant.RelativeState`: chaser relative to the target in
  the target's LVLH frame) becomes the NMPC state in the
  :class:`~ocp.problems.docking.model.DockingModel` layout
  ``[rho, v, q_c, Om_c, q_t, Om_t]`` (:func:`model_state`; the fields have the same frames;
  the measured quaternions are canonical, ``w >= 0``, and :meth:`DockingNmpc.feedback`
  takes them in its plan's hemisphere);
* the approach phases and the time-varying goal come from
  :class:`guidance.control.phases.ApproachScheduler` (hold point, glide slope, docking point);
* real-time split: after the command of sample ``t`` is decided, the NMPC is prepared for
  ``t + h`` (shift, target prediction from the measured target propagated one sample,
  linearisation), so the next :meth:`step` only runs the feedback (its time is the
  latency, ``feedback_time_s`` in the stats);
* failure handling, never a NaN or garbage command:

  1. the solve failed or timed out (or the measurement has NaN/inf, when the loop forwards
     such measurements): the SHIFTED PREVIOUS PLAN is used while it lasts, at most
     ``FallbackPolicy.max_shifted_steps`` samples (``ControlStatus.FALLBACK_SHIFTED_PLAN``);
  2. then the stated SAFE fallback (``ControlStatus.FALLBACK_SAFE``): a
     :class:`~guidance.sim.PDRegulator` towards the hold point
     ``FallbackPolicy.safe_standoff_m`` out on the target port axis (outside the keep-out
     zone), or zero command (free drift) when the measurement itself is unusable; the NMPC
     is re-initialised (cold) every ``retry_every`` samples and takes over again when a
     solve succeeds;

  every such event is returned with its cause in ``ControlDecision.events``;
* setup checks (:meth:`reset`): the authority check of
  :meth:`DockingNmpc.check_reachability` raises ``InfeasibleConfigurationError`` for an
  impossible configuration (the loop then aborts before the first step, logged) and its
  warnings become events of the first step; a solve slower than the sample time is
  reported (``deadline_missed`` stat and an event).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from dynamics.rigid_body import RigidBodyParams
from guidance.control.base import (
    CONTROL_SIZE,
    MEASUREMENT_SIZE,
    SETUP_WARNING,
    ControlDecision,
    ControlStatus,
    measurement_is_finite,
)
from guidance.control.nav_hold import CovarianceHold
from guidance.control.pd import PDGains, PDRegulator, docking_hold_pose
from guidance.control.phases import (
    ApproachPlan,
    ApproachScheduler,
    DockingPhase,
    docking_weights,
    plan_for_tumble,
)
from guidance.plant.ports import DockingPort
from guidance.plant.state import RelativeState
from guidance.plant.thruster_health import ThrusterHealth
from guidance.plant.truth import TruthPlant
from ocp.problems.docking.model import STATE_LAYOUT, DockingModel, RelativeMotionModel
from ocp.problems.docking.nmpc import (
    DockingNmpc,
    NmpcConfig,
    NmpcSolution,
    SolveStatus,
    same_hemisphere,  # re-exported: DockingNmpc.feedback applies it to every measurement
)
from ocp.problems.docking.nmpc_reachability import available_acceleration
from ocp.problems.docking.nmpc_stage import MODEL_STATE, TARGET_SLICE
from ocp.problems.docking.nmpc_types import NmpcGoal
from ocp.problems.docking.spec import ActuatorLimits, PathConstraints

__all__ = [
    "CORRIDOR_MARGIN_RAD",
    "FallbackPolicy",
    "NmpcDockingController",
    "docking_model_for_plant",
    "model_state",
    "nmpc_corridor",
    "truth_corridor",
    "same_hemisphere",
]

#: How much tighter [rad] the NMPC's soft corridor on the chaser's centre of mass is than
#: the truth corridor of the safety monitor (the soft constraint's slack and the
#: prediction error use the rest).
CORRIDOR_MARGIN_RAD = math.radians(5.0)


def truth_corridor(nmpc_half_angle_rad: float | None) -> float | None:
    """The truth safety corridor's half-angle [rad] that :func:`nmpc_corridor` tightened to
    ``nmpc_half_angle_rad`` (``None`` without an NMPC corridor)."""
    if nmpc_half_angle_rad is None:
        return None
    return float(nmpc_half_angle_rad) + CORRIDOR_MARGIN_RAD


def nmpc_corridor(truth_half_angle_rad: float | None) -> float | None:
    """The half-angle [rad] of the NMPC's corridor on the chaser's centre of mass
    (``NmpcConfig.corridor_half_angle_rad``) for a truth safety corridor of
    ``truth_half_angle_rad`` (apex at the target port, about its axis): that minus
    :data:`CORRIDOR_MARGIN_RAD`, at most 85 deg; ``None`` (no NMPC corridor) without a
    truth corridor or for one no wider than the margin."""
    if truth_half_angle_rad is None or truth_half_angle_rad <= CORRIDOR_MARGIN_RAD:
        return None
    return min(float(truth_half_angle_rad) - CORRIDOR_MARGIN_RAD, math.radians(85.0))


#: The :class:`RelativeState` field of each DockingModel state block (same frames).
_MEASURED: dict[str, str] = {
    "rho": "rho", "v": "rho_dot", "q_c": "q_chaser_to_lvlh", "Om_c": "Om_chaser",
    "q_t": "q_target_to_lvlh", "Om_t": "Om_target",
}  # fmt: skip


def model_state(m: RelativeState) -> Arr:
    """The DockingModel state ``[rho, v, q_c, Om_c, q_t, Om_t]`` (20) of a measurement.

    ``v`` is ``rho_dot`` (rate seen in the rotating LVLH frame), the quaternions are body ->
    LVLH and the rates inertial in body axes in both conventions, so this is a reordering.
    """
    return np.concatenate([np.asarray(getattr(m, _MEASURED[name]), dtype=float).reshape(n)
                           for name, n in STATE_LAYOUT])  # fmt: skip


def _port_tuple(p: DockingPort) -> tuple[Arr, Arr, Arr]:
    return (np.array(p.position_m, dtype=float), np.array(p.axis, dtype=float),
            np.array(p.roll_reference, dtype=float))  # fmt: skip


def docking_model_for_plant(
    plant: TruthPlant,
    port_chaser: DockingPort,
    port_target: DockingPort,
    translation: RelativeMotionModel = RelativeMotionModel.NONLINEAR,
) -> DockingModel:
    """The controller's :class:`DockingModel` for a truth plant: the plant's CONTROLLER mass
    properties (``config.controller_params()``, i.e. with the configured mismatch), a
    circular target orbit of the target's current semi-major axis (vis-viva), the ports."""
    params = plant.config.controller_params()
    tg = plant.state.target
    mu = plant.config.central_body.mu
    r, v = float(np.linalg.norm(tg.b)), float(np.linalg.norm(tg.v))
    a = 1.0 / (2.0 / r - v * v / mu)
    return DockingModel(a, 0.0, mu, params.chaser, params.target, _port_tuple(port_chaser),
                        _port_tuple(port_target), translation)  # fmt: skip


@dataclass(frozen=True)
class FallbackPolicy:
    """What the controller does when the NMPC cannot give a new plan.

    Attributes:
        max_shifted_steps: samples the shifted previous plan may be used (<= N - 1).
        retry_every: in the safe fallback, re-initialise the NMPC every this many samples.
        safe_standoff_m: hold point of the safe PD regulator: chaser port this far out on
            the target port axis [m] (``None``: the approach plan's hold standoff).
        safe_gains: PD gains of the safe regulator.
    """

    max_shifted_steps: int = 10
    retry_every: int = 5
    safe_standoff_m: float | None = None
    safe_gains: PDGains = field(default_factory=lambda: PDGains(0.05, 1.0, 0.3, 1.0))

    def __post_init__(self) -> None:
        for name in ("max_shifted_steps", "retry_every"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ModelParameterError(f"FallbackPolicy.{name} = {v!r} must be an int >= 1")
        if self.safe_standoff_m is not None and not float(self.safe_standoff_m) > 0.0:
            raise ModelParameterError("FallbackPolicy.safe_standoff_m must be > 0")


class NmpcDockingController:
    """Closed-loop docking controller built on :class:`DockingNmpc` (module docstring).

    Args:
        nmpc: the NMPC (its sample time is the controller's).
        port_chaser, port_target: the docking ports (for the safe fallback's hold pose).
        plan: the approach phases.
        chaser: the controller's chaser mass properties (for the safe PD regulator).
        policy: the fallback policy.
        check_reachability: run the authority check in :meth:`reset`.
        scale_approach: in :meth:`reset` and at every APPROACH sample, scale the plan to the
            measured (or estimated) tumble (:func:`guidance.control.phases.plan_for_tumble`:
            hold, shorter hold or direct approach); ``given_plan`` keeps the one given.
    """

    measurement_size = MEASUREMENT_SIZE
    control_size = CONTROL_SIZE
    #: the NMPC class the controller wraps (a subclass flying another NMPC sets its own)
    nmpc_type: type = DockingNmpc

    def __init__(
        self,
        nmpc: DockingNmpc,
        port_chaser: DockingPort,
        port_target: DockingPort,
        plan: ApproachPlan | None = None,
        chaser: RigidBodyParams | None = None,
        policy: FallbackPolicy | None = None,
        check_reachability: bool = True,
        scale_approach: bool = True,
    ) -> None:
        if not isinstance(nmpc, self.nmpc_type):
            raise ModelParameterError(f"nmpc must be a DockingNmpc, got {type(nmpc).__name__}")
        self.nmpc = nmpc
        self.plan = plan if plan is not None else ApproachPlan()
        self.policy = policy if policy is not None else FallbackPolicy()
        self.given_plan = self.plan
        self.scale_approach = scale_approach
        self._plan_reported = False
        self.scheduler = self._scheduler(self.plan)
        standoff = (self.policy.safe_standoff_m if self.policy.safe_standoff_m is not None
                    else self.plan.hold_standoff_m)  # fmt: skip
        self.safe = PDRegulator(
            chaser if chaser is not None else nmpc.model.chaser,
            docking_hold_pose(port_chaser, port_target, standoff),
            self.policy.safe_gains, nmpc.model.mean_motion,
        )  # fmt: skip
        self.check = check_reachability
        self.base_weights = nmpc.config.weights
        #: flying with docking_weights (``None``: the NMPC's own weights, before the first
        #: choice)
        self._docking: bool | None = None
        self._pending: list[str] = []
        self._failures = 0
        self._safe_mode = False
        self._since_retry = 0
        self.last_solution: NmpcSolution | None = None
        #: Optional covariance-driven hold (:mod:`guidance.control.nav_hold`), updated at
        #: the start of every :meth:`step`; it sets the scheduler's ``hold_reason``.
        self.hold: CovarianceHold | None = None
        #: Optional source of the estimated target inertia [kg m^2] (3x3, target body;
        #: e.g. :meth:`guidance.navigation.estimator.NavigationEstimator.target_inertia_kgm2`),
        #: read in :meth:`reset` and at the start of every :meth:`step`: the NMPC predicts
        #: the tumble with it (:meth:`DockingNmpc.set_target_inertia`) instead of its
        #: model's.
        self.target_inertia: Callable[[], Arr] | None = None
        self._inertia_reported: Arr | None = None

    def _follow_inertia(self) -> list[str]:
        """Set the NMPC's prediction inertia from :attr:`target_inertia`; an event when its
        principal-moment ratios moved by 1 % or more since the last one reported."""
        if self.target_inertia is None:
            return []
        self.nmpc.set_target_inertia(self.target_inertia())
        J = np.diag(self.nmpc.target_inertia_kgm2)
        ratios = J[0:2] / J[2]
        last = self._inertia_reported
        if last is not None and np.all(np.abs(ratios / last - 1.0) < 0.01):
            return []
        self._inertia_reported = ratios
        return [f"tumble prediction: estimated target inertia ratios J1/J3 = {ratios[0]:.4g}, "
                f"J2/J3 = {ratios[1]:.4g}"]

    def _rescale(self, x: Arr) -> list[str]:
        """Scale the plan to the tumble measured in ``x`` (``plan_for_tumble``); in
        APPROACH the scheduler takes the new plan, keeping its phase. An event when the
        kind of plan changes (hold / direct) or its standoff by 0.5 m or more."""
        plan, why = plan_for_tumble(
            self.given_plan, self.nmpc.model,
            available_acceleration(self.nmpc.model, self.nmpc.actuators),
            x[MODEL_STATE["q_t"]], x[MODEL_STATE["Om_t"]], self.nmpc.constraints.keep_out)
        last = self.plan if self._plan_reported else None
        self.plan, self._plan_reported = plan, True
        self.scheduler.plan = plan
        if last is not None and last.direct == plan.direct and abs(
                last.hold_standoff_m - plan.hold_standoff_m) < 0.5:
            return []  # the same kind of plan, the standoff within 0.5 m: no event
        return [f"approach: {why}"]

    def _scheduler(self, plan: ApproachPlan) -> ApproachScheduler:
        cons = self.nmpc.constraints
        cone = cons.approach_cone
        return ApproachScheduler(plan, self.nmpc.model, self.nmpc.N, self.nmpc.sample_time_s,
                                 cons.keep_out, cone.half_angle_rad if cone is not None
                                 else None, truth_corridor(
                                     self.nmpc.config.corridor_half_angle_rad))  # fmt: skip

    # ------------------------------------------------------------------ construction
    @classmethod
    def for_plant(
        cls,
        plant: TruthPlant,
        port_chaser: DockingPort,
        port_target: DockingPort,
        actuators: ActuatorLimits,
        constraints: PathConstraints,
        config: NmpcConfig | None = None,
        plan: ApproachPlan | None = None,
        policy: FallbackPolicy | None = None,
    ) -> NmpcDockingController:
        """Build the NMPC on :func:`docking_model_for_plant` and wrap it."""
        model = docking_model_for_plant(plant, port_chaser, port_target)
        nmpc = DockingNmpc(model, actuators, constraints, config)
        return cls(nmpc, port_chaser, port_target, plan, model.chaser, policy)

    @property
    def sample_time(self) -> float:
        """The NMPC's sample period [s] (its prediction model's interval)."""
        return self.nmpc.sample_time_s

    @property
    def phase(self) -> DockingPhase:
        """Current approach phase."""
        return self.scheduler.phase

    # ------------------------------------------------------------------ contract
    def reset(self, t0: float, measurement: RelativeState) -> None:
        """Check the configuration, initialise the plan (cold solve) and prepare ``t0 + h``.

        Raises:
            InfeasibleConfigurationError: the authority check failed (see
                :meth:`DockingNmpc.check_reachability`).
            ModelParameterError: the first measurement is not finite.
        """
        if not measurement_is_finite(measurement):
            raise ModelParameterError("the first measurement has NaN/inf: cannot initialise")
        x = self._model_state(measurement)
        self._pending = []
        self._inertia_reported = None
        self._pending += self._follow_inertia()
        if self.scale_approach:  # the approach scaled to the measured tumble
            self.plan, self._plan_reported = self.given_plan, False
            self.scheduler = self._scheduler(self.plan)
            self._pending += self._rescale(x)
        if self.check:
            rep = self.nmpc.check_reachability(x, self.plan.hold_standoff_m)
            self._pending += [f"{SETUP_WARNING}{w}" for w in rep.warnings
                              if not (self.plan.direct and "cannot be held" in w)]
        self.scheduler.reset()
        self.nmpc.reset()
        self._select_weights(self.scheduler.goal(t0), x)
        self._failures = 0
        self._safe_mode = False
        self._since_retry = 0
        sol = self.nmpc.initialize(x, self.scheduler.goal(t0))
        self.last_solution = sol
        if not sol.success:
            self._pending.append(f"cold initialisation failed ({sol.message}); will retry")
            self._failures = self.policy.max_shifted_steps + 1
            self._safe_mode = True
        else:
            self._pending.append(
                f"NMPC initialised: {sol.iterations} IPOPT iterations, "
                f"{sol.solve_time_s * 1e3:.0f} ms; build {self.nmpc.build_time_s:.2f} s"
            )
        self._prepare_next(t0, x, sol)

    def _select_weights(self, goal: NmpcGoal, x: Arr) -> None:
        """The NMPC's weights for the sample whose goal is ``goal``: the base weights, or
        :func:`~guidance.control.phases.docking_weights` of them in FINAL once the goal
        standoff is below ``plan.docking_within_m`` (in a direct approach, the chaser
        port's distance along the port axis too: a chaser lagging the goal keeps its
        weights) (a call only when the choice changes)."""
        within = self.plan.docking_within_m
        docking = (self.scheduler.phase is DockingPhase.FINAL
                   and float(goal.standoff_m[0]) < within
                   and (not self.plan.direct or self.scheduler.port_distance_m < within))
        base = self.base_weights
        if docking == self._docking or not np.all(np.isfinite(x[TARGET_SLICE])):
            return
        self._docking = docking
        if not docking:
            self.nmpc.set_weights(base)
            return
        w, e = docking_weights(base, self.nmpc.N, self.nmpc.model,
                               available_acceleration(self.nmpc.model, self.nmpc.actuators),
                               x[MODEL_STATE["q_t"]], x[MODEL_STATE["Om_t"]],
                               self.plan.docking_bias_m)  # fmt: skip
        self.nmpc.set_weights(w)
        if w is not base:
            self._pending.append(
                f"docking weights: thrust weight {base.thrust:g} -> "
                f"{w.thrust:.3g} for the last {self.plan.docking_within_m:g} m (the "
                f"least-squares thrust term would hold the chaser about {100.0 * e:.2g} cm "
                f"short of the port; at most {100.0 * self.plan.docking_bias_m:g} cm)")

    def _prepare_next(self, t: float, x: Arr, sol: NmpcSolution | None) -> None:
        h = self.nmpc.sample_time_s
        self._select_weights(self.scheduler.goal(t + h), x)
        xt = None
        if np.all(np.isfinite(x[TARGET_SLICE])):  # the MEASURED target, propagated one sample
            xt = self.nmpc.predict_target(x[TARGET_SLICE])[1]
        elif sol is not None and np.all(np.isfinite(sol.XT[1])):
            xt = sol.XT[1]  # no measurement: the previous prediction
        if xt is None:
            return  # nothing to predict from: the next step prepares itself
        self.nmpc.prepare(self.scheduler.goal(t + h), xt)

    def step(self, t: float, measurement: RelativeState) -> ControlDecision:
        """The command for ``[t, t + h)`` (module docstring)."""
        events, self._pending = self._pending, []
        x = self._model_state(measurement)
        if not np.all(np.isfinite(x)):
            bad = "measurement has NaN/inf"
            return self._fallback(t, None, bad, events, None)
        phase_before = self.scheduler.phase
        plan_before = self.plan
        if self.hold is not None:
            events += self.hold.update(t)
            self.scheduler.hold_reason = self.hold.reason
        events += self._follow_inertia()
        if self.scale_approach and phase_before is DockingPhase.APPROACH:
            events += self._rescale(x)  # the tumble estimate may still be converging
        events += self.scheduler.update(t, x)
        if (self.scheduler.phase is not phase_before or self.plan is not plan_before) and (
                self.nmpc.has_plan):
            # the prepared sample used the old phase's goal: re-prepare without shifting
            self._select_weights(self.scheduler.goal(t), x)
            self.nmpc.prepare(self.scheduler.goal(t), x[TARGET_SLICE], shift=False)
        if self._safe_mode:
            self._since_retry += 1
            if self._since_retry < self.policy.retry_every:
                return self._fallback(t, x, "safe fallback active", events, None)
            self._since_retry = 0
            self.nmpc.reset()
            sol = self.nmpc.initialize(x, self.scheduler.goal(t))
            if not sol.success:
                return self._fallback(t, x, f"re-initialisation failed: {sol.message}", events,
                                      sol)  # fmt: skip
            events.append(f"NMPC re-initialised after the safe fallback ({sol.iterations} "
                          "iterations); NMPC in control again")  # fmt: skip
            self._safe_mode = False
            self._failures = 0
        elif not self.nmpc.has_plan:
            sol = self.nmpc.initialize(x, self.scheduler.goal(t))
        else:
            # a plan turned over within a sample is made consistent in the final approach
            # (NmpcConfig.rti_gap_tol), where the truth cone and corridor are at stake
            self.nmpc.refine_gaps = self.scheduler.phase is not DockingPhase.APPROACH
            sol = self.nmpc.feedback(x)
        self.last_solution = sol
        if not sol.success:
            return self._fallback(t, x, f"NMPC solve {sol.status.value}: {sol.message}", events,
                                  sol)  # fmt: skip
        if self._failures:
            events.append(f"NMPC solve succeeded again after {self._failures} failed samples")
        self._failures = 0
        status = ControlStatus.OK
        if sol.status is SolveStatus.MAX_ITER:
            status = ControlStatus.SUBOPTIMAL
        if sol.deadline_missed:
            events.append(f"deadline missed: solve {sol.solve_time_s * 1e3:.1f} ms > "
                          f"{self.nmpc.config.deadline * 1e3:.0f} ms")  # fmt: skip
        decision = self._decision(sol.u, status, sol, events)
        self._prepare_next(t, x, sol)
        return decision

    def _model_state(self, measurement: RelativeState) -> Arr:
        """The NMPC's measured state of a measurement (:func:`model_state`; its quaternions
        are canonical, the NMPC's feedback takes them in its plan's hemisphere)."""
        return model_state(measurement)

    def inject_failure(self, t: float, measurement: RelativeState, cause: str) -> ControlDecision:
        """The decision for ``[t, t + h)`` when this sample's solve is lost (an injected
        solver failure or deadline miss, ``guidance.sim.faults``): the same chain as a
        failed solve (shifted previous plan, then the safe PD hold), with ``cause`` logged.
        The approach phase is updated from a finite measurement as in :meth:`step`."""
        events, self._pending = self._pending, []
        x = self._model_state(measurement)
        if not np.all(np.isfinite(x)):
            return self._fallback(t, None, f"{cause}; measurement has NaN/inf", events, None)
        events += self.scheduler.update(t, x)
        return self._fallback(t, x, cause, events, None)

    def set_thruster_health(self, health: ThrusterHealth) -> list[str]:
        """Fly with the declared thruster health from the next sample: the NMPC's command
        bounds become the report's (within the design limits,
        :meth:`DockingNmpc.set_command_bounds`: a stuck axis is ``lower = upper``), which the
        safe PD hold clips with too. Returns the event to log."""
        d_lo, d_hi = self.nmpc.design_command_bounds
        lo, hi = health.bounds()
        lo = np.clip(lo, d_lo, d_hi)
        hi = np.clip(np.maximum(hi, lo), d_lo, d_hi)
        self.nmpc.set_command_bounds(lo, hi)
        return [f"NMPC command bounds: force {np.round(lo[:3], 3).tolist()} .. "
                f"{np.round(hi[:3], 3).tolist()} N, torque {np.round(lo[3:], 3).tolist()} .. "
                f"{np.round(hi[3:], 3).tolist()} N m"]

    # ------------------------------------------------------------------ helpers
    def _decision(
        self, u: Arr, status: ControlStatus, sol: NmpcSolution | None, events: list[str],
        extra: dict[str, Any] | None = None,
    ) -> ControlDecision:
        stats: dict[str, Any] = sol.stats() if sol is not None else {}
        stats["phase"] = float(list(DockingPhase).index(self.scheduler.phase))
        stats["consecutive_failures"] = float(self._failures)
        stats.update(extra or {})
        pred = None
        if sol is not None and sol.success:
            pred = np.hstack([sol.X[: self.nmpc.N], sol.U])
        return ControlDecision(np.asarray(u, dtype=float), status, stats, events, pred,
                               control_size=self.control_size)

    def _fallback(
        self, t: float, x: Arr | None, cause: str, events: list[str],
        sol: NmpcSolution | None,
    ) -> ControlDecision:
        self._failures += 1
        plan_ok = self.nmpc.has_plan and self._failures <= self.policy.max_shifted_steps and (
            not self._safe_mode)
        if plan_ok:
            plan = self.nmpc.plan
            U = plan[1] if plan is not None else np.zeros((1, self.control_size))
            u = self.nmpc.clip_command(U[0])
            events.append(f"{cause}; using the shifted previous plan (sample "
                          f"{self._failures} of {self.policy.max_shifted_steps}, plan age "
                          f"{self.nmpc.plan_age})")  # fmt: skip
            decision = self._decision(u, ControlStatus.FALLBACK_SHIFTED_PLAN, sol, events,
                                      {"fallback_plan_age": float(self.nmpc.plan_age)})
            # keep shifting the plan so the next sample uses (and warm-starts from) it
            if x is not None:
                self.nmpc.prepare(self.scheduler.goal(t + self.nmpc.sample_time_s),
                                  self.nmpc.predict_target(x[TARGET_SLICE])[1])  # fmt: skip
            else:
                XT = self.nmpc.plan_target
                if XT is not None:
                    self.nmpc.prepare(self.scheduler.goal(t + self.nmpc.sample_time_s), XT[1])
            return decision
        if not self._safe_mode:
            self._safe_mode = True
            self._since_retry = 0
            events.append(f"{cause}; shifted plan exhausted: SAFE FALLBACK (PD hold at "
                          f"{np.round(self.safe.hold.position_m, 2).tolist()} m, target "
                          "body)")  # fmt: skip
        elif cause != "safe fallback active":
            events.append(cause)
        if x is None:
            events.append("no usable measurement: zero command (free drift)")
            return self._decision(np.zeros(self.control_size), ControlStatus.FALLBACK_SAFE, None,
                                  events)  # fmt: skip
        m = _measurement_of(t, x)
        pd = self.safe.step(t, m)
        u = np.clip(np.asarray(pd.u_body, dtype=float), *self.nmpc.command_bounds)
        if not np.all(np.isfinite(u)):
            u = np.zeros(self.control_size)
            events.append("safe PD command not finite: zero command (free drift)")
        return self._decision(u, ControlStatus.FALLBACK_SAFE, None, events,
                              {k: float(v) for k, v in pd.stats.items()})


def _measurement_of(t: float, x: Arr) -> RelativeState:
    """The inverse of :func:`model_state` (a measurement at ``t`` [s])."""
    return RelativeState(float(t), **{field: x[MODEL_STATE[name]]
                                      for name, field in _MEASURED.items()})  # fmt: skip

