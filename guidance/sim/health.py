"""The thruster-health report in the closed loop: command bounds and the fault-tolerant hold.

:class:`HealthAwareController` wraps the loop's controller with a
:class:`~guidance.plant.thruster_health.ThrusterFdir`. At every sample it takes the FDIR's
report (faults declared ``detection_latency_s`` after their onset) and

* when the report changes, gives it to the controller (``set_thruster_health(report)``:
  the NMPC sets its command bounds through ``DockingNmpc.set_command_bounds``, its safe PD
  hold clips with them) and logs it as a ``controller_event``;
* clips every command to the report's bounds (a stuck axis: its stuck force), so any
  controller (the NMPC, the SE(3) tracker, a PD hold) respects it;
* when a thruster is declared stuck or failed, abandons the docking for good and hands the
  chaser to the fault-tolerant hold (:class:`~guidance.control.fault_hold.FaultHold`: out of
  the keep-out sphere along the corridor, then a hold outside it). Why: the docked attitude
  is fixed by the ports, so the capture needs two-sided force on every body axis (the
  tumbling port's acceleration, :mod:`ocp.problems.docking.precheck`), which a stuck axis
  no longer has. The event starts with :data:`FAULT_HOLD` and gives the fault and the hold
  (``summary.json``'s ``not_docked_cause`` quotes it).

Decision faults (``inject_failure``) are passed to the wrapped controller while it flies;
the hold is a closed-form law with no solve to lose.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from dynamics.errors import ModelParameterError
from guidance.control.base import ControlDecision, ControlStatus, SampledController
from guidance.control.fault_hold import FaultHold
from guidance.plant.thruster_health import ThrusterFdir, ThrusterHealth
from guidance.sim.faults import FaultTolerant, InjectedFault

__all__ = ["FAULT_HOLD", "HealthAware", "HealthAwareController"]

#: Prefix of the event that starts the fault-tolerant hold.
FAULT_HOLD = "FAULT HOLD: "


@runtime_checkable
class HealthAware(Protocol):
    """A controller that adapts to a thruster-health report."""

    def set_thruster_health(self, health: ThrusterHealth) -> list[str]:
        """Fly with ``health`` from the next sample; events to log."""
        ...


class HealthAwareController:
    """``controller`` flown with the FDIR's thruster health (module docstring).

    Args:
        controller: the loop's controller.
        fdir: the thruster FDIR of the plant's actuators.
        hold: the fault-tolerant hold taken over on a stuck or failed thruster (``None``:
            the controller flies on with the stuck axis in its bounds).
    """

    def __init__(self, controller: SampledController, fdir: ThrusterFdir,
                 hold: FaultHold | None = None) -> None:  # fmt: skip
        if not isinstance(controller, SampledController):
            raise ModelParameterError(
                f"HealthAwareController: {type(controller).__name__} is not a Controller")
        if not isinstance(fdir, ThrusterFdir):
            raise ModelParameterError(
                f"HealthAwareController: fdir must be a ThrusterFdir, got "
                f"{type(fdir).__name__}")
        self.inner = controller
        self.fdir = fdir
        self.hold = hold
        self.sample_time = controller.sample_time
        for name in ("measurement_size", "control_size"):
            if hasattr(controller, name):
                setattr(self, name, getattr(controller, name))
        self.health: ThrusterHealth | None = None
        self.holding = False
        self.hold_reason: str | None = None

    def reset(self, t0: float, measurement: Any) -> None:
        """Reset the wrapped controller; nominal health."""
        self.health, self.holding, self.hold_reason = None, False, None
        self.inner.reset(t0, measurement)

    def _update(self, t: float, measurement: Any) -> list[str]:
        report = self.fdir.report(t)
        if self.health is not None and report.key() == self.health.key():
            return []
        first = self.health is None
        self.health = report
        if first and report.nominal:
            return []
        events = [f"thruster health: {report.describe()}"]
        if isinstance(self.inner, HealthAware):
            events += self.inner.set_thruster_health(report)
        if self.hold is not None:
            self.hold.set_health(report)
            if report.stuck and not self.holding and np.all(
                    np.isfinite(np.asarray(measurement.rho, dtype=float))):
                self.holding = True
                self.hold.reset(t, measurement)
                self.hold_reason = (f"{report.stuck[0].describe()}: docking abandoned (the "
                                    "docked attitude needs two-sided force on every body "
                                    f"axis); {self.hold.describe()}")  # fmt: skip
                events.append(FAULT_HOLD + self.hold_reason)
        return events

    def _finish(self, d: ControlDecision, events: list[str]) -> ControlDecision:
        u = d.u_body if self.health is None or not d.is_finite else self.health.clip(d.u_body)
        return ControlDecision(u, d.status, d.stats, [*events, *d.events], d.prediction,
                               d.control_size)  # fmt: skip

    def _hold_step(self, t: float, measurement: Any, events: list[str]) -> ControlDecision:
        hold: Any = self.hold
        if not np.all(np.isfinite(np.asarray(measurement.rho, dtype=float))):
            u = np.zeros(6) if self.health is None else self.health.clip(np.zeros(6))
            return ControlDecision(u, ControlStatus.FALLBACK_SAFE, {}, [
                *events, "fault hold: no usable measurement: no command (the stuck force "
                "acts)"])  # fmt: skip
        return self._finish(hold.step(t, measurement), events)

    def step(self, t: float, measurement: Any) -> ControlDecision:
        """The controller's (or, after a stuck thruster, the hold's) command, within the
        declared bounds."""
        events = self._update(t, measurement)
        if self.holding:
            return self._hold_step(t, measurement, events)
        return self._finish(self.inner.step(t, measurement), events)

    def inject_failure(self, t: float, measurement: Any, cause: str) -> ControlDecision:
        """A lost decision: the wrapped controller's own chain while it flies (module
        docstring); the hold has no solve to lose."""
        events = self._update(t, measurement)
        if self.holding:
            return self._hold_step(t, measurement, events)
        if isinstance(self.inner, FaultTolerant):
            return self._finish(self.inner.inject_failure(t, measurement, cause), events)
        raise InjectedFault(cause)
