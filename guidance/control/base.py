"""The controller interface of the closed loop and its last-resort fallback.

Contract (what :class:`guidance.sim.runner.ClosedLoopRun` relies on)
----------------------------------------------------------------------
A controller is any object with

* ``sample_time: float | None`` -- its design sample period [s] (a zero-order hold is
  assumed: the command is held constant over one period). ``None`` means the law is valid
  at any rate (continuous feedback evaluated at samples); the loop then needs an explicit
  sample time. An NMPC states the period its prediction model was discretised with.
* ``reset(t0, measurement) -> None`` -- called once before the run with the first
  measurement (build warm starts, clear memories). An exception here aborts the run before
  any step (the log records it).
* ``step(t, measurement) -> ControlDecision`` -- called at each sample ``t`` [s] (plant
  clock) with the measurement taken at ``t``; returns the command to hold over
  ``[t, t + sample_time)``.

and optionally ``measurement_size: int`` (the length of :func:`measurement_vector` the
controller's model expects; the loop checks it against the plant's measurement before the
run). The measurement is a :class:`guidance.plant.RelativeState`: the chaser relative to
the target in the target's LVLH frame (position, velocity seen in the rotating frame,
chaser and target attitudes relative to LVLH, chaser and target body rates w.r.t.
inertial), noisy as configured in the plant's sensor model.

The command ``u_body = [phi_c (3) N, tau_c (3) N m]`` is in the chaser BODY frame (thesis
eqs. 3-4, equations.md §2); the plant's actuator model saturates it. A controller should
never return NaN or raise, but if it does, the loop never passes that to the plant: it
substitutes a stated fallback (the fallback controller given to the loop, else zero
command = free drift) and logs the cause. A controller that wants the mission stopped
returns ``status=ControlStatus.ABORT``.

Controllers here
----------------
* :class:`ZeroController`: zero command (free drift) -- the loop's last-resort fallback.

The controllers themselves live beside this contract: :mod:`guidance.control.pd` (the PD
hold), :mod:`guidance.control.attitude` (quaternion PD torque laws),
:mod:`guidance.control.steering_chain` (torque law -> VSCMG steering -> gimbal servo),
:mod:`guidance.control.arpos`, :mod:`guidance.control.se3_tracker`,
:mod:`guidance.control.nmpc`.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import DimensionError, ModelParameterError
from dynamics.hints import Arr
from guidance.plant.state import RelativeState

__all__ = [
    "CONTROL_SIZE",
    "MEASUREMENT_FIELDS",
    "MEASUREMENT_SIZE",
    "SETUP_WARNING",
    "ControlDecision",
    "ControlStatus",
    "Controller",
    "SampledController",
    "ZeroController",
    "measurement_from_vector",
    "measurement_is_finite",
    "measurement_vector",
]


#: Size of a command ``[phi_c (3) N, tau_c (3) N m]``, chaser body frame.
CONTROL_SIZE = 6
#: Prefix of a controller event that warns about its configuration (found when it is set
#: up: little actuator margin, a horizon shorter than the rest-to-rest time); the closed
#: loop logs it in events.jsonl and also shows it on the console with the progress lines.
SETUP_WARNING = "setup warning: "

#: Layout of :func:`measurement_vector`: ``(field of RelativeState, size)`` in order.
MEASUREMENT_FIELDS: tuple[tuple[str, int], ...] = (
    ("rho", 3),
    ("rho_dot", 3),
    ("q_chaser_to_lvlh", 4),
    ("q_target_to_lvlh", 4),
    ("Om_chaser", 3),
    ("Om_target", 3),
)

#: Length of :func:`measurement_vector` (20).
MEASUREMENT_SIZE = sum(n for _, n in MEASUREMENT_FIELDS)


def measurement_vector(m: RelativeState) -> Arr:
    """``[rho, rho_dot, q_chaser_to_lvlh, q_target_to_lvlh, Om_chaser, Om_target]`` (20):
    the relative state flattened in :data:`MEASUREMENT_FIELDS` order (SI, frames of
    :class:`~guidance.plant.RelativeState`)."""
    return np.concatenate([np.asarray(getattr(m, name), dtype=float).reshape(-1)
                           for name, _ in MEASUREMENT_FIELDS])


def measurement_from_vector(t: float, v: ArrayLike) -> RelativeState:
    """Inverse of :func:`measurement_vector` (NaN entries are kept: a dropout stays one)."""
    arr = np.asarray(v, dtype=float).reshape(-1)
    if arr.size != MEASUREMENT_SIZE:
        raise DimensionError(
            f"measurement vector: expected {MEASUREMENT_SIZE} entries "
            f"{[name for name, _ in MEASUREMENT_FIELDS]}, got {arr.size}"
        )
    parts: list[Arr] = []
    k = 0
    for _, n in MEASUREMENT_FIELDS:
        parts.append(arr[k : k + n].copy())
        k += n
    return RelativeState(float(t), *parts)


def measurement_is_finite(m: RelativeState) -> bool:
    """True when every entry of the measurement (and its time) is finite."""
    return math.isfinite(float(m.t)) and bool(np.all(np.isfinite(measurement_vector(m))))


class ControlStatus(enum.Enum):
    """What a controller says about the command it returns (logged every step)."""

    OK = "ok"
    """Nominal: e.g. the NMPC solve converged."""
    SUBOPTIMAL = "suboptimal"
    """Usable but not converged (iteration or time limit reached at a feasible point)."""
    FALLBACK_SHIFTED_PLAN = "fallback_shifted_plan"
    """The solve failed; the command comes from the previous plan, shifted by one sample."""
    FALLBACK_SAFE = "fallback_safe"
    """The controller switched to its own safe law (hold, retreat, free drift)."""
    ABORT = "abort"
    """The controller declares the mission aborted: the loop stops before applying it."""


@dataclass(frozen=True, eq=False)
class ControlDecision:
    """What a controller returns at one sample.

    Attributes:
        u_body: command held over one sample period: for the docking plant
            ``[phi_c (3) N, tau_c (3) N m]``, chaser body frame (6 entries); other plants
            document their layout (NaN is *representable* so a failing controller can be
            caught, but the loop never passes it to the plant).
        status: the controller's own verdict on the command.
        stats: scalar statistics, by name; conventional keys: ``solve_time_s`` (the
            controller's own timing), ``iterations``, ``cost``, ``constraint_violation``,
            margins (any name). Numbers are logged as columns of the NPZ snapshot; every
            value is written to the CSV as JSON.
        events: free-text notes for the event log (e.g. ``"warm start reset"``).
        prediction: optional predicted trajectory, a 2-D array ``(nodes, values)`` (a 1-D
            array is taken as one row) whose layout the controller documents; logged.
        control_size: number of entries of ``u_body`` (:data:`CONTROL_SIZE` for the docking
            plant; the runner checks it against the plant's).
    """

    u_body: Any
    status: ControlStatus = ControlStatus.OK
    stats: Mapping[str, Any] = field(default_factory=dict)
    events: Sequence[str] = ()
    prediction: Any = None
    control_size: int = CONTROL_SIZE

    def __post_init__(self) -> None:
        n = self.control_size
        what = ("[phi_c (3) N, tau_c (3) N m] in the chaser body frame" if n == CONTROL_SIZE
                else "(the plant's command layout)")
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
            raise ModelParameterError(
                f"ControlDecision.control_size = {n!r} must be an integer >= 0"
            )
        try:
            u = np.array(self.u_body, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise DimensionError(
                f"ControlDecision.u_body: expected {n} numbers {what}, got {self.u_body!r}"
            ) from exc
        if u.size != n:
            raise DimensionError(
                f"ControlDecision.u_body: expected {n} entries {what}, got {u.size}"
            )
        u.setflags(write=False)
        s = object.__setattr__
        s(self, "u_body", u)
        if not isinstance(self.status, ControlStatus):
            raise ModelParameterError(
                f"ControlDecision.status must be a ControlStatus, got {self.status!r}"
            )
        if not isinstance(self.stats, Mapping):
            raise ModelParameterError(
                f"ControlDecision.stats must be a mapping name -> value, got "
                f"{type(self.stats).__name__}"
            )
        s(self, "stats", dict(self.stats))
        if isinstance(self.events, str):
            s(self, "events", (self.events,))
        else:
            s(self, "events", tuple(str(e) for e in self.events))
        if self.prediction is not None:
            p = np.array(self.prediction, dtype=float)
            if p.ndim == 1:
                p = p.reshape(1, -1)
            if p.ndim != 2:
                raise DimensionError(
                    f"ControlDecision.prediction must be 1-D or 2-D (nodes, values), got "
                    f"shape {p.shape}"
                )
            p.setflags(write=False)
            s(self, "prediction", p)

    @property
    def is_finite(self) -> bool:
        """True when every entry of :attr:`u_body` is finite."""
        return bool(np.all(np.isfinite(self.u_body)))


@runtime_checkable
class SampledController(Protocol):
    """A sampled feedback law on any plant (module docstring gives the contract): the
    measurement is whatever the plant measures (a :class:`RelativeState` for the docking
    truth plant, a state vector for the VSCMG and ARPOS simulators)."""

    @property
    def sample_time(self) -> float | None:
        """Design sample period [s], or ``None`` if the law is valid at any rate."""
        ...

    def reset(self, t0: float, measurement: Any) -> None:
        """Prepare for a run starting at ``t0`` [s] with the first measurement."""
        ...

    def step(self, t: float, measurement: Any) -> ControlDecision:
        """Command to hold over ``[t, t + sample_time)`` given the measurement at ``t``."""
        ...


@runtime_checkable
class Controller(Protocol):
    """A sampled feedback law of the docking loop: measures a :class:`RelativeState`,
    commands ``[phi_c, tau_c]`` (module docstring gives the contract)."""

    @property
    def sample_time(self) -> float | None:
        """Design sample period [s], or ``None`` if the law is valid at any rate."""
        ...

    def reset(self, t0: float, measurement: RelativeState) -> None:
        """Prepare for a run starting at ``t0`` [s] with the first measurement."""
        ...

    def step(self, t: float, measurement: RelativeState) -> ControlDecision:
        """Command to hold over ``[t, t + sample_time)`` given the measurement at ``t``."""
        ...


@dataclass(frozen=True)
class ZeroController:
    """Zero command (free drift): the loop's last-resort fallback.

    Attributes:
        sample_time: ``None`` (valid at any rate).
    """

    sample_time: float | None = None

    def reset(self, t0: float, measurement: RelativeState) -> None:
        """Nothing to reset."""

    def step(self, t: float, measurement: RelativeState) -> ControlDecision:
        """Always ``u_body = 0``."""
        return ControlDecision(np.zeros(CONTROL_SIZE))
