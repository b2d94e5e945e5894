"""Closed-loop simulation: a plant, a controller, a log.

- :mod:`.runner`: :class:`ClosedLoopRun`, the one sampled closed loop (guard: no NaN or
  exception ever reaches the plant; incremental log; monitors; progress) for any plant
  adapter (:class:`SampledPlant`) and controller;
- :mod:`.loop`: the docking loop on the truth plant (:func:`run_closed_loop`, its adapter
  and monitors) and :class:`ClosedLoopResult`;
- :mod:`.log`, :mod:`.progress`, :mod:`.status`: incremental crash-tolerant logs, progress
  reporting, status codes;
- :mod:`.safety`, :mod:`.success`: the safety monitor and docking success criteria;
- :mod:`.steering_loop`, :mod:`.arpos_loop`: the VSCMG and ARPOS plant adapters fed to
  the same runner; :mod:`.continuous`: the continuous-time tracker loop (one ODE, no
  sampling).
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
    DockingChecks,
    PlantInputs,
    TruthPlantAdapter,
    run_closed_loop,
)
from guidance.sim.options import GuardOptions, GuardPolicy, RecordOptions
from guidance.sim.progress import (
    LineProgress,
    ProgressInfo,
    ProgressReporter,
)
from guidance.sim.protocol import Monitor, SampledPlant, Verdict
from guidance.sim.runner import ClosedLoopRun, RunOutcome
from guidance.sim.safety import (
    ApproachCone,
    SafetyMonitor,
    SafetyViolation,
)
from guidance.sim.schedule import Schedule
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
    "ClosedLoopRun",
    "CommandSource",
    "CriterionResult",
    "DockingChecks",
    "DockingSuccessCriteria",
    "FILES",
    "GuardCause",
    "GuardOptions",
    "GuardPolicy",
    "LineProgress",
    "LogOptions",
    "Monitor",
    "PLANT_STATE_SIZE",
    "PlantInputs",
    "ProgressInfo",
    "ProgressReporter",
    "RecordOptions",
    "RunLogger",
    "RunOutcome",
    "SNAPSHOT_FORMAT",
    "STEPS_FORMAT",
    "SafetyMonitor",
    "SafetyViolation",
    "SampledPlant",
    "Schedule",
    "SuccessEvaluation",
    "SuccessMonitor",
    "TerminationStatus",
    "TruthPlantAdapter",
    "Verdict",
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
