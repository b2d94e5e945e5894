"""A plant whose state is measured exactly and propagated by CVODES, for the runner.

:class:`StatePlant` is the part the VSCMG and ARPOS simulators share as
:class:`~guidance.sim.protocol.SampledPlant` adapters: the measurement is the state vector
itself, the command is held over each interval (sample-and-hold) while CVODES integrates
``ode(x, u, p)`` (the project's ODE contract, equations.md §0), the clock lands exactly on
the instants of a grid schedule, and the log row is ``k``, ``t_s`` [s], ``x`` followed by
the adapter's own column groups.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynamics.errors import SolverError
from dynamics.hints import Arr
from dynamics.integrators import cvodes_integrator
from dynamics.validation import as_vector
from guidance.sim.log import ClosedLoopLog, slices_of
from guidance.sim.protocol import Sample
from guidance.sim.schedule import Schedule

__all__ = ["StatePlant"]


class StatePlant:
    """State measured exactly, CVODES with the command held (module docstring).

    Subclasses add log groups (``groups``) and fill them in :meth:`fill_row`; they may
    map the runner's command to the ODE's ``u`` in :meth:`ode_control` and return an
    outcome from :meth:`outcome`.

    Args:
        ode: ``ode(x, u, p) -> xdot``.
        x0: state at ``t0`` [s]; p: the ODE's parameters (constant).
        control_size: entries of the runner's command.
        groups: extra log groups ``(name, size)`` after ``k``, ``t_s``, ``x``.
        abstol, reltol: CVODES tolerances.
        name: name of the integrator Function.
    """

    def __init__(self, ode: ca.Function, x0: ArrayLike, p: ArrayLike, t0: float,
                 control_size: int, groups: Sequence[tuple[str, int]] = (),
                 abstol: float = 1e-10, reltol: float = 1e-10, name: str = "plant_step") -> None:
        nx = int(ode.size1_in(0))
        self.ode = ode
        self.x = as_vector(x0, nx, "x0")
        self.parameters = as_vector(p, int(ode.size1_in(2)), "p")
        self._t = float(t0)
        self._k = 0
        self._times: Arr | None = None
        self._control_size = int(control_size)
        self.abstol, self.reltol, self._name = abstol, reltol, name
        self._F: ca.Function | None = None  # built at the first step
        cols = ["k", "t_s", *(f"x.{i}" for i in range(nx))]
        for group, size in groups:
            cols.extend(f"{group}.{i}" for i in range(size))
        self.log_columns: tuple[str, ...] = tuple(cols)
        self._slices = {g: (sl if isinstance(sl, slice) else slice(sl, sl + 1))
                        for g, sl in slices_of(self.log_columns).items()}

    # -- the SampledPlant protocol
    @property
    def t(self) -> float:
        """Plant clock [s]."""
        return self._t

    @property
    def measurement_size(self) -> int:
        """``nx``: the state is measured."""
        return int(self.x.size)

    @property
    def control_size(self) -> int:
        """Entries of the command."""
        return self._control_size

    def prepare(self, schedule: Schedule) -> None:
        """Keep a grid's instants so the clock lands on them exactly."""
        self._times = schedule.times

    def truth(self) -> Arr:
        """The state at the current time."""
        return self.x.copy()

    def measure(self, k: int) -> Arr:
        """The state (exact)."""
        return self.x.copy()

    def nonfinite_fields(self, measurement: Any) -> list[str]:
        """``["x"]`` when the state holds NaN/inf."""
        return [] if np.all(np.isfinite(measurement)) else ["x"]

    def ode_control(self, command: Arr) -> Arr:
        """The ODE's ``u`` for the runner's command (the command itself by default)."""
        return command

    def outcome(self, x0: Arr, x1: Arr, command: Arr) -> Any:
        """What :meth:`apply` returns (nothing by default)."""
        return None

    def apply(self, command: Arr, dt: float) -> Any:
        """Propagate over ``dt`` [s] with the command held."""
        t0 = self._t
        if self._F is None:
            self._F = cvodes_integrator(self._name, self.ode, None, self.abstol, self.reltol)
        try:
            xf = self._F(x0=self.x, p=self.parameters, u=self.ode_control(command), tf=dt)["xf"]
        except RuntimeError as exc:
            raise SolverError(f"CVODES failed on [{t0:g}, {t0 + dt:g}] s: {exc}") from exc
        x0, x1 = self.x, np.asarray(xf, dtype=float).reshape(-1)
        out = self.outcome(x0, x1, command)
        self.x = x1
        self._k += 1
        self._t = float(self._times[self._k]) if self._times is not None else t0 + dt
        return out

    def put(self, row: Arr, group: str, value: Any) -> None:
        """Write ``value`` into ``group`` of ``row``."""
        row[self._slices[group]] = value

    def fill_row(self, row: Arr, sample: Sample) -> None:
        """Fill the subclass's groups (nothing by default)."""

    def log_row(self, sample: Sample) -> Arr:
        """``k``, ``t_s``, ``x``, then :meth:`fill_row`."""
        row = np.full(len(self.log_columns), np.nan)
        self.put(row, "k", sample.k)
        self.put(row, "t_s", sample.t)
        self.put(row, "x", sample.truth)
        self.fill_row(row, sample)
        return row

    def column(self, log: ClosedLoopLog, group: str, last: bool = True) -> NDArray[np.float64]:
        """``group`` of every row of ``log`` (``last=False``: without the final row, i.e.
        one row per interval)."""
        rows = log.rows if last else log.rows[:-1]
        return np.array(rows[:, self._slices[group]], dtype=float)

    def progress_range(self) -> float:
        """Not a distance: NaN."""
        return float("nan")

    def header(self) -> dict[str, Any]:
        """The layouts."""
        return {"measurement_layout": f"the state x ({self.x.size})",
                "control_layout": f"{self._control_size} entries"}

    def manifest(self, final: bool) -> dict[str, Any]:
        """Nothing beyond the runner's."""
        return {}
