"""Fault injection into the docking closed loop: sensors, the controller's decision, actuators.

A :class:`FaultPlan` lists the faults of one run, each at plant times (s):

* sensor **dropout** windows ``[t0, t1]``: every measured quantity is NaN (the time stamp
  stays), so the loop's guard and the controller's own dropout handling act;
* **frozen** measurement windows ``[t0, t1]``: the last measurement before ``t0`` is
  repeated (with the current time stamp), a stuck navigation filter;
* **bias jumps** at ``t``: from ``t`` on a position (LVLH, m), attitude (rotation vector,
  body frame, rad; chaser and target) and body-rate (rad/s; chaser and target) bias is
  added to the measurement, on top of the sensor model's (jumps add up);
* **solver failure** windows and **deadline-miss** windows ``[t0, t1]``: the controller's
  decision of each sample in the window is lost (no solution, or one that arrives after
  the sample). A controller with ``inject_failure(t, measurement, cause)``
  (:class:`FaultTolerant`: the NMPC's shifted plan then safe hold, the tracker's
  feed-forward then safe hold) takes its own fallback chain, exactly as for a real
  failure; any other controller's step raises :class:`InjectedFault` in the loop's guard,
  which substitutes the guard's fallback controller (then zero);
* **actuator** faults (stuck or failed thruster, derating) are applied by the plant's
  actuator model (:mod:`guidance.plant.actuator_faults`); the plan carries them so that
  the run logs them.

:class:`MeasurementFaults` is the :attr:`~guidance.sim.loop.PlantInputs.measurement_hook`,
:class:`FaultInjectingController` wraps the controller, and :class:`FaultLog` is a
:class:`~guidance.sim.protocol.Monitor` that writes one ``fault`` event when each fault
starts and one when a window ends (``cause`` the fault kind), so ``events.jsonl`` holds
every fault and :func:`fault_counts` counts them from the events.
"""

from __future__ import annotations

import enum
import math
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from dynamics.batched import quat_exp, quat_mul
from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from guidance.control.base import ControlDecision, SampledController
from guidance.plant.actuator_faults import ActuatorDerating, ActuatorFault, StuckThruster
from guidance.plant.state import RelativeState

__all__ = [
    "FAULT_EVENT",
    "BiasJump",
    "FaultInjectingController",
    "FaultKind",
    "FaultLog",
    "FaultPlan",
    "FaultTolerant",
    "FaultWindow",
    "InjectedFault",
    "MeasurementFaults",
    "fault_counts",
]

#: ``kind`` of the events :class:`FaultLog` writes.
FAULT_EVENT = "fault"


class FaultKind(enum.Enum):
    """The kinds of injected faults (the event's ``cause``; the scenario table's names)."""

    DROPOUT = "dropout"
    FROZEN = "frozen"
    BIAS = "bias"
    SOLVER_FAILURE = "solver_failure"
    DEADLINE_MISS = "deadline_miss"
    STUCK_THRUSTER = "stuck_thruster"
    SATURATION = "saturation"


class InjectedFault(RuntimeError):
    """Raised by :class:`FaultInjectingController` for a controller without its own fallback
    chain: the loop's guard substitutes its fallback controller."""


@dataclass(frozen=True)
class FaultWindow:
    """A closed window ``[t_start_s, t_end_s]`` of plant time [s]."""

    t_start_s: float
    t_end_s: float

    def __post_init__(self) -> None:
        a, b = float(self.t_start_s), float(self.t_end_s)
        if not (math.isfinite(a) and math.isfinite(b) and 0.0 <= a <= b):
            raise ModelParameterError(
                f"fault window [{self.t_start_s!r}, {self.t_end_s!r}] s: give finite times "
                "0 <= t_start_s <= t_end_s"
            )
        object.__setattr__(self, "t_start_s", a)
        object.__setattr__(self, "t_end_s", b)

    def contains(self, t: float) -> bool:
        """True when ``t`` [s] lies in the window (a tolerance of 1e-9 s at both ends)."""
        return self.t_start_s - 1e-9 <= t <= self.t_end_s + 1e-9


@dataclass(frozen=True, eq=False)
class BiasJump:
    """A measurement bias added from ``t_s`` on.

    Attributes:
        t_s: plant time of the jump [s].
        position_m: relative position bias, LVLH [m] (3).
        attitude_rad: attitude bias, rotation vector in the body frame [rad] (3; chaser and
            target attitude).
        rate_rad_s: body-rate bias [rad/s] (3; chaser and target rate).
    """

    t_s: float
    position_m: Arr = field(default_factory=lambda: np.zeros(3))
    attitude_rad: Arr = field(default_factory=lambda: np.zeros(3))
    rate_rad_s: Arr = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        if not (math.isfinite(float(self.t_s)) and float(self.t_s) >= 0.0):
            raise ModelParameterError(f"BiasJump.t_s = {self.t_s!r} must be a finite time >= 0")
        object.__setattr__(self, "t_s", float(self.t_s))
        for name in ("position_m", "attitude_rad", "rate_rad_s"):
            v = np.array(getattr(self, name), dtype=float).reshape(-1)
            if v.size != 3 or not np.all(np.isfinite(v)):
                raise ModelParameterError(f"BiasJump.{name} = {getattr(self, name)!r}: give 3 "
                                          "finite numbers")  # fmt: skip
            v.setflags(write=False)
            object.__setattr__(self, name, v)


def _windows(items: Iterable[Any], name: str) -> tuple[FaultWindow, ...]:
    out = tuple(items)
    for w in out:
        if not isinstance(w, FaultWindow):
            raise ModelParameterError(f"FaultPlan.{name}: {w!r} is not a FaultWindow")
    return out


@dataclass(frozen=True, eq=False)
class FaultPlan:
    """Every fault of one run (module docstring); all empty by default.

    Attributes:
        dropout, frozen, solver_failure, deadline_miss: windows of plant time.
        bias: bias jumps.
        actuators: stuck thrusters and deratings (applied by the plant's actuator model;
            listed here for the log).
        detection_latency_s: delay [s] from an actuator fault's onset to its declaration by
            the thruster FDIR (:mod:`guidance.plant.thruster_health`).
        fault_hold: on a declared stuck or failed thruster, hand the chaser to the
            fault-tolerant hold (:mod:`guidance.sim.health`).
    """

    dropout: tuple[FaultWindow, ...] = ()
    frozen: tuple[FaultWindow, ...] = ()
    bias: tuple[BiasJump, ...] = ()
    solver_failure: tuple[FaultWindow, ...] = ()
    deadline_miss: tuple[FaultWindow, ...] = ()
    actuators: tuple[ActuatorFault, ...] = ()
    detection_latency_s: float = 3.0
    fault_hold: bool = True

    def __post_init__(self) -> None:
        lat = self.detection_latency_s
        if isinstance(lat, bool) or not isinstance(lat, int | float) or not (
                math.isfinite(lat) and lat >= 0.0):
            raise ModelParameterError(
                f"FaultPlan.detection_latency_s = {lat!r} must be a finite number >= 0 (s)")
        object.__setattr__(self, "detection_latency_s", float(lat))
        for name in ("dropout", "frozen", "solver_failure", "deadline_miss"):
            object.__setattr__(self, name, _windows(getattr(self, name), name))
        bias = tuple(self.bias)
        if not all(isinstance(b, BiasJump) for b in bias):
            raise ModelParameterError("FaultPlan.bias: every entry must be a BiasJump")
        object.__setattr__(self, "bias", bias)
        act = tuple(self.actuators)
        if not all(isinstance(a, StuckThruster | ActuatorDerating) for a in act):
            raise ModelParameterError(
                "FaultPlan.actuators: every entry must be a StuckThruster or ActuatorDerating"
            )
        object.__setattr__(self, "actuators", act)

    @property
    def empty(self) -> bool:
        """True when the plan injects nothing."""
        return not (self.dropout or self.frozen or self.bias or self.solver_failure
                    or self.deadline_miss or self.actuators)  # fmt: skip

    @property
    def has_measurement_faults(self) -> bool:
        """True when the measurement hook has something to do."""
        return bool(self.dropout or self.frozen or self.bias)

    @property
    def has_decision_faults(self) -> bool:
        """True when the controller must be wrapped."""
        return bool(self.solver_failure or self.deadline_miss)

    def windows(self) -> list[tuple[FaultKind, float, float | None, str]]:
        """``(kind, start, end or None (to the end of the run), description)`` of every
        fault, in start order."""
        out: list[tuple[FaultKind, float, float | None, str]] = []
        for kind, ws in ((FaultKind.DROPOUT, self.dropout), (FaultKind.FROZEN, self.frozen),
                         (FaultKind.SOLVER_FAILURE, self.solver_failure),
                         (FaultKind.DEADLINE_MISS, self.deadline_miss)):  # fmt: skip
            out += [(kind, w.t_start_s, w.t_end_s,
                     f"{kind.value} [{w.t_start_s:g}, {w.t_end_s:g}] s") for w in ws]
        for b in self.bias:
            out.append((FaultKind.BIAS, b.t_s, None,
                        f"bias jump at {b.t_s:g} s: position {np.round(b.position_m, 4).tolist()} "
                        f"m, attitude {np.round(np.degrees(b.attitude_rad), 4).tolist()} deg, "
                        f"rate {np.round(np.degrees(b.rate_rad_s), 5).tolist()} deg/s"))
        for a in self.actuators:
            if isinstance(a, StuckThruster):
                out.append((FaultKind.STUCK_THRUSTER, a.t_start_s, None,
                            f"thruster axis {'xyz'[a.axis]} stuck at {a.force_N:g} N from "
                            f"{a.t_start_s:g} s"))
            else:
                out.append((FaultKind.SATURATION, a.t_start_s, None,
                            f"actuator limits derated to {a.force_fraction:g} (force) / "
                            f"{a.torque_fraction:g} (torque) from {a.t_start_s:g} s"))
        return sorted(out, key=lambda w: w[1])

    def decision_fault(self, t: float) -> FaultKind | None:
        """The decision fault active at ``t`` [s] (solver failure first), or ``None``."""
        if any(w.contains(t) for w in self.solver_failure):
            return FaultKind.SOLVER_FAILURE
        if any(w.contains(t) for w in self.deadline_miss):
            return FaultKind.DEADLINE_MISS
        return None


class MeasurementFaults:
    """The measurement hook of a :class:`FaultPlan`: bias jumps, then frozen windows, then
    dropouts (a dropout inside a frozen window is NaN). The first measurement (``k = 0``,
    the one controllers initialise from) is never dropped or frozen."""

    def __init__(self, plan: FaultPlan) -> None:
        self.plan = plan
        self._last: RelativeState | None = None

    def __call__(self, k: int, m: RelativeState) -> RelativeState:
        """The faulty measurement at sample ``k`` (its time is ``m.t``)."""
        t = float(m.t)
        p = self.plan
        jumps = [b for b in p.bias if t >= b.t_s - 1e-9]
        if jumps:
            dp = sum((b.position_m for b in jumps), np.zeros(3))
            da = sum((b.attitude_rad for b in jumps), np.zeros(3))
            dw = sum((b.rate_rad_s for b in jumps), np.zeros(3))
            dq = quat_exp(da)

            def rot(q: Arr) -> Arr:
                out = quat_mul(np.asarray(q, dtype=float), dq)
                out = out / np.linalg.norm(out)
                return -out if out[0] < 0.0 else out

            m = m._replace(rho=np.asarray(m.rho) + dp,
                           q_chaser_to_lvlh=rot(m.q_chaser_to_lvlh),
                           q_target_to_lvlh=rot(m.q_target_to_lvlh),
                           Om_chaser=np.asarray(m.Om_chaser) + dw,
                           Om_target=np.asarray(m.Om_target) + dw)  # fmt: skip
        if k > 0 and any(w.contains(t) for w in p.frozen) and self._last is not None:
            m = self._last._replace(t=m.t)
        else:
            self._last = m
        if k > 0 and any(w.contains(t) for w in p.dropout):
            nan3 = np.full(3, np.nan)
            m = RelativeState(m.t, nan3, nan3, np.full(4, np.nan), np.full(4, np.nan), nan3,
                              nan3)  # fmt: skip
        return m


@runtime_checkable
class FaultTolerant(Protocol):
    """A controller with its own fallback chain for a lost decision."""

    def inject_failure(self, t: float, measurement: Any, cause: str) -> ControlDecision:
        """The decision for ``[t, t + h)`` when this sample's solve is lost (``cause`` in
        words): the controller's fallback, as for a real failure."""
        ...


class FaultInjectingController:
    """``controller`` with the decision faults of ``plan`` (module docstring).

    It has the controller's ``sample_time``, sizes and ``reset``; :attr:`inner` is the
    wrapped controller.
    """

    def __init__(self, controller: SampledController, plan: FaultPlan) -> None:
        if not isinstance(controller, SampledController):
            raise ModelParameterError(
                f"FaultInjectingController: {type(controller).__name__} is not a Controller"
            )
        self.inner = controller
        self.plan = plan
        self.sample_time = controller.sample_time
        for name in ("measurement_size", "control_size"):
            if hasattr(controller, name):
                setattr(self, name, getattr(controller, name))

    def reset(self, t0: float, measurement: Any) -> None:
        """Reset the wrapped controller."""
        self.inner.reset(t0, measurement)

    def step(self, t: float, measurement: Any) -> ControlDecision:
        """The wrapped controller's decision, or its fallback when a decision fault is
        active at ``t`` [s]."""
        kind = self.plan.decision_fault(t)
        if kind is None:
            return self.inner.step(t, measurement)
        cause = ("injected solver failure: no solution this sample"
                 if kind is FaultKind.SOLVER_FAILURE else
                 "injected deadline miss: the decision arrived after the sample and was "
                 "discarded")  # fmt: skip
        if isinstance(self.inner, FaultTolerant):
            return self.inner.inject_failure(t, measurement, cause)
        raise InjectedFault(cause)


class FaultLog:
    """A :class:`~guidance.sim.protocol.Monitor` that logs each fault's start and end as a
    ``fault`` event (module docstring); it never ends a run."""

    def __init__(self, plan: FaultPlan) -> None:
        self.windows = plan.windows()
        self._started: set[int] = set()
        self._ended: set[int] = set()

    def check(self, k: int, t: float, truth: Any, events: Any) -> None:
        """Log the faults that start or end at sample ``k`` (time ``t`` [s])."""
        for i, (kind, t0, t1, text) in enumerate(self.windows):
            if i not in self._started and t >= t0 - 1e-9:
                self._started.add(i)
                events(k, t, FAULT_EVENT, f"fault starts: {text}", cause=kind.value,
                       phase="start")
            if (i in self._started and i not in self._ended and t1 is not None
                    and t > t1 + 1e-9):  # fmt: skip
                self._ended.add(i)
                events(k, t, FAULT_EVENT, f"fault ends: {text}", cause=kind.value,
                       phase="end")
        return None


def fault_counts(events: Sequence[Mapping[str, Any]]) -> dict[str, int]:
    """Faults that started in a run, by kind, counted from its events."""
    c: Counter[str] = Counter(str(e.get("cause")) for e in events
                              if e.get("kind") == FAULT_EVENT and e.get("phase") == "start")
    return dict(sorted(c.items()))
