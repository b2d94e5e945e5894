"""Actuator faults of the truth plant: a stuck or failed thruster, a derated actuator.

Both act from a time ``t_start_s`` on (plant time, s) and stay for the rest of the run;
:class:`~guidance.plant.actuators.ActuatorModel` applies them to each command it is given
with the time of the sample (``apply(u, dt, t)``):

* :class:`ActuatorDerating` lowers the saturation limits (steps 2-3 of the actuator model)
  to ``force_fraction`` / ``torque_fraction`` of the nominal ones, per axis and in norm
  (a lost thruster pair of a redundant set, a pressure-regulator failure, a wheel that has
  lost torque authority). The flight computer can know its limits, so the derated limits
  shape ``u_limited``.
* :class:`StuckThruster` sets the force on one body axis to ``force_N`` whatever was
  commanded (``force_N = 0``: the pair has failed off; otherwise it is stuck open at that
  force, sign included). It acts where misalignment does (step 5): the flight computer
  does not know it, so only ``u_applied`` (what the plant integrates) shows it.

When several faults are active the smallest fraction of each kind applies, and for an axis
with several stuck faults the one that started last.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr

__all__ = ["ActuatorDerating", "ActuatorFault", "StuckThruster", "active_derating", "apply_stuck"]


def _time(value: float, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not (
            math.isfinite(value) and value >= 0.0):
        raise ModelParameterError(f"{name} = {value!r} must be a finite time >= 0 s")
    return float(value)


@dataclass(frozen=True)
class StuckThruster:
    """The force on body axis ``axis`` is ``force_N`` from ``t_start_s`` on.

    Attributes:
        axis: body force axis (0 x, 1 y, 2 z of the chaser body frame).
        t_start_s: plant time the fault starts [s].
        force_N: the stuck force on that axis [N] (0: failed off).
    """

    axis: int
    t_start_s: float
    force_N: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.axis, bool) or self.axis not in (0, 1, 2):
            raise ModelParameterError(
                f"StuckThruster.axis = {self.axis!r}: give the body force axis 0 (x), 1 (y) "
                "or 2 (z)"
            )
        object.__setattr__(self, "t_start_s", _time(self.t_start_s, "StuckThruster.t_start_s"))
        if not math.isfinite(float(self.force_N)):
            raise ModelParameterError(f"StuckThruster.force_N = {self.force_N!r} must be finite")
        object.__setattr__(self, "force_N", float(self.force_N))


@dataclass(frozen=True)
class ActuatorDerating:
    """The force and torque limits drop to a fraction of the nominal ones from
    ``t_start_s`` on.

    Attributes:
        t_start_s: plant time the derating starts [s].
        force_fraction: remaining fraction of the force limits, in (0, 1].
        torque_fraction: remaining fraction of the torque limits, in (0, 1].
    """

    t_start_s: float
    force_fraction: float = 1.0
    torque_fraction: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_start_s",
                           _time(self.t_start_s, "ActuatorDerating.t_start_s"))  # fmt: skip
        for name in ("force_fraction", "torque_fraction"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 < v <= 1.0:
                raise ModelParameterError(
                    f"ActuatorDerating.{name} = {v!r} must be in (0, 1] (the fraction of the "
                    "nominal limit that remains)"
                )
            object.__setattr__(self, name, float(v))


#: An actuator fault.
ActuatorFault = StuckThruster | ActuatorDerating


def active_derating(faults: Sequence[ActuatorFault], t: float | None) -> tuple[float, float]:
    """``(force_fraction, torque_fraction)`` in force at time ``t`` [s] (1, 1 when none;
    ``t = None``: no fault is active)."""
    f = tq = 1.0
    if t is None:
        return f, tq
    for fault in faults:
        if isinstance(fault, ActuatorDerating) and t >= fault.t_start_s:
            f, tq = min(f, fault.force_fraction), min(tq, fault.torque_fraction)
    return f, tq


def apply_stuck(faults: Sequence[ActuatorFault], force: Arr, t: float | None) -> Arr:
    """``force`` (3, body, N) with every stuck axis active at ``t`` [s] set to its value."""
    out = np.array(force, dtype=float)
    if t is None:
        return out
    started: dict[int, float] = {}
    for fault in faults:
        if isinstance(fault, StuckThruster) and t >= fault.t_start_s and (
                fault.t_start_s >= started.get(fault.axis, -math.inf)):
            started[fault.axis] = fault.t_start_s
            out[fault.axis] = fault.force_N
    return out
