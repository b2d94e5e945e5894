"""Enumerations of the closed loop and their integer codes in the logs.

A log column holds the *code* of a member: its position in the enumeration
(:func:`code_of`), ``-1`` for "none"; the code tables are written into every NPZ
snapshot header and manifest (:func:`code_table`).
"""

from __future__ import annotations

import enum

from guidance.control.base import ControlStatus

__all__ = ["CommandSource", "GuardCause", "TerminationStatus", "code_of", "code_table",
           "member_of"]


class TerminationStatus(enum.Enum):
    """How a run ended."""

    RUNNING = "running"
    """Not ended (the manifest written at the start says this; a killed run keeps it)."""
    DOCKED = "docked"
    """Every docking success criterion held on the truth for the dwell time."""
    TIMED_OUT = "timed_out"
    """``t_final`` reached without docking."""
    SAFETY_ABORT = "safety_abort"
    """The safety monitor found a violation on the truth (keep-out, range)."""
    CONTROLLER_ABORT = "controller_abort"
    """The controller returned ``ControlStatus.ABORT``."""
    ERROR = "error"
    """An exception outside the controller (plant, logging) stopped the run."""
    INTERRUPTED = "interrupted"
    """``KeyboardInterrupt`` (or another ``BaseException``) stopped the run."""


class GuardCause(enum.Enum):
    """Why the loop's guard replaced the controller's command."""

    NONE = "none"
    """No replacement."""
    MEASUREMENT_NONFINITE = "measurement_nonfinite"
    """The measurement had NaN/inf (e.g. a sensor dropout); the controller was not called."""
    CONTROLLER_EXCEPTION = "controller_exception"
    """``controller.step`` raised."""
    INVALID_DECISION = "invalid_decision"
    """``controller.step`` returned something that is not a ``ControlDecision``."""
    COMMAND_NONFINITE = "command_nonfinite"
    """The decision's ``u_body`` had NaN/inf."""


class CommandSource(enum.Enum):
    """Who produced the command sent to the plant."""

    CONTROLLER = "controller"
    """The controller under test."""
    FALLBACK_CONTROLLER = "fallback_controller"
    """The fallback controller given to the loop."""
    ZERO = "zero"
    """Zero command (free drift): no usable command from either."""


def code_of(member: enum.Enum | None) -> int:
    """Integer code of ``member`` (its position in its enumeration), ``-1`` for ``None``."""
    if member is None:
        return -1
    return list(type(member)).index(member)


def member_of(cls: type[enum.Enum], code: float) -> enum.Enum | None:
    """Inverse of :func:`code_of` (``None`` for -1 or NaN)."""
    if code != code or int(code) < 0:
        return None
    return list(cls)[int(code)]


def code_table() -> dict[str, dict[str, int]]:
    """``{enumeration: {member value: code}}`` for every enumeration logged."""
    return {
        cls.__name__: {m.value: i for i, m in enumerate(cls)}
        for cls in (ControlStatus, GuardCause, CommandSource, TerminationStatus)
    }
