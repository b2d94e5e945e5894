"""Docking success criteria, evaluated on the TRUE port-to-port errors.

The chaser is docked when, at a sample, every port-to-port error of
:class:`guidance.plant.DockingErrors` (``guidance.plant.ports``) is within its limit:

    |d| <= max_position_error_m                  port centres (target frame)
    |d'| <= max_relative_speed_m_s               closing speed seen from the target
    angle(a_c, -a_t) <= max_axis_misalignment_rad
    |roll| <= max_roll_error_rad
    |Om_rel| <= max_angular_rate_rad_s           chaser rate relative to the target

and they have stayed within them for ``dwell_time_s`` (0: the first sample that meets them
docks). The limits are the capture envelope of the docking mechanism; the closed loop
evaluates them on the truth plant, never on the measurement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from dynamics.errors import ModelParameterError
from dynamics.validation import check_nonnegative, check_positive
from guidance.plant.ports import DockingErrors

__all__ = ["CriterionResult", "DockingSuccessCriteria", "SuccessEvaluation", "SuccessMonitor"]


class CriterionResult(NamedTuple):
    """One criterion at one sample."""

    name: str
    """Criterion name (the limit's field name without ``max_``)."""
    value: float
    """The error (SI)."""
    limit: float
    """Its limit (SI)."""

    @property
    def met(self) -> bool:
        """``value <= limit`` (False for NaN)."""
        return self.value <= self.limit


class SuccessEvaluation(NamedTuple):
    """All criteria at one sample."""

    criteria: tuple[CriterionResult, ...]

    @property
    def all_met(self) -> bool:
        """True when every criterion is met."""
        return all(c.met for c in self.criteria)

    @property
    def failing(self) -> tuple[str, ...]:
        """Names of the criteria not met."""
        return tuple(c.name for c in self.criteria if not c.met)

    def as_dict(self) -> dict[str, dict[str, float | bool]]:
        """``{name: {"value", "limit", "met"}}`` (for manifests)."""
        return {c.name: {"value": c.value, "limit": c.limit, "met": c.met} for c in self.criteria}


@dataclass(frozen=True)
class DockingSuccessCriteria:
    """Capture envelope of the docking mechanism (module docstring).

    Attributes:
        max_position_error_m: limit on ``|p_c - p_t|`` [m] (> 0).
        max_relative_speed_m_s: limit on the port closing speed seen from the target
            [m/s] (> 0).
        max_axis_misalignment_rad: limit on the angle between the chaser port axis and the
            reversed target port axis [rad], in (0, pi].
        max_roll_error_rad: limit on ``|roll|`` about the target port axis [rad], in (0, pi].
        max_angular_rate_rad_s: limit on the chaser's angular rate relative to the target
            [rad/s] (> 0).
        dwell_time_s: how long every criterion must hold continuously [s] (>= 0).
    """

    max_position_error_m: float
    max_relative_speed_m_s: float
    max_axis_misalignment_rad: float
    max_roll_error_rad: float
    max_angular_rate_rad_s: float
    dwell_time_s: float = 0.0

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "max_position_error_m",
          check_positive(self.max_position_error_m, "max_position_error_m", "m"))
        s(self, "max_relative_speed_m_s",
          check_positive(self.max_relative_speed_m_s, "max_relative_speed_m_s", "m/s"))
        s(self, "max_angular_rate_rad_s",
          check_positive(self.max_angular_rate_rad_s, "max_angular_rate_rad_s", "rad/s"))
        for name in ("max_axis_misalignment_rad", "max_roll_error_rad"):
            v = check_positive(getattr(self, name), name, "rad")
            if v > math.pi:
                raise ModelParameterError(
                    f"{name} = {v:g} rad exceeds pi; give the limit in radians "
                    "(math.radians(deg))"
                )
            s(self, name, v)
        s(self, "dwell_time_s", check_nonnegative(self.dwell_time_s, "dwell_time_s", "s"))

    def evaluate(self, errors: DockingErrors) -> SuccessEvaluation:
        """Each criterion on ``errors`` (dwell not considered: see :class:`SuccessMonitor`)."""
        return SuccessEvaluation((
            CriterionResult("position_error_m", errors.position_error_m,
                            self.max_position_error_m),
            CriterionResult("relative_speed_m_s", errors.relative_speed_m_s,
                            self.max_relative_speed_m_s),
            CriterionResult("axis_misalignment_rad", float(errors.axis_misalignment_rad),
                            self.max_axis_misalignment_rad),
            CriterionResult("roll_error_rad", abs(float(errors.roll_error_rad)),
                            self.max_roll_error_rad),
            CriterionResult("angular_rate_rad_s", errors.angular_rate_rad_s,
                            self.max_angular_rate_rad_s),
        ))

    def is_met(self, errors: DockingErrors) -> bool:
        """True when every criterion holds on ``errors`` (instantaneous, no dwell)."""
        return self.evaluate(errors).all_met


class SuccessMonitor:
    """Applies the dwell time: docked once the criteria held at every sample of a window
    of length ``dwell_time_s`` (from the first sample that met them to the current one)."""

    def __init__(self, criteria: DockingSuccessCriteria) -> None:
        if not isinstance(criteria, DockingSuccessCriteria):
            raise ModelParameterError(
                f"criteria must be DockingSuccessCriteria, got {type(criteria).__name__}"
            )
        self.criteria = criteria
        self.met_since: float | None = None
        """Time [s] since which the criteria have held (``None``: not met now)."""

    def update(self, t: float, errors: DockingErrors) -> tuple[SuccessEvaluation, bool]:
        """``(evaluation at t, docked)`` after the sample at ``t`` [s]."""
        ev = self.criteria.evaluate(errors)
        if not ev.all_met:
            self.met_since = None
            return ev, False
        if self.met_since is None:
            self.met_since = t
        return ev, t - self.met_since >= self.criteria.dwell_time_s - 1e-9
