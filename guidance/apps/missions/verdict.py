"""Why a closed-loop docking run ended without docking, in one sentence.

:func:`not_docked_cause` is written to ``summary.json`` (``"not_docked_cause"``) and
printed on the summary's ``why`` line. A run that timed out holding after a stuck or
failed thruster (the fault-tolerant hold of :mod:`guidance.sim.health`) says so, with the
fault, the hold and the final range. Another timed-out run is first compared with the
approach-time bound (:func:`ocp.problems.docking.envelope.rest_to_rest_time`: the
rest-to-rest bang-bang time over the distance from the start to the docked point with the
per-axis thrust acceleration, plus the NMPC glide slope's duration ``s_hold / v +
t_brake / 2``): a duration below it could never dock. Otherwise the cause is the phase the
run ended in (the approach: the chaser never settled at the hold point or reached the
entry point; the final phase: the glide slope ran out of time) with the last port error.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from guidance.control.phases import GAVE_UP, DockingPhase
from guidance.scenario.closed_loop import ClosedLoopConfig
from guidance.sim.health import FAULT_HOLD
from guidance.sim.loop import ClosedLoopResult
from guidance.sim.status import TerminationStatus
from ocp.problems.docking.envelope import rest_to_rest_time

__all__ = ["approach_time_bound_s", "fault_hold_reason", "not_docked_cause"]


def approach_time_bound_s(spec: Any, config: ClosedLoopConfig, mode: str) -> tuple[float, str]:
    """``(bound [s], how it is made up)``: no run shorter than the bound can dock (module
    docstring)."""
    pc, pt = config.ports
    c = float(np.linalg.norm(np.asarray(pt.position_m)) + np.linalg.norm(pc.position_m))
    d = max(float(np.linalg.norm(spec.chaser_state.position_lvlh_m)) - c, 0.0)
    a = float(np.min(spec.actuators.thrust_max_N)) / float(spec.chaser.mass_kg)
    t_bb = rest_to_rest_time(d, a)
    text = f"rest-to-rest 2 sqrt(d/a) over {d:.3g} m at {a:.3g} m/s^2: {t_bb:.4g} s"
    if mode != "nmpc":
        return t_bb, text
    p = config.nmpc.plan
    glide = p.hold_standoff_m / p.approach_speed_m_s + 0.5 * p.brake_time_s
    return t_bb + glide, (f"{text}, plus the glide slope {p.hold_standoff_m:g} m at "
                          f"{p.approach_speed_m_s:g} m/s: {glide:.4g} s")  # fmt: skip


def fault_hold_reason(result: ClosedLoopResult) -> str | None:
    """Why the fault-tolerant hold took over (:mod:`guidance.sim.health`), or ``None``."""
    for e in result.log.events:
        msg = str(e.get("message", ""))
        if e.get("kind") == "controller_event" and msg.startswith(FAULT_HOLD):
            return msg[len(FAULT_HOLD):]
    return None


def not_docked_cause(result: ClosedLoopResult, spec: Any, config: ClosedLoopConfig,
                     mode: str) -> str | None:  # fmt: skip
    """One sentence on why ``result`` did not dock (``None`` when it docked)."""
    if result.status is TerminationStatus.DOCKED:
        return None
    hold = fault_hold_reason(result)
    if hold is not None and result.status is TerminationStatus.TIMED_OUT:
        rho = np.asarray(result.log["rel_truth"], dtype=float)[-1, 0:3]
        return (f"safely held after a thruster fault: {hold}; range {np.linalg.norm(rho):.2f} m "
                f"at the end ({result.t_end - result.t_start:g} s)")  # fmt: skip
    if result.status is not TerminationStatus.TIMED_OUT:
        return str(result.reason)
    duration = float(result.t_end - result.t_start)
    bound, how = approach_time_bound_s(spec, config, mode)
    if duration < bound:
        return (f"the run lasted {duration:g} s, less than the approach-time bound "
                f"{bound:.4g} s ({how}); raise [closed_loop] duration_s above it")  # fmt: skip
    e = result.final_errors
    err = f"{e.position_error_m:.3g} m" if e is not None else "unknown"
    phases = [s.get("phase") for s in result.log.stats if isinstance(s, dict) and "phase" in s]
    last = phases[-1] if phases else None
    if last is None or not math.isfinite(float(last)):
        return f"timed out after {duration:g} s with the port error {err}"
    gave_up = next((str(e.get("message", "")) for e in result.log.events
                    if str(e.get("message", "")).startswith(GAVE_UP)), None)  # fmt: skip
    if gave_up is not None:
        return (f"timed out after {duration:g} s holding outside the keep-out zone, the "
                f"approach given up to keep the corridor rule ({gave_up}); port error {err} "
                "at the end")  # fmt: skip
    if float(last) == float(list(DockingPhase).index(DockingPhase.RETREAT)):
        return (f"timed out after {duration:g} s retreating out of the keep-out zone along "
                f"the corridor (the CM's corridor guard); port error {err} at the end")
    if float(last) == 0.0:
        return (f"timed out after {duration:g} s in the approach phase: the chaser never "
                f"settled at the hold point (or, on a direct approach, entered the approach "
                f"cone within the entry point's distance along the port axis); "
                f"port error {err} at the end")  # fmt: skip
    since = next((i for i in range(len(phases) - 1, -1, -1) if phases[i] == 0.0), -1) + 1
    t_final = float(result.log["t_s"][since]) if since < len(result.log["t_s"]) else math.nan
    return (f"timed out after {duration:g} s on the glide slope (final phase since "
            f"t = {t_final:g} s); port error {err} at the end")  # fmt: skip
