"""Sampled closed loop: a controller against the truth plant, guarded and logged.

At each sample ``t_k = t_0 + k dt`` (``k = 0, 1, ...``) :func:`run_closed_loop`

1. evaluates the TRUE docking errors and checks termination on the truth: docked (every
   :class:`~guidance.sim.success.DockingSuccessCriteria` limit held for the dwell
   time), safety abort (:class:`~guidance.sim.safety.SafetyMonitor`), timed out
   (``t_k >= t_final``);
2. measures (``plant.measure(rng)``, noisy; ``measurement_hook`` may alter it, e.g. a
   sensor dropout);
3. calls the controller (timed), behind a GUARD: a measurement with NaN/inf is not given
   to it (unless ``forward_nonfinite_measurements``), and an exception, a value that is
   not a ``ControlDecision`` or a command with NaN/inf never reaches the plant. The loop
   substitutes the ``fallback`` controller's command (same guard), else zero command
   (free drift), and logs an event with the cause. A decision with
   ``ControlStatus.ABORT`` ends the run (not applied);
4. applies the command with ``plant.step(u, dt)`` (zero-order hold; the plant's actuator
   model saturates it) and logs the row (``guidance.sim.log``).

Delta-v is ``sum_k |phi_applied,k| dt / m`` with the TRUE chaser mass (the force that
actually acted, after saturation and misalignment). The run directory's manifest is
written at the start (``running``), at the end and on any exception or
``KeyboardInterrupt`` (then re-raised), with the final snapshot.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
import traceback
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import DimensionError, ModelParameterError
from dynamics.hints import Arr
from dynamics.validation import as_vector, check_positive
from guidance.control.base import (
    CONTROL_SIZE,
    MEASUREMENT_SIZE,
    ControlDecision,
    Controller,
    ControlStatus,
    measurement_is_finite,
    measurement_vector,
)
from guidance.plant.ports import DockingErrors, DockingPort
from guidance.plant.state import PlantState, RelativeState
from guidance.plant.truth import TruthPlant
from guidance.sim.log import (
    COLUMNS,
    FILES,
    ClosedLoopLog,
    LogOptions,
    RunLogger,
    group_slices,
    summary_stats,
)
from guidance.sim.progress import LineProgress, ProgressInfo, ProgressReporter
from guidance.sim.safety import SafetyMonitor
from guidance.sim.status import CommandSource, GuardCause, TerminationStatus, code_of, code_table
from guidance.sim.success import DockingSuccessCriteria, SuccessEvaluation, SuccessMonitor

__all__ = ["PLANT_STATE_SIZE", "ClosedLoopResult", "run_closed_loop"]


#: Size of the truth plant's state vector (``guidance.plant.truth``).
PLANT_STATE_SIZE = 26

_S = group_slices()
_NCOL = len(COLUMNS)
_ZERO = np.zeros(CONTROL_SIZE)
_ZERO.setflags(write=False)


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


def _resolve_sample_time(controller: Any, sample_time: float | None) -> float:
    cs = getattr(controller, "sample_time", None)
    if sample_time is None:
        if cs is None:
            raise ModelParameterError(
                f"{type(controller).__name__}.sample_time is None (any rate): give "
                "run_closed_loop(..., sample_time=dt) in seconds"
            )
        return check_positive(cs, f"{type(controller).__name__}.sample_time", "s")
    dt = check_positive(sample_time, "sample_time", "s")
    if cs is not None:
        cs = check_positive(cs, f"{type(controller).__name__}.sample_time", "s")
        if abs(cs - dt) > 1e-12 * max(cs, dt):
            raise ModelParameterError(
                f"sample_time = {dt:g} s differs from {type(controller).__name__}.sample_time "
                f"= {cs:g} s, the period its model was designed for; pass sample_time=None "
                "or the controller's period"
            )
    return dt


def _check_controller(ctrl: Any, name: str, meas_size: int) -> None:
    if not isinstance(ctrl, Controller):
        raise ModelParameterError(
            f"{name} ({type(ctrl).__name__}) is not a Controller: it needs sample_time, "
            "reset(t0, measurement) and step(t, measurement) -> ControlDecision "
            "(guidance.control.base)"
        )
    ms = getattr(ctrl, "measurement_size", None)
    if ms is not None and int(ms) != meas_size:
        raise DimensionError(
            f"{name} ({type(ctrl).__name__}) expects a measurement of size {int(ms)} but the "
            f"plant measures {meas_size} entries (measurement_vector layout: rho, rho_dot, "
            "q_chaser_to_lvlh, q_target_to_lvlh, Om_chaser, Om_target); adapt the controller "
            "or the plant"
        )
    cs = getattr(ctrl, "control_size", None)
    if cs is not None and int(cs) != CONTROL_SIZE:
        raise DimensionError(
            f"{name} ({type(ctrl).__name__}) commands {int(cs)} entries; the plant takes "
            f"{CONTROL_SIZE} [phi_c (3) N, tau_c (3) N m] in the chaser body frame"
        )


def _traceback(exc: BaseException, frames: int = 6) -> str:
    """The last ``frames`` frames of ``exc``'s traceback, formatted."""
    return "".join(traceback.format_exception(type(exc), exc, exc.__traceback__,
                                              limit=-frames))


def _run_all(*actions: Callable[[], Any]) -> None:
    """Run every action even if one raises; re-raise the first exception at the end."""
    first: BaseException | None = None
    for action in actions:
        try:
            action()
        except BaseException as exc:  # collected, re-raised below
            if first is None:
                first = exc
    if first is not None:
        raise first


class _Guarded:
    """Result of one guarded controller call."""

    __slots__ = ("decision", "u_controller", "cause", "message", "detail", "elapsed")

    def __init__(self) -> None:
        self.decision: ControlDecision | None = None
        self.u_controller: Arr = np.full(CONTROL_SIZE, np.nan)
        self.cause = GuardCause.NONE
        self.message = ""
        self.detail = ""
        self.elapsed = 0.0


def _call(ctrl: Controller, t: float, m: RelativeState, meas_ok: bool,
          forward_nonfinite: bool) -> _Guarded:
    g = _Guarded()
    if not meas_ok and not forward_nonfinite:
        g.cause = GuardCause.MEASUREMENT_NONFINITE
        bad = [name for name, v in zip(("rho", "rho_dot", "q_chaser_to_lvlh",
                                        "q_target_to_lvlh", "Om_chaser", "Om_target"),
                                       m[1:], strict=True)
               if not np.all(np.isfinite(v))]
        g.message = f"measurement has NaN/inf in {bad}; controller not called"
        return g
    t0 = time.perf_counter()
    try:
        d = ctrl.step(t, m)
    except Exception as exc:  # the guard: no controller failure reaches the plant
        g.elapsed = time.perf_counter() - t0
        g.cause = GuardCause.CONTROLLER_EXCEPTION
        g.message = f"{type(exc).__name__}: {exc}"
        g.detail = _traceback(exc)
        return g
    g.elapsed = time.perf_counter() - t0
    if not isinstance(d, ControlDecision):
        g.cause = GuardCause.INVALID_DECISION
        g.message = f"step returned a {type(d).__name__}, not a ControlDecision"
        return g
    g.decision = d
    g.u_controller = np.array(d.u_body, dtype=float)
    if d.status is not ControlStatus.ABORT and not d.is_finite:
        g.cause = GuardCause.COMMAND_NONFINITE
        g.message = f"u_body = {np.array2string(g.u_controller, precision=6)} has NaN/inf"
    return g


def run_closed_loop(
    plant: TruthPlant,
    controller: Controller,
    t_final: float,
    sample_time: float | None = None,
    success_criteria: DockingSuccessCriteria | None = None,
    ports: tuple[DockingPort, DockingPort] | None = None,
    log_path: str | os.PathLike[str] | None = None,
    progress: bool | ProgressReporter = True,
    rng: np.random.Generator | None = None,
    *,
    safety: SafetyMonitor | None = None,
    fallback: Controller | None = None,
    forward_nonfinite_measurements: bool = False,
    measurement_hook: Callable[[int, RelativeState], RelativeState] | None = None,
    disturbance: Callable[[float], ArrayLike] | None = None,
    log_options: LogOptions | None = None,
    metadata: Mapping[str, Any] | None = None,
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
        success_criteria: docking capture envelope (needs ``ports``); ``None``: never docks.
        ports: ``(chaser port, target port)`` for the docking errors (logged when given).
        log_path: run directory for the incremental log (``None``: memory only).
        progress: ``True`` prints progress lines to stderr (:class:`LineProgress`), ``False``
            nothing, or a ``ProgressReporter``.
        rng: generator for the measurement noise (``None``: the plant's own, seeded).
        safety: safety monitor on the truth (``None``: no safety checks).
        fallback: controller used when the guard rejects the controller's output (its own
            output is guarded too; then zero command). It is reset with the controller and
            called only when needed, so it should be memoryless (e.g. a hold
            :class:`~guidance.control.base.PDRegulator`).
        forward_nonfinite_measurements: give a measurement with NaN/inf to the controller
            anyway (for controllers that handle dropouts, e.g. by propagating a plan).
        measurement_hook: ``(k, measurement) -> measurement`` applied after the sensor
            model (test hook: sensor dropouts, delays).
        disturbance: ``t -> [phi_d, tau_d] chaser, [phi_d0, tau_d0] target`` (12, body
            frames, N and N m), held over each step.
        log_options: snapshot cadence (``LogOptions``).
        metadata: extra JSON-able content for the manifest (e.g. the scenario).

    Raises:
        ModelParameterError: ``t_final`` or ``sample_time`` not finite and > 0, ``t_final``
            not after the plant's time, inconsistent sample times, a controller that does
            not follow the contract, criteria without ports, a sample time the actuators
            cannot realise.
        DimensionError: the controller's ``measurement_size``/``control_size`` disagree
            with the plant's.
        SolverError: the plant's integrator failed (the log and manifest are kept).
    """
    # ---------------------------------------------------------------- validation
    if not isinstance(plant, TruthPlant):
        raise ModelParameterError(f"plant must be a TruthPlant, got {type(plant).__name__}")
    x0 = np.asarray(plant.state.x)
    if x0.size != PLANT_STATE_SIZE:
        raise DimensionError(
            f"plant state has {x0.size} entries, the loop logs {PLANT_STATE_SIZE} "
            "(guidance.plant.truth layout)"
        )
    t_final = check_positive(t_final, "t_final", "s")
    t_start = float(plant.t)
    if t_final <= t_start:
        raise ModelParameterError(
            f"t_final = {t_final:g} s is not after the plant's time {t_start:g} s; t_final is "
            "the final plant time (not a duration from now)"
        )
    dt = _resolve_sample_time(controller, sample_time)
    if success_criteria is not None:
        if not isinstance(success_criteria, DockingSuccessCriteria):
            raise ModelParameterError(
                f"success_criteria must be DockingSuccessCriteria, got "
                f"{type(success_criteria).__name__}"
            )
        if ports is None:
            raise ModelParameterError(
                "success_criteria need ports=(chaser_port, target_port) to evaluate the "
                "docking errors"
            )
    if ports is not None and (
        len(ports) != 2 or not all(isinstance(p, DockingPort) for p in ports)
    ):
        raise ModelParameterError("ports must be (chaser DockingPort, target DockingPort)")
    if safety is not None and not isinstance(safety, SafetyMonitor):
        raise ModelParameterError(f"safety must be a SafetyMonitor, got {type(safety).__name__}")
    n_steps = max(1, math.ceil((t_final - t_start) / dt - 1e-9))
    # a sample time the actuator cannot realise fails now, not mid-run
    plant.config.actuators.apply(_ZERO, dt)
    plant.integrator(dt)  # build once, outside the timed loop
    m0 = plant.measure(rng)
    meas_size = measurement_vector(m0).size
    if meas_size != MEASUREMENT_SIZE:
        raise DimensionError(f"plant measurement has {meas_size} entries, expected "
                             f"{MEASUREMENT_SIZE}")
    _check_controller(controller, "controller", meas_size)
    if fallback is not None:
        _check_controller(fallback, "fallback", meas_size)

    if progress is True:
        reporter: ProgressReporter | None = LineProgress()
    elif progress is False or progress is None:
        reporter = None
    else:
        if not isinstance(progress, ProgressReporter):
            raise ModelParameterError(
                "progress must be True, False or an object with update(info) and close(info)"
            )
        reporter = progress
    prog_interval = float(getattr(reporter, "min_interval_s", 0.5))

    mass_true = float(plant.config.chaser.mass_kg)
    header = {
        "sample_time_s": dt, "t_start_s": t_start, "t_final_s": t_final,
        "chaser_mass_true_kg": mass_true, "codes": code_table(),
        "controller": type(controller).__name__,
        "fallback": None if fallback is None else type(fallback).__name__,
    }
    logger = RunLogger(log_path, log_options, header)

    # ---------------------------------------------------------------- run state
    status = TerminationStatus.RUNNING
    reason = ""
    dv = 0.0
    steps = 0
    errors: DockingErrors | None = None
    evaluation: SuccessEvaluation | None = None
    ctrl_times: list[float] = []
    plant_times: list[float] = []
    loop_times: list[float] = []
    reported: list[float] = []
    guard_counts: Counter[str] = Counter()
    source_counts: Counter[str] = Counter()
    status_counts: Counter[str] = Counter()
    last_status = ControlStatus.OK.value
    monitor = SuccessMonitor(success_criteria) if success_criteria is not None else None
    wall0 = time.perf_counter()
    last_progress = -math.inf

    def info(t: float, stat: str) -> ProgressInfo:
        rel = plant.relative_state()
        med = float(np.median(ctrl_times)) if ctrl_times else math.nan
        return ProgressInfo(t, t_start, t_final, steps, float(np.linalg.norm(rel.rho)), stat,
                            med, time.perf_counter() - wall0)

    def manifest(final: bool) -> dict[str, Any]:
        fin = plant.state
        return {
            "kind": "closed_loop_run",
            "status": status.value,
            "reason": reason,
            "t_start_s": t_start,
            "t_end_s": fin.t,
            "t_final_s": t_final,
            "sample_time_s": dt,
            "steps": steps,
            "delta_v_m_s": dv,
            "chaser_mass_true_kg": mass_true,
            "final_errors": _errors_dict(errors) if final else None,
            "final_criteria": evaluation.as_dict() if (final and evaluation) else None,
            "timing_s": timing() if final else None,
            "fallbacks": fallbacks(),
            "controller": header["controller"],
            "fallback_controller": header["fallback"],
            "success_criteria": success_criteria,
            "safety": safety,
            "ports": ports,
            "codes": header["codes"],
            "files": {k: v for k, v in FILES.items() if k != "manifest"},
            "metadata": dict(metadata or {}),
        }

    def timing() -> dict[str, dict[str, float]]:
        return {
            "controller": summary_stats(ctrl_times),
            "controller_reported": summary_stats(reported),
            "plant": summary_stats(plant_times),
            "loop_overhead": summary_stats(loop_times),
            "log_write": summary_stats(logger.write_times_s),
            "wall_total": {"total": time.perf_counter() - wall0},
        }

    def fallbacks() -> dict[str, dict[str, int]]:
        return {"guard": dict(guard_counts), "source": dict(source_counts),
                "controller_status": dict(status_counts)}

    def final_row(k: int, rel: RelativeState, t_pl: float, extra: _Guarded | None,
                  meas: RelativeState | None) -> None:
        row = np.full(_NCOL, np.nan)
        row[_S["k"]] = k
        row[_S["t_s"]] = plant.t
        row[_S["x_truth"]] = plant.state.x
        row[_S["rel_truth"]] = measurement_vector(rel)
        if meas is not None:
            row[_S["meas"]] = measurement_vector(meas)
        row[_S["dock"]] = _dock_vector(errors)
        row[_S["controller_status"]] = -1
        row[_S["guard"]] = code_of(GuardCause.NONE)
        row[_S["source"]] = -1
        row[_S["criteria_met"]] = float(evaluation.all_met) if evaluation else np.nan
        row[_S["time_plant_s"]] = t_pl
        stats: dict[str, Any] = {}
        if extra is not None:
            row[_S["u_controller"]] = extra.u_controller
            row[_S["time_controller_s"]] = extra.elapsed
            if extra.decision is not None:
                row[_S["controller_status"]] = code_of(extra.decision.status)
                stats = dict(extra.decision.stats)
        logger.record(row, stats)

    # ---------------------------------------------------------------- the loop
    try:
        logger.open()
        logger.write_manifest(manifest(final=False))
        logger.event(0, t_start, "start", f"dt = {dt:g} s, t_final = {t_final:g} s, "
                     f"{n_steps} samples at most, controller {header['controller']}")
        controller.reset(t_start, m0)
        if fallback is not None:
            fallback.reset(t_start, m0)
        port_c, port_t = ports if ports is not None else (None, None)
        k = 0
        while True:
            it0 = time.perf_counter()
            t = float(plant.t)
            tp = time.perf_counter()
            rel = plant.relative_state()
            if port_c is not None and port_t is not None:
                errors = plant.docking_errors(port_c, port_t)
            t_pl = time.perf_counter() - tp
            if monitor is not None and errors is not None:
                met_before = monitor.met_since is not None
                evaluation, docked = monitor.update(t, errors)
                if monitor.met_since is not None and not met_before:
                    logger.event(k, t, "criteria_met", "every success criterion holds; "
                                 f"dwell {monitor.criteria.dwell_time_s:g} s")
                elif met_before and monitor.met_since is None:
                    logger.event(k, t, "criteria_lost",
                                 f"criteria no longer hold: {list(evaluation.failing)}")
                if docked:
                    status = TerminationStatus.DOCKED
                    reason = (f"docked at t = {t:g} s: every criterion held for "
                              f"{t - (monitor.met_since or t):g} s")
                    final_row(k, rel, t_pl, None, None)
                    break
            if safety is not None:
                viol = safety.check(rel)
                if viol is not None:
                    status = TerminationStatus.SAFETY_ABORT
                    reason = f"safety ({viol.kind}) at t = {t:g} s: {viol.message}"
                    final_row(k, rel, t_pl, None, None)
                    break
            if k >= n_steps:
                status = TerminationStatus.TIMED_OUT
                reason = f"t_final = {t_final:g} s reached at t = {t:g} s without docking"
                final_row(k, rel, t_pl, None, None)
                break
            # measure
            tp = time.perf_counter()
            meas = m0 if k == 0 else plant.measure(rng)
            t_pl += time.perf_counter() - tp
            if measurement_hook is not None:
                meas = measurement_hook(k, meas)
            meas_ok = measurement_is_finite(meas)
            # controller, guarded
            g = _call(controller, t, meas, meas_ok, forward_nonfinite_measurements)
            t_ctrl = g.elapsed
            d = g.decision
            if d is not None:
                status_counts[d.status.value] += 1
                last_status = d.status.value
                if "solve_time_s" in d.stats:
                    try:
                        reported.append(float(d.stats["solve_time_s"]))
                    except (TypeError, ValueError):
                        pass
                for note in d.events:
                    logger.event(k, t, "controller_event", note, status=d.status.value)
                if d.status is ControlStatus.ABORT:
                    status = TerminationStatus.CONTROLLER_ABORT
                    reason = f"controller declared ABORT at t = {t:g} s"
                    if d.events:
                        reason += f": {'; '.join(d.events)}"
                    final_row(k, rel, t_pl, g, meas)
                    break
                if d.status is not ControlStatus.OK:
                    logger.event(k, t, "controller_status", f"controller status {d.status.value}",
                                 cause=d.status.value)
            source = CommandSource.CONTROLLER
            u = g.u_controller
            if g.cause is not GuardCause.NONE:
                guard_counts[g.cause.value] += 1
                source = CommandSource.ZERO
                u = _ZERO
                fb_note = "zero command (free drift)"
                if fallback is not None:
                    fg = _call(fallback, t, meas, meas_ok, forward_nonfinite_measurements)
                    t_ctrl += fg.elapsed
                    if fg.cause is GuardCause.NONE and fg.decision is not None and (
                            fg.decision.status is not ControlStatus.ABORT):
                        source = CommandSource.FALLBACK_CONTROLLER
                        u = fg.u_controller
                        fb_note = f"fallback controller {type(fallback).__name__}"
                    else:
                        why = (fg.message if fg.cause is not GuardCause.NONE
                               else "fallback returned ABORT")
                        fb_note = f"zero command (free drift); fallback rejected: {why}"
                logger.event(k, t, "guard", f"{g.message}; substituted {fb_note}",
                             cause=g.cause.value, source=source.value,
                             **({"traceback": g.detail} if g.detail else {}))
            source_counts[source.value] += 1
            # apply
            p = None if disturbance is None else as_vector(disturbance(t), 12, "disturbance(t)")
            tp = time.perf_counter()
            x_before = plant.state.x
            new = plant.step(u, dt, p)
            t_pl += time.perf_counter() - tp
            out = new.applied
            steps += 1
            if out is not None:
                dv += float(np.linalg.norm(out.u_applied[0:3])) * dt / mass_true
            row = np.full(_NCOL, np.nan)
            row[_S["k"]] = k
            row[_S["t_s"]] = t
            row[_S["x_truth"]] = x_before
            row[_S["rel_truth"]] = measurement_vector(rel)
            row[_S["meas"]] = measurement_vector(meas)
            row[_S["u_controller"]] = g.u_controller
            row[_S["u_command"]] = u
            if out is not None:
                row[_S["u_limited"]] = out.u_limited
                row[_S["u_applied"]] = out.u_applied
                row[_S["saturated"]] = out.saturated
                row[_S["min_impulse"]] = out.min_impulse
            row[_S["dock"]] = _dock_vector(errors)
            row[_S["controller_status"]] = code_of(d.status) if d is not None else -1
            row[_S["guard"]] = code_of(g.cause)
            row[_S["source"]] = code_of(source)
            row[_S["criteria_met"]] = float(evaluation.all_met) if evaluation else np.nan
            row[_S["time_controller_s"]] = t_ctrl
            row[_S["time_plant_s"]] = t_pl
            ctrl_times.append(t_ctrl)
            plant_times.append(t_pl)
            now = time.perf_counter()
            if reporter is not None and now - last_progress >= prog_interval:
                reporter.update(info(plant.t, last_status))
                last_progress = time.perf_counter()
            t_loop = (time.perf_counter() - it0) - t_ctrl - t_pl
            row[_S["time_loop_s"]] = t_loop
            loop_times.append(t_loop)
            logger.record(row, d.stats if d is not None else None,
                          d.prediction if d is not None else None)
            k += 1
    except BaseException as exc:
        status = (TerminationStatus.ERROR if isinstance(exc, Exception)
                  else TerminationStatus.INTERRUPTED)
        reason = f"{type(exc).__name__} at t = {plant.t:g} s: {exc}"
        with contextlib.suppress(Exception):
            logger.event(steps, plant.t, status.value, reason, cause=type(exc).__name__,
                         traceback=_traceback(exc))
        raise
    finally:
        _run_all(
            lambda: (logger.event(steps, plant.t, "termination", reason, cause=status.value)
                     if status not in (TerminationStatus.RUNNING, TerminationStatus.ERROR,
                                       TerminationStatus.INTERRUPTED) else None),
            logger.close,
            lambda: logger.write_manifest(manifest(final=True)),
            lambda: reporter.close(info(plant.t, status.value)) if reporter is not None
            else None,
        )

    return ClosedLoopResult(
        status=status,
        reason=reason,
        t_start=t_start,
        t_end=float(plant.t),
        steps=steps,
        sample_time=dt,
        final_state=plant.state,
        final_errors=errors,
        final_evaluation=evaluation,
        delta_v_m_s=dv,
        timing=timing(),
        fallbacks=fallbacks(),
        log=logger.to_log(),
        log_path=logger.path,
    )
