"""Sampled closed-loop simulation: a controller against the truth plant (issue 5, section 2).

- :mod:`~guidance.closed_loop.controller`: the :class:`Controller` contract
  (``sample_time``, ``reset``, ``step -> ControlDecision``), :class:`ZeroController`,
  :class:`PDRegulator` and :func:`docking_hold_pose`.
- :mod:`~guidance.closed_loop.loop`: :func:`run_closed_loop` (guarded: no NaN or exception
  ever reaches the plant) and :class:`ClosedLoopResult`.
- :mod:`~guidance.closed_loop.log`: the incremental run log (CSV + JSONL flushed each step,
  atomic NPZ snapshots, manifest) and its loaders.
- :mod:`~guidance.closed_loop.success`: :class:`DockingSuccessCriteria` on the true port
  errors; :mod:`~guidance.closed_loop.safety`: :class:`SafetyMonitor` (keep-out sphere,
  approach cone, range).
- :mod:`~guidance.closed_loop.progress`: pluggable progress reporting.
- :mod:`~guidance.closed_loop.status`: termination, guard and command-source enumerations.
"""

from guidance.closed_loop.controller import (
    CONTROL_SIZE,
    MEASUREMENT_FIELDS,
    MEASUREMENT_SIZE,
    ControlDecision,
    Controller,
    ControlStatus,
    HoldFrame,
    HoldPose,
    PDGains,
    PDRegulator,
    ZeroController,
    docking_hold_pose,
    measurement_from_vector,
    measurement_is_finite,
    measurement_vector,
)
from guidance.closed_loop.log import (
    COLUMN_GROUPS,
    COLUMNS,
    FILES,
    ClosedLoopLog,
    LogOptions,
    RunLogger,
    load_log,
    read_events,
    read_snapshot,
    read_steps_csv,
)
from guidance.closed_loop.loop import PLANT_STATE_SIZE, ClosedLoopResult, run_closed_loop
from guidance.closed_loop.progress import LineProgress, ProgressInfo, ProgressReporter
from guidance.closed_loop.safety import ApproachCone, SafetyMonitor, SafetyViolation
from guidance.closed_loop.status import CommandSource, GuardCause, TerminationStatus
from guidance.closed_loop.success import (
    CriterionResult,
    DockingSuccessCriteria,
    SuccessEvaluation,
    SuccessMonitor,
)

__all__ = [
    "COLUMNS",
    "COLUMN_GROUPS",
    "CONTROL_SIZE",
    "FILES",
    "MEASUREMENT_FIELDS",
    "MEASUREMENT_SIZE",
    "PLANT_STATE_SIZE",
    "ApproachCone",
    "ClosedLoopLog",
    "ClosedLoopResult",
    "CommandSource",
    "ControlDecision",
    "ControlStatus",
    "Controller",
    "CriterionResult",
    "DockingSuccessCriteria",
    "GuardCause",
    "HoldFrame",
    "HoldPose",
    "LineProgress",
    "LogOptions",
    "PDGains",
    "PDRegulator",
    "ProgressInfo",
    "ProgressReporter",
    "RunLogger",
    "SafetyMonitor",
    "SafetyViolation",
    "SuccessEvaluation",
    "SuccessMonitor",
    "TerminationStatus",
    "ZeroController",
    "docking_hold_pose",
    "load_log",
    "measurement_from_vector",
    "measurement_is_finite",
    "measurement_vector",
    "read_events",
    "read_snapshot",
    "read_steps_csv",
    "run_closed_loop",
]
