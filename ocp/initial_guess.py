"""Initial guesses for a transcribed OCP: a trajectory on a time grid, interpolated.

A guess is an :class:`InitialGuess` (states, and optionally controls and auxiliaries, on an
increasing time grid from 0 to its horizon). The transcription interpolates it, in time
normalised by the guess's horizon, to its own nodes and collocation points, so one guess
serves any ``N``, scheme and (free) horizon.

Builders: :func:`linear_guess` (straight line between two states), :func:`constant_guess`
and :func:`guess_from_functions` (the user hook: any callables of time). Model-specific
builders (attitude SLERP on the unit quaternions, CW-based transfers) belong next to these
as further functions returning :class:`InitialGuess`; states that live on a group need an
interpolation other than the component-wise linear one used by :meth:`InitialGuess.states_at`,
which is why that method is the single place the transcription samples states.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ocp.errors import OcpDefinitionError


def _as_2d(value: Any, rows: int, label: str) -> NDArray[np.float64]:
    """``value`` as a ``(rows, d)`` array, one row per time sample (a 1-D array is ``d = 1``)."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 1:
        arr = arr.reshape(-1, 1)
    if arr.ndim != 2 or arr.shape[0] != rows:
        raise OcpDefinitionError(
            f"{label}: expected shape ({rows}, d), one row per time sample, got "
            f"{np.shape(value)}"
        )
    if not np.all(np.isfinite(arr)):
        raise OcpDefinitionError(f"{label} contains NaN or inf")
    return arr


@dataclass(frozen=True)
class InitialGuess:
    """A guessed trajectory on a time grid ``t`` (``t[0] = 0``, increasing) [s].

    Attributes:
        t: time grid, shape ``(m,)``, from 0 to the guessed horizon ``t[-1]``.
        states: shape ``(m, nx)``, one row per time sample.
        controls: shape ``(m, nu)`` or ``None`` (then zeros, clipped to the bounds).
        aux: shape ``(m, n_aux)`` or ``None`` (then zeros, clipped to the bounds).
    """

    t: NDArray[np.float64]
    states: NDArray[np.float64]
    controls: NDArray[np.float64] | None = None
    aux: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float).reshape(-1)
        if t.size < 2 or t[0] != 0.0 or np.any(np.diff(t) <= 0.0) or not np.isfinite(t[-1]):
            raise OcpDefinitionError(
                "initial guess: t must start at 0, increase strictly and have >= 2 points"
            )
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "states", _as_2d(self.states, t.size, "guess states"))
        if self.controls is not None:
            object.__setattr__(
                self, "controls", _as_2d(self.controls, t.size, "guess controls")
            )
        if self.aux is not None:
            object.__setattr__(self, "aux", _as_2d(self.aux, t.size, "guess aux"))

    @property
    def horizon(self) -> float:
        """Guessed horizon length ``t[-1]`` [s]."""
        return float(self.t[-1])

    def _interp(self, values: NDArray[np.float64], tau: NDArray[np.float64]) -> NDArray[np.float64]:
        s = self.t / self.t[-1]
        out = np.empty((tau.size, values.shape[1]))
        for j in range(values.shape[1]):
            out[:, j] = np.interp(tau, s, values[:, j])
        return out

    def states_at(self, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        """States at normalised times ``tau = t / T`` in ``[0, 1]`` (component-wise linear).

        Returns shape ``(len(tau), nx)``.
        """
        return self._interp(self.states, np.asarray(tau, dtype=float))

    def controls_at(self, tau: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """Controls at normalised times, ``(len(tau), nu)``, or ``None`` if the guess has none."""
        return None if self.controls is None else self._interp(self.controls, np.asarray(tau))

    def aux_at(self, tau: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """Auxiliary controls at normalised times, ``(len(tau), n_aux)``, or ``None``."""
        return None if self.aux is None else self._interp(self.aux, np.asarray(tau))


def linear_guess(
    x0: Any, xf: Any, T: float, *, controls: Any = None, aux: Any = None
) -> InitialGuess:
    """Straight line from ``x0`` at ``t = 0`` to ``xf`` at ``t = T`` [s].

    ``controls`` / ``aux`` (constant vectors) are optional.
    """
    a = np.asarray(x0, dtype=float).reshape(-1)
    b = np.asarray(xf, dtype=float).reshape(-1)
    if a.shape != b.shape:
        raise OcpDefinitionError(f"linear_guess: x0 {a.shape} and xf {b.shape} differ in size")
    Tv = float(T)
    if not np.isfinite(Tv) or Tv <= 0.0:
        raise OcpDefinitionError(f"linear_guess: T = {T!r} s must be finite and > 0")
    u = None if controls is None else np.repeat(np.asarray(controls, float).reshape(1, -1), 2, 0)
    w = None if aux is None else np.repeat(np.asarray(aux, float).reshape(1, -1), 2, 0)
    return InitialGuess(np.array([0.0, Tv]), np.vstack([a, b]), u, w)


def constant_guess(x0: Any, T: float) -> InitialGuess:
    """The state ``x0`` held over ``[0, T]``; controls default to zero (clipped to bounds)."""
    return linear_guess(x0, x0, T)


def guess_from_functions(
    states: Callable[[float], Any],
    T: float,
    *,
    controls: Callable[[float], Any] | None = None,
    aux: Callable[[float], Any] | None = None,
    n_samples: int = 201,
) -> InitialGuess:
    """The user hook: sample ``states(t)`` (and ``controls(t)``, ``aux(t)``) on ``[0, T]``.

    Use it for any analytic or simulated guess (e.g. a propagated coast arc).
    """
    Tv = float(T)
    if not np.isfinite(Tv) or Tv <= 0.0:
        raise OcpDefinitionError(f"guess_from_functions: T = {T!r} s must be finite and > 0")
    if n_samples < 2:
        raise OcpDefinitionError(f"guess_from_functions: n_samples = {n_samples} must be >= 2")
    t = np.linspace(0.0, Tv, int(n_samples))

    def sample(fn: Callable[[float], Any]) -> NDArray[np.float64]:
        return np.vstack([np.asarray(fn(float(ti)), dtype=float).reshape(-1) for ti in t])

    return InitialGuess(
        t,
        sample(states),
        None if controls is None else sample(controls),
        None if aux is None else sample(aux),
    )


__all__ = ["InitialGuess", "constant_guess", "guess_from_functions", "linear_guess"]
