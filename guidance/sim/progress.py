"""Progress reporting of long closed-loop runs (pluggable; no dependency).

The loop calls ``reporter.update(info)`` at most every ``reporter.min_interval_s`` seconds
of wall time (0.5 s when the attribute is missing) and ``reporter.close(info)`` once at the
end, whatever the outcome. Any object with these two methods works (e.g. a wrapper around
``tqdm``); :class:`LineProgress` prints one line per update to ``stderr``.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Protocol, TextIO, runtime_checkable

__all__ = ["LineProgress", "ProgressInfo", "ProgressReporter"]


@dataclass(frozen=True)
class ProgressInfo:
    """A progress snapshot.

    Attributes:
        t: simulation time [s].
        t_start, t_final: run start and planned end [s].
        step: samples done.
        range_m: true range, the distance between the centres of mass [m] (not the port
            distance).
        status: the latest controller status (or the final run status in ``close``).
        solve_time_median_s: median wall time of the controller calls so far [s].
        wall_s: wall time since the start [s].
    """

    t: float
    t_start: float
    t_final: float
    step: int
    range_m: float
    status: str
    solve_time_median_s: float
    wall_s: float

    @property
    def fraction(self) -> float:
        """Fraction of the planned simulation time done, in [0, 1]."""
        span = self.t_final - self.t_start
        return 1.0 if span <= 0 else min(1.0, max(0.0, (self.t - self.t_start) / span))


@runtime_checkable
class ProgressReporter(Protocol):
    """What the loop calls (module docstring)."""

    def update(self, info: ProgressInfo) -> None:
        """A progress snapshot (throttled by the loop)."""
        ...

    def close(self, info: ProgressInfo) -> None:
        """The final snapshot (``info.status`` is the run's termination status)."""
        ...


class LineProgress:
    """One line per update on ``stream`` (default ``sys.stderr``):
    ``[closed loop]  t = 120.0 / 600.0 s ( 20.0 %)  CM range = 12.345 m  status = ok
    solve median = 1.20 ms  wall = 3.4 s``."""

    def __init__(self, stream: TextIO | None = None, min_interval_s: float = 0.5) -> None:
        self.stream = stream
        self.min_interval_s = float(min_interval_s)

    def _line(self, info: ProgressInfo) -> str:
        med = info.solve_time_median_s
        solve = (f"{1e3 * med:.3g} ms" if math.isfinite(med)
                 else "none yet")  # no controller call has been timed (the run ended first)
        return (
            f"[closed loop]  t = {info.t:.1f} / {info.t_final:.1f} s "
            f"({100.0 * info.fraction:5.1f} %)  CM range = {info.range_m:.4g} m  "
            f"status = {info.status}  solve median = {solve}"
            f"  wall = {info.wall_s:.1f} s"
        )

    def update(self, info: ProgressInfo) -> None:
        """Print one line."""
        out = self.stream if self.stream is not None else sys.stderr
        print(self._line(info), file=out, flush=True)

    def close(self, info: ProgressInfo) -> None:
        """Print the final line."""
        self.update(info)
