"""Closed-loop simulation: a plant, a controller, a log.

- :mod:`.loop`: the sampled closed loop on the truth plant (guarded: no NaN or exception
  ever reaches the plant) and :class:`ClosedLoopResult`;
- :mod:`.log`, :mod:`.progress`, :mod:`.status`: incremental crash-tolerant logs, progress
  reporting, status codes;
- :mod:`.safety`, :mod:`.success`: the safety monitor and docking success criteria;
- :mod:`.continuous`, :mod:`.steering_loop`, :mod:`.arpos_loop`: the continuous-time tracker
  loop, the VSCMG steering loop and the ARPOS simulator loop.
"""

from __future__ import annotations

from guidance.sim.log import (
    COLUMN_GROUPS,
    COLUMNS,
    FILES,
    SNAPSHOT_FORMAT,
    STEPS_FORMAT,
    ClosedLoopLog,
    LogOptions,
    RunLogger,
    group_slices,
    load_log,
    read_events,
    read_snapshot,
    read_steps_csv,
)
from guidance.sim.loop import (
    PLANT_STATE_SIZE,
    ClosedLoopResult,
    run_closed_loop,
)
from guidance.sim.progress import (
    LineProgress,
    ProgressInfo,
    ProgressReporter,
)
from guidance.sim.safety import (
    ApproachCone,
    SafetyMonitor,
    SafetyViolation,
)
from guidance.sim.status import (
    CommandSource,
    GuardCause,
    TerminationStatus,
    code_of,
    code_table,
    member_of,
)
from guidance.sim.success import (
    CriterionResult,
    DockingSuccessCriteria,
    SuccessEvaluation,
    SuccessMonitor,
)

__all__ = [
    "ApproachCone",
    "COLUMNS",
    "COLUMN_GROUPS",
    "ClosedLoopLog",
    "ClosedLoopResult",
    "CommandSource",
    "CriterionResult",
    "DockingSuccessCriteria",
    "FILES",
    "GuardCause",
    "LineProgress",
    "LogOptions",
    "PLANT_STATE_SIZE",
    "ProgressInfo",
    "ProgressReporter",
    "RunLogger",
    "SNAPSHOT_FORMAT",
    "STEPS_FORMAT",
    "SafetyMonitor",
    "SafetyViolation",
    "SuccessEvaluation",
    "SuccessMonitor",
    "TerminationStatus",
    "code_of",
    "code_table",
    "group_slices",
    "load_log",
    "member_of",
    "read_events",
    "read_snapshot",
    "read_steps_csv",
    "run_closed_loop",
]
