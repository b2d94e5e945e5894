"""Options of a closed-loop run: how the guard treats a failing controller
(:class:`GuardOptions`, :class:`GuardPolicy`) and where the run is recorded
(:class:`RecordOptions`)."""

from __future__ import annotations

import enum
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from dynamics.errors import ModelParameterError
from guidance.control.base import SampledController
from guidance.sim.log import LogOptions
from guidance.sim.progress import LineProgress, ProgressReporter

__all__ = ["GuardOptions", "GuardPolicy", "RecordOptions"]


class GuardPolicy(enum.Enum):
    """What the guard does with a rejected command."""

    SUBSTITUTE = "substitute"
    """Apply the fallback controller's command, else zero, and log the cause."""
    RAISE = "raise"
    """Raise: ``StateError`` (NaN/inf, invalid decision), or the controller's exception."""


@dataclass(frozen=True, eq=False)
class GuardOptions:
    """How the guard treats a failing controller.

    Attributes:
        fallback: controller used when the guard rejects the controller's output (its own
            output is guarded too; then zero command). It is reset with the controller and
            called only when needed, so it should be memoryless (e.g. a hold
            :class:`~guidance.control.pd.PDRegulator`).
        forward_nonfinite_measurements: give a measurement with NaN/inf to the controller
            anyway (for controllers that handle dropouts, e.g. by propagating a plan).
        policy: :class:`GuardPolicy`.
    """

    fallback: SampledController | None = None
    forward_nonfinite_measurements: bool = False
    policy: GuardPolicy = GuardPolicy.SUBSTITUTE

    def __post_init__(self) -> None:
        if not isinstance(self.policy, GuardPolicy):
            raise ModelParameterError(
                f"GuardOptions.policy must be a GuardPolicy, got {self.policy!r}"
            )
        if self.fallback is not None and self.policy is GuardPolicy.RAISE:
            raise ModelParameterError(
                "GuardOptions: a fallback controller is never used with GuardPolicy.RAISE"
            )


@dataclass(frozen=True, eq=False)
class RecordOptions:
    """Where a run is recorded.

    Attributes:
        log_path: run directory for the incremental log (``None``: memory only).
        log_options: snapshot cadence (:class:`~guidance.sim.log.LogOptions`).
        progress: ``True`` prints progress lines to stderr (:class:`LineProgress`), ``False``
            nothing, or a ``ProgressReporter``.
        metadata: extra JSON-able content for the manifest (e.g. the scenario).
    """

    log_path: str | os.PathLike[str] | None = None
    log_options: LogOptions | None = None
    progress: bool | ProgressReporter = True
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def reporter(self) -> ProgressReporter | None:
        """The progress reporter these options ask for."""
        if self.progress is True:
            return LineProgress()
        if self.progress is False or self.progress is None:
            return None
        if not isinstance(self.progress, ProgressReporter):
            raise ModelParameterError(
                "progress must be True, False or an object with update(info) and close(info)"
            )
        return self.progress
