"""Thruster health as the chaser's fault detection, isolation and recovery (FDIR) reports it.

:class:`ThrusterFdir` turns the plant's actuator faults
(:mod:`guidance.plant.actuator_faults`) into the :class:`ThrusterHealth` report a flight
computer would have: which body force axis is stuck or has failed and at what force, and
the derated force/torque limits, each known only ``detection_latency_s`` after the fault
started (plant time, s).

Why a latency on the true fault rather than an estimator: a thruster FDIR isolates a stuck
valve from its own telemetry (valve-drive current, chamber pressure) compared with the
command, confirmed over a persistence window of a few control cycles before it declares
the fault (the usual persistence counter of an FDIR monitor); the chamber pressure gives
the delivered force of the stuck pair. A derating (a lost thruster of a redundant set, a
regulator failure) is likewise known to the actuator electronics. The report therefore
carries the TRUE stuck force and limits, declared ``detection_latency_s`` after the onset;
before that the controllers fly on the nominal limits, as a real loop would. A failed-off
pair (stuck at 0 N) is declared at the same latency (the valve-drive current shows it even
when the pair is not commanded).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from guidance.plant.actuator_faults import ActuatorDerating, StuckThruster
from guidance.plant.actuators import ActuatorModel

__all__ = ["DEFAULT_DETECTION_LATENCY_S", "StuckAxis", "ThrusterFdir", "ThrusterHealth"]

#: Default delay [s] between a fault's onset and its declaration (a persistence window of
#: three 1 s control cycles).
DEFAULT_DETECTION_LATENCY_S = 3.0


@dataclass(frozen=True)
class StuckAxis:
    """A body force axis whose force no longer follows the command.

    Attributes:
        axis: body force axis (0 x, 1 y, 2 z).
        force_N: the force it delivers whatever is commanded [N] (0: failed off).
        t_onset_s: plant time the fault started [s].
        t_detected_s: plant time the FDIR declared it [s].
    """

    axis: int
    force_N: float
    t_onset_s: float
    t_detected_s: float

    def describe(self) -> str:
        """One phrase, e.g. ``thruster axis y stuck at 0.62 N (onset 172.8 s, declared
        175.8 s)``."""
        what = ("failed off (0 N)" if self.force_N == 0.0
                else f"stuck at {self.force_N:+.3g} N")  # fmt: skip
        return (f"thruster axis {'xyz'[self.axis]} {what} (onset {self.t_onset_s:.1f} s, "
                f"declared {self.t_detected_s:.1f} s)")


@dataclass(frozen=True, eq=False)
class ThrusterHealth:
    """The thruster-health report at one time (module docstring).

    Attributes:
        t_s: plant time of the report [s].
        force_lower_N, force_upper_N: what each body force axis can deliver now [N] (3 each;
            ``lower = upper`` on a stuck axis; infinite without a limit).
        torque_lower_Nm, torque_upper_Nm: the same for the torque axes [N m].
        stuck: the declared stuck or failed axes.
        force_fraction, torque_fraction: the declared derating of the limits (1: none).
    """

    t_s: float
    force_lower_N: Arr
    force_upper_N: Arr
    torque_lower_Nm: Arr
    torque_upper_Nm: Arr
    stuck: tuple[StuckAxis, ...] = ()
    force_fraction: float = 1.0
    torque_fraction: float = 1.0

    @property
    def nominal(self) -> bool:
        """True when no fault has been declared."""
        return not self.stuck and self.force_fraction == 1.0 and self.torque_fraction == 1.0

    def bounds(self) -> tuple[Arr, Arr]:
        """``(lower, upper)`` of the command ``[F (3) N, tau (3) N m]`` (body axes)."""
        return (np.concatenate([self.force_lower_N, self.torque_lower_Nm]),
                np.concatenate([self.force_upper_N, self.torque_upper_Nm]))  # fmt: skip

    def clip(self, u: Arr) -> Arr:
        """``u = [F, tau]`` within :meth:`bounds` (a stuck axis: its stuck force)."""
        lo, hi = self.bounds()
        return np.clip(np.asarray(u, dtype=float).reshape(6), lo, hi)

    def describe(self) -> str:
        """The declared faults in words (``"nominal"`` when none)."""
        parts = [s.describe() for s in self.stuck]
        if self.force_fraction < 1.0 or self.torque_fraction < 1.0:
            parts.append(f"limits derated to {self.force_fraction:.3g} (force) / "
                         f"{self.torque_fraction:.3g} (torque)")  # fmt: skip
        return "; ".join(parts) or "nominal"

    def key(self) -> tuple[object, ...]:
        """What changes when a new fault is declared (to report each change once)."""
        return (tuple((s.axis, s.force_N) for s in self.stuck), self.force_fraction,
                self.torque_fraction)  # fmt: skip


def _axis_limits(per_axis: tuple[float, float, float] | None, norm: float | None,
                 fraction: float) -> Arr:  # fmt: skip
    """Per-axis limit [N or N m] of a per-axis and/or norm limit, derated."""
    lim = np.full(3, math.inf)
    if per_axis is not None:
        lim = np.minimum(lim, np.asarray(per_axis, dtype=float))
    if norm is not None:
        lim = np.minimum(lim, float(norm))
    return lim * fraction


class ThrusterFdir:
    """The FDIR's report of an actuator model's faults (module docstring).

    Args:
        actuators: the plant's actuator model (its limits and ``faults``).
        detection_latency_s: delay from a fault's onset to its declaration [s] (>= 0).

    Raises:
        ModelParameterError: a latency that is not a finite number >= 0.
    """

    def __init__(self, actuators: ActuatorModel,
                 detection_latency_s: float = DEFAULT_DETECTION_LATENCY_S) -> None:  # fmt: skip
        if not isinstance(actuators, ActuatorModel):
            raise ModelParameterError(
                f"ThrusterFdir: actuators must be an ActuatorModel, got "
                f"{type(actuators).__name__}"
            )
        lat = detection_latency_s
        if isinstance(lat, bool) or not isinstance(lat, int | float) or not (
                math.isfinite(lat) and lat >= 0.0):
            raise ModelParameterError(
                f"detection_latency_s = {lat!r} must be a finite number >= 0 (seconds from a "
                "fault's onset to its declaration)"
            )
        self.actuators = actuators
        self.detection_latency_s = float(lat)

    def report(self, t: float) -> ThrusterHealth:
        """The health declared at plant time ``t`` [s]: the faults that started at or before
        ``t - detection_latency_s`` (for an axis with several stuck faults, the one that
        started last; for deratings, the smallest fractions, as the plant applies them)."""
        a = self.actuators
        known = float(t) - self.detection_latency_s + 1e-9
        f_frac = tq_frac = 1.0
        stuck: dict[int, StuckAxis] = {}
        for fault in a.faults:
            if isinstance(fault, ActuatorDerating) and fault.t_start_s <= known:
                f_frac = min(f_frac, fault.force_fraction)
                tq_frac = min(tq_frac, fault.torque_fraction)
            elif isinstance(fault, StuckThruster) and fault.t_start_s <= known:
                prev = stuck.get(fault.axis)
                if prev is None or fault.t_start_s >= prev.t_onset_s:
                    stuck[fault.axis] = StuckAxis(
                        fault.axis, fault.force_N, fault.t_start_s,
                        fault.t_start_s + self.detection_latency_s)  # fmt: skip
        f_lim = _axis_limits(a.force_max_N, a.force_norm_max_N, f_frac)
        t_lim = _axis_limits(a.torque_max_Nm, a.torque_norm_max_Nm, tq_frac)
        f_lo, f_hi = -f_lim, f_lim.copy()
        for s in stuck.values():
            f_lo[s.axis] = f_hi[s.axis] = s.force_N
        return ThrusterHealth(float(t), f_lo, f_hi, -t_lim, t_lim.copy(),
                              tuple(stuck[k] for k in sorted(stuck)), f_frac, tq_frac)
