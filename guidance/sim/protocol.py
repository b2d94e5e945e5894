"""What :class:`~guidance.sim.runner.ClosedLoopRun` is fed: the plant adapter protocol
(:class:`SampledPlant`), termination monitors (:class:`Monitor`, :class:`Verdict`), and
what it hands back to the plant for logging (:class:`Sample`, :class:`GuardedCall`).
The controller protocol is :class:`guidance.control.base.SampledController`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from dynamics.hints import Arr
from guidance.control.base import ControlDecision
from guidance.sim.schedule import Schedule
from guidance.sim.status import CommandSource, GuardCause, TerminationStatus

__all__ = ["EventSink", "GuardedCall", "Monitor", "Sample", "SampledPlant", "Verdict"]

#: ``(k, t [s], kind, message, cause=..., **extra)``: append an event to the run's log.
EventSink = Callable[..., Any]


@dataclass(frozen=True)
class Verdict:
    """A monitor's decision that the run ends.

    Attributes:
        status: the termination status.
        reason: why, in words (with the numbers).
    """

    status: TerminationStatus
    reason: str


@runtime_checkable
class Monitor(Protocol):
    """Checks the truth at every sample before the controller is called."""

    def check(self, k: int, t: float, truth: Any, events: EventSink) -> Verdict | None:
        """``None`` to go on, a :class:`Verdict` to end the run at sample ``k`` (time ``t``
        [s]); ``truth`` is what ``plant.truth()`` returned; ``events`` logs an event."""
        ...


@dataclass(eq=False)
class GuardedCall:
    """Result of one guarded controller call.

    Attributes:
        decision: the decision, if the controller returned a valid one.
        u_controller: its command as returned (NaN when none).
        cause: why the guard rejected it (:attr:`GuardCause.NONE`: accepted).
        message: the rejection in words; detail: the traceback of an exception.
        elapsed: wall time of the call [s].
        error: the exception the controller raised, if it did.
    """

    decision: ControlDecision | None
    u_controller: Arr
    cause: GuardCause = GuardCause.NONE
    message: str = ""
    detail: str = ""
    elapsed: float = 0.0
    error: Exception | None = None


@dataclass(frozen=True, eq=False)
class Sample:
    """Everything the runner knows about one sample, given to ``plant.log_row``.

    Attributes:
        k: sample index; t: its time [s].
        truth: what ``plant.truth()`` returned at ``t``.
        measurement: the measurement given to the controller (``None`` on a final row
            without one).
        call: the guarded controller call (``None`` on a final row without one).
        command: the command sent to the plant (``None``: not applied, final row).
        source: where the command came from (``None``: not applied).
        outcome: what ``plant.apply`` returned (``None``: not applied).
        time_controller_s, time_plant_s, time_loop_s: wall times [s] (loop: NaN on a
            final row).
    """

    k: int
    t: float
    truth: Any
    measurement: Any = None
    call: GuardedCall | None = None
    command: Arr | None = None
    source: CommandSource | None = None
    outcome: Any = None
    time_controller_s: float = math.nan
    time_plant_s: float = math.nan
    time_loop_s: float = math.nan


@runtime_checkable
class SampledPlant(Protocol):
    """What :class:`ClosedLoopRun` drives: a plant and the layout of its log.

    An adapter may also set ``timeout_note: str``, appended to the reason of a run that
    reaches the end of its schedule (e.g. ``" without docking"``).
    """

    @property
    def t(self) -> float:
        """Plant clock [s]."""
        ...

    @property
    def measurement_size(self) -> int:
        """Entries of the measurement vector a controller receives."""
        ...

    @property
    def control_size(self) -> int:
        """Entries of the command the plant takes."""
        ...

    @property
    def log_columns(self) -> tuple[str, ...]:
        """Names of the numeric columns of :meth:`log_row` (``group`` or ``group.sub``)."""
        ...

    def prepare(self, schedule: Schedule) -> None:
        """Check the schedule is realisable and build what is needed, before the run."""
        ...

    def truth(self) -> Any:
        """The true state at the current time (for monitors and the log)."""
        ...

    def measure(self, k: int) -> Any:
        """The measurement at sample ``k`` (the current time)."""
        ...

    def nonfinite_fields(self, measurement: Any) -> list[str]:
        """Names of the measurement's parts holding NaN/inf (empty when finite)."""
        ...

    def apply(self, command: Arr, dt: float) -> Any:
        """Hold ``command`` over ``dt`` [s]; the outcome (actuator output) is logged."""
        ...

    def log_row(self, sample: Sample) -> Arr:
        """One log row (``len(log_columns)`` floats) for ``sample``."""
        ...

    def progress_range(self) -> float:
        """The distance reported by progress lines [m] (NaN when not meaningful)."""
        ...

    def header(self) -> dict[str, Any]:
        """Run constants of the plant for the log header and manifest (JSON-able)."""
        ...

    def manifest(self, final: bool) -> dict[str, Any]:
        """The plant's part of the manifest (``final``: the run has ended)."""
        ...
