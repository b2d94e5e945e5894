"""The sampling instants of a closed-loop run and the sample time it uses."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from dynamics.validation import check_positive

__all__ = ["Schedule", "resolve_sample_time"]


@dataclass(frozen=True, eq=False)
class Schedule:
    """The sampling instants ``t_0 < t_1 < ... < t_N`` of a run [s].

    Build with :meth:`uniform` (``t_k = t_0 + k dt``, the plant clock advanced by exactly
    ``dt`` per step) or :meth:`grid` (given instants).

    Attributes:
        t_start: ``t_0`` [s].
        t_final: planned end [s]; the last command is applied at the last sample before it.
        n_steps: number of commands at most (``N``).
        sample_time: ``dt`` [s] of a uniform schedule (``None`` for a grid).
        times: the instants of a grid schedule (``None`` when uniform).
    """

    t_start: float
    t_final: float
    n_steps: int
    sample_time: float | None = None
    times: Arr | None = field(default=None, repr=False)

    @classmethod
    def uniform(cls, t_start: float, t_final: float, sample_time: float) -> Schedule:
        """Samples every ``sample_time`` [s] from ``t_start`` until ``t_final`` [s]: the run
        ends at ``t_0 + ceil((t_final - t_0) / dt) dt``.

        Raises:
            ModelParameterError: ``t_final`` or ``sample_time`` not finite and > 0, or
                ``t_final`` not after ``t_start``.
        """
        t_final = cls.check_final(t_start, t_final)
        dt = check_positive(sample_time, "sample_time", "s")
        n = max(1, math.ceil((t_final - t_start) / dt - 1e-9))
        return cls(float(t_start), t_final, n, dt)

    @staticmethod
    def check_final(t_start: float, t_final: float) -> float:
        """``t_final`` [s] as a float, if finite, > 0 and after ``t_start`` [s].

        Raises:
            ModelParameterError: otherwise.
        """
        t_final = check_positive(t_final, "t_final", "s")
        if t_final <= t_start:
            raise ModelParameterError(
                f"t_final = {t_final:g} s is not after the plant's time {t_start:g} s; "
                "t_final is the final plant time (not a duration from now)"
            )
        return t_final

    @classmethod
    def grid(cls, times: ArrayLike) -> Schedule:
        """Samples at ``times`` [s] (at least two, finite, strictly increasing).

        Raises:
            ModelParameterError: fewer than two times, a non-finite or non-increasing one.
        """
        t = np.asarray(times, dtype=float).reshape(-1)
        if t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
            raise ModelParameterError(
                "t_grid must hold at least two finite, strictly increasing times [s]"
            )
        t = t.copy()
        t.setflags(write=False)
        return cls(float(t[0]), float(t[-1]), int(t.size - 1), None, t)

    def interval(self, k: int) -> float:
        """``t_{k+1} - t_k`` [s]."""
        if self.times is not None:
            return float(self.times[k + 1] - self.times[k])
        return float(self.sample_time or 0.0)

    @property
    def max_interval(self) -> float:
        """Longest step [s]."""
        if self.times is None:
            return float(self.sample_time or 0.0)
        return float(np.max(np.diff(self.times)))



def resolve_sample_time(controller: Any, sample_time: float | None) -> float:
    """The run's ``dt`` [s]: ``sample_time``, else ``controller.sample_time``; both given
    must agree (the controller's is the period its model was designed for).

    Raises:
        ModelParameterError: neither given, one not finite and > 0, or they differ.
    """
    cs = getattr(controller, "sample_time", None)
    if sample_time is None:
        if cs is None:
            raise ModelParameterError(
                f"{type(controller).__name__}.sample_time is None (any rate): give "
                "run_closed_loop(..., sample_time=dt) (a uniform Schedule) in seconds"
            )
        return check_positive(cs, f"{type(controller).__name__}.sample_time", "s")
    dt = check_positive(sample_time, "sample_time", "s")
    if cs is not None:
        cs = check_positive(cs, f"{type(controller).__name__}.sample_time", "s")
        if abs(cs - dt) > 1e-12 * max(cs, dt):
            raise ModelParameterError(
                f"sample_time = {dt:g} s differs from {type(controller).__name__}.sample_time "
                f"= {cs:g} s, the period its model was designed for; pass sample_time=None "
                "or the controller's period"
            )
    return dt
