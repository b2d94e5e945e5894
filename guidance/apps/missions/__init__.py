"""Closed-loop docking missions from scenario files: ``arpo nmpc`` and ``arpo track``.

- :mod:`~guidance.scenario.closed_loop`: the ``[closed_loop]`` scenario table
  (truth plant, sensors, mismatch, success criteria, safety, NMPC, tracker) read into a
  validated :class:`ClosedLoopConfig`;
- :mod:`~guidance.apps.missions.run`: :func:`run_closed_loop_scenario` flies a docking scenario
  on the truth plant with the NMPC (``mode="nmpc"``) or with the SE(3) tracker following
  the solved OCP reference (``mode="track"``) and returns a :class:`MissionOutcome`
  (``.result``, ``.metrics()``);
- :mod:`~guidance.apps.missions.track`: the OCP -> reference -> tracker controller;
- :mod:`~guidance.apps.missions.plots`: trajectory, docking errors, commands and solve-time
  figures of a run.
"""

from guidance.apps.missions.run import (
    METRIC_KEYS,
    MODES,
    MissionOutcome,
    build_plant,
    keep_out_margins,
    run_closed_loop_scenario,
    summary_text,
)
from guidance.scenario.closed_loop import (
    CLOSED_LOOP_SECTIONS,
    ClosedLoopConfig,
    NmpcSettings,
    TrackSettings,
    closed_loop_config,
    hold_standoff_for,
    with_closed_loop_values,
)

__all__ = [
    "CLOSED_LOOP_SECTIONS",
    "METRIC_KEYS",
    "MODES",
    "ClosedLoopConfig",
    "MissionOutcome",
    "NmpcSettings",
    "TrackSettings",
    "build_plant",
    "closed_loop_config",
    "hold_standoff_for",
    "keep_out_margins",
    "run_closed_loop_scenario",
    "summary_text",
    "with_closed_loop_values",
]
