"""One sampled closed loop for every plant: :class:`ClosedLoopRun`.

A run is a plant adapter (:class:`SampledPlant`), a controller
(:class:`~guidance.control.base.SampledController`), a :class:`Schedule` of sampling
instants and optional termination :class:`Monitor` s. At each sample ``t_k`` the run

1. reads the plant's truth at ``t_k`` and asks every monitor whether the run ends there
   (docked, safety abort, ...); at the end of the schedule it ends ``TIMED_OUT``;
2. measures (``plant.measure(k)``);
3. calls the controller (timed) behind a GUARD: a measurement with NaN/inf is not given to
   it (unless :attr:`GuardOptions.forward_nonfinite_measurements`), and an exception, a
   value that is not a :class:`~guidance.control.base.ControlDecision` (or one of the wrong
   size) or a command with NaN/inf never reaches the plant. The run substitutes the
   fallback controller's command (same guard), else a zero command, and logs an event with
   the cause; with :attr:`~guidance.sim.options.GuardPolicy.RAISE` it raises instead (a
   simulator whose plant has no meaningful "free drift"). A decision with
   ``ControlStatus.ABORT`` ends the run (not applied);
4. applies the command with ``plant.apply(u, dt_k)`` (held over ``[t_k, t_{k+1})``) and
   logs the row the plant builds (:mod:`guidance.sim.log`), and reports progress
   (:mod:`guidance.sim.progress`).

The log directory (if any) is written incrementally; its manifest is written at the start
(``running``), at the end and on any exception or ``KeyboardInterrupt`` (then re-raised),
with the final snapshot. Use :meth:`ClosedLoopRun.run`, or drive it with
:meth:`~ClosedLoopRun.step` until it returns ``False`` and then
:meth:`~ClosedLoopRun.finalise`.
"""

from __future__ import annotations

import contextlib
import math
import sys
import time
import traceback
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dynamics.errors import DimensionError, ModelParameterError, StateError
from dynamics.hints import Arr
from guidance.control.base import (
    SETUP_WARNING,
    ControlDecision,
    ControlStatus,
    SampledController,
)
from guidance.io.folders import file_records
from guidance.sim.log import FILES, ClosedLoopLog, RunLogger, summary_stats
from guidance.sim.options import GuardOptions, GuardPolicy, RecordOptions
from guidance.sim.progress import ProgressInfo
from guidance.sim.protocol import EventSink, GuardedCall, Monitor, Sample, SampledPlant, Verdict
from guidance.sim.schedule import Schedule
from guidance.sim.status import CommandSource, GuardCause, TerminationStatus, code_table

__all__ = ["ClosedLoopRun", "RunOutcome"]


@dataclass(frozen=True, eq=False)
class RunOutcome:
    """What every run reports (plant-specific results wrap it).

    Attributes:
        status: how the run ended; reason: why, in words.
        t_start, t_end: plant times of the first and last sample [s].
        steps: commands applied (plant steps).
        sample_time: ``dt`` [s] of a uniform schedule (``None`` for a grid).
        timing: ``{name: {count, median, p95, max, mean}}`` [s] of ``controller`` (wall
            time of the controller calls), ``controller_reported`` (the decisions'
            ``solve_time_s`` stat), ``plant``, ``loop_overhead`` (guard, checks,
            bookkeeping per step, excluding controller, plant and the log write) and
            ``log_write``; plus ``wall_total`` ``{"total": s}``.
        fallbacks: counts by ``guard``, command ``source`` and ``controller_status``.
        log: the whole log in memory; log_path: the run directory, if one was written.
    """

    status: TerminationStatus
    reason: str
    t_start: float
    t_end: float
    steps: int
    sample_time: float | None
    timing: Mapping[str, Mapping[str, float]]
    fallbacks: Mapping[str, Mapping[str, int]]
    log: ClosedLoopLog
    log_path: Path | None


# ----------------------------------------------------------------------- helpers
def _check_controller(ctrl: Any, name: str, plant: SampledPlant) -> None:
    if not isinstance(ctrl, SampledController):
        raise ModelParameterError(
            f"{name} ({type(ctrl).__name__}) is not a Controller: it needs sample_time, "
            "reset(t0, measurement) and step(t, measurement) -> ControlDecision "
            "(guidance.control.base)"
        )
    ms = getattr(ctrl, "measurement_size", None)
    if ms is not None and int(ms) != plant.measurement_size:
        raise DimensionError(
            f"{name} ({type(ctrl).__name__}) expects a measurement of size {int(ms)} but the "
            f"plant ({type(plant).__name__}) measures {plant.measurement_size} entries "
            f"({plant.header().get('measurement_layout', 'its documented layout')}); adapt "
            "the controller or the plant"
        )
    cs = getattr(ctrl, "control_size", None)
    if cs is not None and int(cs) != plant.control_size:
        raise DimensionError(
            f"{name} ({type(ctrl).__name__}) commands {int(cs)} entries; the plant "
            f"({type(plant).__name__}) takes {plant.control_size} "
            f"({plant.header().get('control_layout', 'its documented layout')})"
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


def _call(ctrl: SampledController, t: float, m: Any, bad: Sequence[str],
          forward_nonfinite: bool, size: int) -> GuardedCall:
    """One guarded controller call (module docstring, step 3)."""
    nan = np.full(size, np.nan)
    if bad and not forward_nonfinite:
        return GuardedCall(None, nan, GuardCause.MEASUREMENT_NONFINITE,
                           f"measurement has NaN/inf in {list(bad)}; controller not called")
    t0 = time.perf_counter()
    try:
        d = ctrl.step(t, m)
    except Exception as exc:  # the guard: no controller failure reaches the plant
        return GuardedCall(None, nan, GuardCause.CONTROLLER_EXCEPTION,
                           f"{type(exc).__name__}: {exc}", _traceback(exc),
                           time.perf_counter() - t0, exc)
    elapsed = time.perf_counter() - t0
    if not isinstance(d, ControlDecision):
        return GuardedCall(None, nan, GuardCause.INVALID_DECISION,
                           f"step returned a {type(d).__name__}, not a ControlDecision",
                           elapsed=elapsed)
    u = np.array(d.u_body, dtype=float)
    if u.size != size:
        return GuardedCall(None, nan, GuardCause.INVALID_DECISION,
                           f"step returned {u.size} command entries, the plant takes {size}",
                           elapsed=elapsed)
    g = GuardedCall(d, u, elapsed=elapsed)
    if d.status is not ControlStatus.ABORT and not d.is_finite:
        g.cause = GuardCause.COMMAND_NONFINITE
        g.message = f"u_body = {np.array2string(u, precision=6)} has NaN/inf"
    return g


# ----------------------------------------------------------------------- the runner
class ClosedLoopRun:
    """A controller against a sampled plant, guarded, logged, monitored (module docstring).

    The constructor validates everything (no file is written before a valid run starts);
    :meth:`step` runs one sample (the first call opens the log and resets the
    controllers) and returns ``False`` once the run has ended; :meth:`finalise` closes the
    log and returns the :class:`RunOutcome`; :meth:`run` does all three.

    Args:
        plant: the plant adapter (advanced in place).
        controller: the controller (``guidance.control.base`` contract).
        schedule: the sampling instants; a uniform one must start at the plant's time.
        monitors: termination checks on the truth, in order, at every sample.
        guard: :class:`GuardOptions`.
        record: :class:`RecordOptions`.

    Raises:
        ModelParameterError: a plant or controller that does not follow its contract, a
            schedule that does not start at the plant's time or that the plant cannot
            realise, bad options.
        DimensionError: the controller's ``measurement_size``/``control_size`` disagree
            with the plant's.
    """

    def __init__(
        self,
        plant: SampledPlant,
        controller: SampledController,
        schedule: Schedule,
        *,
        monitors: Sequence[Monitor] = (),
        guard: GuardOptions | None = None,
        record: RecordOptions | None = None,
    ) -> None:
        if not isinstance(plant, SampledPlant):
            raise ModelParameterError(
                f"plant ({type(plant).__name__}) is not a SampledPlant (guidance.sim.runner)"
            )
        if not isinstance(schedule, Schedule):
            raise ModelParameterError(f"schedule must be a Schedule, got {schedule!r}")
        self.guard = GuardOptions() if guard is None else guard
        self.record = RecordOptions() if record is None else record
        for name, obj, cls in (("guard", self.guard, GuardOptions),
                               ("record", self.record, RecordOptions)):
            if not isinstance(obj, cls):
                raise ModelParameterError(
                    f"{name} must be {cls.__name__}, got {type(obj).__name__}"
                )
        for mon in monitors:
            if not isinstance(mon, Monitor):
                raise ModelParameterError(
                    f"monitor {type(mon).__name__} has no check(k, t, truth, events)"
                )
        if abs(float(plant.t) - schedule.t_start) > 1e-12 * max(1.0, abs(schedule.t_start)):
            raise ModelParameterError(
                f"the schedule starts at {schedule.t_start:g} s but the plant is at "
                f"{float(plant.t):g} s"
            )
        self.plant = plant
        self.controller = controller
        self.schedule = schedule
        self.monitors = tuple(monitors)
        plant.prepare(schedule)
        self._m0 = plant.measure(0)
        _check_controller(controller, "controller", plant)
        if self.guard.fallback is not None:
            _check_controller(self.guard.fallback, "fallback", plant)
        self._reporter = self.record.reporter()
        self._prog_interval = float(getattr(self._reporter, "min_interval_s", 0.5))
        self.header: dict[str, Any] = {
            "sample_time_s": schedule.sample_time, "t_start_s": schedule.t_start,
            "t_final_s": schedule.t_final, **plant.header(), "codes": code_table(),
            "controller": type(controller).__name__,
            "fallback": (None if self.guard.fallback is None
                         else type(self.guard.fallback).__name__),
        }
        self._logger = RunLogger(self.record.log_path, self.record.log_options, self.header,
                                 columns=plant.log_columns)
        self._zero = np.zeros(plant.control_size)
        self._zero.setflags(write=False)
        # run state
        self.status = TerminationStatus.RUNNING
        self.reason = ""
        self.steps = 0
        self.k = 0
        self._started = False
        self._closed = False
        self._ctrl_times: list[float] = []
        self._plant_times: list[float] = []
        self._loop_times: list[float] = []
        self._reported: list[float] = []
        self._guard_counts: Counter[str] = Counter()
        self._source_counts: Counter[str] = Counter()
        self._status_counts: Counter[str] = Counter()
        self._last_status = ControlStatus.OK.value
        self._wall0 = time.perf_counter()
        self._last_progress = -math.inf

    # ------------------------------------------------------------ bookkeeping
    @property
    def events(self) -> EventSink:
        """Append an event to the run's log (``(k, t, kind, message, cause=..., ...)``)."""
        return self._logger.event

    @property
    def running(self) -> bool:
        """True until the run has ended."""
        return self.status is TerminationStatus.RUNNING

    def _info(self, t: float, stat: str) -> ProgressInfo:
        med = float(np.median(self._ctrl_times)) if self._ctrl_times else math.nan
        return ProgressInfo(t, self.schedule.t_start, self.schedule.t_final, self.steps,
                            float(self.plant.progress_range()), stat, med,
                            time.perf_counter() - self._wall0)

    def timing(self) -> dict[str, dict[str, float]]:
        """Wall-time statistics so far (:class:`RunOutcome` ``timing``)."""
        return {
            "controller": summary_stats(self._ctrl_times),
            "controller_reported": summary_stats(self._reported),
            "plant": summary_stats(self._plant_times),
            "loop_overhead": summary_stats(self._loop_times),
            "log_write": summary_stats(self._logger.write_times_s),
            "wall_total": {"total": time.perf_counter() - self._wall0},
        }

    def fallbacks(self) -> dict[str, dict[str, int]]:
        """Guard, command-source and controller-status counts so far."""
        return {"guard": dict(self._guard_counts), "source": dict(self._source_counts),
                "controller_status": dict(self._status_counts)}

    def _manifest(self, final: bool) -> dict[str, Any]:
        return {
            "kind": "closed_loop_run",
            "status": self.status.value,
            "reason": self.reason,
            "t_start_s": self.schedule.t_start,
            "t_end_s": float(self.plant.t),
            "t_final_s": self.schedule.t_final,
            "sample_time_s": self.schedule.sample_time,
            "steps": self.steps,
            "rows": self._logger.n_rows,
            **self.plant.manifest(final),
            "timing_s": self.timing() if final else None,
            "fallbacks": self.fallbacks(),
            "controller": self.header["controller"],
            "fallback_controller": self.header["fallback"],
            "codes": self.header["codes"],
            "files": {k: v for k, v in FILES.items() if k != "manifest"},
            "checksums": (file_records(self._logger.path, [v for k, v in FILES.items()
                                                           if k != "manifest"])
                          if final and self._logger.path is not None else None),
            "metadata": dict(self.record.metadata or {}),
        }

    def _end(self, verdict: Verdict, sample: Sample) -> None:
        self.status, self.reason = verdict.status, verdict.reason
        d = sample.call.decision if sample.call is not None else None
        self._logger.record(self.plant.log_row(sample), dict(d.stats) if d else {})

    def _start(self) -> None:
        self._started = True
        self._logger.open()
        self._logger.write_manifest(self._manifest(final=False))
        s = self.schedule
        step = f"dt = {s.sample_time:g} s" if s.sample_time else f"{s.n_steps} steps"
        self._logger.event(0, s.t_start, "start", f"{step}, t_final = {s.t_final:g} s, "
                           f"{s.n_steps} samples at most, controller {self.header['controller']}")
        self.controller.reset(s.t_start, self._m0)
        if self.guard.fallback is not None:
            self.guard.fallback.reset(s.t_start, self._m0)

    # ------------------------------------------------------------ one sample
    def step(self) -> bool:
        """Run one sample; ``False`` once the run has ended (then call :meth:`finalise`).

        An exception (outside the guard) or ``KeyboardInterrupt`` ends the run with status
        ``error`` / ``interrupted``, closes the log and the manifest, and propagates.
        """
        if not self.running:
            return False
        try:
            if not self._started:
                self._start()
            self._sample()
        except BaseException as exc:
            self.status = (TerminationStatus.ERROR if isinstance(exc, Exception)
                           else TerminationStatus.INTERRUPTED)
            t = float(self.plant.t)
            self.reason = f"{type(exc).__name__} at t = {t:g} s: {exc}"
            with contextlib.suppress(Exception):
                self._logger.event(self.steps, t, self.status.value, self.reason,
                                   cause=type(exc).__name__, traceback=_traceback(exc))
            self._close()
            raise
        return self.running

    def _sample(self) -> None:
        plant, k, log = self.plant, self.k, self._logger
        it0 = time.perf_counter()
        t = float(plant.t)
        tp = time.perf_counter()
        truth = plant.truth()
        t_pl = time.perf_counter() - tp
        for mon in self.monitors:
            verdict = mon.check(k, t, truth, log.event)
            if verdict is not None:
                self._end(verdict, Sample(k, t, truth, time_plant_s=t_pl))
                return
        if k >= self.schedule.n_steps:
            self._end(Verdict(TerminationStatus.TIMED_OUT,
                              f"t_final = {self.schedule.t_final:g} s reached at t = {t:g} s"
                              f"{getattr(plant, 'timeout_note', '')}"),
                      Sample(k, t, truth, time_plant_s=t_pl))
            return
        tp = time.perf_counter()
        meas = self._m0 if k == 0 else plant.measure(k)
        t_pl += time.perf_counter() - tp
        bad = plant.nonfinite_fields(meas)
        fwd = self.guard.forward_nonfinite_measurements
        size = plant.control_size
        g = _call(self.controller, t, meas, bad, fwd, size)
        t_ctrl = g.elapsed
        d = g.decision
        if d is not None:
            self._status_counts[d.status.value] += 1
            self._last_status = d.status.value
            if "solve_time_s" in d.stats:
                try:
                    self._reported.append(float(d.stats["solve_time_s"]))
                except (TypeError, ValueError):
                    pass
            for note in d.events:
                log.event(k, t, "controller_event", note, status=d.status.value)
                if self._reporter is not None and note.startswith(SETUP_WARNING):
                    print(f"[closed loop] {note}", file=sys.stderr, flush=True)
            if d.status is ControlStatus.ABORT:
                reason = f"controller declared ABORT at t = {t:g} s"
                if d.events:
                    reason += f": {'; '.join(d.events)}"
                self._end(Verdict(TerminationStatus.CONTROLLER_ABORT, reason),
                          Sample(k, t, truth, meas, g, time_controller_s=g.elapsed,
                                 time_plant_s=t_pl))
                return
            if d.status is not ControlStatus.OK:
                log.event(k, t, "controller_status", f"controller status {d.status.value}",
                          cause=d.status.value)
        source = CommandSource.CONTROLLER
        u = g.u_controller
        if g.cause is not GuardCause.NONE:
            if self.guard.policy is GuardPolicy.RAISE:
                if g.error is not None:
                    raise g.error
                raise StateError(f"{g.message} at t = {t:g} s; the plant was not propagated")
            self._guard_counts[g.cause.value] += 1
            source, u, fb_note, extra = self._fallback(g, t, meas, bad, fwd, size)
            t_ctrl += extra
            log.event(k, t, "guard", f"{g.message}; substituted {fb_note}",
                      cause=g.cause.value, source=source.value,
                      **({"traceback": g.detail} if g.detail else {}))
        self._source_counts[source.value] += 1
        tp = time.perf_counter()
        out = plant.apply(u, self.schedule.interval(k))
        t_pl += time.perf_counter() - tp
        self.steps += 1
        self._ctrl_times.append(t_ctrl)
        self._plant_times.append(t_pl)
        now = time.perf_counter()
        if self._reporter is not None and now - self._last_progress >= self._prog_interval:
            self._reporter.update(self._info(float(plant.t), self._last_status))
            self._last_progress = time.perf_counter()
        t_loop = (time.perf_counter() - it0) - t_ctrl - t_pl
        self._loop_times.append(t_loop)
        row = plant.log_row(Sample(k, t, truth, meas, g, u, source, out, t_ctrl, t_pl, t_loop))
        log.record(row, d.stats if d is not None else None,
                   d.prediction if d is not None else None)
        self.k += 1

    def _fallback(self, g: GuardedCall, t: float, meas: Any, bad: Sequence[str], fwd: bool,
                  size: int) -> tuple[CommandSource, Arr, str, float]:
        fallback = self.guard.fallback
        if fallback is None:
            return CommandSource.ZERO, self._zero, "zero command (free drift)", 0.0
        fg = _call(fallback, t, meas, bad, fwd, size)
        if fg.cause is GuardCause.NONE and fg.decision is not None and (
                fg.decision.status is not ControlStatus.ABORT):
            return (CommandSource.FALLBACK_CONTROLLER, fg.u_controller,
                    f"fallback controller {type(fallback).__name__}", fg.elapsed)
        why = fg.message if fg.cause is not GuardCause.NONE else "fallback returned ABORT"
        return (CommandSource.ZERO, self._zero,
                f"zero command (free drift); fallback rejected: {why}", fg.elapsed)

    # ------------------------------------------------------------ the end
    def _close(self) -> None:
        if self._closed:
            return
        self._closed = True
        t = float(self.plant.t)
        _run_all(
            lambda: (self._logger.event(self.steps, t, "termination", self.reason,
                                        cause=self.status.value)
                     if self.status not in (TerminationStatus.RUNNING, TerminationStatus.ERROR,
                                            TerminationStatus.INTERRUPTED) else None),
            self._logger.close,
            lambda: self._logger.write_manifest(self._manifest(final=True)),
            lambda: self._reporter.close(self._info(t, self.status.value))
            if self._reporter is not None else None,
        )

    def finalise(self) -> RunOutcome:
        """Close the log (final snapshot, manifest, progress) and return the outcome.

        Raises:
            ModelParameterError: the run has not ended (call :meth:`step` until False).
        """
        if self.running:
            raise ModelParameterError(
                "ClosedLoopRun.finalise: the run has not ended; call step() until it "
                "returns False (or use run())"
            )
        self._close()
        return RunOutcome(
            status=self.status, reason=self.reason, t_start=self.schedule.t_start,
            t_end=float(self.plant.t), steps=self.steps, sample_time=self.schedule.sample_time,
            timing=self.timing(), fallbacks=self.fallbacks(), log=self._logger.to_log(),
            log_path=self._logger.path,
        )

    def run(self) -> RunOutcome:
        """:meth:`step` until the run ends, then :meth:`finalise`."""
        while self.step():
            pass
        return self.finalise()
