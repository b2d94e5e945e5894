"""The docking closed loop: a controller against the truth plant, guarded and logged.

:func:`run_closed_loop` feeds :class:`TruthPlantAdapter` (the truth plant of
:mod:`guidance.plant` as a :class:`~guidance.sim.protocol.SampledPlant`) and the docking
monitors to :class:`~guidance.sim.runner.ClosedLoopRun`. At each sample ``t_k = t_0 + k dt``
(``k = 0, 1, ...``) the run

1. evaluates the TRUE docking errors and checks termination on the truth: docked (every
   :class:`~guidance.sim.success.DockingSuccessCriteria` limit held for the dwell
   time), safety abort (:class:`~guidance.sim.safety.SafetyMonitor`), timed out
   (``t_k >= t_final``);
2. measures (``plant.measure(rng)``, noisy; the injected faults of :attr:`PlantInputs.faults`
   (:mod:`guidance.sim.faults`: dropouts, frozen values, bias jumps) and then
   :attr:`PlantInputs.measurement_hook` may alter it);
3. calls the controller behind the runner's guard (NaN/inf measurements and commands,
   exceptions and non-decisions never reach the plant; the fallback controller's command,
   else zero = free drift, is applied and the cause logged);
4. applies the command with ``plant.step(u, dt)`` (zero-order hold; the plant's actuator
   model saturates it) and logs the row (``guidance.sim.log`` :data:`COLUMNS`).

Delta-v is ``sum_k |phi_applied,k| dt / m`` with the TRUE chaser mass (the force that
actually acted, after saturation and misalignment).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import DimensionError, ModelParameterError
from dynamics.hints import Arr
from dynamics.validation import as_vector
from guidance.control.base import (
    CONTROL_SIZE,
    MEASUREMENT_FIELDS,
    MEASUREMENT_SIZE,
    Controller,
    measurement_vector,
)
from guidance.navigation.estimator import NavigationEstimator
from guidance.plant.ports import DockingErrors, DockingPort
from guidance.plant.state import PlantState, RelativeState
from guidance.plant.truth import TruthPlant
from guidance.sim.faults import FaultInjectingController, FaultLog, FaultPlan, MeasurementFaults
from guidance.sim.log import COLUMNS, ClosedLoopLog, group_slices
from guidance.sim.options import GuardOptions, RecordOptions
from guidance.sim.protocol import EventSink, Monitor, Sample, Verdict
from guidance.sim.runner import ClosedLoopRun
from guidance.sim.safety import SafetyMonitor
from guidance.sim.schedule import Schedule, resolve_sample_time
from guidance.sim.status import GuardCause, TerminationStatus, code_of
from guidance.sim.success import DockingSuccessCriteria, SuccessEvaluation, SuccessMonitor

__all__ = [
    "PLANT_STATE_SIZE",
    "ClosedLoopResult",
    "DockingChecks",
    "DockingTruth",
    "PlantInputs",
    "SafetyCheck",
    "SuccessCheck",
    "TruthPlantAdapter",
    "run_closed_loop",
]


#: Size of the truth plant's state vector (``guidance.plant.truth``).
PLANT_STATE_SIZE = 26

_S = group_slices()
_NCOL = len(COLUMNS)


# ----------------------------------------------------------------------- options
@dataclass(frozen=True, eq=False)
class DockingChecks:
    """What the docking loop checks on the truth at every sample.

    Attributes:
        ports: ``(chaser port, target port)`` for the docking errors (logged when given).
        success_criteria: docking capture envelope (needs ``ports``); ``None``: never docks.
        safety: safety monitor on the truth (``None``: no safety checks).
    """

    ports: tuple[DockingPort, DockingPort] | None = None
    success_criteria: DockingSuccessCriteria | None = None
    safety: SafetyMonitor | None = None

    def __post_init__(self) -> None:
        if self.success_criteria is not None:
            if not isinstance(self.success_criteria, DockingSuccessCriteria):
                raise ModelParameterError(
                    f"success_criteria must be DockingSuccessCriteria, got "
                    f"{type(self.success_criteria).__name__}"
                )
            if self.ports is None:
                raise ModelParameterError(
                    "success_criteria need ports=(chaser_port, target_port) to evaluate the "
                    "docking errors"
                )
        if self.ports is not None and (
            len(self.ports) != 2 or not all(isinstance(p, DockingPort) for p in self.ports)
        ):
            raise ModelParameterError("ports must be (chaser DockingPort, target DockingPort)")
        if self.safety is not None and not isinstance(self.safety, SafetyMonitor):
            raise ModelParameterError(
                f"safety must be a SafetyMonitor, got {type(self.safety).__name__}"
            )


@dataclass(frozen=True, eq=False)
class PlantInputs:
    """What acts on the truth plant besides the command.

    Attributes:
        rng: generator for the measurement noise (``None``: the plant's own, seeded).
        measurement_hook: ``(k, measurement) -> measurement`` applied after the sensor
            model (test hook: sensor dropouts, delays).
        disturbance: ``t -> [phi_d, tau_d] chaser, [phi_d0, tau_d0] target`` (12, body
            frames, N and N m), held over each step.
        navigation: the navigation layer
            (:class:`~guidance.navigation.estimator.NavigationEstimator`): when given, its
            sensors replace the plant's sensor model, ``measurement_hook`` acts on their
            outputs, and the controller is fed the estimate (``None``: the measurement).
        faults: injected sensor and decision faults (:mod:`guidance.sim.faults`), each
            logged as a ``fault`` event; the actuator faults act through the plant's
            :class:`~guidance.plant.ActuatorModel` (its ``faults``), which the run logs too.
    """

    rng: np.random.Generator | None = None
    measurement_hook: Callable[[int, RelativeState], RelativeState] | None = None
    disturbance: Callable[[float], ArrayLike] | None = None
    navigation: NavigationEstimator | None = None
    faults: FaultPlan | None = None

    def __post_init__(self) -> None:
        if self.faults is not None and not isinstance(self.faults, FaultPlan):
            raise ModelParameterError(
                f"PlantInputs.faults must be a FaultPlan, got {type(self.faults).__name__}"
            )


# ----------------------------------------------------------------------- result
@dataclass(frozen=True, eq=False)
class ClosedLoopResult:
    """Outcome of :func:`run_closed_loop`.

    Attributes:
        status: how the run ended.
        reason: why, in words (with the numbers).
        t_start, t_end: plant times of the first and last sample [s].
        steps: commands applied (plant steps).
        sample_time: ``dt`` [s].
        final_state: TRUE plant state at ``t_end``.
        final_errors: TRUE docking errors at ``t_end`` (``None`` without ports).
        final_evaluation: success criteria at ``t_end`` (``None`` without criteria).
        delta_v_m_s: ``sum |phi_applied| dt / m_true`` [m/s].
        timing: ``{name: {count, median, p95, max, mean}}`` [s] of ``controller`` (loop
            wall time of the controller calls), ``controller_reported`` (the decisions'
            ``solve_time_s`` stat), ``plant``, ``loop_overhead`` (guard, checks,
            bookkeeping per step, excluding controller, plant and the log write) and
            ``log_write``; plus ``wall_total`` ``{"total": s}``.
        fallbacks: counts by ``guard``, command ``source`` and ``controller_status``.
        log: the whole log in memory.
        log_path: the run directory, if one was written.
    """

    status: TerminationStatus
    reason: str
    t_start: float
    t_end: float
    steps: int
    sample_time: float
    final_state: PlantState
    final_errors: DockingErrors | None
    final_evaluation: SuccessEvaluation | None
    delta_v_m_s: float
    timing: Mapping[str, Mapping[str, float]]
    fallbacks: Mapping[str, Mapping[str, int]]
    log: ClosedLoopLog
    log_path: Path | None

    @property
    def success(self) -> bool:
        """True when the run ended docked."""
        return self.status is TerminationStatus.DOCKED


def _dock_vector(e: DockingErrors | None) -> Arr:
    if e is None:
        return np.full(20, np.nan)
    return np.concatenate([
        e.position_lvlh_m, e.position_target_m, e.velocity_lvlh_m_s, e.velocity_target_m_s,
        e.angular_rate_target_rad_s,
        [e.axis_misalignment_rad, e.roll_error_rad, e.position_error_m, e.relative_speed_m_s,
         e.angular_rate_rad_s],
    ])


def _errors_dict(e: DockingErrors | None) -> dict[str, Any] | None:
    if e is None:
        return None
    return {
        "position_error_m": e.position_error_m,
        "relative_speed_m_s": e.relative_speed_m_s,
        "axis_misalignment_rad": float(e.axis_misalignment_rad),
        "roll_error_rad": float(e.roll_error_rad),
        "angular_rate_rad_s": e.angular_rate_rad_s,
        "position_lvlh_m": e.position_lvlh_m,
        "position_target_m": e.position_target_m,
        "velocity_target_m_s": e.velocity_target_m_s,
        "angular_rate_target_rad_s": e.angular_rate_target_rad_s,
    }


class DockingTruth(NamedTuple):
    """The truth at one sample.

    Attributes:
        x: plant state (26, ``guidance.plant.truth`` layout).
        relative: true relative state (target LVLH).
        errors: true port errors (``None`` without ports).
    """

    x: Arr
    relative: RelativeState
    errors: DockingErrors | None


# ----------------------------------------------------------------------- monitors
class SuccessCheck:
    """The docking success criteria as a :class:`~guidance.sim.protocol.Monitor`: DOCKED once
    every limit held for the dwell time; logs ``criteria_met`` / ``criteria_lost``."""

    def __init__(self, criteria: DockingSuccessCriteria) -> None:
        self.monitor = SuccessMonitor(criteria)
        self.evaluation: SuccessEvaluation | None = None

    def check(self, k: int, t: float, truth: Any, events: EventSink) -> Verdict | None:
        """Update the dwell with the true port errors at ``t`` [s]."""
        errors = truth.errors
        if errors is None:
            return None
        mon = self.monitor
        met_before = mon.met_since is not None
        self.evaluation, docked = mon.update(t, errors)
        if mon.met_since is not None and not met_before:
            events(k, t, "criteria_met", "every success criterion holds; "
                   f"dwell {mon.criteria.dwell_time_s:g} s")
        elif met_before and mon.met_since is None:
            events(k, t, "criteria_lost",
                   f"criteria no longer hold: {list(self.evaluation.failing)}")
        if docked:
            return Verdict(TerminationStatus.DOCKED,
                           f"docked at t = {t:g} s: every criterion held for "
                           f"{t - (mon.met_since or t):g} s")
        return None


class SafetyCheck:
    """The truth safety monitor as a :class:`~guidance.sim.protocol.Monitor`: SAFETY_ABORT at
    the first violation."""

    def __init__(self, safety: SafetyMonitor) -> None:
        self.safety = safety

    def check(self, k: int, t: float, truth: Any, events: EventSink) -> Verdict | None:
        """Check the true relative state at ``t`` [s]."""
        viol = self.safety.check(truth.relative)
        if viol is None:
            return None
        return Verdict(TerminationStatus.SAFETY_ABORT,
                       f"safety ({viol.kind}) at t = {t:g} s: {viol.message}")


# ----------------------------------------------------------------------- the plant
class TruthPlantAdapter:
    """The truth plant as a :class:`~guidance.sim.protocol.SampledPlant`: measurement a
    :class:`RelativeState` (:data:`~guidance.control.base.MEASUREMENT_FIELDS`), command
    ``[phi_c (3) N, tau_c (3) N m]`` chaser body frame, log rows of :data:`COLUMNS`.

    Args:
        plant: the truth plant, at its initial state (advanced in place).
        inputs: noise generator, measurement hook, disturbance.
        checks: ports, success criteria and safety monitor.

    Raises:
        ModelParameterError: not a ``TruthPlant``.
        DimensionError: a plant state or measurement of an unexpected size.
    """

    timeout_note = " without docking"
    log_columns = COLUMNS
    control_size = CONTROL_SIZE

    def __init__(self, plant: TruthPlant, inputs: PlantInputs | None = None,
                 checks: DockingChecks | None = None) -> None:
        if not isinstance(plant, TruthPlant):
            raise ModelParameterError(f"plant must be a TruthPlant, got {type(plant).__name__}")
        x0 = np.asarray(plant.state.x)
        if x0.size != PLANT_STATE_SIZE:
            raise DimensionError(
                f"plant state has {x0.size} entries, the loop logs {PLANT_STATE_SIZE} "
                "(guidance.plant.truth layout)"
            )
        self.plant = plant
        self.inputs = PlantInputs() if inputs is None else inputs
        self.checks = DockingChecks() if checks is None else checks
        for name, obj, cls in (("inputs", self.inputs, PlantInputs),
                               ("checks", self.checks, DockingChecks)):
            if not isinstance(obj, cls):
                raise ModelParameterError(
                    f"{name} must be {cls.__name__}, got {type(obj).__name__}"
                )
        self.success = (SuccessCheck(self.checks.success_criteria)
                        if self.checks.success_criteria is not None else None)
        self.mass_true_kg = float(plant.config.chaser.mass_kg)
        self.delta_v_m_s = 0.0
        self.errors: DockingErrors | None = None
        plan = self.inputs.faults if self.inputs.faults is not None else FaultPlan()
        #: every fault of the run (the actuator faults are the plant's)
        self.faults = FaultPlan(plan.dropout, plan.frozen, plan.bias, plan.solver_failure,
                                plan.deadline_miss, plant.config.actuators.faults,
                                plan.detection_latency_s, plan.fault_hold)
        self._measurement_faults = (MeasurementFaults(plan) if plan.has_measurement_faults
                                    else None)  # fmt: skip

    # -- the protocol
    @property
    def t(self) -> float:
        """Plant clock [s]."""
        return float(self.plant.t)

    @property
    def measurement_size(self) -> int:
        """:data:`~guidance.control.base.MEASUREMENT_SIZE`."""
        return MEASUREMENT_SIZE

    def monitors(self) -> tuple[Monitor, ...]:
        """The fault log (when there are faults), then the success and safety checks."""
        out: list[Monitor] = []
        if not self.faults.empty:
            out.append(FaultLog(self.faults))
        if self.success is not None:
            out.append(self.success)
        if self.checks.safety is not None:
            out.append(SafetyCheck(self.checks.safety))
        return tuple(out)

    def prepare(self, schedule: Schedule) -> None:
        """A sample time the actuators cannot realise fails now, not mid-run; the
        integrator is built once, outside the timed loop."""
        dt = float(schedule.sample_time or schedule.max_interval)
        self.plant.config.actuators.apply(np.zeros(CONTROL_SIZE), dt)
        self.plant.integrator(dt)

    def truth(self) -> DockingTruth:
        """State, relative state and port errors at the current time."""
        rel = self.plant.relative_state()
        ports = self.checks.ports
        if ports is not None:
            self.errors = self.plant.docking_errors(*ports)
        return DockingTruth(np.asarray(self.plant.state.x), rel, self.errors)

    def measure(self, k: int) -> RelativeState:
        """The sensor model's measurement, then the injected faults, then the hook; with
        navigation, the navigation sensors' outputs, the injected faults, the hook, then the
        estimator's estimate."""
        nav = self.inputs.navigation
        if nav is not None:
            truth = self.plant.relative_state()
            raw = nav.measure(k, truth)
            if self._measurement_faults is not None:
                raw = self._measurement_faults(k, raw)
            hook = self.inputs.measurement_hook
            return nav.estimate(k, hook(k, raw) if hook is not None else raw, truth)
        m = self.plant.measure(self.inputs.rng)
        if k == 0:
            size = measurement_vector(m).size
            if size != MEASUREMENT_SIZE:
                raise DimensionError(f"plant measurement has {size} entries, expected "
                                     f"{MEASUREMENT_SIZE}")
        if self._measurement_faults is not None:
            m = self._measurement_faults(k, m)
        hook = self.inputs.measurement_hook
        return hook(k, m) if hook is not None else m

    def nonfinite_fields(self, measurement: Any) -> list[str]:
        """Fields of the :class:`RelativeState` with NaN/inf (``t`` for its time)."""
        m = measurement
        bad = [name for name, _ in MEASUREMENT_FIELDS
               if not np.all(np.isfinite(np.asarray(getattr(m, name), dtype=float)))]
        if not bad and not np.isfinite(float(m.t)):
            bad = ["t"]
        return bad

    def apply(self, command: Arr, dt: float) -> Any:
        """``plant.step(u, dt, disturbance(t))``; adds the delta-v of the applied force."""
        dist = self.inputs.disturbance
        p = None if dist is None else as_vector(dist(self.t), 12, "disturbance(t)")
        new = self.plant.step(command, dt, p)
        out = new.applied
        if self.inputs.navigation is not None:
            self.inputs.navigation.record_command(
                out.u_limited if out is not None else np.asarray(command, dtype=float))
        if out is not None:
            self.delta_v_m_s += float(np.linalg.norm(out.u_applied[0:3])) * dt / self.mass_true_kg
        return out

    def log_row(self, sample: Sample) -> Arr:
        """A row of :data:`COLUMNS` (``guidance.sim.log``)."""
        s = sample
        tr: DockingTruth = s.truth
        row = np.full(_NCOL, np.nan)
        row[_S["k"]] = s.k
        row[_S["t_s"]] = s.t
        row[_S["x_truth"]] = tr.x
        row[_S["rel_truth"]] = measurement_vector(tr.relative)
        if s.measurement is not None:
            row[_S["meas"]] = measurement_vector(s.measurement)
        ev = self.success.evaluation if self.success is not None else None
        row[_S["dock"]] = _dock_vector(tr.errors)
        row[_S["criteria_met"]] = float(ev.all_met) if ev else np.nan
        row[_S["time_plant_s"]] = s.time_plant_s
        row[_S["controller_status"]] = -1
        row[_S["guard"]] = code_of(GuardCause.NONE)
        row[_S["source"]] = -1
        g = s.call
        if g is not None:
            row[_S["u_controller"]] = g.u_controller
            row[_S["time_controller_s"]] = s.time_controller_s
            if g.decision is not None:
                row[_S["controller_status"]] = code_of(g.decision.status)
        if s.command is None or s.source is None or g is None:
            return row  # the final row: nothing applied
        row[_S["u_command"]] = s.command
        out = s.outcome
        if out is not None:
            row[_S["u_limited"]] = out.u_limited
            row[_S["u_applied"]] = out.u_applied
            row[_S["saturated"]] = out.saturated
            row[_S["min_impulse"]] = out.min_impulse
        row[_S["guard"]] = code_of(g.cause)
        row[_S["source"]] = code_of(s.source)
        row[_S["time_loop_s"]] = s.time_loop_s
        return row

    def progress_range(self) -> float:
        """True distance between the centres of mass [m]."""
        return float(np.linalg.norm(self.plant.relative_state().rho))

    def header(self) -> dict[str, Any]:
        """The true chaser mass and the command/measurement layouts."""
        return {
            "chaser_mass_true_kg": self.mass_true_kg,
            "measurement_layout": "rho, rho_dot, q_chaser_to_lvlh, q_target_to_lvlh, "
                                  "Om_chaser, Om_target",
            "control_layout": "[phi_c (3) N, tau_c (3) N m] in the chaser body frame",
        }

    def manifest(self, final: bool) -> dict[str, Any]:
        """Delta-v, final errors and criteria, the checks."""
        ev = self.success.evaluation if self.success is not None else None
        return {
            "delta_v_m_s": self.delta_v_m_s,
            "chaser_mass_true_kg": self.mass_true_kg,
            "final_errors": _errors_dict(self.errors) if final else None,
            "final_criteria": ev.as_dict() if (final and ev) else None,
            "success_criteria": self.checks.success_criteria,
            "safety": self.checks.safety,
            "ports": self.checks.ports,
        }


# ----------------------------------------------------------------------- the run
def run_closed_loop(
    plant: TruthPlant,
    controller: Controller,
    t_final: float,
    sample_time: float | None = None,
    *,
    checks: DockingChecks | None = None,
    guard: GuardOptions | None = None,
    record: RecordOptions | None = None,
    inputs: PlantInputs | None = None,
    adapter_type: Callable[..., TruthPlantAdapter] | None = None,
) -> ClosedLoopResult:
    """Run ``controller`` against the truth ``plant`` until docked, aborted or ``t_final``.

    Args:
        plant: the truth plant, at its initial state (advanced in place).
        controller: the controller (``guidance.control.base`` contract).
        t_final: final plant time [s] (> the plant's current time); the last command is
            applied at the last sample before it, so the run ends at
            ``t_0 + ceil((t_final - t_0) / dt) dt``.
        sample_time: ``dt`` [s]; ``None`` takes ``controller.sample_time``; both given must
            agree.
        checks: ports, success criteria, safety monitor (:class:`DockingChecks`).
        guard: fallback controller, dropout forwarding
            (:class:`~guidance.sim.options.GuardOptions`).
        record: log directory, log cadence, progress, manifest metadata
            (:class:`~guidance.sim.options.RecordOptions`; progress lines by default).
        inputs: noise generator, measurement hook, disturbance, injected faults
            (:class:`PlantInputs`; with solver-failure or deadline-miss windows the
            controller is wrapped in :class:`~guidance.sim.faults.FaultInjectingController`).
        adapter_type: the plant adapter's class, called ``(plant, inputs, checks)``
            (default :class:`TruthPlantAdapter`; a VSCMG chaser commanded at its units:
            :class:`~guidance.sim.vscmg_unit_loop.UnitCommandAdapter`).

    Raises:
        ModelParameterError: ``t_final`` or ``sample_time`` not finite and > 0, ``t_final``
            not after the plant's time, inconsistent sample times, a controller that does
            not follow the contract, criteria without ports, a sample time the actuators
            cannot realise.
        DimensionError: the controller's ``measurement_size``/``control_size`` disagree
            with the plant's.
        SolverError: the plant's integrator failed (the log and manifest are kept).
    """
    adapter = (adapter_type or TruthPlantAdapter)(plant, inputs, checks)
    t_start = float(plant.t)
    Schedule.check_final(t_start, t_final)
    dt = resolve_sample_time(controller, sample_time)
    if adapter.faults.has_decision_faults:
        controller = FaultInjectingController(controller, adapter.faults)
    run = ClosedLoopRun(adapter, controller, Schedule.uniform(t_start, t_final, dt),
                        monitors=adapter.monitors(), guard=guard, record=record)
    out = run.run()
    return ClosedLoopResult(
        status=out.status,
        reason=out.reason,
        t_start=out.t_start,
        t_end=out.t_end,
        steps=out.steps,
        sample_time=dt,
        final_state=plant.state,
        final_errors=adapter.errors,
        final_evaluation=adapter.success.evaluation if adapter.success is not None else None,
        delta_v_m_s=adapter.delta_v_m_s,
        timing=out.timing,
        fallbacks=out.fallbacks,
        log=out.log,
        log_path=out.log_path,
    )

